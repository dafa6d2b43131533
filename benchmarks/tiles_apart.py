"""How often does the paper-size saltating bed rebuild its lists once its tiles no longer move in step?

    python benchmarks/tiles_apart.py [--steps 160000] [--threads 2] [--noise 1e-6]

bench_dem's W2 state of 30 000 grains is its 3 000-grain saltating state
tiled 10 times along x. The tiles are copies, so their grains leave their
skins on the same steps, and the big bed rebuilds its lists as seldom as
one tile. This script perturbs every grain's velocity by a relative
--noise, runs --steps steps with the wind's feedback in windows of 20 000
(printing the list builds and local updates per window, the cost per particle-step and the
largest velocity difference between the first two tiles), then times
8 000 steps of the state it reached with run.skin_min_dm = 0.005, 0.01 and
0.02 d_m (builds, cost, and one list build alone). The 3 000-grain state
is bench_dem's (0.6 s of saltation, about 2 minutes to make), cached in
beds/bench_w2_state.npz (delete it to remake it). Results:
docs/benchmarks/README.md, item 12.
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # no idle BLAS threads beside ours

import argparse
import time
from pathlib import Path

import numpy as np

import bench_dem as bd
from core_rate import list_build_seconds
from saltation import _core
from saltation.bed import prepare_bed
from saltation.engine import system_params
from states import system_from_state

STATE = Path("beds/bench_w2_state.npz")
WINDOW = 20000


def small_state(dt: float) -> dict:
    """bench_dem's 3 000-grain saltating state, made once and cached."""
    if not STATE.exists():
        st = bd.small_saltating_state(prepare_bed(bd.SMALL), dt, 0.6)
        STATE.parent.mkdir(parents=True, exist_ok=True)
        np.savez(STATE, **st)
    with np.load(STATE) as f:
        return {k: f[k] for k in f.files}


def tiled(st: dict, noise: float, rng) -> dict:
    """bench_dem's 30 000-grain W2 state made from st, every velocity scaled by 1 + noise N(0, 1)."""
    big = bd.big_saltating_state(st, by_tile=True)  # the tiles compared below
    big["vel"] = big["vel"] * (1.0 + noise * rng.standard_normal(big["vel"].shape))
    return big


def big_params(dt: float, skin_min_dm: float):
    p = system_params(bd.BIG, wind=True, dt=dt)
    p.wind.ustar = bd.USTAR
    p.skin_min = skin_min_dm * bd.SMALL.d_m
    return p


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=160000, help="steps to run the tiles apart")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--noise", type=float, default=1e-6, help="relative velocity perturbation")
    a = ap.parse_args()
    _core.set_num_threads(a.threads)
    dt = system_params(bd.SMALL).dt
    st = tiled(small_state(dt), a.noise, np.random.default_rng(1))
    s = system_from_state(big_params(dt, bd.SMALL.run.skin_min_dm), st, bd.SMALL.grains.density)
    per_tile = s.n // bd.TILES
    for done in range(WINDOW, a.steps + 1, WINDOW):
        b0, u0, t = s.neighbor_builds, s.neighbor_local_updates, time.perf_counter()
        s.advance(WINDOW)
        cost = (time.perf_counter() - t) / WINDOW / s.n
        builds, updates = s.neighbor_builds - b0, s.neighbor_local_updates - u0
        v = s.velocities
        apart = np.abs(v[:per_tile] - v[per_tile:2 * per_tile]).max()
        print(f"{done} steps: {builds} builds and {updates} local updates in {WINDOW}, "
              f"{cost:.3g} s/particle-step, tiles 0 and 1 differ by up to {apart:.2g} m/s", flush=True)
    apart_state = {"pos": s.positions, "vel": s.velocities, "omega": s.angular_velocities,
                   "radii": s.radii, "tau_p": s.wind_nodes_tau_p}
    for skin_min_dm in (0.005, 0.01, 0.02):
        t_s = system_from_state(big_params(dt, skin_min_dm), apart_state, bd.SMALL.grains.density)
        t_s.advance(500)
        b0, u0, t = t_s.neighbor_builds, t_s.neighbor_local_updates, time.perf_counter()
        t_s.advance(8000)
        cost = (time.perf_counter() - t) / 8000 / t_s.n
        builds, updates = t_s.neighbor_builds - b0, t_s.neighbor_local_updates - u0
        print(f"run.skin_min_dm {skin_min_dm}: {cost:.3g} s/particle-step, {builds} builds and {updates} "
              f"local updates in 8000 steps, one build {list_build_seconds(t_s, 10) * 1e3:.1f} ms, "
              f"{t_s.memory_bytes / t_s.n:.0f} B/grain", flush=True)


if __name__ == "__main__":
    main()
