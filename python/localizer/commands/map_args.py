"""The map flags shared by ``localizer run`` and ``demo``: ``--resolution``, ``--origin``, ``--negate``."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from localizer.core.grid_map import Map
from localizer.io.image_map import ImageMap
from localizer.run_config import RunConfig


def add_map_arguments(parser: argparse.ArgumentParser) -> None:
    """The flags of a plain image map (they override the ``map:`` section of ``--config``)."""
    group = parser.add_argument_group("plain image maps (.png, .pgm, ...: YAML and .dat maps state their own)")
    group.add_argument("--resolution", type=float, metavar="M", help="metres per pixel")
    group.add_argument("--origin", type=float, nargs=3, metavar=("X", "Y", "YAW"),
                       help="world pose of the image's lower-left corner, metres and radians (default 0 0 0)")
    group.add_argument("--negate", action="store_true", default=None, help="light pixels are occupied")


def map_config(args: argparse.Namespace, config: RunConfig) -> RunConfig:
    """``config`` with the map flags that were given."""
    flags = {"resolution": args.resolution, "origin": args.origin, "negate": args.negate}
    return config.with_map(**{k: v for k, v in flags.items() if v is not None})


def load_map_of(path: Path, args: argparse.Namespace, config: RunConfig) -> Map:
    """The map at ``path`` as the flags and ``config.map`` place it (see :meth:`ImageMap.load`)."""
    flags = [f"--{name}" for name in ("resolution", "origin", "negate") if getattr(args, name, None) is not None]
    defaults = ImageMap()
    in_file = [f"map.{f.name}" for f in dataclasses.fields(ImageMap)
               if getattr(config.map, f.name) != getattr(defaults, f.name) and f"--{f.name}" not in flags]
    return config.map.load(path, tuple(flags + in_file))
