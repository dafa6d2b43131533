"""The NetCDF result schema (one self-describing file per run) and particle snapshots."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import xarray as xr

from . import __version__
from .measure import block_average, decay_length, hop_statistics, steady_onset
from .simulation import PROFILE_KEYS, RunRecord

_SERIES = {
    # name: (units, long name)
    "Q": ("kg m-1 s-1", "sand flux sum(m v_x)/A (SI Eq. 8), interval mean"),
    "Q_std": ("kg m-1 s-1", "standard deviation of Q samples within the interval"),
    "airborne_mass": ("kg m-2", "mass of grains out of contact above h0, per area"),
    "airborne_count": ("1", "number of grains out of contact above h0"),
    "h0": ("m", "bed height h0"),
    "delta": ("m", "bed thickness delta (saltation.bed definition)"),
    "drag_x": ("N", "total horizontal drag on mobile grains"),
    "ground_x": ("N", "horizontal force of floor and frozen grains on mobile grains"),
    "fluid_stress_bed": ("Pa", "fluid shear stress at the bed rho_f u_tau(h0)^2"),
    "tau_p_bed": ("Pa", "grain-borne shear stress at the bed tau_p(h0) (Eq. 4)"),
}
_PROFILES = {
    "concentration": ("1", "solid volume fraction nu(z) of mobile grains"),
    "grain_velocity": ("m s-1", "mass-weighted mean horizontal grain velocity"),
    "mass_flux": ("kg m-2 s-1", "horizontal mass flux density"),
    "wind_u": ("m s-1", "wind speed u(z)"),
    "tau_p": ("Pa", "grain-borne shear stress tau_p(z) (Eq. 4)"),
}
SUMMARY = {
    "steady_onset": ("s", "onset of steady transport detected from Q(t)"),
    "Q_mean": ("kg m-1 s-1", "steady-state mean flux"),
    "Q_err": ("kg m-1 s-1", "standard error of Q_mean (10 block averages)"),
    "delta_s": ("m", "steady-state bed thickness"),
    "delta_s_err": ("m", "standard error of delta_s"),
    "u_down": ("m s-1", "mean horizontal impact velocity u0_down (SI §S4)"),
    "u_up": ("m s-1", "mean horizontal lift-off velocity u0_up"),
    "v_up": ("m s-1", "mean vertical lift-off velocity v0_up"),
    "u0": ("m s-1", "slip velocity (u0_down + u0_up)/2 (SI Eq. 12)"),
    "l_hop": ("m", "hop length (u0_down - u0_up) v0_up / g (SI Eq. 15)"),
    "l_hop_measured": ("m", "mean measured horizontal hop length"),
    "n_hops": ("1", "number of hops with lift-off v_z >= sqrt(6 g d)"),
    "l_nu": ("m", "concentration decay length (SI Eq. 17)"),
}


def to_dataset(rec: RunRecord) -> xr.Dataset:
    scn = rec.scenario
    t = np.asarray(rec.time)
    series = {
        "Q": rec.flux, "Q_std": rec.flux_std, "airborne_mass": rec.airborne_mass,
        "airborne_count": rec.airborne_count, "h0": rec.h0, "delta": rec.delta,
        "drag_x": rec.drag_x, "ground_x": rec.ground_x,
        "fluid_stress_bed": rec.fluid_stress_bed, "tau_p_bed": rec.tau_p_bed,
    }
    ds = xr.Dataset(coords={"time": ("time", t, {"units": "s", "long_name": "simulated time"})})
    for k, v in series.items():
        ds[k] = ("time", np.asarray(v, float), {"units": _SERIES[k][0], "long_name": _SERIES[k][1]})

    dz = rec.profile_dz
    prof = {k: np.asarray(rec.profiles[k]) for k in PROFILE_KEYS}
    nb = prof["mass"].shape[1]
    z = (np.arange(nb) + 0.5) * dz
    ds = ds.assign_coords(z=("z", z, {"units": "m", "long_name": "height above the floor (bin centre)"}))
    lx, ly, _ = scn.lengths()
    vol = lx * ly * dz
    with np.errstate(invalid="ignore", divide="ignore"):
        gv = np.where(prof["mass"] > 0, prof["momentum_x"] / prof["mass"], np.nan)
    profiles = {
        "concentration": prof["solid_volume"] / vol,
        "grain_velocity": gv,
        "mass_flux": prof["momentum_x"] / vol,
        "wind_u": prof["wind_u"],
        "tau_p": prof["tau_p"],
    }
    for k, v in profiles.items():
        ds[f"{k}_profile"] = (("time", "z"), v, {"units": _PROFILES[k][0], "long_name": _PROFILES[k][1]})

    hops = np.concatenate([h for h in rec.hops if len(h)] or [np.zeros((0, 7))])
    hop_cols = ["t_liftoff", "u_up", "v_up", "u_down", "v_down", "dx", "diameter"]
    hop_units = ["s", "m s-1", "m s-1", "m s-1", "m s-1", "m", "m"]
    for j, (c, u) in enumerate(zip(hop_cols, hop_units)):
        ds[f"hop_{c}"] = ("hop", hops[:, j], {"units": u, "long_name": f"hop {c.replace('_', ' ')}"})

    if rec.final:
        fp = rec.final["positions"]
        for j, c in enumerate("xyz"):
            ds[f"grain_{c}"] = ("grain", fp[:, j], {"units": "m", "long_name": f"final grain position {c}"})
        ds["grain_radius"] = ("grain", rec.final["radii"], {"units": "m", "long_name": "grain radius"})
        ds["grain_frozen"] = ("grain", rec.final["frozen"].astype(np.int8),
                              {"units": "1", "long_name": "1 for frozen (rigid ground) grains"})

    # --- summary over the steady window ---
    onset = steady_onset(t, ds.Q.values) if len(t) else math.nan
    steady = t >= onset
    q_mean, q_err = block_average(ds.Q.values[steady])
    d_mean, d_err = block_average(ds.delta.values[steady])
    hs = hop_statistics(hops[hops[:, 0] >= onset] if len(hops) else hops)
    conc = ds.concentration_profile.values[steady].mean(axis=0) if steady.any() else np.zeros(nb)
    h0 = float(np.mean(ds.h0.values[steady])) if steady.any() else 0.0
    l_nu = decay_length(z - h0, conc, z_min=2 * scn.d_m)
    summary = {"steady_onset": onset, "Q_mean": q_mean, "Q_err": q_err, "delta_s": d_mean,
               "delta_s_err": d_err, "l_nu": l_nu, **{k: hs[k] for k in SUMMARY if k in hs}}
    for k, v in summary.items():
        ds[k] = ((), float(v), {"units": SUMMARY[k][0], "long_name": SUMMARY[k][1]})

    ds.attrs = {
        "title": f"saltation run: {scn.name}",
        "software": "saltation",
        "software_version": __version__,
        "scenario": json.dumps(scn.model_dump()),
        "dt_s": rec.dt,
        "wall_time_s": rec.wall_time,
        "bed": json.dumps(rec.bed_meta),
        "Conventions": "CF-1.8",
    }
    return ds


def write_result(rec: RunRecord, path: str | Path) -> xr.Dataset:
    """Write atomically (a failure never leaves a partial result file); return
    the dataset written."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".part")
    ds = to_dataset(rec)
    try:
        ds.to_netcdf(tmp, engine="h5netcdf")
        tmp.replace(path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return ds


def write_vtk_snapshot(system, path: str | Path) -> Path:
    """Legacy-VTK polydata of the grains (OVITO and ParaView open it directly):
    points, radius, velocity, frozen flag."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    x, v, r, f = system.positions, system.velocities, system.radii, system.frozen
    n = len(r)
    with open(path, "w") as fh:
        fh.write(f"# vtk DataFile Version 3.0\nsaltation t={system.time:.6g} s\nASCII\nDATASET POLYDATA\n")
        fh.write(f"POINTS {n} double\n")
        np.savetxt(fh, x, fmt="%.9g")
        fh.write(f"VERTICES {n} {2 * n}\n")
        np.savetxt(fh, np.column_stack([np.ones(n, int), np.arange(n)]), fmt="%d")
        fh.write(f"POINT_DATA {n}\nSCALARS radius double 1\nLOOKUP_TABLE default\n")
        np.savetxt(fh, r, fmt="%.9g")
        fh.write("SCALARS frozen int 1\nLOOKUP_TABLE default\n")
        np.savetxt(fh, f.astype(int), fmt="%d")
        fh.write("VECTORS velocity double\n")
        np.savetxt(fh, v, fmt="%.9g")
    return path
