"""A short wind-driven run end to end (DESIGN §2.4-2.5): sustained saltation,
momentum balance, Owen's feedback, and the result file.

Reduced size: 6 x 5 x 150 d_m box, delta0 = 3 d_m (~100 grains), u* = 0.4 m/s,
1.2 s simulated on one thread (~1 min)."""

import numpy as np
import pytest
import xarray as xr

from saltation import _core
from saltation.output import SUMMARY, write_result
from saltation.scenario import scenario_from_dict
from saltation.simulation import run

USTAR = 0.4
RHO_F = 1.225


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    scn = scenario_from_dict({
        "name": "tiny", "seed": 3,
        "box": {"lx_dm": 6.0, "ly_dm": 5.0, "lz_dm": 150.0},
        "bed": {"delta0_dm": 3.0},
        # 8 injected grains: with 3, one realization in 8 (seeds 1-4, AVX-512
        # and AVX2 kernels) let saltation all but die; with 8 all 8 sustain it
        "wind": {"ustar": USTAR, "inject": 8},
        "run": {"duration": 1.2, "threads": 1},
        "output": {"directory": str(out), "bed_directory": str(out / "beds")},
    })
    rec = run(scn, progress=False)
    path = out / "tiny.nc"
    write_result(rec, path)
    _core.set_num_threads(2)
    return scn, xr.open_dataset(path, engine="h5netcdf")


def test_sustained_saltation(result):
    scn, ds = result
    steady = ds.time >= ds.steady_onset
    assert float(ds.steady_onset) < 0.9 * float(ds.time[-1])
    assert np.all(ds.Q[steady] > 0)
    assert float(ds.airborne_count[steady].mean()) >= 1.0
    assert int(ds.n_hops) > 10
    assert np.isfinite(float(ds.Q_mean)) and float(ds.Q_err) > 0


def test_momentum_balance(result):
    """d(sum m v_x)/dt = drag + ground force: over the steady window the mean
    of drag + ground equals the change of momentum over the window (sampling
    every 10 steps gives the rest); and in steady state it vanishes within
    its noise. That noise is large in so short a run: the standard error was
    about a quarter of the drag (5.3e-8 N against 2.2e-7 N, seed 3 with 3
    injected grains)."""
    scn, ds = result
    steady = (ds.time >= ds.steady_onset).values
    drag = ds.drag_x.values[steady]
    ground = ds.ground_x.values[steady]
    resid = drag + ground
    area = float(np.prod(scn.lengths()[:2]))
    t = ds.time.values[steady]
    window = t[-1] - t[0]
    dp = (ds.Q.values[steady][-1] - ds.Q.values[steady][0]) * area  # interval means, ~ P(end) - P(start)
    sem = resid.std(ddof=1) / np.sqrt(len(resid) / 10)  # ~10 intervals per correlation time
    assert abs(resid.mean() - dp / window) < 3 * sem
    assert abs(resid.mean()) < 3 * sem
    # the drag carries the whole wind stress rho_f u*^2 A down to the grains
    assert drag.mean() == pytest.approx(RHO_F * USTAR**2 * area, rel=0.1)


def test_owen_feedback(result):
    """The fluid stress at the bed falls well below rho_f u*^2, and the wind
    near the bed runs below the undisturbed log law (Eq. 2)."""
    scn, ds = result
    steady = ds.time >= ds.steady_onset
    tau = RHO_F * USTAR**2
    assert float(ds.fluid_stress_bed[steady].mean()) < 0.5 * tau
    assert float(ds.tau_p_bed[steady].mean()) > 0.5 * tau
    h0 = float(ds.h0[steady].mean())
    d = scn.d_m
    z0 = d / 30
    zc = ds.z.values
    k = int(np.argmin(np.abs(zc - (h0 + 3 * d))))
    u = float(ds.wind_u_profile[steady, k].mean())
    assert u < 0.8 * USTAR / 0.4 * np.log((zc[k] - h0 + z0) / z0)


def test_result_file_has_every_documented_variable_with_units(result):
    scn, ds = result
    names = ["Q", "Q_std", "airborne_mass", "airborne_count", "h0", "delta", "drag_x", "ground_x",
             "fluid_stress_bed", "tau_p_bed", "concentration_profile", "grain_velocity_profile",
             "mass_flux_profile", "wind_u_profile", "tau_p_profile", "hop_u_up", "hop_v_up",
             "hop_u_down", "grain_x", "grain_z", *SUMMARY]
    for n in names:
        assert n in ds, n
        assert ds[n].attrs.get("units") and ds[n].attrs.get("long_name"), n
    assert ds.attrs["software_version"] and "ustar" in ds.attrs["scenario"]
    assert ds.time.attrs["units"] == "s" and ds.z.attrs["units"] == "m"


def test_plot_and_snapshot(result, tmp_path):
    from saltation.cli import main
    from saltation.output import write_vtk_snapshot
    scn, ds = result
    assert main(["plot", ds.encoding["source"], "--out", str(tmp_path)]) == 0
    for name in ("flux.png", "profiles.png", "side_view.png"):
        assert (tmp_path / name).stat().st_size > 10_000
    # a VTK snapshot of a small system: header counts match the grains
    from conftest import D_M, params, system
    s = system(params(), [[5 * D_M, 5 * D_M, 5 * D_M], [8 * D_M, 5 * D_M, 5 * D_M]], [D_M, D_M])
    text = write_vtk_snapshot(s, tmp_path / "g.vtk").read_text().splitlines()
    assert "POINTS 2 double" in text and "POINT_DATA 2" in text
    assert [float(v) for v in text[text.index("POINTS 2 double") + 1].split()] == pytest.approx([5 * D_M] * 3)
