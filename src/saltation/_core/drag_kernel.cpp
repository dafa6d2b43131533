#include "drag_kernel.hpp"

#include "wind.hpp"

// Compiled for AVX-512, AVX2 and baseline x86-64, and one is chosen when the
// library loads (GCC function multi-versioning); other compilers build the
// baseline only.
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
#define SALTATION_CLONES __attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
#else
#define SALTATION_CLONES
#endif

namespace saltation {

SALTATION_CLONES
void drag_factors(const DragFactorArgs& d, int i0, int i1) {
    const double *__restrict a = d.a, *__restrict k = d.k;
    const double *__restrict rx = d.rx, *__restrict vy = d.vy, *__restrict vz = d.vz;
    double* __restrict out = d.factor;
#pragma omp simd
    for (int i = i0; i < i1; ++i)
        out[i] = drag_factor({a[i], k[i]}, rx[i] * rx[i] + vy[i] * vy[i] + vz[i] * vz[i]);
}

}  // namespace saltation
