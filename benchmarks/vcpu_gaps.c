/* How often this machine takes a vCPU away from a busy thread, and what that
 * costs a step whose threads meet at a barrier: the limit on the 2-thread
 * rows of docs/benchmarks/README.md (item 19).
 *
 *   gcc -O2 -fopenmp benchmarks/vcpu_gaps.c -o /tmp/vcpu_gaps
 *   OMP_NUM_THREADS=1 /tmp/vcpu_gaps && OMP_NUM_THREADS=2 /tmp/vcpu_gaps
 *
 * gaps: each thread reads the time stamp counter in a tight loop for 2 s
 *       and counts the intervals between two reads longer than 5 us (the
 *       thread was not running), with the share of the 2 s they took.
 * steps: each thread spins until a deadline W us after the step began
 *       (the same work on both threads), then they meet at the region's
 *       end, as a force pass does; the step time less W is what the
 *       meeting cost (fork, join and the wait for a thread that was not
 *       running).
 * The TSC rate is measured against CLOCK_MONOTONIC. */
#include <omp.h>
#include <stdio.h>
#include <time.h>
#include <x86intrin.h>

static double tsc_per_us(void) {
    struct timespec a, b;
    clock_gettime(CLOCK_MONOTONIC, &a);
    const unsigned long long t0 = __rdtsc();
    do clock_gettime(CLOCK_MONOTONIC, &b);
    while ((b.tv_sec - a.tv_sec) * 1e6 + (b.tv_nsec - a.tv_nsec) / 1e3 < 2e5);
    return (__rdtsc() - t0) / ((b.tv_sec - a.tv_sec) * 1e6 + (b.tv_nsec - a.tv_nsec) / 1e3);
}

int main(void) {
    const double hz = tsc_per_us();  /* TSC ticks per us */
#pragma omp parallel
    {
        const unsigned long long start = __rdtsc(), end = start + (unsigned long long)(2e6 * hz);
        unsigned long long prev = start, lost = 0;
        long gaps = 0, long_gaps = 0;
        for (;;) {
            const unsigned long long t = __rdtsc(), g = t - prev;
            prev = t;
            if (g > 5 * hz) {
                ++gaps;
                lost += g;
                if (g > 100 * hz) ++long_gaps;
            }
            if (t > end) break;
        }
#pragma omp critical
        printf("gaps: thread %d of %d: %ld gaps > 5 us (%ld > 100 us), %.1f %% of 2 s\n",
               omp_get_thread_num(), omp_get_num_threads(), gaps, long_gaps,
               100.0 * lost / (prev - start));
    }
    for (int w = 0; w <= 80; w += 40) {
        const int steps = 5000;
        const unsigned long long t0 = __rdtsc();
        for (int s = 0; s < steps; ++s) {
            const unsigned long long step_start = __rdtsc();
#pragma omp parallel
            {
                while (__rdtsc() < step_start + (unsigned long long)(w * hz)) {
                }
            }
        }
        const double per = (__rdtsc() - t0) / hz / steps;
        printf("steps: %d thread(s), %2d us of work: %.2f us per step, %.2f us more\n",
               omp_get_max_threads(), w, per, per - w);
    }
    return 0;
}
