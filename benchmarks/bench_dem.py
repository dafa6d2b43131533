"""W1/W2 benchmark: saltation against LAMMPS on the same beds.

    python benchmarks/bench_dem.py [--steps 2000] [--saltation-time 0.6] [--lammps-python PATH]
                                   [--out docs/benchmarks]

Beds: 3 000 grains in 20 x 8 d_m (poured and settled here) and the
paper-size 200 x 8 d_m bed (~30 000 grains: the small bed tiled 10 times
along x, stored in the order a pour of that box gives, bed.storage_order,
then 2 000 steps to relax the seams).

- W1, the settled bed, contacts only. "lammps-damping": gamma_n = gamma_t
  fixed (the e = 0.9 value for the mean pair), like for like with LAMMPS
  pair gran/hooke/history + fix wall/gran, 1 and 2 MPI ranks split along x.
  LAMMPS runs twice: with the skin LAMMPS_SKIN_DM = 0.2 d_m, and with the
  skin most of saltation's grains have on that bed (the median of its
  per-grain skins, run.skin_min_dm at rest: the same list cutoff, so the
  same pairs are examined). "restitution": saltation's default damping.
- W2, saltation in progress at u* = 0.4 m/s: the small bed under the wind
  with feedback, 10 grains injected, --saltation-time seconds simulated; the
  big bed is that state tiled 10 times (the box is periodic in x, so the
  tiling is seamless), in the same storage order. "feedback": the wind
  profile updated every step;
  "fixed profile": the log law held fixed, like for like with LAMMPS
  running the same drag (Eq. 1, fixed Eq. 2 profile) as atom-style
  variables in fix addforce, both with lammps damping. saltation also
  samples its measurements and tracks hops; LAMMPS does not. "W2 state,
  contacts only": the same saltating state with the wind off, so that the
  W2 rows over it are the cost of the wind coupling alone.

Each row is the best of 3 repeats of --steps steps, timed in rounds that
take every row in turn once all of them are set up (this shared machine's
speed drifts by up to 2x over minutes, and rows timed one after another
inherited that drift): in each round every saltation row, then LAMMPS's W1
runs, so that a LAMMPS / saltation ratio compares times taken minutes
apart at most. LAMMPS's W2 runs, 13-28 times slower than saltation's, run
in the first round only. Prints a Markdown table, with the LAMMPS / saltation
W1 ratio of each round and their median under it, then W2 feedback over W1
lammps-damping (same bed and threads) in each round, and writes it with
machine details to --out.
"""

import argparse
import dataclasses
import math
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # no idle BLAS threads beside ours

import numpy as np

from saltation import _core, lammps_peer
from saltation.bed import poured_depth, prepare_bed, storage_order
from saltation.engine import make_system, system_params, zeta_from_restitution
from saltation.scenario import Bed, Box, Scenario
from states import saltating_state, system_from_state

SMALL = Scenario(box=Box(lx_dm=20, ly_dm=8, lz_dm=1000), bed=Bed(n_grains=3000))
BIG = Scenario(box=Box(lx_dm=200, ly_dm=8, lz_dm=1000), bed=Bed(n_grains=30000))
TILES = 10
USTAR = 0.4
# LAMMPS's skin (d_m), as in every run since session 1; on the bed at rest it
# also runs with the median of saltation's per-grain skins (see the docstring).
LAMMPS_SKIN_DM = 0.2


def lammps_gamma(scn: Scenario) -> float:
    """gamma_n (1/s) giving e = 0.9 for the mean pair m_eff = m/2."""
    m = scn.grains.density * scn.grains.mean_volume()
    return 2 * zeta_from_restitution(0.9) * math.sqrt(scn.contact.kn / (0.5 * m))


def with_lammps_damping(scn: Scenario) -> Scenario:
    g = lammps_gamma(scn)
    contact = scn.contact.model_copy(update={"damping": "lammps", "gamma_n": g, "gamma_t": g})
    return scn.model_copy(update={"contact": contact})


def skins(s) -> tuple[float, float]:
    """The median and largest neighbour-list skin (m) of System s's mobile grains."""
    h = s.get_state()["nl_half_skin"][s.frozen == 0]
    return 2 * float(np.median(h)), 2 * float(h.max())


@dataclasses.dataclass
class LammpsRun:
    """One LAMMPS peer of a row: its inputs, and its s/particle-step per round."""
    skin: float  # m
    data: Path
    pfile: Path
    ranks: int
    every_round: bool  # else the first round only
    times: list = dataclasses.field(default_factory=list)

    def time(self, python: str, steps: int) -> None:
        r = lammps_peer.run(self.data, self.pfile, steps, self.data.with_suffix(f".{self.pfile.stem}.out.npz"),
                            ranks=self.ranks, python=python)
        self.times.append(float(r["wall"]) / int(r["steps"]) / int(r["natoms"]))


def time_rows(systems, steps, rounds=3, peers=(), python=None):
    """Seconds per particle-step of each (System, threads) in `systems` per
    round. Each round times every row once, in turn, then each LAMMPS run
    of `peers` (LammpsRun, with `python`) due in it, so that the machine's
    drift over the run (up to 2x here) falls on all rows alike and the
    ratios between rows (W2 / W1, 2 threads / 1, 30 000 / 3 000 grains,
    LAMMPS / saltation) compare times taken minutes apart at most."""
    for s, threads in systems:
        _core.set_num_threads(threads)
        s.advance(200)
    times = [[] for _ in systems]
    for r in range(rounds):
        for k, (s, threads) in enumerate(systems):
            _core.set_num_threads(threads)
            t = time.perf_counter()
            s.advance(steps)
            times[k].append((time.perf_counter() - t) / steps / s.n)
        for peer in peers:
            if r == 0 or peer.every_round:
                peer.time(python, steps)
    return times


def lammps_params(scn: Scenario, dt: float, skin: float, drag: dict | None = None) -> dict:
    c = with_lammps_damping(scn).contact
    return {"dt": dt, "kn": c.kn, "kt": c.kt, "mu": c.mu, "gamma_n": c.gamma_n,
            "gamma_t": c.gamma_t, "skin": skin, "floor": True, "drag": drag}


def small_saltating_state(bed, dt: float, seconds: float) -> dict:
    """The small bed under the wind (feedback on) after `seconds` of saltation."""
    prm = system_params(SMALL, wind=True, dt=dt)
    prm.wind.ustar = USTAR
    t = time.perf_counter()
    st = saltating_state(SMALL, bed, prm, seconds)
    s = st.pop("system")
    m = s.take_measurements()
    print(f"saltating state: {seconds} s simulated in {time.perf_counter() - t:.0f} s, "
          f"Q = {m['flux'] / max(m['samples'], 1) * 1e3:.1f} g/(m s) over the run, "
          f"{np.sum(s.contacts == 0)} grains airborne at the end", flush=True)
    return st


def tile(a: np.ndarray, lx: float, shift: bool) -> np.ndarray:
    return np.vstack([a + ([k * lx, 0, 0] if shift else 0) for k in range(TILES)])


def in_storage_order(big: dict) -> dict:
    """The per-grain arrays of a tiled state in the order a pour of the big
    box stores its grains (bed.storage_order: columns), not tile by tile."""
    lx, ly, _ = BIG.lengths()
    o = storage_order(big["pos"], lx, ly, poured_depth(BIG, len(big["radii"])), BIG.grains.d_largest)
    return {k: v if k == "tau_p" else v[o] for k, v in big.items()}


def big_saltating_state(salt: dict, by_tile: bool = False) -> dict:
    """The 30 000-grain W2 state: the small saltating state tiled TILES
    times along x (seamless: the box is periodic in x), with its tau_p; in
    storage order, or with by_tile tile after tile (grain i of tile k at
    index k n + i)."""
    lx = SMALL.lengths()[0]
    big = {"pos": tile(salt["pos"], lx, True), "radii": np.tile(salt["radii"], TILES),
           "vel": tile(salt["vel"], lx, False), "omega": tile(salt["omega"], lx, False),
           "tau_p": salt["tau_p"]}
    return big if by_tile else in_storage_order(big)


def big_settled_state(settled: dict) -> dict:
    """The 30 000-grain W1 bed: the settled small bed tiled TILES times
    along x, its seams relaxed for 2 000 steps."""
    tiled = in_storage_order({"pos": tile(settled["pos"], SMALL.lengths()[0], True),
                              "radii": np.tile(settled["radii"], TILES)})
    big = make_system(system_params(BIG), tiled["pos"], tiled["radii"], SMALL.grains.density)
    big.advance(2000)
    return {"pos": big.positions, "radii": big.radii, "vel": big.velocities,
            "omega": big.angular_velocities}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--saltation-time", type=float, default=0.6,
                    help="s of saltation simulated to make the W2 state")
    ap.add_argument("--lammps-python", help="python of an environment with `lammps[mpi]`")
    ap.add_argument("--out", default="docs/benchmarks")
    a = ap.parse_args()

    _core.set_num_threads(2)
    small_bed = prepare_bed(SMALL)
    n = len(small_bed.radii)
    rho = SMALL.grains.density
    dt = system_params(SMALL).dt
    settled = {"pos": small_bed.state["pos"].reshape(3, n).T, "radii": small_bed.radii,
               "vel": np.zeros((n, 3)), "omega": np.zeros((n, 3))}
    big_settled = big_settled_state(settled)
    salt = small_saltating_state(small_bed, dt, a.saltation_time)
    cases = {"3000": (SMALL, settled, salt), "30000": (BIG, big_settled, big_saltating_state(salt))}

    rows, systems = [], []
    tmp = Path(tempfile.mkdtemp(prefix="saltation-bench-"))
    for label, (scn, bed_state, salt_state) in cases.items():
        variants = {  # name: (scenario, state, wind, feedback)
            "W1 lammps-damping": (with_lammps_damping(scn), bed_state, False, False),
            "W1 restitution": (scn, bed_state, False, False),
            "W2 state, contacts only": (scn, salt_state, False, False),
            "W2 feedback": (scn, salt_state, True, True),
            "W2 fixed profile, lammps-damping": (with_lammps_damping(scn), salt_state, True, False),
        }
        for threads in (1, 2):
            _core.set_num_threads(threads)
            for name, (sc, st, wind, fb) in variants.items():
                prm = system_params(sc, wind=wind, dt=dt)
                prm.wind.ustar = USTAR
                prm.wind.feedback = fb
                s = system_from_state(prm, st, rho)
                systems.append((s, threads))
                peers = []
                if a.lammps_python and "lammps-damping" in name:
                    drag = None
                    if wind:
                        w = prm.wind
                        drag = {"ustar": w.ustar, "kappa": w.kappa, "z0": w.z0, "h0": s.h0,
                                "rho_f": w.rho_f, "mu_f": w.mu_f}
                    # at rest, also saltation's median skin: the same pairs examined
                    peer_skins = [LAMMPS_SKIN_DM * sc.d_m] + ([skins(s)[0]] if not wind else [])
                    for k, sk in enumerate(peer_skins):
                        data, pfile = lammps_peer.write_inputs(
                            tmp, f"{label}-{name[:2]}-{threads}-{k}", st["pos"], st["radii"], rho,
                            sc.lengths(), lammps_params(sc, dt, sk, drag), velocities=st["vel"])
                        peers.append(LammpsRun(sk, data, pfile, threads, every_round=not wind))
                rows.append((label, s.n, name, threads, peers))
                print(rows[-1][:4], flush=True)
    times = time_rows(systems, a.steps, peers=[p for r in rows for p in r[4]], python=a.lammps_python)
    # memory and skins as the timed steps left them
    rows = [r[:4] + (min(t), s.memory_bytes / s.n, skins(s), r[4], t)
            for r, t, (s, _) in zip(rows, times, systems)]

    d_m = SMALL.d_m
    lines = ["| grains | work | threads (ranks) | saltation s/particle-step | steps/s | core B/grain "
             "| saltation skin, median / largest (d_m) | LAMMPS s/particle-step (skin d_m) "
             "| LAMMPS / saltation |",
             "|---|---|---|---|---|---|---|---|---|"]
    per_round = []  # the W1 ratios of each round
    for label, n_g, name, th, ours, mem, skin, peers, rounds in rows:
        pe = "; ".join(f"{min(p.times):.3g} ({p.skin / d_m:.2g})" for p in peers) or "–"
        ra = "; ".join(f"{min(p.times) / ours:.2f}" for p in peers) or "–"
        lines.append(f"| {label} ({n_g}) | {name} | {th} | {ours:.3g} | {1 / (ours * n_g):.0f} | {mem:.0f} "
                     f"| {skin[0] / d_m:.2g} / {skin[1] / d_m:.2g} | {pe} | {ra} |")
        for p in peers:
            if p.every_round:
                ratios = [lt / st for lt, st in zip(p.times, rounds)]
                per_round.append(f"{label}, {th} thread(s), LAMMPS skin {p.skin / d_m:.2g} d_m: "
                                 + ", ".join(f"{r:.2f}" for r in ratios) + f" (median {np.median(ratios):.2f})")
    if per_round:
        lines.append("")
        lines.append("W1 lammps-damping, LAMMPS / saltation in each round (each pair timed minutes apart at most):")
        lines.append("")
        lines.extend(f"- {line}" for line in per_round)
    lines.append("")
    lines.append("W2 feedback / W1 lammps-damping on the same bed and threads, in each round (timed seconds apart):")
    lines.append("")
    round_times = {(lab, th, nm): rounds for lab, _, nm, th, *_, rounds in rows}
    for (lab, th, nm), w2 in round_times.items():
        w1 = round_times.get((lab, th, "W1 lammps-damping"))
        if nm == "W2 feedback" and w1:
            ratios = [x / y for x, y in zip(w2, w1)]
            lines.append(f"- {lab}, {th} thread(s): " + ", ".join(f"{r:.2f}" for r in ratios)
                         + f" (median {np.median(ratios):.2f}; of the best rounds {min(w2) / min(w1):.2f})")
    paper_steps = 15.0 / dt
    best = min(o for lab, _, nm, th, o, *_ in rows if lab == "30000" and nm == "W2 feedback")
    lines.append("")
    lines.append(f"Projected paper-scale run (30 000 grains, 15 s, dt = {dt:.3g} s, W2 feedback, "
                 f"2 threads): {paper_steps * 30000 * best / 3600:.1f} h.")
    table = "\n".join(lines)
    print(table)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    cpu = next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")),
               platform.processor())
    (out / "w1_w2.md").write_text(
        f"# W1/W2 benchmark\n\nCommand: `python benchmarks/bench_dem.py --steps {a.steps} "
        f"--saltation-time {a.saltation_time}"
        f"{' --lammps-python ' + a.lammps_python if a.lammps_python else ''}`\n\n"
        f"Machine: {cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}; "
        f"Python {sys.version.split()[0]}; saltation pair kernel {_core.pair_kernel()}; "
        f"date {time.strftime('%Y-%m-%d')}.\n\n{table}\n")


if __name__ == "__main__":
    main()
