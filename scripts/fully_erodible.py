"""Evidence for issue 3: fully erodible bed, Q-hat against Theta (SI Fig. S1).

    python scripts/fully_erodible.py [--jobs 2] [--duration 2.0] [--out docs/evidence]

Reduced size (stated in the output): box 8 x 5 x 300 d_m, delta0 = 10 d_m,
flat ground, `duration` s simulated per point, one thread per run and
`jobs` runs at a time. Restitution e = 0.9, 0.7, 0.5. Writes a CSV table, a
figure and one NetCDF result per run; finished runs are not redone.
"""

import argparse
import csv
import json
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

POINTS = {0.9: (0.25, 0.3, 0.35, 0.4, 0.5), 0.7: (0.3, 0.4, 0.5), 0.5: (0.3, 0.4, 0.5)}


def scenario(e, ustar, duration, out):
    from saltation.scenario import scenario_from_dict
    return scenario_from_dict({
        "name": f"erodible_e{e:g}_u{ustar:g}", "seed": 1,
        "contact": {"restitution": e},
        "box": {"lx_dm": 8.0, "ly_dm": 5.0, "lz_dm": 300.0},
        "bed": {"delta0_dm": 10.0},
        "wind": {"ustar": ustar, "inject": 4},
        "run": {"duration": duration, "threads": 1},
        "output": {"directory": str(out), "bed_directory": str(out / "beds")},
    })


def one(args):
    e, ustar, duration, out = args
    from saltation.output import write_result
    from saltation.simulation import run
    scn = scenario(e, ustar, duration, out)
    path = out / f"{scn.name}.nc"
    if not path.exists():
        t = time.perf_counter()
        write_result(run(scn, progress=False), path)
        print(f"{scn.name}: {time.perf_counter() - t:.0f} s wall", flush=True)
    return str(path)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--duration", type=float, default=2.0)
    ap.add_argument("--out", default="docs/evidence")
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    from saltation import _core
    from saltation.bed import bed_for
    _core.set_num_threads(2)
    for e in POINTS:  # pour each bed once, before the pool (sweeps share it)
        bed_for(scenario(e, 0.4, a.duration, out))
    jobs = [(e, u, a.duration, out) for e, us in POINTS.items() for u in us]
    with ProcessPoolExecutor(a.jobs) as pool:
        paths = list(pool.map(one, jobs))
    summarize(paths, out)


def summarize(paths, out):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import xarray as xr
    from saltation import law
    from saltation.measure import block_average, steady_onset
    rows = []
    for p in paths:
        with xr.open_dataset(p, engine="h5netcdf") as ds:
            scn = json.loads(ds.attrs["scenario"])
            u = scn["wind"]["ustar"]
            e = scn["contact"]["restitution"]
            # summary recomputed from the series with the current analysis
            onset = steady_onset(ds.time.values, ds.Q.values)
            q, q_err = block_average(ds.Q.values[ds.time.values >= onset])
            rows.append({"restitution": e, "ustar": u, "shields": float(law.shields(u)),
                         "Q": q, "Q_err": q_err, "Q_hat": float(law.q_hat(q)),
                         "Q_hat_err": float(law.q_hat(q_err)),
                         "delta_s_dm": float(ds.delta_s) / 2e-4, "steady_onset": onset,
                         "wall_time_s": float(ds.attrs["wall_time_s"])})
    with open(out / "fully_erodible.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    fig, ax = plt.subplots(figsize=(5, 4))
    th = np.linspace(0, 0.06, 50)
    ax.plot(th, np.maximum(0.5 * (th - 0.0064), 0), "k--", label="paper: 0.5 (Θ − 0.0064)")
    lines = []
    for e in sorted({r["restitution"] for r in rows}, reverse=True):
        rr = [r for r in rows if r["restitution"] == e]
        x = np.array([r["shields"] for r in rr])
        y = np.array([r["Q_hat"] for r in rr])
        ye = np.array([r["Q_hat_err"] for r in rr])
        ax.errorbar(x, y, ye, fmt="o", label=f"e = {e:g}")
        if len(x) >= 2:
            slope, icpt = np.polyfit(x, y, 1, w=1 / np.maximum(ye, 1e-12))
            theta_t = -icpt / slope
            ut = float(np.sqrt(theta_t * (2650 - 1.225) * 9.81 * 2e-4 / 1.225)) if theta_t > 0 else float("nan")
            lines.append(f"e = {e:g}: slope {slope:.3f}, Theta_t {theta_t:.4f}, u*t {ut:.3f} m/s")
    ax.set_xlabel("Θ")
    ax.set_ylabel("Q̂")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "fully_erodible.png", dpi=120)
    (out / "fully_erodible_fit.txt").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
