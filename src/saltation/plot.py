"""Figures of a result file: Q(t), wind and tau_p profiles, concentration, side view (Fig. 1)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr


def plot_result(path: str | Path, out_dir: str | Path | None = None) -> list[Path]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Circle

    path = Path(path)
    out = Path(out_dir) if out_dir else path.with_suffix("")
    out.mkdir(parents=True, exist_ok=True)
    ds = xr.open_dataset(path, engine="h5netcdf")
    steady = ds.time >= ds.steady_onset
    files = []

    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot(ds.time, ds.Q * 1e3)
    ax.axvline(float(ds.steady_onset), ls="--", c="k", lw=0.8, label="steady onset")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("Q (g m$^{-1}$ s$^{-1}$)")
    ax.set_title(f"Q = {float(ds.Q_mean) * 1e3:.3g} ± {float(ds.Q_err) * 1e3:.2g} g/(m s)")
    ax.legend()
    files.append(_save(fig, out / "flux.png"))

    zd = (ds.z - ds.h0.where(steady).mean()) * 1e3
    fig, (a1, a2, a3) = plt.subplots(1, 3, figsize=(10, 4), sharey=True)
    a1.plot(ds.wind_u_profile.where(steady).mean("time"), zd, label="wind")
    a1.plot(ds.grain_velocity_profile.where(steady).mean("time"), zd, label="grains")
    a1.set_xlabel("u (m/s)")
    a1.set_ylabel("z − h0 (mm)")
    a1.legend()
    a2.plot(ds.tau_p_profile.where(steady).mean("time"), zd)
    a2.set_xlabel("τp (Pa)")
    c = ds.concentration_profile.where(steady).mean("time")
    a3.semilogx(c.where(c > 0), zd)
    a3.set_xlabel("ν (solid fraction)")
    for a in (a1, a2, a3):
        a.set_ylim(-2, float(zd.max()) / 4)
    files.append(_save(fig, out / "profiles.png"))

    if "grain_x" in ds:
        fig, ax = plt.subplots(figsize=(10, 3))
        x, z, r = ds.grain_x.values, ds.grain_z.values, ds.grain_radius.values
        frz = ds.grain_frozen.values.astype(bool)
        for sel, col in ((~frz, "tab:blue"), (frz, "0.4")):
            ax.add_collection(PatchCollection([Circle((a, b), rr) for a, b, rr in
                                               zip(x[sel] * 1e3, z[sel] * 1e3, r[sel] * 1e3)],
                                              color=col))
        ax.set_xlim(0, float(x.max()) * 1e3)
        ax.set_ylim(0, max(float(np.percentile(z, 99.5)) * 1e3 * 1.5, 1))
        ax.set_aspect("equal")
        ax.set_xlabel("x (mm)")
        ax.set_ylabel("z (mm)")
        ax.set_title("side view at the end of the run (blue: mobile, grey: frozen)")
        files.append(_save(fig, out / "side_view.png"))
    ds.close()
    return files


def _save(fig, p: Path) -> Path:
    fig.tight_layout()
    fig.savefig(p, dpi=120)
    import matplotlib.pyplot as plt
    plt.close(fig)
    return p
