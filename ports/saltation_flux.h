/* saltation_flux.h - the flux law Q(u*, delta_s) in C99, single header.
 *
 * Paper: Eqs 5-8 and SI Eq. 16 (see docs/law.md). SI units; covers in grain
 * diameters. Q = 0 at and below the threshold u*t. Coefficients are those
 * of saltation.law.PUBLISHED; pass your own struct to use a refit.
 */
#ifndef SALTATION_FLUX_H
#define SALTATION_FLUX_H
#include <math.h>

typedef struct {
    double ustar_t_inf, a_inf, b_inf, C_t, c_t, C_a, c_a, c_b, C_b;
} saltation_law;

static const saltation_law SALTATION_PUBLISHED = {0.165, 22.15, 5.28, 0.14, 0.83,
                                                   0.47,  0.76,  2.61, 0.02};

/* Eq. 6: threshold shear velocity (m/s) over a cover of s grain diameters */
static inline double saltation_threshold(const saltation_law *c, double s) {
    return c->ustar_t_inf * (1.0 - c->C_t * exp(-c->c_t * s));
}
/* Eq. 7 */
static inline double saltation_a(const saltation_law *c, double s) {
    return c->a_inf * (1.0 - c->C_a * exp(-c->c_a * s));
}
/* Eq. 8 */
static inline double saltation_b(const saltation_law *c, double s) {
    return c->b_inf * exp(-c->c_b * sqrt(s));
}
/* Eq. 5: flux (kg/(m s)); d grain size (m), rho_f air density, g gravity */
static inline double saltation_flux(const saltation_law *c, double ustar, double s, double d,
                                    double rho_f, double g) {
    const double ut = saltation_threshold(c, s);
    if (!(ustar > ut)) return 0.0;
    const double a = saltation_a(c, s), b = saltation_b(c, s);
    return a * (1.0 + b * (ustar / ut - 1.0)) * sqrt(d / g) * rho_f * (ustar * ustar - ut * ut);
}
/* SI Eq. 16: steady cover (grain diameters) from the initial cover s0 */
static inline double saltation_steady_cover(const saltation_law *c, double s0, double ustar,
                                            double d, double g) {
    const double s = s0 - c->C_b * ustar / sqrt(g * d);
    return s > 0.0 ? s : 0.0;
}
/* Q from the initial cover: SI Eq. 16 then Eq. 5 */
static inline double saltation_flux_from_initial_cover(const saltation_law *c, double ustar,
                                                       double s0, double d, double rho_f,
                                                       double g) {
    return saltation_flux(c, ustar, saltation_steady_cover(c, s0, ustar, d, g), d, rho_f, g);
}
#endif
