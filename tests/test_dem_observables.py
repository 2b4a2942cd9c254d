"""Observables against hand-computable configurations.

The lattice tests are exact statics: a square lattice of disks (spacing d)
whose horizontal contacts all carry a compressive force F_x and vertical ones
F_y is in equilibrium under wall stresses p_x = F_x/(d t), p_y = F_y/(d t);
the average stress of any block of whole cells must be exactly
diag(-p_x, -p_y) (tension positive). Tolerance: rtol 1e-12 (floating point).
"""
import math

import numpy as np
import pytest

from dem.errors import DEMInputError
from dem.observables import (
    WALL_CONTACT_KIND,
    average_stress,
    average_stress_from_contacts,
    contact_forces,
    crack_list,
    unbalanced_force_ratio,
    unbalanced_force_ratio_from_arrays,
)

T = 0.5          # disk thickness used throughout (not 1, so the t factor is exercised)


def lattice(n, spacing, fx, fy, with_walls=True):
    """Square lattice n x n; returns positions and contact arrays (point, force on B, a, b)."""
    idx = np.arange(n * n).reshape(n, n)          # idx[row, col]
    cols, rows = np.meshgrid(np.arange(n), np.arange(n))
    position = np.column_stack([cols.ravel() * spacing, rows.ravel() * spacing]).astype(float)
    a, b, point, force = [], [], [], []
    for r in range(n):
        for c in range(n):
            if c + 1 < n:      # horizontal contact, n = +x, compression pushes B along +x
                a.append(idx[r, c]); b.append(idx[r, c + 1])
                point.append(position[idx[r, c]] + [spacing / 2, 0.0]); force.append([fx, 0.0])
            if r + 1 < n:
                a.append(idx[r, c]); b.append(idx[r + 1, c])
                point.append(position[idx[r, c]] + [0.0, spacing / 2]); force.append([0.0, fy])
    if with_walls:             # wall on side A, ball on side B, force pushes the ball inwards
        for k in range(n):
            for ball, offset, f in [(idx[k, 0], [-spacing / 2, 0.0], [fx, 0.0]),
                                    (idx[k, n - 1], [spacing / 2, 0.0], [-fx, 0.0]),
                                    (idx[0, k], [0.0, -spacing / 2], [0.0, fy]),
                                    (idx[n - 1, k], [0.0, spacing / 2], [0.0, -fy])]:
                a.append(-1); b.append(ball); point.append(position[ball] + offset); force.append(f)
    return position, np.array(point), np.array(force, dtype=float), np.array(a), np.array(b)


@pytest.mark.parametrize("with_walls, cells", [(True, (0, 6)), (False, (1, 5)), (False, (2, 4))])
def test_lattice_average_stress_equals_applied_wall_stress(with_walls, cells):
    spacing, fx, fy = 1.9e-3, 3.0e3, 1.2e3
    position, point, force, a, b = lattice(6, spacing, fx, fy, with_walls)
    lo, hi = cells
    box = ((lo - 0.5) * spacing, (hi - 0.5) * spacing, (lo - 0.5) * spacing, (hi - 0.5) * spacing)
    stress = average_stress_from_contacts(position, point, force, a, b, box=box, thickness=T)
    expected = np.diag([-fx / (spacing * T), -fy / (spacing * T)])
    np.testing.assert_allclose(stress, expected, rtol=1e-12, atol=1e-12 * abs(expected).max())


def test_average_stress_is_rotation_covariant():
    spacing, fx, fy = 2e-3, 2.0e3, 5.0e2
    position, point, force, a, b = lattice(5, spacing, fx, fy)
    angle = math.radians(33.0)
    rot = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    radius = 10 * spacing
    base = average_stress_from_contacts(position, point, force, a, b, circle=(0.0, 0.0, radius),
                                        thickness=T)
    rotated = average_stress_from_contacts(position @ rot.T, point @ rot.T, force @ rot.T, a, b,
                                           circle=(0.0, 0.0, radius), thickness=T)
    np.testing.assert_allclose(rotated, rot @ base @ rot.T, rtol=1e-12, atol=1e-9 * abs(base).max())


def test_pairs_inside_region_reduce_to_branch_vector_form():
    rng = np.random.default_rng(1)
    position = rng.uniform(0, 1, size=(30, 2))
    a = rng.integers(0, 30, size=50)
    b = (a + rng.integers(1, 30, size=50)) % 30
    point = 0.5 * (position[a] + position[b]) + rng.normal(0, 0.01, size=(50, 2))
    force = rng.normal(0, 1, size=(50, 2))
    stress = average_stress_from_contacts(position, point, force, a, b, box=(-1, 2, -1, 2), thickness=T)
    branch = position[b] - position[a]
    expected = -(force.T @ branch) / (9.0 * T)
    np.testing.assert_allclose(stress, expected, rtol=1e-12)


def test_average_stress_rejects_bad_region_and_shapes():
    position, point, force, a, b = lattice(3, 1.0, 1.0, 1.0)
    with pytest.raises(DEMInputError, match="exactly one"):
        average_stress_from_contacts(position, point, force, a, b)
    with pytest.raises(DEMInputError, match="xmax > xmin"):
        average_stress_from_contacts(position, point, force, a, b, box=(1, 0, 0, 1))
    with pytest.raises(DEMInputError, match="radius > 0"):
        average_stress_from_contacts(position, point, force, a, b, circle=(0, 0, -1))
    with pytest.raises(DEMInputError, match="shape"):
        average_stress_from_contacts(position, point, force[:-1], a, b, box=(0, 1, 0, 1))
    with pytest.raises(DEMInputError, match="indices"):
        average_stress_from_contacts(position, point, force, a, b + 100, box=(0, 1, 0, 1))


def test_unbalanced_ratio_arrays():
    contact = np.array([[3.0, 4.0], [0.0, 10.0]])          # mean |F| = 7.5
    unbalanced = np.array([[0.3, 0.4], [100.0, 0.0], [0.0, 1.5]])
    free = np.array([True, False, True])                 # fixed ball's reaction excluded
    assert unbalanced_force_ratio_from_arrays(unbalanced, contact, free) == pytest.approx(1.0 / 7.5, rel=1e-14)
    assert math.isnan(unbalanced_force_ratio_from_arrays(unbalanced, np.zeros((0, 2)), free))


# ---- state-level functions on hand-built states (dem.state containers only) ----

state_module = pytest.importorskip("dem.state")


def _two_ball_state(kind, upper_is_b=1):
    s = state_module
    balls = s.Balls.empty(2)
    balls.position[:] = [[0.0, 0.0], [math.cos(math.radians(30)) * 1.9e-3, math.sin(math.radians(30)) * 1.9e-3]]
    balls.radius[:] = 1e-3
    balls.mass[:] = 1.0
    contacts = s.Contacts.empty(1)
    contacts.i[0], contacts.j[0] = 0, 1
    contacts.kind[0] = kind
    contacts.active[0] = 1
    walls = s.Walls.empty(0)
    wall_contacts = s.WallContacts.empty(0)
    neighbours = s.Neighbours(np.zeros(3, np.int64), np.zeros(3, np.int64), np.zeros(0, np.int64),
                              np.zeros(3, np.int64), balls.position.copy())
    params = s.Parameters(thickness=T)
    return s.State(balls, walls, contacts, wall_contacts, neighbours, params)


def test_contact_forces_frames_linear_and_smooth_joint():
    st = _two_ball_state(kind=0)
    n = st.balls.position[1] / np.linalg.norm(st.balls.position[1])
    tangent = np.array([-n[1], n[0]])
    st.contacts.force_x[0], st.contacts.force_y[0] = 5.0 * n + 2.0 * tangent
    ds = contact_forces(st)
    assert ds.sizes["contact"] == 1
    assert float(ds.normal_force[0]) == pytest.approx(5.0, rel=1e-12)
    assert float(ds.shear_force[0]) == pytest.approx(2.0, rel=1e-12)
    # contact point: middle of the overlap, x_A + (R_A - delta/2) n with delta = 0.1 mm
    np.testing.assert_allclose([float(ds.x[0]), float(ds.y[0])], 0.95e-3 * n, rtol=1e-12)
    assert ds.normal_force.attrs["units"] == "N" and ds.x.attrs["units"] == "m"

    # smooth joint, horizontal joint, ball A is surface 2: normal towards B is -n_j
    st = _two_ball_state(kind=2, upper_is_b=0)
    st.contacts.sj_upper_is_b[0] = 0
    st.contacts.sj_nx[0], st.contacts.sj_ny[0] = 0.0, 1.0
    st.contacts.force_x[0], st.contacts.force_y[0] = 0.7, -4.0     # force on B (lower block)
    ds = contact_forces(st)
    assert (float(ds.normal_x[0]), float(ds.normal_y[0])) == (0.0, -1.0)
    assert float(ds.normal_force[0]) == pytest.approx(4.0, rel=1e-12)      # compression
    assert float(ds.shear_force[0]) == pytest.approx(0.7, rel=1e-12)       # along (1, 0)


def test_inactive_contacts_are_not_listed():
    st = _two_ball_state(kind=0)
    st.contacts.active[0] = 0
    assert contact_forces(st).sizes["contact"] == 0


def test_state_average_stress_and_unbalanced_ratio_of_balanced_pair():
    # Two balls pressed together by equal and opposite wall-like forces would
    # need walls; instead check a pair whose contact force is balanced by
    # fixing both balls: ratio is 0 for no free balls, and the stress equals
    # the branch-vector value.
    st = _two_ball_state(kind=0)
    n = st.balls.position[1] / np.linalg.norm(st.balls.position[1])
    st.contacts.force_x[0], st.contacts.force_y[0] = 10.0 * n
    stress = average_stress(st, box=(-1e-2, 1e-2, -1e-2, 1e-2))
    branch = st.balls.position[1] - st.balls.position[0]
    expected = -np.outer(10.0 * n, branch) / (4e-4 * T)
    np.testing.assert_allclose(stress, expected, rtol=1e-12)
    assert stress[0, 0] < 0 and stress[1, 1] < 0            # compression negative
    # both balls free: each carries the full contact force unbalanced -> ratio 1
    assert unbalanced_force_ratio(st) == pytest.approx(1.0, rel=1e-12)
    st.balls.fixed[:, :2] = True
    assert unbalanced_force_ratio(st) == 0.0


def test_crack_list_from_broken_bond_and_joint():
    st = _two_ball_state(kind=0)
    st.contacts.pb_state[0] = 2
    st.contacts.pb_radius[0] = 0.8e-3
    cracks = crack_list(st)
    assert cracks.sizes["crack"] == 1
    assert int(cracks["mode"][0]) == 2 and str(cracks["source"].values[0]) == "parallel_bond"
    assert float(cracks["length"][0]) == pytest.approx(1.6e-3, rel=1e-12)
    n = st.balls.position[1] / np.linalg.norm(st.balls.position[1])
    assert float(cracks.direction_x[0]) * n[0] + float(cracks.direction_y[0]) * n[1] == pytest.approx(0.0, abs=1e-14)

    st = _two_ball_state(kind=2)
    st.contacts.sj_state[0] = 2                      # broken in tension -> mode 1
    st.contacts.sj_nx[0], st.contacts.sj_ny[0] = -0.6, 0.8
    st.contacts.sj_area[0] = 2e-3 * T
    cracks = crack_list(st)
    assert int(cracks["mode"][0]) == 1 and str(cracks["source"].values[0]) == "smooth_joint"
    assert (float(cracks.direction_x[0]), float(cracks.direction_y[0])) == pytest.approx((0.8, 0.6))
    assert float(cracks["length"][0]) == pytest.approx(2e-3, rel=1e-12)


def test_wall_contacts_listed_with_wall_kind():
    st = _two_ball_state(kind=0)
    wc = state_module.WallContacts.empty(1)
    wc.ball[0], wc.wall[0], wc.active[0] = 1, 0, 1
    wc.point_x[0], wc.point_y[0] = st.balls.position[1] + [0.0, 0.95e-3]
    wc.force_x[0], wc.force_y[0] = 0.0, -3.0
    st.wall_contacts = wc
    ds = contact_forces(st)
    assert ds.sizes["contact"] == 2
    assert int(ds.kind[1]) == WALL_CONTACT_KIND and bool(ds.is_wall[1])
    assert float(ds.normal_y[1]) == pytest.approx(-1.0) and float(ds.normal_force[1]) == pytest.approx(3.0)


# ---- engine-level: square lattice compressed between four walls ----

def test_engine_lattice_average_stress_equals_wall_stress():
    """6 x 6 square lattice of touching disks between four walls, walls moved in by
    different amounts (biaxial), then held until static. In static equilibrium the
    average stress over the wall-bounded box equals the wall tractions,
    sigma_xx = -F_x,wall / (H t), sigma_yy = -F_y,wall / (W t), except that a wall contact
    point lies in the middle of the wall overlap delta_w, i.e. delta_w/2 outside the wall
    line on each side, so the lever arms span W + delta_w: the exact static value is
    sigma_xx = -F_x,wall (1 + delta_w/W) / (H t) (here delta_w/W = 2.4e-5), checked at
    rtol 1e-6 (equilibrium reached to an unbalanced-force ratio < 1e-10)."""
    pytest.importorskip("dem.simulation")
    import numba

    from dem.simulation import Simulation

    old_threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        n, radius, k_ball = 6, 1e-3, 2e9
        cols, rows = np.meshgrid(np.arange(n), np.arange(n))
        position = np.column_stack([cols.ravel(), rows.ravel()]).astype(float) * 2 * radius
        sim = Simulation.from_arrays(position, np.full(n * n, radius), kn=k_ball, ks=k_ball, friction=0.5,
                                     density=2630.0, damping=0.7, thickness=T)
        lo, hi = -radius, (2 * n - 1) * radius
        span = (lo - 2 * radius, hi + 2 * radius)
        walls = [sim.add_wall((lo, span[0]), (lo, span[1]), kn=k_ball),     # left
                 sim.add_wall((hi, span[0]), (hi, span[1]), kn=k_ball),     # right
                 sim.add_wall((span[0], lo), (span[1], lo), kn=k_ball),     # bottom
                 sim.add_wall((span[0], hi), (span[1], hi), kn=k_ball)]     # top
        # the critical-step estimate before compression sees no touching contact; with
        # four contacts per ball the stable step is ~sqrt(2) smaller, hence safety 0.4
        dt = sim.set_timestep(safety=0.4)
        steps_in = 2000
        vx, vy = 1e-6 / (steps_in * dt), 0.4e-6 / (steps_in * dt)        # 1 um and 0.4 um per side
        for wall, velocity in zip(walls, [(vx, 0), (-vx, 0), (0, vy), (0, -vy)]):
            sim.set_wall_velocity(wall, velocity)
        sim.run(steps_in)
        for wall in walls:
            sim.set_wall_velocity(wall, (0.0, 0.0))
        assert sim.cycle_until(1e-10, max_steps=60000, check_every=500)

        w = sim.state.walls
        x_left, x_right = w.p0[walls[0], 0], w.p0[walls[1], 0]
        y_bottom, y_top = w.p0[walls[2], 1], w.p0[walls[3], 1]
        width, height = x_right - x_left, y_top - y_bottom
        force = sim.wall_forces()
        wall_sigma_xx = -0.5 * (force[walls[1], 0] - force[walls[0], 0]) / (height * T)
        wall_sigma_yy = -0.5 * (force[walls[3], 1] - force[walls[2], 1]) / (width * T)
        assert wall_sigma_xx < 0 and wall_sigma_yy < 0 and abs(wall_sigma_xx) > 2 * abs(wall_sigma_yy)

        # wall overlaps: n balls per wall share its force; contact stiffness = series(k, k) = k/2
        overlap_x = abs(force[walls[1], 0]) / n / (k_ball / 2)
        overlap_y = abs(force[walls[3], 1]) / n / (k_ball / 2)
        stress = average_stress(sim, box=(x_left, x_right, y_bottom, y_top))
        assert stress[0, 0] == pytest.approx(wall_sigma_xx * (1 + overlap_x / width), rel=1e-6)
        assert stress[1, 1] == pytest.approx(wall_sigma_yy * (1 + overlap_y / height), rel=1e-6)
        assert stress[0, 0] == pytest.approx(wall_sigma_xx, rel=1e-4)
        assert abs(stress[0, 1]) < 1e-8 * abs(wall_sigma_xx) and abs(stress[1, 0]) < 1e-8 * abs(wall_sigma_xx)
        assert unbalanced_force_ratio(sim) < 1e-9
    finally:
        numba.set_num_threads(old_threads)
