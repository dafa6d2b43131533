"""What bed.storage_order buys: poured beds of several shapes, each in the pour's layer order and in storage order.

    python benchmarks/bed_order.py [--threads 1 2] [--saltation SECONDS]

Each bed is poured twice with the same seed and settled: once with the
grains kept in the order of the pour's lattice (x, then y, then the layer
upward: what bed.py did before storage_order), once as bed.py pours it now
(column by column when the bed is longer than twice its depth). The two
are the same sand, realised with other rounding. Both are timed at rest,
contacts only (W1 with the default damping): seconds per particle-step,
best of 3 repeats of 1e7 / N steps after 300 warm-up steps, and the core's
bytes per grain. With --saltation, each is also timed SECONDS after 10
grains were injected under u* = 0.4 m/s with the wind's feedback (W2; the
grains keep their index as they move). Beds are cached in beds/ and
beds/layer_order/. About 4 minutes without --saltation, most of it
pouring. Results: docs/benchmarks/README.md, item 13.
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # no idle BLAS threads beside ours

import argparse
import time

import numpy as np

import saltation.bed as bed_module
from saltation import _core
from saltation.engine import system_params
from saltation.scenario import Bed, Box, Ground, Output, Scenario, Wind
from states import saltating_state

# (length, ground, delta0), d_m; 8 d_m wide, like the paper's box. 50 x 8
# with 6.5 d_m is the 3 000-grain bed as issue 5 sets it; bench_dem's small
# bed is 20 x 8 with the paper's grains per area (about 16 d_m), which
# storage_order keeps in layer order.
SHAPES = [(200, "rough", 2.0), (100, "rough", 4.0), (100, "flat", 8.0), (50, "flat", 6.5), (20, "flat", 15.0)]


def poured(length: float, ground: str, delta0: float, layer_order: bool):
    """The settled bed of that shape, in the pour's layer order or in storage order."""
    directory = "beds/layer_order" if layer_order else "beds"
    scn = Scenario(box=Box(lx_dm=length, ly_dm=8, lz_dm=100), ground=Ground(kind=ground),
                   bed=Bed(delta0_dm=delta0), output=Output(bed_directory=directory))
    if not layer_order:
        return scn, bed_module.bed_for(scn)
    keep = bed_module.storage_order
    bed_module.storage_order = lambda pos, *_: np.arange(len(pos))
    try:
        return scn, bed_module.bed_for(scn)
    finally:
        bed_module.storage_order = keep


def best_of_three(s: _core.System, steps: int) -> float:
    """Seconds per particle-step of s: the best of 3 repeats of `steps` steps."""
    best = np.inf
    for _ in range(3):
        t = time.perf_counter()
        s.advance(steps)
        best = min(best, (time.perf_counter() - t) / steps / s.n)
    return best


def seconds_per_particle_step(s: _core.System, steps: int) -> tuple[float, float]:
    """best_of_three after 300 warm-up steps, and the core's bytes per grain."""
    s.advance(300)
    return best_of_three(s, steps), s.memory_bytes / s.n


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--saltation", type=float, default=0.0, metavar="SECONDS",
                    help="also time the beds this long into saltation (0: not)")
    a = ap.parse_args()
    if a.saltation < 0:
        ap.error("--saltation must be >= 0 (seconds)")
    print("| bed (length x 8 d_m, ground, delta0) | grains (frozen) | work | threads | layer order | storage order |")
    print("|---|---|---|---|---|---|")
    for length, ground, delta0 in SHAPES:
        _core.set_num_threads(2)  # for the pours and the saltating states
        beds = [poured(length, ground, delta0, layers) for layers in (True, False)]
        n = len(beds[0][1].radii)
        works = {"W1": [lambda scn=scn, bed=bed: bed.system(system_params(scn)) for scn, bed in beds]}
        if a.saltation > 0:
            states = []
            for scn, bed in beds:
                scn = scn.model_copy(update={"wind": Wind(ustar=0.4, inject=10)})
                params = system_params(scn, wind=True)
                states.append((params, saltating_state(scn, bed, params, a.saltation)["system"]))
            works["W2 feedback"] = [lambda p=p, s=s: s for p, s in states]
        for work, systems in works.items():
            for threads in a.threads:
                _core.set_num_threads(threads)
                cells = []
                for make in systems:
                    rate, per_grain = seconds_per_particle_step(make(), max(100, int(1e7 / n)))
                    cells.append(f"{rate:.3g} s ({per_grain:.0f} B/grain)")
                print(f"| {length} d_m, {ground}, {delta0:g} d_m | {n} ({int(beds[0][1].frozen.sum())}) | "
                      f"{work} | {threads} | {cells[0]} | {cells[1]} |", flush=True)


if __name__ == "__main__":
    main()
