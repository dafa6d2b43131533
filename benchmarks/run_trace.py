"""Wall time of a run, interval by interval, with the wind profile's extent.

    python benchmarks/run_trace.py [SCENARIO] [--threads 2] [--interval 0.1]
                                   [--duration D] [--core PATH]

Runs SCENARIO (a preset name or a TOML file; default `quickstart`) as
`simulation.run` starts it (the cached bed, the injected grains) and prints,
for each interval of simulated time: the wall time (s), the highest node of
the wind profile whose grain-borne stress tau_p is nonzero, how many tau_p
values are subnormal (slow to compute with), and the height of the highest
grain (d_m). A profile that stays tall after the grains came down, or
subnormal values, show up as intervals that take longer than the others
(docs/benchmarks/README.md, item 18). --core PATH loads the core from a
built extension module instead of the installed one (as core_rate.py), so
that two builds can be traced on the same scenario.
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # no idle BLAS threads beside ours

import argparse
import sys
import time

import numpy as np

if "--core" in sys.argv:  # before anything imports the installed core
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from core_rate import load_core

    load_core(sys.argv[sys.argv.index("--core") + 1])

from saltation import _core, simulation
from saltation.bed import bed_for
from saltation.engine import system_params
from saltation.scenario import load_scenario

SMALLEST_NORMAL = np.finfo(float).tiny  # 2.2e-308


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("scenario", nargs="?", default="quickstart")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--interval", type=float, default=0.1, help="s of simulated time per line")
    ap.add_argument("--duration", type=float, help="s simulated (default: the scenario's)")
    ap.add_argument("--core", help="path of a built _core extension module to run instead")
    args = ap.parse_args()
    if args.interval <= 0:
        sys.exit("--interval must be > 0 (s)")
    _core.set_num_threads(args.threads)
    scn = load_scenario(args.scenario)
    params = system_params(scn, wind=True)
    s = bed_for(scn).system(params)
    s.update_bed_height()
    simulation.inject_grains(s, scn, np.random.default_rng(scn.seed + 1))
    duration = args.duration if args.duration is not None else scn.run.duration
    steps = max(1, int(round(args.interval / params.dt)))
    d_m = scn.d_m
    for k in range(max(1, int(round(duration / args.interval)))):
        t = time.perf_counter()
        s.advance(steps)
        wall = time.perf_counter() - t
        tau = np.asarray(s.wind_nodes_tau_p)
        nonzero = np.flatnonzero(tau)
        subnormal = int(np.count_nonzero((tau != 0) & (np.abs(tau) < SMALLEST_NORMAL)))
        top = nonzero.max() if nonzero.size else -1
        print(f"t = {(k + 1) * steps * params.dt:.3f} s: {wall:6.2f} s wall, tau_p nonzero up to node "
              f"{top} of {tau.size}, {subnormal} subnormal, highest grain {s.positions[:, 2].max() / d_m:.0f} d_m",
              flush=True)


if __name__ == "__main__":
    main()
