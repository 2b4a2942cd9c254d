"""Neighbour search against brute force; history across rebuilds; persistent bonds; joint rule."""

import math

import numpy as np
import pytest

from dem.joint_rule import JointRule
from dem.laws.registry import BONDED, LINEAR, SMOOTH_JOINT
from dem.neighbours import brute_force_pairs, candidate_pairs
from dem.simulation import Simulation


@pytest.mark.parametrize("seed,extra", [(0, 0.0), (1, 0.05), (2, 0.4), (3, 1.5)])
def test_cell_list_equals_brute_force(seed, extra):
    rng = np.random.default_rng(seed)
    n = 600
    position = rng.uniform(0, 30, size=(n, 2))
    radius = rng.uniform(0.3, 1.2, size=n)
    if seed == 3:
        position[0] = (1e4, -5e3)  # one far ball: cell grid must stay bounded and correct
    i, j = candidate_pairs(position, radius, extra)
    bi, bj = brute_force_pairs(position, radius, extra)
    order = np.lexsort((bj, bi))
    np.testing.assert_array_equal(i, bi[order])
    np.testing.assert_array_equal(j, bj[order])
    assert np.all(i < j)
    assert len(i) > 0


def sheared_pair_sim():
    sim = Simulation.from_arrays([[0.0, 0.0], [1.99e-3, 0.0], [6e-3, 0.0]], [1e-3, 1e-3, 1e-3], kn=2e6,
                                 friction=0.5, density=2650.0, damping=0.0, dt=1e-6,
                                 velocity=[[0.0, 0.0], [0.0, 0.02], [0.0, 0.0]])
    sim.fix([0], velocity=[[0.0, 0.0]], spin=[0.0])
    sim.fix([1], x=True, y=False, rotation=False, velocity=[[0.0, 0.0]])  # pressed, free to slide and roll
    return sim


def test_forced_rebuild_keeps_history_bit_identically():
    reference = sheared_pair_sim()
    reference.run(400)
    interrupted = sheared_pair_sim()
    interrupted.run(200)
    assert interrupted.state.contacts.fs[0] != 0
    interrupted.rebuild_neighbours()
    interrupted.run(200)
    for name in ("position", "velocity", "spin"):
        np.testing.assert_array_equal(getattr(interrupted.state.balls, name), getattr(reference.state.balls, name))
    np.testing.assert_array_equal(interrupted.state.contacts.fs[0], reference.state.contacts.fs[0])


def test_bonds_persist_beyond_neighbour_range_linear_contacts_do_not():
    sim = Simulation.from_arrays([[0.0, 0.0], [2e-3, 0.0], [4e-3, 0.0]], [1e-3] * 3, kn=2e6, density=2650.0,
                                 damping=0.0, dt=1e-6, skin=1e-5)
    sim.install_bonds([[0, 1]], kn_bar=1e3, ks_bar=1e3, radius_multiplier=1.0)
    velocity = np.array([[-1.0, 0.0], [0.0, 0.0], [1.0, 0.0]])
    sim.fix([0, 1, 2], velocity=velocity)
    sim.state.balls.velocity[:] = velocity
    sim.run(500)  # 0.5 mm of separation >> skin: several rebuilds
    c = sim.state.contacts
    rows = {(int(a), int(b)): k for k, (a, b) in enumerate(zip(c.i, c.j))}
    assert (0, 1) in rows and c.kind[rows[(0, 1)]] == BONDED
    assert (1, 2) not in rows
    k = rows[(0, 1)]
    # bond force of an unbreakable bond after 0.5 mm of opening, tension (negative)
    assert c.pb_fn[k] == pytest.approx(-1e3 * 2e-3 * 1.0 * 1e-6 * 500, rel=1e-9)


def joint_rule_sim(upper_first=False, slope_deg=20.0):
    """Lower-block ball under an upper-block ball falling straight down onto it across an
    inclined joint segment; an extra same-block pair touches in the lower block."""
    s = math.tan(math.radians(slope_deg))
    profile = np.array([[-1.0, -1.0 * s], [1.0, 1.0 * s]])  # one straight segment through the origin
    lower = [[0.0, -1.05e-3], [2.0e-3, -1.05e-3]]
    upper = [[0.0, 1.0e-3]]
    position = upper + lower if upper_first else lower + upper
    block = [1, 0, 0] if upper_first else [0, 0, 1]
    velocity = np.zeros((3, 2))
    falling = 0 if upper_first else 2
    velocity[falling] = (0.0, -0.5)
    sim = Simulation.from_arrays(position, [1e-3] * 3, kn=2e6, friction=0.5, density=2650.0, damping=0.0,
                                 dt=1e-7, velocity=velocity, block=block,
                                 joint_rule=JointRule(enabled=True, profile=profile, upper_block=1, kn=1e12, ks=5e11,
                                                      friction=0.0))
    fixed = [i for i in range(3) if i != falling]
    sim.fix(fixed, velocity=np.zeros((2, 2)), spin=[0.0, 0.0])
    sim.fix([falling], x=True, y=True, rotation=True, velocity=[velocity[falling]], spin=[0.0])
    return sim, profile, falling


@pytest.mark.parametrize("upper_first", [False, True])
def test_joint_rule_makes_new_inter_block_contacts_smooth_joints(upper_first):
    sim, profile, falling = joint_rule_sim(upper_first)
    sim.run(3000)  # 0.15 mm of travel: the upper ball overlaps the lower one by ~0.1 mm
    c = sim.state.contacts
    b = sim.state.balls
    inter = np.nonzero(b.block[c.i] != b.block[c.j])[0]
    touching = [k for k in inter if np.hypot(*(b.position[c.j[k]] - b.position[c.i[k]])) < 2e-3]
    assert len(touching) == 1
    k = touching[0]
    assert c.kind[k] == SMOOTH_JOINT
    d = profile[1] - profile[0]
    expected_normal = np.array([-d[1], d[0]]) / np.hypot(*d)
    np.testing.assert_allclose([c.sj_nx[k], c.sj_ny[k]], expected_normal, rtol=1e-12)
    upper_ball = falling
    assert c.sj_upper_is_b[k] == (1 if c.j[k] == upper_ball else 0)
    # frictionless joint: the force on the upper ball is along n_j, not along the vertical centre line
    force_on_b = np.array([c.force_x[k], c.force_y[k]])
    force_on_upper = force_on_b if c.j[k] == upper_ball else -force_on_b
    np.testing.assert_allclose(force_on_upper / np.hypot(*force_on_upper), expected_normal, rtol=1e-9)
    same_block = [k for k in range(len(c)) if b.block[c.i[k]] == b.block[c.j[k]]]
    assert all(c.kind[k] == LINEAR for k in same_block)


def test_remove_balls_and_walls_keeps_remaining_contacts_and_history():
    sim = sheared_pair_sim()
    sim.add_wall((-5e-3, -1e-3), (8e-3, -1e-3), kn=2e6)
    sim.add_wall((-5e-3, 5e-3), (8e-3, 5e-3), kn=2e6)
    sim.run(100)
    fs_before = sim.state.contacts.fs[0]
    sim.remove_balls([2])
    sim.remove_walls([0])
    s = sim.state
    assert len(s.balls) == 2 and len(s.walls) == 1
    assert (s.contacts.i[0], s.contacts.j[0]) == (0, 1) and s.contacts.fs[0] == fs_before
    assert np.all(s.contacts.j < 2) and np.all(s.wall_contacts.wall == 0)
    sim.run(100)  # still runs, CSR consistent
    reference = sheared_pair_sim()
    reference.remove_balls([2])
    reference.run(200)
    # ball 2 never touched the pair and the removed wall never touched a ball: same motion
    np.testing.assert_allclose(sim.state.balls.position, reference.state.balls.position, rtol=0, atol=1e-15)


def test_set_radii_scales_disk_mass_and_keep_linear_force_bonds():
    sim = Simulation.from_arrays([[0.0, 0.0], [1.99e-3, 0.0]], [1e-3, 1e-3], kn=2e6, density=2650.0, dt=1e-6)
    m0 = sim.state.balls.mass[1]
    sim.set_radii([1], [1.1e-3])
    assert sim.state.balls.mass[1] == pytest.approx(m0 * 1.21, rel=1e-14)
    sim.run(1)
    fn = sim.state.contacts.fn[0]
    assert fn == pytest.approx(1e6 * (2.1e-3 - 1.99e-3), rel=1e-9)
    sim.install_bonds([[0, 1]], kn_bar=1e9, ks_bar=1e9, keep_linear_force=True)
    assert sim.state.contacts.fn[0] == fn and sim.state.contacts.normal_mode[0] == 1
    sim.zero_velocities()
    assert not sim.state.balls.velocity.any()


def test_sorted_union_equals_numpy_unique():
    """The rebuild's merge of sorted key lists gives exactly np.unique of their concatenation."""
    from dem.neighbours import _sorted_union

    rng = np.random.default_rng(11)
    for _ in range(300):
        pieces = [np.unique(rng.integers(0, 500, rng.integers(0, 60))) for _ in range(2)]
        pieces.append(rng.integers(0, 500, rng.integers(0, 6)))  # extra pairs: unsorted, may repeat
        pieces = pieces[:rng.integers(1, 4)]
        expected = np.unique(np.concatenate(pieces))
        got = _sorted_union(pieces)
        assert got.dtype == expected.dtype
        np.testing.assert_array_equal(got, expected)
