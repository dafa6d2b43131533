// Small AVX-512 helpers, only for files compiled with -march=x86-64-v4
// (pair_kernel_avx512.cpp, grain_pass_avx512.cpp, neighbor_search_avx512.cpp);
// always inlined, so no copy built for AVX-512 can stand in for another file's.
#pragma once
#include <immintrin.h>

#include "contact.hpp"  // SALTATION_INLINE

namespace saltation {

typedef double v8d __attribute__((vector_size(64)));

// The lanes l < count (count 0 to 8).
SALTATION_INLINE __mmask8 lanes_below(int count) { return (__mmask8)((1u << count) - 1u); }

// The operations of a lanes type (contact.hpp) on 8 doubles with mask
// registers as conditions, shared by the pair kernel's lanes and the floor
// contact's (grain_pass_avx512.cpp); each adds its own rsqrt.
struct Avx512MaskLanes {
    using T = v8d;
    using M = __mmask8;  // one bit per lane
    static SALTATION_INLINE T splat(double s) { return T{} + s; }
    static SALTATION_INLINE T select(M c, T a, T b) { return (T)_mm512_mask_blend_pd(c, (__m512d)b, (__m512d)a); }
    static SALTATION_INLINE T abs(T a) { return (T)_mm512_abs_pd((__m512d)a); }
    static SALTATION_INLINE bool any(M c) { return c != 0; }
    static SALTATION_INLINE M lt(T a, T b) { return _mm512_cmp_pd_mask((__m512d)a, (__m512d)b, _CMP_LT_OQ); }
    static SALTATION_INLINE M gt(T a, T b) { return _mm512_cmp_pd_mask((__m512d)a, (__m512d)b, _CMP_GT_OQ); }
    static SALTATION_INLINE M ge(T a, T b) { return _mm512_cmp_pd_mask((__m512d)a, (__m512d)b, _CMP_GE_OQ); }
};

// The 8 x 8 transpose of doubles: out[c][l] = in[l][c].
SALTATION_INLINE void transpose8x8(const __m512d (&in)[8], __m512d (&out)[8]) {
    __m512d t[8], s[8];
    for (int c = 0; c < 8; c += 2) {
        t[c] = _mm512_unpacklo_pd(in[c], in[c + 1]);      // lanes 0 2 4 6
        t[c + 1] = _mm512_unpackhi_pd(in[c], in[c + 1]);  // lanes 1 3 5 7
    }
    const __m512i lo = _mm512_set_epi64(13, 12, 5, 4, 9, 8, 1, 0);
    const __m512i hi = _mm512_set_epi64(15, 14, 7, 6, 11, 10, 3, 2);
    for (int c = 0; c < 8; c += 4)
        for (int odd = 0; odd < 2; ++odd) {
            // rows c..c+3 of lanes (0|1, 4|5) and (2|3, 6|7)
            s[c + 2 * odd] = _mm512_permutex2var_pd(t[c + odd], lo, t[c + 2 + odd]);
            s[c + 2 * odd + 1] = _mm512_permutex2var_pd(t[c + odd], hi, t[c + 2 + odd]);
        }
    // s[0]: lanes 0 and 4, s[1]: 2 and 6, s[2]: 1 and 5, s[3]: 3 and 7 (rows 0-3); s[4..7] rows 4-7.
    const int lane_of[4] = {0, 2, 1, 3};
    for (int q = 0; q < 4; ++q) {
        out[lane_of[q]] = _mm512_shuffle_f64x2(s[q], s[q + 4], 0x44);
        out[lane_of[q] + 4] = _mm512_shuffle_f64x2(s[q], s[q + 4], 0xEE);
    }
}

// min_image (neighbors.hpp) on 8 lanes: d - L where d > L/2, d + L where d < -L/2.
SALTATION_INLINE __m512d min_image8(__m512d d, double length) {
    const __m512d half = _mm512_set1_pd(0.5 * length), len = _mm512_set1_pd(length);
    const __mmask8 above = _mm512_cmp_pd_mask(d, half, _CMP_GT_OQ);
    const __mmask8 below = _mm512_cmp_pd_mask(d, _mm512_sub_pd(_mm512_setzero_pd(), half), _CMP_LT_OQ);
    d = _mm512_mask_add_pd(d, below & ~above, d, len);
    return _mm512_mask_sub_pd(d, above, d, len);
}

}  // namespace saltation
