"""The cache-blocked sweeps (dem.wavefront, one or two threads) give the bits of single steps.

Each test runs the same model with sweeps of several steps and with single steps
(``wavefront_lanes = 1``) and compares every state array bit for bit; the sweep counters show
that sweeps were really kept (and, where events happen, redone).
"""

import numba
import numpy as np
import pytest

from dem.errors import InstabilityError
from dem.neighbours import candidate_pairs, spatial_order
from dem.simulation import Simulation
from dem.wavefront import balanced_cuts, split_ranges
from test_dem_reproducible import assert_same, settling

pytestmark = pytest.mark.usefixtures("one_numba_thread")


def falling_box(order=None, track_energy=False, dt=2e-6, columns=30):
    """360 (``columns`` x 12) frictional disks thrown into a box whose right wall moves in:
    walls move, balls leave the skin (rebuilds), no bonds and no joint rule (the linear-only
    save set). ``order``: a numbering of the balls, or "spatial" (dem.neighbours.spatial_order)."""
    rng = np.random.default_rng(7)
    gx, gy = np.meshgrid(np.arange(columns), np.arange(12))
    n = gx.size
    position = np.stack([gx.ravel(), gy.ravel()], 1) * 2.1e-3 + 1.5e-3 + rng.uniform(-2e-4, 2e-4, (n, 2))
    radius = rng.uniform(0.8e-3, 1.0e-3, n)
    velocity = rng.normal(0.0, 0.2, (n, 2))
    if isinstance(order, str):
        order = spatial_order(position, radius)
    if order is not None:
        position, radius, velocity = position[order], radius[order], velocity[order]
    width = 2.1e-3 * columns + 3e-3
    sim = Simulation.from_arrays(position, radius, kn=2e6, ks=1e6, friction=0.5, density=2650.0, damping=0.7,
                                 gravity=(0.0, -9.81), dt=dt, velocity=velocity, track_energy=track_energy)
    sim.add_wall((0.0, 0.0), (width + 0.004, 0.0), kn=2e6, friction=0.5)
    sim.add_wall((0.0, 0.0), (0.0, 0.05), kn=2e6, friction=0.5)
    sim.add_wall((width, 0.0), (width, 0.05), kn=2e6, friction=0.5)
    sim.state.walls.velocity[2] = (-0.05, 0.0)
    return sim


def run(build, lanes, steps, **attributes):
    sim = build()
    sim.wavefront_lanes = lanes
    sim.wavefront_min_balls = 0
    sim.wavefront_max_reach = 10 ** 9  # sweep whatever the numbering (exactness, not speed, is tested here)
    for name, value in attributes.items():
        setattr(sim, name, value)
    sim.run(steps)
    return sim


@pytest.mark.parametrize("lanes", [2, 8])
def test_sweeps_equal_single_steps_with_every_law_and_breakage(lanes):
    """Linear contacts, parallel bonds that break in tension and shear, smooth joints made by
    the joint rule, walls, rebuilds: 2500 steps (not a multiple of the lanes)."""
    single = run(settling, 1, 2500)
    swept = run(settling, lanes, 2500)
    kept, redone = swept.wavefront_sweeps
    assert single.wavefront_sweeps.sum() == 0
    assert kept * lanes > 1000 and redone > 0  # most steps swept; events (breaks, rebuilds) redone step by step
    first, second, regions = swept.wavefront_cycles  # (zero without a cycle counter: not x86-64)
    assert second == 0 and 0 <= first <= regions and single.wavefront_cycles.sum() == 0
    c = swept.state.contacts
    assert (c.kind == 2).any() and (c.kind == 1).any() and swept.crack_count()["tension"] > 0
    assert_same(single, swept)


def test_sweeps_equal_chunked_single_steps():
    """The multi-chunk kernel (what two threads run) and the sweeps agree too."""
    chunked = run(settling, 1, 1200, step_chunks=3)
    swept = run(settling, 8, 1200)
    assert swept.wavefront_sweeps[0] > 0
    assert_same(chunked, swept)


@pytest.mark.parametrize("shuffled", [False, True])
def test_frictional_box_with_moving_wall_and_energy_ledger(shuffled):
    """Only linear contacts (the sweep saves the linear law's fields only), a wall moving in,
    the energy ledger on; shuffled: balls numbered at random, so contact partners are far apart
    in index (a lag of most of the model) — slower, still exact."""
    order = np.random.default_rng(1).permutation(360) if shuffled else None

    def build():
        return falling_box(order=order, track_energy=True)

    single = run(build, 1, 3000)
    swept = run(build, 8, 3000)
    c = swept.state.contacts
    lag = int(np.max(c.j - c.i))
    assert (lag > 200) if shuffled else (lag < 100)
    assert (c.kind == 0).all() and (c.slip_work > 0).any()
    kept, redone = swept.wavefront_sweeps
    assert kept > 100 and redone > 0
    assert swept.state.walls.p0[2, 0] < 0.066  # the wall moved
    assert_same(single, swept)


def test_instability_stops_at_the_same_step(tmp_path):
    """A timestep above the critical one (~6e-5 s here): the first sweep meets the blow-up, puts
    the state back and the single steps stop at the same step and ball as without sweeps."""
    errors = []
    sims = []
    for lanes in (1, 8):
        sim = falling_box(dt=8e-5)
        sim.state.walls.velocity[2] = 0.0  # (a moving wall would leave the skin within the sweep: single steps)
        sim.wavefront_lanes = lanes
        sim.wavefront_min_balls = 0
        sim.dump_folder = str(tmp_path)
        with pytest.raises(InstabilityError) as caught:
            sim.run(400)
        errors.append(caught.value)
        sims.append(sim)
    assert errors[0].step == errors[1].step and errors[0].ball == errors[1].ball
    assert sims[1].wavefront_sweeps[1] > 0
    np.testing.assert_array_equal(sims[0].state.balls.position, sims[1].state.balls.position)
    np.testing.assert_array_equal(sims[0].state.contacts.fn, sims[1].state.contacts.fn)


def test_small_models_far_partners_and_several_threads_use_single_steps():
    sim = falling_box()  # 360 balls < wavefront_min_balls
    sim.run(200)
    assert sim.wavefront_sweeps.sum() == 0
    sim = falling_box(order=np.random.default_rng(1).permutation(360))
    sim.wavefront_min_balls = 0
    sim.run(200)  # 8 lanes x a lag of ~350 > wavefront_max_reach: a ball's data would leave L2 between uses
    assert sim._index_lag() * sim.wavefront_lanes > sim.wavefront_max_reach and sim.wavefront_sweeps.sum() == 0
    sim.wavefront_max_reach = 10 ** 9
    sim.run(200)
    assert sim.wavefront_sweeps[0] > 0
    sim = falling_box()
    sim.wavefront_min_balls = 0
    sim.step_chunks = 2  # a chunked step (two threads) never sweeps
    sim.run(200)
    assert sim.wavefront_sweeps.sum() == 0


def test_spatial_order_puts_contact_partners_close_in_index():
    """A 200 x 20 packing numbered at random: touching pairs span the whole index range; after
    spatial_order they lie within about two strips (3 mean radii wide, about 20 x 1.5 balls
    each, so ~60 indices; 120 allowed)."""
    rng = np.random.default_rng(4)
    gx, gy = np.meshgrid(np.arange(200), np.arange(20))
    position = np.stack([gx.ravel(), gy.ravel()], 1) * 2.0e-3 + rng.uniform(-1e-4, 1e-4, (gx.size, 2))
    radius = rng.uniform(0.95e-3, 1.05e-3, gx.size)
    shuffle = rng.permutation(gx.size)
    position, radius = position[shuffle], radius[shuffle]
    order = spatial_order(position, radius)
    assert np.array_equal(np.sort(order), np.arange(gx.size))
    before = candidate_pairs(position, radius, 0.3e-3)
    after = candidate_pairs(position[order], radius[order], 0.3e-3)
    assert len(before[0]) == len(after[0]) > 7000
    assert np.max(before[1] - before[0]) > 3000
    assert np.max(after[1] - after[0]) <= 120
    # a tall model is cut the other way
    tall = spatial_order(position[:, ::-1], radius)
    pairs = candidate_pairs(position[:, ::-1][tall], radius[tall], 0.3e-3)
    assert np.max(pairs[1] - pairs[0]) <= 120
    with pytest.raises(ValueError, match="strip_width"):
        spatial_order(position, radius, strip_width=0.0)
    with pytest.raises(ValueError, match=r"\(n, 2\)"):
        spatial_order(position[:, 0], radius)


def test_split_ranges_cover_every_ball_once_per_lane():
    """Two cuts: the balls between them, those outside, and a fill at each cut: each ball's
    rows and its move at every lane, exactly once; the groups' pieces (which save the state
    block by block) cover every ball once; the fills lie apart; pieces too short for the
    lanes are refused."""
    n, lanes, lag, cuts = 2000, 8, 37, (480, 1300)
    ranges, fill = split_ranges(n, lanes, lag, cuts)
    assert ranges.shape == (2, 2, 4, lanes) and fill.shape == (2, 1, 4, lanes)
    pieces = [p for g in ranges for p in g] + [p for g in fill for p in g]
    for t in range(lanes):
        for first, end in ((0, 1), (2, 3)):  # rows, moves
            count = np.zeros(n, int)
            for p in pieces:
                count[p[first, t]:p[end, t]] += 1
            assert (count == 1).all(), (t, first)
    saved = np.zeros(n, int)
    for p in (p for g in ranges for p in g):
        saved[min(p[0].min(), p[2].min()):max(p[1].max(), p[3].max())] += 1
    assert (saved == 1).all()
    spans = sorted((p[[0, 2]].min(), p[[1, 3]].max()) for g in fill for p in g)
    assert spans[0][1] + lag <= spans[1][0]  # what one fill reads (its rows reach lag further), the other never writes
    one, none = split_ranges(n, lanes, lag)
    assert one.shape == (1, 1, 4, lanes) and (one[0, 0, 1] == n).all() and none.shape[0] == 0
    assert split_ranges(n, lanes, lag, ((lanes - 1) * lag - 1, 1300)) is None
    assert split_ranges(n, lanes, lag, (480, n - (lanes + 1) * lag + 1)) is None
    assert split_ranges(n, lanes, lag, (480, 480 + (2 * lanes + 1) * lag - 1)) is None
    assert split_ranges(n, lanes, lag, (480, 480 + (2 * lanes + 1) * lag)) is not None


def test_balanced_cuts_put_half_the_work_between_them():
    """Work 1 + rows as A + wall rows + half the rows as B per ball: uniform balls give cuts at
    n / 4 and 3 n / 4; heavy balls at the start pull both cuts down."""
    n = 1000
    uniform = np.arange(n + 1) * 2
    assert balanced_cuts(uniform, uniform, np.zeros(n + 1, int)) == (n // 4 - 1, 3 * n // 4 - 1)
    rows = np.ones(n, int)
    rows[:100] = 40  # 4000 + 900 rows
    i_start = np.concatenate([[0], np.cumsum(rows)])
    c1, c2 = balanced_cuts(i_start, np.zeros(n + 1, int), np.zeros(n + 1, int))
    work = 1.0 + rows
    below, between = work[:c1].sum(), work[c1:c2].sum()
    assert abs(below / work.sum() - 0.25) < 0.01 and abs(between / work.sum() - 0.5) < 0.01


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs two Numba threads")
@pytest.mark.parametrize("build, lanes", [
    (settling, 2),  # 400 balls, lag 25-30: two lanes fit the pieces (split_ranges)
    (lambda: falling_box(order="spatial", track_energy=True, columns=60), 3),
    (lambda: falling_box(order="spatial", columns=60), 4)])
def test_two_thread_sweeps_equal_single_steps(build, lanes):
    """Two threads, one sweeping the balls between two cuts, the other those outside them,
    then each the balls near one cut: the same bits as one thread's single steps (every law,
    breakage, moving wall, rebuilds)."""
    single = run(build, 1, 1500)
    numba.set_num_threads(2)
    try:
        swept = run(build, lanes, 1500, parallel_min_balls=0, wavefront_split_fraction=1.0)
        assert len(swept._step_plan()[0]) == 3  # two ball chunks
    finally:
        numba.set_num_threads(1)
    kept, redone = swept.wavefront_sweeps
    assert kept * lanes > 700 and redone > 0
    first, second, regions = swept.wavefront_cycles  # each thread works inside the regions only
    assert 0 <= first <= regions and 0 <= second <= regions and (first > 0) == (second > 0)
    assert_same(single, swept)
    numba.set_num_threads(2)
    try:  # lanes x lag above wavefront_split_fraction of the balls: chunked single steps
        chunked = run(build, lanes, 50, parallel_min_balls=0, wavefront_split_fraction=0.01)
    finally:
        numba.set_num_threads(1)
    assert chunked.wavefront_sweeps.sum() == 0
