"""The pair kernel's instruction-set variants (pair_kernel.hpp) give the same
contact forces, to rounding, on a dense random packing: many overlaps per
grain, sliding and sticking contacts, spin, and a tail of entries that does
not fill a vector. The packing starts with 95 % of its listed pairs
overlapping (one-pass kernel) and expands to under 60 % (two-pass kernel),
so both paths of every variant are compared. The two forms of the AVX-512
and of the AVX2 kernel, with gather instructions and with scalar loads,
read the same values and so give the same trajectory to the bit."""

import numpy as np
import pytest

from conftest import D_M, params, system
from saltation import _core


def dense_packing(seed, mu, spin):
    """150 grains placed at random in a 6 d cube (about 2 overlaps per
    grain), with random velocities (0.1 m/s) and spins (`spin` rad/s):
    the parameters, positions, diameters, velocities and spins."""
    rng = np.random.default_rng(seed)
    L = 6 * D_M
    n = 150
    pos = rng.uniform(0.5 * D_M, L - 0.5 * D_M, (n, 3))
    diam = rng.uniform(0.8, 1.2, n) * D_M
    return (params(L, L, L, e=0.9, mu=mu, dt=1e-6, floor=True), pos, diam, rng.normal(0, 0.1, (n, 3)),
            rng.normal(0, spin, (n, 3)))


def packing_run(variant):
    """Forces, torques-proxy (angular velocities) and contacts of 150 grains
    in a 6 d cube, after set-up and after 30 steps."""
    _core.set_pair_kernel(variant)
    try:
        p, pos, diam, vel, omega = dense_packing(3, mu=0.3, spin=100)
        s = system(p, pos, diam, vel=vel, omega=omega)
        f0 = s.forces
        overlapping = [s.overlapping_pairs / len(s.get_state()["nl_index"])]
        s.advance(30)
        overlapping.append(s.overlapping_pairs / len(s.get_state()["nl_index"]))
        return f0, s.forces, s.angular_velocities, s.contacts, overlapping
    finally:
        _core.set_pair_kernel("")  # back to the start-up choice


def test_variants_agree_with_the_scalar_kernel():
    ref = packing_run("scalar")
    assert ref[3].mean() > 1.5  # still ~2 overlaps per grain after 30 steps
    assert ref[4][0] > 0.6 > ref[4][1]  # both kernel paths (system.cpp, two_pass)
    for variant in _core.pair_kernels():
        got = packing_run(variant)
        # Observed differences: 4e-15 of the largest force, 1e-14 after 30
        # steps (FMA contraction, the AVX-512 rsqrt and the AVX2 kernel's
        # 1/r and history rotation from square roots and one division round
        # differently; AVX2 measured 4e-16 and 5e-15).
        for a, b in zip(ref[:3], got[:3]):
            assert np.abs(a - b).max() <= 1e-12 * np.abs(a).max()
        np.testing.assert_array_equal(ref[3], got[3])


@pytest.mark.parametrize("isa", ["avx512", "avx2"])
def test_gather_and_load_forms_give_the_same_trajectory_to_the_bit(isa):
    if isa not in _core.pair_kernels():
        pytest.skip(f"this CPU does not run {isa}")
    gathers, loads = packing_run(isa), packing_run(isa + "_loads")
    for a, b in zip(gathers[:4], loads[:4]):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("variant", _core.pair_kernels())
def test_a_pair_gives_the_same_forces_to_the_bit_with_its_grains_swapped(variant):
    """Newton's third law under relabelling: a pair stored as (i, j) or as
    (j, i) has the same law evaluated with d, v_ij and the history negated,
    which every operation of it carries exactly, so the forces on both
    grains, and their spins, are the same to the bit over a few steps of
    sliding and sticking. R_i w_i + R_j w_j is the one sum whose terms
    change places; a multiply-add fused into it rounds the two orders
    differently (AVX2: 7.0e-14 of the largest force after these 5 steps)."""
    _core.set_pair_kernel(variant)
    try:
        rng = np.random.default_rng(1)
        L = 10 * D_M
        p = params(L, L, L, e=0.9, mu=0.02, dt=1e-6, floor=False)
        for trial in range(50):
            u = rng.normal(size=3)
            u /= np.linalg.norm(u)
            diam = rng.uniform(0.9, 1.1, 2) * D_M
            pos = 5 * D_M + np.outer([1, -1], 0.25 * 0.995 * diam.sum() * u)
            vel = rng.normal(0, 0.01, (2, 3)) + np.outer([-0.05, 0.05], u)  # approaching
            omega = rng.normal(0, 2000, (2, 3))
            a = system(p, pos, diam, vel=vel, omega=omega)
            b = system(p, pos[::-1], diam[::-1], vel=vel[::-1], omega=omega[::-1])
            a.advance(5)
            b.advance(5)
            assert a.overlapping_pairs == 1, trial
            np.testing.assert_array_equal(a.forces, b.forces[::-1])
            np.testing.assert_array_equal(a.angular_velocities, b.angular_velocities[::-1])
    finally:
        _core.set_pair_kernel("")


@pytest.mark.parametrize("variant", _core.pair_kernels())
def test_what_a_vector_did_at_the_last_step_changes_no_force(variant):
    """A vector kernel may take the Coulomb cap's branch on whether the
    vector slid at the last step (PairKernelArgs::slid) rather than on the
    law's late result, and a System loaded from a state starts expecting
    no vector to slide. So a System that goes on from the state of a
    packing full of sliding contacts, and one loaded afresh from that
    state, differ in every expectation that is right for the first and
    wrong for the second; they must still go on to the bit alike."""
    _core.set_pair_kernel(variant)
    try:
        p, pos, diam, vel, omega = dense_packing(5, mu=0.05, spin=2000)
        a = system(p, pos, diam, vel=vel, omega=omega)
        a.advance(3)
        st = a.get_state()
        # the one-pass kernel, the one that expects (system.cpp: two_pass)
        assert a.overlapping_pairs > 0.6 * len(st["nl_index"])
        b = system(p, pos, diam)
        b.set_state(**st)
        a.advance(5)
        b.advance(5)
        np.testing.assert_array_equal(a.forces, b.forces)
        np.testing.assert_array_equal(a.positions, b.positions)
        np.testing.assert_array_equal(a.angular_velocities, b.angular_velocities)
    finally:
        _core.set_pair_kernel("")


def test_start_up_choice_is_a_form_of_the_widest_kernel():
    widest = _core.pair_kernels()[0]
    _core.set_pair_kernel("")
    assert _core.pair_kernel() in (widest, widest + "_loads")
    assert _core.vector_grain_pass() == widest.startswith("avx512")
    assert _core.grain_pass_width() == {"avx512": 8, "avx2": 4}.get(widest, 1)
    for isa in ("avx512", "avx2"):
        if isa in _core.pair_kernels():
            gather_ns, loads_ns = _core.kernel_form_times(isa)
            assert gather_ns > 0 and loads_ns > 0
    with pytest.raises(ValueError, match="isa must be avx512 or avx2"):
        _core.kernel_form_times("scalar")


def test_unknown_variant_is_refused_with_the_choices():
    start = _core.pair_kernel()
    with pytest.raises(ValueError, match="cannot run here; this CPU runs: .*scalar"):
        _core.set_pair_kernel("neon")
    assert _core.pair_kernel() == start
