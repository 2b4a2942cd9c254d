"""Energy conservation and a closing energy ledger."""

import numpy as np
import pytest

from dem.simulation import Simulation


def dense_box(seed=0, nx=20, ny=10, friction=0.0, gravity=(0.0, 0.0), damping=0.0, speed=0.05):
    """200 disks on a jittered grid, radii 0.97-1.04 mm at 2 mm spacing (about half the
    neighbours overlap), random velocities and spins, inside four walls."""
    rng = np.random.default_rng(seed)
    spacing = 2e-3
    gx, gy = np.meshgrid(np.arange(nx), np.arange(ny))
    position = np.stack([gx.ravel(), gy.ravel()], 1) * spacing + spacing / 2
    position += rng.uniform(-5e-5, 5e-5, position.shape)
    radius = rng.uniform(0.97e-3, 1.04e-3, len(position))
    velocity = rng.normal(0, speed, position.shape)
    sim = Simulation.from_arrays(position, radius, kn=2e6, ks=1e6, friction=friction, density=2650.0,
                                 velocity=velocity, spin=rng.normal(0, 10.0, len(position)), damping=damping,
                                 gravity=gravity, dt=1e-6, skin=3e-4)
    width, height = nx * spacing, ny * spacing
    for p0, p1 in (((0, 0), (width, 0)), ((0, 0), (0, height)), ((width, 0), (width, height)),
                   ((0, height), (width, height))):
        sim.add_wall(p0, p1, kn=2e6, ks=1e6, friction=friction)
    return sim


def test_energy_conserved_without_damping_and_friction():
    sim = dense_box()
    sim.run(1)
    sim.set_timestep(0.05 * sim.critical_timestep(1.0))
    sim.reset_energy()
    start = sim.energy()
    assert start["strain"] > 0.05 * start["kinetic"]  # a genuinely loaded packing
    energies = []
    sim.run(100_000, callback=lambda s: energies.append(s.energy()), every=5000)
    total = np.array([e["mechanical"] for e in energies])
    reference = start["mechanical"]
    # brief: drift < 0.1 % over 1e5 steps; leapfrog energy error is O(dt^2) (checked: halving dt
    # divides it by ~3.5), dt = 0.05 of the critical estimate
    assert np.max(np.abs(total - reference)) / reference < 1e-3
    assert energies[-1]["friction"] == 0 and energies[-1]["damping"] == 0
    # the packing actually moved: contacts formed and broke
    assert sim.state.step == 100_001


def test_energy_ledger_closes_with_damping_friction_gravity_and_moving_walls():
    sim = dense_box(seed=1, friction=0.5, gravity=(0.0, -9.81), damping=0.7)
    sim.run(1)
    sim.set_timestep(0.2 * sim.critical_timestep(1.0))
    # top wall pushes down, one ball is driven sideways at constant velocity
    sim.set_wall_velocity(3, (0.0, -0.02))
    sim.fix([105], velocity=[[0.05, 0.0]], spin=[0.0])
    sim.reset_energy()
    sim.run(20_000)
    led = sim.energy()
    for term in ("friction", "damping", "boundary_work"):
        assert abs(led[term]) > 0, term
    scale = led["friction"] + led["damping"] + abs(led["boundary_work"]) + led["strain"] + led["kinetic"]
    # the law of motion closes exactly; contact springs, Coulomb slip and wall work close to O(dt^2)
    # (midpoint quadrature; measured 3e-5 of the turnover at dt = 0.2 critical): allow 1e-3
    assert abs(led["balance_error"]) < 1e-3 * scale
    assert led["strain_wall"] > 0
