"""Binary collisions against the analytic linear spring-dashpot (DESIGN §2.2).

For F = -kn x - c x' (unclipped, as in LAMMPS gran/hooke), a contact lasts
t_c = pi / sqrt(kn/m_eff - (c/2m_eff)^2) and ends with normal restitution
exactly e = exp(-zeta pi / sqrt(1 - zeta^2)), so any deviation measured here
is the integrator's. The default dt is t_c of the lightest pair of the
default grains (160 um) divided by DEFAULT_DT_FRACTION = 30; tolerances are the issue's: 1 % on e, 2 % on t_c.
The error is first order in dt (the dashpot force jumps at contact onset and
end, and the step's phase relative to those instants is arbitrary); at
t_c/30 it stays within 1 % for e >= 0.8 only (docs/timestep.md has the
table: e = 0.5-0.7 needs t_c/60 for 1 %).
"""

import math

import numpy as np
import pytest

from conftest import D_M, mass_of, params, system
from saltation.engine import DEFAULT_DT_FRACTION, contact_time, lightest_pair_contact_time, zeta_from_restitution
from saltation.scenario import Scenario

DT = lightest_pair_contact_time(Scenario()) / DEFAULT_DT_FRACTION


def analytic_tc(meff, e, kn=157.0):
    gamma_n = 2 * zeta_from_restitution(e) * math.sqrt(kn / meff)
    return contact_time(kn, meff, gamma_n)


def run_collision(s, overlap_fn, normal_fn, max_steps=200000):
    """Step until the contact ends; return (restitution, duration).

    Contact start/end times are interpolated linearly where the overlap
    crosses zero; normal_fn gives the relative normal velocity along the
    current line of centres, taken just before and just after contact."""
    prev = overlap_fn(s)
    vn_before = normal_fn(s)
    t_start = t_end = None
    for _ in range(max_steps):
        t_prev = s.time
        if t_start is None:
            vn_before = normal_fn(s)  # the last free-flight value
        s.advance(1)
        ov = overlap_fn(s)
        if t_start is None and prev <= 0 < ov:
            t_start = t_prev + (s.time - t_prev) * (-prev) / (ov - prev)
        elif t_start is not None and prev > 0 >= ov:
            t_end = t_prev + (s.time - t_prev) * prev / (prev - ov)
            break
        prev = ov
    assert t_start is not None and t_end is not None, "no complete contact"
    s.advance(5)
    return -normal_fn(s) / vn_before, t_end - t_start


@pytest.mark.parametrize("e", [0.8, 0.9])
@pytest.mark.parametrize("impact", [0.0, 0.5])  # impact parameter / (ri + rj): head-on, oblique
def test_grain_grain_unequal(e, impact):
    d1, d2 = 160e-6, 240e-6
    rsum = 0.5 * (d1 + d2)
    p = params(e=e, dt=DT)
    c = np.array([10 * D_M, 10 * D_M, 10 * D_M])
    off = np.array([0.0, impact * rsum, 0.0])
    pos = [c - [0.6 * rsum, 0, 0], c + [0.6 * rsum, 0, 0] + off]
    s = system(p, pos, [d1, d2], vel=[[0.5, 0, 0], [-0.5, 0, 0]])

    def sep(s):
        x = s.positions
        return x[0] - x[1]

    def overlap(s):
        return rsum - np.linalg.norm(sep(s))

    def vn(s):
        v = s.velocities
        n = sep(s) / np.linalg.norm(sep(s))
        return float(np.dot(v[0] - v[1], n))

    e_meas, tc_meas = run_collision(s, overlap, vn)
    meff = mass_of(d1) * mass_of(d2) / (mass_of(d1) + mass_of(d2))
    assert e_meas == pytest.approx(e, rel=0.01)
    assert tc_meas == pytest.approx(analytic_tc(meff, e), rel=0.02)


@pytest.mark.parametrize("e", [0.8, 0.9])
@pytest.mark.parametrize("target", ["floor", "frozen"])
def test_grain_wall_and_frozen(e, target):
    """Against the floor or a frozen grain, m_eff = m_i (SI §S1.2)."""
    d = 160e-6
    p = params(e=e, dt=DT, floor=(target == "floor"))
    if target == "floor":
        s = system(p, [[10 * D_M, 10 * D_M, 0.6 * d]], [d], vel=[[0, 0, -0.5]])
        overlap = lambda s: 0.5 * d - s.positions[0, 2]
        vn = lambda s: float(s.velocities[0, 2])
    else:
        s = system(p, [[10 * D_M, 10 * D_M, 10 * D_M], [10 * D_M, 10 * D_M, 10 * D_M - 1.2 * d]],
                   [d, d], vel=[[0, 0, -0.5], [0, 0, 0]], frozen=np.array([0, 1], np.uint8))
        overlap = lambda s: d - (s.positions[0, 2] - s.positions[1, 2])
        vn = lambda s: float(s.velocities[0, 2])
    e_meas, tc_meas = run_collision(s, overlap, vn)
    assert e_meas == pytest.approx(e, rel=0.01)
    assert tc_meas == pytest.approx(analytic_tc(mass_of(d), e), rel=0.02)
    if target == "frozen":
        assert np.all(s.velocities[1] == 0) and s.positions[1, 2] == 10 * D_M - 1.2 * d


def test_dt_above_tenth_of_contact_time_is_refused():
    from saltation.engine import TimeStepError, choose_dt
    from saltation.scenario import Run
    scn = Scenario(run=Run(dt=lightest_pair_contact_time(Scenario()) / 9))
    with pytest.raises(TimeStepError, match="run.dt"):
        choose_dt(scn)
