"""Contact laws: pure scalar ``@njit`` functions, one module per law.

Kinds and the dispatcher that wires each kind to its law live in
:mod:`dem.laws.registry`; see its docstring for how to add a law.
"""

from .registry import BONDED, LINEAR, SMOOTH_JOINT, KIND_NAMES  # noqa: F401
