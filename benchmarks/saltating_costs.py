"""What the saltating state costs beyond the bed at rest, row by row, in one process.

    python benchmarks/saltating_costs.py [--threads N] [--rounds 5] [--steps 2000]

Four Systems of core_rate.py's 2 644-grain bed (20 x 8 d_m, delta0 = 15 d_m,
restitution damping): the bed at rest; its cached saltating state
(beds/saltating.npz, u* = 0.4 m/s) with the wind off ("contacts only"),
under the fixed log profile, and with feedback. Each round times --steps
steps of every row in turn (this machine's speed drifts, and rows timed
far apart inherit it), after 1 000 warm-up steps each. Prints per row the
best and median round in s/particle-step, the best over the bed at rest's
best, the list builds per --steps steps, the list entries per grain, the
fraction of them overlapping and the grains with no contact at the end.
"""

import argparse
import statistics
import time

from core_rate import SCN, cached_saltating_state, settled_state, wind_params
from saltation import _core
from saltation.engine import system_params
from states import system_from_state


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--steps", type=int, default=2000)
    a = ap.parse_args()
    _core.set_num_threads(a.threads)
    rho = SCN.grains.density
    at_rest = settled_state()
    saltating = cached_saltating_state()
    rows = {}
    for name, state, wind, feedback in (("bed at rest", at_rest, False, False),
                                        ("contacts only", saltating, False, False),
                                        ("fixed profile", saltating, True, False),
                                        ("feedback", saltating, True, True)):
        p = wind_params() if wind else system_params(SCN)
        p.wind.feedback = feedback
        s = system_from_state(p, state, rho)
        s.advance(1000)
        rows[name] = (s, [], [])
    for _ in range(a.rounds):
        for s, times, builds in rows.values():
            b0, t0 = s.neighbor_builds, time.perf_counter()
            s.advance(a.steps)
            times.append((time.perf_counter() - t0) / a.steps / s.n)
            builds.append(s.neighbor_builds - b0)
    base = min(rows["bed at rest"][1])
    for name, (s, times, builds) in rows.items():
        entries = len(s.get_state()["nl_index"])
        print(f"{name:14s} best {min(times):.3g}, median {statistics.median(times):.3g} s/particle-step "
              f"({min(times) / base:.2f}x); {statistics.mean(builds):.1f} list builds per {a.steps} steps; "
              f"{entries / s.n:.2f} entries per grain, {s.overlapping_pairs / max(entries, 1):.2f} overlapping; "
              f"{int((s.contacts == 0).sum())} grains without contact")


if __name__ == "__main__":
    main()
