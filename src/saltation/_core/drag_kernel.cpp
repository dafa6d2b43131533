#include "drag_kernel.hpp"

#include "pair_kernel.hpp"  // SALTATION_CLONES
#include "wind.hpp"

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
