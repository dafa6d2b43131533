#include "pair_kernel.hpp"

#include "contact.hpp"
#include "neighbors.hpp"

namespace saltation {

SALTATION_CLONES
void pair_forces(const PairKernelArgs& a, int64_t k0, int64_t k1) {
    // Local restrict copies: the stores below cannot alias the inputs.
    const double *__restrict x = a.x, *__restrict y = a.y, *__restrict z = a.z;
    const double *__restrict vx = a.vx, *__restrict vy = a.vy, *__restrict vz = a.vz;
    const double *__restrict wx = a.wx, *__restrict wy = a.wy, *__restrict wz = a.wz;
    const double *__restrict rad = a.radius, *__restrict coef = a.pair_coef;
    const int32_t *__restrict owner = a.owner, *__restrict index = a.index;
    const int64_t e = a.entries;
    const double* hin = a.history_in;
    double* hout = a.history_out;  // may equal hin: same entry only
    double* __restrict out = a.out;
    int32_t* __restrict touching = a.touching;
    const double lx = a.lx, ly = a.ly, kn = a.kn, kt = a.kt, mu = a.mu, dt = a.dt;
    const double cn_scale = a.cn_scale, ct_scale = a.ct_scale;
#pragma omp simd
    for (int64_t k = k0; k < k1; ++k) {
        const int i = owner[k], j = index[k];
        const double dx = min_image(x[i] - x[j], lx);
        const double dy = min_image(y[i] - y[j], ly);
        const double dz = z[i] - z[j];
        const double r2 = dx * dx + dy * dy + dz * dz;
        const double ri = rad[i], rj = rad[j];
        const double rsum = ri + rj;
        const bool touch = r2 < rsum * rsum;
        const double rinv = rsqrt(r2);
        const double r = r2 * rinv;
        const Vec3 nrm{dx * rinv, dy * rinv, dz * rinv};
        const Vec3 vr{vx[i] - vx[j], vy[i] - vy[j], vz[i] - vz[j]};
        const Vec3 wr{ri * wx[i] + rj * wx[j], ri * wy[i] + rj * wy[j], ri * wz[i] + rj * wz[j]};
        const double c = coef[k];
        const ContactForce cf = contact_force(nrm, rsum - r, vr, wr, kn, kt, mu,
                                              {cn_scale * c, ct_scale * c}, dt,
                                              {hin[k], hin[e + k], hin[2 * e + k]});
        // A pair that does not overlap exerts nothing and forgets its history.
        hout[k] = touch ? cf.xi.x : 0.0;
        hout[e + k] = touch ? cf.xi.y : 0.0;
        hout[2 * e + k] = touch ? cf.xi.z : 0.0;
        out[k] = touch ? cf.force.x : 0.0;
        out[e + k] = touch ? cf.force.y : 0.0;
        out[2 * e + k] = touch ? cf.force.z : 0.0;
        out[3 * e + k] = touch ? cf.n_x_ft.x : 0.0;
        out[4 * e + k] = touch ? cf.n_x_ft.y : 0.0;
        out[5 * e + k] = touch ? cf.n_x_ft.z : 0.0;
        touching[k] = touch ? 1 : 0;
    }
}

}  // namespace saltation
