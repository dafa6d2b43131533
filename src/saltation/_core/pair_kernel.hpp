// The pair-contact kernel: the contact law (contact.hpp) over a range of
// neighbour-list entries, accumulated straight into per-grain rows.
//
// Each entry k (grain i = owner[k], partner j = index[k]) adds its force on i
// and n x F_t to row i and the opposite force (Newton III) and the same
// n x F_t to row j, in the order of k. The entries are split into
// NeighborList::kPartitions fixed partitions, each with rows of its own, and a
// grain's total is the sum of its partition rows in partition order: no two
// threads ever write one row, and the result does not depend on the thread
// count.
#pragma once
#include <cstdint>

#include <string>
#include <vector>

namespace saltation {

// One row per grain and partition (doubles): F_x, F_y, F_z on the grain (N);
// the sum of n x F_t over its contacts (N; the torque is -R times it, SI Eq. 6);
// the number of overlapping pairs; and the x-force from pairs with a frozen
// partner (N, the ground's share of the grain-bed stress).
constexpr int kRowWidth = 8;
enum RowSlot { kRowFx, kRowFy, kRowFz, kRowNx, kRowNy, kRowNz, kRowContacts, kRowGroundFx };

struct PairKernelArgs {
    // Grain state, SoA (m, m/s, rad/s, m).
    const double *x, *y, *z, *vx, *vy, *vz, *wx, *wy, *wz, *radius;
    // Neighbour list entries.
    const int32_t *owner, *index;
    const uint8_t* to_frozen;  // 1 where the partner is frozen (3 bytes of padding at the end)
    const double* pair_coef;   // c_n (restitution mode) or m_eff (LAMMPS mode) per entry
    int64_t entries;           // block stride of the history arrays
    double lx, ly;             // periodic box lengths (m)
    double kn, kt, mu;
    // Damping per entry: c_n = cn_scale * pair_coef, c_t = ct_scale * pair_coef.
    double cn_scale, ct_scale;
    double dt;                 // history increment v_t dt; 0 leaves it unadvanced
    const double* history_in;  // 3 blocks of `entries`
    double* history_out;       // may equal history_in (updated in place)
    // Grains: prefetch_ahead grains past each owner, the grain state and
    // the rows are prefetched (0: not), for beds whose state does not stay
    // in cache from one step to the next (System::compute_forces).
    int grains, prefetch_ahead;
    // At the first entry of each vector of entries (pair_forces), 1 if a
    // pair of the vector slid at its last evaluation, else 0: read and
    // updated by a kernel that expects vectors to slide as they did
    // (kPredictsSliding, pair_kernel_loop.hpp), one byte per entry.
    uint8_t* slid;
};

// Evaluate entries [k0, k1) and add them to `rows`, which holds only this
// range's sums: kRowWidth doubles per grain, from grain `first` on, 64-byte
// aligned. Returns the number of overlapping pairs.
int64_t pair_forces(const PairKernelArgs& a, int64_t k0, int64_t k1, double* rows, int first);

// The same in two passes, for lists where many pairs do not overlap (a
// saltating bed): pair_overlaps writes the overlapping entries of [k0, k1)
// to `out`, in order, clears the history of the others, and returns their
// number; pair_forces_listed then evaluates just those `count` entries. The
// result is that of pair_forces: a pair that does not overlap adds nothing.
// To the bit in the scalar kernel; to rounding in the AVX2 and AVX-512 ones,
// whose files are compiled with fused multiply-adds, which GCC may fuse
// differently in the two loops (5.9e-18 N apart on a saltating bed).
int64_t pair_overlaps(const PairKernelArgs& a, int64_t k0, int64_t k1, int32_t* out);
void pair_forces_listed(const PairKernelArgs& a, const int32_t* list, int64_t count, double* rows,
                        int first);

// One instruction-set variant of the three functions above.
struct PairKernelFunctions {
    int64_t (*range)(const PairKernelArgs&, int64_t, int64_t, double*, int);
    int64_t (*overlaps)(const PairKernelArgs&, int64_t, int64_t, int32_t*);
    void (*listed)(const PairKernelArgs&, const int32_t*, int64_t, double*, int);
};

// The kernel is built for several instruction sets, which give the same forces
// to rounding: "avx512" (8 entries at a time), "avx2" (4) and "scalar" (1).
// "avx512_loads" and "avx2_loads" are "avx512" and "avx2" with the partners'
// data read by scalar loads in place of gather instructions, to the bit the
// same. The widest this CPU runs is used, of its two forms the one that
// runs a small packed bed faster at start-up (kernel_form_times),
// unless another is chosen (for tests and benchmarks; "" goes back to that
// default); the choice holds for the whole process. With either AVX-512 form the
// first half kick and drift, the per-grain totals (grain_pass.hpp) and the
// neighbour search's candidate test (neighbor_search.hpp) run 8 at a time too,
// with either AVX2 form 4 at a time.
std::vector<std::string> pair_kernel_variants();  // those this CPU can run, widest first
std::string pair_kernel_variant();
void set_pair_kernel_variant(const std::string& name);  // std::invalid_argument if not runnable
// ns per entry of an ISA's two forms ("avx512" or "avx2": with gathers and
// with loads) on the start-up probe's small packed bed (pair_kernel.cpp),
// the figures that choose between them. std::invalid_argument unless isa is
// one of those two and runs here.
struct KernelFormTimes {
    double gather_ns, loads_ns;
};
KernelFormTimes kernel_form_times(const std::string& isa);
// Whether those passes run 8 at a time: with an AVX-512 variant unless
// switched off (for the test that compares them with the scalar ones).
bool vector_grain_pass();
void set_vector_grain_pass(bool on);
// The grains the kick and drift and the per-grain totals take at a time, and
// the slots the neighbour search's candidate test takes: 8 with an AVX-512
// variant, 4 with an AVX2 one (grain_pass.hpp, neighbor_search.hpp), 1 with
// the scalar one or when switched off.
int grain_pass_width();

}  // namespace saltation
