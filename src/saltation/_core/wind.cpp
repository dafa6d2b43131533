#include "wind.hpp"

#include <algorithm>
#include <stdexcept>

#ifdef _OPENMP
#include <omp.h>
#endif

namespace saltation {

void Wind::configure(const WindParams& params, double lx, double ly, double lz) {
    p = params;
    if (p.enabled) {
        if (!(p.dz > 0.0)) throw std::invalid_argument("wind.dz must be > 0");
        if (!(p.z0 > 0.0)) throw std::invalid_argument("wind.z0 must be > 0");
        if (!(p.ustar >= 0.0)) throw std::invalid_argument("wind.ustar must be >= 0");
        if (p.feedback_period < 1) throw std::invalid_argument("wind.feedback_period must be >= 1");
        if (!(p.relaxation_time >= 0.0))
            throw std::invalid_argument("wind.relaxation_time must be >= 0");
        if (p.bed_height_period < 1)
            throw std::invalid_argument("wind.bed_height_period must be >= 1");
    }
    area = lx * ly;
    lz_ = lz;
    const int k = std::max(1, (int)std::ceil(lz / p.dz));
    u_node.assign(k + 1, 0.0);
    u_tau_cell.assign(k, p.ustar);
    tau_p_node.assign(k + 1, 0.0);
    log_ratio.resize(k);
    for (int c = 0; c < k; ++c) log_ratio[c] = std::log(((c + 1) * p.dz + p.z0) / (c * p.dz + p.z0));
#ifdef _OPENMP
    hist_threads = omp_get_max_threads();
#else
    hist_threads = 1;
#endif
    drag_hist.assign((size_t)hist_threads * k, 0.0);
    reset_profile();
}

void Wind::reset_profile() {
    std::fill(tau_p_node.begin(), tau_p_node.end(), 0.0);
    integrate_profile();
}

void Wind::reduce_drag_histogram(double weight) {
    const int k = cells();
    // Cumulative sum from the top: grains in cells >= k lie above node k.
    double acc = 0.0;
    tau_p_node[k] = 0.0;
    for (int c = k - 1; c >= 0; --c) {
        double s = 0.0;
        for (int t = 0; t < hist_threads; ++t) s += drag_hist[(size_t)t * k + c];
        acc += s;
        tau_p_node[c] += weight * (acc / area - tau_p_node[c]);  // Eq. 4, relaxed
    }
}

void Wind::integrate_profile() {
    const int k = cells();
    const double tau = p.rho_f * p.ustar * p.ustar;
    u_node[0] = 0.0;
    for (int c = 0; c < k; ++c) {
        // Eq. 3: u_tau = u* sqrt(max(0, 1 - tau_p / (rho_f u*^2))).
        double ut = 0.0;
        if (tau > 0.0) {
            const double tp = 0.5 * (tau_p_node[c] + tau_p_node[c + 1]);
            ut = p.ustar * std::sqrt(std::max(0.0, 1.0 - tp / tau));
        }
        u_tau_cell[c] = ut;
        // du/dz = u_tau / (kappa (z - h0 + z0)), exact within the cell.
        u_node[c + 1] = u_node[c] + ut / p.kappa * log_ratio[c];
    }
}

}  // namespace saltation
