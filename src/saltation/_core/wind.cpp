#include "wind.hpp"

#include <algorithm>
#include <stdexcept>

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
    drag_hist.assign(k, 0.0);
    hist_top = -1;
    u_tau_top_ = k - 1;
    reset_profile();
}

void Wind::reset_profile() {
    std::fill(tau_p_node.begin(), tau_p_node.end(), 0.0);
    tau_top_ = -1;
    integrate_profile();
}

void Wind::set_tau_p(const double* tau) {
    std::copy(tau, tau + tau_p_node.size(), tau_p_node.begin());
    find_tau_top();
    integrate_profile();
}

void Wind::find_tau_top() {
    tau_top_ = (int)tau_p_node.size() - 1;
    while (tau_top_ >= 0 && tau_p_node[tau_top_] == 0.0) --tau_top_;
}

void Wind::reduce_drag_histogram(double weight) {
    const int k = cells();
    // Cumulative sum from the top: grains in cells >= k lie above node k.
    // Above the highest binned cell and the highest nonzero tau_p, every
    // term is zero and tau_p stays zero: the sum starts below them.
    const int top = std::max(tau_top_, hist_top);
    // Where the grains left, tau_p relaxes geometrically towards zero and
    // would take millions of steps to reach it, through subnormal numbers,
    // which are slow to compute with: in the quick start a grain that flew
    // to 159 d_m kept 312 cells integrated every step, and once 216-249 of
    // them were subnormal each step took 2-3 times as long. A |tau_p| below
    // 2^-56 rho_f u*^2 is set to zero: there 1 - tp/tau rounds to 1 in
    // Eq. 3, so u is that of tau_p = 0 to the bit.
    const double floor = std::ldexp(p.rho_f * p.ustar * p.ustar, -56);
    double acc = 0.0;
    tau_p_node[k] = 0.0;
    tau_top_ = -1;
    for (int c = std::min(top, k - 1); c >= 0; --c) {
        acc += drag_hist[c];
        tau_p_node[c] += weight * (acc / area - tau_p_node[c]);  // Eq. 4, relaxed
        if (std::fabs(tau_p_node[c]) < floor) tau_p_node[c] = 0.0;
        if (tau_top_ < 0 && tau_p_node[c] != 0.0) tau_top_ = c;
    }
}

void Wind::integrate_profile() {
    const int k = cells();
    const double tau = p.rho_f * p.ustar * p.ustar;
    free_slope_ = (tau > 0.0 ? p.ustar : 0.0) / p.kappa;
    // Cells up to the highest nonzero tau_p and a margin above the highest
    // grain; and those whose u_tau may still hold an earlier tau_p.
    const int last = std::min(k - 1, std::max({tau_top_, hist_top + kStoredMargin, u_tau_top_}));
    u_node[0] = 0.0;
    for (int c = 0; c <= last; ++c) {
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
    stored_nodes_ = last + 2;
    u_tau_top_ = tau_top_;  // above the node tau_top_, tp = 0 and u_tau is u* (or 0)
}

void Wind::complete_profile() {
    for (int c = stored_nodes_ - 1; c < cells(); ++c)  // as node_u continues it
        u_node[c + 1] = u_node[c] + free_slope_ * log_ratio[c];
    stored_nodes_ = cells() + 1;
}

}  // namespace saltation
