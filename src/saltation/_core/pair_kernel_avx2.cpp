// The pair kernel (pair_kernel.hpp) on 4 entries at a time with AVX2 and FMA.
// This file alone is compiled with -march=x86-64-v3 (CMakeLists.txt), and
// pair_forces calls it only on a CPU that has those instructions; it holds
// nothing but this kernel, so no shared inline function is built with them.
#include <immintrin.h>

#include <cstring>

#include "avx2_util.hpp"
#include "pair_kernel_loop.hpp"

namespace saltation {

namespace {
using namespace avx2;

// The 4 lanes of an index vector, in memory, for loads and stores one lane at a time.
struct Lanes4 {
    alignas(16) int32_t k[4];
    explicit SALTATION_INLINE Lanes4(__m128i v) { _mm_store_si128((__m128i*)k, v); }
};

// kGatherInstructions: read base[index] per lane with the gather instructions,
// or with four scalar loads put together: the same values, so the same
// results to the bit (pair_kernel_avx512.cpp has the why: gathers are slow
// under the Downfall microcode, which AVX2-only CPUs of those generations
// run too).
template <bool kGatherInstructions>
struct Avx2Lanes {
    static constexpr int W = 4;
    static constexpr bool kOneDivision = true;  // pair_rows: two square roots, one division (items 22, 24)
    static constexpr bool kKinematicsFromSeparation = true;  // pair_rows: fewer products after the division
    static constexpr bool kPredictsSliding = true;           // pair_rows: 2-5 % off the W2 step (item 31)
    using T = v4d;
    using M = v4l;  // a vector comparison: all bits set where true
    using I = __m128i;
    using O = I;
    static SALTATION_INLINE T splat(double s) { return T{} + s; }
    static SALTATION_INLINE T select(M c, T a, T b) { return c ? a : b; }
    static SALTATION_INLINE T abs(T a) { return (T)_mm256_andnot_pd(_mm256_set1_pd(-0.0), (__m256d)a); }
    static SALTATION_INLINE bool any(M c) { return _mm256_movemask_pd((__m256d)c) != 0; }
    static SALTATION_INLINE M lt(T a, T b) { return a < b; }
    static SALTATION_INLINE M gt(T a, T b) { return a > b; }
    static SALTATION_INLINE M ge(T a, T b) { return a >= b; }
    static SALTATION_INLINE T sqrt(T a) { return (T)_mm256_sqrt_pd((__m256d)a); }
    // 1 / sqrt(a) by the divider, which runs beside the multiply-add pipes:
    // the scalar rsqrt's four Newton steps (contact.hpp) cost those pipes
    // 12 operations per call (item 21).
    static SALTATION_INLINE T rsqrt(T a) { return (T)_mm256_div_pd(_mm256_set1_pd(1.0), _mm256_sqrt_pd((__m256d)a)); }
    static SALTATION_INLINE I load_index(const int32_t* p, int count) {
        if (count == W) return _mm_loadu_si128((const __m128i*)p);
        return _mm_maskload_epi32(p, lanes32_below(count));  // lanes past count read grain 0
    }
    static SALTATION_INLINE I gather_index(const int32_t* base, I k) {
        if constexpr (kGatherInstructions) {
            return _mm_i32gather_epi32((const int*)base, k, 4);
        } else {
            const Lanes4 l(k);
            return _mm_setr_epi32(base[l.k[0]], base[l.k[1]], base[l.k[2]], base[l.k[3]]);
        }
    }
    static SALTATION_INLINE T gather(const double* base, I idx) {
        if constexpr (kGatherInstructions) {
            return (T)_mm256_i32gather_pd(base, idx, 8);
        } else {
            const Lanes4 l(idx);
            return (T)_mm256_setr_pd(base[l.k[0]], base[l.k[1]], base[l.k[2]], base[l.k[3]]);
        }
    }
    static SALTATION_INLINE O owners(I idx, int, int) { return idx; }
    static SALTATION_INLINE T gather_owners(const double* base, O o) { return gather(base, o); }
    static SALTATION_INLINE I index_of(O o) { return o; }
    // Masked moves only for the last, partial vector of a range: a masked
    // store is microcoded on AMD's Zen (docs/benchmarks/README.md, item 21).
    static SALTATION_INLINE T load(const double* p, int count) { return avx2::load(p, count); }
    static SALTATION_INLINE void store(double* p, int count, T v) { avx2::store(p, count, v); }
    static SALTATION_INLINE void scatter(double* base, I k, int count, T v) {  // no AVX2 scatter
        const Lanes4 kk(k);
        for (int l = 0; l < count; ++l) base[kk.k[l]] = v[l];
    }
    static SALTATION_INLINE void store_where(double* p, M where, int count, T v) {
        _mm256_maskstore_pd(p, _mm256_and_si256((__m256i)where, lanes_below(count)), (__m256d)v);
    }
    static SALTATION_INLINE int count_true(M c, int count) {
        return __builtin_popcount(_mm256_movemask_pd((__m256d)c) & ((1 << count) - 1));
    }
    static SALTATION_INLINE int compress(int32_t* out, int64_t k, M keep, int count) {
        const int m = _mm256_movemask_pd((__m256d)keep) & ((1 << count) - 1);
        int kept = 0;
        for (int l = 0; l < 4; ++l)
            if (m >> l & 1) out[kept++] = (int32_t)(k + l);
        return kept;
    }
    // Reads 4 bytes, past count into the padding (PairKernelArgs::to_frozen):
    // lanes past count are never stored, and a copy of count bytes only
    // stalls the wider read that follows it (item 21).
    static SALTATION_INLINE M load_flags(const uint8_t* p, int) {
        uint32_t bytes;
        std::memcpy(&bytes, p, 4);
        const __m256i f = _mm256_cvtepu8_epi64(_mm_cvtsi32_si128((int)bytes));
        return (M)_mm256_xor_si256(_mm256_cmpeq_epi64(f, _mm256_setzero_si256()),
                                   _mm256_set1_epi64x(-1));
    }
    static SALTATION_INLINE M gather_flags(const uint8_t* base, I k) {  // reads 3 bytes past base[k]
        const __m128i bytes = _mm_and_si128(gather_bytes(base, k), _mm_set1_epi32(0xFF));
        const __m256i f = _mm256_cvtepi32_epi64(bytes);
        return (M)_mm256_xor_si256(_mm256_cmpeq_epi64(f, _mm256_setzero_si256()),
                                   _mm256_set1_epi64x(-1));
    }
    // The 4 bytes from base[k] on, per lane.
    static SALTATION_INLINE __m128i gather_bytes(const uint8_t* base, I k) {
        if constexpr (kGatherInstructions) {
            return _mm_i32gather_epi32((const int*)base, k, 1);
        } else {
            const Lanes4 l(k);
            alignas(16) int32_t out[4];
            for (int q = 0; q < 4; ++q) std::memcpy(&out[q], base + l.k[q], 4);
            return _mm_load_si128((const __m128i*)out);
        }
    }
    // 4 x 4 transpose: out[l] holds element l of a, b, c, d. The halves are
    // moved by inserts, not vperm2f128, which is 8 micro-ops on Zen 1 (item 21).
    static SALTATION_INLINE void transpose(const T& a, const T& b, const T& c, const T& d, __m256d (&out)[4]) {
        const __m256d t0 = _mm256_unpacklo_pd((__m256d)a, (__m256d)b);  // a0 b0 a2 b2
        const __m256d t1 = _mm256_unpackhi_pd((__m256d)a, (__m256d)b);  // a1 b1 a3 b3
        const __m256d t2 = _mm256_unpacklo_pd((__m256d)c, (__m256d)d);
        const __m256d t3 = _mm256_unpackhi_pd((__m256d)c, (__m256d)d);
        out[0] = _mm256_insertf128_pd(t0, _mm256_castpd256_pd128(t2), 1);
        out[1] = _mm256_insertf128_pd(t1, _mm256_castpd256_pd128(t3), 1);
        out[2] = _mm256_insertf128_pd(t2, _mm256_extractf128_pd(t0, 1), 0);
        out[3] = _mm256_insertf128_pd(t3, _mm256_extractf128_pd(t1, 1), 0);
    }
    // Each lane's row (two halves of 4 slots) to its owner's, the mirrored
    // row to its partner's.
    static SALTATION_INLINE void add_rows(double* rows, I i, I j, const T (&v)[kRowWidth], int count, int first) {
        __m256d lo[4], hi[4];
        transpose(v[0], v[1], v[2], v[3], lo);
        transpose(v[4], v[5], v[6], v[7], hi);
        const Lanes4 ii(i), jj(j);
        // Newton III on the partner: -F, the same n x F_t and count, no ground share.
        const __m256d flip = _mm256_setr_pd(-0.0, -0.0, -0.0, 0.0);
        const __m256d keep = _mm256_castsi256_pd(_mm256_setr_epi64x(-1, -1, -1, 0));
#pragma GCC unroll 4
        for (int l = 0; l < 4; ++l) {
            if (l >= count) break;
            double* ri = rows + (size_t)kRowWidth * (ii.k[l] - first);
            _mm256_store_pd(ri, _mm256_add_pd(_mm256_load_pd(ri), lo[l]));
            _mm256_store_pd(ri + 4, _mm256_add_pd(_mm256_load_pd(ri + 4), hi[l]));
            double* rj = rows + (size_t)kRowWidth * (jj.k[l] - first);
            _mm256_store_pd(rj, _mm256_add_pd(_mm256_load_pd(rj), _mm256_xor_pd(lo[l], flip)));
            _mm256_store_pd(rj + 4, _mm256_add_pd(_mm256_load_pd(rj + 4), _mm256_and_pd(hi[l], keep)));
        }
    }
};
}  // namespace

extern const PairKernelFunctions pair_kernel_avx2 = PairKernelOf<Avx2Lanes<true>>::functions;
extern const PairKernelFunctions pair_kernel_avx2_loads = PairKernelOf<Avx2Lanes<false>>::functions;

}  // namespace saltation
