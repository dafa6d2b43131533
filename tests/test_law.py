"""The flux law (Eqs 5-8, SI Eq. 16), its refit and its C and Fortran ports."""

import ctypes
import dataclasses
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from saltation import law
from saltation.law import PUBLISHED as P

PORTS = Path(__file__).resolve().parents[1] / "ports"


def test_fully_erodible_limit():
    """delta_s -> inf: u*t = u*t_inf, b -> 0, Q = a_inf sqrt(d/g) rho_f (u*^2 - u*t_inf^2)."""
    u = np.array([0.2, 0.3, 0.5])
    q = law.flux(u, 200.0)
    ref = P.a_inf * np.sqrt(law.D_M / law.G) * law.RHO_F * (u**2 - P.ustar_t_inf**2)
    np.testing.assert_allclose(q, ref, rtol=1e-12)


def test_rigid_limit():
    assert law.threshold_ustar(0.0) == pytest.approx(P.ustar_t_inf * (1 - P.C_t), rel=1e-15)
    assert law.coefficient_a(0.0) == pytest.approx(P.a_inf * (1 - P.C_a), rel=1e-15)
    assert law.coefficient_b(0.0) == pytest.approx(P.b_inf, rel=1e-15)


@pytest.mark.parametrize("cover", [0.0, 1.0, 3.0, 15.0])
def test_continuous_at_threshold_and_increasing(cover):
    ut = law.threshold_ustar(cover)
    assert law.flux(ut, cover) == 0.0
    assert law.flux(ut * (1 - 1e-9), cover) == 0.0
    assert law.flux(ut * (1 + 1e-9), cover) < 1e-9
    u = np.linspace(ut, 1.0, 400)
    assert np.all(np.diff(law.flux(u, cover)) > 0)


def test_local_exponent_rises_as_cover_falls():
    """Quadratic -> cubic: d ln Q / d ln u* at 0.5 m/s increases as delta_s: 15 -> 0."""
    covers = np.array([15.0, 10.0, 5.0, 2.0, 1.0, 0.0])
    h = 1e-5
    expo = (np.log(law.flux(0.5 * (1 + h), covers)) - np.log(law.flux(0.5 * (1 - h), covers))) / (
        np.log1p(h) - np.log1p(-h))
    assert np.all(np.diff(expo) > 0)
    assert expo[0] == pytest.approx(2.25, abs=0.1)  # ~ 2 / (1 - (u*t/u*)^2) at large cover
    assert expo[-1] > 2.7


def test_xarray_in_xarray_out():
    u = xr.DataArray([0.3, 0.4], dims="ustar", coords={"ustar": [0.3, 0.4]})
    c = xr.DataArray([0.0, 2.0, 10.0], dims="cover")
    q = law.flux(u, c)
    assert isinstance(q, xr.DataArray) and q.dims == ("ustar", "cover")
    assert q.attrs["units"] == "kg m-1 s-1"
    np.testing.assert_array_equal(q.values, law.flux(u.values[:, None], c.values[None, :]))


def test_steady_cover_and_initial_cover_flux():
    s = law.steady_cover(2.0, 0.4)
    assert s == pytest.approx(2.0 - P.C_b * 0.4 / np.sqrt(law.G * law.D_M), rel=1e-14)
    assert law.steady_cover(0.1, 0.5) == 0.0
    assert law.flux_from_initial_cover(0.4, 2.0) == law.flux(0.4, s)


@pytest.mark.parametrize("call", [
    lambda: law.flux(-0.1, 1.0),
    lambda: law.flux(0.3, -1.0),
    lambda: law.flux(np.nan, 1.0),
    lambda: law.flux(0.3, np.inf),
    lambda: law.flux(0.3, 1.0, d=0.0),
    lambda: law.steady_cover(-1.0, 0.3),
])
def test_invalid_input_raises_naming_argument(call):
    with pytest.raises(ValueError, match=r"^(ustar|cover_dm|d|initial_cover_dm):"):
        call()


def test_coefficients_roundtrip():
    assert law.LawCoefficients.from_json(P.to_json()) == P
    assert law.LawCoefficients.from_toml(P.to_toml()) == P
    with pytest.raises(dataclasses.FrozenInstanceError):
        P.a_inf = 1.0


def synthetic_table(rng, noise=0.05):
    covers = np.array([0.0, 0.25, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0, 10.0])
    u = np.linspace(0.2, 0.7, 24)
    U, C = np.meshgrid(u, covers)
    q = law.flux(U.ravel(), C.ravel())
    return {"ustar": U.ravel(), "cover_dm": C.ravel(), "Q": q * (1 + noise * rng.normal(size=q.size)),
            "sigma_Q": noise * q}


def test_refit_recovers_published_with_honest_errors():
    rng = np.random.default_rng(0)
    res = law.fit(synthetic_table(rng))
    for n in law.LawCoefficients.FITTED:
        assert abs(getattr(res.coeffs, n) - getattr(P, n)) < 4 * res.stderr[n], n
    assert res.reduced_chi2 == pytest.approx(1.0, abs=0.5)
    # coverage: the true value within +-2 sigma in >= 90 % of repetitions
    inside = {n: 0 for n in law.LawCoefficients.FITTED}
    reps = 100
    for _ in range(reps):
        r = law.fit(synthetic_table(rng))
        for n in inside:
            inside[n] += abs(getattr(r.coeffs, n) - getattr(P, n)) <= 2 * r.stderr[n]
    for n, k in inside.items():
        assert k / reps >= 0.9, (n, k / reps)


def test_per_cover_fits():
    ds = law.fit_per_cover(synthetic_table(np.random.default_rng(1), noise=0.01))
    # a, b and u*t trade off against each other on thin covers: judge them by their errors
    for k, f in (("a", law.coefficient_a), ("b", law.coefficient_b), ("ustar_t", law.threshold_ustar)):
        assert np.all(np.abs(ds[k] - f(ds.cover_dm.values)) < 4 * ds[f"{k}_err"]), k


def _grid():
    u = np.linspace(0.0, 0.8, 17)
    s = np.array([0.0, 0.3, 1.0, 2.5, 7.0, 15.0, 40.0])
    return [(a, b) for a in u for b in s]


def _check_port(lib):
    lib.f_flux.restype = ctypes.c_double
    lib.f_flux_from_initial_cover.restype = ctypes.c_double
    for u, s in _grid():
        args = [ctypes.c_double(v) for v in (u, s, law.D_M, law.RHO_F, law.G)]
        got = lib.f_flux(*args)
        ref = law.flux(u, s)
        assert got == pytest.approx(ref, rel=1e-12, abs=1e-300)
        got0 = lib.f_flux_from_initial_cover(*args)
        assert got0 == pytest.approx(law.flux_from_initial_cover(u, s), rel=1e-12, abs=1e-300)


def test_c_port_matches_python(tmp_path):
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler")
    src = tmp_path / "shim.c"
    src.write_text(f'#include "{PORTS / "saltation_flux.h"}"\n'
                   "double f_flux(double u, double s, double d, double r, double g)"
                   "{ return saltation_flux(&SALTATION_PUBLISHED, u, s, d, r, g); }\n"
                   "double f_flux_from_initial_cover(double u, double s, double d, double r, double g)"
                   "{ return saltation_flux_from_initial_cover(&SALTATION_PUBLISHED, u, s, d, r, g); }\n")
    so = tmp_path / "libc.so"
    subprocess.run([cc, "-std=c99", "-O2", "-shared", "-fPIC", str(src), "-o", str(so), "-lm"], check=True)
    _check_port(ctypes.CDLL(str(so)))


def test_fortran_port_matches_python(tmp_path):
    fc = shutil.which("gfortran")
    if fc is None:
        pytest.skip("gfortran not installed (.ci/run installs it)")
    shim = tmp_path / "shim.f90"
    shim.write_text(
        "real(c_double) function f_flux(u, s, d, r, g) bind(c)\n"
        "  use saltation_flux\n  use iso_c_binding\n  real(c_double), value :: u, s, d, r, g\n"
        "  f_flux = saltation_flux_q(saltation_published, u, s, d, r, g)\nend function\n"
        "real(c_double) function f_flux_from_initial_cover(u, s, d, r, g) bind(c)\n"
        "  use saltation_flux\n  use iso_c_binding\n  real(c_double), value :: u, s, d, r, g\n"
        "  f_flux_from_initial_cover = saltation_flux_from_initial_cover(saltation_published, u, s, d, r, g)\n"
        "end function\n")
    so = tmp_path / "libf.so"
    subprocess.run([fc, "-std=f2008", "-O2", "-shared", "-fPIC", "-J", str(tmp_path),
                    str(PORTS / "saltation_flux.f90"), str(shim), "-o", str(so)], check=True)
    _check_port(ctypes.CDLL(str(so)))
