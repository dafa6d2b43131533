"""Analysis of series: steady-state onset, block averages, hops, decay length."""

import numpy as np
import pytest

from saltation.measure import block_average, decay_length, hop_statistics, steady_onset


def test_steady_onset_finds_the_end_of_a_ramp():
    t = np.arange(1, 401) * 0.01  # 4 s
    rng = np.random.default_rng(0)
    q = np.where(t < 1.5, t / 1.5, 1.0) + 0.05 * rng.normal(size=t.size)
    onset = steady_onset(t, q)
    # the 0.2 s running mean reaches within 10 % of 1 at t ~ 1.35 + 0.2 s window
    assert 1.2 <= onset <= 1.6


def test_block_average_error_is_honest_for_white_noise():
    rng = np.random.default_rng(1)
    inside = 0
    for _ in range(200):
        m, e = block_average(rng.normal(3.0, 1.0, 1000))
        inside += abs(m - 3.0) < 2 * e
    assert e == pytest.approx(1 / np.sqrt(1000), rel=0.5)
    assert inside / 200 >= 0.9  # ~95 % expected for +-2 sigma (t with 9 dof: ~92 %)


def test_hop_length_formula():
    """SI Eqs 12 and 15 on synthetic hops."""
    hops = np.array([[0.0, 0.2, 0.3, 0.6, -0.3, 0.01, 2e-4], [0.1, 0.4, 0.5, 1.0, -0.5, 0.03, 2e-4]])
    h = hop_statistics(hops)
    assert h["u0"] == pytest.approx(0.5 * (0.8 + 0.3))
    assert h["l_hop"] == pytest.approx((0.8 - 0.3) * 0.4 / 9.81)
    assert h["l_hop_measured"] == pytest.approx(0.02)


def test_decay_length_of_an_exponential():
    z = np.linspace(0, 0.02, 100)
    assert decay_length(z, 0.1 * np.exp(-z / 3e-3), z_min=1e-3) == pytest.approx(3e-3, rel=1e-9)
