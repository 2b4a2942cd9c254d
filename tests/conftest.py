import os

os.environ.setdefault("MPLBACKEND", "Agg")

import pytest


@pytest.fixture()
def one_numba_thread():
    """One Numba thread for the test (restored afterwards): the default suite runs on a shared
    2-core machine, and the engine's results do not depend on the thread count (tested apart)."""
    import numba

    previous = numba.get_num_threads()
    numba.set_num_threads(1)
    yield
    numba.set_num_threads(previous)
