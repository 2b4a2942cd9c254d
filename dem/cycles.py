"""The processor's cycle counter, readable inside Numba kernels.

``cycle_counter()`` returns LLVM's ``llvm.readcyclecounter`` (on x86-64 the time-stamp counter,
which runs at a constant rate on processors with ``constant_tsc``; 0 on targets without a
counter). :mod:`dem.wavefront` adds up with it the time each thread works in a sweep and the
time spent inside the sweeps' parallel regions, so that ``bench/throughput.py`` can say where
two threads lose against one; nothing in the results depends on it.

References
----------
LLVM Language Reference Manual, "'llvm.readcyclecounter' Intrinsic",
https://llvm.org/docs/LangRef.html#llvm-readcyclecounter-intrinsic. Numba documentation,
"High-level extension API: @intrinsic".
"""

from __future__ import annotations

from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

__all__ = ["cycle_counter"]


@intrinsic
def _read_cycle_counter(typingctx):
    def codegen(context, builder, signature, args):
        function = cgutils.get_or_insert_function(builder.module, ir.FunctionType(ir.IntType(64), []),
                                                  "llvm.readcyclecounter")
        return builder.call(function, [])

    return types.int64(), codegen


@njit(cache=True, inline="always")
def cycle_counter():
    """The cycle counter now (int64; only differences between two readings mean anything)."""
    return _read_cycle_counter()
