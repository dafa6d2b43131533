"""Wind: Cheng drag (Eq. 1), log profile (Eq. 2) and its feedback integral (Eqs 3-4)."""

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from conftest import D_M, mass_of, params, system
from saltation import _core

RHO_F, MU_F, KAPPA = 1.225, 1.8702e-5, 0.4


def wind_params(ustar=0.4, feedback=True, lz=200 * D_M):
    p = params(10 * D_M, 10 * D_M, lz, gravity=9.81, dt=4e-7)
    p.wind.enabled = True
    p.wind.ustar = ustar
    p.wind.feedback = feedback
    p.wind.z0 = D_M / 30
    p.wind.dz = D_M / 2
    return p


def test_terminal_velocity_matches_cheng():
    """A grain falling in still air: m g = (pi d^2/8) rho_f C_d v^2, C_d from
    Cheng (1997), solved here independently with brentq."""
    d = D_M
    m = mass_of(d)

    def balance(v):
        re = RHO_F * v * d / MU_F
        cd = ((32 / re) ** (2 / 3) + 1) ** 1.5
        return math.pi * d**2 / 8 * RHO_F * cd * v * v - m * 9.81

    v_t = brentq(balance, 1e-3, 10.0)
    p = wind_params(ustar=0.0, lz=20000 * D_M)
    p.floor = False
    p.dt = 2e-5  # no contacts: the step only has to resolve the drag relaxation (~0.1 s)
    s = system(p, [[5 * D_M, 5 * D_M, 19000 * D_M]], [d])
    s.advance(int(1.5 / p.dt))  # > 10 relaxation times
    assert -s.velocities[0, 2] == pytest.approx(v_t, rel=0.01)


def test_drag_force_is_eq1_in_the_log_law():
    """The drag on grains of several sizes, at relative speeds from 1e-6 to
    10 m/s above and below h0, in the fixed profile of Eq. 2: equal to
    -(pi d^2/8) rho_f C_d |v_r| v_r with Cheng's C_d to 1e-12 (the core takes
    |v_r|^(2/3) from its own multiply-only cube root, good to 9 ulp). The
    forces are those of one step of 1e-15 s, evaluated at the half-step
    velocity, which is recovered from the end-of-step velocity."""
    rng = np.random.default_rng(7)
    n = 25  # on a 5 x 5 grid 2 d_m apart: no contacts
    p = wind_params(feedback=False)
    p.dt = 1e-15
    p.floor = False
    p.gravity = 0.0
    ix, iy = np.divmod(np.arange(n), 5)
    pos = np.column_stack([(ix + 0.5) * 2 * D_M, (iy + 0.5) * 2 * D_M,
                           rng.uniform(1, 60, n) * D_M])
    diam = rng.uniform(0.6, 1.4, n) * D_M
    speed = 10.0 ** rng.uniform(-6, 1, n)
    direction = rng.normal(size=(n, 3))
    vel = direction / np.linalg.norm(direction, axis=1)[:, None] * speed[:, None]
    s = system(p, pos, diam, vel=vel)
    s.h0 = 20 * D_M  # about a third of the grains below it, in still air
    s.advance(1)
    above = pos[:, 2] > s.h0
    assert 0 < above.sum() < n
    zr = np.maximum(pos[:, 2] - s.h0, 0.0)
    u = np.where(above, p.wind.ustar / KAPPA * np.log((zr + p.wind.z0) / p.wind.z0), 0.0)
    v_half = s.velocities - 0.5 * p.dt * s.forces / mass_of(diam)[:, None]
    vr = v_half - np.column_stack([u, np.zeros(n), np.zeros(n)])
    vmag = np.linalg.norm(vr, axis=1)
    re = RHO_F * vmag * diam / MU_F
    cd = ((32 / re) ** (2 / 3) + 1) ** 1.5
    expected = -(np.pi * diam**2 / 8 * RHO_F * cd * vmag)[:, None] * vr
    rel = np.linalg.norm(s.forces - expected, axis=1) / np.linalg.norm(expected, axis=1)
    assert rel.max() < 1e-12


def test_profile_without_grains_is_the_log_law():
    p = wind_params()
    s = system(p, [[5 * D_M, 5 * D_M, 0.5 * D_M]], [D_M])
    s.h0 = 0.0
    z = np.linspace(0.01 * D_M, 150 * D_M, 500)
    s.set_tau_p(np.zeros_like(s.wind_nodes_tau_p))
    u = s.wind_velocity(z)
    ref = 0.4 / KAPPA * np.log((z + D_M / 30) / (D_M / 30))
    np.testing.assert_allclose(u, ref, rtol=1e-12)
    assert np.all(s.wind_velocity(np.array([-D_M, 0.0])) == 0.0)


def test_prescribed_tau_p_integrates_exactly():
    """tau_p(z) = tau f with f constant: u_tau = u* sqrt(1 - f), so u = sqrt(1-f) x log law."""
    p = wind_params()
    s = system(p, [[5 * D_M, 5 * D_M, 0.5 * D_M]], [D_M])
    s.h0 = 0.0
    tau = RHO_F * 0.4**2
    s.set_tau_p(np.full_like(s.wind_nodes_tau_p, 0.36 * tau))
    z = np.linspace(0.01 * D_M, 150 * D_M, 200)
    ref = 0.8 * 0.4 / KAPPA * np.log((z + D_M / 30) / (D_M / 30))
    np.testing.assert_allclose(s.wind_velocity(z), ref, rtol=1e-12)
    # tau_p above rho_f u*^2 stops the wind (u_tau = 0)
    s.set_tau_p(np.full_like(s.wind_nodes_tau_p, 2 * tau))
    assert np.all(s.wind_velocity(z) == 0.0)


def blown_grains(threads):
    """20 grains falling through the wind onto the floor, feedback every step."""
    _core.set_num_threads(threads)
    rng = np.random.default_rng(3)
    pos = np.column_stack([rng.uniform(0, 10 * D_M, 20), rng.uniform(0, 10 * D_M, 20),
                           rng.uniform(2 * D_M, 12 * D_M, 20)])
    return system(wind_params(), pos, np.full(20, D_M))


def test_profile_above_the_grains_continues_the_integral():
    """The core stores u only up to a few cells above the grains and
    continues the integral above on demand (Wind::node_u): the speed read
    there at a node equals the stored node of the completed profile to the
    bit, and the whole profile is Eqs 3-4 integrated over tau_p."""
    s = blown_grains(1)
    s.advance(3000)
    tau_p = s.wind_nodes_tau_p
    assert np.any(tau_p > 0) and np.all(tau_p[40:] == 0)  # the grains' drag, low down
    p = s.params.wind
    nodes = s.h0 + np.arange(len(tau_p)) * p.dz
    u_read = s.wind_velocity(nodes[:-1])  # before anything completes the stored profile
    u = s.wind_nodes_u
    assert np.array_equal(u_read, u[:-1])
    tau = p.rho_f * p.ustar**2
    tp = 0.5 * (tau_p[:-1] + tau_p[1:])
    log_ratio = np.log((nodes[1:] - s.h0 + p.z0) / (nodes[:-1] - s.h0 + p.z0))
    ref = np.concatenate([[0.0], np.cumsum(p.ustar * np.sqrt(np.maximum(0, 1 - tp / tau)) / p.kappa
                                           * log_ratio)])
    np.testing.assert_allclose(u, ref, rtol=1e-12)


def test_tau_p_where_no_grain_is_returns_to_zero():
    """Where no grain is, tau_p relaxes towards zero (Eq. 4); below 2^-56
    rho_f u*^2 it is zero, so that the stress a grain that flew high leaves
    behind does not linger for millions of steps, decaying through subnormal
    numbers (in the quick start that made steps 2-3 times slower). Such a
    stress does not change u at all (Eq. 3: 1 - tp/tau rounds to 1)."""
    s = blown_grains(1)
    tau = RHO_F * 0.4**2
    tiny = np.full_like(s.wind_nodes_tau_p, 1e-20 * tau)  # 2^-56 = 1.4e-17
    s.set_tau_p(tiny)
    u_tiny = s.wind_nodes_u
    s.set_tau_p(np.zeros_like(tiny))
    assert np.array_equal(u_tiny, s.wind_nodes_u)
    s.set_tau_p(tiny)
    s.advance(1)
    above = int(np.ceil((s.positions[:, 2].max() + D_M - s.h0) / s.params.wind.dz))
    assert np.all(s.wind_nodes_tau_p[above:] == 0.0)
    assert np.any(s.wind_nodes_tau_p[:above] != 0.0)  # the grains' own drag stays


def test_feedback_does_not_depend_on_the_thread_count():
    """The grains' drag is binned into the profile's histogram in grain
    order whatever the thread count, so a run under the wind's feedback is
    the same on 1 and 2 threads, tau_p to the bit; so are its measurements
    (the drag and ground-force sums by blocks of grains, the hops sorted).
    (With one histogram per thread summed at the end, tau_p differed in its
    last bits after 3 000 steps of these 200 grains, which the two threads'
    grains share cells of; the drag sum differed with thread sums.)"""
    runs = []
    for threads in (1, 2):
        _core.set_num_threads(threads)
        rng = np.random.default_rng(3)
        pos = np.column_stack([rng.uniform(0, 10 * D_M, 200), rng.uniform(0, 10 * D_M, 200),
                               rng.uniform(2 * D_M, 30 * D_M, 200)])
        s = system(wind_params(), pos, np.full(200, D_M))
        s.take_measurements()
        s.advance(3000)
        runs.append((s.wind_nodes_tau_p, s.positions, s.take_measurements()))
    assert np.abs(runs[0][0]).max() > 0
    assert np.array_equal(runs[0][0], runs[1][0])
    assert np.array_equal(runs[0][1], runs[1][1])
    m1, m2 = runs[0][2], runs[1][2]
    assert m1["drag_x"] != 0 and m1.keys() == m2.keys()
    for k in m1:
        assert np.array_equal(m1[k], m2[k]), k


def test_drag_histograms_follow_the_thread_count():
    """A run that goes on with another thread count goes on as the same
    state loaded afresh. (When each thread binned into a histogram of its
    own, a run that went from 2 threads to 1 kept adding the histogram of
    the thread that stopped, and one from 1 to 2 wrote past the end.)"""
    s = blown_grains(2)
    s.advance(500)
    st, tau_p = s.get_state(), s.wind_nodes_tau_p
    for threads in (1, 2):
        _core.set_num_threads(threads)
        s.advance(500)
        fresh = blown_grains(threads)
        fresh.set_state(**st)
        fresh.set_tau_p(tau_p)
        fresh.advance(500)
        assert np.array_equal(s.positions, fresh.positions)
        assert np.array_equal(s.wind_nodes_tau_p, fresh.wind_nodes_tau_p)
        st, tau_p = s.get_state(), s.wind_nodes_tau_p
