"""The contact laws of the engine, and what follows from them: kinds, the contact
state layout and the per-law questions the engine asks.

Kinds
-----
A kind is the position of its law in :data:`LAWS`:

LINEAR = 0
    Linear spring with Coulomb slip (:mod:`dem.laws.linear`).
BONDED = 1
    Linear contact plus a parallel bond in parallel
    (:mod:`dem.laws.parallel_bond`). When the bond breaks the contact becomes
    LINEAR and keeps its linear state (forces, activity).
SMOOTH_JOINT = 2
    Smooth joint in a frame fixed in space (:mod:`dem.laws.smooth_joint`),
    small-strain: never deleted.

State layout
------------
The columns of :class:`dem.state.Contacts` are :data:`CONTACT_HEAD`, then each
law's ``fields`` in the order of :data:`LAWS`, then :data:`CONTACT_TAIL`
(:data:`CONTACT_SPEC`). The float64 columns in that order are
:data:`CONTACT_FLOAT_FIELDS`, the int8 ones :data:`CONTACT_INT8_FIELDS`; the
kernels receive them as two plain tuples and index them with the constants
``CF_<FIELD>`` / ``CI_<FIELD>`` made here at import (module-level ints, which
Numba compiles in as constants).

How to add a contact law
------------------------
1. Write ``dem/laws/<law>.py``: a pure scalar ``@njit(cache=True)`` update
   function (increments and old state in, new state and energy terms out),
   tested on its own, and at the end ``LAW = ContactLaw(...)``
   (:class:`dem.laws.base.ContactLaw`) with its per-contact fields, the fields
   its update writes and the hooks that apply (strain energy, timestep
   stiffness, persistence, the state of a breakable bond, cracks, reported
   normal). An install function that sets its fields on chosen rows belongs
   there too.
2. Register it: import the module here and append ``<law>.LAW`` to
   :data:`LAWS` (its kind is the next integer, ``KIND_OF["<law>"]``; its fields
   become columns of the contacts with ``CF_<FIELD>`` / ``CI_<FIELD>``
   constants), then in :mod:`dem.laws.dispatch` import those constants from
   here by name, set ``<KIND> = KIND_OF["<law>"]`` and add one
   ``elif kind == <KIND>:`` branch to :func:`dem.laws.dispatch.update_contact`,
   before its final linear branch, that reads the row's fields, calls the law
   and writes them back. ``tests/test_dem_new_law.py`` does exactly this with a
   toy law.
3. Delete ``dem/**/__pycache__``: Numba's cache does not see edits to
   functions inlined from other files, nor changed constants.

Saving, loading, neighbour-rebuild merging, the energy ledger, the timestep
estimate, the crack log and the wavefront sweep's save set then pick the law
up from its declaration.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from . import linear, parallel_bond, smooth_joint
from .base import F8, I1, I4

#: every contact law, in kind order
LAWS = (linear.LAW, parallel_bond.LAW, smooth_joint.LAW)

KIND_NAMES = {kind: law.name for kind, law in enumerate(LAWS)}
#: law name -> kind
KIND_OF = {law.name: kind for kind, law in enumerate(LAWS)}
LINEAR = KIND_OF["linear"]
BONDED = KIND_OF["bonded"]
SMOOTH_JOINT = KIND_OF["smooth_joint"]

#: engine columns before and after the laws' own: the pair, its kind, whether the
#: contact carries force (linear part touching, or a joint formed), and the kernel's outputs
CONTACT_HEAD = {"i": (I4, 0), "j": (I4, 0), "kind": (I1, 0), "active": (I1, 0)}
CONTACT_TAIL = {"force_x": (F8, 0.0), "force_y": (F8, 0.0), "moment_a": (F8, 0.0), "moment_b": (F8, 0.0),
                "slip_work": (F8, 0.0), "breakage_energy": (F8, 0.0)}


def _contact_spec() -> dict:
    spec = dict(CONTACT_HEAD)
    for law in LAWS:
        for name, (dtype, default) in law.fields.items():
            if name in spec:
                raise ImportError(f"dem.laws.registry: contact field {name!r} of law {law.name!r} is declared twice")
            if np.dtype(dtype) not in (np.dtype(F8), np.dtype(I1)):
                raise ImportError(f"dem.laws.registry: field {name!r} of law {law.name!r}: expected float64 or int8")
            spec[name] = (dtype, default)
    for name in CONTACT_TAIL:
        if name in spec:
            raise ImportError(f"dem.laws.registry: contact field {name!r} is an engine column")
    spec.update(CONTACT_TAIL)
    return spec


#: name -> (dtype, default) of every contact column, in storage order
CONTACT_SPEC = _contact_spec()
CONTACT_FLOAT_FIELDS = tuple(name for name, (dtype, _) in CONTACT_SPEC.items() if np.dtype(dtype) == np.float64)
CONTACT_INT8_FIELDS = tuple(name for name, (dtype, _) in CONTACT_SPEC.items() if np.dtype(dtype) == np.int8)
#: the generated index constants, ``CF_<FIELD>`` into the float tuple and ``CI_<FIELD>`` into the int8 tuple
CONTACT_INDEX = {**{"CF_" + name.upper(): index for index, name in enumerate(CONTACT_FLOAT_FIELDS)},
                 **{"CI_" + name.upper(): index for index, name in enumerate(CONTACT_INT8_FIELDS)}}
globals().update(CONTACT_INDEX)

#: ``ACTS_ON[law][kind]``: whether the law acts on rows of the kind (its own, and kinds listing it in ``parts``)
ACTS_ON = np.array([[law is LAWS[kind] or law.name in LAWS[kind].parts for kind in range(len(LAWS))]
                    for law in LAWS], dtype=bool)

#: contact fields the kernel writes for every row
KERNEL_OUTPUT_FIELDS = ("force_x", "force_y", "moment_a", "moment_b", "fn", "fs", "active")
#: per kind, the fields its branch of :func:`dem.laws.dispatch.update_contact` can write
WRITTEN_FIELDS = {kind: tuple(dict.fromkeys(field for law_index, law in enumerate(LAWS) if ACTS_ON[law_index, kind]
                                            for field in law.written))
                  for kind in range(len(LAWS))}

#: ``CRACK_KIND[kind]``: the kind logged for a bond that broke in a row of ``kind`` (after the
#: update: a broken parallel bond is LINEAR by then and is logged as BONDED)
CRACK_KIND = np.arange(len(LAWS), dtype=np.int8)
for _kind, _law in enumerate(LAWS):
    if _law.kind_after_break is not None:
        CRACK_KIND[KIND_OF[_law.kind_after_break]] = _kind
CRACK_KIND.setflags(write=False)


def law_rows(kind: np.ndarray) -> list:
    """Per law of :data:`LAWS`, the boolean mask of the rows of ``kind`` it acts on."""
    return [ACTS_ON[index][kind] for index in range(len(LAWS))]


def is_persistent(contacts) -> np.ndarray:
    """Rows that survive a neighbour rebuild whatever the distance (intact bonds, smooth joints)."""
    keep = np.zeros(len(contacts), dtype=bool)
    for law, rows in zip(LAWS, law_rows(contacts.kind)):
        if law.persistent is not None:
            keep |= law.persistent(contacts, rows)
    return keep


@njit(cache=True)
def _count_in_state(kind, own_kind, state, value):
    count = 0
    for k in range(kind.shape[0]):
        count += (kind[k] == own_kind) & (state[k] == value)  # no branch: the loop vectorises
    return count


def count_breakable(contacts) -> int:
    """Number of rows whose bond can still break (intact parallel bonds, bonded smooth joints);
    compiled, one pass per law with a bond: it runs before every call of the step kernel."""
    count = 0
    for kind, law in enumerate(LAWS):
        if law.bond_state is not None:
            field, intact = law.bond_state
            count += int(_count_in_state(contacts.kind, kind, getattr(contacts, field), intact))
    return count


def strain_energies(contacts, thickness: float) -> dict:
    """Elastic energy (J) per law with a strain term, ``{strain_term: value}`` in :data:`LAWS` order."""
    view = contacts.kernel_view()
    out = {}
    for law, rows in zip(LAWS, law_rows(contacts.kind)):
        if law.strain_energy is not None:
            out[law.strain_term] = float(law.strain_energy(view, rows, thickness))
    return out


def stiffness_sums(contacts, touching, arm_a, arm_b, thickness: float) -> tuple:
    """Per contact row, the translational and the rotational stiffness (about A, about B) that
    all its laws add for the timestep estimate, summed in :data:`LAWS` order."""
    tran = rot_a = rot_b = 0.0
    for law, rows in zip(LAWS, law_rows(contacts.kind)):
        if law.stiffness is not None:
            t, ra, rb = law.stiffness(contacts, rows, touching, arm_a, arm_b, thickness)
            tran = tran + t
            rot_a = rot_a + ra
            rot_b = rot_b + rb
    return tran, rot_a, rot_b
