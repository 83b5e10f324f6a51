"""Sensor-model defaults that follow from the map and the laser, and the shipped profiles."""

from __future__ import annotations

import numpy as np
import pytest

from localizer.core.casters import RayCasting
from localizer.core.grid_map import Map
from localizer.core.sensors.beam import BeamModel, BeamParams
from localizer.core.sensors.likelihood_field import LikelihoodFieldModel, LikelihoodFieldParams
from localizer.errors import LocalizerError
from localizer.run_config import RunConfig, load_config


def box(resolution: float) -> Map:
    occupied = np.zeros((40, 60), bool)
    occupied[[0, -1], :] = occupied[:, [0, -1]] = True
    return Map.from_occupancy(occupied, resolution)


def beam(map: Map, max_range: float, **params) -> BeamModel:
    return BeamModel(map, BeamParams(**params), max_range=max_range, ray_casting=RayCasting("bl", threads=1))


@pytest.mark.parametrize(
    "resolution, max_range, cell, width, sigma",
    [
        # sqrt(0.03^2 + r^2 + r^2 / 6): laser noise, one map cell, two roundings to a table cell
        (0.05, 30.0, 0.05, 601, 0.06180),
        (0.10, 81.83, 0.10, 820, 0.11210),
        # 1 cm cells would make an 8184-cell table: the cells coarsen to 81.83 / 2047 m instead
        (0.01, 81.83, 0.039976, 2048, 0.03559),
    ],
)
def test_the_beam_table_and_hit_width_follow_the_map_and_the_range(resolution, max_range, cell, width, sigma):
    model = beam(box(resolution), max_range)
    assert model.metres_per_cell == pytest.approx(cell, rel=1e-4)
    assert model.table.shape == (width, width)
    assert (width - 1) * model.metres_per_cell >= max_range - model.metres_per_cell / 2  # z_max at the cap
    assert model.sigma_hit == pytest.approx(sigma, rel=1e-3)


def test_the_table_is_as_wide_as_sigma_hit_in_metres_whatever_the_cell():
    # The same 0.3 m hit width on 5 cm and 10 cm table cells: the hit Gaussian spans 6 and 3 cells.
    for cell in (0.05, 0.1):
        model = beam(box(0.05), 10.0, sigma_hit=0.3, metres_per_cell=cell, alpha_short=0, alpha_max=0, alpha_rand=0)
        column = model.table[:, 50]
        z = np.arange(len(column))
        std_cells = np.sqrt(np.sum(column * (z - 50) ** 2) / column.sum())
        assert std_cells * cell == pytest.approx(0.3, rel=0.02)


def test_set_values_are_kept_and_a_short_table_is_still_refused():
    model = beam(box(0.05), 10.0, sigma_hit=0.25, metres_per_cell=0.2, table_width=60)
    assert (model.sigma_hit, model.metres_per_cell, model.table.shape) == (0.25, 0.2, (60, 60))
    with pytest.raises(LocalizerError, match="beam table reaches"):
        beam(box(0.05), 20.0, metres_per_cell=0.2, table_width=60)
    with pytest.raises(LocalizerError, match="sigma_hit"):
        BeamParams(sigma_hit=-0.1)


def test_the_likelihood_field_derives_its_hit_width_from_the_map_and_the_laser():
    for resolution, noise, sigma in ((0.05, 0.03, 0.05831), (0.1, 0.01, 0.10050)):
        model = LikelihoodFieldModel(box(resolution), LikelihoodFieldParams(range_noise=noise), max_range=10.0,
                                     ray_casting=RayCasting(threads=1))
        assert model.sigma_hit == pytest.approx(sigma, rel=1e-3)
    set_width = LikelihoodFieldModel(box(0.05), LikelihoodFieldParams(sigma_hit=0.2), max_range=10.0,
                                     ray_casting=RayCasting(threads=1))
    assert set_width.sigma_hit == 0.2


def test_the_cmu_wean_profile_is_the_wide_hit_model_and_files_and_flags_override_it(tmp_path):
    wean = load_config(None, "cmu-wean")
    assert wean.profile == "cmu-wean"
    b = wean.filter.beam
    assert (b.metres_per_cell, b.table_width, b.sigma_hit, b.squash, b.lambda_short) == (0.2, 410, 1.0, 0.1, 0.25)
    assert wean.filter.likelihood_field.sigma_hit == 0.2
    # Everything else is the defaults'.
    assert wean.filter.resampling == RunConfig().filter.resampling and wean.laser == RunConfig().laser
    assert RunConfig().profile is None and RunConfig().filter.beam.sigma_hit == 0.0

    file = tmp_path / "c.yaml"
    file.write_text("profile: cmu-wean\nbeam:\n  squash: 0.3\nparticles: 700\n")
    config = load_config(file)
    assert (config.filter.beam.squash, config.filter.beam.sigma_hit, config.filter.particles) == (0.3, 1.0, 700)
    # The written configuration reads back to the same values.
    assert RunConfig.from_dict(config.to_dict()) == config
    # --profile over a file without one.
    file.write_text("particles: 700\n")
    assert load_config(file, "cmu-wean").filter.beam.sigma_hit == 1.0
    with pytest.raises(LocalizerError, match="unknown profile 'nope'.*cmu-wean"):
        load_config(None, "nope")


def test_run_takes_the_profile_under_its_config_file_and_flags(tmp_path):
    from localizer.cli import build_parser
    from localizer.commands.run import build_config

    file = tmp_path / "c.yaml"
    file.write_text("beam:\n  squash: 0.3\n")
    base = ["run", "--map", "m.yaml", "--log", "l.log", "--out", str(tmp_path / "out")]
    args = build_parser().parse_args([*base, "--profile", "cmu-wean", "--config", str(file), "--particles", "900"])
    config = build_config(args)
    assert (config.profile, config.filter.beam.sigma_hit, config.filter.beam.squash, config.filter.particles) == (
        "cmu-wean", 1.0, 0.3, 900)
    assert build_config(build_parser().parse_args(base)).filter.beam.sigma_hit == 0.0  # derived
    with pytest.raises(SystemExit):
        build_parser().parse_args([*base, "--profile", "nope"])
