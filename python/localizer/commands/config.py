"""``localizer config``: print the default configuration, every parameter with a comment."""

from __future__ import annotations

import argparse

from localizer.run_config import config_text


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "config",
        help="print the default configuration (YAML) that `localizer run --config` reads",
        description="Print the full default configuration as commented YAML. Save it, edit it, "
        "and pass it to `localizer run --config FILE`.",
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    print(config_text(), end="")
    return 0
