"""The ``jointlab`` command: one entry point, one sub-command per capability.

Each package contributes its sub-commands through a ``register(subparsers)``
function in its own ``cli`` module. Errors of bad input (and OS errors of paths
the user gave: missing, not writable, not a folder) leave with status 2 and a
one-line message on stderr; argparse uses the same status for bad options. A DEM
run stopped by a numerical instability leaves with status 1 and the engine's
one-line message (cause, what to change, where the state was saved).
"""

from __future__ import annotations

import argparse
import errno
import importlib
import importlib.util
import sys
import warnings

#: Modules that contribute sub-commands (each has ``register(subparsers)``).
COMMAND_MODULES = ("profiles.cli", "dem.calibration.cli", "dem.shearbox.cli", "studies.study_cli")

#: Sub-commands that run DEM kernels: Numba's threading layer is pinned before they start.
DEM_COMMANDS = frozenset({"shear", "study", "demo", "test", "calibrate"})

EXIT_BAD_INPUT = 2
#: Exit status when a DEM run stopped on a numerical instability (the run failed; the message says what to change).
EXIT_RUN_FAILED = 1


#: errno values of an OSError that mean a path the user gave cannot be used (bad input, exit 2).
PATH_ERRNOS = frozenset({errno.ENOENT, errno.EACCES, errno.EPERM, errno.EROFS, errno.EISDIR, errno.ENOTDIR,
                         errno.EEXIST, errno.ENAMETOOLONG, errno.ELOOP})


def _input_error_types() -> tuple[type[BaseException], ...]:
    from profiles.errors import ProfileInputError

    types: list[type[BaseException]] = [ProfileInputError, FileNotFoundError, PermissionError,
                                        IsADirectoryError, NotADirectoryError, FileExistsError]
    try:
        from dem.errors import DEMInputError

        types.append(DEMInputError)
    except ImportError:
        pass
    return tuple(types)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="jointlab", description=__doc__.splitlines()[0])
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMAND_MODULES:
        package = name.rpartition(".")[0]
        if importlib.util.find_spec(package) is None or importlib.util.find_spec(name) is None:
            continue  # a capability not present in this tree
        importlib.import_module(name).register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command in DEM_COMMANDS:
        from dem.threading_setup import configure_threading

        configure_threading()  # before any parallel kernel: a layer that exits cleanly
        from dem.outputs import ignore_file_size_signal

        ignore_file_size_signal()  # past `ulimit -f` a write fails with EFBIG (one line) instead of SIGXFSZ
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _warning_line(args.command)
            return int(args.func(args) or 0)
    except _input_error_types() as error:
        print(f"jointlab {args.command}: error: {_one_line(error)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as error:
        if error.errno not in PATH_ERRNOS:  # e.g. a full disk or an I/O error: not bad input
            raise
        print(f"jointlab {args.command}: error: {_one_line(error)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except _output_failure_types() as error:  # a full disk, a seating that cannot converge: what to do
        print(f"jointlab {args.command}: stopped: {_one_line(error)}", file=sys.stderr)
        return EXIT_RUN_FAILED
    except _instability_type() as error:  # the message names the cause, the fix and the saved state
        print(f"jointlab {args.command}: stopped: {_one_line(error)}", file=sys.stderr)
        return EXIT_RUN_FAILED


def _warning_line(command: str):
    """``warnings.showwarning`` of a command: each warning as one line ``jointlab CMD: warning: ...``."""
    def show(message, category, filename, lineno, file=None, line=None):
        print(f"jointlab {command}: warning: {' '.join(str(message).split())}", file=file or sys.stderr)

    return show


def _output_failure_types() -> tuple[type[BaseException], ...]:
    try:
        from dem.outputs import RunStopped
    except ImportError:  # pragma: no cover - a tree without the DEM package
        return ()
    return (RunStopped,)


def _instability_type() -> type[BaseException]:
    try:
        from dem.errors import InstabilityError
    except ImportError:  # pragma: no cover - a tree without the DEM package
        return type("NoInstability", (Exception,), {})
    return InstabilityError


def _one_line(error: BaseException) -> str:
    """The message of an input error on one line; an OSError from the OS as ``PATH: reason``."""
    if isinstance(error, OSError) and error.filename is not None and error.strerror:
        text = f"{error.filename}: {error.strerror}"
        if error.filename2 is not None:
            text = f"{error.filename} -> {error.filename2}: {error.strerror}"
    else:
        text = str(error)
    return " ".join(text.split())


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
