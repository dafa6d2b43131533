/* What one AVX-512 gather of 8 doubles costs this CPU, against the same 8
 * doubles read by scalar loads and put together: the probe behind the pair
 * kernel's avx512_loads variant (docs/benchmarks/README.md, item 20).
 *
 *   gcc -O2 -march=x86-64-v4 benchmarks/gather_cost.c -o /tmp/gather_cost
 *   taskset -c 0 /tmp/gather_cost
 *
 * Two independent chains of 5e7 gathers (vgatherdpd) from an L1-resident
 * table, then the same reads as 8 scalar loads each, inserted pairwise
 * (_mm512_set_pd), then as 8 masked broadcasts from memory (the kernel's
 * form). Prints ns per 8-double read. Where the microcode that mitigates
 * Gather Data Sampling ("Downfall") runs, the gather is the slowest. */
#include <immintrin.h>
#include <stdio.h>
#include <time.h>

static double now(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

static double table[4096];

static inline __m512d broadcast_lanes(const double* base, const int* k) {
    __m512d v = _mm512_set1_pd(base[k[0]]);
    for (int q = 1; q < 8; ++q) v = _mm512_mask_broadcastsd_pd(v, (__mmask8)(1u << q), _mm_load_sd(base + k[q]));
    return v;
}

int main(void) {
    for (int i = 0; i < 4096; ++i) table[i] = i * 0.5;
    int idx[8] = {3, 100, 250, 7, 900, 1500, 2000, 31};
    const long n = 100000000;
    for (int rep = 0; rep < 2; ++rep) {
        __m256i vi = _mm256_loadu_si256((const __m256i*)idx);
        __m512d a = _mm512_setzero_pd(), b = a;
        double t = now();
        for (long k = 0; k < n; k += 2) {
            __asm__ volatile("" : "+x"(vi));
            a = _mm512_add_pd(a, _mm512_i32gather_pd(vi, table, 8));
            b = _mm512_add_pd(b, _mm512_i32gather_pd(vi, table + 1, 8));
        }
        printf("gather:              %.2f ns per 8 doubles (%g)\n", (now() - t) / n * 1e9,
               _mm512_reduce_add_pd(_mm512_add_pd(a, b)));
        int* p = idx;
        a = b = _mm512_setzero_pd();
        t = now();
        for (long k = 0; k < n; k += 2) {
            __asm__ volatile("" : "+r"(p));
            a = _mm512_add_pd(a, _mm512_set_pd(table[p[7]], table[p[6]], table[p[5]], table[p[4]],
                                               table[p[3]], table[p[2]], table[p[1]], table[p[0]]));
            b = _mm512_add_pd(b, _mm512_set_pd(table[p[7] + 1], table[p[6] + 1], table[p[5] + 1],
                                               table[p[4] + 1], table[p[3] + 1], table[p[2] + 1],
                                               table[p[1] + 1], table[p[0] + 1]));
        }
        printf("loads, inserted:     %.2f ns per 8 doubles (%g)\n", (now() - t) / n * 1e9,
               _mm512_reduce_add_pd(_mm512_add_pd(a, b)));
        a = b = _mm512_setzero_pd();
        t = now();
        for (long k = 0; k < n; k += 2) {
            __asm__ volatile("" : "+r"(p));
            a = _mm512_add_pd(a, broadcast_lanes(table, p));
            b = _mm512_add_pd(b, broadcast_lanes(table + 1, p));
        }
        printf("loads, broadcast:    %.2f ns per 8 doubles (%g)\n", (now() - t) / n * 1e9,
               _mm512_reduce_add_pd(_mm512_add_pd(a, b)));
    }
    return 0;
}
