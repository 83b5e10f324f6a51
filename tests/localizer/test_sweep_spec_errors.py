"""A sweep spec is refused before any case runs, naming the key that is wrong; the samplers draw
what their kind says."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from localizer.errors import LocalizerError
from localizer.experiments.sweep_spec import load_spec, parse_spec

MAP = "room.yaml"
BASE: dict[str, Any] = {"map": MAP, "simulate": {"duration": 2, "noise": "none"}}


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"logs": [{"map": MAP}]}, r"logs: expected a path or \{log, map"),
        ({"map": [MAP, "other.yaml"], "logs": ["a.log"]}, r"logs: a.log: name its map"),
        ({"logs": ["drive.bag"]}, r"logs: drive.bag is a ROS bag: list it under `bags:`"),
        ({"simulate": {"duration": 2, "speed": 3}}, r"simulate: expected \{duration, noise, seeds, kidnap_at\}"),
        ({"grid": {"seed": []}}, r"grid: expected a mapping of keys to non-empty lists"),
        ({"random": {"draws": 0, "beam.sigma_hit": [1.0, 2.0]}}, r"random: needs `draws: N`"),
        ({"grid": {"beam.sigma_hit": [1.0]}, "random": {"draws": 2, "beam.sigma_hit": [1.0, 2.0]}},
         r"beam.sigma_hit: in both grid and random"),
        ({"metric": "speed"}, r"metric: 'speed' is not one of"),
        ({"mode": "best"}, r"mode: 'best' is neither min nor max"),
        ({"seeds": ["one"]}, r"spec: invalid literal"),
        ({"config": {"nowhere.key": 1}}, r"unknown configuration section 'nowhere'"),
    ],
)
def test_a_malformed_spec_names_what_is_wrong(changes: dict[str, Any], message: str) -> None:
    with pytest.raises(LocalizerError, match=message):
        parse_spec({**BASE, **changes})


def test_a_spec_that_is_not_a_mapping_or_not_a_file_is_refused(tmp_path: Path) -> None:
    with pytest.raises(LocalizerError, match="a sweep spec is a mapping"):
        parse_spec(["map", MAP])
    with pytest.raises(LocalizerError, match="no such spec file"):
        load_spec(tmp_path / "absent.yaml")
    (tmp_path / "bad.yaml").write_text("map: [room.yaml\n")
    with pytest.raises(LocalizerError, match="bad.yaml:[0-9]+: not valid YAML"):
        load_spec(tmp_path / "bad.yaml")


def test_a_config_file_is_the_base_of_every_case(tmp_path: Path) -> None:
    (tmp_path / "base.yaml").write_text("particles: 1234\nlaser:\n  max_range: 30.0\n")
    spec = parse_spec({**BASE, "config": str(tmp_path / "base.yaml")})
    assert spec.base.filter.particles == 1234


@pytest.mark.parametrize(
    "value, check",
    [
        ({"choice": ["rm", "cddt"]}, lambda draws: set(draws) == {"rm", "cddt"}),
        ({"randint": [2, 4]}, lambda draws: set(draws) == {2, 3, 4}),
        ({"range": [2, 4]}, lambda draws: set(draws) == {2, 3, 4}),
        ({"uniform": [1.0, 2.0]}, lambda draws: all(1.0 <= d <= 2.0 for d in draws) and len(set(draws)) > 50),
        ({"loguniform": [0.01, 1.0]}, lambda draws: all(0.01 <= d <= 1.0 for d in draws)
         and np.mean(np.asarray(draws) < 0.1) == pytest.approx(0.5, abs=0.15)),  # a decade each half
    ],
)
def test_each_sampler_draws_what_its_kind_says(value: dict[str, Any], check) -> None:
    spec = parse_spec({**BASE, "random": {"draws": 1, "key": value}})
    rng = np.random.default_rng(3)
    draws = [spec.random["key"](rng) for _ in range(200)]
    assert check(draws), draws[:10]
