// The loops of the pair kernel (pair_kernel.hpp), written once over a lanes
// type L (contact.hpp): L::W entries per iteration. Besides the arithmetic of
// contact.hpp, L supplies
//   I load_index(const int32_t* p, int count)      p[0..count), 0 past count
//   I gather_index(const int32_t* base, I k)        base[k] per lane
//   T gather(const double* base, I idx)             base[idx] per lane
//   O owners(I idx, int lowest, int highest)        the owners idx (sorted, in
//                                                   [lowest, highest]), for
//   T gather_owners(const double* base, const O& o) base[owner] per lane, and
//   I index_of(const O& o)                          their indices
//   T load(const double* p, int count), void store(double* p, int count, T v)
//   void scatter(double* base, I k, int count, T v) base[k] = v per lane
//   void store_where(double* p, M where, int count, T v)
//   M load_flags(const uint8_t* p, int count)       p[l] != 0 per lane
//   M gather_flags(const uint8_t* base, I k)        base[k] != 0 per lane
//   int compress(int32_t* out, int64_t k, M keep, int count)
//                                                   writes k + l for the lanes
//                                                   l < count kept, returns how many
//   int count_true(M c, int count)                  the lanes l < count where c holds
//   void add_rows(double* rows, I i, I j, const T (&v)[kRowWidth], int count, int first)
//   bool kOneDivision                               1/r and the history's
//                                                   rotation_scale by L::sqrt
//                                                   and one division (pair_rows),
//                                                   not two L::rsqrt
//   bool kKinematicsFromSeparation                  v_ij.n, w x n and xi.n as
//                                                   1/r times products with the
//                                                   separation d, which need not
//                                                   wait for 1/r (pair_rows), not
//                                                   as products with n
//   bool kPredictsSliding                           the Coulomb cap's branch on
//                                                   whether the vector slid at the
//                                                   last step (PairKernelArgs::slid;
//                                                   pair_rows over a range)
// where add_rows adds v to row i and its Newton III mirror to row j (rows
// starts at grain `first`), lane by lane in entry order. Lanes past `count`
// (the end of the range) are never stored.
#pragma once
#include <algorithm>
#include <cstdint>

#include "contact.hpp"
#include "neighbors.hpp"  // min_image_lanes
#include "pair_kernel.hpp"

namespace saltation {

// Prefetch the grain state, and with rows the rows (for writing), of the 8
// grains of the cache line prefetch_ahead grains past owner i, once per line
// (line: the last one prefetched). A grain's data are first needed when it
// is a partner, up to a few hundred grains past its owner in the storage
// orders of bed.py; fetched from L3 there, they cost the 30 000-grain bed
// 8-13 % of its step (docs/benchmarks/README.md, item 19).
SALTATION_INLINE void prefetch_grains_ahead(const PairKernelArgs& a, int i, int64_t& line, const double* rows,
                                            int first) {
    const int g = i + a.prefetch_ahead;
    if (g >= a.grains || g >> 3 == line) return;
    line = g >> 3;
    for (const double* base : {a.x, a.y, a.z, a.vx, a.vy, a.vz, a.wx, a.wy, a.wz, a.radius})
        __builtin_prefetch(base + g);
    if (!rows) return;
    // As an integer: the line may lie past this range's rows, which is harmless for a prefetch.
    const uintptr_t row0 = (uintptr_t)rows + sizeof(double) * kRowWidth * (uintptr_t)((g & ~7) - first);
    for (int q = 0; q < 8; ++q) __builtin_prefetch((const void*)(row0 + sizeof(double) * kRowWidth * q), 1);
}

// The separation of the pairs (i, j) of a vector of entries.
template <class L>
struct Separation {
    typename L::T dx, dy, dz, r2, ri, rj, rsum;
    typename L::M touch;  // the spheres overlap
};

template <class L, class Gi>
SALTATION_INLINE Separation<L> separation(const PairKernelArgs& a, const Gi& gi, typename L::I j) {
    Separation<L> s;
    s.dx = min_image_lanes<L>(gi(a.x) - L::gather(a.x, j), a.lx);
    s.dy = min_image_lanes<L>(gi(a.y) - L::gather(a.y, j), a.ly);
    s.dz = gi(a.z) - L::gather(a.z, j);
    s.r2 = s.dx * s.dx + s.dy * s.dy + s.dz * s.dz;
    s.ri = gi(a.radius);
    s.rj = L::gather(a.radius, j);
    s.rsum = s.ri + s.rj;
    s.touch = L::lt(s.r2, s.rsum * s.rsum);
    return s;
}

// Entries [m0, m1) of the list (kListed false) or entries list[m0..m1)
// (kListed true, sorted); with kPrefetch (not listed), prefetch_grains_ahead.
// Returns the number of overlapping pairs.
template <class L, bool kListed, bool kPrefetch = false>
SALTATION_INLINE int64_t pair_rows(const PairKernelArgs& args, int64_t m0, int64_t m1, const int32_t* list,
                                  double* rows, int first) {
    // A local copy: the row stores cannot alias it, so its fields stay in registers.
    const PairKernelArgs a = args;
    using T = typename L::T;
    using I = typename L::I;
    const int64_t e = a.entries;
    const T zero = L::splat(0.0), one = L::splat(1.0);
    int64_t overlapping = 0;
    int64_t line = -1;  // prefetch_grains_ahead's
    for (int64_t m = m0; m < m1; m += L::W) {
        const int count = (int)std::min<int64_t>(L::W, m1 - m);
        if constexpr (kPrefetch) prefetch_grains_ahead(a, a.owner[m], line, rows, first);
        I ks{};  // the entries, when listed
        typename L::O own;
        I j;
        if constexpr (kListed) {
            ks = L::load_index(list + m, count);
            own = L::owners(L::gather_index(a.owner, ks), a.owner[list[m]], a.owner[list[m + count - 1]]);
            j = L::gather_index(a.index, ks);
        } else {
            own = L::owners(L::load_index(a.owner + m, count), a.owner[m], a.owner[m + count - 1]);
            j = L::load_index(a.index + m, count);
        }
        const auto load = [&](const double* base) {
            if constexpr (kListed) return L::gather(base, ks);
            else return L::load(base + m, count);
        };
        const auto store = [&](double* base, T v) {
            if constexpr (kListed) L::scatter(base, ks, count, v);
            else L::store(base + m, count, v);
        };
        const auto gi = [&](const double* base) { return L::gather_owners(base, own); };
        const Separation<L> s = separation<L>(a, gi, j);
        const Vec3T<T> xi0{load(a.history_in), load(a.history_in + e), load(a.history_in + 2 * e)};
        const Vec3T<T> d{s.dx, s.dy, s.dz};
        const T xd = dot(xi0, d);
        T rinv, scale;  // 1/r and rotation_scale
        if constexpr (L::kOneDivision) {
            // Both from one division, not two 1/sqrt that wait on each other
            // (the second needs n): with the separation d (|d|^2 = r2),
            // Z = |xi|^2 r2 - (xi.d)^2 = |p|^2 r2 and X = |xi|^2 Z,
            // inv = 1/(r Z) gives 1/r = Z inv and s = |xi|/|p| = sqrt(X) r2 inv,
            // so 1/r waits on sqrt(r2) alone, and sqrt(X) on nothing but the
            // divider (docs/benchmarks/README.md, items 22 and 24).
            const T xi2 = dot(xi0, xi0);
            const T zz = xi2 * s.r2 - xd * xd;
            const T big_x = xi2 * zz;
            const typename L::M turns = L::gt(big_x, zero);
            const T z_or_one = L::select(turns, zz, one);
            const T inv = one / (L::sqrt(s.r2) * z_or_one);
            rinv = z_or_one * inv;
            scale = L::select(turns, L::sqrt(big_x) * s.r2 * inv, zero);
        } else {
            rinv = L::rsqrt(s.r2);
        }
        const T r = s.r2 * rinv;
        const Vec3T<T> nrm{s.dx * rinv, s.dy * rinv, s.dz * rinv};
        if constexpr (!L::kOneDivision) scale = rotation_scale<L>(nrm, xi0);
        const Vec3T<T> vr{gi(a.vx) - L::gather(a.vx, j), gi(a.vy) - L::gather(a.vy, j),
                          gi(a.vz) - L::gather(a.vz, j)};
        // Each product rounded before the sum, never fused into it: with
        // i and j swapped the sum is the same to the bit, and so is the
        // whole law, negated (test_pair_kernel.py).
        const Vec3T<T> wr{rounded(s.ri * gi(a.wx)) + rounded(s.rj * L::gather(a.wx, j)),
                          rounded(s.ri * gi(a.wy)) + rounded(s.rj * L::gather(a.wy, j)),
                          rounded(s.ri * gi(a.wz)) + rounded(s.rj * L::gather(a.wz, j))};
        const T c = load(a.pair_coef);
        const DampingT<T> damping{a.cn_scale * c, a.ct_scale * c};
        KinematicsT<T> kin;
        if constexpr (L::kKinematicsFromSeparation) {
            // v_ij.n, w x n and xi.n as q (v_ij.d), q (w x d) and q (xi.d),
            // q = 1/r: their products need not wait for the division, which
            // shortens each vector's chain of dependent operations (items 23
            // and 30 of docs/benchmarks/README.md). The same law, rounded
            // differently (test_pair_kernel.py).
            kin.vnn = dot(vr, d) * rinv;
            const Vec3T<T> wxd = cross(wr, d);
            kin.vt = {vr.x - wxd.x * rinv - kin.vnn * nrm.x, vr.y - wxd.y * rinv - kin.vnn * nrm.y,
                      vr.z - wxd.z * rinv - kin.vnn * nrm.z};
            const T xin = xd * rinv;
            kin.p = {xi0.x - xin * nrm.x, xi0.y - xin * nrm.y, xi0.z - xin * nrm.z};
        } else {
            kin = kinematics_of<L>(nrm, vr, wr, xi0);
        }
        ContactForceT<T> cf;
        if constexpr (!kListed && L::kPredictsSliding) {
            // The cap's branch resolves only at the end of the vector's
            // chain, and in saltation about half the vectors slide: a
            // mispredicted branch there throws away the next vector's work
            // in flight. Whether this vector slid at the last step is known
            // at once, and sliding lasts many steps, so the branch on it is
            // cheap to mispredict and seldom is (docs/benchmarks/README.md,
            // item 31). The same forces either way.
            bool slides;
            const auto law = [&](bool expect_sliding) SALTATION_INLINE_LAMBDA {
                return contact_force_of<L>(nrm, s.rsum - r, kin, a.kn, a.kt, a.mu, damping, a.dt, scale,
                                           expect_sliding, &slides);
            };
            const bool expected = a.slid[m];
            // Measured (item 31): two copies of the law, one per expectation
            // (a constant in each), are the faster on a bed that stays in
            // cache; one copy in the prefetching loop of a large bed.
            if constexpr (kPrefetch) cf = law(expected);
            else cf = expected ? law(true) : law(false);
            a.slid[m] = slides;
        } else {
            cf = contact_force_of<L>(nrm, s.rsum - r, kin, a.kn, a.kt, a.mu, damping, a.dt, scale);
        }
        // A pair that does not overlap exerts nothing and forgets its history.
        const typename L::M touch = s.touch;
        overlapping += L::count_true(touch, count);
        store(a.history_out, L::select(touch, cf.xi.x, zero));
        store(a.history_out + e, L::select(touch, cf.xi.y, zero));
        store(a.history_out + 2 * e, L::select(touch, cf.xi.z, zero));
        typename L::M to_frozen;
        if constexpr (kListed) to_frozen = L::gather_flags(a.to_frozen, ks);
        else to_frozen = L::load_flags(a.to_frozen + m, count);
        const T fx = L::select(touch, cf.force.x, zero);
        const T v[kRowWidth] = {fx,
                                L::select(touch, cf.force.y, zero),
                                L::select(touch, cf.force.z, zero),
                                L::select(touch, cf.n_x_ft.x, zero),
                                L::select(touch, cf.n_x_ft.y, zero),
                                L::select(touch, cf.n_x_ft.z, zero),
                                L::select(touch, one, zero),
                                L::select(to_frozen, fx, zero)};
        L::add_rows(rows, L::index_of(own), j, v, count, first);
    }
    return overlapping;
}

// The overlapping entries of [k0, k1) to out; the others' history cleared.
template <class L, bool kPrefetch>
SALTATION_INLINE int64_t pair_overlaps_of(const PairKernelArgs& args, int64_t k0, int64_t k1, int32_t* out) {
    const PairKernelArgs a = args;
    const int64_t e = a.entries;
    const typename L::T zero = L::splat(0.0);
    int64_t kept = 0;
    int64_t line = -1;  // prefetch_grains_ahead's
    for (int64_t k = k0; k < k1; k += L::W) {
        const int count = (int)std::min<int64_t>(L::W, k1 - k);
        if constexpr (kPrefetch) prefetch_grains_ahead(a, a.owner[k], line, nullptr, 0);
        const typename L::O own = L::owners(L::load_index(a.owner + k, count), a.owner[k], a.owner[k + count - 1]);
        const auto gi = [&](const double* base) { return L::gather_owners(base, own); };
        const Separation<L> s = separation<L>(a, gi, L::load_index(a.index + k, count));
        const typename L::M apart = L::ge(s.r2, s.rsum * s.rsum);
        for (int c = 0; c < 3; ++c) L::store_where(a.history_out + c * e + k, apart, count, zero);
        kept += L::compress(out + kept, k, s.touch, count);
    }
    return kept;
}

// The three kernel functions of a lanes type (PairKernelFunctions).
template <class L>
struct PairKernelOf {
    static int64_t range(const PairKernelArgs& a, int64_t k0, int64_t k1, double* rows, int first) {
        if (a.prefetch_ahead) return pair_rows<L, false, true>(a, k0, k1, nullptr, rows, first);
        return pair_rows<L, false>(a, k0, k1, nullptr, rows, first);
    }
    static int64_t overlaps(const PairKernelArgs& a, int64_t k0, int64_t k1, int32_t* out) {
        if (a.prefetch_ahead) return pair_overlaps_of<L, true>(a, k0, k1, out);
        return pair_overlaps_of<L, false>(a, k0, k1, out);
    }
    static void listed(const PairKernelArgs& a, const int32_t* list, int64_t count, double* rows, int first) {
        pair_rows<L, true>(a, 0, count, list, rows, first);
    }
    static constexpr PairKernelFunctions functions{range, overlaps, listed};
};

}  // namespace saltation
