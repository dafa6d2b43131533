// Neighbour search: a cell grid in ~2N buckets feeding a Verlet list with a
// per-grain skin.
//
// Cells are boxes of side >= the widest pair reach of the grains that are
// not wide (build()), numbered along x, then y, then z; cell id modulo the
// bucket count picks the bucket, so memory and time scale with the number
// of grains, not with the box volume (a 1000 d tall box with grains in the
// bottom 2 % costs the same as a short one), and three cells along x are
// one range of buckets.
//
// The list is "half": mobile grain i lists its mobile neighbours j > i and all
// its frozen neighbours, so every pair is evaluated once. Frozen grains hold
// no list, so frozen-frozen pairs never appear (SI §S1.2).
//
// The skin is per grain: the list holds every pair whose references (where
// the grains were when the list was last renewed around them) are closer
// than (r_i + h_i) + (r_j + h_j), h the grain's half skin, so it holds
// every contact while each grain stands within its own h of its reference
// (an unlisted pair was more than h_i + h_j apart). A fast grain can then
// get room without lengthening the lists of the bed at rest around it;
// frozen grains never move and get h = 0. A build renews every reference; a
// local update (update_around) only those of the few grains that need it.
#pragma once
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "aligned.hpp"
#include "contact.hpp"  // SALTATION_INLINE

namespace saltation {

// The cell grid needs 3 cells across x and y (System checks it at
// construction against the largest skin, NeighborList::build at each build).
inline constexpr const char* kNarrowBoxMessage =
    "box: Lx and Ly must each be at least 3 x (largest grain diameter + min(skin, 0.1 x that "
    "diameter))";

struct Box {
    double lx, ly, lz;  // m; periodic in x and y
};

// Minimum-image separation along a periodic axis (antisymmetric in the sign
// of d), per lane of a lanes type (contact.hpp), and for one double.
template <class L>
SALTATION_INLINE typename L::T min_image_lanes(typename L::T d, double length) {
    const double half = 0.5 * length;
    return L::select(L::gt(d, L::splat(half)), d - length,
                     L::select(L::lt(d, L::splat(-half)), d + length, d));
}
SALTATION_INLINE double min_image(double d, double length) {
    return min_image_lanes<ScalarLanes>(d, length);
}

class NeighborList {
public:
    // CSR list: neighbours of grain i are index[start[i] .. start[i+1]).
    AlignedVector<int64_t> start;
    AlignedVector<int32_t> index;
    // Tangential history per list entry, carried across rebuilds; three blocks
    // (x, y, z) of entries() values each, so the pair kernel reads it contiguously.
    AlignedVector<double> history;
    // Per-entry pair coefficient filled by the owner after each build (System:
    // the normal damping c_n in restitution mode, m_eff in LAMMPS mode).
    AlignedVector<double> pair_coef;
    // Positions at the last build (SoA, 3N), for the skin criterion. They
    // follow their grains' periodic wraps in x and y (the drift moves both
    // by a box length), so that position - reference is the displacement.
    AlignedVector<double> ref_pos;
    // Half skin h of each grain at its reference (m).
    AlignedVector<double> half_skin;
    // The least room a mobile grain had left in its skin at the last
    // renewal of the list, the smallest h - |x - x_ref| (m; infinite if no
    // mobile grain): the smallest h after a build (set_half_skin), set by
    // System after an update (update_around).
    double skin_room = INFINITY;
    int64_t builds = 0;          // full builds (build())
    int64_t local_updates = 0;  // update_around()
    // An upper bound on how far any grain moved since the last renewal (m):
    // the sum over steps of dt max|v|, kept by System; infinite when unknown
    // (ref_pos set from outside). While it is below skin_room, no grain can
    // have left its skin.
    double moved_bound = INFINITY;
    // Derived from start and index by index_pairs(): the grain owning each
    // entry, whether its partner is frozen, and the entries split into
    // kPartitions fixed shares for the pair kernel (pair_kernel.hpp). A share
    // is the entries [k0, k1); its owners and partners lie in the grains
    // [lo, hi). The split depends on the list alone, never on the thread
    // count, so neither do the force totals; it also bounds the threads the
    // pair kernel can use.
    static constexpr int kPartitions = 4;
    // A grain is wide when its half skin exceeds this fraction of the
    // largest diameter: the cells fit the pairs of the others (build()).
    static constexpr double kWideHalfSkin = 0.05;
    struct Partition {
        int64_t k0 = 0, k1 = 0;
        int lo = 0, hi = 0;
    };
    AlignedVector<int32_t> owner;
    AlignedVector<uint8_t> to_frozen;
    AlignedVector<uint8_t> slid;  // PairKernelArgs::slid, cleared by index_pairs
    Partition partitions[kPartitions];

    int64_t entries() const { return (int64_t)index.size(); }
    // Fill owner, to_frozen and the partitions (after a build or a state load).
    void index_pairs(int n, const uint8_t* frozen);
    // Renumber the grains: grain i becomes grain slot[i] (slot: a permutation
    // of 0..n-1; frozen: the flags in the new numbering). Every pair keeps its
    // entry and its history, so the contacts go on as they were. A mobile
    // pair whose owner would be the higher index changes owner, and its
    // history its sign: it is the tangential spring of the owner relative to
    // the partner (contact.hpp). Entries of an owner end up sorted by partner.
    // ref_pos and half_skin follow their grains; call index_pairs after.
    void renumber(int n, const int32_t* slot, const uint8_t* frozen);
    // History as one row of 3 values per entry (the saved-state layout), and back.
    std::vector<double> history_rows() const;
    void set_history_rows(const double* rows);

    // Build from SoA positions pos (x block, y block, z block of n each) with
    // the half skins h (m, n values; see set_half_skin).
    void build(int n, const double* pos, const double* radius, const uint8_t* frozen,
               const Box& box, const double* h);
    // The list anew around the grains `moved` alone (mobile, in increasing
    // order), each of which gets its position pos (SoA) as reference and the
    // half skin h_moved[q] (m): their pairs are found again in the grid of
    // the last build against the references of all the others, and every
    // other entry is kept with its history. The list then holds exactly the
    // pairs whose references lie within (r_i + h_i) + (r_j + h_j), as after
    // a build with these references, so it holds every contact while each
    // grain stands within its h of its own reference, though the references
    // are no longer all of one step. Far cheaper than build() for a few
    // grains (docs/benchmarks/README.md, item 33). An owner's entries: its
    // kept ones in their order, then its new ones by partner. Returns the
    // new entries (their history 0; pair_coef left for the caller). Only
    // when can_update_locally(n).
    std::vector<int64_t> update_around(int n, const double* radius, const uint8_t* frozen, const Box& box,
                                       const double* pos, const std::vector<int32_t>& moved,
                                       const std::vector<double>& h_moved);
    bool can_update_locally(int n) const { return ref_pos.size() == 3 * (size_t)n && half_skin.size() == (size_t)n; }
    // Store the half skins h (m, n values) the list was built with; those of
    // frozen grains are stored as 0. Forgets the grid of the last build
    // (update_around).
    void set_half_skin(int n, const double* h, const uint8_t* frozen);
    // Move each reference more than half a box length from its grain's
    // position pos (SoA, 3n; a state saved before the references followed
    // the wraps) by a box length to the grain's side, as the drift would
    // have moved it.
    void bring_references_to_grains(int n, const double* pos, double lx, double ly);

    size_t memory_bytes() const;

private:
    // Cells of a build (build()): boxes cx x cy x cz, numbered along x, then
    // y, then z from iz = -1 (grains may dip slightly below the floor).
    struct Grid {
        int nx = 0, ny = 0;
        double lx = 0.0, ly = 0.0;            // the box (m)
        double cx = 0.0, cy = 0.0, cz = 0.0;  // cell sides (m)
        uint64_t mask = 0;                    // buckets - 1

        int64_t cell_id(int ix, int iy, int64_t iz) const { return (iz + 1) * (int64_t)nx * ny + (int64_t)iy * nx + ix; }
        void coords(int64_t id, int& ix, int& iy, int64_t& iz) const {  // cell_id inverted
            const int64_t plane = (int64_t)nx * ny;
            iz = id / plane - 1;
            const int64_t in_plane = id - (iz + 1) * plane;
            iy = (int)(in_plane / nx);
            ix = (int)(in_plane - (int64_t)iy * nx);
        }
        int64_t cell_at(double x, double y, double z) const {
            const int ix = std::min(nx - 1, std::max(0, (int)std::floor(x / cx)));
            const int iy = std::min(ny - 1, std::max(0, (int)std::floor(y / cy)));
            return cell_id(ix, iy, std::max<int64_t>(-1, (int64_t)std::floor(z / cz)));
        }
        // The same of a reference, which may lie a box length out (it
        // follows its grain's wraps, NeighborList::ref_pos): brought in first.
        int64_t cell_of_reference(double x, double y, double z) const {
            return cell_at(x - lx * std::floor(x / lx), y - ly * std::floor(y / ly), z);
        }
        // Cells of consecutive ids (along x) fall in consecutive buckets, so that
        // a row of three cells is one range of the bucket order; cells whose ids
        // differ by a multiple of the bucket count (far apart in z) share one.
        uint32_t bucket(int64_t id) const { return (uint32_t)((uint64_t)id & mask); }
        // visit(c) for each cell c up to k cells from cell id along each axis
        // (periodic in x and y, from iz = -1 up), each once.
        template <class Visit>
        void for_cells_around(int64_t id, int k, Visit&& visit) const;
    };
    // The pairs within reach of grain g's reference, (owner, partner) as in
    // the half list, appended to near, but for those with a grain of
    // `moved` below g (update_around).
    void add_pairs_around(int g, const double* radius, const uint8_t* frozen, const Box& box,
                          const std::vector<uint8_t>& moved,
                          std::vector<std::pair<int32_t, int32_t>>& near) const;
    // The cells of a build with these half skins: boxes of side >= cut,
    // twice the largest reach of a grain that is not wide (h <= h_wide).
    Grid grid_for(int n, const double* radius, const Box& box, double& h_wide, double& cut) const;
    // Every grain linked into grid g, of cells fit for reach cut / 2 (the grid's state below).
    void link_all(int n, const double* radius, const Grid& g, double cut);
    // Link grain i into the grid at its reference (reach r + h at most
    // cell_reach_), else into wide_; and back out.
    void link(int i, const double* radius);
    void unlink(int i);
    // The entries split into kPartitions shares (index_pairs).
    void find_partitions(int n);

    // The grid of the last build, kept for update_around: each grain whose
    // reach is at most cell_reach_ is linked into the bucket of its
    // reference's cell (bucket_head_, next_in_bucket_; cell_of_), the others
    // are listed in wide_ (cell_of_ kWideCell). Invalid (grid_valid_ false)
    // once the grains are renumbered or a list is loaded: update_around then
    // makes a grid of its own, which finds the same pairs.
    static constexpr int64_t kWideCell = INT64_MIN;
    Grid grid_;
    double cell_reach_ = 0.0;
    bool grid_valid_ = false;
    std::vector<int32_t> bucket_head_, next_in_bucket_, wide_;
    // update_around writes the list anew into these and swaps them in: kept
    // between updates, so that an update neither allocates nor faults in
    // fresh pages.
    AlignedVector<int64_t> spare_start_;
    AlignedVector<int32_t> spare_index_, spare_owner_;
    AlignedVector<double> spare_history_, spare_coef_;
    AlignedVector<uint8_t> spare_to_frozen_;
    // Scratch: the bucket table (kept between builds) and the previous list
    // (held during a build only).
    std::vector<int64_t> cell_of_;
    std::vector<uint32_t> bucket_of_;
    std::vector<int32_t> bucket_start_, bucket_items_;  // bucket_items_: grains in bucket order
    std::vector<double> sorted_pos_;                     // x, y, z, reach (r + h) blocks in bucket order
    std::vector<int64_t> sorted_cell_;                   // cell id in bucket order
    std::vector<uint8_t> sorted_kind_;                   // kSlotFrozen | kSlotWide flags in bucket order
    std::vector<std::vector<int32_t>> thread_buffer_;    // candidates found by each thread
    AlignedVector<int64_t> old_start_;
    AlignedVector<int32_t> old_index_;
    AlignedVector<double> old_history_;
};

}  // namespace saltation
