// The neighbour search's candidate test (neighbors.cpp) on 8 slots at a
// time. This file alone is compiled with -march=x86-64-v4 -ffp-contract=off
// (CMakeLists.txt): the same operations as the scalar test, so the same
// candidates are kept, in the same order. NeighborList::build calls it only
// when the AVX-512 variant is in use (pair_kernel.hpp).
#include <immintrin.h>

#include "avx512_util.hpp"
#include "neighbor_search.hpp"

namespace saltation {

int64_t find_candidates_avx512(const CandidateArgs& args, int si, const int64_t* first,
                               const int64_t* last, const int32_t* begin, const int32_t* end,
                               int runs, int32_t* out) {
    const CandidateArgs a = args;
    const int i = a.item[si];
    const __m512d xi = _mm512_set1_pd(a.x[si]), yi = _mm512_set1_pd(a.y[si]), zi = _mm512_set1_pd(a.z[si]);
    const __m512d ri = _mm512_set1_pd(a.reach[si]);
    const __m256i iv = _mm256_set1_epi32(i);
    int64_t kept = 0;
    for (int c = 0; c < runs; ++c) {
        const __m512i lo = _mm512_set1_epi64(first[c]), hi = _mm512_set1_epi64(last[c]);
        for (int32_t s = begin[c]; s < end[c]; s += 8) {
            const int left = end[c] - s;
            const __mmask8 in = lanes_below(left >= 8 ? 8 : left);
            const __m512i cell = _mm512_maskz_loadu_epi64(in, a.cell + s);
            const __mmask8 same_cell = _mm512_mask_cmpge_epi64_mask(in, cell, lo) &
                                       _mm512_cmple_epi64_mask(cell, hi);
            const __m256i j = _mm256_maskz_loadu_epi32(in, a.item + s);
            const __m128i kind = _mm_maskz_loadu_epi8(in, a.kind + s);
            // (half list) mobile j > i or any frozen j, not wide, never i itself
            const __mmask8 wanted = _mm256_cmpneq_epi32_mask(j, iv) &
                                    _mm_testn_epi8_mask(kind, _mm_set1_epi8(kSlotWide)) &
                                    (_mm_test_epi8_mask(kind, _mm_set1_epi8(kSlotFrozen)) |
                                     _mm256_cmpgt_epi32_mask(j, iv));
            const __m512d dx = min_image8(_mm512_sub_pd(xi, _mm512_maskz_loadu_pd(in, a.x + s)), a.lx);
            const __m512d dy = min_image8(_mm512_sub_pd(yi, _mm512_maskz_loadu_pd(in, a.y + s)), a.ly);
            const __m512d dz = _mm512_sub_pd(zi, _mm512_maskz_loadu_pd(in, a.z + s));
            const __m512d rc = _mm512_add_pd(ri, _mm512_maskz_loadu_pd(in, a.reach + s));
            const __m512d r2 = _mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(dx, dx), _mm512_mul_pd(dy, dy)),
                                             _mm512_mul_pd(dz, dz));
            const __mmask8 keep = same_cell & wanted & _mm512_cmp_pd_mask(r2, _mm512_mul_pd(rc, rc), _CMP_LT_OQ);
            // Compressed in a register and stored whole (out has 8 slots to
            // spare): the compressing store to memory is several times slower.
            _mm256_storeu_si256((__m256i*)(out + kept), _mm256_maskz_compress_epi32(keep, j));
            kept += __builtin_popcount(keep);
        }
    }
    return kept;
}

}  // namespace saltation
