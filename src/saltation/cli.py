"""Command line: ``saltation run | flux | fit | plot``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np


def _values(text: str) -> np.ndarray:
    """'0.3', '0.2,0.3,0.5' or a range 'start:stop:step' (stop included)."""
    if ":" in text:
        a, b, s = (float(x) for x in text.split(":"))
        return np.arange(a, b + 0.5 * s, s)
    return np.array([float(x) for x in text.split(",")])


def cmd_run(args) -> int:
    from .engine import TimeStepError, choose_dt
    from .output import write_result, write_vtk_snapshot
    from .scenario import ScenarioError, load_scenario
    from .simulation import run
    try:
        scn = load_scenario(args.scenario)
        choose_dt(scn)
    except (ScenarioError, TimeStepError) as err:
        print(f"saltation run: {err}", file=sys.stderr)
        return 2
    out = Path(args.output) if args.output else Path(scn.output.directory) / f"{scn.name}.nc"
    snap_dir = out.with_suffix("").with_name(out.stem + "_snapshots")
    writer = (lambda s, k: write_vtk_snapshot(s, snap_dir / f"grains_{k:05d}.vtk"))
    rec = run(scn, progress=not args.quiet, snapshot_writer=writer)
    ds = write_result(rec, out)
    print(f"wrote {out}: Q = {float(ds.Q_mean):.4g} ± {float(ds.Q_err):.2g} kg/(m s) after "
          f"t = {float(ds.steady_onset):.2f} s, delta_s = {float(ds.delta_s) / scn.d_m:.2f} d_m, "
          f"{int(ds.n_hops)} hops; wall time {rec.wall_time:.0f} s")
    return 0


def cmd_flux(args) -> int:
    from . import law
    try:
        u = _values(args.ustar)
        c = _values(args.cover)
        f = law.flux_from_initial_cover if args.initial else law.flux
        q = f(u[:, None], c[None, :], d=args.d, rho_f=args.rho_f)
    except ValueError as err:
        print(f"saltation flux: {err}", file=sys.stderr)
        return 2
    kind = "delta0" if args.initial else "delta_s"
    print(f"# Q in kg/(m s) (Eq. 5); rows u* (m/s), columns {kind} (d)")
    print("u*\\cover " + " ".join(f"{x:>11g}" for x in c))
    for i, uu in enumerate(u):
        print(f"{uu:9.4g} " + " ".join(f"{x:11.5g}" for x in np.atleast_2d(q)[i]))
    return 0


def cmd_fit(args) -> int:
    from . import law
    try:
        res = law.fit(args.table)
    except (ValueError, FileNotFoundError) as err:
        print(f"saltation fit: {err}", file=sys.stderr)
        return 2
    print(f"# refit of Eqs 5-8 to {args.table}: chi2/dof = {res.reduced_chi2:.3g} (dof {res.dof})")
    print(f"{'coefficient':>12} {'fitted':>11} {'stderr':>10} {'published':>10}")
    for n in law.LawCoefficients.FITTED:
        print(f"{n:>12} {getattr(res.coeffs, n):11.4g} {res.stderr[n]:10.3g} "
              f"{getattr(law.PUBLISHED, n):10.4g}")
    return 0


def cmd_plot(args) -> int:
    from .plot import plot_result
    if not Path(args.result).exists():
        print(f"saltation plot: no such result file: {args.result}", file=sys.stderr)
        return 2
    for f in plot_result(args.result, args.out):
        print(f)
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="saltation", description=__doc__)
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("run", help="run a scenario (TOML file or preset: quickstart, kamath2022)")
    p.add_argument("scenario")
    p.add_argument("-o", "--output", help="result file (default output.directory/NAME.nc)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_run)
    p = sub.add_parser("flux", help="evaluate the flux law Q(u*, cover)")
    p.add_argument("--ustar", required=True, help="m/s: value, list a,b,c or range start:stop:step")
    p.add_argument("--cover", required=True, help="grain diameters: value, list or range")
    p.add_argument("--initial", action="store_true", help="cover is delta0 (SI Eq. 16 applied)")
    p.add_argument("--d", type=float, default=200e-6, help="grain size (m)")
    p.add_argument("--rho-f", type=float, default=1.225, help="air density (kg/m^3)")
    p.set_defaults(func=cmd_flux)
    p = sub.add_parser("fit", help="refit Eqs 5-8 to a table (CSV/NetCDF: ustar, cover_dm, Q[, sigma_Q])")
    p.add_argument("table")
    p.set_defaults(func=cmd_fit)
    p = sub.add_parser("plot", help="PNG figures of a result file")
    p.add_argument("result")
    p.add_argument("--out", help="directory (default: next to the result)")
    p.set_defaults(func=cmd_plot)
    args = ap.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
