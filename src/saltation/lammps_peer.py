"""The same work in LAMMPS, for benchmarks and cross-validation (issue 5).

The caller writes the inputs with `write_inputs` (no LAMMPS needed); LAMMPS
runs in its own process, under mpiexec for several ranks:

    mpiexec -n RANKS python -m saltation.lammps_peer DATA PARAMS.json STEPS OUT.npz [GRAVITY]

Model, matching saltation's damping = "lammps" mode: pair gran/hooke/history
(gamma_n, gamma_t in 1/s times m_eff), nve/sphere, gravity; the floor as
fix wall/gran when params["floor"]; frozen grains (type 2) in a `fix freeze`
group (m_eff = m_i against them, SI §S1.2), not integrated, 2-2 pairs
excluded; the box split along x between ranks. With params["drag"], the wind
drag of Eq. 1 in a fixed log profile (Eq. 2 with tau_p = 0, zero below h0)
as atom-style variables in `fix addforce` (saltation's wind with feedback off). OUT.npz holds the final
positions x, velocities v and forces f ordered by grain, and the wall time of
the run (steps = 0: the forces of the initial state).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np


def write_inputs(folder: Path, tag: str, positions, radii, density: float, box, params: dict,
                 velocities=None, frozen=None) -> tuple[Path, Path]:
    """LAMMPS data file (atom_style sphere) and the parameter file; returns their paths.

    params: dt, kn, kt, mu, gamma_n, gamma_t, skin (SI) and floor (bool)."""
    n = len(radii)
    frozen = np.zeros(n, np.uint8) if frozen is None else np.asarray(frozen)
    lx, ly, lz = (float(v) for v in box)
    data = Path(folder) / f"{tag}.data"
    with open(data, "w") as f:
        f.write(f"saltation state {tag}\n\n{n} atoms\n2 atom types\n\n0 {lx!r} xlo xhi\n"
                f"0 {ly!r} ylo yhi\n0 {lz!r} zlo zhi\n\nAtoms # sphere\n\n")
        for i, (p, r) in enumerate(zip(np.asarray(positions).tolist(), np.asarray(radii).tolist())):
            f.write(f"{i + 1} {1 + int(frozen[i])} {2 * r!r} {float(density)!r} {p[0]!r} {p[1]!r} {p[2]!r}\n")
        if velocities is not None:
            f.write("\nVelocities\n\n")
            for i, v in enumerate(np.asarray(velocities).tolist()):
                f.write(f"{i + 1} {v[0]!r} {v[1]!r} {v[2]!r} 0 0 0\n")
    pfile = Path(folder) / f"{tag}.json"
    pfile.write_text(json.dumps({**params, "frozen": bool(np.any(frozen))}))
    return data, pfile


def run(data: Path, pfile: Path, steps: int, out: Path, *, ranks: int = 1,
        python: str | None = None, gravity: float = 9.81) -> dict:
    """Run LAMMPS in a subprocess (mpiexec next to `python`, default this
    interpreter) and return OUT.npz as a dict. The PyPI wheels of lammps and
    mpich put libmpi in the environment's lib/, which goes on LD_LIBRARY_PATH."""
    import os
    import subprocess
    python = python or sys.executable
    prefix = Path(python).parent.parent  # the environment (not the resolved interpreter)
    env = dict(os.environ, OMP_NUM_THREADS="1",
               LD_LIBRARY_PATH=f"{prefix / 'lib'}:" + os.environ.get("LD_LIBRARY_PATH", ""))
    cmd = [python, "-m", "saltation.lammps_peer", str(data), str(pfile), str(steps), str(out),
           repr(float(gravity))]
    if ranks > 1:
        cmd = [str(Path(python).parent / "mpiexec"), "-n", str(ranks), *cmd]
    subprocess.run(cmd, check=True, env=env, capture_output=True, text=True)
    with np.load(out) as f:
        return {k: f[k] for k in f.files}


def commands(data: str, p: dict, gravity: float = 9.81) -> list[str]:
    """LAMMPS input for the run set-up (everything before `run`)."""
    gran = f"{p['kn']!r} {p['kt']!r} {p['gamma_n']!r} {p['gamma_t']!r} {p['mu']!r} 1"
    cmds = ["units si", "atom_style sphere", "atom_modify map array", "boundary p p f",
            "processors * 1 1", "comm_modify vel yes", f"read_data {data}",
            f"pair_style gran/hooke/history {gran}", "pair_coeff * *",
            f"neighbor {p['skin']!r} bin",
            "neigh_modify delay 0 every 1 check yes" + (" exclude type 2 2" if p["frozen"] else ""),
            "group mobile type 1", "fix integ mobile nve/sphere",
            f"fix grav mobile gravity {gravity!r} vector 0 0 -1", f"timestep {p['dt']!r}"]
    if p["frozen"]:
        cmds += ["group rigid type 2", "fix frz rigid freeze"]
    if p.get("floor", True):
        cmds.append(f"fix floor mobile wall/gran hooke/history {gran} zplane 0.0 NULL")
    if p.get("drag"):
        cmds += drag_commands(p["drag"])
    return cmds


def drag_commands(d: dict) -> list[str]:
    """Eq. 1 with the Cheng drag coefficient, in the finite form of wind.hpp:
    F = -k (a + |v_r|^(2/3))^(3/2) v_r, a = (32 mu_f / (rho_f d))^(2/3),
    k = pi d^2 rho_f / 8, v_r = v - u(z) x, u = u*/kappa ln((z - h0 + z0)/z0)
    above h0 (Eq. 2, tau_p = 0). d: ustar, kappa, z0, h0, rho_f, mu_f (SI)."""
    u = d["ustar"] / d["kappa"]
    h0, z0, rho, mu = d["h0"], d["z0"], d["rho_f"], d["mu_f"]
    return [
        # (z - h0)(z > h0) is max(z - h0, 0): u = 0 at and below h0
        f'variable ux atom "{u!r}*ln(((z-{h0!r})*(z>{h0!r})+{z0!r})/{z0!r})"',
        'variable rx atom "vx-v_ux"',
        f'variable s atom "(32*{mu!r}/({rho!r}*2*radius))^(2/3)+(v_rx^2+vy^2+vz^2)^(1/3)"',
        f'variable fac atom "PI*(2*radius)^2*{rho!r}/8*v_s^1.5"',
        'variable fx atom "-v_fac*v_rx"', 'variable fy atom "-v_fac*vy"',
        'variable fz atom "-v_fac*vz"',
        "fix drag mobile addforce v_fx v_fy v_fz",
    ]


def main(argv=None) -> None:
    from lammps import lammps
    args = (argv or sys.argv[1:])
    data, pfile, steps, out = args[:4]
    gravity = float(args[4]) if len(args) > 4 else 9.81
    p = json.loads(Path(pfile).read_text())
    lmp = lammps(cmdargs=["-log", "none", "-screen", "none"])
    for c in commands(data, p, gravity):
        lmp.command(c)
    lmp.command("run 0")
    t = time.perf_counter()
    lmp.command(f"run {int(steps)}")
    wall = time.perf_counter() - t
    n = lmp.get_natoms()
    x = np.array(lmp.gather_atoms("x", 1, 3)).reshape(n, 3)  # collective: every rank calls it
    v = np.array(lmp.gather_atoms("v", 1, 3)).reshape(n, 3)
    f = np.array(lmp.gather_atoms("f", 1, 3)).reshape(n, 3)
    if lmp.extract_setting("world_rank") == 0:
        np.savez(out, x=x, v=v, f=f, wall=wall, steps=int(steps), natoms=n)
    lmp.close()


if __name__ == "__main__":
    main()
