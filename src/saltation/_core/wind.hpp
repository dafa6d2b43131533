// The wind: Cheng drag (Eq. 1), log profile (Eq. 2) and the grain-borne shear
// stress feedback (Eqs 3-4), on a vertical grid anchored at the bed height h0.
// DESIGN §2.4.
#pragma once
#include <cmath>
#include <cstdint>
#include <cstring>
#include <vector>

#include "contact.hpp"  // SALTATION_INLINE

namespace saltation {

struct WindParams {
    bool enabled = false;
    bool feedback = true;        // false: the profile is held at Eq. 2
    double ustar = 0.0;          // m/s
    double rho_f = 1.225;        // kg/m^3
    double mu_f = 1.8702e-5;     // kg/(m s)
    double kappa = 0.4;
    double z0 = 2e-4 / 30.0;     // m, d_m / 30
    double dz = 1e-4;            // m, vertical grid spacing of the profile
    int feedback_period = 1;     // steps between profile updates
    // Time constant (s) over which tau_p follows the instantaneous grain drag:
    // tau_p += (feedback_period dt / relaxation_time) (tau_p,inst - tau_p).
    // 0 updates tau_p to the instantaneous value (the paper's literal scheme),
    // which oscillates with growing amplitude once the grain-borne stress nears
    // rho_f u*^2 (the explicit loop gain exceeds 1); see docs/wind.md.
    double relaxation_time = 1e-3;
    int bed_height_period = 1000;  // steps between h0 evaluations
    double slow_fraction = 0.1;    // h0: grains slower than this x u* (Carneiro et al. 2011)
    double bed_solid_fraction = 0.1;  // h0: slow-grain solid fraction that marks the surface
    double h0_bin = 1e-4;            // m, bin height for the h0 evaluation
};

// Drag coefficients of one grain of diameter d: F = -k (a + |v_r|^(2/3))^(3/2) v_r
// is Eq. 1 with Cheng's C_d = [(32/Re)^(2/3) + 1]^(3/2) rewritten so that it
// stays finite as |v_r| -> 0:  C_d |v_r| = (a + |v_r|^(2/3))^(3/2),
// a = (32 mu_f / (rho_f d))^(2/3), k = pi d^2 rho_f / 8.
struct DragCoefficients {
    double a, k;
};
inline DragCoefficients drag_coefficients(double d, double rho_f, double mu_f) {
    const double s = 32.0 * mu_f / (rho_f * d);
    return {std::cbrt(s * s), M_PI * d * d * rho_f / 8.0};
}
// x^(1/3) for x >= 0 with multiplies and adds only, so that a loop over
// grains vectorises (libm's cbrt does not): r = x^(-1/3) from a bit-level
// seed, b/3 taken as b (1/4 + 1/16)(1 + 2^-4)(1 + 2^-8)(1 + 2^-16)(1 + 2^-32)
// (largest seed error 3.4 %), then four Newton steps r <- (r/3)(4 - (x r) r^2),
// whose first three products are independent, and x^(1/3) = x r^2.
// Largest error measured against libm over 1e-300..1e300 and 0..10: 7 ulp
// (8.9e-16 relative); 0 -> 0. The series b/4 + b/16 + ... + b/4^11 and the
// step r (4 - x r r r)/3, a chain of six products, are as accurate and
// slower (docs/benchmarks/README.md, item 19).
SALTATION_INLINE double cbrt_nonneg(double x) {
    uint64_t b;
    std::memcpy(&b, &x, sizeof b);
    uint64_t third = (b >> 2) + (b >> 4);
    // Written out: as a loop, GCC 12 vectorises neither it nor drag_factors' loop over grains.
    third += third >> 4;
    third += third >> 8;
    third += third >> 16;
    third += third >> 32;
    b = 0x553EF0FF289DD796ULL - third;
    double r;
    std::memcpy(&r, &b, sizeof r);
    for (int step = 0; step < 4; ++step) {
        const double xr = x * r, r2 = r * r, r3 = r * (1.0 / 3.0);
        r = r3 * (4.0 - xr * r2);
    }
    return x * r * r;
}

// Magnitude factor k C_d |v_r| (kg/s); the force is minus this times v_r.
SALTATION_INLINE double drag_factor(const DragCoefficients& c, double vr2) {
    const double s = c.a + cbrt_nonneg(vr2);
    return c.k * s * std::sqrt(s);
}

class Wind {
public:
    WindParams p;
    double h0 = 0.0;           // bed height (m)
    double area = 1.0;         // Lx Ly (m^2)
    double ground_height = 0.0;  // lowest admissible h0: rigid surface height (m)
    // Grid: node k at z_k = h0 + k dz, k = 0..K; u at nodes; u_tau per cell.
    std::vector<double> u_node, u_tau_cell, tau_p_node;
    // ln((z_{k+1} - h0 + z0) / (z_k - h0 + z0)) per cell: fixed, as the grid moves with h0.
    std::vector<double> log_ratio;
    // The drag x-force (N) by cell of the last feedback step (reduced into
    // tau_p_node), summed in grain order, whatever the thread count.
    std::vector<double> drag_hist;
    // The highest cell of a grain in that step (-1: none); drag_hist is zero above.
    int hist_top = -1;

    void configure(const WindParams& params, double lx, double ly, double lz);
    int cells() const { return (int)u_tau_cell.size(); }

    // Eq. 2, or the integrated profile of Eqs 3-4 when feedback has run.
    inline double velocity(double z) const { return velocity_in(z, cell_of(z)); }
    // The same at height z in its cell k = cell_of(z), for a caller that has k.
    inline double velocity_in(double z, int k) const {
        if (k < 0) return 0.0;
        const double zr = z - h0;
        const double zk = k * p.dz;
        return node_u(k) + u_tau_cell[k] / p.kappa * std::log((zr + p.z0) / (zk + p.z0));
    }
    // u at node k (m/s). integrate_profile() stores u_node only up to a few
    // cells above the highest grain and the highest nonzero tau_p; above,
    // where tau_p = 0 and u_tau = u*, u is continued here from the last
    // stored node by the same sums, so it is the same to the bit.
    inline double node_u(int k) const {
        if (k < stored_nodes_) return u_node[k];
        double u = u_node[stored_nodes_ - 1];
        for (int c = stored_nodes_ - 1; c < k; ++c) u = u + free_slope_ * log_ratio[c];
        return u;
    }
    // Store u_node at every node (before reading u_node itself).
    void complete_profile();
    // Cell holding height z (-1 below h0; the top cell for z above the grid).
    inline int cell_of(double z) const {
        const double zr = z - h0;
        if (!(zr > 0.0)) return -1;
        const double k = zr / p.dz;
        return k < cells() ? (int)k : cells() - 1;
    }

    // Recompute u_node from tau_p_node (Eqs 3-4), integrating the log exactly
    // within each cell with u_tau at the cell's mean tau_p.
    void integrate_profile();
    // Move tau_p_node towards the drag histogram (Eq. 4): tau_p(z_k) = sum
    // over cells >= k of F_x / A, blended with weight in (0, 1].
    void reduce_drag_histogram(double weight);
    // The undisturbed log law (Eq. 2): tau_p = 0 everywhere.
    void reset_profile();
    // Prescribe tau_p_node (Pa, one value per node) and integrate Eqs 3-4.
    void set_tau_p(const double* tau);

private:
    double lz_ = 0.0;
    int tau_top_ = -1;         // tau_p_node is zero above this node
    int u_tau_top_ = -1;       // u_tau_cell is u* (or 0 if u* = 0) above this cell
    int stored_nodes_ = 1;     // u_node holds u at nodes [0, stored_nodes_)
    double free_slope_ = 0.0;  // u_tau / kappa where tau_p = 0 (m/s)
    // Cells stored above the highest grain: grains move less than a cell in
    // a step, so prepare_drag seldom continues the profile (node_u).
    static constexpr int kStoredMargin = 4;
    void find_tau_top();
};

}  // namespace saltation
