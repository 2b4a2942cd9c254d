"""Contact kinds and the one dispatcher that maps a kind to its law.

Kinds
-----
LINEAR = 0
    Linear spring with Coulomb slip (:mod:`dem.laws.linear`).
BONDED = 1
    Linear contact plus a parallel bond in parallel
    (:mod:`dem.laws.parallel_bond`). When the bond breaks the contact becomes
    LINEAR and keeps its linear state (forces, activity).
SMOOTH_JOINT = 2
    Smooth joint in a frame fixed in space (:mod:`dem.laws.smooth_joint`),
    small-strain: never deleted.

How to add a contact law
------------------------
1. Write ``dem/laws/<law>.py`` with a pure scalar ``@njit(cache=True)``
   update function (increments and old state in, new state and energy terms
   out), tested on its own.
2. Register it here: a new kind constant (next integer), its name in
   :data:`KIND_NAMES`, and one ``elif kind == NEW:`` branch in
   :func:`update_contact` that reads the contact's fields, calls the law and
   writes the fields back. Per-contact fields the law needs are added to
   :class:`dem.state.Contacts.SPEC` (name, dtype, default); saving, loading
   and neighbour-rebuild merging pick them up automatically. If the law
   persists across separation (like bonds), add it to :func:`is_persistent`.

The dispatcher is called by :func:`dem.forces.contact_pass` for every contact
row with the pair geometry already computed; it returns the total force on B
and the moments about both centres, so the gather and integrator never see
the kind.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .linear import linear_strain_energy, linear_update
from .parallel_bond import parallel_bond_update
from .smooth_joint import smooth_joint_update

LINEAR = 0
BONDED = 1
SMOOTH_JOINT = 2
KIND_NAMES = {LINEAR: "linear", BONDED: "bonded", SMOOTH_JOINT: "smooth_joint"}


def is_persistent(kind: np.ndarray, pb_state: np.ndarray) -> np.ndarray:
    """Rows that survive a neighbour rebuild whatever the distance: intact bonds
    and smooth joints (small-strain mode)."""
    return ((kind == BONDED) & (pb_state == 0)) | (kind == SMOOTH_JOINT)


@njit(cache=True)
def bond_strain_energy(pb_kn, pb_ks, pb_radius, thickness, fn, fs, moment):
    """Elastic energy of a parallel bond with forces fn, fs and moment (J)."""
    area = 2.0 * pb_radius * thickness
    inertia = 2.0 * pb_radius ** 3 * thickness / 3.0
    energy = 0.0
    if pb_kn > 0.0 and area > 0.0:
        energy += 0.5 * fn * fn / (pb_kn * area) + 0.5 * moment * moment / (pb_kn * inertia)
    if pb_ks > 0.0 and area > 0.0:
        energy += 0.5 * fs * fs / (pb_ks * area)
    return energy


@njit(cache=True)
def update_contact(k, C, kind, touching, nx, ny, overlap, arm_a, arm_b, d_un, d_us, d_theta,
                   thickness):
    """Update contact row ``k`` of the contact arrays ``C`` and return its action.

    Parameters
    ----------
    k : int
        Row index.
    C : Contacts kernel view (named tuple of arrays)
    kind : int
        ``C.kind[k]``.
    touching : bool
        Overlap > 0.
    nx, ny : float
        Unit normal A -> B.
    overlap : float
        ``R_A + R_B - d`` (m), negative for a gap.
    arm_a, arm_b : float
        Distances from the centres of A and B to the contact point along the
        centre line (``x_c = x_A + arm_a n = x_B - arm_b n``).
    d_un, d_us, d_theta : float
        Relative displacement increments of B wrt A at the contact point over
        the last step (physics.md §0.2).
    thickness : float
        Disk thickness t (m).

    Returns
    -------
    fx, fy : float
        Total force on B (A receives the negative).
    moment_a, moment_b : float
        Total moments about the centres of A and B.

    References
    ----------
    Potyondy & Cundall (2004), section 2; Mas Ivars et al. (2011).
    """
    tx = -ny
    ty = nx
    fx = 0.0
    fy = 0.0
    contact_moment = 0.0
    if kind == SMOOTH_JOINT:
        upper_is_b = C.sj_upper_is_b[k] == 1
        # displacement increment of the surface-2 ball wrt the surface-1 ball
        sign = 1.0 if upper_is_b else -1.0
        ddx = sign * (d_un * nx + d_us * tx)
        ddy = sign * (d_un * ny + d_us * ty)
        jnx = C.sj_nx[k]
        jny = C.sj_ny[k]
        fn, fs, un, us, state, slip = smooth_joint_update(
            jnx, jny, ddx, ddy, C.sj_fn[k], C.sj_fs[k], C.sj_un[k], C.sj_us[k], C.sj_kn[k],
            C.sj_ks[k], C.sj_area[k], C.sj_friction[k], C.sj_tan_dilation[k], C.sj_state[k],
            C.sj_tensile[k], C.sj_cohesion[k], C.sj_tan_bond_friction[k])
        if C.sj_state[k] == 1 and state != 1:
            C.breakage_energy[k] += 0.5 * C.sj_fn[k] ** 2 / (C.sj_kn[k] * C.sj_area[k]) + \
                0.5 * C.sj_fs[k] ** 2 / (C.sj_ks[k] * C.sj_area[k])
        C.sj_fn[k] = fn
        C.sj_fs[k] = fs
        C.sj_un[k] = un
        C.sj_us[k] = us
        C.sj_state[k] = state
        C.slip_work[k] += slip
        # force on surface 2 = fn n_j + fs t_j with t_j = (n_y, -n_x)
        gx = fn * jnx + fs * jny
        gy = fn * jny - fs * jnx
        fx = sign * gx
        fy = sign * gy
    else:
        # linear part (LINEAR and BONDED)
        if touching:
            forming = C.active[k] == 0
            fn, fs, slip = linear_update(C.kn[k], C.ks[k], C.friction[k], overlap, d_un, d_us,
                                         C.fn[k], C.fs[k], C.normal_mode[k], forming)
            C.fn[k] = fn
            C.fs[k] = fs
            C.active[k] = 1
            C.un[k] += d_un
            C.us[k] += d_us
            if slip != 0.0:
                C.slip_work[k] += slip
            fx = fn * nx + fs * tx
            fy = fn * ny + fs * ty
        elif C.active[k] != 0:
            C.fn[k] = 0.0
            C.fs[k] = 0.0
            C.active[k] = 0
            C.un[k] = 0.0
            C.us[k] = 0.0
        if kind == BONDED:
            old_fn = C.pb_fn[k]
            old_fs = C.pb_fs[k]
            old_m = C.pb_moment[k]
            bfn, bfs, bm, state, _energy = parallel_bond_update(
                C.pb_kn[k], C.pb_ks[k], C.pb_radius[k], thickness, d_un, d_us, d_theta,
                old_fn, old_fs, old_m, C.pb_tensile[k], C.pb_shear[k])
            C.pb_fn[k] = bfn
            C.pb_fs[k] = bfs
            C.pb_moment[k] = bm
            if state != 0:
                C.pb_state[k] = state
                C.kind[k] = LINEAR
                C.breakage_energy[k] += bond_strain_energy(C.pb_kn[k], C.pb_ks[k], C.pb_radius[k],
                                                           thickness, old_fn, old_fs, old_m)
            fx += bfn * nx + bfs * tx
            fy += bfn * ny + bfs * ty
            contact_moment = bm
    # lever arms: r_A = arm_a n, r_B = -arm_b n; r x F = (r n) x F = r (F . t_hat)
    f_t = fx * tx + fy * ty
    moment_b = -arm_b * f_t + contact_moment
    moment_a = -arm_a * f_t - contact_moment
    return fx, fy, moment_a, moment_b


@njit(cache=True)
def contact_strain_energy(k, C, thickness):
    """Elastic energy stored in contact row ``k`` (linear + bond + smooth joint), J."""
    kind = C.kind[k]
    if kind == SMOOTH_JOINT:
        area = C.sj_area[k]
        energy = 0.0
        if C.sj_kn[k] > 0.0 and area > 0.0:
            energy += 0.5 * C.sj_fn[k] ** 2 / (C.sj_kn[k] * area)
        if C.sj_ks[k] > 0.0 and area > 0.0:
            energy += 0.5 * C.sj_fs[k] ** 2 / (C.sj_ks[k] * area)
        return energy
    energy = linear_strain_energy(C.kn[k], C.ks[k], C.fn[k], C.fs[k])
    if kind == BONDED:
        energy += bond_strain_energy(C.pb_kn[k], C.pb_ks[k], C.pb_radius[k], thickness,
                                     C.pb_fn[k], C.pb_fs[k], C.pb_moment[k])
    return energy

