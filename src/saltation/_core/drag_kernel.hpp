// The Eq. 1 drag factors of many grains as one vectorised loop (the
// multiply-only cube root of wind.hpp makes it vectorisable).
#pragma once

namespace saltation {

struct DragFactorArgs {
    const double *a, *k;          // per-grain drag coefficients (wind.hpp, DragCoefficients)
    const double *rx, *vy, *vz;   // velocity relative to the wind (m/s)
    double* factor;               // k C_d |v_r| (kg/s); the force is -factor v_r
};

// Grains [i0, i1).
void drag_factors(const DragFactorArgs& d, int i0, int i1);

}  // namespace saltation
