/* How this machine's two cores scale on their own, without saltation: the
 * peer figure for the 2-thread rows of docs/benchmarks/README.md.
 *
 *   gcc -O3 -march=native -fopenmp benchmarks/two_cores.c -o /tmp/two_cores
 *   OMP_NUM_THREADS=1 /tmp/two_cores && OMP_NUM_THREADS=2 /tmp/two_cores
 *
 * Three loops, each timed per thread with the threads running at once:
 *   fma     12 independent chains of 512-bit fused multiply-adds, bound by
 *           the core's FMA ports (no memory traffic);
 *   private a kick-and-drift-like update of 15 arrays of 1 322 doubles of
 *           the thread's own (159 kB: in L2), 10 sweeps between barriers,
 *           as one thread's half of the 2 644-grain bed;
 *   shared  the same update on one half of 15 shared arrays of 2 644
 *           doubles, split at grain 1 322 as saltation split its grains
 *           before 777adf3: 1 322 doubles are not a whole number of cache
 *           lines, so each array has one line that both threads write.
 * Prints each thread's rates (per element and sweep, barrier waits
 * excluded). Where the two vCPUs are separate cores, fma is the same on 1
 * and 2 threads; private shows what the rest of the chip costs a
 * memory-bound pass; shared what the lines at the split cost. */
#include <immintrin.h>
#include <omp.h>
#include <stdio.h>
#include <stdlib.h>

static double fma_rate(void) {
    /* twelve named registers: an array here may be kept in memory */
    __m512d a0 = _mm512_set1_pd(1.0), a1 = a0, a2 = a0, a3 = a0, a4 = a0, a5 = a0, a6 = a0, a7 = a0,
            a8 = a0, a9 = a0, a10 = a0, a11 = a0;
    const __m512d m = _mm512_set1_pd(0.9999999), c = _mm512_set1_pd(1e-7);
    const long iters = 200000000L;
    const double t0 = omp_get_wtime();
    for (long it = 0; it < iters; ++it) {
        a0 = _mm512_fmadd_pd(a0, m, c), a1 = _mm512_fmadd_pd(a1, m, c), a2 = _mm512_fmadd_pd(a2, m, c);
        a3 = _mm512_fmadd_pd(a3, m, c), a4 = _mm512_fmadd_pd(a4, m, c), a5 = _mm512_fmadd_pd(a5, m, c);
        a6 = _mm512_fmadd_pd(a6, m, c), a7 = _mm512_fmadd_pd(a7, m, c), a8 = _mm512_fmadd_pd(a8, m, c);
        a9 = _mm512_fmadd_pd(a9, m, c), a10 = _mm512_fmadd_pd(a10, m, c), a11 = _mm512_fmadd_pd(a11, m, c);
        __asm__ volatile("" : "+v"(a0), "+v"(a1), "+v"(a2), "+v"(a3), "+v"(a4), "+v"(a5), "+v"(a6),
                         "+v"(a7), "+v"(a8), "+v"(a9), "+v"(a10), "+v"(a11));
    }
    const double rate = iters * 12.0 / (omp_get_wtime() - t0);  /* 512-bit FMAs per second */
    volatile double sink = _mm512_reduce_add_pd(a0 + a1 + a2 + a3 + a4 + a5 + a6 + a7 + a8 + a9 + a10 + a11);
    (void)sink;
    return rate;
}

/* Elements [lo, hi) of the 15 arrays a, 10 sweeps per repeat; ns per element and sweep. */
static double stream_ns(double* const* a, int lo, int hi, int reps) {
    double busy = 0.0;
#pragma omp barrier
    for (int r = 0; r < reps; ++r) {
        const double t0 = omp_get_wtime();
        for (int q = 0; q < 10; ++q)
            for (int i = lo; i < hi; ++i)
                for (int c = 0; c < 3; ++c) {
                    a[3 + c][i] += 1e-6 * a[9][i] * a[12 + c][i];
                    a[6 + c][i] += 1e-6 * a[10][i] * a[11][i];
                    a[c][i] += 1e-6 * a[3 + c][i];
                }
        busy += omp_get_wtime() - t0;
#pragma omp barrier
    }
    return busy / reps / (10.0 * (hi - lo)) * 1e9;
}

static double* new_array(int n) {
    double* p = aligned_alloc(64, ((size_t)n * sizeof(double) + 63) / 64 * 64);
    for (int i = 0; i < n; ++i) p[i] = 1e-3 * i;
    return p;
}

int main(void) {
    const int half = 1322;
    double* shared[15];
    for (int k = 0; k < 15; ++k) shared[k] = new_array(2 * half);
#pragma omp parallel
    {
        const int t = omp_get_thread_num(), nth = omp_get_num_threads();
        const double f = fma_rate();
        double* own[15];
        for (int k = 0; k < 15; ++k) own[k] = new_array(half);
        const double p = stream_ns(own, 0, half, 20000);
        /* one thread alone takes the first half, as thread 0 of 2 does */
        const double s = stream_ns(shared, t * half, nth == 1 ? half : (t + 1) * half, 20000);
#pragma omp critical
        printf("thread %d of %d: fma %.2f G/s, private %.2f ns, shared %.2f ns per element\n", t, nth,
               f * 1e-9, p, s);
        for (int k = 0; k < 15; ++k) free(own[k]);
    }
    for (int k = 0; k < 15; ++k) free(shared[k]);
    return 0;
}
