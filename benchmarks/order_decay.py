"""How fast does a thin bed's storage order decay in saltation, and what would a re-sort buy?

    python benchmarks/order_decay.py [--times 0.1 0.3 0.6]

The 200 x 8 d_m rough bed of 2 d_m (bed_order.py's first shape, poured in
storage order and cached in beds/) under u* = 0.4 m/s with the wind's
feedback, 10 grains injected. At each of --times (s simulated) the running
system is timed on 1 and 2 threads (best of 3 x 2 000 steps), and so is a
copy of its state re-sorted into column order (bed.column_order; rebuilt
from positions, velocities and the wind profile, without the contact
history, so it runs the same physics but not the same trajectory). Also
prints the share of index-neighbours (grains i, i + 1) more than 3 columns
apart and the core's bytes per grain. About 8 minutes on 2 cores (0.6 s).
Results: docs/benchmarks/README.md, item 13.
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # no idle BLAS threads beside ours

import argparse

import numpy as np

from bed_order import best_of_three, poured
from saltation import _core
from saltation.bed import column_order
from saltation.engine import make_system, system_params
from saltation.scenario import Wind
from saltation.simulation import inject_grains


def seconds_per_particle_step(s: _core.System, threads: int) -> float:
    _core.set_num_threads(threads)
    return best_of_three(s, 2000)


def resorted(s: _core.System, params, cell: float, density: float) -> _core.System:
    """A new System in s's state with the grains in column order (no contact history)."""
    o = column_order(s.positions, params.lx, params.ly, cell)
    t = make_system(params, s.positions[o], s.radii[o], density, np.asarray(s.frozen)[o])
    t.set_velocities(s.velocities[o])
    t.set_angular_velocities(s.angular_velocities[o])
    t.update_bed_height()
    t.set_tau_p(s.wind_nodes_tau_p)
    return t


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--times", type=float, nargs="+", default=[0.1, 0.3, 0.6])
    a = ap.parse_args()
    if any(t <= 0 for t in a.times) or a.times != sorted(a.times):
        ap.error("--times must be positive and increasing (s)")
    _core.set_num_threads(2)
    scn, bed = poured(200, "rough", 2.0, layer_order=False)
    scn = scn.model_copy(update={"wind": Wind(ustar=0.4, inject=10)})
    params = system_params(scn, wind=True)
    s = bed.system(params)
    s.update_bed_height()
    inject_grains(s, scn, np.random.default_rng(scn.seed + 1))
    cell = scn.grains.d_largest
    done = 0.0
    for target in a.times:
        _core.set_num_threads(2)
        s.advance(int(round((target - done) / params.dt)))
        done = target
        column = np.floor(s.positions[:, 0] / cell)
        apart = np.mean(np.abs(np.diff(column)) > 3)
        one, two = seconds_per_particle_step(s, 1), seconds_per_particle_step(s, 2)
        t = resorted(s, params, cell, bed.density)
        r_one, r_two = seconds_per_particle_step(t, 1), seconds_per_particle_step(t, 2)
        print(f"t = {target:g} s: as stored {one:.3g} / {two:.3g} s/particle-step on 1 / 2 threads "
              f"({one / two:.2f}x), {s.memory_bytes / s.n:.0f} B/grain; re-sorted {r_one:.3g} / "
              f"{r_two:.3g} ({r_one / r_two:.2f}x), {t.memory_bytes / t.n:.0f} B/grain; "
              f"index-neighbours > 3 columns apart: {apart:.1%}", flush=True)


if __name__ == "__main__":
    main()
