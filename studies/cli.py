"""The ``jointlab`` command: one entry point, one sub-command per capability.

Each package contributes its sub-commands through a ``register(subparsers)``
function in its own ``cli`` module. Errors of bad input leave with status 2 and
a one-line message on stderr; argparse uses the same status for bad options.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import sys

#: Modules that contribute sub-commands (each has ``register(subparsers)``).
COMMAND_MODULES = ("profiles.cli", "dem.calibration.cli", "dem.shearbox.cli", "studies.study_cli")

EXIT_BAD_INPUT = 2


def _input_error_types() -> tuple[type[BaseException], ...]:
    from profiles.errors import ProfileInputError

    types: list[type[BaseException]] = [ProfileInputError, FileNotFoundError, PermissionError,
                                        IsADirectoryError, NotADirectoryError]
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
    try:
        return int(args.func(args) or 0)
    except _input_error_types() as error:
        print(f"jointlab {args.command}: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
