"""States shared by the benchmark scripts: a bed in saltation, and a fresh
System rebuilt from positions and velocities only (so any core version can
run it)."""

import statistics

import numpy as np

from saltation.engine import make_system
from saltation.simulation import inject_grains


def saltating_state(scn, bed, params, seconds: float) -> dict:
    """`bed` under the wind of `params` (feedback on), `seconds` after
    scn.wind.inject grains were injected: positions, velocities, angular
    velocities, radii and the tau_p profile."""
    s = bed.system(params)
    s.update_bed_height()
    inject_grains(s, scn, np.random.default_rng(scn.seed + 1))
    s.advance(int(round(seconds / params.dt)))
    return {"pos": s.positions, "vel": s.velocities, "omega": s.angular_velocities,
            "radii": s.radii, "tau_p": s.wind_nodes_tau_p, "system": s}


def system_from_state(params, st: dict, density: float):
    """A System in state `st` (keys as saltating_state; vel and omega optional),
    with h0 evaluated and, under wind feedback, the saved tau_p profile."""
    s = make_system(params, st["pos"], st["radii"], density)
    if "vel" in st:
        s.set_velocities(st["vel"])
        s.set_angular_velocities(st["omega"])
    s.update_bed_height()
    if params.wind.enabled and params.wind.feedback:
        s.set_tau_p(st["tau_p"])
    return s


def ratio_summary(times: list, first: list) -> tuple[list, str]:
    """Per-round ratios of `times` over `first` (seconds per round, at least
    2 rounds), and "median M (quartiles Q1, Q3)" of them."""
    ratios = [t / f for t, f in zip(times, first)]
    q1, _, q3 = statistics.quantiles(ratios, n=4)
    return ratios, f"median {statistics.median(ratios):.3f} (quartiles {q1:.3f}, {q3:.3f})"
