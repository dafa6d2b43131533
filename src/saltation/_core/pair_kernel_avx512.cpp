// The pair kernel (pair_kernel.hpp) on 8 entries at a time with AVX-512.
// This file alone is compiled with -march=x86-64-v4 (CMakeLists.txt), and
// pair_forces calls it only on a CPU that has those instructions; it holds
// nothing but this kernel, so no shared inline function is built with them.
#include <immintrin.h>

#include "avx512_util.hpp"
#include "pair_kernel_loop.hpp"

namespace saltation {

namespace {
// The 8 lanes of an index vector, in memory, for loads one lane at a time.
struct Lanes32 {
    alignas(32) int32_t k[8];
    explicit SALTATION_INLINE Lanes32(__m256i v) { _mm256_store_si256((__m256i*)k, v); }
};

// kGatherInstructions: read base[index] per lane with the gather instructions
// (vgatherdpd, vpgatherdd), or with eight loads, each broadcast into its lane
// (a masked vbroadcastsd from memory: a load and a blend on either vector
// port; item 20's probe of the reads alone found it faster than inserting
// pairs of lanes, which all issue on port 5, and in the kernel the two are
// even). The two read the same values, so their results are the same to the
// bit; which is faster depends on the CPU: where the microcode that
// mitigates Gather Data Sampling ("Downfall", Skylake to Ice Lake) runs, a
// gather of 8 doubles takes about 35 cycles, over twice the loads
// (docs/benchmarks/README.md, item 20). pair_kernel.cpp times the kernel in
// both forms at start-up and uses the faster.
template <bool kGatherInstructions>
struct Avx512Lanes : Avx512MaskLanes {
    static constexpr int W = 8;
    static constexpr bool kOneDivision = false;  // pair_rows: its rsqrt needs no divider
    static constexpr bool kKinematicsFromSeparation = false;
    static constexpr bool kPredictsSliding = false;  // not measured: no AVX-512 host since session 13
    using I = __m256i;
    // 1/sqrt: the 14-bit hardware estimate and two Newton steps (relative
    // error 2^-14 -> 5.6e-9 -> 4.7e-17, then rounding: within a few ulp).
    static SALTATION_INLINE T rsqrt(T a) {
        T y = (T)_mm512_rsqrt14_pd((__m512d)a);
        const T h = 0.5 * a;
        y *= 1.5 - h * y * y;
        y *= 1.5 - h * y * y;
        return y;
    }
    static SALTATION_INLINE I load_index(const int32_t* p, int count) {
        return _mm256_maskz_loadu_epi32(lanes_below(count), p);  // lanes past count read grain 0
    }
    static SALTATION_INLINE I gather_index(const int32_t* base, I k) {
        if constexpr (kGatherInstructions) {
            return _mm256_i32gather_epi32((const int*)base, k, 4);
        } else {
            const Lanes32 l(k);
            __m256i v = _mm256_set1_epi32(base[l.k[0]]);
#pragma GCC unroll 8
            for (int q = 1; q < 8; ++q)
                v = _mm256_mask_set1_epi32(v, (__mmask8)(1u << q), base[l.k[q]]);
            return v;
        }
    }
    static SALTATION_INLINE T gather(const double* base, I idx) {
        if constexpr (kGatherInstructions) {
            return (T)_mm512_i32gather_pd(idx, base, 8);
        } else {
            const Lanes32 l(idx);
            __m512d v = _mm512_set1_pd(base[l.k[0]]);
#pragma GCC unroll 8
            for (int q = 1; q < 8; ++q)
                v = _mm512_mask_broadcastsd_pd(v, (__mmask8)(1u << q), _mm_load_sd(base + l.k[q]));
            return (T)v;
        }
    }
    // The owners of 8 entries in order are sorted, and usually span fewer
    // than 8 grains: then one masked load of base[lowest..highest] and a
    // permutation replace the gather.
    struct O {
        I idx;
        int lowest;
        bool wide;     // span too wide: gather
        __m512i lane;  // owner - lowest, per lane
        __mmask8 span;
    };
    static SALTATION_INLINE O owners(I idx, int lowest, int highest) {
        const int span = highest - lowest;
        if (span >= 8) return {idx, lowest, true, _mm512_setzero_si512(), 0};
        const __m512i lane = _mm512_cvtepi32_epi64(_mm256_sub_epi32(idx, _mm256_set1_epi32(lowest)));
        return {idx, lowest, false, lane, lanes_below(span + 1)};
    }
    static SALTATION_INLINE T gather_owners(const double* base, const O& o) {
        if (o.wide) return gather(base, o.idx);
        return (T)_mm512_permutexvar_pd(o.lane, _mm512_maskz_loadu_pd(o.span, base + o.lowest));
    }
    static SALTATION_INLINE I index_of(const O& o) { return o.idx; }
    static SALTATION_INLINE T load(const double* p, int count) {
        return (T)_mm512_maskz_loadu_pd(lanes_below(count), p);
    }
    static SALTATION_INLINE void store(double* p, int count, T v) {
        _mm512_mask_storeu_pd(p, lanes_below(count), (__m512d)v);
    }
    static SALTATION_INLINE void scatter(double* base, I k, int count, T v) {
        _mm512_mask_i32scatter_pd(base, lanes_below(count), k, (__m512d)v, 8);
    }
    static SALTATION_INLINE void store_where(double* p, M where, int count, T v) {
        _mm512_mask_storeu_pd(p, lanes_below(count) & where, (__m512d)v);
    }
    static SALTATION_INLINE int count_true(M c, int count) {
        return __builtin_popcount(lanes_below(count) & c);
    }
    static SALTATION_INLINE int compress(int32_t* out, int64_t k, M keep, int count) {
        const __mmask8 m = lanes_below(count) & keep;
        const __m256i ks = _mm256_add_epi32(_mm256_set1_epi32((int)k), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7));
        _mm256_mask_compressstoreu_epi32(out, m, ks);
        return __builtin_popcount(m);
    }
    static SALTATION_INLINE M load_flags(const uint8_t* p, int count) {
        const __m512i f = _mm512_cvtepu8_epi64(_mm_maskz_loadu_epi8(lanes_below(count), p));
        return _mm512_test_epi64_mask(f, f);
    }
    static SALTATION_INLINE M gather_flags(const uint8_t* base, I k) {
        if constexpr (kGatherInstructions) {  // reads 3 bytes past base[k]
            const __m256i bytes = _mm256_and_si256(_mm256_i32gather_epi32((const int*)base, k, 1),
                                                   _mm256_set1_epi32(0xFF));
            const __m512i f = _mm512_cvtepi32_epi64(bytes);
            return _mm512_test_epi64_mask(f, f);
        } else {
            const Lanes32 l(k);
            unsigned m = 0;
            for (int q = 0; q < 8; ++q) m |= (base[l.k[q]] != 0) << q;
            return (M)m;
        }
    }
    // Transpose the 8 slot vectors into 8 rows (one per lane), then add each
    // lane's row to its owner's and the mirrored row to its partner's.
    static SALTATION_INLINE void add_rows(double* rows, I i, I j, const T (&v)[kRowWidth], int count, int first) {
        __m512d row[8];
        transpose8x8(reinterpret_cast<const __m512d(&)[8]>(v), row);
        const Lanes32 ii(i), jj(j);
        // Newton III on the partner: -F, the same n x F_t and count, no ground share.
        const __m512d flip = _mm512_set_pd(0.0, 0.0, 0.0, 0.0, 0.0, -0.0, -0.0, -0.0);
#pragma GCC unroll 8
        for (int l = 0; l < 8; ++l) {
            if (l >= count) break;
            double* ri = rows + (size_t)kRowWidth * (ii.k[l] - first);
            _mm512_store_pd(ri, _mm512_add_pd(_mm512_load_pd(ri), row[l]));
            double* rj = rows + (size_t)kRowWidth * (jj.k[l] - first);
            const __m512d mirror = _mm512_maskz_xor_pd(0x7F, row[l], flip);
            _mm512_store_pd(rj, _mm512_add_pd(_mm512_load_pd(rj), mirror));
        }
    }
};
}  // namespace

extern const PairKernelFunctions pair_kernel_avx512 = PairKernelOf<Avx512Lanes<true>>::functions;
extern const PairKernelFunctions pair_kernel_avx512_loads = PairKernelOf<Avx512Lanes<false>>::functions;

}  // namespace saltation
