// The pair contact law: linear spring-dashpot with tangential history and a
// Coulomb cap, LAMMPS `pair gran/hooke/history` semantics (Silbert et al. 2001).
// DESIGN §2.2; paper SI Eqs 2-6 (SI Eq. 3 normal force, SI Eq. 4 tangential
// force, SI Eq. 6 torque).
//
// Each pair is evaluated once (half neighbour list); the force on j is the
// exact negative of the force on i, so Newton's third law holds to the bit.
#pragma once
#include <cmath>
#include <cstdint>
#include <cstring>

// Small functions the vectorised kernels must inline: each kernel file is
// compiled for one instruction set, and a call out of it would lose its
// vector registers (pair_kernel_avx512.cpp) or its vectorisation
// (drag_kernel.cpp).
#if defined(__GNUC__)
#define SALTATION_INLINE inline __attribute__((always_inline))
#define SALTATION_INLINE_LAMBDA __attribute__((always_inline))
#else
#define SALTATION_INLINE inline
#define SALTATION_INLINE_LAMBDA
#endif

namespace saltation {

// v, rounded where it stands: the compiler may not fuse the operation that
// made it into a multiply-add with the one that uses it (an empty asm that
// the value passes through, in a floating-point or vector register).
template <class T>
SALTATION_INLINE T rounded(T v) {
#if defined(__x86_64__) || defined(__i386__)
    asm("" : "+x"(v));
#elif defined(__aarch64__)
    asm("" : "+w"(v));
#endif
    return v;
}

// Lane types for the contact law. The law below is written once, as a
// template over a "lanes" type L: L::T is one double per lane (double itself
// for the scalar floor contact, a SIMD vector in pair_kernel_avx512.cpp),
// L::M a condition per lane, and L supplies the few operations that are not
// plain arithmetic (splat, select, abs, rsqrt, any: true in some lane, and
// the comparisons lt, gt, ge of a and b, ordered: false where either is NaN).

// 1/sqrt(x) for a positive normal double, to within 2 ulp: the bit-level
// seed refined by four Newton steps (largest relative error measured over
// 1e-30..1e20: 3.4e-2, 1.8e-3, 4.6e-6, 3.2e-11, 4.4e-16). Unlike 1/std::sqrt
// it needs no divider, so a vector of lanes costs a few multiply-adds (the
// AVX2 kernel divides all the same: on AMD's Zen its multiply-add pipes are
// the scarcer, docs/benchmarks/README.md item 21).
SALTATION_INLINE double rsqrt(double x) {
    uint64_t bits;
    std::memcpy(&bits, &x, sizeof bits);
    bits = 0x5FE6EB50C7B537A9ULL - (bits >> 1);
    double y;
    std::memcpy(&y, &bits, sizeof y);
    const double hx = 0.5 * x;
    for (int step = 0; step < 4; ++step) y *= 1.5 - hx * y * y;
    return y;
}

// One lane: plain doubles.
struct ScalarLanes {
    using T = double;
    using M = bool;
    static SALTATION_INLINE T splat(double s) { return s; }
    static SALTATION_INLINE T select(M c, T a, T b) { return c ? a : b; }
    static SALTATION_INLINE T abs(T a) { return std::fabs(a); }
    static SALTATION_INLINE T rsqrt(T a) { return saltation::rsqrt(a); }
    static SALTATION_INLINE T sqrt(T a) { return std::sqrt(a); }
    static SALTATION_INLINE bool any(M c) { return c; }
    static SALTATION_INLINE M lt(T a, T b) { return a < b; }
    static SALTATION_INLINE M gt(T a, T b) { return a > b; }
    static SALTATION_INLINE M ge(T a, T b) { return a >= b; }
};

template <class T>
struct Vec3T {
    T x, y, z;
};
using Vec3 = Vec3T<double>;

template <class T>
SALTATION_INLINE Vec3T<T> cross(const Vec3T<T>& a, const Vec3T<T>& b) {
    return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}

template <class T>
SALTATION_INLINE T dot(const Vec3T<T>& a, const Vec3T<T>& b) {
    return a.x * b.x + a.y * b.y + a.z * b.z;
}

// Per-pair damping coefficients c (kg/s): the force is -c v.
template <class T>
struct DampingT {
    T cn, ct;
};
using Damping = DampingT<double>;

// The damping of a contact of effective mass m_eff (kg), DESIGN §2.2: in
// restitution mode gamma_n = gamma_t = 2 zeta sqrt(kn / m_eff), so
// c_n = c_t = factor sqrt(m_eff) with factor = 2 zeta sqrt(kn); in the
// LAMMPS convention c_n = gamma_n m_eff, c_t = gamma_t m_eff.
struct DampingLaw {
    bool restitution;
    double factor;            // sqrt(kg)/s, restitution mode
    double gamma_n, gamma_t;  // 1/s, LAMMPS convention
    template <class L>
    SALTATION_INLINE DampingT<typename L::T> of(typename L::T meff) const {
        if (restitution) {
            const typename L::T cn = factor * L::sqrt(meff);
            return {cn, cn};
        }
        return {gamma_n * meff, gamma_t * meff};
    }
};

// Result of one contact evaluation, as seen by grain i.
template <class T>
struct ContactForceT {
    Vec3T<T> force;   // total contact force on i (N); -force acts on j
    Vec3T<T> n_x_ft;  // n x F_t (N); the torque on i is -R_i n x F_t, on j -R_j n x F_t (SI Eq. 6)
    Vec3T<T> xi;      // the updated tangential history (m)
};
using ContactForce = ContactForceT<double>;

// The scale s of the history's rotation into the tangent plane (below):
// s = |xi| / |p|, p = xi - (xi.n) n, computed as |xi|^2 / sqrt(|xi|^2 |p|^2);
// 0 for a history parallel to the normal (|p| = 0), or none, which leaves
// no tangential part.
template <class L>
SALTATION_INLINE typename L::T rotation_scale(const Vec3T<typename L::T>& n, const Vec3T<typename L::T>& xi0) {
    using T = typename L::T;
    const T zero = L::splat(0.0);
    const T xin = dot(xi0, n);
    const Vec3T<T> p{xi0.x - xin * n.x, xi0.y - xin * n.y, xi0.z - xin * n.z};
    const T xi2 = dot(xi0, xi0), pp = dot(p, p);
    return L::select(L::gt(pp, zero), xi2 * L::rsqrt(xi2 * pp), zero);
}

// A contact's kinematics: vnn = v_ij.n (m/s); vt, the relative tangential
// velocity at the contact point (m/s); p = xi0 - (xi0.n) n, the history
// before this evaluation (m) without its normal part.
template <class T>
struct KinematicsT {
    T vnn;
    Vec3T<T> vt, p;
};

// Those from n, the unit normal from j to i, vr = v_i - v_j (m/s), wr =
// R_i w_i + R_j w_j (m/s, vector) and xi0, the tangential displacement
// history (m) before this evaluation. A vector kernel may find them its own
// way (pair_kernel_loop.hpp).
template <class L>
SALTATION_INLINE KinematicsT<typename L::T> kinematics_of(const Vec3T<typename L::T>& n,
                                                         const Vec3T<typename L::T>& vr,
                                                         const Vec3T<typename L::T>& wr,
                                                         const Vec3T<typename L::T>& xi0) {
    using T = typename L::T;
    const T vnn = dot(vr, n);
    // Relative tangential velocity at the contact point, rotation included:
    // v_t = v_ij - v_n - (R_i w_i + R_j w_j) x n.
    const Vec3T<T> wxn = cross(wr, n);
    const Vec3T<T> vt{vr.x - vnn * n.x - wxn.x, vr.y - vnn * n.y - wxn.y, vr.z - vnn * n.z - wxn.z};
    const T xin = dot(xi0, n);
    return {vnn, vt, {xi0.x - xin * n.x, xi0.y - xin * n.y, xi0.z - xin * n.z}};
}

// The contact law from n, the unit normal from j to i; overlap > 0 (m); the
// contact's kinematics k; s: rotation_scale(n, xi0).
//
// Written without branches (every condition is a select), so that one
// evaluation can run on a vector of contacts (pair_kernel_loop.hpp), but
// for the Coulomb cap's: most contacts of a bed stick, and an evaluation
// in which no lane slides skips it. That branch resolves only at the end
// of the evaluation's chain; with expect_sliding the cap is computed
// without waiting for it (a lane that does not slide has cap 1: the same
// result either way). If slides is not null, *slides tells whether any
// lane slid. The floor contact uses the law on one grain at a time
// (contact_force below).
template <class L>
SALTATION_INLINE ContactForceT<typename L::T> contact_force_of(
    const Vec3T<typename L::T>& n, typename L::T overlap, const KinematicsT<typename L::T>& k, double kn,
    double kt, double mu, const DampingT<typename L::T>& c, double dt, typename L::T s,
    bool expect_sliding = false, bool* slides = nullptr) {
    using T = typename L::T;
    const T vnn = k.vnn;
    const Vec3T<T>& vt = k.vt;
    const Vec3T<T>& p = k.p;
    const T one = L::splat(1.0);
    // SI Eq. 3: normal spring-dashpot on the normal relative velocity.
    const T fn_mag = kn * overlap - c.cn * vnn;

    // Keep the stored displacement in the current tangent plane: its normal
    // part removed (p) and its magnitude restored (a rotation, DESIGN §2.2):
    // xi <- p s with s = |xi| / |p| (rotation_scale), then advanced by v_t dt.
    const Vec3T<T> xi{p.x * s + vt.x * dt, p.y * s + vt.y * dt, p.z * s + vt.z * dt};

    // SI Eq. 4 (LAMMPS form): F_t = -k_t xi - c_t v_t, capped at mu |F_n|.
    Vec3T<T> ft{-kt * xi.x - c.ct * vt.x, -kt * xi.y - c.ct * vt.y, -kt * xi.z - c.ct * vt.z};
    const T ft2 = dot(ft, ft);
    const T ft_max = mu * L::abs(fn_mag);
    const typename L::M sliding = L::gt(ft2, ft_max * ft_max);
    Vec3T<T> xi_new = xi;
    const bool some_slide = L::any(sliding);
    if (slides) *slides = some_slide;
    const auto cap_ft = [&] {
        const T cap = L::select(sliding, ft_max * L::rsqrt(ft2), one);
        ft = {ft.x * cap, ft.y * cap, ft.z * cap};
        // Coulomb sliding: reset the history to match the capped force.
        const double inv_kt = kt > 0.0 ? 1.0 / kt : 0.0;
        const Vec3T<T> xi_slide{-(ft.x + c.ct * vt.x) * inv_kt, -(ft.y + c.ct * vt.y) * inv_kt,
                                -(ft.z + c.ct * vt.z) * inv_kt};
        xi_new = {L::select(sliding, xi_slide.x, xi.x), L::select(sliding, xi_slide.y, xi.y),
                  L::select(sliding, xi_slide.z, xi.z)};
    };
    // Two branches, not one on (expect_sliding || some_slide): the first
    // resolves as soon as expect_sliding is known.
    if (expect_sliding) cap_ft();
    else if (some_slide) cap_ft();
    return {{fn_mag * n.x + ft.x, fn_mag * n.y + ft.y, fn_mag * n.z + ft.z}, cross(n, ft), xi_new};
}

// The same from vr, wr and xi0 (kinematics_of).
template <class L>
SALTATION_INLINE ContactForceT<typename L::T> contact_force_lanes(
    const Vec3T<typename L::T>& n, typename L::T overlap, const Vec3T<typename L::T>& vr,
    const Vec3T<typename L::T>& wr, double kn, double kt, double mu,
    const DampingT<typename L::T>& c, double dt, const Vec3T<typename L::T>& xi0, typename L::T s) {
    return contact_force_of<L>(n, overlap, kinematics_of<L>(n, vr, wr, xi0), kn, kt, mu, c, dt, s);
}

// The contact law for one contact.
SALTATION_INLINE ContactForce contact_force(const Vec3& n, double overlap, const Vec3& vr,
                                            const Vec3& wr, double kn, double kt, double mu,
                                            const Damping& c, double dt, const Vec3& xi0) {
    return contact_force_lanes<ScalarLanes>(n, overlap, vr, wr, kn, kt, mu, c, dt, xi0,
                                            rotation_scale<ScalarLanes>(n, xi0));
}

}  // namespace saltation
