// The per-grain totals without wind (grain_pass.hpp) on 8 grains at a time.
// This file alone is compiled with -march=x86-64-v4 -ffp-contract=off
// (CMakeLists.txt); System calls it only when the AVX-512 pair kernel is
// in use, so only on a CPU that has those instructions. It includes nothing
// whose out-of-line copies another file could pick up (std containers).
#include <immintrin.h>

#include "avx512_transpose.hpp"
#include "grain_pass.hpp"
#include "pair_kernel.hpp"  // kRowWidth, RowSlot

namespace saltation {

void sum_forces_avx512(const GrainPassArgs& args, int lo, int hi, double& ground_sum) {
    const GrainPassArgs a = args;  // a local copy: the stores cannot alias its fields
    const __m512d zero = _mm512_setzero_pd();
    const __m512d g = _mm512_set1_pd(a.gravity), visc = _mm512_set1_pd(a.viscous_damping);
    const __m512d neg_visc = _mm512_set1_pd(-a.viscous_damping);
    const __m512d kick_h = _mm512_set1_pd(a.kick_h);
    const __m512d sign = _mm512_set1_pd(-0.0);  // xor: exact negation, as unary minus
    double ground = ground_sum;
    for (int i = lo; i < hi; i += 8) {
        const int count = hi - i < 8 ? hi - i : 8;
        const __mmask8 in = (__mmask8)((1u << count) - 1u);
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
        alignas(64) double f[3][8], t[3][8];
        _mm512_store_pd(f[0], _mm512_mul_pd(nvm, vx));
        _mm512_store_pd(f[1], _mm512_mul_pd(nvm, vy));
        _mm512_store_pd(f[2], _mm512_sub_pd(_mm512_mul_pd(_mm512_xor_pd(mi, sign), g),
                                            _mm512_mul_pd(_mm512_mul_pd(visc, mi), vz)));
        __m512d vi = zero;
        if (a.viscous_damping != 0.0)
            vi = _mm512_maskz_div_pd(mobile, visc, _mm512_maskz_loadu_pd(in, a.inv_inertia + i));
        const __m512d nvi = _mm512_xor_pd(vi, sign);
        _mm512_store_pd(t[0], _mm512_mul_pd(nvi, wx));
        _mm512_store_pd(t[1], _mm512_mul_pd(nvi, wy));
        _mm512_store_pd(t[2], _mm512_mul_pd(nvi, wz));
        alignas(64) double floor_fx[8] = {};
        alignas(32) int32_t on_floor[8] = {};
        if (a.floor) {
            const __m512d overlap = _mm512_sub_pd(ri, _mm512_maskz_loadu_pd(in, a.z + i));
            const __mmask8 touching = mobile & _mm512_cmp_pd_mask(overlap, zero, _CMP_GT_OQ);
            alignas(64) double ov[8], rr[8];
            _mm512_store_pd(ov, overlap);
            _mm512_store_pd(rr, ri);
            for (unsigned m = touching; m; m &= m - 1) {
                const int l = __builtin_ctz(m);
                const ContactForce cf = a.floor_contact(a.system, i + l, ov[l], a.update_history);
                f[0][l] += cf.force.x;
                f[1][l] += cf.force.y;
                f[2][l] += cf.force.z;
                t[0][l] -= rr[l] * cf.n_x_ft.x;
                t[1][l] -= rr[l] * cf.n_x_ft.y;
                t[2][l] -= rr[l] * cf.n_x_ft.z;
                floor_fx[l] = cf.force.x;
                on_floor[l] = 1;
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
        const __m512d f0 = _mm512_maskz_add_pd(mobile, _mm512_load_pd(f[0]), sum[kRowFx]);
        const __m512d f1 = _mm512_maskz_add_pd(mobile, _mm512_load_pd(f[1]), sum[kRowFy]);
        const __m512d f2 = _mm512_maskz_add_pd(mobile, _mm512_load_pd(f[2]), sum[kRowFz]);
        // SI Eq. 6: the torque of the contacts is -R n x F_t.
        const __m512d t0 = _mm512_maskz_sub_pd(mobile, _mm512_load_pd(t[0]), _mm512_mul_pd(ri, sum[kRowNx]));
        const __m512d t1 = _mm512_maskz_sub_pd(mobile, _mm512_load_pd(t[1]), _mm512_mul_pd(ri, sum[kRowNy]));
        const __m512d t2 = _mm512_maskz_sub_pd(mobile, _mm512_load_pd(t[2]), _mm512_mul_pd(ri, sum[kRowNz]));
        const __m256i nc = _mm256_maskz_add_epi32(
            mobile, _mm256_load_si256((const __m256i*)on_floor), _mm512_cvttpd_epi32(sum[kRowContacts]));
        _mm512_mask_storeu_pd(a.fx + i, in, f0);
        _mm512_mask_storeu_pd(a.fy + i, in, f1);
        _mm512_mask_storeu_pd(a.fz + i, in, f2);
        _mm512_mask_storeu_pd(a.tx + i, in, t0);
        _mm512_mask_storeu_pd(a.ty + i, in, t1);
        _mm512_mask_storeu_pd(a.tz + i, in, t2);
        _mm256_mask_storeu_epi32(a.contacts + i, in, nc);
        // The ground's x-force on these grains, grain by grain as the scalar pass adds it.
        alignas(64) double gfx[8];
        _mm512_store_pd(gfx, sum[kRowGroundFx]);
        for (unsigned m = mobile; m; m &= m - 1) {
            const int l = __builtin_ctz(m);
            if (on_floor[l]) ground += floor_fx[l];
            ground += gfx[l];
        }
        if (a.kick_h != 0.0) {
            // The second half kick, then hop tracking for a grain in flight or with no contact.
            const __m512d hm = _mm512_mul_pd(kick_h, _mm512_maskz_loadu_pd(in, a.inv_mass + i));
            const __m512d hw = _mm512_mul_pd(kick_h, _mm512_maskz_loadu_pd(in, a.inv_inertia + i));
            _mm512_mask_storeu_pd(a.vx + i, mobile, _mm512_add_pd(vx, _mm512_mul_pd(hm, f0)));
            _mm512_mask_storeu_pd(a.vy + i, mobile, _mm512_add_pd(vy, _mm512_mul_pd(hm, f1)));
            _mm512_mask_storeu_pd(a.vz + i, mobile, _mm512_add_pd(vz, _mm512_mul_pd(hm, f2)));
            _mm512_mask_storeu_pd(a.wx + i, mobile, _mm512_add_pd(wx, _mm512_mul_pd(hw, t0)));
            _mm512_mask_storeu_pd(a.wy + i, mobile, _mm512_add_pd(wy, _mm512_mul_pd(hw, t1)));
            _mm512_mask_storeu_pd(a.wz + i, mobile, _mm512_add_pd(wz, _mm512_mul_pd(hw, t2)));
            const __m128i air8 = _mm_maskz_loadu_epi8(in, a.airborne + i);
            const __mmask8 hop = mobile & (_mm_cmpneq_epi8_mask(air8, _mm_setzero_si128()) |
                                           _mm256_cmpeq_epi32_mask(nc, _mm256_setzero_si256()));
            for (unsigned m = hop; m; m &= m - 1) a.track_hop(a.system, i + __builtin_ctz(m));
        }
    }
    ground_sum = ground;
}

}  // namespace saltation
