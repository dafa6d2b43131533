"""Seconds per particle-step of the installed core on a fixed state, 1 and 2 threads.

    python benchmarks/core_rate.py LABEL [--state settled|saltating] [--threads N ...]
                                   [--bed 2644|3000|30000] [--core PATH] [--list-builds]
                                   [--alternate [--kernels VARIANT ...] [--scalar-grain-pass]
                                                [--rounds N] [--round-steps S]]

settled: the 20 x 8 d_m, delta0 = 15 d_m bed (2 644 grains), poured once and
cached in beds/, contacts only; --bed 3000 or 30000 takes bench_dem's W1 bed
of that size instead (30 000: ten copies of the 3 000-grain bed along x,
relaxed 2 000 steps; each cached in beds/bench_<grains>.npz), LAMMPS-convention
damping as in bench_dem's W1 rows; settled only. saltating: that bed under the wind at
u* = 0.4 m/s (feedback on) 0.3 s after 10 grains were injected, made once
with the installed core and cached in beds/saltating.npz; timed with the
wind on. Either state is rebuilt into a fresh System from positions and
velocities only, so any core version can run it. Times 5 repeats of 2 000
steps after 1 000 warm-up steps and prints the best and the median repeat
(this shared machine's run-to-run spread is up to 30 %; the best repeat is
the least disturbed). Used to compare builds of different commits
(docs/benchmarks/README.md). --list-builds also times neighbour-list builds
alone: 200 steps each forced to rebuild (set_positions invalidates the
list), less 200 plain steps, per build.

--alternate times every thread count of --threads, with each pair kernel
variant of --kernels (for instance avx512 avx512_loads; default the one in
use), alternately in one process, round by round (--rounds, default 6,
of --round-steps steps, default 2 000; many short rounds, such as 80 of
300 steps, give a steadier median): this machine's drift disturbs that far
less than separate runs. --scalar-grain-pass adds each configuration with
the vector per-grain passes switched off (grain_pass.hpp), after it.

--core PATH loads the core from a built extension module (for instance the
_core*.so of `pip install --no-deps --target DIR` from a worktree of another
commit) in place of the installed one. This machine's speed drifts by up to
50 % between runs minutes apart, so two builds are best compared at the same
time, one per core, then with the cores swapped:

    taskset -c 0 python benchmarks/core_rate.py A --threads 1 --core A.so &
    taskset -c 1 python benchmarks/core_rate.py B --threads 1 --core B.so; wait
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # no idle BLAS threads beside ours

import argparse
import importlib.util
import statistics
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np


def load_core(path: str):
    """The extension module at `path`, installed as saltation._core."""
    spec = importlib.util.spec_from_file_location("saltation._core", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules["saltation._core"] = module
    spec.loader.exec_module(module)
    import saltation

    saltation._core = module
    return module


if "--core" in sys.argv:  # before anything imports the installed core
    load_core(sys.argv[sys.argv.index("--core") + 1])

from saltation import _core  # noqa: E402
from saltation.bed import bed_for  # noqa: E402
from saltation.engine import system_params  # noqa: E402
from saltation.scenario import Bed, Box, Scenario  # noqa: E402
from states import ratio_summary, saltating_state, system_from_state  # noqa: E402

SCN = Scenario(box=Box(lx_dm=20, ly_dm=8, lz_dm=100), bed=Bed(delta0_dm=15))
SALTATING = Path("beds/saltating.npz")


@contextmanager
def two_threads():
    """Two threads while a cached state is made, then the caller's count back
    (a script that set 1 thread and found no cache would otherwise time 2)."""
    before = _core.get_max_threads()
    _core.set_num_threads(2)
    try:
        yield
    finally:
        _core.set_num_threads(before)


def wind_params():
    p = system_params(SCN, wind=True)
    p.wind.ustar = 0.4
    return p


def settled_state() -> dict:
    """The 2 644-grain bed at rest (poured once and cached by bed_for): positions and radii."""
    bed = bed_for(SCN)
    n = len(bed.radii)
    return {"pos": bed.state["pos"].reshape(3, n).T, "radii": bed.radii}


def cached_saltating_state() -> dict:
    if not SALTATING.exists():
        with two_threads():
            st = saltating_state(SCN, bed_for(SCN), wind_params(), 0.3)
        del st["system"]
        SALTATING.parent.mkdir(parents=True, exist_ok=True)
        np.savez(SALTATING, **st)
    with np.load(SALTATING) as f:
        return {k: f[k] for k in f.files}


def bench_bed(grains: int):
    """bench_dem's settled W1 bed of 3 000 or 30 000 grains: (params, state, density).
    Made once and cached in beds/bench_<grains>.npz (delete it to remake it)."""
    import bench_dem as bd

    scn = bd.SMALL if grains == 3000 else bd.BIG
    path = Path(f"beds/bench_{grains}.npz")
    if not path.exists():
        small = bd.prepare_bed(bd.SMALL)
        n = len(small.radii)
        st = {"pos": small.state["pos"].reshape(3, n).T, "radii": small.radii}
        if grains == 30000:
            with two_threads():
                st = bd.big_settled_state(st)
        path.parent.mkdir(exist_ok=True)
        np.savez(path, **st)
    with np.load(path) as f:
        st = {k: f[k] for k in f.files}
    return system_params(bd.with_lammps_damping(scn)), st, scn.grains.density


def list_build_seconds(s, count: int = 200) -> float:
    """Seconds of one neighbour-list build of System s: steps that each
    rebuild (set_positions invalidates the list) less plain steps."""
    t = time.perf_counter()
    for _ in range(count):
        s.set_positions(s.positions)
        s.advance(1)
    forced = time.perf_counter() - t
    t = time.perf_counter()
    for _ in range(count):
        s.advance(1)
    return (forced - (time.perf_counter() - t)) / count


def time_alternating(configs, params, st, rho, label, rounds=6, steps=2000):
    """(pair kernel variant, threads, vector per-grain passes) configurations on one state, alternating:
    each of `rounds` rounds times `steps` steps of every configuration in
    turn (in reverse order every other round), each on a System of its own,
    so that the machine's drift falls on all alike. Prints each one's best
    and median round and its time per step over the first configuration's:
    per round (up to 12 rounds), and their median and quartiles."""
    def use(k, threads, vector):
        _core.set_pair_kernel(k)
        _core.set_num_threads(threads)
        _core.set_vector_grain_pass(vector)

    systems = []
    for config in configs:
        use(*config)
        systems.append(system_from_state(params, st, rho))
        systems[-1].advance(1000)
    times = [[] for _ in configs]
    runs = list(zip(configs, systems, times))
    for r in range(rounds):
        for config, s, t in runs if r % 2 == 0 else runs[::-1]:
            use(*config)
            t0 = time.perf_counter()
            s.advance(steps)
            t.append((time.perf_counter() - t0) / steps / s.n)
    _core.set_pair_kernel("")
    _core.set_vector_grain_pass(True)
    for (k, threads, vector), t in zip(configs, times):
        ratios, summary = ratio_summary(t, times[0])
        per_round = ": " + " ".join(f"{x:.2f}" for x in ratios) if rounds <= 12 else ""
        passes = "" if vector else ", scalar per-grain passes"
        print(f"[{label}] {k}, {threads} thread(s){passes}: best {min(t):.3g}, median "
              f"{statistics.median(t):.3g} s/particle-step; over the first, {summary} of {rounds} "
              f"rounds{per_round}", flush=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("label", nargs="?", default="this build")
    ap.add_argument("--state", choices=("settled", "saltating"), default="settled")
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--core", help="path of a built _core extension module to time instead")
    ap.add_argument("--list-builds", action="store_true", help="also time neighbour-list builds")
    ap.add_argument("--alternate", action="store_true",
                    help="time every (kernel, threads) pair alternately in one process instead")
    ap.add_argument("--rounds", type=int, default=6, help="with --alternate: rounds (default 6)")
    ap.add_argument("--round-steps", type=int, default=2000,
                    help="with --alternate: steps per configuration and round (default 2000)")
    ap.add_argument("--kernels", nargs="+", metavar="VARIANT",
                    help="with --alternate: these pair kernel variants of this build "
                    "(_core.pair_kernels()); default the one in use")
    ap.add_argument("--scalar-grain-pass", action="store_true",
                    help="with --alternate: each configuration also with the scalar per-grain passes")
    ap.add_argument("--bed", type=int, choices=(2644, 3000, 30000), default=2644,
                    help="2644: this script's bed; 3000, 30000: bench_dem's W1 beds (settled only)")
    a = ap.parse_args()
    if (a.kernels or a.scalar_grain_pass) and not a.alternate:
        ap.error("--kernels and --scalar-grain-pass need --alternate")
    if a.rounds < 2 or a.round_steps < 1:
        ap.error("--rounds must be at least 2 and --round-steps at least 1")
    rho = SCN.grains.density
    if a.bed != 2644:
        if a.state != "settled":
            ap.error("--bed 3000 and 30000 are settled beds: use --state settled")
        params, st, rho = bench_bed(a.bed)
    elif a.state == "settled":
        st = settled_state()
        params = system_params(SCN)
    else:
        st = cached_saltating_state()
        params = wind_params()
    if a.alternate:
        kernels = a.kernels or [_core.pair_kernel()]
        vector = (True, False) if a.scalar_grain_pass else (True,)
        time_alternating([(k, th, v) for th in a.threads for k in kernels for v in vector], params, st, rho,
                         f"{a.label}, {a.state} {a.bed}", a.rounds, a.round_steps)
        return
    for threads in a.threads:
        _core.set_num_threads(threads)
        s = system_from_state(params, st, rho)
        s.advance(1000)
        rates = []
        for _ in range(5):
            t = time.perf_counter()
            s.advance(2000)
            rates.append((time.perf_counter() - t) / 2000 / s.n)
        kernel = _core.pair_kernel() if hasattr(_core, "pair_kernel") else "per-entry"  # older builds
        bed = f"{a.state}" if a.bed == 2644 else f"{a.state} {a.bed}"
        print(f"{a.label} [{bed}, {kernel}]: {threads} thread(s) best {min(rates):.3g}, median "
              f"{statistics.median(rates):.3g} s/particle-step, {s.memory_bytes / s.n:.0f} B/grain")
        if a.list_builds:
            print(f"{a.label} [{a.state}, {kernel}]: {threads} thread(s) one list build "
                  f"{list_build_seconds(s) * 1e6:.0f} us", flush=True)


if __name__ == "__main__":
    main()
