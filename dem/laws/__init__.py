"""Contact laws: one module per law, each a pure scalar ``@njit`` update plus its
declaration (:class:`dem.laws.base.ContactLaw`: fields, written fields, hooks).

:mod:`dem.laws.registry` lists the laws, numbers the kinds and generates the
contact layout; :mod:`dem.laws.dispatch` is the one place where a kind selects
its law in the step kernel. The registry's docstring says how to add a law.
"""

from .registry import BONDED, LINEAR, SMOOTH_JOINT, KIND_NAMES  # noqa: F401
