"""The flux law Q(u*, delta_s): paper Eqs 5-8, SI Eqs 9, 10 and 16 (DESIGN §2.6).

    Q    = a [1 + b (u*/u*t - 1)] sqrt(d/g) (tau - tau_t),  tau = rho_f u*^2    (Eq. 5)
    u*t  = u*t_inf (1 - C_t exp(-c_t delta_s/d))                                (Eq. 6)
    a    = a_inf (1 - C_a exp(-c_a delta_s/d))                                  (Eq. 7)
    b    = b_inf exp(-c_b sqrt(delta_s/d))                                      (Eq. 8)
    delta_s/d = (delta_0/d - C_b u*/sqrt(g d)) H(...)                            (SI Eq. 16)

Q = 0 for u* <= u*t. b_inf is b at delta_s = 0 (Eq. 8), whatever the paper's
wording. Covers are in grain diameters d; u* in m/s; Q in kg/(m s).
Every function takes numpy arrays (broadcast) or xarray DataArrays (xarray
out, with units).
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np
import xarray as xr

G = 9.81  # m/s^2
RHO_F = 1.225  # kg/m^3
RHO_P = 2650.0  # kg/m^3
D_M = 200e-6  # m

SOURCE = (
    "Kamath, Parteli et al., 'Scaling laws in Aeolian sand transport under low sand "
    "availability' (Eqs 5-9, SI Eq. 16); coefficients fitted for delta_s <= 10 d_m"
)


@dataclass(frozen=True)
class LawCoefficients:
    """Coefficients of Eqs 5-8 and SI Eq. 16 (immutable)."""

    ustar_t_inf: float = 0.165  # m/s
    a_inf: float = 22.15
    b_inf: float = 5.28
    C_t: float = 0.14
    c_t: float = 0.83
    C_a: float = 0.47
    c_a: float = 0.76
    c_b: float = 2.61
    C_b: float = 0.02
    C_u: float = 1.68  # Eq. 9 (momentum-balance factor), not used by Q itself
    source: str = SOURCE

    FITTED = ("ustar_t_inf", "a_inf", "b_inf", "C_t", "c_t", "C_a", "c_a", "c_b")

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "LawCoefficients":
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(d) - names
        if unknown:
            raise ValueError(f"unknown coefficient(s): {', '.join(sorted(unknown))}")
        return cls(**d)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2)

    @classmethod
    def from_json(cls, text: str) -> "LawCoefficients":
        return cls.from_dict(json.loads(text))

    def to_toml(self) -> str:
        lines = ["[law]"]
        for k, v in self.to_dict().items():
            lines.append(f'{k} = {json.dumps(v)}')
        return "\n".join(lines) + "\n"

    @classmethod
    def from_toml(cls, text: str) -> "LawCoefficients":
        from .scenario import tomllib
        return cls.from_dict(tomllib.loads(text)["law"])


PUBLISHED = LawCoefficients()


# --- input checking -----------------------------------------------------------

def _check(name: str, value, *, positive: bool = False):
    """Raise ValueError naming the argument unless value is finite and >= 0 (> 0 if positive)."""
    arr = np.asarray(value.values if isinstance(value, xr.DataArray) else value, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: must be finite (got {arr[~np.isfinite(arr)].ravel()[:3]})")
    if positive and np.any(arr <= 0):
        raise ValueError(f"{name}: must be > 0")
    if np.any(arr < 0):
        raise ValueError(f"{name}: must be >= 0 (got {arr[arr < 0].ravel()[:3]})")
    return value


def _apply(func, args: dict, name: str, units: str, long_name: str):
    """Evaluate func on numpy arrays; with any DataArray input, return a DataArray."""
    if any(isinstance(v, xr.DataArray) for v in args.values()):
        out = xr.apply_ufunc(func, *args.values())
        out.name = name
        out.attrs = {"units": units, "long_name": long_name}
        return out
    res = func(*(np.asarray(v, float) for v in args.values()))
    return res if np.ndim(res) else float(res)


# --- Eqs 5-8 on plain numpy arrays (the one place each equation is written) ---

def _ustar_t_np(s, c: LawCoefficients):
    return c.ustar_t_inf * (1 - c.C_t * np.exp(-c.c_t * s))  # Eq. 6


def _a_np(s, c: LawCoefficients):
    return c.a_inf * (1 - c.C_a * np.exp(-c.c_a * s))  # Eq. 7


def _b_np(s, c: LawCoefficients):
    return c.b_inf * np.exp(-c.c_b * np.sqrt(s))  # Eq. 8


def _eq5(u, ut, a, b, d, rho_f, g):
    """Eq. 5 for given u*t, a, b; 0 at and below threshold."""
    q = a * (1 + b * (u / ut - 1)) * np.sqrt(d / g) * rho_f * (u * u - ut * ut)
    return np.where(u > ut, q, 0.0)


def _flux_np(u, s, d, rho_f, g, c: LawCoefficients):
    return _eq5(u, _ustar_t_np(s, c), _a_np(s, c), _b_np(s, c), d, rho_f, g)


# --- public functions --------------------------------------------------------

def threshold_ustar(cover_dm, coeffs: LawCoefficients = PUBLISHED):
    """u*t(delta_s) in m/s (Eq. 6); cover_dm = delta_s / d."""
    _check("cover_dm", cover_dm)
    return _apply(lambda s: _ustar_t_np(s, coeffs), {"cover_dm": cover_dm},
                  "ustar_t", "m s-1", "threshold shear velocity")


def coefficient_a(cover_dm, coeffs: LawCoefficients = PUBLISHED):
    """a(delta_s) (Eq. 7), dimensionless."""
    _check("cover_dm", cover_dm)
    return _apply(lambda s: _a_np(s, coeffs), {"cover_dm": cover_dm}, "a", "1", "flux coefficient a")


def coefficient_b(cover_dm, coeffs: LawCoefficients = PUBLISHED):
    """b(delta_s) (Eq. 8), dimensionless; b(0) = b_inf."""
    _check("cover_dm", cover_dm)
    return _apply(lambda s: _b_np(s, coeffs), {"cover_dm": cover_dm}, "b", "1", "flux coefficient b")


def flux(ustar, cover_dm, *, d=D_M, rho_f=RHO_F, g=G, coeffs: LawCoefficients = PUBLISHED):
    """Steady saturated flux Q (kg/(m s)) at shear velocity ustar (m/s) over a
    steady cover of cover_dm grain diameters (Eq. 5); 0 at and below u*t."""
    _check("ustar", ustar)
    _check("cover_dm", cover_dm)
    _check("d", d, positive=True)
    _check("rho_f", rho_f, positive=True)
    _check("g", g, positive=True)
    return _apply(lambda u, s, dd, r, gg: _flux_np(u, s, dd, r, gg, coeffs),
                  {"ustar": ustar, "cover_dm": cover_dm, "d": d, "rho_f": rho_f, "g": g},
                  "Q", "kg m-1 s-1", "saturated sand flux")


def steady_cover(initial_cover_dm, ustar, *, d=D_M, g=G, coeffs: LawCoefficients = PUBLISHED):
    """delta_s/d from delta_0/d (SI Eq. 16): the cover left at steady state."""
    _check("initial_cover_dm", initial_cover_dm)
    _check("ustar", ustar)
    _check("d", d, positive=True)
    _check("g", g, positive=True)
    return _apply(lambda c0, u, dd, gg: np.maximum(c0 - coeffs.C_b * u / np.sqrt(gg * dd), 0.0),
                  {"initial_cover_dm": initial_cover_dm, "ustar": ustar, "d": d, "g": g},
                  "cover_s", "1", "steady cover thickness in grain diameters")


def flux_from_initial_cover(ustar, initial_cover_dm, *, d=D_M, rho_f=RHO_F, g=G,
                            coeffs: LawCoefficients = PUBLISHED):
    """Q (kg/(m s)) from the initial cover delta_0/d: SI Eq. 16, then Eq. 5."""
    s = steady_cover(initial_cover_dm, ustar, d=d, g=g, coeffs=coeffs)
    return flux(ustar, s, d=d, rho_f=rho_f, g=g, coeffs=coeffs)


def q_hat(Q, *, d=D_M, rho_p=RHO_P, rho_f=RHO_F, g=G):
    """Q / (rho_p sqrt((s-1) g d^3)), s = rho_p/rho_f (SI Eq. 9)."""
    _check("d", d, positive=True)
    s = rho_p / rho_f
    return Q / (rho_p * np.sqrt((s - 1) * g * d**3))


def shields(ustar, *, d=D_M, rho_p=RHO_P, rho_f=RHO_F, g=G):
    """Theta = rho_f u*^2 / ((rho_p - rho_f) g d) (SI Eq. 10)."""
    _check("ustar", ustar)
    _check("d", d, positive=True)
    u = ustar if isinstance(ustar, xr.DataArray) else np.asarray(ustar, float)
    return rho_f * u**2 / ((rho_p - rho_f) * g * d)


# --- refitting ---------------------------------------------------------------

@dataclass(frozen=True)
class FitResult:
    coeffs: LawCoefficients
    stderr: dict
    covariance: np.ndarray
    names: tuple
    chi2: float
    dof: int

    @property
    def reduced_chi2(self) -> float:
        return self.chi2 / self.dof if self.dof > 0 else math.nan


def _table_columns(table) -> dict:
    """ustar, cover_dm, Q and optional sigma_Q as float arrays, from a pandas
    DataFrame, an xarray Dataset, a dict, or a CSV/NetCDF path."""
    import pandas as pd
    if isinstance(table, (str, Path)):
        p = Path(table)
        table = xr.open_dataset(p).to_dataframe() if p.suffix in (".nc", ".nc4") else pd.read_csv(p)
    if isinstance(table, xr.Dataset):
        table = table.to_dataframe()
    if isinstance(table, dict):
        table = pd.DataFrame(table)
    cols = {}
    for key in ("ustar", "cover_dm", "Q"):
        if key not in table:
            raise ValueError(f"table: missing column '{key}' (need ustar, cover_dm, Q, optional sigma_Q)")
        cols[key] = np.asarray(table[key], float)
    cols["sigma_Q"] = np.asarray(table["sigma_Q"], float) if "sigma_Q" in table else None
    return cols


def fit(table, *, d=D_M, rho_f=RHO_F, g=G, start: LawCoefficients = PUBLISHED) -> FitResult:
    """Weighted least squares of all coefficients of Eqs 5-8 at once.

    With sigma_Q the errors are taken as absolute (covariance (J^T W J)^-1);
    without, the covariance is scaled by the reduced chi^2."""
    from scipy.optimize import least_squares
    t = _table_columns(table)
    u, s, q = t["ustar"], t["cover_dm"], t["Q"]
    sig = t["sigma_Q"] if t["sigma_Q"] is not None else np.ones_like(q)
    names = LawCoefficients.FITTED
    x0 = np.array([getattr(start, n) for n in names])

    def model(x):
        c = dataclasses.replace(start, **dict(zip(names, x)))
        return _flux_np(u, s, d, rho_f, g, c)

    res = least_squares(lambda x: (model(x) - q) / sig, x0, x_scale="jac", method="lm")
    J = res.jac
    cov = np.linalg.pinv(J.T @ J)
    chi2 = float(np.sum(res.fun**2))
    dof = len(q) - len(names)
    if t["sigma_Q"] is None and dof > 0:
        cov *= chi2 / dof
    err = np.sqrt(np.diag(cov))
    coeffs = dataclasses.replace(start, **dict(zip(names, res.x)),
                                 source=f"refit of Eqs 5-8 to {len(q)} points")
    return FitResult(coeffs, dict(zip(names, err)), cov, names, chi2, dof)


def fit_per_cover(table, *, d=D_M, rho_f=RHO_F, g=G) -> "xr.Dataset":
    """For each distinct cover_dm, fit (a, b, u*t) of Eq. 5 (like Fig. 2b)."""
    from scipy.optimize import curve_fit
    t = _table_columns(table)
    covers = np.unique(t["cover_dm"])
    out = {k: [] for k in ("a", "b", "ustar_t", "a_err", "b_err", "ustar_t_err")}
    for c in covers:
        m = t["cover_dm"] == c
        u, q = t["ustar"][m], t["Q"][m]
        sig = t["sigma_Q"][m] if t["sigma_Q"] is not None else None

        def f(uu, a, b, ut):
            return _eq5(uu, ut, a, b, d, rho_f, g)

        p0 = [coefficient_a(c), coefficient_b(c), threshold_ustar(c)]
        p, pc = curve_fit(f, u, q, p0=p0, sigma=sig, absolute_sigma=sig is not None, maxfev=20000)
        e = np.sqrt(np.diag(pc))
        for k, v in zip(("a", "b", "ustar_t"), p):
            out[k].append(v)
        for k, v in zip(("a_err", "b_err", "ustar_t_err"), e):
            out[k].append(v)
    ds = xr.Dataset({k: ("cover_dm", np.array(v)) for k, v in out.items()},
                    coords={"cover_dm": covers})
    for k in ("ustar_t", "ustar_t_err"):
        ds[k].attrs["units"] = "m s-1"
    return ds


def plot_fig2(table, result: Optional[FitResult] = None, *, d=D_M, rho_f=RHO_F, g=G):
    """Figure in the layout of the paper's Fig. 2: (a) Q/(tau - tau_t) against
    u* - u*t per cover, inset u*t(delta_s); (b) a and b against delta_s."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    t = _table_columns(table)
    coeffs = result.coeffs if result else PUBLISHED
    per = fit_per_cover(table, d=d, rho_f=rho_f, g=g)
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 4))
    for c in np.unique(t["cover_dm"]):
        m = t["cover_dm"] == c
        ut = threshold_ustar(c, coeffs)
        u = t["ustar"][m]
        ax.plot(u - ut, t["Q"][m] / (rho_f * (u**2 - ut**2)), "o", label=f"δs = {c:g} d")
        uu = np.linspace(ut * 1.01, u.max(), 50)
        ax.plot(uu - ut, flux(uu, c, d=d, rho_f=rho_f, g=g, coeffs=coeffs) / (rho_f * (uu**2 - ut**2)), "-",
                color=ax.lines[-1].get_color())
    ax.set_xlabel("u* − u*t (m/s)")
    ax.set_ylabel("Q / (τ − τt) (s)")
    ax.legend(fontsize=7)
    ins = ax.inset_axes([0.6, 0.08, 0.35, 0.3])
    ins.errorbar(per.cover_dm, per.ustar_t, per.ustar_t_err, fmt="o", ms=3)
    cc = np.linspace(0, float(per.cover_dm.max()), 100)
    ins.plot(cc, threshold_ustar(cc, coeffs), "-")
    ins.set_xlabel("δs/d", fontsize=7)
    ins.set_ylabel("u*t", fontsize=7)
    bx.errorbar(per.cover_dm, per.a, per.a_err, fmt="o", label="a")
    bx.errorbar(per.cover_dm, per.b, per.b_err, fmt="s", label="b")
    bx.plot(cc, coefficient_a(cc, coeffs), "-", cc, coefficient_b(cc, coeffs), "-")
    bx.set_xlabel("δs / d")
    bx.legend()
    fig.tight_layout()
    return fig
