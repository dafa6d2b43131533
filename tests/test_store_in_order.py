"""System.store_in_order: the core keeps its grains in another order, for
locality (bed.storage_order), and the dynamics go on as before."""

import numpy as np
import pytest

from saltation import bed as bed_module
from saltation import simulation
from saltation.bed import prepare_bed
from saltation.engine import system_params
from saltation.scenario import Bed, Box, Ground, Scenario, scenario_from_dict

GETTERS = ("positions", "velocities", "angular_velocities", "forces", "contacts", "radii", "masses",
           "frozen")


@pytest.fixture(scope="module")
def rough_bed():
    """A rough-ground bed at rest: frozen grains, and mobile contacts whose
    tangential springs hold the pile up (about 2 s to pour)."""
    scn = Scenario(box=Box(lx_dm=10, ly_dm=8, lz_dm=60), ground=Ground(kind="rough"), bed=Bed(delta0_dm=2))
    bed = prepare_bed(scn)
    return bed, system_params(scn)


def sheared(bed, params):
    """The bed, its mobile grains pushed downwind at 2 mm/s and run 2 000 steps:
    341 of its 455 contacts hold, their springs sheared."""
    s = bed.system(params)
    v = s.velocities
    v[:, 0] += 0.002 * (s.frozen == 0)
    s.set_velocities(v)
    s.advance(2000)
    return s


def test_reordered_system_goes_on_as_before(rough_bed):
    """A random order: the getters still list the grains in their own order,
    bit for bit, and the contacts keep their tangential springs. Over the
    next 1 000 steps the two runs differ by rounding alone, as the pair
    sums come in another order. Measured, relative to the largest force,
    with the AVX2 kernel: 4e-16 after one step, 1.5e-8 after 1 000, and the
    positions then 1.2e-17 m apart (the scalar kernel: 7e-15, positions
    the same to the bit). It jumps to 1e-11 at the third step, at a
    contact with a frozen grain that has just formed: its overlap, 1.4e-9
    m, is the difference of two lengths of 2e-4 m, so a last bit of either
    moves its force by 1e-10. A history carried with the wrong sign changes
    the forces by 0.49 of the largest at the next step; one left behind, by 1.6."""
    bed, params = rough_bed
    a, b = sheared(bed, params), sheared(bed, params)
    assert a.overlapping_pairs > a.n  # a packed bed: many contacts
    assert np.any(a.get_state()["nl_history"] != 0)  # with tangential springs
    b.store_in_order(np.random.default_rng(9).permutation(b.n).astype(np.int32))
    assert not np.array_equal(a.get_state()["pos"], b.get_state()["pos"])  # stored otherwise
    for name in GETTERS:
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert b.potential_energy() == pytest.approx(a.potential_energy(), rel=1e-14)
    for steps, tolerance in ((1, 1e-14), (999, 1e-7)):
        a.advance(steps)
        b.advance(steps)
        scale = np.abs(a.forces).max()
        assert np.abs(a.forces - b.forces).max() < tolerance * scale, steps
        assert np.abs(a.positions - b.positions).max() < 1e-15, steps  # m: 5e-12 d_m


def test_saved_state_keeps_the_order(rough_bed):
    """get_state lists the slots and grain_id the grain in each; set_state
    with it continues the same run bit for bit."""
    bed, params = rough_bed
    a = sheared(bed, params)
    a.store_in_order(np.random.default_rng(3).permutation(a.n).astype(np.int32))
    st = a.get_state()
    b = bed.system(params)
    b.set_state(**st)
    for s in (a, b):
        s.advance(500)
    for name in GETTERS:
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


def test_order_must_be_a_permutation(rough_bed):
    bed, params = rough_bed
    s = bed.system(params)
    ids = np.arange(s.n, dtype=np.int32)
    ids[1] = 0
    with pytest.raises(ValueError, match="each grain index 0..N-1 once"):
        s.store_in_order(ids)
    with pytest.raises(ValueError, match="each grain index"):
        s.store_in_order(ids[:-1])
    assert np.array_equal(s.positions, bed.system(params).positions)  # left as it was


def test_run_restores_the_storage_order(monkeypatch, tmp_path):
    """simulation.run stores a long bed's grains in column order again every
    RESORT_STEPS steps (here every output interval): afterwards slot s holds
    the grain column_order puts there."""
    restored = []

    def restore(s, scn, depth):
        done = bed_module.restore_storage_order(s, scn, depth)
        lx, ly, _ = scn.lengths()
        order = bed_module.column_order(s.positions, lx, ly, scn.grains.d_largest)
        restored.append(done and np.array_equal(s.get_state()["grain_id"], order))
        return done

    monkeypatch.setattr(simulation, "restore_storage_order", restore)
    monkeypatch.setattr(simulation, "RESORT_STEPS", 1)
    scn = scenario_from_dict({
        "box": {"lx_dm": 20.0, "ly_dm": 5.0, "lz_dm": 60.0}, "bed": {"delta0_dm": 2.0},
        "wind": {"ustar": 0.4, "inject": 4}, "run": {"duration": 0.002, "output_interval": 0.0005},
        "output": {"directory": str(tmp_path), "bed_directory": str(tmp_path / "beds")},
    })
    simulation.run(scn, progress=False)
    assert restored == [True] * 4


def test_grains_added_after_a_reorder_come_last(rough_bed):
    """add_grains appends: the new grains get the next indices, whatever
    order the earlier ones are stored in, and the run goes on."""
    bed, params = rough_bed
    s = bed.system(params)
    before = s.positions
    s.store_in_order(np.random.default_rng(5).permutation(s.n).astype(np.int32))
    lx, ly = params.lx, params.ly
    new = np.array([[0.3 * lx, 0.5 * ly, 0.9 * params.lz], [0.7 * lx, 0.5 * ly, 0.9 * params.lz]])
    s.add_grains(new, np.zeros((2, 3)), np.full(2, bed.radii.max()), bed.density)
    assert np.array_equal(s.positions[: len(before)], before)
    assert np.array_equal(s.positions[len(before):], new)
    s.advance(200)
    assert np.all(s.positions[len(before):, 2] < new[:, 2])  # falling
