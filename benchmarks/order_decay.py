"""How fast does a thin bed's storage order decay in saltation, and what does restoring it buy?

    python benchmarks/order_decay.py [--times 0.1 0.3 0.6]

The 200 x 8 d_m rough bed of 2 d_m (bed_order.py's first shape, poured in
storage order and cached in beds/) under u* = 0.4 m/s with the wind's
feedback, 10 grains injected, run without restoring the order. At each of
--times (s simulated) the running system is timed on 1 and 2 threads (best
of 3 x 2 000 steps), and so is an exact copy of it (state, contact history,
wind profile) with the order restored, as simulation.run now does every
RESORT_STEPS steps (bed.restore_storage_order): the same trajectory to
rounding. Also prints the share of index-neighbours (the grains in slots
s, s + 1) more than 3 columns apart and the core's bytes per grain. About
8 minutes on 2 cores (0.6 s). Results: docs/benchmarks/README.md, items 13
and 14.
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # no idle BLAS threads beside ours

import argparse

import numpy as np

from bed_order import best_of_three, poured
from saltation import _core
from saltation.bed import poured_depth, restore_storage_order
from saltation.engine import make_system, system_params
from saltation.scenario import Wind
from saltation.simulation import inject_grains


def seconds_per_particle_step(s: _core.System, threads: int) -> float:
    _core.set_num_threads(threads)
    return best_of_three(s, 2000)


def resorted(s: _core.System, params, scn, depth: float, density: float) -> _core.System:
    """An exact copy of s, its grains then stored in column order again."""
    t = make_system(params, s.positions, s.radii, density, s.frozen)
    t.set_state(**s.get_state())
    t.set_tau_p(s.wind_nodes_tau_p)
    assert restore_storage_order(t, scn, depth)
    return t


def slots_apart(s: _core.System, cell: float) -> float:
    """The share of neighbouring slots whose grains are more than 3 columns apart."""
    st = s.get_state()
    column = np.floor(st["pos"][: s.n] / cell)  # x of each slot
    return float(np.mean(np.abs(np.diff(column)) > 3))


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
    depth = poured_depth(scn, bed.n_mobile)
    done = 0.0
    for target in a.times:
        _core.set_num_threads(2)
        s.advance(int(round((target - done) / params.dt)))
        done = target
        apart = slots_apart(s, cell)
        one, two = seconds_per_particle_step(s, 1), seconds_per_particle_step(s, 2)
        t = resorted(s, params, scn, depth, bed.density)
        r_one, r_two = seconds_per_particle_step(t, 1), seconds_per_particle_step(t, 2)
        print(f"t = {target:g} s: as stored {one:.3g} / {two:.3g} s/particle-step on 1 / 2 threads "
              f"({one / two:.2f}x), {s.memory_bytes / s.n:.0f} B/grain; re-sorted {r_one:.3g} / "
              f"{r_two:.3g} ({r_one / r_two:.2f}x), {t.memory_bytes / t.n:.0f} B/grain; "
              f"slot neighbours > 3 columns apart: {apart:.1%} as stored, {slots_apart(t, cell):.1%} restored", flush=True)


if __name__ == "__main__":
    main()
