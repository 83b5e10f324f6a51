"""A sweep's specification (the YAML file of ``localizer sweep``) and its expansion into cases.

A spec is a mapping::

    map: ../shared/data/mit-stata/building_31.yaml     # or a list of maps
    simulate: {duration: 30, noise: some}               # drives simulated per case ...
    logs: [robotdata1.log.gz, {log: a.log, map: m.yaml, ground_truth: a.tum}]   # ... and/or CMU logs
    bags: [drive.bag, {bag: drive/, map_topic: /map, scan_topic: /scan}]         # ... and/or ROS bags
    seeds: [1, 2, 3]                                    # filter seeds (and drive seeds), default [0]
    config: my.yaml                                     # base configuration: a file or a mapping
    initial: global                                     # or tracking (around the true start; needs truth)
    grid: {particles: [1000, 5000], ray_casting.method: [rm, cddt]}
    random: {draws: 8, seed: 0, beam.sigma_hit: [0.05, 0.5]}
    metric: position_rmse_m                             # the figure of merit, and
    mode: min                                           # whether lower (min) or higher (max) is better

Parameter keys are the configuration's: dotted (``beam.sigma_hit``), top-level (``particles``)
or the earlier flat names (``sigma_hit``, ``method``), plus ``initial``. A grid value that is a
mapping sets several keys together (its ``name``, if any, labels it). Random values: ``[lo, hi]``
(uniform; integers if both are), ``{uniform|loguniform|randint: [lo, hi]}`` or
``{choice: [...]}``, drawn per case from generators seeded by (``random.seed``, grid point,
draw), so the same spec always gives the same draws. Cases are inputs x grid points x draws x
seeds (x ``simulate.seeds``, drives, when given; otherwise a drive's seed is the case's).
Relative paths are read from the current directory, as the other commands' paths are. The
inputs' entries are :mod:`localizer.experiments.sweep_inputs`'s.

Every case's configuration is built and checked here, before any runs. In a sweep
``ray_casting.threads`` is each case's CPU request; 0 (all cores, the default) means 1.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import zlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from localizer.core.config import FLAT_KEYS
from localizer.errors import LocalizerError
from localizer.experiments.sweep_inputs import Input, SimInput, as_list, input_identity, parse_inputs
from localizer.io.yaml_file import read_yaml
from localizer.run_config import RUN_FLAT_KEYS, RunConfig, load_config
from localizer.version import code_version

SPEC_KEYS = ("map", "logs", "bags", "simulate", "seeds", "config", "initial", "grid", "random", "metric", "mode")
INITIAL = ("global", "tracking")
#: Figures of a case with ground truth (lower is better) and without (fit: higher is better).
TRUTH_FIGURES = ("position_rmse_m", "heading_rmse_deg", "convergence_s", "ate_position_rmse_m", "ate_heading_rmse_deg")
FIT_FIGURES = ("median_agreement", "share_agreeing", "median_residual_m")


@dataclass(frozen=True)
class Case:
    """One replay of a sweep.

    Attributes
    ----------
    index : int
        Position in the sweep.
    input : LogInput, BagInput or SimInput (:mod:`localizer.experiments.sweep_inputs`)
    params : dict
        The swept values, by the spec's keys (a grouped grid key by its label).
    seed : int
        The filter's seed (and the drive's, unless ``input.drive_seed``).
    initial : str
        "global" or "tracking".
    config : RunConfig
    key : str
        Hash of (input contents, configuration, initial, seed, code version).
    """

    index: int
    input: Input
    params: dict[str, Any]
    seed: int
    initial: str
    config: RunConfig
    key: str

    @property
    def cpus(self) -> int:
        return int(self.config.filter.ray_casting.threads)

    @property
    def drive_seed(self) -> int | None:
        if not isinstance(self.input, SimInput):
            return None
        return self.seed if self.input.drive_seed is None else self.input.drive_seed


@dataclass(frozen=True)
class Spec:
    """A parsed spec (see the module's docstring)."""

    maps: list[str]
    inputs: list[Input]
    seeds: list[int]
    base: RunConfig
    initial: str
    grid: dict[str, list[Any]]
    random: dict[str, Callable[[np.random.Generator], Any]] = field(default_factory=dict)
    draws: int = 1
    random_seed: int = 0
    metric: str = "position_rmse_m"
    mode: str = "min"

    @property
    def swept(self) -> list[str]:
        """The swept keys (the parameter columns), grid first."""
        return [*self.grid, *self.random]


def apply(config: RunConfig, changes: Mapping[str, Any]) -> RunConfig:
    """``config`` with ``changes`` (dotted, top-level, section mappings or flat keys), checked.

    Raises
    ------
    LocalizerError
        Naming an unknown key or a bad value.
    """
    values = config.to_dict()
    for key, value in changes.items():
        section, dot, name = str(key).partition(".")
        if key in RUN_FLAT_KEYS:
            section, name = RUN_FLAT_KEYS[key]
        elif key in FLAT_KEYS and FLAT_KEYS[key][0]:
            section, name = FLAT_KEYS[key]
        elif not dot:
            if isinstance(values.get(key), dict) and isinstance(value, dict):
                values[key] = {**values[key], **value}
            else:
                values[key] = value
            continue
        if not isinstance(values.get(section), dict):
            raise LocalizerError(f"unknown configuration section {section!r} in {key!r}")
        values[section] = {**values[section], name: value}
    return RunConfig.from_dict(values)


def _sampler(key: str, value: Any) -> Callable[[np.random.Generator], Any]:
    """A draw of ``random.KEY``."""
    kind, bounds = "range", value
    if isinstance(value, dict) and len(value) == 1:
        kind, bounds = next(iter(value.items()))
    if kind == "choice" and isinstance(bounds, list) and bounds:
        return lambda rng: bounds[int(rng.integers(len(bounds)))]
    numeric = isinstance(bounds, list) and len(bounds) == 2 and all(
        isinstance(b, (int, float)) and not isinstance(b, bool) for b in bounds
    )
    if numeric and bounds[0] <= bounds[1]:
        lo, hi = bounds
        if kind == "randint" or (kind == "range" and all(isinstance(b, int) for b in bounds)):
            return lambda rng: int(rng.integers(int(lo), int(hi) + 1))
        if kind in ("range", "uniform"):
            return lambda rng: float(rng.uniform(lo, hi))
        if kind == "loguniform" and lo > 0:
            return lambda rng: float(np.exp(rng.uniform(np.log(lo), np.log(hi))))
    raise LocalizerError(
        f"random.{key}: expected [lo, hi], {{uniform|loguniform|randint: [lo, hi]}} or {{choice: [...]}}, got {value!r}"
    )


def parse_spec(values: Any, source: str = "spec") -> Spec:
    """Read a spec mapping (see the module docstring); ``source`` prefixes error messages.

    Raises
    ------
    LocalizerError
        For unknown keys, malformed entries and bad configuration values.
    """
    if not isinstance(values, dict):
        raise LocalizerError(f"{source}: a sweep spec is a mapping of 'key: value' lines")
    unknown = sorted(set(values) - set(SPEC_KEYS))
    if unknown:
        raise LocalizerError(f"{source}: unknown key(s) {', '.join(map(str, unknown))} (a spec has {', '.join(SPEC_KEYS)})")
    try:
        maps = [str(m) for m in as_list(values.get("map") or [])]
        inputs = parse_inputs(values, maps)
        seeds = [int(s) for s in as_list(values.get("seeds", [0]))]
        config = values.get("config")
        if config is None or isinstance(config, dict):
            base = apply(RunConfig(), config or {})
        else:
            base = load_config(str(config))
        grid = values.get("grid") or {}
        if not isinstance(grid, dict) or not all(isinstance(v, list) and v for v in grid.values()):
            raise LocalizerError(f"grid: expected a mapping of keys to non-empty lists, got {grid!r}")
        random = dict(values.get("random") or {})
        draws = int(random.pop("draws", 1 if not random else 0))
        random_seed = int(random.pop("seed", 0))
        if random and draws < 1:
            raise LocalizerError("random: needs `draws: N` (N >= 1)")
        if not random and draws > 1:
            raise LocalizerError("random: `draws` without a key to draw (repeat runs with `seeds`)")
        duplicate = sorted(set(grid) & set(random))
        if duplicate:
            raise LocalizerError(f"{', '.join(duplicate)}: in both grid and random")
        samplers = {str(k): _sampler(str(k), v) for k, v in random.items()}
        initial = str(values.get("initial", "global"))
        any_truth = any(i.has_truth for i in inputs)
        metric = str(values.get("metric", TRUTH_FIGURES[0] if any_truth else FIT_FIGURES[0]))
        if metric not in (*TRUTH_FIGURES, *FIT_FIGURES):
            raise LocalizerError(f"metric: {metric!r} is not one of {', '.join((*TRUTH_FIGURES, *FIT_FIGURES))}")
        mode = str(values.get("mode", "max" if metric in ("median_agreement", "share_agreeing") else "min"))
        if mode not in ("min", "max"):
            raise LocalizerError(f"mode: {mode!r} is neither min nor max")
    except LocalizerError as error:
        raise LocalizerError(f"{source}: {error}") from None
    except (TypeError, ValueError) as error:
        raise LocalizerError(f"{source}: {error}") from None
    return Spec(maps, inputs, seeds, base, initial, {str(k): v for k, v in grid.items()}, samplers, max(draws, 1),
                random_seed, metric, mode)


def load_spec(path: str | Path) -> Spec:
    """Read a spec file (YAML).

    Raises
    ------
    LocalizerError
        For a missing file, invalid YAML, and everything :func:`parse_spec` refuses.
    """
    return parse_spec(read_yaml(path, "spec"), str(path))


def _grid_points(grid: dict[str, list[Any]]) -> list[tuple[dict[str, Any], dict[str, Any]]]:
    """Every grid point as (columns, configuration changes): a mapping value sets several keys."""
    points = []
    for combination in itertools.product(*grid.values()):
        columns: dict[str, Any] = {}
        changes: dict[str, Any] = {}
        for key, value in zip(grid, combination):
            if isinstance(value, dict):
                group = {k: v for k, v in value.items() if k != "name"}
                columns[key] = value.get("name", json.dumps(group, sort_keys=True))
                columns.update(group)
                changes.update(group)
            else:
                columns[key] = changes[key] = value
        points.append((columns, changes))
    return points


def case_key(input_identity: dict[str, Any], config: RunConfig, initial: str, seed: int) -> str:
    """The hash that names a case's result: input contents, configuration, start, seed, code version."""
    identity = {"input": input_identity, "config": config.to_dict(), "initial": initial, "seed": seed,
                "code": code_version()}
    return hashlib.sha256(json.dumps(identity, sort_keys=True, default=str).encode()).hexdigest()[:16]


def expand(spec: Spec, fingerprint: Callable[[str], str]) -> list[Case]:
    """Every case of ``spec``, its configuration checked, keyed by :func:`case_key`.

    Parameters
    ----------
    spec : Spec
    fingerprint : callable
        A file's content hash, by its path as the spec names it (maps, logs, ground truth).

    Raises
    ------
    LocalizerError
        Naming the first case whose configuration is refused (unknown key or value).
    """
    cases: list[Case] = []
    seen: set[str] = set()
    for point, (columns, changes) in enumerate(_grid_points(spec.grid)):
        for draw in range(spec.draws):
            drawn = {
                key: sample(np.random.default_rng([spec.random_seed, point, draw, zlib.crc32(key.encode())]))
                for key, sample in spec.random.items()
            }
            params = {**columns, **drawn}
            settings = {**changes, **drawn}
            initial = str(settings.pop("initial", spec.initial))
            if initial not in INITIAL:
                raise LocalizerError(f"initial: {initial!r} is not one of {', '.join(INITIAL)}")
            try:
                base = apply(spec.base, settings)
            except LocalizerError as error:
                shown = ", ".join(f"{k}={v!r}" for k, v in params.items())
                raise LocalizerError(f"case {shown}: {error}") from None
            if base.filter.ray_casting.threads == 0:
                base = base.with_filter(**{"ray_casting.threads": 1})
            for input in spec.inputs:
                if initial == "tracking" and not input.has_truth:
                    raise LocalizerError(f"{input.label}: `initial: tracking` starts at the true pose; this input has none")
                for seed in spec.seeds:
                    config = base.with_filter(seed=seed)
                    key = case_key(input_identity(input, fingerprint, seed), config, initial, seed)
                    if key not in seen:  # a value listed twice is one case
                        seen.add(key)
                        cases.append(Case(len(cases), input, params, seed, initial, config, key))
    return cases
