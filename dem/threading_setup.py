"""The Numba threading layer of jointlab's parallel kernels, chosen before their first launch.

Numba picks its threading layer when a parallel kernel first runs and keeps it for the life of
the process. Left to itself it prefers TBB whenever a ``libtbb`` is installed, and with some
system builds of TBB (2021.8 among them) a process that ran parallel kernels on two or more
threads spins in TBB's finalisation at interpreter shutdown and never exits. jointlab
therefore pins a layer that exits cleanly: ``omp`` (the OpenMP runtime Numba ships against,
GNU libgomp on Linux; thread-safe, so kernels may be launched from several Python threads),
or ``workqueue`` (Numba's own pool, always present) where ``omp`` cannot be loaded.

:func:`configure_threading` is called by the ``jointlab`` command before it dispatches to a
sub-command and by the study runner's Dask worker setup, before any kernel runs. A layer named
in the environment (``NUMBA_THREADING_LAYER``) is kept: that is the user's choice.
"""
from __future__ import annotations

import os

__all__ = ["PINNED_LAYERS", "configure_threading", "threading_layer_in_use"]

#: Layers jointlab pins, in order of preference (each exits cleanly after multi-threaded runs).
PINNED_LAYERS = ("omp", "workqueue")


def _loadable(layer: str) -> bool:
    try:
        if layer == "omp":
            from numba.np.ufunc import omppool  # noqa: F401
        elif layer == "workqueue":
            from numba.np.ufunc import workqueue  # noqa: F401
        elif layer == "tbb":
            from numba.np.ufunc import tbbpool  # noqa: F401
        else:
            return False
    except ImportError:
        return False
    return True


def _launched() -> bool:
    """True once Numba has started its thread pool (the layer can no longer change)."""
    from numba.np.ufunc import parallel

    return bool(getattr(parallel, "_is_initialized", False))


def configure_threading(threads: int | None = None) -> str:
    """Pin Numba's threading layer (see the module docstring) and, with ``threads``, the number
    of threads of the parallel kernels. Returns the layer that is or will be used.

    Call it before the first parallel kernel runs; afterwards the layer Numba already picked
    stays (and is returned), and only the thread count is set.
    """
    import numba

    chosen = os.environ.get("NUMBA_THREADING_LAYER", "").strip().lower()
    if _launched():
        layer = numba.threading_layer()
    elif chosen and chosen not in ("default", "safe", "threadsafe", "forksafe"):
        layer = chosen  # a concrete layer the user named
    else:
        layer = next((name for name in PINNED_LAYERS if _loadable(name)), "workqueue")
        # the environment too: Numba re-reads it when it compiles, and worker processes inherit it
        os.environ["NUMBA_THREADING_LAYER"] = layer
        numba.config.THREADING_LAYER = layer
    if threads is not None:
        numba.set_num_threads(int(threads))
    return layer


def threading_layer_in_use() -> str | None:
    """The layer Numba runs its parallel kernels on, or None before the first launch."""
    if not _launched():
        return None
    import numba

    return numba.threading_layer()
