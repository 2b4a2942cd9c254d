"""Law of motion (central difference / leapfrog) and the many-step run kernel.

Scheme (physics.md §4.1), per degree of freedom (x, y, rotation)::

    F      = sum of contact and wall forces + m g          (unbalanced force)
    F_d    = -alpha |F| sign(v)                            (PFC local damping, §4.2)
    v(t + dt/2) = v(t - dt/2) + (F + F_d) / m_inertial dt
    x(t + dt)   = x(t) + v(t + dt/2) dt

Fixed DOFs move with their prescribed velocity / spin; the constraint
reaction ``m (v_p - v) / dt - F`` and its work are recorded (boundary work).
Gravity acts on the physical mass, inertia uses ``inertial_mass`` (density
scaling, §4.4). Energy terms use the mid-step velocity ``(v_old + v_new)/2``,
for which ``1/2 m (v_new² - v_old²) = (F + F_d) (v_old + v_new)/2 dt``
holds exactly, so the ledger of :mod:`dem.energy` closes up to the
contact-force quadrature.

References
----------
Cundall, P.A. & Strack, O.D.L. (1979). Géotechnique 29(1):47-65.
Potyondy, D.O. & Cundall, P.A. (2004). Int. J. Rock Mech. Min. Sci. 41:1329-1364, section 2.
"""

from __future__ import annotations

from numba import njit, prange

from .forces import contact_pass, wall_pass
from .state import CF_FORCE_X, CF_FORCE_Y, CF_MOMENT_B

STATUS_DONE = 0
STATUS_REBUILD = 1
STATUS_UNSTABLE = 2


@njit(cache=True, inline="always", error_model="numpy")
def _sign(value):
    if value > 0.0:
        return 1.0
    if value < 0.0:
        return -1.0
    return 0.0


@njit(cache=True, parallel=True, boundscheck=False, error_model="numpy")
def gather_and_integrate(B, contact_force_x, contact_force_y, contact_moment_b, j_start, j_list,
                         reference_position, P):
    """Add the B-side contact actions (CSR order) to each ball and advance it one step.

    Returns ``(unstable_count, moved_count)``: balls whose step was not finite or
    longer than ``max_step_fraction`` of their radius, and balls that moved more
    than half the Verlet skin since the last neighbour build.
    """
    # Numba (0.68) loses writes made through named-tuple attributes inside prange loops:
    # unpack every array into a plain local first.
    b_boundary_work = B.boundary_work
    b_damping_work = B.damping_work
    b_fixed = B.fixed
    b_force = B.force
    b_inertial_inertia = B.inertial_inertia
    b_inertial_mass = B.inertial_mass
    b_mass = B.mass
    b_moment = B.moment
    b_position = B.position
    b_prescribed_spin = B.prescribed_spin
    b_prescribed_velocity = B.prescribed_velocity
    b_radius = B.radius
    b_rotation = B.rotation
    b_spin = B.spin
    b_velocity = B.velocity
    c_force_x = contact_force_x
    c_force_y = contact_force_y
    c_moment_b = contact_moment_b
    p_damping = P.damping
    p_dt = P.dt
    p_gravity_x = P.gravity_x
    p_gravity_y = P.gravity_y
    p_half_skin2 = P.half_skin2
    p_max_step_fraction = P.max_step_fraction

    n = b_radius.shape[0]
    dt = p_dt
    alpha = p_damping
    gx = p_gravity_x
    gy = p_gravity_y
    half_skin2 = p_half_skin2
    step_fraction2 = p_max_step_fraction * p_max_step_fraction
    track_energy = P.track_energy
    unstable = 0
    moved = 0
    for b in prange(n):
        fx = b_force[b, 0]
        fy = b_force[b, 1]
        m = b_moment[b]
        for p in range(j_start[b], j_start[b + 1]):
            k = j_list[p]
            fx += c_force_x[k]
            fy += c_force_y[k]
            m += c_moment_b[k]
        b_force[b, 0] = fx
        b_force[b, 1] = fy
        b_moment[b] = m
        mass = b_mass[b]
        fx += mass * gx
        fy += mass * gy
        inertial_mass = b_inertial_mass[b]
        damping_work = 0.0
        boundary_work = 0.0
        # x
        v_old = b_velocity[b, 0]
        if b_fixed[b, 0]:
            v_new = b_prescribed_velocity[b, 0]
            boundary_work += (inertial_mass * (v_new - v_old) / dt - fx) * 0.5 * (v_old + v_new) * dt
        else:
            damp = -alpha * abs(fx) * _sign(v_old)
            v_new = v_old + (fx + damp) / inertial_mass * dt
            damping_work += damp * 0.5 * (v_old + v_new) * dt
        b_velocity[b, 0] = v_new
        step_x = v_new * dt
        # y
        v_old = b_velocity[b, 1]
        if b_fixed[b, 1]:
            v_new = b_prescribed_velocity[b, 1]
            boundary_work += (inertial_mass * (v_new - v_old) / dt - fy) * 0.5 * (v_old + v_new) * dt
        else:
            damp = -alpha * abs(fy) * _sign(v_old)
            v_new = v_old + (fy + damp) / inertial_mass * dt
            damping_work += damp * 0.5 * (v_old + v_new) * dt
        b_velocity[b, 1] = v_new
        step_y = v_new * dt
        # rotation
        inertia = b_inertial_inertia[b]
        w_old = b_spin[b]
        if b_fixed[b, 2]:
            w_new = b_prescribed_spin[b]
            boundary_work += (inertia * (w_new - w_old) / dt - m) * 0.5 * (w_old + w_new) * dt
        else:
            damp = -alpha * abs(m) * _sign(w_old)
            w_new = w_old + (m + damp) / inertia * dt
            damping_work += damp * 0.5 * (w_old + w_new) * dt
        b_spin[b] = w_new
        b_rotation[b] += w_new * dt
        if track_energy:
            b_damping_work[b] += damping_work
            b_boundary_work[b] += boundary_work
        x = b_position[b, 0] + step_x
        y = b_position[b, 1] + step_y
        b_position[b, 0] = x
        b_position[b, 1] = y
        r = b_radius[b]
        step2 = step_x * step_x + step_y * step_y
        if not (step2 <= step_fraction2 * r * r) or not (abs(w_new) < 1e300):
            unstable += 1
        ex = x - reference_position[b, 0]
        ey = y - reference_position[b, 1]
        if ex * ex + ey * ey > half_skin2:
            moved += 1
    return unstable, moved


@njit(cache=True, error_model="numpy")
def first_unstable_ball(B, P):
    """Index of the first ball whose last step failed the guard of
    :func:`gather_and_integrate` (-1 if none)."""
    fraction2 = P.max_step_fraction * P.max_step_fraction
    for b in range(B.radius.shape[0]):
        sx = B.velocity[b, 0] * P.dt
        sy = B.velocity[b, 1] * P.dt
        r = B.radius[b]
        if not (sx * sx + sy * sy <= fraction2 * r * r) or not (abs(B.spin[b]) < 1e300):
            return b
    return -1


@njit(cache=True, error_model="numpy")
def advance(steps, B, W, contact_j, F, I, WC, i_start, j_start, j_list, wc_start, reference_position, P, clock):
    """Run up to ``steps`` cycles without leaving compiled code.

    Cycle: contact forces from x(t), v(t - dt/2) -> wall reactions, wall motion ->
    gather + law of motion -> time += dt. Stops early after a step that needs a
    neighbour rebuild or failed the instability guard.

    Returns
    -------
    done : int
        Steps completed.
    status : int
        STATUS_DONE, STATUS_REBUILD or STATUS_UNSTABLE.
    ball : int
        First unstable ball (STATUS_UNSTABLE) else -1.
    """
    for s in range(steps):
        contact_pass(B, W, contact_j, F, I, WC, i_start, wc_start, P)
        wall_moved2 = wall_pass(W, WC, P.dt)
        unstable, moved = gather_and_integrate(B, F[CF_FORCE_X], F[CF_FORCE_Y], F[CF_MOMENT_B], j_start, j_list,
                                               reference_position, P)
        clock[0] += P.dt
        if unstable > 0:
            return s + 1, STATUS_UNSTABLE, first_unstable_ball(B, P)
        if moved > 0 or wall_moved2 > P.half_skin2:
            return s + 1, STATUS_REBUILD, -1
    return steps, STATUS_DONE, -1
