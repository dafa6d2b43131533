// The per-grain passes (grain_pass.hpp) on 8 grains at a time.
// This file alone is compiled with -march=x86-64-v4 -ffp-contract=off
// (CMakeLists.txt); System calls it only when the AVX-512 pair kernel is
// in use, so only on a CPU that has those instructions. It includes nothing
// whose out-of-line copies another file could pick up (std containers).
#include <immintrin.h>

#include "avx512_util.hpp"
#include "grain_pass.hpp"
#include "pair_kernel.hpp"  // kRowWidth, RowSlot

namespace saltation {

namespace {
typedef unsigned long long v8u __attribute__((vector_size(64)));

// The contact law's lanes (contact.hpp) for the floor contacts of 8 grains:
// the operations of ScalarLanes, its rsqrt (the bit-level seed and four
// Newton steps) and sqrt included, so that each lane is bit for bit
// System::floor_contact.
struct FloorLanes : Avx512MaskLanes {
    static SALTATION_INLINE T rsqrt(T a) {
        T y = (T)(0x5FE6EB50C7B537A9ULL - ((v8u)a >> 1));
        const T h = 0.5 * a;
        for (int step = 0; step < 4; ++step) y *= 1.5 - h * y * y;
        return y;
    }
    static SALTATION_INLINE T sqrt(T a) { return (T)_mm512_sqrt_pd((__m512d)a); }
};

// The floor contacts (normal +z) of grains i..i+7 where `touching`, as
// System::floor_contact; the other lanes compute on zeros. With
// update_history, stores the touching grains' new floor history.
SALTATION_INLINE ContactForceT<v8d> floor_contacts(const GrainPassArgs& a, int i, __mmask8 touching,
                                                   __m512d overlap, __m512d ri, __m512d mi,
                                                   const __m512d (&v)[3], const __m512d (&w)[3]) {
    const v8d zero{}, one = FloorLanes::splat(1.0);
    // Lane l's history is floor_history[3 (i + l) + c].
    const __m256i at = _mm256_add_epi32(_mm256_set1_epi32(3 * i), _mm256_setr_epi32(0, 3, 6, 9, 12, 15, 18, 21));
    v8d xi0[3];
    for (int c = 0; c < 3; ++c)
        xi0[c] = (v8d)_mm512_mask_i32gather_pd(_mm512_setzero_pd(), touching,
                                              _mm256_add_epi32(at, _mm256_set1_epi32(c)), a.floor_history, 8);
    const v8d r = (v8d)_mm512_maskz_mov_pd(touching, ri), m = (v8d)_mm512_maskz_mov_pd(touching, mi);
    const DampingT<v8d> damp = a.damping.of<FloorLanes>(m);
    const auto lane = [&](__m512d x) { return (v8d)_mm512_maskz_mov_pd(touching, x); };
    const Vec3T<v8d> up{zero, zero, one}, xi_before{xi0[0], xi0[1], xi0[2]};
    const ContactForceT<v8d> cf = contact_force_lanes<FloorLanes>(
        up, lane(overlap), {lane(v[0]), lane(v[1]), lane(v[2])},
        {r * lane(w[0]), r * lane(w[1]), r * lane(w[2])}, a.kn, a.kt, a.mu, damp,
        a.floor_dt, xi_before, rotation_scale<FloorLanes>(up, xi_before));
    if (a.update_history) {
        const v8d xi[3] = {cf.xi.x, cf.xi.y, cf.xi.z};
        for (int c = 0; c < 3; ++c)
            _mm512_mask_i32scatter_pd(a.floor_history, touching, _mm256_add_epi32(at, _mm256_set1_epi32(c)),
                                      (__m512d)xi[c], 8);
    }
    return cf;
}
}  // namespace

namespace {
// The drift of the mobile grains among i..i+7 at the velocities v, with the
// periodic wrap and the top wall (whose reflection flips v[2] in place; the
// caller stores v), positions, image counts and references stored; m gets
// the maximum of the skin criterion over the mobile lanes (System::drift_range).
// Returns the lanes reflected.
SALTATION_INLINE __mmask8 drift8(const KickDriftArgs& a, int i, __mmask8 in, __mmask8 mobile,
                                 __m512d (&v)[3], __m512d& m) {
    const __m512d dt = _mm512_set1_pd(a.dt), zero = _mm512_setzero_pd();
    const __m512d lx = _mm512_set1_pd(a.lx), ly = _mm512_set1_pd(a.ly), lz = _mm512_set1_pd(a.lz);
    __m512d x = _mm512_maskz_loadu_pd(in, a.x + i), y = _mm512_maskz_loadu_pd(in, a.y + i);
    __m512d z = _mm512_maskz_loadu_pd(in, a.z + i);
    x = _mm512_mask_add_pd(x, mobile, x, _mm512_mul_pd(dt, v[0]));
    y = _mm512_mask_add_pd(y, mobile, y, _mm512_mul_pd(dt, v[1]));
    z = _mm512_mask_add_pd(z, mobile, z, _mm512_mul_pd(dt, v[2]));
    // periodic x (with the image count) and y
    const __mmask8 x_hi = mobile & _mm512_cmp_pd_mask(x, lx, _CMP_GE_OQ);
    const __mmask8 x_lo = mobile & ~x_hi & _mm512_cmp_pd_mask(x, zero, _CMP_LT_OQ);
    x = _mm512_mask_sub_pd(x, x_hi, x, lx);
    x = _mm512_mask_add_pd(x, x_lo, x, lx);
    // The image count and the reference position follow a wrap (KickDriftArgs).
    if (x_hi | x_lo) {
        const __m256i one = _mm256_set1_epi32(1);
        __m256i img = _mm256_maskz_loadu_epi32(in, a.image_x + i);
        img = _mm256_mask_add_epi32(img, x_hi, img, one);
        img = _mm256_mask_sub_epi32(img, x_lo, img, one);
        _mm256_mask_storeu_epi32(a.image_x + i, in, img);
        if (a.ref_x) {
            __m512d rx = _mm512_maskz_loadu_pd(in, a.ref_x + i);
            rx = _mm512_mask_sub_pd(rx, x_hi, rx, lx);
            rx = _mm512_mask_add_pd(rx, x_lo, rx, lx);
            _mm512_mask_storeu_pd(a.ref_x + i, x_hi | x_lo, rx);
        }
    }
    const __mmask8 y_hi = mobile & _mm512_cmp_pd_mask(y, ly, _CMP_GE_OQ);
    const __mmask8 y_lo = mobile & ~y_hi & _mm512_cmp_pd_mask(y, zero, _CMP_LT_OQ);
    y = _mm512_mask_sub_pd(y, y_hi, y, ly);
    y = _mm512_mask_add_pd(y, y_lo, y, ly);
    if ((y_hi | y_lo) && a.ref_x) {
        __m512d ry = _mm512_maskz_loadu_pd(in, a.ref_y + i);
        ry = _mm512_mask_sub_pd(ry, y_hi, ry, ly);
        ry = _mm512_mask_add_pd(ry, y_lo, ry, ly);
        _mm512_mask_storeu_pd(a.ref_y + i, y_hi | y_lo, ry);
    }
    // specular top wall (DESIGN §2.3)
    __mmask8 reflect = 0;
    if (a.top_wall) {
        const __m512d r = _mm512_maskz_loadu_pd(in, a.radius + i);
        reflect = mobile & _mm512_cmp_pd_mask(_mm512_add_pd(z, r), lz, _CMP_GT_OQ) &
                  _mm512_cmp_pd_mask(v[2], zero, _CMP_GT_OQ);
        if (reflect) {
            const __m512d two = _mm512_set1_pd(2.0), sign = _mm512_set1_pd(-0.0);
            z = _mm512_mask_sub_pd(z, reflect, _mm512_mul_pd(two, _mm512_sub_pd(lz, r)), z);
            v[2] = _mm512_mask_xor_pd(v[2], reflect, v[2], sign);
        }
    }
    _mm512_mask_storeu_pd(a.x + i, in, x);
    _mm512_mask_storeu_pd(a.y + i, in, y);
    _mm512_mask_storeu_pd(a.z + i, in, z);
    // The skin criterion (drift_range).
    __m512d q;
    if (!a.exact) {
        q = _mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(v[0], v[0]), _mm512_mul_pd(v[1], v[1])),
                          _mm512_mul_pd(v[2], v[2]));
        if (reflect) q = _mm512_set1_pd(INFINITY);
    } else if (a.ref_x) {
        // No minimum image: the references follow the wraps (KickDriftArgs).
        const __m512d dx = _mm512_sub_pd(x, _mm512_maskz_loadu_pd(in, a.ref_x + i));
        const __m512d dy = _mm512_sub_pd(y, _mm512_maskz_loadu_pd(in, a.ref_y + i));
        const __m512d dz = _mm512_sub_pd(z, _mm512_maskz_loadu_pd(in, a.ref_z + i));
        const __m512d hs = _mm512_maskz_loadu_pd(in, a.half_skin + i);
        q = _mm512_sub_pd(_mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(dx, dx), _mm512_mul_pd(dy, dy)),
                                        _mm512_mul_pd(dz, dz)),
                          _mm512_mul_pd(hs, hs));
    } else {
        return reflect;
    }
    m = _mm512_mask_max_pd(m, mobile, m, q);
    return reflect;
}

// The drift's running maximum before the first grain (drift_range).
SALTATION_INLINE __m512d drift_start(const KickDriftArgs& a) {
    return _mm512_set1_pd(a.exact && !a.ref_x ? INFINITY : 0.0);
}

// The drag of grains i..i+7 (Eq. 1), as System::prepare_drag and
// drag_factors: rx = v_x - u(z) and the factor k (a + |v_r|^(2/3))^(3/2)
// (drag_factor); cell: each grain's wind cell (Wind::cell_of, -1 below h0).
// u(z) comes back from System for the lanes in `wanted` above h0.
struct Drag8 {
    __m512d rx, factor;
    __m256i cell;
};
SALTATION_INLINE Drag8 drag8(const DragArgs& w, int i, __mmask8 in, __mmask8 wanted, __m512d z,
                             __m512d vx, __m512d vy, __m512d vz) {
    const __m512d zero = _mm512_setzero_pd();
    const __m512d zr = _mm512_sub_pd(z, _mm512_set1_pd(w.h0));
    const __mmask8 above = in & _mm512_cmp_pd_mask(zr, zero, _CMP_GT_OQ);
    __m256i cell = _mm256_set1_epi32(-1);
    __m512d u = zero;
    if (above) {
        const __m512d k = _mm512_maskz_div_pd(above, zr, _mm512_set1_pd(w.dz));
        const __mmask8 inside = above & _mm512_cmp_pd_mask(k, _mm512_set1_pd((double)w.cells), _CMP_LT_OQ);
        cell = _mm256_mask_mov_epi32(cell, above, _mm256_set1_epi32(w.cells - 1));
        cell = _mm256_mask_mov_epi32(cell, inside, _mm512_cvttpd_epi32(k));
        alignas(64) double zs[8], us[8];
        alignas(32) int32_t cs[8];
        _mm512_store_pd(zs, z);
        _mm256_store_si256((__m256i*)cs, cell);
        for (unsigned m = above & wanted; m; m &= m - 1) {
            const int l = __builtin_ctz(m);
            us[l] = w.velocity(w.system, zs[l], cs[l]);
        }
        u = _mm512_maskz_load_pd(above & wanted, us);
    }
    const v8d rx = (v8d)_mm512_sub_pd(vx, u), y = (v8d)vy, zz = (v8d)vz;
    const v8d s =
        (v8d)_mm512_maskz_loadu_pd(in, w.a + i) + cbrt_nonneg_lanes<v8d, v8u>(rx * rx + y * y + zz * zz);
    const v8d factor = (v8d)_mm512_maskz_loadu_pd(in, w.k + i) * s * (v8d)_mm512_sqrt_pd((__m512d)s);
    return {(__m512d)rx, (__m512d)factor, cell};
}
}  // namespace

int sum_forces_avx512(const GrainPassArgs& args, int lo, int hi, DragBins* bins, const BlockSums& sums,
                      double& drift_max) {
    const GrainPassArgs a = args;  // a local copy: the stores cannot alias its fields
    KickDriftArgs kd{};
    if (a.drift) kd = *a.drift;
    __m512d moved = drift_start(kd);  // the drift's maximum (kick_drift_avx512)
    const __m512d zero = _mm512_setzero_pd();
    const __m512d g = _mm512_set1_pd(a.gravity), visc = _mm512_set1_pd(a.viscous_damping);
    const __m512d neg_visc = _mm512_set1_pd(-a.viscous_damping);
    const __m512d kick_h = _mm512_set1_pd(a.kick_h);
    const __m512d sign = _mm512_set1_pd(-0.0);  // xor: exact negation, as unary minus
    __m512d ground = zero, drag = zero;  // lane l: the grains l + 8k of a block (sum_forces)
    const auto end_block = [&](int b) {  // its sums, lanes in order
        alignas(64) double lanes[8];
        double d = 0.0, g = 0.0;
        _mm512_store_pd(lanes, drag);
        for (const double x : lanes) d += x;
        _mm512_store_pd(lanes, ground);
        for (const double x : lanes) g += x;
        sums.drag[b] = d;
        sums.ground[b] = g;
        drag = ground = zero;
    };
    __m256i top = _mm256_set1_epi32(-1);  // the highest wind cell, per lane
    // A local copy: the other threads' bins may share its cache line.
    DragBins bin = bins ? *bins : DragBins{};
    // The drag of grains j..j+7. Each group's is computed one group ahead,
    // so that its chain of products and its square root overlap the rest of
    // the group before (it reads only the group's own state).
    const auto drag_of = [&](int j) {
        const __mmask8 in = lanes_below(hi - j < 8 ? hi - j : 8);
        const __mmask8 mobile =
            in & _mm_cmpeq_epi8_mask(_mm_maskz_loadu_epi8(in, a.frozen + j), _mm_setzero_si128());
        return drag8(*a.wind, j, in, mobile, _mm512_maskz_loadu_pd(in, a.z + j),
                     _mm512_maskz_loadu_pd(in, a.vx + j), _mm512_maskz_loadu_pd(in, a.vy + j),
                     _mm512_maskz_loadu_pd(in, a.vz + j));
    };
    Drag8 ahead{};
    if (a.wind && lo < hi) ahead = drag_of(lo);
    for (int i = lo; i < hi; i += 8) {
        const int count = hi - i < 8 ? hi - i : 8;
        const __mmask8 in = lanes_below(count);
        if (i > lo && i % kSumBlock == 0) end_block(i / kSumBlock - 1);
        // The pair sums: each lane's rows, zeroed once read, in partition order.
        __m512d row[8];
        for (int l = 0; l < 8; ++l) row[l] = zero;
        for (int p = 0; p < a.partitions; ++p) {
            const int l0 = a.lo[p] > i ? a.lo[p] - i : 0;
            const int l1 = a.hi[p] - i < count ? a.hi[p] - i : count;
            for (int l = l0; l < l1; ++l) {
                double* r = a.rows[p] + (int64_t)kRowWidth * (i + l - a.lo[p]);
                row[l] = _mm512_add_pd(row[l], _mm512_load_pd(r));
                _mm512_store_pd(r, zero);
            }
        }
        __m512d sum[8];  // sum[slot]: that slot of the 8 grains
        transpose8x8(row, sum);

        const __m128i frozen8 = _mm_maskz_loadu_epi8(in, a.frozen + i);
        const __mmask8 mobile = in & _mm_cmpeq_epi8_mask(frozen8, _mm_setzero_si128());
        const __m512d mi = _mm512_maskz_loadu_pd(in, a.mass + i);
        const __m512d ri = _mm512_maskz_loadu_pd(in, a.radius + i);
        const __m512d vx = _mm512_maskz_loadu_pd(in, a.vx + i), vy = _mm512_maskz_loadu_pd(in, a.vy + i);
        const __m512d vz = _mm512_maskz_loadu_pd(in, a.vz + i);
        const __m512d wx = _mm512_maskz_loadu_pd(in, a.wx + i), wy = _mm512_maskz_loadu_pd(in, a.wy + i);
        const __m512d wz = _mm512_maskz_loadu_pd(in, a.wz + i);
        // f = -visc m v - m g z; t = -(visc I) w (sum_forces)
        const __m512d nvm = _mm512_mul_pd(neg_visc, mi);
        __m512d f[3] = {_mm512_mul_pd(nvm, vx), _mm512_mul_pd(nvm, vy),
                        _mm512_sub_pd(_mm512_mul_pd(_mm512_xor_pd(mi, sign), g),
                                      _mm512_mul_pd(_mm512_mul_pd(visc, mi), vz))};
        __m512d vi = zero;
        if (a.viscous_damping != 0.0)
            vi = _mm512_maskz_div_pd(mobile, visc, _mm512_maskz_loadu_pd(in, a.inv_inertia + i));
        const __m512d nvi = _mm512_xor_pd(vi, sign);
        __m512d t[3] = {_mm512_mul_pd(nvi, wx), _mm512_mul_pd(nvi, wy), _mm512_mul_pd(nvi, wz)};
        if (a.wind) {
            // Eq. 1: F = -(pi d^2/8) rho_f C_d |v_r| v_r, v_r = v - u(z) x
            const Drag8 d8 = ahead;
            if (i + 8 < hi) ahead = drag_of(i + 8);
            top = _mm256_max_epi32(top, d8.cell);
            const __m512d fac = d8.factor;
            const __m512d dx = _mm512_mul_pd(_mm512_xor_pd(fac, sign), d8.rx);
            f[0] = _mm512_add_pd(f[0], dx);
            f[1] = _mm512_sub_pd(f[1], _mm512_mul_pd(fac, vy));
            f[2] = _mm512_sub_pd(f[2], _mm512_mul_pd(fac, vz));
            drag = _mm512_mask_add_pd(drag, mobile, drag, dx);
            const __mmask8 binned = mobile & _mm256_cmpgt_epi32_mask(d8.cell, _mm256_set1_epi32(-1));
            if (bins && binned) {  // in grain order, as the scalar pass appends them
                _mm256_mask_compressstoreu_epi32(bin.cell + bin.count, binned, d8.cell);
                _mm512_mask_compressstoreu_pd(bin.dx + bin.count, binned, dx);
                bin.count += __builtin_popcount(binned);
            }
        }
        __m512d floor_fx = zero;
        __mmask8 touching = 0;  // on the floor
        if (a.floor) {
            const __m512d overlap = _mm512_sub_pd(ri, _mm512_maskz_loadu_pd(in, a.z + i));
            touching = mobile & _mm512_cmp_pd_mask(overlap, zero, _CMP_GT_OQ);
            if (touching) {
                const ContactForceT<v8d> cf =
                    floor_contacts(a, i, touching, overlap, ri, mi, {vx, vy, vz}, {wx, wy, wz});
                const v8d force[3] = {cf.force.x, cf.force.y, cf.force.z};
                const v8d n_x_ft[3] = {cf.n_x_ft.x, cf.n_x_ft.y, cf.n_x_ft.z};
                for (int c = 0; c < 3; ++c) {
                    f[c] = _mm512_mask_add_pd(f[c], touching, f[c], (__m512d)force[c]);
                    t[c] = _mm512_mask_sub_pd(t[c], touching, t[c], _mm512_mul_pd(ri, (__m512d)n_x_ft[c]));
                }
                floor_fx = _mm512_maskz_mov_pd(touching, (__m512d)force[0]);
            }
            if (a.update_history) {  // no floor contact: no floor history
                const unsigned clear = mobile & ~touching;
                uint32_t bits = 0;
                for (int l = 0; l < 8; ++l)
                    if (clear >> l & 1u) bits |= 7u << (3 * l);
                double* h = a.floor_history + 3 * (int64_t)i;
                _mm512_mask_storeu_pd(h, (__mmask8)bits, zero);
                _mm512_mask_storeu_pd(h + 8, (__mmask8)(bits >> 8), zero);
                _mm512_mask_storeu_pd(h + 16, (__mmask8)(bits >> 16), zero);
            }
        }
        const __m512d f0 = _mm512_maskz_add_pd(mobile, f[0], sum[kRowFx]);
        const __m512d f1 = _mm512_maskz_add_pd(mobile, f[1], sum[kRowFy]);
        const __m512d f2 = _mm512_maskz_add_pd(mobile, f[2], sum[kRowFz]);
        // SI Eq. 6: the torque of the contacts is -R n x F_t.
        const __m512d t0 = _mm512_maskz_sub_pd(mobile, t[0], _mm512_mul_pd(ri, sum[kRowNx]));
        const __m512d t1 = _mm512_maskz_sub_pd(mobile, t[1], _mm512_mul_pd(ri, sum[kRowNy]));
        const __m512d t2 = _mm512_maskz_sub_pd(mobile, t[2], _mm512_mul_pd(ri, sum[kRowNz]));
        const __m256i pairs = _mm512_cvttpd_epi32(sum[kRowContacts]);
        const __m256i nc = _mm256_maskz_mov_epi32(
            mobile, _mm256_mask_add_epi32(pairs, touching, pairs, _mm256_set1_epi32(1)));
        if (!a.kick_next) {  // else nothing reads them before the next pass (GrainPassArgs)
            _mm512_mask_storeu_pd(a.fx + i, in, f0);
            _mm512_mask_storeu_pd(a.fy + i, in, f1);
            _mm512_mask_storeu_pd(a.fz + i, in, f2);
            _mm512_mask_storeu_pd(a.tx + i, in, t0);
            _mm512_mask_storeu_pd(a.ty + i, in, t1);
            _mm512_mask_storeu_pd(a.tz + i, in, t2);
        }
        _mm256_mask_storeu_epi32(a.contacts + i, in, nc);
        // The ground's x-force on these grains: the floor's, then the frozen partners'.
        ground = _mm512_mask_add_pd(ground, touching, ground, floor_fx);
        ground = _mm512_mask_add_pd(ground, mobile, ground, sum[kRowGroundFx]);
        if (a.kick_h != 0.0) {
            // The second half kick, then hop tracking for a grain in flight or with no contact.
            const __m512d hm = _mm512_mul_pd(kick_h, _mm512_maskz_loadu_pd(in, a.inv_mass + i));
            const __m512d hw = _mm512_mul_pd(kick_h, _mm512_maskz_loadu_pd(in, a.inv_inertia + i));
            double* vel[3] = {a.vx, a.vy, a.vz};
            double* omega[3] = {a.wx, a.wy, a.wz};
            const __m512d force[3] = {f0, f1, f2}, torque[3] = {t0, t1, t2};
            __m512d v[3] = {vx, vy, vz}, w[3] = {wx, wy, wz};
            const auto kick = [&] {  // a half kick of v and w
                for (int c = 0; c < 3; ++c) {
                    v[c] = _mm512_add_pd(v[c], _mm512_mul_pd(hm, force[c]));
                    w[c] = _mm512_add_pd(w[c], _mm512_mul_pd(hw, torque[c]));
                }
            };
            kick();
            const __m128i air8 = _mm_maskz_loadu_epi8(in, a.airborne + i);
            const __mmask8 hop = mobile & (_mm_cmpneq_epi8_mask(air8, _mm_setzero_si128()) |
                                           _mm256_cmpeq_epi32_mask(nc, _mm256_setzero_si256()));
            // The full-step velocities: for hop tracking, which reads them,
            // and unless the next kick follows, for the step's end.
            const __mmask8 full = a.kick_next ? hop : mobile;
            if (full)
                for (int c = 0; c < 3; ++c) {
                    _mm512_mask_storeu_pd(vel[c] + i, full, v[c]);
                    _mm512_mask_storeu_pd(omega[c] + i, full, w[c]);
                }
            for (unsigned m = hop; m; m &= m - 1) a.track_hop(a.system, i + __builtin_ctz(m));
            if (a.kick_next) {  // the next step's first half kick, as kick_drift_avx512 would do it
                kick();
                if (a.drift) drift8(kd, i, in, mobile, v, moved);  // and its drift
                for (int c = 0; c < 3; ++c) {
                    _mm512_mask_storeu_pd(vel[c] + i, mobile, v[c]);
                    _mm512_mask_storeu_pd(omega[c] + i, mobile, w[c]);
                }
            }
        }
    }
    if (hi > lo) end_block((hi - 1) / kSumBlock);
    if (a.drift) drift_max = _mm512_reduce_max_pd(moved);
    if (bins) *bins = bin;
    alignas(32) int32_t tops[8];
    _mm256_store_si256((__m256i*)tops, top);
    int highest = -1;
    for (const int t : tops) highest = t > highest ? t : highest;
    return highest;
}

double kick_drift_avx512(const KickDriftArgs& args, int lo, int hi) {
    const KickDriftArgs a = args;
    const __m512d h = _mm512_set1_pd(a.half_dt);
    __m512d m = drift_start(a);
    for (int i = lo; i < hi; i += 8) {
        const int count = hi - i < 8 ? hi - i : 8;
        const __mmask8 in = lanes_below(count);
        // The kick, every grain (a frozen one has 1/m = 1/I = 0 and stays at rest).
        const __m512d hm = _mm512_mul_pd(h, _mm512_maskz_loadu_pd(in, a.inv_mass + i));
        const __m512d hw = _mm512_mul_pd(h, _mm512_maskz_loadu_pd(in, a.inv_inertia + i));
        __m512d v[3];
        double* vel[3] = {a.vx, a.vy, a.vz};
        double* omega[3] = {a.wx, a.wy, a.wz};
        const double* force[3] = {a.fx, a.fy, a.fz};
        const double* torque[3] = {a.tx, a.ty, a.tz};
        for (int c = 0; c < 3; ++c) {
            v[c] = _mm512_add_pd(_mm512_maskz_loadu_pd(in, vel[c] + i),
                                 _mm512_mul_pd(hm, _mm512_maskz_loadu_pd(in, force[c] + i)));
            _mm512_mask_storeu_pd(omega[c] + i, in,
                                  _mm512_add_pd(_mm512_maskz_loadu_pd(in, omega[c] + i),
                                                _mm512_mul_pd(hw, _mm512_maskz_loadu_pd(in, torque[c] + i))));
        }
        // The drift, mobile grains only.
        const __m128i frozen8 = _mm_maskz_loadu_epi8(in, a.frozen + i);
        const __mmask8 mobile = in & _mm_cmpeq_epi8_mask(frozen8, _mm_setzero_si128());
        drift8(a, i, in, mobile, v, m);
        for (int c = 0; c < 3; ++c) _mm512_mask_storeu_pd(vel[c] + i, in, v[c]);
    }
    return _mm512_reduce_max_pd(m);
}

}  // namespace saltation
