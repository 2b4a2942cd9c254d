"""Write files under a temporary name and rename, so a crash never leaves half a file."""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike):
    """Yield a temporary path next to ``path``; rename it onto ``path`` on success.

    On any exception the temporary file is removed and ``path`` is untouched.
    The temporary file lives in the same folder, so the final ``os.replace`` is
    atomic on POSIX file systems.
    """
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder}: output folder does not exist")
    handle, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    os.close(handle)
    tmp = Path(tmp_name)
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise


def check_writable_folder(folder: str | os.PathLike, option: str) -> None:
    """Fail before any work when ``folder`` cannot take a new file.

    Probes by creating and deleting a temporary file (permission bits alone do not tell: root
    ignores them, read-only mounts and /sys do not).

    Raises
    ------
    PermissionError
        Naming ``option`` and the folder, when the probe cannot be created.
    """
    folder = Path(folder) if str(folder) else Path(".")
    try:
        handle, name = tempfile.mkstemp(prefix=".jointlab-probe.", dir=folder)
    except OSError as error:
        raise PermissionError(f"{option}: folder {folder} is not writable ({error.strerror or error}); "
                              "expected a folder that can be written") from None
    os.close(handle)
    os.unlink(name)
