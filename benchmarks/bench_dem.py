"""W1/W2 benchmark: saltation against LAMMPS on the same settled beds.

    python benchmarks/bench_dem.py [--steps 2000] [--lammps-python PATH] [--out docs/benchmarks]

Beds: 3 000 grains in 20 x 8 d_m (poured and settled here) and the
paper-size 200 x 8 d_m bed (~30 000 grains: the small bed tiled 10 times
along x, then 2 000 steps to relax the seams). Rows:

- W1, contacts only, saltation with damping = "lammps" (gamma_n = gamma_t
  fixed, the e = 0.9 value for the mean pair) -- like for like with LAMMPS
  pair gran/hooke/history + fix wall/gran, 1 and 2 MPI ranks split along x;
- W1 with per-pair restitution damping (saltation's default);
- W2 wind at u* = 0.4 m/s on the same bed, feedback every step and profile
  held fixed (drag, profile and measurements cost; saltation only).

Prints a Markdown table and writes it with machine details to --out.
"""

import argparse
import math
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from saltation import _core, lammps_peer
from saltation.bed import prepare_bed
from saltation.engine import make_system, system_params, zeta_from_restitution
from saltation.scenario import Bed, Box, Scenario

SMALL = Scenario(box=Box(lx_dm=20, ly_dm=8, lz_dm=1000), bed=Bed(n_grains=3000))
BIG = Scenario(box=Box(lx_dm=200, ly_dm=8, lz_dm=1000), bed=Bed(n_grains=30000))


def lammps_gamma(scn: Scenario) -> float:
    """gamma_n (1/s) giving e = 0.9 for the mean pair m_eff = m/2."""
    m = scn.grains.density * scn.grains.mean_volume()
    return 2 * zeta_from_restitution(0.9) * math.sqrt(scn.contact.kn / (0.5 * m))


def with_lammps_damping(scn: Scenario) -> Scenario:
    g = lammps_gamma(scn)
    contact = scn.contact.model_copy(update={"damping": "lammps", "gamma_n": g, "gamma_t": g})
    return scn.model_copy(update={"contact": contact})


def time_ours(system, steps):
    system.advance(200)
    t = time.perf_counter()
    system.advance(steps)
    return (time.perf_counter() - t) / steps / system.n


def export_for_lammps(pos, radii, scn, dt, folder: Path, tag: str):
    c = with_lammps_damping(scn).contact
    params = {"dt": dt, "kn": c.kn, "kt": c.kt, "mu": c.mu, "gamma_n": c.gamma_n,
              "gamma_t": c.gamma_t, "skin": scn.run.skin_dm * scn.d_m, "floor": True}
    return lammps_peer.write_inputs(folder, tag, pos, radii, scn.grains.density, scn.lengths(), params)


def time_lammps(python, ranks, data, params, steps):
    r = lammps_peer.run(data, params, steps, data.with_suffix(".out.npz"), ranks=ranks, python=python)
    return float(r["wall"]) / int(r["steps"]) / int(r["natoms"])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--lammps-python", help="python of an environment with `lammps[mpi]`")
    ap.add_argument("--out", default="docs/benchmarks")
    a = ap.parse_args()

    _core.set_num_threads(2)
    small_bed = prepare_bed(SMALL)
    n = len(small_bed.radii)
    pos = small_bed.state["pos"].reshape(3, n).T
    dt = system_params(SMALL).dt
    lx = SMALL.lengths()[0]
    tiled = np.vstack([pos + [k * lx, 0, 0] for k in range(10)])
    tiled_r = np.tile(small_bed.radii, 10)
    big = make_system(system_params(BIG), tiled, tiled_r, SMALL.grains.density)
    big.advance(2000)  # relax the seams
    beds = {"3000": (SMALL, small_bed.state["pos"].reshape(3, n).T, small_bed.radii),
            "30000": (BIG, big.positions, big.radii)}

    rows = []
    tmp = Path(tempfile.mkdtemp(prefix="saltation-bench-"))
    for label, (scn, p, r) in beds.items():
        data, params = export_for_lammps(p, r, scn, dt, tmp, label)
        variants = {
            "W1 lammps-damping": (with_lammps_damping(scn), False, True),
            "W1 restitution": (scn, False, True),
            "W2 feedback": (scn, True, True),
            "W2 fixed profile": (scn, True, False),
        }
        for threads in (1, 2):
            _core.set_num_threads(threads)
            for name, (sc, wind, fb) in variants.items():
                prm = system_params(sc, wind=wind, dt=dt)
                prm.wind.ustar = 0.4
                prm.wind.feedback = fb
                s = make_system(prm, p, r, scn.grains.density)
                s.update_bed_height()
                ours = time_ours(s, a.steps)
                peer = None
                if name.startswith("W1 lammps") and a.lammps_python:
                    peer = time_lammps(a.lammps_python, threads, data, params, a.steps)
                rows.append((label, name, threads, ours, s.memory_bytes / s.n, peer))
                print(rows[-1], flush=True)

    lines = ["| grains | work | threads (ranks) | saltation s/particle-step | steps/s | core B/grain "
             "| LAMMPS s/particle-step | LAMMPS / saltation |", "|---|---|---|---|---|---|---|---|"]
    for label, name, th, ours, mem, peer in rows:
        n_g = int(label)
        pe = f"{peer:.3g}" if peer else "–"
        ra = f"{peer / ours:.2f}" if peer else "–"
        lines.append(f"| {n_g} | {name} | {th} | {ours:.3g} | {1 / (ours * n_g):.0f} | {mem:.0f} | {pe} | {ra} |")
    paper_steps = 15.0 / dt
    best = min(o for lab, nm, th, o, *_ in rows if lab == "30000" and nm == "W2 feedback")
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
        f"# W1/W2 benchmark\n\nCommand: `python benchmarks/bench_dem.py --steps {a.steps}"
        f"{' --lammps-python ' + a.lammps_python if a.lammps_python else ''}`\n\n"
        f"Machine: {cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}; "
        f"Python {sys.version.split()[0]}; date {time.strftime('%Y-%m-%d')}.\n\n{table}\n")


if __name__ == "__main__":
    main()
