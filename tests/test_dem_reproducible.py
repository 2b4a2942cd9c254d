"""Bit-identical results with one or two threads, and run-to-run."""

import numba
import numpy as np
import pytest

from dem.joint_rule import JointRule
from dem.simulation import Simulation


def settling(threads_note=""):
    rng = np.random.default_rng(3)
    n = 400
    gx, gy = np.meshgrid(np.arange(25), np.arange(16))
    position = np.stack([gx.ravel(), gy.ravel()], 1)[:n] * 2.1e-3 + 1.5e-3 + rng.uniform(-2e-4, 2e-4, (n, 2))
    radius = rng.uniform(0.8e-3, 1.0e-3, n)
    sim = Simulation.from_arrays(position, radius, kn=2e6, ks=1e6, friction=0.5, density=2650.0, damping=0.7,
                                 gravity=(0.0, -9.81), dt=2e-6, velocity=rng.normal(0, 0.1, (n, 2)),
                                 block=(position[:, 1] > 0.018).astype(int),
                                 joint_rule=JointRule(enabled=True, profile=np.array([[0.0, 0.017], [0.06, 0.019]]),
                                                      kn=1e9, ks=5e8, friction=0.3))
    sim.add_wall((0, 0), (0.06, 0), kn=2e6, friction=0.5)
    sim.add_wall((0, 0), (0, 0.05), kn=2e6, friction=0.5)
    sim.add_wall((0.055, 0), (0.055, 0.05), kn=2e6, friction=0.5)
    sim.run(1)
    pairs = sim.touching_pairs(0.0)[::3]
    strength = np.where(np.arange(len(pairs)) % 2 == 0, 3e3, 1e5)  # every other bond weak: some break
    sim.install_bonds(pairs, kn_bar=1e9, ks_bar=4e8, tensile_strength=strength, shear_strength=strength)
    return sim


def run_with(threads, steps=2500, chunks=None):
    previous = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        sim = settling()
        sim.parallel_min_balls = 0  # really run the parallel kernels on `threads` threads
        sim.step_chunks = chunks
        sim.run(steps)
    finally:
        numba.set_num_threads(previous)
    return sim


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs two Numba threads")
def test_one_and_two_threads_bit_identical():
    one = run_with(1)
    two = run_with(2)
    c = one.state.contacts
    assert (c.kind == 2).any() and (c.kind == 1).any() and (c.slip_work > 0).any()  # all laws exercised
    assert one.crack_count()["tension"] > 0 and one.crack_count()["shear"] > 0
    assert_same(one, two)


def assert_same(one, two):
    assert (one.state.step, one.state.time) == (two.state.step, two.state.time)
    for block in ("balls", "contacts", "wall_contacts", "walls"):
        x, y = getattr(one.state, block), getattr(two.state, block)
        for name in x.SPEC:
            np.testing.assert_array_equal(getattr(x, name), getattr(y, name), err_msg=f"{block}.{name}")
    np.testing.assert_equal(one.energy(), two.energy())  # exact; NaN (energy not tracked) equals NaN
    for name, values in one.crack_log().items():
        np.testing.assert_array_equal(values, two.crack_log()[name], err_msg=f"crack_log.{name}")


def test_any_number_of_ball_chunks_gives_the_same_result():
    """The step kernel defers the balls whose rows straddle a chunk boundary; with many chunks
    (many deferred balls) on one thread the run must still equal the one-chunk run."""
    one = run_with(1, steps=1500, chunks=1)
    many = run_with(1, steps=1500, chunks=7)
    deferred = many._step_plan()[2]
    assert len(many._step_plan()[0]) == 8 and len(deferred) > 20
    assert_same(one, many)


def test_same_input_same_output():
    a = run_with(1, steps=1500)
    b = run_with(1, steps=1500)
    np.testing.assert_array_equal(a.state.balls.position, b.state.balls.position)
    np.testing.assert_array_equal(a.state.contacts.fs, b.state.contacts.fs)
