// The loop of the pair kernel (pair_kernel.hpp), written once over a lanes
// type L (contact.hpp): L::W entries per iteration. Besides the arithmetic of
// contact.hpp, L supplies
//   I load_index(const int32_t* p, int count)      entries p[0..count)
//   T gather(const double* base, I idx)             base[idx] per lane
//   O owners(const int32_t* p, int count)           the owners p[0..count) (sorted),
//   T gather_owners(const double* base, const O& o) base[owner] per lane, and
//   I index_of(const O& o)                          their indices
//   T load(const double* p, int count), void store(double* p, int count, T v)
//   M load_flags(const uint8_t* p, int count)       p[l] != 0 per lane
//   void add_rows(double* rows, I i, I j, const T (&v)[kRowWidth], int count, int first)
// where add_rows adds v to row i and its Newton III mirror to row j (rows
// starts at grain `first`), lane by lane in entry order. Lanes past `count`
// (the end of the range) are never stored.
#pragma once
#include <algorithm>

#include "contact.hpp"
#include "pair_kernel.hpp"

namespace saltation {

// Minimum-image separation along a periodic axis (neighbors.hpp), per lane.
template <class L>
SALTATION_INLINE typename L::T min_image_lanes(typename L::T d, double length) {
    const double half = 0.5 * length;
    return L::select(d > half, d - length, L::select(d < -half, d + length, d));
}

template <class L>
SALTATION_INLINE void pair_rows(const PairKernelArgs& args, int64_t k0, int64_t k1, double* rows,
                               int first) {
    // A local copy: the row stores cannot alias it, so its fields stay in registers.
    const PairKernelArgs a = args;
    using T = typename L::T;
    using I = typename L::I;
    const int64_t e = a.entries;
    const T zero = L::splat(0.0), one = L::splat(1.0);
    for (int64_t k = k0; k < k1; k += L::W) {
        const int count = (int)std::min<int64_t>(L::W, k1 - k);
        const typename L::O own = L::owners(a.owner + k, count);
        const I j = L::load_index(a.index + k, count);
        const auto gi = [&](const double* base) { return L::gather_owners(base, own); };
        const T dx = min_image_lanes<L>(gi(a.x) - L::gather(a.x, j), a.lx);
        const T dy = min_image_lanes<L>(gi(a.y) - L::gather(a.y, j), a.ly);
        const T dz = gi(a.z) - L::gather(a.z, j);
        const T r2 = dx * dx + dy * dy + dz * dz;
        const T ri = gi(a.radius), rj = L::gather(a.radius, j);
        const T rsum = ri + rj;
        const typename L::M touch = r2 < rsum * rsum;
        const T rinv = L::rsqrt(r2);
        const T r = r2 * rinv;
        const Vec3T<T> nrm{dx * rinv, dy * rinv, dz * rinv};
        const Vec3T<T> vr{gi(a.vx) - L::gather(a.vx, j), gi(a.vy) - L::gather(a.vy, j),
                          gi(a.vz) - L::gather(a.vz, j)};
        const Vec3T<T> wr{ri * gi(a.wx) + rj * L::gather(a.wx, j),
                          ri * gi(a.wy) + rj * L::gather(a.wy, j),
                          ri * gi(a.wz) + rj * L::gather(a.wz, j)};
        const T c = L::load(a.pair_coef + k, count);
        const Vec3T<T> xi0{L::load(a.history_in + k, count), L::load(a.history_in + e + k, count),
                           L::load(a.history_in + 2 * e + k, count)};
        const ContactForceT<T> cf = contact_force_lanes<L>(
            nrm, rsum - r, vr, wr, a.kn, a.kt, a.mu, {a.cn_scale * c, a.ct_scale * c}, a.dt, xi0);
        // A pair that does not overlap exerts nothing and forgets its history.
        L::store(a.history_out + k, count, L::select(touch, cf.xi.x, zero));
        L::store(a.history_out + e + k, count, L::select(touch, cf.xi.y, zero));
        L::store(a.history_out + 2 * e + k, count, L::select(touch, cf.xi.z, zero));
        const T fx = L::select(touch, cf.force.x, zero);
        const T v[kRowWidth] = {fx,
                                L::select(touch, cf.force.y, zero),
                                L::select(touch, cf.force.z, zero),
                                L::select(touch, cf.n_x_ft.x, zero),
                                L::select(touch, cf.n_x_ft.y, zero),
                                L::select(touch, cf.n_x_ft.z, zero),
                                L::select(touch, one, zero),
                                L::select(L::load_flags(a.to_frozen + k, count), fx, zero)};
        L::add_rows(rows, L::index_of(own), j, v, count, first);
    }
}

}  // namespace saltation
