"""Bed preparation: pour, settle, freeze; bed files; the bed-thickness definition.

DESIGN §2.3. A bed is the settled state of the core (every array, the contact
history included), so a run that loads it continues exactly as if it had
poured the bed itself.

Bed thickness (one definition, used for delta0, delta(t) and delta_s)::

    delta = V_bed / (PHI_REF * A)

V_bed is the volume of the mobile grains whose centre lies below h0 + d_m/2
(h0 the bed height, see ``System.update_bed_height``), A = Lx Ly and
PHI_REF = 0.6 the packing fraction of a poured bed of these grains
(measured: docs/bed.md). It is the thickness the mobile sand would have as a
uniform packing, independent of the ground's roughness.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import _core
from .engine import GRAVITY, make_system, system_params
from .scenario import Scenario

PHI_REF = 0.6


def grains_for_thickness(scn: Scenario, delta0_dm: float) -> int:
    """N_p that gives a cover of delta0_dm (in d_m) by the definition above."""
    lx, ly, _ = scn.lengths()
    return int(round(delta0_dm * scn.d_m * PHI_REF * lx * ly / scn.grains.mean_volume()))


def bed_thickness(system: _core.System, d_m: float) -> float:
    """delta (m) of the current state; uses the system's current h0."""
    z = system.positions[:, 2]
    r = system.radii
    mobile = system.frozen == 0
    in_bed = mobile & (z < system.h0 + 0.5 * d_m)
    p = system.params
    return float(np.sum(4.0 / 3.0 * np.pi * r[in_bed] ** 3) / (PHI_REF * p.lx * p.ly))


def packing_fraction(positions: np.ndarray, radii: np.ndarray, area: float, z_lo: float, z_hi: float) -> float:
    """Solid fraction in the slab z_lo < z < z_hi, exact sphere-slab volumes."""
    z = positions[:, 2]
    a = np.clip(z_lo - z, -radii, radii)
    b = np.clip(z_hi - z, -radii, radii)

    def cap(h):  # volume of a sphere below height h relative to its centre, h in [-r, r]
        return np.pi * (radii * (h + radii) ** 2 - (h + radii) ** 3 / 3.0)

    return float(np.sum(cap(b) - cap(a)) / (area * (z_hi - z_lo)))


@dataclass
class SettledBed:
    """A settled bed: the full core state plus what it was made from."""

    radii: np.ndarray
    frozen: np.ndarray
    density: float
    state: dict
    meta: dict = field(default_factory=dict)

    @property
    def n_mobile(self) -> int:
        return int(np.sum(self.frozen == 0))

    def system(self, params: _core.SystemParams) -> _core.System:
        """A System in exactly this state, with the given parameters (wind, dt...).
        Its clock starts at t = 0 (the settling time is in meta["settle_time"])."""
        n = len(self.radii)
        st = self.state
        grain_id = st.get("grain_id", np.arange(n, dtype=np.int32))  # the grain in each slot
        pos = np.empty((n, 3))
        pos[grain_id] = st["pos"].reshape(3, n).T
        s = make_system(params, pos, self.radii, self.density, self.frozen)
        s.set_state(
            st["pos"], st["vel"], st["omega"], st["force"], st["torque"], st["floor_history"],
            st["image_x"], st["nl_start"], st["nl_index"], st["nl_history"], st["nl_ref_pos"],
            self._half_skins(params), 0, float(st["h0"]), float(st["ground_height"]), grain_id,
        )
        return s

    def _half_skins(self, params: _core.SystemParams) -> np.ndarray:
        """Half skin of each grain at the last list build (m). Beds saved
        before the per-grain skin hold one skin for all grains (nl_skin), and
        those before the adaptive skin were listed with the fixed run.skin_dm."""
        st = self.state
        if "nl_half_skin" in st:
            return st["nl_half_skin"]
        return np.full(len(self.radii), 0.5 * float(st.get("nl_skin", params.skin)))

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp.npz")
        arrays = {f"state_{k}": np.asarray(v) for k, v in self.state.items()}
        np.savez(tmp, radii=self.radii, frozen=self.frozen, density=self.density,
                 meta=json.dumps(self.meta), **arrays)
        tmp.replace(path)  # never leave a half-written bed behind
        return path

    @classmethod
    def load(cls, path: str | Path) -> "SettledBed":
        with np.load(path, allow_pickle=False) as f:
            state = {k[6:]: f[k] for k in f.files if k.startswith("state_")}
            for k in ("time_steps",):
                state[k] = int(state[k])
            for k in ("h0", "ground_height", "nl_skin"):
                if k in state:
                    state[k] = float(state[k])
            return cls(f["radii"], f["frozen"], float(f["density"]), state,
                       json.loads(str(f["meta"])))


def bed_key(scn: Scenario) -> str:
    """Hash of everything that determines a settled bed (DESIGN §2.3)."""
    relevant = {
        "grains": scn.grains.model_dump(),
        "contact": scn.contact.model_dump(),
        "box": scn.box.model_dump(),
        "ground": scn.ground.model_dump(),
        "bed": scn.bed.model_dump(),
        "seed": scn.seed,
        "dt": scn.run.dt,
        "skin_dm": scn.run.skin_dm,
        "skin_min_dm": scn.run.skin_min_dm,  # the skins decide when lists are built, hence the rounding
        "format": 3,  # 2: half neighbour list in the saved state; 3: storage_order
    }
    return hashlib.sha256(json.dumps(relevant, sort_keys=True).encode()).hexdigest()[:16]


def folded(c: np.ndarray, count: int) -> np.ndarray:
    """Position of column c (0..count-1) in the order 0, count-1, 1, count-2, ...:
    neighbours across the periodic seam at x = 0 are near in that order too."""
    return np.where(2 * c < count, 2 * c, 2 * (count - 1 - c) + 1)


def column_order(pos: np.ndarray, lx: float, ly: float, cell: float) -> np.ndarray:
    """The permutation of the grains at pos (N, 3; m) that stores them column
    by column: x columns of width `cell` (m) in the folded order, y rows
    within a column, height within a row."""
    nx, ny = max(1, int(lx // cell)), max(1, int(ly // cell))
    ix = np.clip((pos[:, 0] * (nx / lx)).astype(int), 0, nx - 1)
    iy = np.clip((pos[:, 1] * (ny / ly)).astype(int), 0, ny - 1)
    return np.lexsort((pos[:, 2], iy, folded(ix, nx)))


def storage_order(pos: np.ndarray, lx: float, ly: float, depth: float, cell: float) -> np.ndarray:
    """The order in which a bed of `depth` (m) keeps its grains at pos (N, 3;
    m) in memory. The core's threads and kernel partitions each take a
    range of indices, and grains near the boundary of two ranges cost both
    cores (docs/benchmarks/README.md, item 13). In the pour's layer order a
    boundary is a horizontal plane, in column order two vertical ones; each
    costs about one layer or one column either side of it, so columns win
    when the bed is more than twice as long (x) as it is deep, as the
    paper's beds are (200 d_m long, 0-15 d_m deep). Otherwise the pour's
    order is kept (identity)."""
    if in_columns(lx, depth):
        return column_order(pos, lx, ly, cell)
    return np.arange(len(pos))


def in_columns(lx: float, depth: float) -> bool:
    """Whether a bed `lx` long and `depth` deep (m) is stored in columns (storage_order)."""
    return lx > 2.0 * depth


def poured_depth(scn: Scenario, n_mobile: int) -> float:
    """delta0 (m) of n_mobile grains packed at PHI_REF over the box floor, as
    grains_for_thickness counts them: the depth storage_order is told."""
    lx, ly, _ = scn.lengths()
    return n_mobile * scn.grains.mean_volume() / (PHI_REF * lx * ly)


def restore_storage_order(system: _core.System, scn: Scenario, depth: float) -> bool:
    """Store a running system's grains in column order again
    (System.store_in_order) if its bed, `depth` deep (m), is stored in
    columns; returns whether it was. A grain that hops keeps its slot in
    memory wherever it lands, so the order decays in saltation
    (docs/benchmarks/README.md, item 14)."""
    lx, ly, _ = scn.lengths()
    if not in_columns(lx, depth):
        return False
    order = column_order(system.positions, lx, ly, scn.grains.d_largest)
    system.store_in_order(order.astype(np.int32))
    return True


def _lattice(n: int, lx: float, ly: float, spacing: float, z_start: float,
             rng: np.random.Generator) -> np.ndarray:
    """n sites of a square lattice filling x-y layers upward from z_start, jittered."""
    nx = max(1, int(lx / spacing))
    ny = max(1, int(ly / spacing))
    sx, sy = lx / nx, ly / ny
    k = np.arange(n)
    layer, rem = np.divmod(k, nx * ny)
    iy, ix = np.divmod(rem, nx)
    pos = np.column_stack([(ix + 0.5) * sx, (iy + 0.5) * sy, z_start + layer * spacing])
    jitter = 0.05 * (min(sx, sy, spacing) - spacing / 1.1)
    pos[:, :2] += rng.uniform(-1, 1, (n, 2)) * max(jitter, 0.02 * spacing)
    return pos


def settle(system: _core.System, scn: Scenario, *, check_every: int = 2000,
           progress=None) -> dict:
    """Advance until at rest: mean kinetic energy per mobile grain below
    ``bed.rest_energy * m_mean * g * d_m`` (translational + rotational).
    Returns the settling record (time, steps, final energy ratio)."""
    mobile = system.frozen == 0
    n_mob = int(mobile.sum())
    if n_mob == 0:
        return {"settle_time": 0.0, "energy_ratio": 0.0}
    m_mean = float(np.mean(system.masses[mobile]))
    scale = m_mean * GRAVITY * scn.d_m
    t0 = system.time
    ratio = math.inf
    min_time = 0.02  # s: let the pour reach the ground before testing rest
    while True:
        system.advance(check_every)
        ratio = system.kinetic_energy() / n_mob / scale
        if progress:
            progress(system.time - t0, ratio)
        if system.time - t0 >= min_time and ratio < scn.bed.rest_energy:
            break
        if system.time - t0 > scn.bed.max_settle_time:
            raise RuntimeError(
                f"bed did not settle within bed.max_settle_time = {scn.bed.max_settle_time} s "
                f"(kinetic energy ratio {ratio:.2e}, criterion {scn.bed.rest_energy:.1e})"
            )
    return {"settle_time": system.time - t0, "energy_ratio": ratio}


def _settling_params(scn: Scenario) -> _core.SystemParams:
    p = system_params(scn, wind=False)
    p.viscous_damping = scn.bed.settle_damping
    return p


def _rough_ground(scn: Scenario, rng: np.random.Generator):
    """A monolayer of grains settled on the floor, then frozen (SI §S1.2)."""
    lx, ly, _ = scn.lengths()
    spacing = 1.02 * scn.grains.d_largest
    n = max(1, int(lx / spacing)) * max(1, int(ly / spacing))
    d = scn.grains.sample(rng, n)
    pos = _lattice(n, lx, ly, spacing, 0.5 * scn.grains.d_largest + 0.05 * scn.d_m, rng)
    s = make_system(_settling_params(scn), pos, d / 2, scn.grains.density)
    settle(s, scn)
    return s.positions, s.radii


def prepare_bed(scn: Scenario, *, progress=None) -> SettledBed:
    """Pour the scenario's mobile grains on its ground and settle them."""
    t_wall = time.perf_counter()
    rng = np.random.default_rng(scn.seed)
    lx, ly, lz = scn.lengths()
    if scn.ground.kind == "rough":
        g_pos, g_rad = _rough_ground(scn, rng)
        g_top = float(np.max(g_pos[:, 2] + g_rad))
    else:
        g_pos, g_rad = np.zeros((0, 3)), np.zeros(0)
        g_top = 0.0

    n_p = scn.bed.n_grains if scn.bed.n_grains is not None else grains_for_thickness(scn, scn.bed.delta0_dm)
    spacing = 1.05 * scn.grains.d_largest
    d = scn.grains.sample(rng, n_p)
    pos = _lattice(n_p, lx, ly, spacing, g_top + 0.55 * scn.grains.d_largest, rng)
    if n_p and pos[:, 2].max() + spacing > lz:
        raise ValueError(f"box.lz_dm: the pour needs {pos[:, 2].max() / scn.d_m:.0f} d_m; increase box.lz_dm")
    all_pos = np.vstack([g_pos, pos])
    radii = np.concatenate([g_rad, d / 2])
    frozen = np.concatenate([np.ones(len(g_rad), np.uint8), np.zeros(n_p, np.uint8)])
    order = storage_order(all_pos, lx, ly, poured_depth(scn, n_p), scn.grains.d_largest)
    all_pos, radii, frozen = all_pos[order], radii[order], frozen[order]
    s = make_system(_settling_params(scn), all_pos, radii, scn.grains.density, frozen)
    # Rigid surface height: h0 of the frozen layer alone (0 for the flat floor).
    s.ground_height = _frozen_surface(g_pos, g_rad)
    rec = settle(s, scn, progress=progress)
    s.update_bed_height()
    delta0 = bed_thickness(s, scn.d_m)
    meta = {
        "key": bed_key(scn),
        "n_mobile": int(n_p),
        "n_frozen": int(len(g_rad)),
        "delta0_m": delta0,
        "delta0_dm": delta0 / scn.d_m,
        "h0_m": s.h0,
        "ground_height_m": s.ground_height,
        "dt": s.params.dt,
        "wall_time_s": time.perf_counter() - t_wall,
        **rec,
    }
    return SettledBed(s.radii, s.frozen, scn.grains.density, s.get_state(), meta)


def _frozen_surface(pos: np.ndarray, radii: np.ndarray) -> float:
    """Height of the rigid rough surface: mean top of the frozen grains (m)."""
    return float(np.mean(pos[:, 2] + radii)) if len(radii) else 0.0


def bed_for(scn: Scenario, *, progress=None) -> SettledBed:
    """The settled bed of a scenario: loaded from bed_directory when one with the
    same key exists, otherwise poured, settled and saved there."""
    path = Path(scn.output.bed_directory) / f"bed-{bed_key(scn)}.npz"
    if path.exists():
        return SettledBed.load(path)
    bed = prepare_bed(scn, progress=progress)
    bed.save(path)
    return bed
