// The candidate test of the neighbour search (NeighborList::build), for the
// 8-wide variant in neighbor_search_avx512.cpp and the 4-wide one in
// neighbor_search_avx2.cpp.
#pragma once
#include <cstdint>
#include <cstdlib>

namespace saltation {

// What a slot's kind flags say of its grain.
constexpr uint8_t kSlotFrozen = 1, kSlotWide = 2;
// Slots past the last grain in each array of CandidateArgs, zeroed: the
// 4-wide test reads whole groups, past a range's end (those lanes masked
// off), not the masked loads that Zen microcodes.
constexpr int kSlotPadding = 4;

// The grains in bucket order (neighbors.cpp): positions and reaches (radius
// plus half skin, m), cell ids, grain indices and kind flags per slot, each
// followed by kSlotPadding slots; the box.
struct CandidateArgs {
    const double *x, *y, *z, *reach;
    const int64_t* cell;
    const int32_t* item;
    const uint8_t* kind;
    double lx, ly;
};

// Writes to out, in slot order, the grain of every slot s in the ranges
// [begin[c], end[c]) of the runs of cells first[c]..last[c] (c < runs) that
// lies in one of those cells, is within reach_i + reach_j of the grain in slot si and is, for
// the half list, a mobile j > i or any frozen j, and not wide. Returns how
// many. out must have room for 8 more than the slots of the ranges.
#ifdef SALTATION_AVX512_KERNEL
int64_t find_candidates_avx512(const CandidateArgs& a, int si, const int64_t* first,
                               const int64_t* last, const int32_t* begin, const int32_t* end,
                               int runs, int32_t* out);
#else  // not built here (CMakeLists.txt); vector_grain_pass() is false, so never called
inline int64_t find_candidates_avx512(const CandidateArgs&, int, const int64_t*, const int64_t*,
                                      const int32_t*, const int32_t*, int, int32_t*) {
    std::abort();
}
#endif

// The same 4 slots at a time with AVX2 (out: room for 4 more than the slots).
#ifdef SALTATION_AVX2_KERNEL
int64_t find_candidates_avx2(const CandidateArgs& a, int si, const int64_t* first, const int64_t* last,
                             const int32_t* begin, const int32_t* end, int runs, int32_t* out);
#else  // not built here; grain_pass_width() is never 4, so never called
inline int64_t find_candidates_avx2(const CandidateArgs&, int, const int64_t*, const int64_t*, const int32_t*,
                                    const int32_t*, int, int32_t*) {
    std::abort();
}
#endif

}  // namespace saltation
