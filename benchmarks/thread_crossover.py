"""Microseconds per step on 1 and 2 threads for beds from 264 to 2 644 grains:
where a second thread starts to pay, which sets SystemParams.grains_per_thread
(docs/benchmarks/README.md, item 19).

    python benchmarks/thread_crossover.py [--repeats 3] [--steps 10000]

Each bed is a scenario's settled bed (poured once, cached in beds/) under the
wind at u* = 0.4 m/s with feedback, as a run starts; the thread limit is
switched off (grains_per_thread = 0) so that both thread counts really run.
Prints the best of the repeats, 1 and 2 threads alternating, and their ratio.
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # no idle BLAS threads beside ours

import argparse
import time

from saltation import _core
from saltation.bed import bed_for
from saltation.engine import system_params
from saltation.scenario import Bed, Box, Scenario

# (lx, ly, delta0) in d_m: the quick start's bed, longer and wider ones, and core_rate.py's.
BEDS = [(12, 5, 4), (24, 5, 4), (24, 8, 4), (48, 8, 4), (20, 8, 15)]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--steps", type=int, default=10_000)
    a = ap.parse_args()
    for lx, ly, depth in BEDS:
        scn = Scenario(box=Box(lx_dm=lx, ly_dm=ly, lz_dm=300), bed=Bed(delta0_dm=depth))
        bed = bed_for(scn)
        p = system_params(scn, wind=True)
        p.wind.ustar = 0.4
        p.grains_per_thread = 0
        best = {1: float("inf"), 2: float("inf")}
        for _ in range(a.repeats):
            for threads in (1, 2):
                _core.set_num_threads(threads)
                s = bed.system(p)
                s.advance(2000)
                t = time.perf_counter()
                s.advance(a.steps)
                best[threads] = min(best[threads], (time.perf_counter() - t) / a.steps * 1e6)
        print(f"{lx} x {ly} d_m, delta0 {depth} d_m, {s.n} grains: 1 thread {best[1]:.1f} us/step, "
              f"2 threads {best[2]:.1f}; 2 threads {best[1] / best[2]:.2f}x as fast", flush=True)


if __name__ == "__main__":
    main()
