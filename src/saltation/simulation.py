"""Run control: a settled bed under the wind, advanced in chunks (DESIGN §2.4-2.5, §3).

Python never loops over steps: each output interval is one ``advance`` call,
after which the core's running sums are read out (``take_measurements``).
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, field

import numpy as np

from . import _core
from .bed import SettledBed, bed_for, bed_thickness, poured_depth, restore_storage_order
from .engine import system_params
from .scenario import Scenario


@dataclass
class RunRecord:
    """Everything measured in one run, per output interval (arrays over time)."""

    scenario: Scenario
    dt: float
    time: list = field(default_factory=list)            # s, end of each interval
    flux: list = field(default_factory=list)            # kg/(m s), interval mean of SI Eq. 8
    flux_std: list = field(default_factory=list)        # kg/(m s), std of the samples
    airborne_mass: list = field(default_factory=list)   # kg/m^2
    airborne_count: list = field(default_factory=list)  # grains
    h0: list = field(default_factory=list)              # m
    delta: list = field(default_factory=list)           # m
    drag_x: list = field(default_factory=list)          # N, total drag on grains
    ground_x: list = field(default_factory=list)        # N, force of the rigid ground
    fluid_stress_bed: list = field(default_factory=list)  # Pa
    tau_p_bed: list = field(default_factory=list)       # Pa
    profiles: dict = field(default_factory=lambda: {k: [] for k in PROFILE_KEYS})
    hops: list = field(default_factory=list)            # arrays (n, 7), see measure.hpp
    bed_meta: dict = field(default_factory=dict)
    wall_time: float = 0.0
    profile_dz: float = 0.0
    final: dict = field(default_factory=dict)  # grain positions, radii, frozen flags at the end


PROFILE_KEYS = ("solid_volume", "mass", "momentum_x", "wind_u", "tau_p")

# Steps between two restorations of the bed's storage order (restore_storage_order):
# in saltation 11 % of neighbouring slots hold grains > 3 columns apart after
# 0.1 s (2e5 steps), and a restoration of 30 000 grains takes 12-16 ms, under
# 0.1 % of 20 000 steps (docs/benchmarks/README.md, item 14).
RESORT_STEPS = 20_000


def inject_grains(system: _core.System, scn: Scenario, rng: np.random.Generator) -> None:
    """Start transport (DESIGN §2.4): wind.inject grains 10 d_m above the bed,
    moving downwind and downward at 45 degrees with speed wind.inject_speed."""
    k = scn.wind.inject
    if k == 0:
        return
    lx, ly, _ = scn.lengths()
    d = scn.grains.sample(rng, k)
    x = (np.arange(k) + 0.5) / k * lx
    y = rng.uniform(0.25, 0.75, k) * ly
    z = system.h0 + 10 * scn.d_m + np.arange(k) % 3 * 1.5 * scn.d_m
    v = scn.wind.inject_speed / math.sqrt(2)
    vel = np.tile([v, 0.0, -v], (k, 1))
    system.add_grains(np.column_stack([x, y, z]), vel, d / 2, scn.grains.density)


def _threads(scn: Scenario) -> None:
    if scn.run.threads:
        _core.set_num_threads(scn.run.threads)


def run(scn: Scenario, *, progress: bool = True, bed: SettledBed | None = None,
        snapshot_writer=None) -> RunRecord:
    """Run a scenario to its duration; return the record (see ``output.write_result``)."""
    _threads(scn)
    t_wall = _time.perf_counter()
    bed = bed if bed is not None else bed_for(scn)
    params = system_params(scn, wind=True)
    s = bed.system(params)
    s.update_bed_height()
    rng = np.random.default_rng(scn.seed + 1)
    inject_grains(s, scn, rng)
    s.take_measurements()  # discard sums of the set-up

    steps_per_out = max(1, int(round(scn.run.output_interval / params.dt)))
    n_out = int(math.ceil(scn.run.duration / (steps_per_out * params.dt)))
    rec = RunRecord(scn, params.dt, bed_meta=dict(bed.meta), profile_dz=params.measure.profile_dz)
    snap_every = (max(1, int(round(scn.output.snapshot_interval / (steps_per_out * params.dt))))
                  if scn.output.snapshot_interval else 0)
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=n_out * steps_per_out * params.dt, unit="s(sim)", bar_format=(
            "{l_bar}{bar}| {n:.3f}/{total:.3f} s [{elapsed}<{remaining}] {postfix}"))
    depth = poured_depth(scn, bed.n_mobile)
    resort_every = max(1, math.ceil(RESORT_STEPS / steps_per_out))  # output intervals
    for k in range(n_out):
        s.advance(steps_per_out)
        if (k + 1) % resort_every == 0:
            restore_storage_order(s, scn, depth)
        m = s.take_measurements()
        ns = max(m["samples"], 1)
        q = m["flux"] / ns
        rec.time.append(s.time)
        rec.flux.append(q)
        rec.flux_std.append(math.sqrt(max(m["flux2"] / ns - q * q, 0.0)))
        rec.airborne_mass.append(m["airborne_mass"] / ns)
        rec.airborne_count.append(m["airborne_count"] / ns)
        rec.drag_x.append(m["drag_x"] / ns)
        rec.ground_x.append(m["ground_x"] / ns)
        rec.fluid_stress_bed.append(m["fluid_stress_bed"] / ns)
        rec.tau_p_bed.append(m["tau_p_bed"] / ns)
        rec.h0.append(s.h0)
        rec.delta.append(bed_thickness(s, scn.d_m))
        npf = max(m["profile_samples"], 1)
        for key in PROFILE_KEYS:
            rec.profiles[key].append(m[key] / npf)
        rec.hops.append(m["hops"])  # sorted by the core (lift-off time first)
        if snapshot_writer and snap_every and k % snap_every == 0:
            snapshot_writer(s, k)
        if bar:
            bar.n = (k + 1) * steps_per_out * params.dt  # the same product as total: no overshoot
            bar.set_postfix_str(f"airborne {rec.airborne_count[-1]:.0f}, Q {q * 1e3:.3g} g/(m s)")
    if bar:
        bar.close()
    rec.final = {"positions": s.positions, "radii": s.radii, "frozen": s.frozen}
    rec.wall_time = _time.perf_counter() - t_wall
    return rec
