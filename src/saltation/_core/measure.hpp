// Running sums of the measured quantities, accumulated inside advance() and
// read out (then reset) by Python once per output interval. SI §S2, S4, S6.
#pragma once
#include <cstdint>
#include <vector>

namespace saltation {

struct MeasureParams {
    int sample_period = 10;     // steps between scalar samples (Q, airborne, forces)
    int profile_period = 100;   // steps between profile samples
    double profile_dz = 1e-4;   // m, bin height of the profiles (from z = 0)
    double hop_min_vz2_over_gd = 6.0;  // hops: lift-off v_z >= sqrt(6 g d) (SI §S4)
};

// Sums since the last reset. Scalars are sums over `samples`, profiles over
// `profile_samples`.
struct Accumulators {
    int64_t samples = 0;
    double flux = 0.0;            // sum of Q = sum_i m_i v_x,i / A (SI Eq. 8), kg/(m s)
    double flux2 = 0.0;           // sum of Q^2
    double airborne_mass = 0.0;   // sum of airborne mass per area, kg/m^2
    double airborne_count = 0.0;  // sum of airborne grain count
    double drag_x = 0.0;          // sum of total drag x-force on mobile grains, N
    double ground_x = 0.0;        // sum of x-force of floor and frozen grains on mobile grains, N
    double fluid_stress_bed = 0.0;  // sum of rho_f u_tau(h0)^2, Pa
    double tau_p_bed = 0.0;       // sum of tau_p(h0), Pa

    int64_t profile_samples = 0;
    std::vector<double> solid_volume;  // sum of grain volume per bin, m^3
    std::vector<double> mass;          // sum of grain mass per bin, kg
    std::vector<double> momentum_x;    // sum of m v_x per bin, kg m/s
    std::vector<double> wind_u;        // sum of u(z) at bin centres, m/s
    std::vector<double> tau_p;         // sum of tau_p(z) at bin centres, Pa

    // Completed hops, 7 numbers each: lift-off time (s), u_up, v_up, u_down,
    // v_down (m/s), horizontal hop length (m), diameter (m).
    std::vector<double> hops;

    void resize(int bins) {
        solid_volume.assign(bins, 0.0);
        mass.assign(bins, 0.0);
        momentum_x.assign(bins, 0.0);
        wind_u.assign(bins, 0.0);
        tau_p.assign(bins, 0.0);
    }
    void reset() {
        const int bins = (int)mass.size();
        *this = Accumulators();
        resize(bins);
    }
};

}  // namespace saltation
