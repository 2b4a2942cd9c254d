"""Checks of scalar arguments shared by the packages (one wording for every "expected" message)."""
from __future__ import annotations

import math

from .errors import ProfileInputError

__all__ = ["positive_number"]


def positive_number(name: str, value, *, allow_zero: bool = False, error: type = ProfileInputError) -> float:
    """``float(value)`` when it is a finite number > 0 (>= 0 with ``allow_zero``).

    Parameters
    ----------
    name : str
        What the value is (parameter or option name), first word of the message.
    value : object
        The value to check.
    allow_zero : bool
        Accept 0.
    error : type
        Exception raised (a ``ValueError`` subclass: ProfileInputError, DEMInputError).

    Raises
    ------
    error
        ``"<name>: expected a finite number > 0, found <value>"``.
    """
    expected = "a finite number >= 0" if allow_zero else "a finite number > 0"
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise error(f"{name}: expected {expected}, found {value!r}") from None
    if not math.isfinite(number) or number < 0 or (number == 0 and not allow_zero):
        raise error(f"{name}: expected {expected}, found {value!r}")
    return number
