"""Seconds per particle-step of poured beds of one depth and different areas,
alternating in one process: does the cost per grain depend on whether the
step's data fit this machine's caches?

    python benchmarks/bed_area.py [--lx 20 5] [--rounds 20]

Each bed is the δ0 = 15 d_m bed of core_rate.py (8 d_m across y) with the
box --lx d_m long (poured once and cached in beds/ by bed_for); 20 d_m is
core_rate.py's 2 644-grain bed, 5 d_m has about 660 grains, whose arrays in
the core (about 370 KiB) fit a 512 KiB L2. Contacts only, 1 thread, restitution
damping (core_rate.py's settled bed). Each round advances every bed by
about 600 000 particle-steps; the script prints each bed's best and median
round and, per round, its time per particle-step over the first bed's
(median and quartiles).
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import statistics
import time

from saltation import _core
from saltation.bed import bed_for
from saltation.engine import system_params
from saltation.scenario import Bed, Box, Scenario
from states import ratio_summary, system_from_state

PARTICLE_STEPS_PER_ROUND = 600_000


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--lx", type=float, nargs="+", default=[20, 5], help="box lengths (d_m), at least 5")
    ap.add_argument("--rounds", type=int, default=20)
    a = ap.parse_args()
    if min(a.lx) < 5 or a.rounds < 2:
        ap.error("--lx: each at least 5 d_m (3 cells of the neighbour grid); --rounds: at least 2")
    _core.set_num_threads(1)
    systems = []
    for lx in a.lx:
        scn = Scenario(box=Box(lx_dm=lx, ly_dm=8, lz_dm=100), bed=Bed(delta0_dm=15))
        bed = bed_for(scn)
        n = len(bed.radii)
        st = {"pos": bed.state["pos"].reshape(3, n).T, "radii": bed.radii}
        s = system_from_state(system_params(scn), st, scn.grains.density)
        s.advance(1000)
        systems.append(s)
    times = [[] for _ in systems]
    for _ in range(a.rounds):
        for s, t in zip(systems, times):
            steps = max(1, PARTICLE_STEPS_PER_ROUND // s.n)
            t0 = time.perf_counter()
            s.advance(steps)
            t.append((time.perf_counter() - t0) / steps / s.n)
    for lx, s, t in zip(a.lx, systems, times):
        _, summary = ratio_summary(t, times[0])
        print(f"{lx:g} x 8 d_m: {s.n} grains, {s.memory_bytes / s.n:.0f} B/grain in the core, "
              f"{s.overlapping_pairs / s.n:.2f} contacts per grain, best {min(t):.3g}, median "
              f"{statistics.median(t):.3g} s/particle-step; over the first bed per round, {summary}", flush=True)


if __name__ == "__main__":
    main()
