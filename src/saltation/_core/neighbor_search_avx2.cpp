// The neighbour search's candidate test (neighbors.cpp) on 4 slots at a
// time with AVX2. This file alone is compiled with -march=x86-64-v3
// -ffp-contract=off (CMakeLists.txt): the same operations as the scalar
// test, so the same candidates are kept, in the same order.
// NeighborList::build calls it only when an AVX2 variant is in use
// (pair_kernel.hpp, grain_pass_width() == 4).
#include <immintrin.h>

#include <cstdint>
#include <cstring>

#include "avx2_util.hpp"
#include "neighbor_search.hpp"

namespace saltation {

namespace {
using namespace avx2;

// For each 4-bit mask of kept lanes, the _mm_shuffle_epi8 control that packs
// those lanes' 32-bit values to the front, in lane order (AVX2 has no
// compress instruction).
struct PackTable {
    alignas(16) uint8_t control[16][16];
};
constexpr PackTable pack_table() {
    PackTable t{};
    for (int m = 0; m < 16; ++m) {
        int to = 0;
        for (int l = 0; l < 4; ++l)
            if (m >> l & 1) {
                for (int b = 0; b < 4; ++b) t.control[m][4 * to + b] = (uint8_t)(4 * l + b);
                ++to;
            }
        for (int b = 4 * to; b < 16; ++b) t.control[m][b] = 0x80;  // zero
    }
    return t;
}
constexpr PackTable kPack = pack_table();
}  // namespace

int64_t find_candidates_avx2(const CandidateArgs& args, int si, const int64_t* first, const int64_t* last,
                             const int32_t* begin, const int32_t* end, int runs, int32_t* out) {
    const CandidateArgs a = args;
    const int i = a.item[si];
    const v4d xi = v4d{} + a.x[si], yi = v4d{} + a.y[si], zi = v4d{} + a.z[si], ri = v4d{} + a.reach[si];
    const __m128i iv = _mm_set1_epi32(i);
    const __m128i wide = _mm_set1_epi32(kSlotWide), frozen = _mm_set1_epi32(kSlotFrozen);
    int64_t kept = 0;
    for (int c = 0; c < runs; ++c) {
        const __m256i lo = _mm256_set1_epi64x(first[c]), hi = _mm256_set1_epi64x(last[c]);
        for (int32_t s = begin[c]; s < end[c]; s += 4) {
            const int left = end[c] - s;
            const __m128i in32 = lanes32_below(left);  // lanes past the range's end: other slots, or padding
            const __m256i cell = _mm256_loadu_si256((const __m256i*)(a.cell + s));
            // first <= cell <= last
            const __m256i outside = _mm256_or_si256(_mm256_cmpgt_epi64(lo, cell), _mm256_cmpgt_epi64(cell, hi));
            const __m128i j = _mm_loadu_si128((const __m128i*)(a.item + s));
            int32_t kind_bytes;
            std::memcpy(&kind_bytes, a.kind + s, 4);
            const __m128i kind = _mm_cvtepu8_epi32(_mm_cvtsi32_si128(kind_bytes));
            // (half list) mobile j > i or any frozen j, not wide, never i itself
            const __m128i is_wide = _mm_cmpeq_epi32(_mm_and_si128(kind, wide), wide);
            const __m128i is_frozen = _mm_cmpeq_epi32(_mm_and_si128(kind, frozen), frozen);
            const __m128i wanted = _mm_andnot_si128(
                _mm_or_si128(_mm_cmpeq_epi32(j, iv), is_wide), _mm_or_si128(is_frozen, _mm_cmpgt_epi32(j, iv)));
            const v4d dx = min_image4(xi - (v4d)_mm256_loadu_pd(a.x + s), a.lx);
            const v4d dy = min_image4(yi - (v4d)_mm256_loadu_pd(a.y + s), a.ly);
            const v4d dz = zi - (v4d)_mm256_loadu_pd(a.z + s);
            const v4d rc = ri + (v4d)_mm256_loadu_pd(a.reach + s);
            const v4d r2 = dx * dx + dy * dy + dz * dz;
            const v4l close = r2 < rc * rc;
            const unsigned keep = (unsigned)_mm256_movemask_pd((__m256d)close) &
                                  ~(unsigned)_mm256_movemask_pd(_mm256_castsi256_pd(outside)) &
                                  (unsigned)_mm_movemask_ps(_mm_castsi128_ps(_mm_and_si128(wanted, in32)));
            // Packed in a register and stored whole (out has slots to spare).
            const __m128i packed = _mm_shuffle_epi8(j, _mm_load_si128((const __m128i*)kPack.control[keep]));
            _mm_storeu_si128((__m128i*)(out + kept), packed);
            kept += __builtin_popcount(keep);
        }
    }
    return kept;
}

}  // namespace saltation
