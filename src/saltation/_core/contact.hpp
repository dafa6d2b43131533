// The pair contact law: linear spring-dashpot with tangential history and a
// Coulomb cap, LAMMPS `pair gran/hooke/history` semantics (Silbert et al. 2001).
// DESIGN §2.2; paper SI Eqs 2-6 (SI Eq. 3 normal force, SI Eq. 4 tangential
// force, SI Eq. 6 torque).
//
// Each pair is evaluated once (half neighbour list); the force on j is the
// exact negative of the force on i, so Newton's third law holds to the bit.
#pragma once
#include <cmath>

namespace saltation {

struct Vec3 {
    double x, y, z;
};

inline Vec3 cross(const Vec3& a, const Vec3& b) {
    return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
inline double dot(const Vec3& a, const Vec3& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }

// Per-pair damping coefficients c (kg/s): the force is -c v.
struct Damping {
    double cn, ct;
};

// Result of one contact evaluation, as seen by grain i.
struct ContactForce {
    Vec3 force;    // total contact force on i (N); -force acts on j
    Vec3 n_x_ft;   // n x F_t (N); the torque on i is -R_i n x F_t, on j -R_j n x F_t (SI Eq. 6)
};

// n: unit normal from j to i; overlap > 0 (m); vr = v_i - v_j (m/s);
// wr = R_i w_i + R_j w_j (m/s, vector);
// xi: tangential displacement history (m), updated in place.
inline ContactForce contact_force(const Vec3& n, double overlap, const Vec3& vr, const Vec3& wr,
                                  double kn, double kt, double mu,
                                  const Damping& c, double dt, double* xi) {
    // SI Eq. 3: normal spring-dashpot on the normal relative velocity.
    const double vnn = dot(vr, n);
    const Vec3 vn{vnn * n.x, vnn * n.y, vnn * n.z};
    const double fn_mag = kn * overlap - c.cn * vnn;
    const Vec3 fn{fn_mag * n.x, fn_mag * n.y, fn_mag * n.z};

    // Relative tangential velocity at the contact point, rotation included:
    // v_t = v_ij - v_n - (R_i w_i + R_j w_j) x n.
    const Vec3 wxn = cross(wr, n);
    const Vec3 vt{vr.x - vn.x - wxn.x, vr.y - vn.y - wxn.y, vr.z - vn.z - wxn.z};

    // Keep the stored displacement in the current tangent plane: remove its
    // normal part and restore its magnitude (a rotation, DESIGN §2.2). The
    // rescale factor is 1/sqrt(1 - q), q = (xi.n)^2/|xi|^2; for q < 1e-4 its
    // series to q^3 is exact to rounding (next term < 3e-17) and avoids a sqrt.
    const double xi_mag2 = xi[0] * xi[0] + xi[1] * xi[1] + xi[2] * xi[2];
    if (xi_mag2 > 0.0) {
        const double xin = xi[0] * n.x + xi[1] * n.y + xi[2] * n.z;
        const double px = xi[0] - xin * n.x, py = xi[1] - xin * n.y, pz = xi[2] - xin * n.z;
        const double q = xin * xin / xi_mag2;
        double s;
        if (q < 1e-4)
            s = 1.0 + q * (0.5 + q * (0.375 + q * 0.3125));
        else if (q < 1.0)
            s = 1.0 / std::sqrt(1.0 - q);
        else
            s = 0.0;  // history parallel to the normal: no tangential part left
        xi[0] = px * s;
        xi[1] = py * s;
        xi[2] = pz * s;
    }
    xi[0] += vt.x * dt;
    xi[1] += vt.y * dt;
    xi[2] += vt.z * dt;

    // SI Eq. 4 (LAMMPS form): F_t = -k_t xi - c_t v_t, capped at mu |F_n|.
    Vec3 ft{-kt * xi[0] - c.ct * vt.x, -kt * xi[1] - c.ct * vt.y, -kt * xi[2] - c.ct * vt.z};
    const double ft_mag2 = dot(ft, ft);
    const double ft_max = mu * std::fabs(fn_mag);
    if (ft_mag2 > ft_max * ft_max) {
        {
            const double s = ft_max / std::sqrt(ft_mag2);
            ft = {ft.x * s, ft.y * s, ft.z * s};
            // Reset the history to match the capped force (Coulomb sliding).
            const double inv_kt = 1.0 / kt;
            xi[0] = -(ft.x + c.ct * vt.x) * inv_kt;
            xi[1] = -(ft.y + c.ct * vt.y) * inv_kt;
            xi[2] = -(ft.z + c.ct * vt.z) * inv_kt;
        }
    }

    return {{fn.x + ft.x, fn.y + ft.y, fn.z + ft.z}, cross(n, ft)};
}

}  // namespace saltation
