"""The one place where a contact's kind selects its law: :func:`update_contact`.

:func:`dem.forces.ball_contact_rows` calls it for every contact row with the pair
geometry already computed; it returns the total force on B, the moments about
both centres and the mode of a bond that broke in the update (0 if none; the
kernel records it in the crack log), so the gather and integrator never see the
kind. A new law whose bond can fail returns its failure mode there (1 tension,
2 shear). Adding a law: see :mod:`dem.laws.registry`.
"""

from __future__ import annotations

from numba import njit

from .linear import linear_update
from .parallel_bond import parallel_bond_energy
from .parallel_bond import parallel_bond_update as _parallel_bond_update
from .registry import (BONDED, CF_BREAKAGE_ENERGY, CF_FN, CF_FRICTION, CF_FS, CF_KN, CF_KS, CF_PB_FN, CF_PB_FS,
                       CF_PB_KN, CF_PB_KS, CF_PB_MOMENT, CF_PB_RADIUS, CF_PB_SHEAR, CF_PB_TENSILE, CF_SJ_AREA,
                       CF_SJ_COHESION, CF_SJ_FN, CF_SJ_FRICTION, CF_SJ_FS, CF_SJ_KN, CF_SJ_KS, CF_SJ_NX, CF_SJ_NY,
                       CF_SJ_TAN_BOND_FRICTION, CF_SJ_TAN_DILATION, CF_SJ_TENSILE, CF_SJ_UN, CF_SJ_US, CF_SLIP_WORK,
                       CI_ACTIVE, CI_KIND, CI_NORMAL_MODE, CI_PB_STATE, CI_SJ_STATE, CI_SJ_UPPER_IS_B, LINEAR,
                       SMOOTH_JOINT)
from .smooth_joint import SJ_BONDED
from .smooth_joint import smooth_joint_force_on_surface2 as _smooth_joint_force_on_surface2
from .smooth_joint import smooth_joint_spring_energies as _smooth_joint_spring_energies
from .smooth_joint import smooth_joint_update as _smooth_joint_update

# The laws are plain @njit functions in their own modules; the kernel inlines them at Numba-IR
# level (measured 6 % faster on the bonded benchmark than an LLVM call), from the same Python code.
parallel_bond_update = njit(inline="always")(_parallel_bond_update.py_func)
smooth_joint_update = njit(inline="always")(_smooth_joint_update.py_func)
smooth_joint_force_on_surface2 = njit(inline="always")(_smooth_joint_force_on_surface2.py_func)
smooth_joint_spring_energies = njit(inline="always")(_smooth_joint_spring_energies.py_func)


@njit(cache=True, inline="always", error_model="numpy")
def update_contact(k, kind, touching, nx, ny, overlap, arm_a, arm_b, d_un, d_us, d_theta, thickness, F, I):
    """Update contact row ``k`` of the contact arrays and return its action.

    Parameters
    ----------
    k : int
        Row index.
    kind : int
        ``I[CI_KIND][k]``.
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
        the last step (normal, shear along ``t_hat = (-n_y, n_x)``, rotation).
    thickness : float
        Disk thickness t (m).
    F, I : tuples of arrays
        :meth:`dem.state.Contacts.float_arrays` and :meth:`~dem.state.Contacts.int8_arrays`,
        indexed with the ``CF_*`` / ``CI_*`` constants of :mod:`dem.laws.registry` (plain
        tuples, not the named view: Numba loses writes through named-tuple attributes inside
        ``prange`` loops; the function is inlined into the parallel kernel).

    Returns
    -------
    fx, fy : float
        Total force on B (A receives the negative).
    moment_a, moment_b : float
        Total moments about the centres of A and B.
    broke : int
        0, or the mode of a bond that broke in this update: 1 tension, 2 shear
        (:data:`dem.laws.parallel_bond.BOND_BROKEN_TENSION` / ``BOND_BROKEN_SHEAR``; a
        bonded smooth joint that fails, ``sj_state`` 2 or 3, reports 1 or 2 likewise).

    References
    ----------
    Potyondy & Cundall (2004), section 2; Mas Ivars et al. (2011).
    """
    tx = -ny
    ty = nx
    fx = 0.0
    fy = 0.0
    contact_moment = 0.0
    broke = 0
    if kind == SMOOTH_JOINT:
        upper_is_b = I[CI_SJ_UPPER_IS_B][k] == 1
        # displacement increment of the surface-2 ball wrt the surface-1 ball
        sign = 1.0 if upper_is_b else -1.0
        ddx = sign * (d_un * nx + d_us * tx)
        ddy = sign * (d_un * ny + d_us * ty)
        jnx = F[CF_SJ_NX][k]
        jny = F[CF_SJ_NY][k]
        fn, fs, un, us, state, slip = smooth_joint_update(
            jnx, jny, ddx, ddy, F[CF_SJ_FN][k], F[CF_SJ_FS][k], F[CF_SJ_UN][k], F[CF_SJ_US][k], F[CF_SJ_KN][k],
            F[CF_SJ_KS][k], F[CF_SJ_AREA][k], F[CF_SJ_FRICTION][k], F[CF_SJ_TAN_DILATION][k], I[CI_SJ_STATE][k],
            F[CF_SJ_TENSILE][k], F[CF_SJ_COHESION][k], F[CF_SJ_TAN_BOND_FRICTION][k])
        if I[CI_SJ_STATE][k] == SJ_BONDED and state != SJ_BONDED:
            broke = state - 1
            normal_energy, shear_energy = smooth_joint_spring_energies(
                F[CF_SJ_KN][k], F[CF_SJ_KS][k], F[CF_SJ_AREA][k], F[CF_SJ_FN][k], F[CF_SJ_FS][k])
            F[CF_BREAKAGE_ENERGY][k] += normal_energy + shear_energy
        F[CF_SJ_FN][k] = fn
        F[CF_SJ_FS][k] = fs
        F[CF_SJ_UN][k] = un
        F[CF_SJ_US][k] = us
        I[CI_SJ_STATE][k] = state
        F[CF_SLIP_WORK][k] += slip
        gx, gy = smooth_joint_force_on_surface2(jnx, jny, fn, fs)
        fx = sign * gx
        fy = sign * gy
    else:
        # linear part (LINEAR and BONDED)
        if touching:
            forming = I[CI_ACTIVE][k] == 0
            fn, fs, slip = linear_update(F[CF_KN][k], F[CF_KS][k], F[CF_FRICTION][k], overlap, d_un, d_us,
                                         F[CF_FN][k], F[CF_FS][k], I[CI_NORMAL_MODE][k], forming)
            F[CF_FN][k] = fn
            F[CF_FS][k] = fs
            I[CI_ACTIVE][k] = 1
            if slip != 0.0:
                F[CF_SLIP_WORK][k] += slip
            fx = fn * nx + fs * tx
            fy = fn * ny + fs * ty
        elif I[CI_ACTIVE][k] != 0:
            F[CF_FN][k] = 0.0
            F[CF_FS][k] = 0.0
            I[CI_ACTIVE][k] = 0
        if kind == BONDED:
            old_fn = F[CF_PB_FN][k]
            old_fs = F[CF_PB_FS][k]
            old_m = F[CF_PB_MOMENT][k]
            bfn, bfs, bm, state, _energy = parallel_bond_update(
                F[CF_PB_KN][k], F[CF_PB_KS][k], F[CF_PB_RADIUS][k], thickness, d_un, d_us, d_theta,
                old_fn, old_fs, old_m, F[CF_PB_TENSILE][k], F[CF_PB_SHEAR][k])
            F[CF_PB_FN][k] = bfn
            F[CF_PB_FS][k] = bfs
            F[CF_PB_MOMENT][k] = bm
            if state != 0:
                broke = state
                I[CI_PB_STATE][k] = state
                I[CI_KIND][k] = LINEAR
                F[CF_BREAKAGE_ENERGY][k] += parallel_bond_energy(F[CF_PB_KN][k], F[CF_PB_KS][k], F[CF_PB_RADIUS][k],
                                                                 thickness, old_fn, old_fs, old_m)
            fx += bfn * nx + bfs * tx
            fy += bfn * ny + bfs * ty
            contact_moment = bm
    # lever arms: r_A = arm_a n, r_B = -arm_b n; r x F = (r n) x F = r (F . t_hat)
    f_t = fx * tx + fy * ty
    moment_b = -arm_b * f_t + contact_moment
    moment_a = -arm_a * f_t - contact_moment
    return fx, fy, moment_a, moment_b, broke
