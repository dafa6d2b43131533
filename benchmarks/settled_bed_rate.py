"""Seconds per particle-step of the installed core on one settled bed, 1 and 2 threads.

    python benchmarks/settled_bed_rate.py [LABEL]

Pours (once, cached in beds/) the 20 x 8 d_m, delta0 = 15 d_m bed (2 644
grains), rebuilds a System from its positions (so any core version can run
it) and times 5 repeats of 2 000 steps after 1 000 warm-up steps, printing the
best and the median repeat (this shared machine's run-to-run spread is up to
30 %; the best repeat is the least disturbed). Used to compare builds of
different commits (docs/benchmarks/README.md).
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # no idle BLAS threads beside ours

import statistics
import sys
import time

from saltation import _core
from saltation.bed import bed_for
from saltation.engine import make_system, system_params
from saltation.scenario import Bed, Box, Scenario

scn = Scenario(box=Box(lx_dm=20, ly_dm=8, lz_dm=100), bed=Bed(delta0_dm=15))
bed = bed_for(scn)
n = len(bed.radii)
label = sys.argv[1] if len(sys.argv) > 1 else "this build"
for threads in (1, 2):
    _core.set_num_threads(threads)
    s = make_system(system_params(scn), bed.state["pos"].reshape(3, n).T, bed.radii, scn.grains.density)
    s.advance(1000)
    rates = []
    for _ in range(5):
        t = time.perf_counter()
        s.advance(2000)
        rates.append((time.perf_counter() - t) / 2000 / s.n)
    print(f"{label}: {threads} thread(s) best {min(rates):.3g}, median {statistics.median(rates):.3g} "
          f"s/particle-step, {s.memory_bytes / s.n:.0f} B/grain")
