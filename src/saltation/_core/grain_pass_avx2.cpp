// The per-grain passes (grain_pass.hpp) on 4 grains at a time with AVX2.
// This file alone is compiled with -march=x86-64-v3 -ffp-contract=off
// (CMakeLists.txt); System calls it only when the AVX2 pair kernel is in
// use, so only on a CPU that has those instructions. The operations are the
// scalar passes' (System::sum_forces, kick_range, drift_range_of,
// prepare_drag with drag_factors), in the same order and without fused
// multiply-adds, so the result is bit for bit the scalar one. The floor
// contacts and hop tracking, which few grains need, are called back into
// System one grain at a time. It includes nothing whose out-of-line copies
// another file could pick up (std containers). The branches to rare work
// carry __builtin_expect, so that GCC lays that work out of the way of the
// loops' common path (docs/benchmarks/README.md, item 32).
#include <immintrin.h>

#include <cstdint>
#include <cstring>

#include "avx2_util.hpp"
#include "grain_pass.hpp"
#include "pair_kernel.hpp"  // kRowWidth, RowSlot

namespace saltation {

namespace {
using namespace avx2;

// Lane masks as 4 bits (lane l: bit l) and as vector comparisons.
SALTATION_INLINE unsigned bits_below(int count) { return (1u << count) - 1u; }
SALTATION_INLINE v4l lanes_of(unsigned bits) {
    const __m256i bit = _mm256_setr_epi64x(1, 2, 4, 8);
    return (v4l)_mm256_cmpeq_epi64(_mm256_and_si256(_mm256_set1_epi64x(bits), bit), bit);
}
SALTATION_INLINE __m128i lanes32_of(unsigned bits) {  // the same as 4 int32 lanes
    const __m128i bit = _mm_setr_epi32(1, 2, 4, 8);
    return _mm_cmpeq_epi32(_mm_and_si128(_mm_set1_epi32(bits), bit), bit);
}
SALTATION_INLINE unsigned bits_of(v4l lanes) { return (unsigned)_mm256_movemask_pd((__m256d)lanes); }
SALTATION_INLINE v4d select(unsigned bits, v4d a, v4d b) { return lanes_of(bits) ? a : b; }

// The lanes l < count where the byte p[l] is not 0 (a whole group: one 4-byte read).
SALTATION_INLINE unsigned nonzero_bytes(const uint8_t* p, int count) {
    if (count == 4) {
        int32_t bytes;
        std::memcpy(&bytes, p, 4);
        const __m128i zero = _mm_cmpeq_epi8(_mm_cvtsi32_si128(bytes), _mm_setzero_si128());
        return ~(unsigned)_mm_movemask_epi8(zero) & 0xFu;
    }
    unsigned bits = 0;
    for (int l = 0; l < count; ++l) bits |= (p[l] != 0) << l;
    return bits;
}

// The partitions whose rows hold grain g (bit p: lo[p] <= g < hi[p]), and the
// next grain where that can change: the set is the same for every grain in
// [g, next).
struct RowCover {
    unsigned partitions;
    int next;
};
SALTATION_INLINE RowCover row_cover(const GrainPassArgs& a, int g) {
    RowCover c{0u, INT32_MAX};
    for (int p = 0; p < a.partitions; ++p) {
        if (a.lo[p] <= g && g < a.hi[p]) c.partitions |= 1u << p;
        if (a.lo[p] > g && a.lo[p] < c.next) c.next = a.lo[p];
        if (a.hi[p] > g && a.hi[p] < c.next) c.next = a.hi[p];
    }
    return c;
}

SALTATION_INLINE unsigned gt(v4d a, v4d b) { return bits_of(a > b); }

// 4 x 4 transpose: out[c][l] = in[l][c].
SALTATION_INLINE void transpose4(const v4d (&in)[4], v4d (&out)[4]) {
    const __m256d t0 = _mm256_unpacklo_pd((__m256d)in[0], (__m256d)in[1]);  // a0 b0 a2 b2
    const __m256d t1 = _mm256_unpackhi_pd((__m256d)in[0], (__m256d)in[1]);  // a1 b1 a3 b3
    const __m256d t2 = _mm256_unpacklo_pd((__m256d)in[2], (__m256d)in[3]);
    const __m256d t3 = _mm256_unpackhi_pd((__m256d)in[2], (__m256d)in[3]);
    out[0] = (v4d)_mm256_permute2f128_pd(t0, t2, 0x20);
    out[1] = (v4d)_mm256_permute2f128_pd(t1, t3, 0x20);
    out[2] = (v4d)_mm256_permute2f128_pd(t0, t2, 0x31);
    out[3] = (v4d)_mm256_permute2f128_pd(t1, t3, 0x31);
}

// The drift of the mobile lanes of grains i..i+3 at the velocities v, with
// the periodic wrap and the top wall (whose reflection flips v[2] in place;
// the caller stores v), positions, image counts and references stored; m
// gets the maximum of the skin criterion over the mobile lanes
// (System::drift_range_of).
SALTATION_INLINE void drift4(const KickDriftArgs& a, int i, int count, unsigned mobile, v4d (&v)[3], v4d& m) {
    const v4l move = lanes_of(mobile);
    v4d x = load(a.x + i, count), y = load(a.y + i, count), z = load(a.z + i, count);
    x = move ? x + a.dt * v[0] : x;
    y = move ? y + a.dt * v[1] : y;
    z = move ? z + a.dt * v[2] : z;
    // periodic x (with the image count) and y
    const v4l x_hi = move & (x >= a.lx), x_lo = move & ~x_hi & (x < 0.0);
    x = x_hi ? x - a.lx : x;
    x = x_lo ? x + a.lx : x;
    const v4l y_hi = move & (y >= a.ly), y_lo = move & ~y_hi & (y < 0.0);
    y = y_hi ? y - a.ly : y;
    y = y_lo ? y + a.ly : y;
    // The image count and the reference position follow a wrap (KickDriftArgs).
    if (__builtin_expect(bits_of(x_hi | x_lo | y_hi | y_lo) != 0, 0)) {
        for (unsigned b = bits_of(x_hi | x_lo); b; b &= b - 1) {
            const int l = __builtin_ctz(b);
            a.image_x[i + l] += x_hi[l] ? 1 : -1;
            if (a.ref_x) a.ref_x[i + l] -= x_hi[l] ? a.lx : -a.lx;
        }
        if (a.ref_x) {
            for (unsigned b = bits_of(y_hi | y_lo); b; b &= b - 1) {
                const int l = __builtin_ctz(b);
                a.ref_y[i + l] -= y_hi[l] ? a.ly : -a.ly;
            }
        }
    }
    // specular top wall (DESIGN §2.3)
    unsigned reflect = 0;
    if (a.top_wall) {
        const v4d r = load(a.radius + i, count);
        reflect = mobile & gt(z + r, v4d{} + a.lz) & gt(v[2], v4d{});
        if (__builtin_expect(reflect != 0, 0)) {
            z = select(reflect, 2.0 * (a.lz - r) - z, z);
            v[2] = select(reflect, -v[2], v[2]);
        }
    }
    store(a.x + i, count, x);
    store(a.y + i, count, y);
    store(a.z + i, count, z);
    v4d q;
    if (!a.exact) {
        q = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
        if (reflect) q = v4d{} + INFINITY;
    } else if (a.ref_x) {
        // No minimum image: the references follow the wraps (KickDriftArgs).
        const v4d dx = x - load(a.ref_x + i, count), dy = y - load(a.ref_y + i, count);
        const v4d dz = z - load(a.ref_z + i, count);
        const v4d hs = load(a.half_skin + i, count);
        q = dx * dx + dy * dy + dz * dz - hs * hs;
    } else {
        return;
    }
    m = (move & (q > m)) ? q : m;  // the scalar max keeps m where q is not larger
}

// The drift's running maximum before the first grain (drift_range_of).
SALTATION_INLINE v4d drift_start(const KickDriftArgs& a) {
    return v4d{} + (a.exact && !a.ref_x ? INFINITY : 0.0);
}

SALTATION_INLINE double lane_max(v4d m) {
    double r = m[0];
    for (int l = 1; l < 4; ++l) r = m[l] > r ? m[l] : r;
    return r;
}

// The drag of grains i..i+3 (Eq. 1), as System::prepare_drag and
// drag_factors, in two steps. First the wind there: each grain's wind cell
// (Wind::cell_of, -1 below h0) for the lanes in `in`, and u(z), which comes
// back from System for the lanes in `wanted` above h0 (0 elsewhere).
struct Wind4 {
    v4d u;
    __m128i cell;
};
SALTATION_INLINE Wind4 wind4(const DragArgs& w, unsigned in, unsigned wanted, v4d z) {
    const v4d zr = z - w.h0;
    const unsigned above = in & gt(zr, v4d{});
    v4d u{};
    __m128i cell = _mm_set1_epi32(-1);
    if (above) {  // few groups: those at the bed's surface and in flight
        alignas(16) int32_t cells[4] = {-1, -1, -1, -1};
        for (unsigned m = above; m; m &= m - 1) {
            const int l = __builtin_ctz(m);
            const double k = zr[l] / w.dz;
            cells[l] = k < w.cells ? (int)k : w.cells - 1;
            if (wanted >> l & 1u) u[l] = w.velocity(w.system, z[l], cells[l]);
        }
        cell = _mm_load_si128((const __m128i*)cells);
    }
    return {u, cell};
}
}  // namespace

int sum_forces_avx2(const GrainPassArgs& args, int lo, int hi, DragBins* bins, const BlockSums& sums,
                    double& drift_max) {
    const GrainPassArgs a = args;  // a local copy: the stores cannot alias its fields
    KickDriftArgs kd{};
    if (a.drift) kd = *a.drift;
    v4d moved = drift_start(kd);
    const bool damped = a.viscous_damping != 0.0;
    // The drag and the ground's x-force summed as the scalar pass sums them:
    // grain i in partial sum i % 8, here lane i % 4 of half (i / 4) % 2.
    v4d drag[2] = {}, ground[2] = {};
    const auto end_block = [&](int b) {  // its sums, partial sums in order
        double d = 0.0, g = 0.0;
        for (int h = 0; h < 2; ++h)
            for (int l = 0; l < 4; ++l) d += drag[h][l], g += ground[h][l];
        sums.drag[b] = d;
        sums.ground[b] = g;
        drag[0] = drag[1] = ground[0] = ground[1] = v4d{};
    };
    __m128i top = _mm_set1_epi32(-1);  // the highest wind cell of a grain, per lane
    // A local copy: the other threads' bins may share its cache line.
    DragBins bin = bins ? *bins : DragBins{};
    RowCover cover{0u, lo};  // found at the first group
    // Grain g's row of partition p starts at row_base[p] + kRowWidth g doubles
    // (an integer: it may lie before the partition's rows).
    uintptr_t row_base[kMaxRowPartitions] = {};
    for (int p = 0; p < a.partitions; ++p)
        row_base[p] = (uintptr_t)a.rows[p] - sizeof(double) * kRowWidth * (uintptr_t)a.lo[p];
    // The drag of a block's grains (grain g at g % kSumBlock), found before
    // the block's other work, in loops of their own: first the wind at each
    // grain, with the branch on z > h0 that mispredicts at the bed's surface
    // (item 30); then v_r and the factor k (a + |v_r|^(2/3))^(3/2) (Eq. 1,
    // drag_factor) in three loops: the factor's chain (the cube root's
    // Newton steps, a square root) is long, and the groups' chains overlap
    // only in loops as short as these (item 32). Nothing of the block's
    // other work changes z or v of a grain before its own group.
    static_assert(kCbrtSteps == 4, "the loops below take the cube root's Newton steps 1 + 2 + 1");
    alignas(32) double drag_rx[kSumBlock], drag_factor[kSumBlock], drag_x[kSumBlock], drag_r[kSumBlock];
    alignas(16) int32_t drag_cell[kSumBlock];
    for (int i = lo; i < hi; i += 4) {
        const int count = hi - i < 4 ? hi - i : 4;
        const int half = (i >> 2) & 1;  // (i / 4) % 2, i >= 0
        if (i % kSumBlock == 0) {  // lo is a multiple of kSumBlock (grain_pass.hpp)
            if (i > lo) end_block(i / kSumBlock - 1);
            if (a.wind) {
                const DragArgs& w = *a.wind;
                const int end = hi - i < kSumBlock ? hi : i + kSumBlock;
                for (int g = i; g < end; g += 4) {  // u, for now in drag_rx
                    const int n = end - g < 4 ? end - g : 4;
                    const unsigned in = bits_below(n), mobile = in & ~nonzero_bytes(a.frozen + g, n);
                    const Wind4 w4 = wind4(w, in, mobile, load(a.z + g, n));
                    _mm256_store_pd(drag_rx + g - i, (__m256d)w4.u);
                    _mm_store_si128((__m128i*)(drag_cell + g - i), w4.cell);
                }
                for (int g = i; g < end; g += 4) {  // v_r, x = |v_r|^2, the seed and a step
                    const int n = end - g < 4 ? end - g : 4;
                    const v4d rx = load(a.vx + g, n) - (v4d)_mm256_load_pd(drag_rx + g - i);
                    const v4d vy = load(a.vy + g, n), vz = load(a.vz + g, n);
                    const v4d x = rx * rx + vy * vy + vz * vz;
                    const v4d r = inv_cbrt_step_lanes(x, inv_cbrt_seed_lanes<v4d, v4u>(x));
                    _mm256_store_pd(drag_rx + g - i, (__m256d)rx);
                    _mm256_store_pd(drag_x + g - i, (__m256d)x);
                    _mm256_store_pd(drag_r + g - i, (__m256d)r);
                }
                for (int g = i; g < end; g += 4) {  // two steps
                    const v4d x = (v4d)_mm256_load_pd(drag_x + g - i);
                    const v4d r = (v4d)_mm256_load_pd(drag_r + g - i);
                    _mm256_store_pd(drag_r + g - i, (__m256d)inv_cbrt_step_lanes(x, inv_cbrt_step_lanes(x, r)));
                }
                for (int g = i; g < end; g += 4) {  // the last step, |v_r|^(2/3) = x r^2, the factor
                    const int n = end - g < 4 ? end - g : 4;
                    const v4d x = (v4d)_mm256_load_pd(drag_x + g - i);
                    const v4d r = inv_cbrt_step_lanes(x, (v4d)_mm256_load_pd(drag_r + g - i));
                    const v4d s = load(w.a + g, n) + x * r * r;
                    const v4d factor = load(w.k + g, n) * s * (v4d)_mm256_sqrt_pd((__m256d)s);
                    _mm256_store_pd(drag_factor + g - i, (__m256d)factor);
                }
            }
        }
        if (__builtin_expect(i >= cover.next, 0)) cover = row_cover(a, i);
        const bool same_cover = i + count <= cover.next;  // the same partitions for the whole group
        // The pair sums: each lane's rows, zeroed once read, in partition
        // order (the lanes unrolled, so that the sums stay in registers).
        // Grain g's row of partition p, added to sum_lo and sum_hi:
        const auto take_row = [&](int p, int g, v4d& sum_lo, v4d& sum_hi) {
            double* r = (double*)(row_base[p] + sizeof(double) * kRowWidth * (uintptr_t)g);
            sum_lo += (v4d)_mm256_load_pd(r);
            sum_hi += (v4d)_mm256_load_pd(r + 4);
            _mm256_store_pd(r, _mm256_setzero_pd());
            _mm256_store_pd(r + 4, _mm256_setzero_pd());
        };
        v4d row_lo[4], row_hi[4];
        if (__builtin_expect(count == 4 && same_cover && __builtin_popcount(cover.partitions) == 1, 1)) {
            // Most groups: one partition's rows, and no loop over partitions.
            const int p = __builtin_ctz(cover.partitions);
#pragma GCC unroll 4
            for (int l = 0; l < 4; ++l) {
                v4d sum_lo{}, sum_hi{};
                take_row(p, i + l, sum_lo, sum_hi);
                row_lo[l] = sum_lo;
                row_hi[l] = sum_hi;
            }
        } else {
#pragma GCC unroll 4
            for (int l = 0; l < 4; ++l) {
                v4d sum_lo{}, sum_hi{};
                unsigned ps = l >= count ? 0u : same_cover ? cover.partitions : row_cover(a, i + l).partitions;
                for (; ps; ps &= ps - 1) take_row(__builtin_ctz(ps), i + l, sum_lo, sum_hi);
                row_lo[l] = sum_lo;
                row_hi[l] = sum_hi;
            }
        }
        v4d sum[8];  // sum[slot]: that slot of the 4 grains
        {
            v4d s_lo[4], s_hi[4];
            transpose4(row_lo, s_lo);
            transpose4(row_hi, s_hi);
            for (int c = 0; c < 4; ++c) sum[c] = s_lo[c], sum[4 + c] = s_hi[c];
        }
        const unsigned in = bits_below(count);
        const unsigned mobile = in & ~nonzero_bytes(a.frozen + i, count);
        const v4l move = lanes_of(mobile);
        const v4d mi = load(a.mass + i, count), ri = load(a.radius + i, count);
        const v4d vx = load(a.vx + i, count), vy = load(a.vy + i, count), vz = load(a.vz + i, count);
        const v4d wx = load(a.wx + i, count), wy = load(a.wy + i, count), wz = load(a.wz + i, count);
        v4d f[3], t[3];
        if (damped) {  // global viscous damping (bed preparation only), as sum_forces<.., true>
            const double visc = a.viscous_damping;
            f[0] = -visc * mi * vx;
            f[1] = -visc * mi * vy;
            f[2] = -mi * a.gravity - visc * mi * vz;
            const v4d vi = visc / select(mobile, load(a.inv_inertia + i, count), v4d{} + 1.0);
            t[0] = -vi * wx;
            t[1] = -vi * wy;
            t[2] = -vi * wz;
        } else {
            f[0] = f[1] = v4d{};
            f[2] = -mi * a.gravity;
            t[0] = t[1] = t[2] = v4d{};
        }
        if (a.wind) {
            // Eq. 1: F = -(pi d^2/8) rho_f C_d |v_r| v_r, v_r = v - u(z) x
            const int b = i % kSumBlock;
            const v4d rx = (v4d)_mm256_load_pd(drag_rx + b), factor = (v4d)_mm256_load_pd(drag_factor + b);
            const __m128i cell = _mm_load_si128((const __m128i*)(drag_cell + b));
            top = _mm_max_epi32(top, cell);
            const v4d dx = -factor * rx;
            f[0] += dx;
            f[1] -= factor * vy;
            f[2] -= factor * vz;
            drag[half] = move ? drag[half] + dx : drag[half];
            const unsigned binned =
                mobile & (unsigned)_mm_movemask_ps(_mm_castsi128_ps(_mm_cmpgt_epi32(cell, _mm_set1_epi32(-1))));
            if (__builtin_expect(bins && binned, 0)) {  // in grain order, as the scalar pass appends them
                for (unsigned m = binned; m; m &= m - 1) {
                    const int l = __builtin_ctz(m);
                    bin.cell[bin.count] = drag_cell[b + l];
                    bin.dx[bin.count++] = dx[l];
                }
            }
        }
        unsigned touching = 0;  // on the floor
        if (a.floor) {
            const v4d overlap = ri - load(a.z + i, count);
            touching = mobile & gt(overlap, v4d{});
            if (__builtin_expect(touching != 0, 0)) {  // per grain; the touching lanes then take f + F, t - R n x F_t
                // Zeroed by vector stores: as `= {}`, GCC 12 writes two `rep stosq`,
                // which start slowly (item 32).
                alignas(32) double force[3][4], torque[3][4];
                for (int c = 0; c < 3; ++c) {
                    _mm256_store_pd(force[c], _mm256_setzero_pd());
                    _mm256_store_pd(torque[c], _mm256_setzero_pd());
                }
                for (unsigned m = touching; m; m &= m - 1) {
                    const int l = __builtin_ctz(m);
                    const ContactForce cf = a.floor_contact(a.system, i + l, overlap[l], a.update_history);
                    const double fc[3] = {cf.force.x, cf.force.y, cf.force.z};
                    const double nc[3] = {cf.n_x_ft.x, cf.n_x_ft.y, cf.n_x_ft.z};
                    for (int c = 0; c < 3; ++c) force[c][l] = fc[c], torque[c][l] = ri[l] * nc[c];
                }
                for (int c = 0; c < 3; ++c) {
                    f[c] = select(touching, f[c] + (v4d)_mm256_load_pd(force[c]), f[c]);
                    t[c] = select(touching, t[c] - (v4d)_mm256_load_pd(torque[c]), t[c]);
                }
                ground[half] = select(touching, ground[half] + (v4d)_mm256_load_pd(force[0]), ground[half]);
            }
            if (a.update_history) {  // no floor contact: no floor history
                const unsigned clear = mobile & ~touching;
                double* h = a.floor_history + 3 * (int64_t)i;
                if (clear == 0xFu) {
                    for (int q = 0; q < 3; ++q) _mm256_storeu_pd(h + 4 * q, _mm256_setzero_pd());
                } else {
                    for (unsigned m = clear; m; m &= m - 1) {
                        double* hl = h + 3 * __builtin_ctz(m);
                        hl[0] = hl[1] = hl[2] = 0.0;
                    }
                }
            }
        }
        const v4d zero{};
        const v4d f0 = move ? f[0] + sum[kRowFx] : zero, f1 = move ? f[1] + sum[kRowFy] : zero;
        const v4d f2 = move ? f[2] + sum[kRowFz] : zero;
        // SI Eq. 6: the torque of the contacts is -R n x F_t.
        const v4d t0 = move ? t[0] - ri * sum[kRowNx] : zero, t1 = move ? t[1] - ri * sum[kRowNy] : zero;
        const v4d t2 = move ? t[2] - ri * sum[kRowNz] : zero;
        // The contacts: the pairs' count, and the floor's.
        const __m128i pairs = _mm256_cvttpd_epi32((__m256d)sum[kRowContacts]);
        const __m128i on_floor = _mm_and_si128(lanes32_of(touching), _mm_set1_epi32(1));
        alignas(16) int32_t nc[4];
        _mm_store_si128((__m128i*)nc, _mm_and_si128(_mm_add_epi32(pairs, on_floor), lanes32_of(mobile)));
        ground[half] = move ? ground[half] + sum[kRowGroundFx] : ground[half];
        if (!a.kick_next) {  // else nothing reads them before the next pass (GrainPassArgs)
            store(a.fx + i, count, f0);
            store(a.fy + i, count, f1);
            store(a.fz + i, count, f2);
            store(a.tx + i, count, t0);
            store(a.ty + i, count, t1);
            store(a.tz + i, count, t2);
        }
        if (count == 4) _mm_storeu_si128((__m128i*)(a.contacts + i), _mm_load_si128((const __m128i*)nc));
        else
            for (int l = 0; l < count; ++l) a.contacts[i + l] = nc[l];
        if (a.kick_h != 0.0) {
            // The second half kick, then hop tracking for a grain in flight or with no contact.
            const v4d hm = a.kick_h * load(a.inv_mass + i, count), hw = a.kick_h * load(a.inv_inertia + i, count);
            double* vel[3] = {a.vx, a.vy, a.vz};
            double* omega[3] = {a.wx, a.wy, a.wz};
            const v4d force[3] = {f0, f1, f2}, torque[3] = {t0, t1, t2};
            const v4d v_was[3] = {vx, vy, vz}, w_was[3] = {wx, wy, wz};
            v4d v[3] = {vx, vy, vz}, w[3] = {wx, wy, wz};
            // v and w to the lanes in `bits`, the others rewritten as they were.
            const auto store_v_w = [&](unsigned bits) {
                const bool all = bits == in;  // most groups: no select
                for (int c = 0; c < 3; ++c) {
                    store(vel[c] + i, count, all ? v[c] : select(bits, v[c], v_was[c]));
                    store(omega[c] + i, count, all ? w[c] : select(bits, w[c], w_was[c]));
                }
            };
            const auto kick = [&] {  // a half kick of v and w
                for (int c = 0; c < 3; ++c) {
                    v[c] += hm * force[c];
                    w[c] += hw * torque[c];
                }
            };
            kick();
            const unsigned no_contact =
                (unsigned)_mm_movemask_ps(_mm_castsi128_ps(_mm_cmpeq_epi32(_mm_load_si128((const __m128i*)nc), _mm_setzero_si128())));
            const unsigned hop = mobile & (nonzero_bytes(a.airborne + i, count) | no_contact);
            // The full-step velocities: for hop tracking, which reads them,
            // and unless the next kick follows, for the step's end.
            const unsigned full = a.kick_next ? hop : mobile;
            if (__builtin_expect(full != 0, 0)) store_v_w(full);
            for (unsigned m = hop; m; m &= m - 1) a.track_hop(a.system, i + __builtin_ctz(m));
            if (a.kick_next) {  // the next step's first half kick, as kick_drift_avx2 would do it
                kick();
                if (a.drift) drift4(kd, i, count, mobile, v, moved);  // and its drift
                store_v_w(mobile);
            }
        }
    }
    if (hi > lo) end_block((hi - 1) / kSumBlock);
    if (a.drift) drift_max = lane_max(moved);
    if (bins) *bins = bin;
    alignas(16) int32_t tops[4];
    _mm_store_si128((__m128i*)tops, top);
    int highest = -1;
    for (const int t : tops) highest = t > highest ? t : highest;
    return highest;
}

double kick_drift_avx2(const KickDriftArgs& args, int lo, int hi) {
    const KickDriftArgs a = args;
    v4d m = drift_start(a);
    for (int i = lo; i < hi; i += 4) {
        const int count = hi - i < 4 ? hi - i : 4;
        // The kick, every grain (a frozen one has 1/m = 1/I = 0 and stays at rest).
        const v4d hm = a.half_dt * load(a.inv_mass + i, count), hw = a.half_dt * load(a.inv_inertia + i, count);
        v4d v[3];
        double* vel[3] = {a.vx, a.vy, a.vz};
        double* omega[3] = {a.wx, a.wy, a.wz};
        const double* force[3] = {a.fx, a.fy, a.fz};
        const double* torque[3] = {a.tx, a.ty, a.tz};
        for (int c = 0; c < 3; ++c) {
            v[c] = load(vel[c] + i, count) + hm * load(force[c] + i, count);
            store(omega[c] + i, count, load(omega[c] + i, count) + hw * load(torque[c] + i, count));
        }
        // The drift, mobile grains only.
        const unsigned mobile = bits_below(count) & ~nonzero_bytes(a.frozen + i, count);
        drift4(a, i, count, mobile, v, m);
        for (int c = 0; c < 3; ++c) store(vel[c] + i, count, v[c]);
    }
    return lane_max(m);
}

}  // namespace saltation
