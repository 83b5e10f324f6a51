"""The ``localizer`` command line: one subcommand per module in ``localizer.commands``."""

from __future__ import annotations

import argparse
import importlib
import sys

from localizer.errors import LocalizerError

# Each module has ``register(subparsers)``, which adds its subparser and sets ``func``: a
# callable taking the parsed arguments and returning the exit code.
COMMANDS = ("demo", "run", "config", "simulate", "eval", "sweep")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="localizer",
        description="Monte Carlo localization of a 2D laser robot in a known occupancy-grid map.",
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMANDS:
        try:
            module = importlib.import_module(f"localizer.commands.{name}")
        except ModuleNotFoundError as error:
            if error.name != f"localizer.commands.{name}":
                raise
            continue  # not written yet
        module.register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``localizer`` script; returns the exit code."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except LocalizerError as error:
        print(f"localizer {args.command}: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"localizer {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
