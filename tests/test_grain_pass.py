"""The per-grain passes 8 grains at a time (grain_pass.hpp, AVX-512: the kick
and drift, the per-grain totals, and the neighbour search's candidate test,
neighbor_search.hpp) and 4 at a time (AVX2: the kick and drift and the
per-grain totals) are bit for bit the scalar ones: the same operations in the same order, compiled without fused
multiply-adds. Covered: frozen grains, floor contacts (restitution and LAMMPS damping), global viscous
damping, the wind's drag and its feedback histogram, grains in flight (hop tracking), the periodic wrap (image counts),
the specular top wall, list builds from both skin checks, a count of grains
that is not a multiple of 8 or 4, and the pair rows of several partitions."""

import numpy as np
import pytest

from conftest import D_M, params, system
from saltation import _core

WIDTH = {"avx512": 8, "avx2": 4}


def run(isa: str, vector: bool, viscous: float, lz_dm: float, speed: float, ustar: float, gamma: float):
    """A falling, bouncing heap of 203 grains on the floor, 15 of them
    frozen; under the wind (feedback on) when ustar > 0 (m/s); with the
    LAMMPS convention's gamma_n = gamma, gamma_t = gamma / 2 (1/s) when
    gamma > 0, else restitution damping."""
    chosen = _core.pair_kernel()
    _core.set_pair_kernel(isa)
    _core.set_vector_grain_pass(vector)
    try:
        rng = np.random.default_rng(11)
        L = 8 * D_M
        p = params(L, L, lz_dm * D_M, e=0.9, mu=0.3, gravity=9.81, dt=1e-6, floor=True)
        p.viscous_damping = viscous
        if gamma > 0:
            p.contact.use_restitution = False
            p.contact.gamma_n, p.contact.gamma_t = gamma, gamma / 2
        if ustar > 0:
            p.wind.enabled, p.wind.feedback, p.wind.ustar = True, True, ustar
            p.wind.z0, p.wind.dz = D_M / 30, D_M / 2
        n = 203
        pos = np.column_stack([rng.uniform(0, L, n), rng.uniform(0, L, n),
                               rng.uniform(0.5 * D_M, 6 * D_M, n)])
        frozen = np.zeros(n, np.uint8)
        frozen[rng.choice(n, 15, replace=False)] = 1
        s = system(p, pos, rng.uniform(0.8, 1.2, n) * D_M, vel=rng.normal(0, speed, (n, 3)),
                   omega=rng.normal(0, 50, (n, 3)), frozen=frozen)
        s.update_bed_height()
        assert _core.grain_pass_width() == (WIDTH[isa] if vector else 1)
        s.advance(400)
        state = {k: np.asarray(v) for k, v in s.get_state().items()}
        return (state, s.take_measurements(), s.contacts, (s.last_ground_x, s.last_drag_x),
                s.neighbor_builds, s.wind_nodes_tau_p)
    finally:
        _core.set_vector_grain_pass(True)
        _core.set_pair_kernel(chosen)


@pytest.mark.parametrize("isa", ["avx512", "avx2"])
@pytest.mark.parametrize("viscous, lz_dm, speed, ustar, gamma",
                         [(0.0, 20, 0.3, 0.0, 0.0), (50.0, 20, 0.3, 0.0, 0.0), (0.0, 7, 2.0, 0.0, 0.0),
                          (0.0, 40, 0.3, 0.5, 0.0), (0.0, 20, 0.3, 0.0, 8e3)])
def test_vector_grain_pass_is_bit_for_bit_the_scalar_one(isa, viscous, lz_dm, speed, ustar, gamma):
    if isa not in _core.pair_kernels():
        pytest.skip(f"this CPU does not run {isa}")
    ref, got = (run(isa, vector, viscous, lz_dm, speed, ustar, gamma) for vector in (False, True))
    for k in ref[0]:
        np.testing.assert_array_equal(ref[0][k], got[0][k], err_msg=k)
    for k in ref[1]:  # the hops come sorted, whatever order the threads recorded them in
        np.testing.assert_array_equal(ref[1][k], got[1][k], err_msg=k)
    np.testing.assert_array_equal(ref[2], got[2])
    assert ref[3] == got[3] and ref[4] == got[4]
    np.testing.assert_array_equal(ref[5], got[5])
    assert (ref[3][1] != 0) == (ustar > 0) and (ustar == 0 or np.abs(ref[5]).max() > 0)
    assert ref[4] > 1 and (ref[0]["image_x"] != 0).any()
    assert (ref[2] == 0).any() and (ref[2] > 0).any()  # grains in flight and in contact
    assert np.asarray(ref[1]["hops"]).size > 0
