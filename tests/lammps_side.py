"""LAMMPS half of tests/test_lammps_crosscheck.py (run with LAMMPS's Python).

    python lammps_side.py STATE.npz STEPS OUT.npz

STATE.npz: positions, velocities, radii, frozen flags, density, box, dt,
kn, kt, mu, gamma_n, gamma_t, skin. Frozen grains are type 2: in a
`fix freeze` group (infinite mass for gran pairs, as SI §S1.2), excluded
from integration and from 2-2 pairs. No floor contacts occur in the test.
"""

import sys
import tempfile
from pathlib import Path

import numpy as np
from lammps import lammps


def main():
    b = np.load(sys.argv[1])
    steps = int(sys.argv[2])
    x, v, r, frz = b["positions"], b["velocities"], b["radii"], b["frozen"]
    lx, ly, lz = b["box"].tolist()
    n = len(r)
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "state.data"
        with open(data, "w") as f:
            f.write(f"state\n\n{n} atoms\n2 atom types\n\n0 {lx!r} xlo xhi\n0 {ly!r} ylo yhi\n"
                    f"0 {lz!r} zlo zhi\n\nAtoms # sphere\n\n")
            for i in range(n):
                f.write(f"{i + 1} {1 + int(frz[i])} {2 * float(r[i])!r} {float(b['density'])!r} "
                        f"{float(x[i, 0])!r} {float(x[i, 1])!r} {float(x[i, 2])!r}\n")
            f.write("\nVelocities\n\n")
            for i in range(n):
                f.write(f"{i + 1} {float(v[i, 0])!r} {float(v[i, 1])!r} {float(v[i, 2])!r} 0 0 0\n")
        lmp = lammps(cmdargs=["-log", "none", "-screen", "none"])
        for c in ("units si", "atom_style sphere", "atom_modify map array", "boundary p p f",
                  "comm_modify vel yes", f"read_data {data}"):
            lmp.command(c)
    g = f"{float(b['kn'])!r} {float(b['kt'])!r} {float(b['gamma_n'])!r} {float(b['gamma_t'])!r} {float(b['mu'])!r} 1"
    for c in (f"pair_style gran/hooke/history {g}", "pair_coeff * *",
              f"neighbor {float(b['skin'])!r} bin", "neigh_modify delay 0 every 1 check yes exclude type 2 2",
              "group mobile type 1", "group rigid type 2", "fix integ mobile nve/sphere",
              "fix grav mobile gravity 9.81 vector 0 0 -1", "fix frz rigid freeze",
              f"timestep {float(b['dt'])!r}", f"run {steps}"):
        lmp.command(c)
    xs = np.array(lmp.gather_atoms("x", 1, 3)).reshape(n, 3)
    vs = np.array(lmp.gather_atoms("v", 1, 3)).reshape(n, 3)
    np.savez(sys.argv[3], x=xs, v=vs)


if __name__ == "__main__":
    main()
