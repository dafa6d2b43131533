// Per-grain passes 8 grains at a time with AVX-512 (grain_pass_avx512.cpp),
// or 4 at a time with AVX2 (grain_pass_avx2.cpp):
// the first half kick and the drift, and the per-grain totals of a force
// pass (System::sum_forces: each grain's pair sums, its rows of the pair
// kernel, plus gravity, viscous damping, the floor and the wind's drag give
// its force and torque). Hop tracking stays scalar, called back into System
// for the few grains that need it. The operations are the scalar passes', in
// the same order, and the file is compiled without fused multiply-adds, so
// the result is bit for bit the scalar one.
#pragma once
#include <cstdint>
#include <cstdlib>

#include "contact.hpp"

namespace saltation {

// cbrt_nonneg (wind.hpp) of each lane of V, a GCC vector of doubles whose
// bits are the vector U of unsigned 64-bit integers, its operations in its
// order: the vector passes' drag (grain_pass_avx512.cpp, grain_pass_avx2.cpp).
// In parts, for a caller that runs them in loops of their own: the seed of
// r = x^(-1/3), a Newton step on r (kCbrtSteps of them), then x r^2.
constexpr int kCbrtSteps = 4;
template <class V, class U>
SALTATION_INLINE V inv_cbrt_seed_lanes(V x) {
    const U b = (U)x;
    U third = (b >> 2) + (b >> 4);
    for (int s = 4; s <= 32; s *= 2) third += third >> s;
    return (V)(0x553EF0FF289DD796ULL - third);
}
template <class V>
SALTATION_INLINE V inv_cbrt_step_lanes(V x, V r) {
    const V xr = x * r, r2 = r * r, r3 = r * (1.0 / 3.0);
    return r3 * (4.0 - xr * r2);
}
template <class V, class U>
SALTATION_INLINE V cbrt_nonneg_lanes(V x) {
    V r = inv_cbrt_seed_lanes<V, U>(x);
    for (int step = 0; step < kCbrtSteps; ++step) r = inv_cbrt_step_lanes(x, r);
    return x * r * r;
}

// The first half kick and the drift (System::kick_range, drift_range), 8
// grains at a time: v += h F / m, w += h T / I, then x += dt v for mobile
// grains, with the periodic wrap in x and y and the specular top wall.
struct KickDriftArgs {
    double *x, *y, *z, *vx, *vy, *vz, *wx, *wy, *wz;
    const double *fx, *fy, *fz, *tx, *ty, *tz;  // N, N m
    const double *inv_mass, *inv_inertia, *radius;
    const uint8_t* frozen;
    int32_t* image_x;
    // Positions at the last list build, or null. They follow the grain's
    // periodic wraps (x - L and ref_x - L together), so that the position
    // less the reference is the displacement, with no minimum image.
    double *ref_x, *ref_y;
    const double* ref_z;
    const double* half_skin;              // of each grain at the last list build (m)
    double half_dt, dt, lx, ly, lz;
    bool top_wall;
    bool exact;  // return the largest excess (System::excess), else the largest squared speed
};

// The wind's drag (Eq. 1) on each grain: its wind cell (Wind::cell_of), u
// there, v_x - u and the drag factor (drag_factor).
struct DragArgs {
    const double *a, *k;  // drag coefficients per grain (DragCoefficients)
    double h0, dz;        // m: the bed height and the wind grid's spacing (Wind)
    int cells;            // of the wind grid
    // Back into System: u (m/s) at height z (m) in cell c >= 0 (Wind::velocity_in).
    const void* system;
    double (*velocity)(const void* system, double z, int cell);
};

constexpr int kMaxRowPartitions = 4;  // NeighborList::kPartitions (system.cpp checks)

struct GrainPassArgs {
    // Grain state, SoA blocks (m, kg, m/s, rad/s, N, N m; 1/kg, 1/(kg m^2)).
    const double *z, *mass, *radius, *inv_mass, *inv_inertia;
    double *vx, *vy, *vz, *wx, *wy, *wz;
    double *fx, *fy, *fz, *tx, *ty, *tz;
    const uint8_t *frozen, *airborne;
    int32_t* contacts;
    double* floor_history;  // 3 per grain
    // The pair kernel's rows: partition p holds grains [lo[p], hi[p]) from rows[p] on.
    int partitions;  // at most kMaxRowPartitions
    double* const* rows;
    const int *lo, *hi;
    double gravity, viscous_damping;  // m/s^2, 1/s
    bool floor, update_history;
    double kick_h;  // s; 0: no second half kick and no hop tracking
    // Then also the next step's first half kick (with kick_h) and, with
    // drift, its drift, so that the next step starts with its force pass. The forces and
    // torques are then not stored: only that kick would read them, and the
    // next pass, which has kick_next false before anything else reads them
    // (a measurement, the end of System::advance), stores its own.
    bool kick_next;
    // The drift (its kick fields unused), or null: none. With kick_next,
    // each grain drifts right after that kick, as kick_drift_avx512 would
    // drift it, and the pass returns what that would (drift_max).
    const KickDriftArgs* drift;
    // The wind, or null: none. The pass computes each grain's drag as
    // System::prepare_drag and drag_factors do (Eq. 1).
    const DragArgs* wind;
    // The floor contact (System::floor_contact): the contact law's constants,
    // the history increment's time step (s; 0: not advanced), and the
    // damping, of m_eff = the grain's mass.
    double kn, kt, mu, floor_dt;
    DampingLaw damping;
    // Back into System: hop tracking of grain i, and (the 4-wide pass) the
    // floor contact of grain i at overlap (m), System::floor_contact.
    void* system;
    void (*track_hop)(void* system, int i);
    ContactForce (*floor_contact)(void* system, int i, double overlap, bool update_history);
};

// Grains [lo, hi): returns what System::drift_range returns.
#ifdef SALTATION_AVX512_KERNEL
double kick_drift_avx512(const KickDriftArgs& a, int lo, int hi);
#else
inline double kick_drift_avx512(const KickDriftArgs&, int, int) { std::abort(); }
#endif

// The drag to bin for the wind's feedback (Eq. 4): the wind cell and x-drag
// (N) of each mobile grain above h0, in grain order, and how many.
struct DragBins {
    int32_t* cell;
    double* dx;
    int count;
};

// The x-drag on the grains and the x-force of the floor and of frozen
// partners on them (N), summed per block of kSumBlock grains (block b: grains
// [b kSumBlock, (b + 1) kSumBlock)), each as 8 partial sums (grain i in sum
// i % 8) added in order at the block's end. The threads' shares of the grains
// are whole blocks, so the blocks' sums, added in block order, do not depend
// on the thread count.
constexpr int kSumBlock = 64;
struct BlockSums {
    double *drag, *ground;  // one per block
};

// Grains [lo, hi) (lo a multiple of kSumBlock; hi too, or the last grain):
// their blocks' sums to sums; with bins (feedback steps), each grain's drag
// to bin is appended there; with a.drift, drift_max is set to the drift's
// result (else left alone). Returns the highest wind cell of a grain (-1:
// none, or no wind), as System::prepare_drag.
#ifdef SALTATION_AVX512_KERNEL
int sum_forces_avx512(const GrainPassArgs& a, int lo, int hi, DragBins* bins, const BlockSums& sums,
                      double& drift_max);
#else  // not built here (CMakeLists.txt); vector_grain_pass() is false, so never called
inline int sum_forces_avx512(const GrainPassArgs&, int, int, DragBins*, const BlockSums&, double&) {
    std::abort();
}
#endif

// The same 4 grains at a time with AVX2 (grain_pass_avx2.cpp), its floor
// contacts and hop tracking called back one grain at a time.
#ifdef SALTATION_AVX2_KERNEL
int sum_forces_avx2(const GrainPassArgs& a, int lo, int hi, DragBins* bins, const BlockSums& sums,
                    double& drift_max);
double kick_drift_avx2(const KickDriftArgs& a, int lo, int hi);
#else  // not built here; grain_pass_width() is never 4, so never called
inline int sum_forces_avx2(const GrainPassArgs&, int, int, DragBins*, const BlockSums&, double&) {
    std::abort();
}
inline double kick_drift_avx2(const KickDriftArgs&, int, int) { std::abort(); }
#endif

}  // namespace saltation
