"""W1 benchmark: settled bed, contacts only; seconds per particle-step on 1 and 2 threads.

    python benchmarks/bench_dem.py [--steps 2000]

The 3 000-grain bed (20 x 8 d_m, delta0 = 17 d_m) is poured and settled; the
paper-size bed (200 x 8 d_m, ~30 000 grains) is that bed tiled 10 times
along x (then re-settled for 2 000 steps), which avoids a ~5 min pour.
"""

import argparse
import platform
import time

import numpy as np

from saltation import _core
from saltation.bed import prepare_bed
from saltation.engine import make_system, system_params
from saltation.scenario import Bed, Box, Scenario


def rate(system, steps):
    system.advance(200)
    t = time.perf_counter()
    system.advance(steps)
    return (time.perf_counter() - t) / steps / system.n


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=2000)
    a = ap.parse_args()
    small = Scenario(box=Box(lx_dm=20, ly_dm=8, lz_dm=1000), bed=Bed(n_grains=3000))
    bed = prepare_bed(small)
    n = len(bed.radii)
    pos = bed.state["pos"].reshape(3, n).T
    lx = small.lengths()[0]
    big = Scenario(box=Box(lx_dm=200, ly_dm=8, lz_dm=1000), bed=Bed(n_grains=30000))
    tiled = np.vstack([pos + [k * lx, 0, 0] for k in range(10)])
    big_sys = make_system(system_params(big), tiled, np.tile(bed.radii, 10), small.grains.density)
    big_sys.advance(2000)
    print(f"# machine: {platform.processor() or platform.machine()}, {platform.system()}; dt = {big_sys.params.dt:.3g} s")
    print("| grains | threads | s / particle-step | steps / s | core memory / grain (B) |")
    print("|---|---|---|---|---|")
    for label, make in (("3000", lambda: bed.system(system_params(small))), ("30000", lambda: big_sys)):
        for th in (1, 2):
            _core.set_num_threads(th)
            s = make()
            r = rate(s, a.steps)
            print(f"| {s.n} | {th} | {r:.3g} | {1 / (r * s.n):.0f} | {s.memory_bytes / s.n:.0f} |")


if __name__ == "__main__":
    main()
