"""Conservation, friction and periodicity of the DEM core (DESIGN §2.2-2.3)."""

import math

import numpy as np
import pytest

from conftest import D_M, mass_of, params, system
from saltation import _core
from saltation.engine import DEFAULT_DT_FRACTION, lightest_pair_contact_time
from saltation.scenario import Scenario

DT = lightest_pair_contact_time(Scenario()) / DEFAULT_DT_FRACTION


def random_gas(n, box, rng, d=D_M, speed=1.0, margin=1.0):
    """n non-overlapping grains on a jittered lattice in a cube of side box."""
    k = int(math.ceil(n ** (1 / 3)))
    sp = box / k
    assert sp > 1.2 * d
    idx = np.array([(i, j, l) for i in range(k) for j in range(k) for l in range(k)])[:n]
    pos = (idx + 0.5) * sp + rng.uniform(-1, 1, (n, 3)) * 0.5 * (sp - 1.1 * d)
    vel = rng.normal(0, speed, (n, 3))
    return pos, vel


def test_elastic_gas_conserves_energy():
    """e = 1, mu = 0: total energy drifts < 1e-4 relative over >= 1000 collisions.

    The error source tested is the integrator: each contact starts and ends
    between steps, leaving a phase-dependent O((w dt)^2) energy error that
    random-walks. Measured drift over ~1000 collisions: 1-3e-4 at the default
    dt (t_c/30), 0.6-1.6e-4 at t_c/60 (used here, three seeds), 0.1e-4 at
    t_c/120. The energy is compared between collisions. The specular top
    wall (DESIGN §2.3) moves a grain by reflection; one that touches another
    grain as it is reflected changes the spring energy at once (seen: -7.9e-4
    in one such event), so the intervals with a grain in contact within 0.1 d
    of the top are left out of the sum (at most a few of ~2000)."""
    rng = np.random.default_rng(1)
    L = 12 * D_M
    p = params(L, L, L, e=1.0, mu=0.0, dt=DT / 2, floor=True)
    pos, vel = random_gas(60, L, rng)
    s = system(p, pos, np.full(60, D_M), vel=vel)
    e0 = s.kinetic_energy() + s.potential_energy()
    onsets = 0  # contact onsets seen per grain: a grain pair counts twice
    prev = s.contacts.copy()
    drift, e_free, near_top, left_out = 0.0, e0, False, 0
    while onsets < 2000 or np.any(prev):
        s.advance(1)
        c = s.contacts
        onsets += int(np.sum(c > prev))
        prev = c
        if np.any(c):
            top = s.positions[:, 2] + 0.5 * D_M > L - 0.1 * D_M
            near_top |= bool(np.any(top & (c > 0)))
        else:
            # between collisions: within a contact the Verlet energy
            # fluctuates by O((w dt)^2) without drifting
            e = s.kinetic_energy() + s.potential_energy()
            if near_top:
                left_out += 1
            else:
                drift += e - e_free
            e_free, near_top = e, False
    assert left_out < 20
    assert abs(drift) / e0 < 1e-4


def test_sliding_sphere_ends_rolling_at_five_sevenths():
    """A sphere launched sliding without spin on the floor: Coulomb friction
    brings it to rolling at v = 5/7 v0 (I = m d^2/10)."""
    d = D_M
    p = params(40 * D_M, 10 * D_M, 10 * D_M, e=0.9, mu=0.3, gravity=9.81, dt=DT)
    m = mass_of(d)
    z_eq = 0.5 * d - m * 9.81 / 157.0  # resting overlap
    s = system(p, [[5 * D_M, 5 * D_M, z_eq]], [d])
    s.advance(20000)  # let the normal oscillation die out
    v0 = 0.3
    s.set_velocities(np.array([[v0, 0.0, 0.0]]))
    # sliding lasts 2 v0 / (7 mu g) ~ 0.03 s
    s.advance(int(0.06 / DT))
    v = s.velocities[0, 0]
    w = s.angular_velocities[0, 1]
    assert v == pytest.approx(5 / 7 * v0, rel=0.01)
    assert w * d / 2 == pytest.approx(v, rel=0.01)  # rolling without slip


def test_grain_rests_on_frozen_bed():
    """Static friction: a grain in a pocket of frozen grains drifts < 0.01 d in 1 s."""
    _core.set_num_threads(1)
    d = D_M
    L = 6 * D_M
    p = params(L, L, 10 * D_M, gravity=9.81, dt=DT)
    # frozen 3x3 square lattice touching, grain on the middle pocket
    xs = (np.arange(3) + 0.5) * d * 1.0 + 1.5 * d
    frozen_pos = np.array([[x, y, 0.5 * d] for x in xs for y in xs])
    top = [[xs[0] + 0.5 * d, xs[0] + 0.5 * d, 0.5 * d + d / math.sqrt(2) + 0.01 * d]]
    pos = np.vstack([frozen_pos, top])
    frz = np.r_[np.ones(9, np.uint8), 0]
    s = system(p, pos, np.full(10, d), frozen=frz)
    s.advance(int(0.05 / DT))  # settle into the pocket
    x0 = s.positions[9].copy()
    s.advance(int(1.0 / DT))
    assert np.linalg.norm(s.positions[9] - x0) < 0.01 * d
    assert s.contacts[9] == 4


def test_momentum_conserved_isolated_periodic():
    """No floor, no gravity: total linear momentum is conserved to rounding
    (each pair is evaluated once and its reaction is the exact negative)."""
    rng = np.random.default_rng(2)
    L = 10 * D_M
    p = params(L, L, 400 * D_M, floor=False, dt=DT)
    d = rng.uniform(160e-6, 240e-6, 80)
    pos, vel = random_gas(80, L, rng, d=240e-6, speed=0.5)
    pos[:, 2] += 190 * D_M  # far from the top wall and from z = 0
    s = system(p, pos, d, vel=vel)
    m = s.masses

    def momentum():
        return (m[:, None] * s.velocities).sum(axis=0)

    p0 = momentum()
    scale = np.sum(m[:, None] * np.abs(s.velocities))
    s.advance(20000)
    assert np.all(s.positions[:, 2] + d / 2 < p.lz)  # no wall contact happened
    assert np.sum(s.contacts) > 0 or s.neighbor_builds > 1
    assert np.all(np.abs(momentum() - p0) < 1e-12 * scale)


def test_periodic_wrap_keeps_every_grain_under_shear():
    """A dense packing with a strong shear profile, 1e5 steps: count, mass, finite."""
    from saltation.bed import prepare_bed
    from saltation.scenario import Bed, Box
    scn = Scenario(box=Box(lx_dm=8, ly_dm=6, lz_dm=40), bed=Bed(delta0_dm=4))
    bed = prepare_bed(scn)
    from saltation.engine import system_params
    s = bed.system(system_params(scn))
    n0, m0 = s.n, s.masses.sum()
    z = s.positions[:, 2]
    v = np.zeros((s.n, 3))
    v[:, 0] = 200.0 * z  # shear rate 200 1/s: top of the bed at ~0.16 m/s
    v[:, 1] = -100.0 * z
    s.set_velocities(v)
    s.advance(100_000)
    x = s.positions
    assert s.n == n0 and s.masses.sum() == m0
    assert np.all(np.isfinite(x)) and np.all(np.isfinite(s.velocities))
    lx, ly = s.params.lx, s.params.ly
    assert np.all((x[:, 0] >= 0) & (x[:, 0] < lx) & (x[:, 1] >= 0) & (x[:, 1] < ly))
    assert np.all(x[:, 2] > 0)


def test_reproducible_same_seed_same_threads():
    rng = np.random.default_rng(3)
    L = 10 * D_M
    p = params(L, L, 20 * D_M, gravity=9.81, dt=DT)
    pos, vel = random_gas(100, L, rng)
    runs = []
    for _ in range(2):
        s = system(p, pos, np.full(100, D_M), vel=vel)
        s.advance(20000)
        runs.append((s.positions, s.velocities, s.angular_velocities))
    for a, b in zip(*runs):
        assert np.array_equal(a, b)


def test_one_call_of_n_steps_ends_as_n_calls_of_one_step():
    """Within advance(n) the force pass also does the next step's first half
    kick and then does not store the forces (nothing reads them before the
    next pass); the last step of the call does neither. So the state at the
    end, forces and tangential histories included, is bit for bit that of n
    calls of one step. Fails if the last step kicked ahead (velocities) or
    left stale forces."""
    rng = np.random.default_rng(6)
    L = 10 * D_M
    p = params(L, L, 20 * D_M, gravity=9.81, dt=DT)
    pos, vel = random_gas(100, L, rng)
    one_call = system(p, pos, np.full(100, D_M), vel=vel)
    one_call.advance(3000)
    stepwise = system(p, pos, np.full(100, D_M), vel=vel)
    for _ in range(3000):
        stepwise.advance(1)
    assert np.any(one_call.contacts)  # grains in contact: forces change every step
    for name in ("positions", "velocities", "angular_velocities", "forces", "contacts"):
        assert np.array_equal(getattr(one_call, name), getattr(stepwise, name)), name
    a, b = one_call.get_state(), stepwise.get_state()
    for k in ("torque", "nl_history"):
        assert np.array_equal(np.asarray(a[k]), np.asarray(b[k])), k


def test_neighbour_memory_independent_of_box_height():
    """Cells are hashed: a 1000 d tall box costs what a 50 d tall one does."""
    rng = np.random.default_rng(4)
    L = 10 * D_M
    pos, _ = random_gas(200, L, rng)
    mem = []
    for lz in (50 * D_M, 1000 * D_M):
        s = system(params(L, L, lz, gravity=9.81, dt=DT), pos, np.full(200, D_M))
        mem.append(s.memory_bytes)
    assert mem[0] == mem[1]


def test_same_trajectory_on_one_and_two_threads():
    """Pair forces are summed per grain in a fixed order (own entries, then
    the entries where the grain is the partner), whatever the thread count,
    so a run on 2 threads is bit-for-bit the run on 1."""
    rng = np.random.default_rng(5)
    L = 10 * D_M
    p = params(L, L, 20 * D_M, gravity=9.81, dt=DT)
    pos, vel = random_gas(120, L, rng)
    runs = []
    for threads in (1, 2):
        _core.set_num_threads(threads)
        s = system(p, pos, np.full(120, D_M), vel=vel)
        s.advance(20000)
        runs.append((s.positions, s.velocities, s.angular_velocities))
    for a, b in zip(*runs):
        assert np.array_equal(a, b)


def test_prefetching_kernel_gives_the_same_trajectory():
    """On 8 192 grains per thread or more the pair kernel prefetches the
    state of the grains ahead (System::compute_forces), which must change
    nothing: 8 192 grains on 1 thread (prefetching) follow the trajectory
    they follow on 2 (4 096 each: not), to the bit."""
    rng = np.random.default_rng(7)
    L = 28 * D_M
    p = params(L, L, 40 * D_M, gravity=9.81, dt=DT)
    pos, vel = random_gas(8192, L, rng, speed=0.3)
    runs = []
    for threads in (1, 2):
        _core.set_num_threads(threads)
        s = system(p, pos, np.full(8192, D_M), vel=vel)
        s.advance(300)
        assert s.overlapping_pairs > 100
        runs.append((s.positions, s.velocities, s.angular_velocities))
    for a, b in zip(*runs):
        assert np.array_equal(a, b)


def test_small_systems_advance_on_fewer_threads():
    """advance() runs on at most n / grains_per_thread threads, at least 1
    (SystemParams, 512 by default: on 2 cores a step of 264 grains takes
    1.4-1.6x as long on 2 threads as on 1), and leaves the caller's thread
    count as it found it."""
    rng = np.random.default_rng(5)
    L = 14 * D_M
    p = params(L, L, 20 * D_M, gravity=9.81, dt=DT)
    p.grains_per_thread = 256
    for n, threads in ((300, 1), (600, 2)):
        pos, vel = random_gas(n, L, rng)
        s = system(p, pos, np.full(n, D_M), vel=vel)
        assert s.threads == threads
        s.advance(10)
        assert _core.get_max_threads() == 2
    p.grains_per_thread = 0  # no limit
    assert system(p, pos[:300], np.full(300, D_M)).threads == 2
    p.grains_per_thread = -1
    with pytest.raises(ValueError, match="grains_per_thread must be >= 0"):
        system(p, pos, np.full(600, D_M))


def overlaps_per_grain(s):
    """Brute-force contact count of every grain: overlapping pairs (periodic
    in x and y) plus the floor."""
    x, r = s.positions, s.radii
    d = x[:, None, :] - x[None, :, :]
    for a, length in ((0, s.params.lx), (1, s.params.ly)):
        d[..., a] -= length * np.round(d[..., a] / length)
    touch = np.linalg.norm(d, axis=2) < r[:, None] + r[None, :]
    np.fill_diagonal(touch, False)
    return touch.sum(axis=1) + (x[:, 2] < r)


def listed_pairs_are_those_within_reach(s):
    """The list of System s holds each pair whose reference positions lie
    within (r_i + h_i) + (r_j + h_j) exactly once, and no other (frozen-frozen
    pairs never)."""
    st, n = s.get_state(), s.n
    x = st["nl_ref_pos"].reshape(3, n).T
    reach = s.radii + st["nl_half_skin"]
    d = x[:, None, :] - x[None, :, :]
    for a, length in ((0, s.params.lx), (1, s.params.ly)):
        d[..., a] -= length * np.round(d[..., a] / length)
    frozen = s.frozen.astype(bool)
    near = np.linalg.norm(d, axis=2) < reach[:, None] + reach[None, :]
    near &= ~(frozen[:, None] & frozen[None, :])
    np.fill_diagonal(near, False)
    owner = np.repeat(np.arange(n), np.diff(st["nl_start"]))
    pairs = np.sort(np.stack([owner, st["nl_index"]]), axis=0)
    assert len(np.unique(pairs, axis=1).T) == len(pairs.T)  # each once
    i, j = np.nonzero(np.triu(near))
    assert np.array_equal(np.unique(pairs, axis=1), np.stack([i, j]))


def test_adaptive_skin_finds_every_contact():
    """Each list build gives each grain the half skin 400 |v| dt within
    [skin_min, skin] / 2: in a fast gas most grains get the largest, in a
    nearly still one all get the smallest. Either way the list holds every
    overlapping pair (contacts equal a brute-force count)."""
    rng = np.random.default_rng(6)
    L = 8 * D_M
    p = params(L, L, 8 * D_M, dt=DT)
    p.skin_min = 0.02 * D_M
    pos, vel = random_gas(150, L, rng, speed=1.0)
    s = system(p, pos, np.full(150, D_M), vel=vel)
    s.advance(3000)
    h = s.get_state()["nl_half_skin"]
    assert h.max() == pytest.approx(0.5 * p.skin)
    assert h.min() >= 0.5 * p.skin_min
    assert np.mean(h == h.max()) > 0.5  # 400 dt at 1 m/s is 2.4 d: past the cap
    assert np.array_equal(s.contacts, overlaps_per_grain(s))
    assert s.contacts.sum() > 0
    s.set_velocities(rng.normal(0, 1e-5, (150, 3)))
    free = s.contacts == 0  # no force: still nearly still at the next build
    s.set_positions(s.positions)  # invalidates the list: the next step rebuilds it
    s.advance(1)
    assert free.mean() > 0.5
    assert np.allclose(s.get_state()["nl_half_skin"][free], 0.5 * p.skin_min)
    for _ in range(5):  # grains in contact speed up: later builds pick larger skins
        s.advance(200)
        assert np.array_equal(s.contacts, overlaps_per_grain(s))


@pytest.mark.parametrize("skin_dm", [0.2, 2.0])
def test_each_grain_gets_the_skin_of_its_own_speed(skin_dm):
    """A bed of grains at rest with a few fast grains crossing it: the list
    keeps the slow grains' skin at the smallest, the fast grains get room,
    every contact is found as the fast grains hit the bed (brute-force
    count, every 5 steps), and after every renewal (a build or a local
    update) the list holds each pair within reach exactly once. The fast
    grains are wide (neighbors.hpp): at a skin of 2 d their search spans
    every column of the 8 d box."""
    rng = np.random.default_rng(11)
    L = 8 * D_M
    p = params(L, L, 8 * D_M, dt=DT)
    p.skin = skin_dm * D_M
    p.skin_min = 0.01 * D_M
    pos, vel = random_gas(150, L, rng, speed=1e-4)
    fast = np.arange(0, 150, 15)
    vel[fast] = rng.normal(0, 1.0, (len(fast), 3))
    s = system(p, pos, np.full(150, D_M), vel=vel)
    s.set_positions(s.positions)
    s.advance(1)  # a build with these speeds (the first used the set-up velocities)
    h = s.get_state()["nl_half_skin"]
    slow = np.setdiff1d(np.arange(150), fast)
    assert np.allclose(h[slow], 0.5 * p.skin_min)
    # The build used the speeds after the step's first half kick; without
    # gravity a free grain's speed changes only in a contact, by far less
    # than 0.1 % within half a step.
    speed = np.linalg.norm(s.velocities[fast], axis=1)
    assert np.allclose(h[fast], np.clip(400 * speed * DT, 0.5 * p.skin_min, 0.5 * p.skin), rtol=1e-3)
    listed_pairs_are_those_within_reach(s)
    hits, renewals = 0, s.neighbor_builds + s.neighbor_local_updates
    for _ in range(400):
        s.advance(5)
        c = s.contacts
        assert np.array_equal(c, overlaps_per_grain(s))
        hits += int(c[fast].sum())
        if s.neighbor_builds + s.neighbor_local_updates > renewals:
            listed_pairs_are_those_within_reach(s)
        renewals = s.neighbor_builds + s.neighbor_local_updates
    assert hits > 0


@pytest.mark.parametrize("drift", [(0.0, 0.0), (3.0, 2.0)], ids=["at rest", "drifting across the box"])
def test_list_rebuilt_exactly_when_a_grain_left_its_skin(drift):
    """The Verlet criterion, step by step: the list is renewed on a step if
    and only if some grain then stands farther than its half skin from its
    reference, where it was when the list was last renewed around it. Then
    either a full build moves every reference to its grain, or a local
    update moves those of the grains past 0.8 of their half skin alone (the
    ones that left it among them), and the list holds every pair within
    reach of the references, as after a build
    (listed_pairs_are_those_within_reach). (The core skips
    measuring displacements while the sum of dt max|v| since the renewal is
    below 0.9 of the least room a grain then had in its skin; this checks
    that the shortcut never delays a renewal, and never adds one.) Drifting, every grain also moves
    (m/s) along x and y, so that many cross the periodic boundaries: their
    reference positions follow them (neighbors.hpp), and a crossing alone
    must not renew the list."""
    rng = np.random.default_rng(8)
    L = 8 * D_M
    p = params(L, L, 8 * D_M, dt=DT)
    pos, vel = random_gas(150, L, rng, speed=0.5)
    vel[:100] *= 0.05  # most grains slow, so the fastest ones set the bound
    vel[:, :2] += drift
    s = system(p, pos, np.full(150, D_M), vel=vel)

    def displacement(a, ref):
        """a - ref per grain (3, n), minimum image in x and y (m)."""
        d = (a - ref).reshape(3, -1)
        for c, length in ((0, p.lx), (1, p.ly)):
            d[c] -= length * np.round(d[c] / length)
        return d

    st = s.get_state()
    counts = (s.neighbor_builds, s.neighbor_local_updates)
    built = updated = 0
    for _ in range(600):
        s.advance(1)
        new = s.get_state()
        moved_by = np.sqrt((displacement(new["pos"], st["nl_ref_pos"]) ** 2).sum(axis=0))
        left = moved_by > st["nl_half_skin"]
        now = (s.neighbor_builds, s.neighbor_local_updates)
        if now[0] > counts[0]:
            built += 1
            assert left.any()
            assert np.array_equal(new["nl_ref_pos"], new["pos"])
        elif now[1] > counts[1]:
            updated += 1
            assert left.any()
            # moved: the references now at their grains; the others as they
            # were, up to the box lengths of a wrap
            moved = moved_by > 0.8 * st["nl_half_skin"]
            ref, at = new["nl_ref_pos"].reshape(3, -1), new["pos"].reshape(3, -1)
            assert np.array_equal(ref[:, moved], at[:, moved])
            assert np.abs(displacement(new["nl_ref_pos"], st["nl_ref_pos"])[:, ~moved]).max() < 1e-12 * L
            listed_pairs_are_those_within_reach(s)
        else:
            assert not left.any()
        counts, st = now, new
    if drift[0]:  # every grain as fast: too many at once for a local update (60 builds)
        assert built >= 20
        assert (s.get_state()["image_x"] != 0).sum() >= 30  # 41 of the 150 cross in x
    else:  # a few fast grains leave their skins one or two at a time (53 local updates)
        assert updated >= 20


def test_a_loaded_state_goes_on_through_local_updates_as_the_run():
    """A run and the same state loaded afresh go on to the bit alike through
    local list updates, on 1 thread and on 2: the loaded System has no grid
    of a last build, so its first update makes one, and finds the same
    pairs (an owner's new entries come in partner order, whatever the grid
    and the threads)."""
    rng = np.random.default_rng(8)
    L = 8 * D_M
    p = params(L, L, 8 * D_M, dt=DT)
    pos, vel = random_gas(150, L, rng, speed=0.5)
    vel[:100] *= 0.05  # a few fast grains leave their skins one or two at a time
    s = system(p, pos, np.full(150, D_M), vel=vel)
    s.advance(100)
    loaded = system(p, pos, np.full(150, D_M))
    loaded.set_state(**s.get_state())
    builds, updates = s.neighbor_builds, s.neighbor_local_updates
    threads = _core.get_max_threads()
    try:
        _core.set_num_threads(1)
        s.advance(300)
        _core.set_num_threads(2)
        loaded.advance(300)
    finally:
        _core.set_num_threads(threads)
    assert s.neighbor_local_updates - updates >= 10, (s.neighbor_builds - builds, s.neighbor_local_updates - updates)
    a, b = s.get_state(), loaded.get_state()
    for key in ("pos", "vel", "omega", "nl_start", "nl_index", "nl_history", "nl_ref_pos", "nl_half_skin"):
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def test_a_reference_across_the_box_from_its_grain_is_brought_to_it():
    """A saved state whose reference positions were not moved with their
    grains' wraps (states saved before they were) loads with each reference
    on its grain's side of the box, so that the skin test measures the
    displacement: no rebuild as long as no grain leaves its skin."""
    rng = np.random.default_rng(5)
    L = 8 * D_M
    p = params(L, L, 8 * D_M, dt=DT)
    pos, vel = random_gas(150, L, rng, speed=1e-3)
    s = system(p, pos, np.full(150, D_M), vel=vel)
    st = s.get_state()
    ref = np.asarray(st["nl_ref_pos"]).reshape(3, -1).copy()
    ref[0, :40] += L * np.where(ref[0, :40] < L / 2, 1.0, -1.0)  # across the box in x
    ref[1, 40:80] += L * np.where(ref[1, 40:80] < L / 2, 1.0, -1.0)  # and in y
    st["nl_ref_pos"] = ref.ravel()
    loaded = system(p, pos, np.full(150, D_M))
    loaded.set_state(**st)
    builds = loaded.neighbor_builds
    loaded.advance(20)  # 2e-5 of d_m per step at 1e-3 m/s: far from any skin
    assert loaded.neighbor_builds == builds
    assert np.allclose(loaded.get_state()["nl_ref_pos"], s.get_state()["nl_ref_pos"], rtol=0, atol=1e-12 * L)


def test_box_too_narrow_for_the_cells_is_refused():
    """The cells fit the pairs of grains with a half skin up to 0.05 d_max
    (wider grains search more cells), and the grid needs 3 of them across x
    and y. The skin may grow to run.skin_dm during a run, so this is checked
    against it at construction, not at a later build; a wider skin does not
    need a wider box."""
    p = params(3.2 * D_M, 10 * D_M, 10 * D_M, dt=DT)  # 3 x (d + min(0.2 d, 0.1 d)) = 3.3 d > 3.2 d
    p.skin_min = 0.02 * D_M
    with pytest.raises(ValueError, match="at least 3"):
        system(p, [[D_M, 5 * D_M, 5 * D_M]], [D_M])
    p.skin = 0.05 * D_M  # 3 x 1.05 d = 3.15 d fits
    system(p, [[D_M, 5 * D_M, 5 * D_M]], [D_M])
    p = params(3.5 * D_M, 10 * D_M, 10 * D_M, dt=DT)
    p.skin = 2.0 * D_M
    system(p, [[D_M, 5 * D_M, 5 * D_M]], [D_M])
