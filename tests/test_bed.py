"""Bed preparation: packing, rest criterion, delta0 definition, bed files (DESIGN §2.3)."""

import numpy as np
import pytest

from saltation.bed import (PHI_REF, SettledBed, bed_key, bed_thickness, packing_fraction, prepare_bed,
                           storage_order)
from saltation.engine import system_params
from saltation.scenario import Bed, Box, Ground, Run, Scenario


@pytest.fixture(scope="module")
def paper_density_bed():
    """N_p = 30 000 in 200 x 8 d_m is 18.75 grains per d_m^2; here 3 000 grains
    in 20 x 8 d_m, the same grains per area."""
    scn = Scenario(box=Box(lx_dm=20, ly_dm=8, lz_dm=100), bed=Bed(n_grains=3000))
    return scn, prepare_bed(scn)


def test_poured_bed_packing_and_rest(paper_density_bed):
    scn, bed = paper_density_bed
    n = len(bed.radii)
    pos = bed.state["pos"].reshape(3, n).T
    lx, ly, _ = scn.lengths()
    d = scn.d_m
    # bulk slab away from the floor and the surface
    phi = packing_fraction(pos, bed.radii, lx * ly, 2 * d, 12 * d)
    assert 0.55 <= phi <= 0.66
    assert phi == pytest.approx(PHI_REF, abs=0.02)  # the reference used by delta
    assert bed.meta["energy_ratio"] < scn.bed.rest_energy


def test_delta0_for_paper_grain_count(paper_density_bed):
    """delta0 for the paper's N_p = 30 000 (by grains per area): 17.0 d_m by our
    volume definition; the geometric surface h0 agrees within 1 d_m. The paper
    quotes ~15 d_m; outside 13-18 d_m the definitions would disagree."""
    scn, bed = paper_density_bed
    delta0 = bed.meta["delta0_dm"]
    h0 = bed.meta["h0_m"] / scn.d_m
    assert 13.0 <= delta0 <= 18.0
    assert abs(h0 - delta0) < 1.0


def test_bed_file_roundtrip_is_bit_for_bit(paper_density_bed, tmp_path):
    scn, bed = paper_density_bed
    path = bed.save(tmp_path / "bed.npz")
    loaded = SettledBed.load(path)
    for k, v in bed.state.items():
        assert np.array_equal(np.asarray(v), np.asarray(loaded.state[k])), k
    assert np.array_equal(bed.radii, loaded.radii) and loaded.meta == bed.meta
    # continuing from the file is identical to continuing from memory
    a = bed.system(system_params(scn))
    b = loaded.system(system_params(scn))
    a.advance(500)
    b.advance(500)
    assert np.array_equal(a.positions, b.positions)
    assert np.array_equal(a.velocities, b.velocities)


def test_rough_ground_is_a_frozen_monolayer():
    scn = Scenario(box=Box(lx_dm=10, ly_dm=8, lz_dm=60), ground=Ground(kind="rough"),
                   bed=Bed(delta0_dm=2))
    bed = prepare_bed(scn)
    n = len(bed.radii)
    z = bed.state["pos"].reshape(3, n)[2]
    frozen = bed.frozen == 1
    assert frozen.sum() > 0.5 * 10 * 8  # about one grain per d_m^2
    assert np.all(z[frozen] < 1.5 * scn.d_m)  # a single layer on the floor
    assert bed.meta["ground_height_m"] > 0.5 * scn.d_m
    # A bed 10 d_m long and 2 deep is stored column by column (storage_order),
    # ground and sand together: the first half of the grains lie within a
    # quarter of the box of x = 0 (periodic), give or take a column and the
    # settling (under a grain diameter each).
    lx = scn.lengths()[0]
    x = bed.state["pos"].reshape(3, n)[0]
    from_seam = np.minimum(x, lx - x)
    assert from_seam[: n // 2].max() < lx / 4 + 2 * scn.d_m < from_seam[n // 2:].max()
    assert 0 < frozen[: n // 2].sum() < frozen.sum()
    s = bed.system(system_params(scn))
    mobile = ~frozen
    # every settled mobile grain is counted in the bed...
    volume = np.sum(4 / 3 * np.pi * bed.radii[mobile] ** 3)
    lx, ly, _ = scn.lengths()
    assert bed_thickness(s, scn.d_m) == pytest.approx(volume / (PHI_REF * lx * ly), rel=1e-12)
    # ...and N_p was chosen for 2 d_m: 176 random sizes give ~2.5 % scatter in volume
    assert bed_thickness(s, scn.d_m) / scn.d_m == pytest.approx(2.0, abs=0.15)


def test_long_beds_are_stored_column_by_column():
    """Each thread of the core takes a range of grain indices, and the grains
    near a boundary between two ranges cost both cores. A bed longer than
    twice its depth is stored in folded columns, so that the two halves of
    the indices are the two halves of the box either side of two vertical
    planes; a deeper one keeps the pour's (layer) order."""
    rng = np.random.default_rng(4)
    lx, ly, cell, n = 100.0, 8.0, 1.0, 4000
    pos = rng.uniform([0.0, 0.0, 0.0], [lx, ly, 4.0], (n, 3))
    order = storage_order(pos, lx, ly, 4.0, cell)
    assert np.array_equal(np.sort(order), np.arange(n))
    x = pos[order, 0]
    from_seam = np.minimum(x, lx - x)  # periodic distance from x = 0
    # 40 +- 6 grains per column: the halves meet within 2 columns of lx / 4
    assert from_seam[: n // 2].max() < lx / 4 + 2 * cell
    assert from_seam[n // 2:].min() > lx / 4 - 2 * cell
    # within a column of one cell, by y row and then by height
    column = np.floor(x / cell)
    run = column[:-1] == column[1:]
    y_row = np.floor(pos[order, 1] / cell)
    assert np.all(np.diff(y_row)[run] >= 0)
    assert np.array_equal(storage_order(pos, 20.0, ly, 16.0, cell), np.arange(n))


def test_bed_key_follows_every_run_setting_the_pour_uses():
    """A cached bed is reused only for the settings it was poured with: the
    time step and both skins (which decide the list builds, hence the
    rounding of the whole pour); the run's length and threads do not enter
    (the dynamics do not depend on the thread count)."""
    base = Scenario()
    key = bed_key(base)
    for change in ({"dt": 1e-7}, {"skin_dm": 0.3}, {"skin_min_dm": 0.01}):
        assert bed_key(base.model_copy(update={"run": Run(**change)})) != key, change
    for same in ({"duration": 3.0}, {"threads": 1}):
        assert bed_key(base.model_copy(update={"run": Run(**same)})) == key, same
