// The per-grain totals of a force pass without wind (System::sum_forces),
// 8 grains at a time with AVX-512 (grain_pass_avx512.cpp). Each grain's pair
// sums (its rows of the pair kernel, pair_kernel.hpp) plus gravity and the
// global viscous damping give its force and torque; the floor contact and
// hop tracking stay scalar, called back into System for the few grains that
// need them. The operations are System::sum_forces<false>'s, in the same
// order, and the file is compiled without fused multiply-adds, so the
// result is bit for bit the scalar one.
#pragma once
#include <cstdint>

#include "contact.hpp"

namespace saltation {

struct GrainPassArgs {
    // Grain state, SoA blocks (m, kg, m/s, rad/s, N, N m; 1/kg, 1/(kg m^2)).
    const double *z, *mass, *radius, *inv_mass, *inv_inertia;
    double *vx, *vy, *vz, *wx, *wy, *wz;
    double *fx, *fy, *fz, *tx, *ty, *tz;
    const uint8_t *frozen, *airborne;
    int32_t* contacts;
    double* floor_history;  // 3 per grain
    // The pair kernel's rows: partition p holds grains [lo[p], hi[p]) from rows[p] on.
    int partitions;
    double* const* rows;
    const int *lo, *hi;
    double gravity, viscous_damping;  // m/s^2, 1/s
    bool floor, update_history;
    double kick_h;  // s; 0: no second half kick and no hop tracking
    // Back into System: the floor contact of grain i at overlap (m), and its hop tracking.
    void* system;
    ContactForce (*floor_contact)(void* system, int i, double overlap, bool update_history);
    void (*track_hop)(void* system, int i);
};

// Grains [lo, hi); ground accumulates the x-force of the floor and of frozen
// partners on them, grain by grain (N).
void sum_forces_avx512(const GrainPassArgs& a, int lo, int hi, double& ground);

}  // namespace saltation
