/* What one core of this machine streams from each level of its caches:
 * the probe behind "the big bed does not fit in L2" in
 * docs/benchmarks/README.md (Session 10, what is left).
 *
 *   gcc -O3 -march=native benchmarks/cache_bandwidth.c -o /tmp/cache_bandwidth
 *   taskset -c 0 /tmp/cache_bandwidth
 *
 * A read-modify-write sweep a[i] = a[i] * c + 0.5 over one array of each
 * size, repeated to ~4 GB of traffic, prints GB/s of reads plus writes.
 * Sizes that fit in the core's L2 (2 MiB here: bench_dem's 3 000-grain
 * state, 1.6 MB) run at L2 speed, larger ones (the 30 000-grain state,
 * 16 MB) at L3 speed. */
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

static double seconds(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

int main(void) {
    const size_t sizes_kib[] = {256, 1024, 1536, 3072, 8192, 16384, 65536};
    for (size_t s = 0; s < sizeof sizes_kib / sizeof *sizes_kib; ++s) {
        const size_t n = sizes_kib[s] * 1024 / sizeof(double);
        double* a = malloc(n * sizeof *a);
        for (size_t i = 0; i < n; ++i) a[i] = 1.0;
        size_t repeats = (size_t)(4e9 / (n * sizeof *a));
        if (repeats < 3) repeats = 3;
        const double t0 = seconds();
        for (size_t r = 0; r < repeats; ++r)
            for (size_t i = 0; i < n; ++i) a[i] = a[i] * 1.0000001 + 0.5;
        const double dt = seconds() - t0;
        double check = 0.0;  /* keeps the sweeps from being optimised away */
        for (size_t i = 0; i < n; i += 97) check += a[i];
        printf("%6zu KiB: %6.1f GB/s read + write (check %g)\n", sizes_kib[s],
               2.0 * repeats * n * sizeof *a / dt / 1e9, check > 0 ? 1.0 : 0.0);
        free(a);
    }
    return 0;
}
