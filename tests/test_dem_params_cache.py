"""Simulation.run validates and converts the parameters once and reuses them while they do not
change; every way of changing them between two runs must still be validated and used."""

import dataclasses
import math

import numpy as np
import pytest

from dem.joint_rule import JointRule
from dem.errors import DEMInputError
from dem.simulation import Simulation

RADIUS = 1e-3
DENSITY = 2650.0


def falling_ball(**kwargs):
    values = dict(dt=1e-4, damping=0.0, gravity=(0.0, -9.81))
    values.update(kwargs)
    return Simulation.from_arrays([[0.0, 0.5]], [RADIUS], kn=2e6, density=DENSITY, **values)


def test_gravity_changed_by_attribute_replace_or_list_edit_is_used():
    # free fall is exact leapfrog: after n1 steps at g1 and n2 at g2, v = -(g1 n1 + g2 n2) dt
    dt = 1e-4
    by_attribute = falling_ball()
    by_replace = falling_ball()
    by_list_edit = falling_ball(gravity=[0.0, -9.81])
    unchanged = falling_ball()
    for sim in (by_attribute, by_replace, by_list_edit, unchanged):
        sim.run(10)
    by_attribute.state.params.gravity = (0.0, -30.0)
    by_replace.state.params = dataclasses.replace(by_replace.state.params, gravity=(0.0, -30.0))
    by_list_edit.state.params.gravity[1] = -30.0  # the same list object, edited in place
    for sim in (by_attribute, by_replace, by_list_edit, unchanged):
        sim.run(10)
    expected = -(9.81 * 10 + 30.0 * 10) * dt
    for sim in (by_attribute, by_replace, by_list_edit):
        assert sim.state.balls.velocity[0, 1] == pytest.approx(expected, rel=1e-12)
        np.testing.assert_array_equal(sim.state.balls.position, by_attribute.state.balls.position)
    assert unchanged.state.balls.velocity[0, 1] == pytest.approx(-9.81 * 20 * dt, rel=1e-12)


def test_timestep_changed_between_runs_is_used():
    sim = falling_ball()
    sim.run(10)
    sim.state.params.dt = 3e-4
    sim.run(10)
    assert sim.state.time == pytest.approx(10 * 1e-4 + 10 * 3e-4, rel=1e-12)
    assert sim.state.balls.velocity[0, 1] == pytest.approx(-9.81 * 10 * (1e-4 + 3e-4), rel=1e-12)


@pytest.mark.parametrize("change, message", [
    (lambda p: setattr(p, "dt", -1e-4), "dt"),
    (lambda p: setattr(p, "dt", math.nan), "dt"),
    (lambda p: setattr(p, "damping", 1.5), "damping"),
    (lambda p: setattr(p, "skin", 0.0), "skin"),
    (lambda p: setattr(p, "gravity", (0.0, -9.81, 0.0)), "gravity"),
])
def test_invalid_parameter_set_after_a_run_is_refused(change, message):
    sim = falling_ball()
    sim.run(5)
    before = sim.state.balls.position.copy()
    change(sim.state.params)
    with pytest.raises(DEMInputError, match=message):
        sim.run(5)
    np.testing.assert_array_equal(sim.state.balls.position, before)  # nothing ran
    assert sim.state.step == 5


def test_joint_profile_edited_in_place_is_validated():
    profile = np.array([[-0.1, 0.0], [0.1, 0.0]])
    sim = falling_ball(joint_rule=JointRule(enabled=True, profile=profile))
    sim.run(5)
    sim.state.joint_rule.profile[1, 0] = -0.2  # x no longer increasing: the same array, edited
    with pytest.raises(DEMInputError, match="joint_profile"):
        sim.run(5)
    sim.state.joint_rule.profile[1, 0] = 0.1
    sim.run(5)
    assert sim.state.step == 10


def test_joint_profile_edited_in_place_is_used_by_the_joint_rule():
    # two balls of different blocks pushed together form a smooth joint whose normal is that of
    # the profile segment under the contact point: the profile edited in place after a first
    # run (while the balls are still apart) must give the new frame
    def pair():
        position = [[0.0, 0.0], [0.0, 2 * RADIUS + 2e-5]]
        sim = Simulation.from_arrays(position, [RADIUS, RADIUS], kn=2e6, density=DENSITY, dt=1e-6, damping=0.0,
                                     block=[0, 1], joint_rule=JointRule(enabled=True, upper_block=1, kn=1e9, ks=1e9,
                                                                        profile=np.array([[-0.01, 0.0], [0.01, 0.0]])),
                                     velocity=[[0.0, 0.02], [0.0, -0.02]])
        return sim
    flat = pair()
    tilted = pair()
    flat.run(1)
    tilted.run(1)
    tilted.state.joint_rule.profile[:, 1] = [-0.01, 0.01]  # 45 degrees, edited in place
    flat.run(2000)
    tilted.run(2000)
    for sim, normal in ((flat, (0.0, 1.0)), (tilted, (-math.sqrt(0.5), math.sqrt(0.5)))):
        c = sim.state.contacts
        joint = c.kind == 2
        assert joint.sum() == 1
        np.testing.assert_allclose([c.sj_nx[joint][0], c.sj_ny[joint][0]], normal, atol=1e-12)
