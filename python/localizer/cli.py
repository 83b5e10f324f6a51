"""The ``localizer`` command line: one subcommand per module in ``localizer.commands``."""

from __future__ import annotations

import argparse
import importlib
import signal
import sys
from collections.abc import Sequence
from importlib import metadata
from types import FrameType

from localizer.errors import LocalizerError

# Each module has ``register(subparsers)``, which adds its subparser and sets ``func``: a
# callable taking the parsed arguments and returning the exit code.
COMMANDS = ("demo", "run", "config", "simulate", "eval", "bag_info", "map", "refine", "sweep", "calibrate")


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The parser of every command, or of the one ``argv`` names first (``run``, ``bag-info``).

    Only the named command's module is imported then: the others pull in libraries (scipy.stats,
    matplotlib, Ray) that would make every start as slow as the slowest command's.
    """
    named = argv[0].replace("-", "_") if argv else None
    parser = argparse.ArgumentParser(
        prog="localizer",
        description="Monte Carlo localization of a 2D laser robot in a known occupancy-grid map.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {version()}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in (named,) if named in COMMANDS else COMMANDS:
        try:
            module = importlib.import_module(f"localizer.commands.{name}")
        except ModuleNotFoundError as error:
            if error.name != f"localizer.commands.{name}":
                raise
            continue  # not written yet
        module.register(subparsers)
    return parser


def version() -> str:
    """The installed package's version (``unknown`` when run from a source tree)."""
    try:
        return metadata.version("rangelib-localizer")
    except metadata.PackageNotFoundError:
        return "unknown"


def _terminate(signum: int, frame: FrameType | None) -> None:
    # SIGTERM stops a command as Ctrl-C does: the same message and partial outputs.
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``localizer`` script; returns the exit code."""
    argv = sys.argv[1:] if argv is None else argv
    args = build_parser(argv).parse_args(argv)
    try:
        previous = signal.signal(signal.SIGTERM, _terminate)
    except ValueError:  # not the main thread: signals stay as they are
        previous = None
    try:
        return int(args.func(args) or 0)
    except LocalizerError as error:
        print(f"localizer {args.command}: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"localizer {args.command}: interrupted", file=sys.stderr)
        return 130
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
