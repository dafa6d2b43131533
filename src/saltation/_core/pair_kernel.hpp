// The pair-contact kernel: the contact law (contact.hpp) over a range of
// neighbour-list entries, one entry per lane of a vectorised loop.
//
// Each entry k (grain i = owner[k], partner j = index[k]) writes the force on
// i and n x F_t to per-entry arrays; System then sums them per grain
// (own entries with +, reverse entries with -), so no two lanes or threads
// ever write the same grain and the result does not depend on the thread count.
#pragma once
#include <cstdint>

// A kernel marked SALTATION_CLONES is compiled for AVX-512, AVX2 and baseline
// x86-64, and one is chosen when the library loads (GCC function
// multi-versioning); other compilers build the baseline only.
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
#define SALTATION_CLONES __attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
#else
#define SALTATION_CLONES
#endif

namespace saltation {

struct PairKernelArgs {
    // Grain state, SoA (m, m/s, rad/s, m).
    const double *x, *y, *z, *vx, *vy, *vz, *wx, *wy, *wz, *radius;
    // Neighbour list entries.
    const int32_t *owner, *index;
    const double* pair_coef;  // c_n (restitution mode) or m_eff (LAMMPS mode) per entry
    int64_t entries;          // block stride of the history and output arrays
    double lx, ly;            // periodic box lengths (m)
    double kn, kt, mu;
    // Damping per entry: c_n = cn_scale * pair_coef, c_t = ct_scale * pair_coef.
    double cn_scale, ct_scale;
    double dt;                // history increment v_t dt; 0 leaves it unadvanced
    const double* history_in; // 3 blocks of `entries`
    double* history_out;      // may equal history_in (updated in place)
    double* out;              // 6 blocks of `entries`: F_x, F_y, F_z on the owner, (n x F_t)_x, _y, _z (N)
    int32_t* touching;        // 1 where the pair overlaps, else 0
};

// Evaluate entries [k0, k1).
void pair_forces(const PairKernelArgs& a, int64_t k0, int64_t k1);

}  // namespace saltation
