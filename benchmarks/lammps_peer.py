"""The LAMMPS side of the W1 benchmark (run with LAMMPS's own Python).

    mpiexec -n RANKS python benchmarks/lammps_peer.py BED.data PARAMS.json STEPS

BED.data (LAMMPS data file, atom_style sphere) and PARAMS.json (box is in
the data file; dt, kn, kt, mu, gamma_n, gamma_t, skin) are written by
bench_dem.py. Same work as saltation's damping = "lammps" mode:
pair gran/hooke/history (gamma in 1/s times m_eff), fix wall/gran for the
floor, nve/sphere, gravity; the box split along x between ranks.
Prints one line on rank 0: 'seconds <wall s> <steps> <atoms>'.
"""

import json
import sys
import time

from lammps import lammps


def main():
    data, params, steps = sys.argv[1], json.load(open(sys.argv[2])), int(sys.argv[3])
    lmp = lammps(cmdargs=["-log", "none", "-screen", "none"])
    for c in ("units si", "atom_style sphere", "atom_modify map array", "boundary p p f",
              "processors * 1 1", "comm_modify vel yes", f"read_data {data}"):
        lmp.command(c)
    p = params
    gran = f"{p['kn']} {p['kt']} {p['gamma_n']} {p['gamma_t']} {p['mu']} 1"
    lmp.command(f"pair_style gran/hooke/history {gran}")
    lmp.command("pair_coeff * *")
    lmp.command(f"neighbor {p['skin']} bin")
    lmp.command("neigh_modify delay 0 every 1 check yes")
    lmp.command("fix integ all nve/sphere")
    lmp.command("fix grav all gravity 9.81 vector 0 0 -1")
    lmp.command(f"fix floor all wall/gran hooke/history {gran} zplane 0.0 NULL")
    lmp.command(f"timestep {p['dt']}")
    lmp.command("run 200")
    t = time.perf_counter()
    lmp.command(f"run {steps}")
    wall = time.perf_counter() - t
    if lmp.extract_setting("world_rank") == 0:
        print(f"seconds {wall} {steps} {lmp.get_natoms()}", flush=True)
    lmp.close()


if __name__ == "__main__":
    main()
