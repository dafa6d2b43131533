// Vector types and helpers shared by the files compiled for AVX2
// (pair_kernel_avx2.cpp, grain_pass_avx2.cpp, neighbor_search_avx2.cpp;
// CMakeLists.txt builds them with -march=x86-64-v3, the last two without
// contraction). Only always-inline functions, so no out-of-line copy built
// with AVX2 can reach other files.
#pragma once
#include <immintrin.h>

#include "contact.hpp"  // SALTATION_INLINE

namespace saltation {
namespace avx2 {
typedef double v4d __attribute__((vector_size(32)));
typedef long long v4l __attribute__((vector_size(32)));
typedef unsigned long long v4u __attribute__((vector_size(32)));

// The lanes l < count of p (the others 0), and stores to them. A masked move
// is microcoded on AMD's Zen, so only a range's last, partial group uses one.
SALTATION_INLINE __m256i lanes_below(int count) {  // all bits set in lanes l < count
    return _mm256_cmpgt_epi64(_mm256_set1_epi64x(count), _mm256_setr_epi64x(0, 1, 2, 3));
}
SALTATION_INLINE __m128i lanes32_below(int count) {  // the same for 4 lanes of 32 bits
    return _mm_cmpgt_epi32(_mm_set1_epi32(count), _mm_setr_epi32(0, 1, 2, 3));
}
SALTATION_INLINE v4d load(const double* p, int count) {
    if (count == 4) return (v4d)_mm256_loadu_pd(p);
    return (v4d)_mm256_maskload_pd(p, lanes_below(count));
}
SALTATION_INLINE void store(double* p, int count, v4d v) {
    if (count == 4) _mm256_storeu_pd(p, (__m256d)v);
    else _mm256_maskstore_pd(p, lanes_below(count), (__m256d)v);
}

// min_image (neighbors.hpp) on 4 lanes: d - L where d > L/2, d + L where d < -L/2.
SALTATION_INLINE v4d min_image4(v4d d, double length) {
    const v4l above = d > 0.5 * length, below = d < -(0.5 * length);
    d = (below & ~above) ? d + length : d;
    return above ? d - length : d;
}
}  // namespace avx2
}  // namespace saltation
