"""Cross-validation against LAMMPS (issue 5): from the same state, a settled
layer on frozen grains hit by three grains, both codes agree over the first
thousands of steps. Runs when LAMMPS is installed (`pip install ".[lammps]"`).

saltation runs in damping = "lammps" mode (gamma_n, gamma_t in 1/s times
m_eff); LAMMPS runs pair gran/hooke/history with `fix freeze` on the frozen
grains (m_eff = m_i against them, SI §S1.2). The one modelling difference is
the tangential history: saltation rotates it into the tangent plane keeping
its magnitude (DESIGN §2.2), LAMMPS projects it; the gap this opens is
second order in the rotation per step and, with chaos, grows with time.
Measured (LAMMPS 22 Jul 2025, PyPI wheel): max |dx| = 0 at 200 steps and
4e-15 d at 1000 steps (before the impacts); after two impactors have hit
and bounced, 1.3e-6 d and 1.5e-6 m/s at 2000 steps. Tolerances: 1e-12 d
before the impacts (rounding), 1e-5 d and 1e-5 m/s after (~8x the measured
gap, far below a grain's displacement of ~1 d in this time).
"""

import importlib.util
import math

import numpy as np
import pytest

from saltation import lammps_peer
from saltation.engine import make_system, system_params, zeta_from_restitution
from saltation.scenario import Box, Contact, Scenario

pytestmark = pytest.mark.skipif(importlib.util.find_spec("lammps") is None,
                                reason="LAMMPS not installed (pip install '.[lammps]')")

D = 200e-6


def initial_state():
    """Frozen hexagonal monolayer, two mobile layers resting on it, three impactors."""
    rng = np.random.default_rng(7)
    nx, ny = 8, 6  # hex rows: box 8 d x 6 (sqrt(3)/2) d
    lx, ly = nx * D, ny * math.sqrt(3) / 2 * D
    fr = [[(i + 0.5 * (j % 2) + 0.25) * D, (j + 0.5) * math.sqrt(3) / 2 * D, 0.5 * D]
          for j in range(ny) for i in range(nx)]
    mob = [[p[0] + 0.5 * D, p[1] + D / (2 * math.sqrt(3)), 0.5 * D + math.sqrt(2 / 3) * D + 1e-3 * D]
           for p in fr]
    imp = [[2 * D, 2 * D, 5 * D], [4.5 * D, 3 * D, 6 * D], [6.5 * D, 1.5 * D, 7 * D]]
    pos = np.array(fr + mob + imp)
    rad = np.r_[np.full(len(fr), 0.5 * D), rng.uniform(0.45, 0.5, len(mob)) * D, [0.5 * D] * 3]
    frozen = np.r_[np.ones(len(fr), np.uint8), np.zeros(len(mob) + 3, np.uint8)]
    vel = np.zeros_like(pos)
    vel[-3:] = [[0.8, 0.1, -0.8], [0.6, -0.1, -0.9], [0.9, 0.0, -0.7]]
    return pos, vel, rad, frozen, (lx, ly, 40 * D)


def run_both(steps, tmp_path):
    pos, vel, rad, frozen, box = initial_state()
    gamma = 2 * zeta_from_restitution(0.9) * math.sqrt(157.0 / (2650 * math.pi / 6 * D**3 / 2))
    scn = Scenario(box=Box(lx_dm=box[0] / D, ly_dm=box[1] / D, lz_dm=40),
                   contact=Contact(damping="lammps", gamma_n=gamma, gamma_t=gamma))
    p = system_params(scn)
    s = make_system(p, pos, rad, 2650.0, frozen)
    s.set_velocities(vel)
    s.advance(steps)
    params = {"dt": p.dt, "kn": 157.0, "kt": 52.0, "mu": 0.3, "gamma_n": gamma, "gamma_t": gamma,
              "skin": p.skin, "floor": False}  # no grain reaches the floor here
    data, pfile = lammps_peer.write_inputs(tmp_path, "state", pos, rad, 2650.0, box, params,
                                           velocities=vel, frozen=frozen)
    lmp = lammps_peer.run(data, pfile, steps, tmp_path / "lammps.npz")
    dx = s.positions - lmp["x"]
    dx[:, :2] -= np.round(dx[:, :2] / np.array(box[:2])) * np.array(box[:2])
    return s, np.abs(dx).max() / D, np.abs(s.velocities - lmp["v"]).max()


def test_agrees_with_lammps_before_and_after_impacts(tmp_path):
    s, dx, dv = run_both(1000, tmp_path)
    assert dx < 1e-12 and dv < 1e-12
    s, dx, dv = run_both(2000, tmp_path)
    assert (s.velocities[-3:, 2] > 0).sum() >= 2  # two impactors hit the layer and bounced
    assert dx < 1e-5 and dv < 1e-5


def test_drag_matches_lammps_fix_addforce(tmp_path):
    """The benchmark's LAMMPS W2 row applies Eq. 1 in the fixed log profile
    as atom-style variables (lammps_peer.drag_commands). On grains above,
    at and below h0 with different sizes and velocities, its force equals
    saltation's drag to 1e-9 (saltation's force is read after one step of
    1e-15 s, which changes the velocities by ~1e-13 relative)."""
    scn = Scenario(box=Box(lx_dm=10, ly_dm=10, lz_dm=100))
    p = system_params(scn, wind=True, dt=1e-15)
    p.wind.feedback = False
    p.gravity = 0.0
    p.floor = False
    pos = np.array([[2, 2, 5], [5, 5, 20], [8, 8, 0.3]]) * D
    rad = np.array([0.5, 0.6, 0.4]) * D
    vel = np.array([[0.3, 0.1, -0.2], [2.0, 0.0, 0.5], [0.0, 0.0, 0.0]])
    s = make_system(p, pos, rad, 2650.0)
    s.update_bed_height()
    s.set_velocities(vel)
    s.advance(1)
    w = p.wind
    drag = {"ustar": w.ustar, "kappa": w.kappa, "z0": w.z0, "h0": s.h0, "rho_f": w.rho_f,
            "mu_f": w.mu_f}
    params = {"dt": p.dt, "kn": 157.0, "kt": 52.0, "mu": 0.3, "gamma_n": 0.0, "gamma_t": 0.0,
              "skin": p.skin, "floor": False, "drag": drag}
    data, pfile = lammps_peer.write_inputs(tmp_path, "drag", pos, rad, 2650.0, scn.lengths(),
                                           params, velocities=vel)
    f = lammps_peer.run(data, pfile, 0, tmp_path / "drag.npz", gravity=0.0)["f"]
    ours = s.forces
    assert np.abs(ours).max() > 0
    assert np.abs(f - ours).max() < 1e-9 * np.abs(ours).max()
