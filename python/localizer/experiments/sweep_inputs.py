"""A sweep's inputs: CMU logs and ROS bags replayed in a map, and drives simulated per case.

The spec's ``logs:``, ``bags:`` and ``simulate:`` entries (:mod:`localizer.experiments.sweep_spec`)
become :class:`LogInput`, :class:`BagInput` and :class:`SimInput`; :func:`input_identity` is the
part of a case's key that names what it reads (file contents by hash, not by path).

A bag entry is a path (a ROS 1 ``.bag`` file or a ROS 2 bag directory) or a mapping with the
options of ``localizer run --bag``: ``map`` (or ``map_topic``: the map from the bag's
``nav_msgs/OccupancyGrid`` topic), ``ground_truth`` (TUM), ``scan_topic``, ``odom_topic``,
``odom_frame``, ``base_frame`` and ``laser_pose: [x, y, yaw]``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Union

from localizer.errors import LocalizerError
from localizer.sim.simulator import NOISE_LEVELS

#: Suffixes of ROS bags (a ROS 2 bag is a directory holding a .db3 or .mcap file).
BAG_SUFFIXES = (".bag", ".mcap", ".db3")


@dataclass(frozen=True)
class LogInput:
    """A CMU log replayed in a map (``ground_truth``: a TUM file of its true poses, if known)."""

    map: str
    log: str
    ground_truth: str | None = None
    skip_bad_lines: bool = False
    kind = "log"

    @property
    def label(self) -> str:
        return Path(self.log).name

    @property
    def has_truth(self) -> bool:
        return self.ground_truth is not None


@dataclass(frozen=True)
class BagInput:
    """A ROS bag replayed in a map (a file, or ``map_topic`` of the bag), read as ``localizer run --bag`` does.

    ``map`` is the map's file, or ``BAG:TOPIC`` when ``map_topic`` is given (the key the sweep's
    maps are shipped under). ``laser_pose``: the mount ``(x, y, yaw)``, instead of the bag's /tf_static.
    """

    map: str
    bag: str
    ground_truth: str | None = None
    map_topic: str | None = None
    scan_topic: str | None = None
    odom_topic: str | None = None
    odom_frame: str = "odom"
    base_frame: str | None = None
    laser_pose: tuple[float, float, float] | None = None
    kind = "bag"

    @property
    def label(self) -> str:
        return Path(self.bag).name

    @property
    def has_truth(self) -> bool:
        return self.ground_truth is not None

    def reader_options(self) -> dict[str, Any]:
        """The keyword arguments of :class:`localizer.io.ros_bag.BagReader`."""
        return {"scan_topic": self.scan_topic, "odom_topic": self.odom_topic, "odom_frame": self.odom_frame,
                "base_frame": self.base_frame, "laser_pose": self.laser_pose}


@dataclass(frozen=True)
class SimInput:
    """A drive simulated in a map per case (``drive_seed`` None: the case's seed)."""

    map: str
    noise: str
    duration: float
    drive_seed: int | None = None
    kidnap_at: float | None = None
    kind = "simulate"
    has_truth = True

    @property
    def label(self) -> str:
        return f"sim:{self.noise}:{self.duration:g}s"


Input = Union[LogInput, BagInput, SimInput]
#: The keys of a ``bags:`` mapping.
BAG_KEYS = ("bag", "map", "map_topic", "ground_truth", "scan_topic", "odom_topic", "odom_frame", "base_frame", "laser_pose")


def as_list(value: Any) -> list[Any]:
    return list(value) if isinstance(value, (list, tuple)) else [value]


def _map_of(entry: dict[str, Any], name: str, maps: list[str], what: str) -> str:
    if "map" in entry:
        return str(entry["map"])
    if not maps:
        raise LocalizerError(f"a sweep needs `map:` (the map of its simulations, logs and bags), or {what}: "
                             f"{{{name}: ..., map: ...}}")
    if len(maps) != 1:
        raise LocalizerError(f"{what}: {entry[name]}: name its map ({{{name}: ..., map: ...}}) when the spec has several")
    return maps[0]


def _log_inputs(entries: list[Any], maps: list[str]) -> list[Input]:
    inputs: list[Input] = []
    for entry in entries:
        entry = {"log": entry} if isinstance(entry, str) else entry
        if not isinstance(entry, dict) or "log" not in entry or set(entry) - {"log", "map", "ground_truth",
                                                                               "skip_bad_lines"}:
            raise LocalizerError(f"logs: expected a path or {{log, map, ground_truth, skip_bad_lines}}, got {entry!r}")
        if str(entry["log"]).rstrip("/").endswith(BAG_SUFFIXES) or Path(str(entry["log"])).is_dir():
            raise LocalizerError(f"logs: {entry['log']} is a ROS bag: list it under `bags:`")
        inputs.append(LogInput(_map_of(entry, "log", maps, "logs"), str(entry["log"]),
                               None if entry.get("ground_truth") is None else str(entry["ground_truth"]),
                               bool(entry.get("skip_bad_lines", False))))
    return inputs


def _bag_inputs(entries: list[Any], maps: list[str]) -> list[Input]:
    inputs: list[Input] = []
    for entry in entries:
        entry = {"bag": entry} if isinstance(entry, str) else entry
        if not isinstance(entry, dict) or "bag" not in entry or set(entry) - set(BAG_KEYS):
            raise LocalizerError(f"bags: expected a path or a mapping of {', '.join(BAG_KEYS)}, got {entry!r}")
        bag = str(entry["bag"])
        if "map" in entry and entry.get("map_topic") is not None:
            raise LocalizerError(f"bags: {bag}: give `map` or `map_topic`, not both")
        topic = entry.get("map_topic")
        map = f"{bag}:{topic}" if topic is not None else _map_of(entry, "bag", maps, "bags")
        pose = entry.get("laser_pose")
        if pose is not None:
            if not isinstance(pose, (list, tuple)) or len(pose) != 3:
                raise LocalizerError(f"bags: {bag}: laser_pose is [x, y, yaw], got {pose!r}")
            pose = tuple(float(v) for v in pose)
        text = {k: None if entry.get(k) is None else str(entry[k])
                for k in ("ground_truth", "scan_topic", "odom_topic", "base_frame")}
        inputs.append(BagInput(map, bag, text["ground_truth"], None if topic is None else str(topic), text["scan_topic"],
                               text["odom_topic"], str(entry.get("odom_frame", "odom")), text["base_frame"], pose))
    return inputs


def _sim_inputs(simulate: Any, maps: list[str]) -> list[Input]:
    if not isinstance(simulate, dict) or set(simulate) - {"duration", "noise", "seeds", "kidnap_at"}:
        raise LocalizerError(f"simulate: expected {{duration, noise, seeds, kidnap_at}}, got {simulate!r}")
    for noise in as_list(simulate.get("noise", "some")):
        if noise not in NOISE_LEVELS:
            raise LocalizerError(f"simulate.noise: {noise!r} is not one of {', '.join(NOISE_LEVELS)}")
    kidnap = simulate.get("kidnap_at")
    drive_seeds = [None] if simulate.get("seeds") is None else [int(s) for s in as_list(simulate["seeds"])]
    return [
        SimInput(map, noise, float(duration), seed, None if kidnap is None else float(kidnap))
        for map in maps for noise in as_list(simulate.get("noise", "some"))
        for duration in as_list(simulate.get("duration", 60.0)) for seed in drive_seeds
    ]  # fmt: skip


def parse_inputs(values: dict[str, Any], maps: list[str]) -> list[Input]:
    """The inputs of a spec mapping's ``logs:``, ``bags:`` and ``simulate:`` (``maps``: its ``map:``).

    Raises
    ------
    LocalizerError
        For a malformed entry, a bag under ``logs:``, an input without a map, or no input at all.
    """
    if not maps and values.get("simulate") is not None:
        raise LocalizerError("a sweep needs `map:` (the map of its simulations)")
    inputs = _log_inputs(as_list(values.get("logs") or []), maps) + _bag_inputs(as_list(values.get("bags") or []), maps)
    if values.get("simulate") is not None:
        inputs += _sim_inputs(values["simulate"], maps)
    if not inputs:
        raise LocalizerError("a sweep needs inputs: `logs:`, `bags:` and/or `simulate:`")
    return inputs


def input_identity(input: Input, fingerprint: Callable[[str], str], seed: int) -> dict[str, Any]:
    """What a case reads, for its key: contents by hash (``fingerprint`` of a path), settings as given."""
    if isinstance(input, LogInput):
        truth = None if input.ground_truth is None else fingerprint(input.ground_truth)
        return {"kind": "log", "map": fingerprint(input.map), "log": fingerprint(input.log), "truth": truth,
                "skip_bad_lines": input.skip_bad_lines}
    if isinstance(input, BagInput):
        truth = None if input.ground_truth is None else fingerprint(input.ground_truth)
        return {"kind": "bag", "map": fingerprint(input.map), "bag": fingerprint(input.bag), "truth": truth,
                "map_topic": input.map_topic, **input.reader_options()}
    drive = seed if input.drive_seed is None else input.drive_seed
    return {"kind": "simulate", "map": fingerprint(input.map), "noise": input.noise, "duration": input.duration,
            "kidnap_at": input.kidnap_at, "drive_seed": drive}
