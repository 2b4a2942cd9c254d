"""What a contact law declares about itself: :class:`ContactLaw`.

Each law module (:mod:`dem.laws.linear`, :mod:`dem.laws.parallel_bond`,
:mod:`dem.laws.smooth_joint`) ends with one ``LAW = ContactLaw(...)`` that
lists its per-contact fields and the hooks through which the rest of the
engine (state layout, energy ledger, timestep, neighbour rebuild, crack log,
observables) sees it. :mod:`dem.laws.registry` collects them; no other module
names a law's fields.

Every hook receives the :class:`dem.state.Contacts` block (or its kernel
view) and ``rows``, a boolean mask of the rows on which the law acts (the rows
of its own kind and of every kind that lists it in ``parts``).
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import numpy as np

F8 = np.float64
I1 = np.int8
I4 = np.int32


@dataclasses.dataclass(frozen=True)
class ContactLaw:
    """Declaration of one contact law.

    Attributes
    ----------
    name : str
        Kind name (``KIND_NAMES`` of the registry); the kind number is the law's
        position in :data:`dem.laws.registry.LAWS`.
    fields : dict
        Per-contact fields the law owns: ``name -> (dtype, default)``; dtype
        float64 or int8. They become columns of :class:`dem.state.Contacts`
        (saved, loaded and merged on neighbour rebuilds with all the others).
    written : tuple of str
        Every contact field the law's branch of
        :func:`dem.laws.dispatch.update_contact` can write (breakage included):
        the one-thread sweep of :mod:`dem.wavefront` saves them before it runs
        and puts them back when it redoes its steps.
    parts : tuple of str
        Names of other laws that also act on this kind's rows (a bonded contact
        is a linear contact plus a parallel bond: ``("linear",)``); their hooks
        then see these rows too.
    strain_term : str or None
        Key of the law's elastic energy in :func:`dem.energy.energy_ledger`.
    strain_energy : callable or None
        ``strain_energy(C, rows, thickness) -> float`` (J), the sum over the
        rows in row order; ``C`` is the kernel view of the contacts.
    stiffness : callable or None
        ``stiffness(c, rows, touching, arm_a, arm_b, thickness) -> (tran, rot_a,
        rot_b)``: per-row translational (N/m) and rotational (N·m/rad) stiffness
        it adds to the two balls for the timestep estimate, zero off ``rows``.
    persistent : callable or None
        ``persistent(c, rows) -> mask``: rows kept by a neighbour rebuild however
        far apart the balls are (intact bonds, joints).
    bond_state : tuple or None
        ``(field, intact)``: the int8 field that holds the state of the law's
        bond and its value while the bond can still break; the engine reserves
        room in the crack log for every row of the law's kind in that state.
        None: nothing to break.
    kind_after_break : str or None
        Name of the kind a row becomes when its bond breaks (a broken parallel
        bond is linear); None when it keeps its kind.
    cracks : callable or None
        ``cracks(c, rows, thickness) -> (rows, direction, length, mode, source)``
        for :func:`dem.observables.crack_list`: the broken bonds still in the
        contact list (row indices), their unit crack direction ((m, 2), or None:
        along the contact plane), crack length (m), mode (1 tension, 2 shear) and
        the name reported as their ``source``.
    normal : callable or None
        ``normal(c, rows) -> (m, 2)``: the A -> B unit normals that
        :func:`dem.observables.contact_forces` reports for contact rows ``rows``
        (row indices), for a law whose frame is not the centre line.
    """

    name: str
    fields: dict
    written: tuple
    parts: tuple = ()
    strain_term: str | None = None
    strain_energy: Callable | None = None
    stiffness: Callable | None = None
    persistent: Callable | None = None
    bond_state: tuple | None = None
    kind_after_break: str | None = None
    cracks: Callable | None = None
    normal: Callable | None = None
