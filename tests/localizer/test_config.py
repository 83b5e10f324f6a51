"""FilterConfig: sections per model, the flat layout still read, validation, the update gate."""

from __future__ import annotations

import pytest

from localizer.core.config import FLAT_KEYS, SECTIONS, TOP_LEVEL, FilterConfig, UpdateParams
from localizer.core.motion import GaussianNoise, OdometryNoise
from localizer.core.params import Params
from localizer.core.sensors import SENSOR_MODELS
from localizer.errors import LocalizerError
from localizer.run_config import RUN_FLAT_KEYS, RunConfig

# A valid value other than the default for the string-valued keys of the flat layout.
OTHER_CHOICE = {
    "motion_model": "gaussian", "resampler": "stratified", "method": "rm", "beam_selection": "stride",
    "short_model": "exponential", "estimator": "mean",
}  # fmt: skip


def changed(value, key: str):
    """A valid value unlike ``value`` (the default of ``key``)."""
    if isinstance(value, bool):
        return not value
    if isinstance(value, str):
        return OTHER_CHOICE[key]
    if isinstance(value, (list, tuple)):
        return [v + 0.5 for v in value]
    if value == 0:
        return 2 if key == "table_width" else 1  # a table spans at least 2 cells
    return value + 1 if key in ("kld_z", "init_sigma_theta") else value * 2 if value < 0.5 else value / 2


def test_every_section_is_a_parameter_class_with_documented_fields():
    config = FilterConfig()
    for name, params in SECTIONS.items():
        assert issubclass(params, Params) and params.section == name
        assert isinstance(getattr(config, name), params)
        assert all(params.documentation().values())
    docs = FilterConfig.documentation()
    assert set(docs) == set(TOP_LEVEL) | {f"{s}.{k}" for s, p in SECTIONS.items() for k in p.documentation()}
    assert config.sensor is config.beam and config.motion is config.odometry
    assert set(SENSOR_MODELS) <= set(SECTIONS)  # each sensor model has its section


def test_nested_round_trip_and_dotted_updates():
    config = FilterConfig()
    assert FilterConfig.from_dict(config.to_dict()) == config
    other = config.updated({"particles": 123, "beam.sigma_hit": 3.0, "resampling": {"threshold": 0.25}})
    assert other.particles == 123 and other.beam.sigma_hit == 3.0 and other.resampling.threshold == 0.25
    assert other.resampling.kld_z == config.resampling.kld_z  # the rest of the section kept
    assert FilterConfig.from_dict(other.to_dict()) == other
    assert config.beam.sigma_hit == 0.0  # frozen: the original (derived from the map) is unchanged


def test_every_key_of_the_flat_layout_lands_in_its_section():
    defaults = FilterConfig().to_dict()
    for flat, (section, key) in FLAT_KEYS.items():
        default = defaults[key] if section == "" else defaults[section][key]
        value = changed(default, flat)
        config = FilterConfig.from_dict({flat: value})
        got = getattr(config, key) if section == "" else getattr(getattr(config, section), key)
        # The flat layout's beam widths and rates were per 0.2 m table cell.
        want = value * 0.2 if flat == "sigma_hit" else value / 0.2 if flat == "lambda_short" else value
        assert got == pytest.approx(want) and got != default, flat
    assert FilterConfig.from_dict({"deterministic": True}).motion is None
    assert FilterConfig.from_dict({"deterministic": False}).motion_model == "odometry"


def test_a_file_of_the_flat_layout_reads_as_before():
    flat = {"particles": 3000, "sigma_hit": 4.0, "odom_alpha2": 0.2, "motion_sigma_x": 0.03, "update_min_d": 0.1,
            "laser_offset": [0.1, 0.0, 0.0], "laser_beams": 90, "converged_min_weight": 0.8, "max_range": 30.0}
    run = RunConfig.from_dict(flat)
    assert run.filter.particles == 3000 and run.filter.odometry.alpha2 == 0.2
    # 4 of its table cells, which were 0.2 m when the file set no metres_per_cell.
    assert run.filter.beam.sigma_hit == pytest.approx(0.8) and run.filter.beam.metres_per_cell == 0.2
    assert run.filter.gaussian.sigma_x == 0.03 and run.filter.update.min_d == 0.1 and run.filter.scan.max_range == 30.0
    assert run.laser.offset == (0.1, 0.0, 0.0) and run.laser.beams == 90 and run.convergence.min_weight == 0.8
    assert set(RUN_FLAT_KEYS) == {"laser_beams", "laser_fov", "laser_max_range", "laser_offset",
                                  "converged_position_std", "converged_heading_std", "converged_min_weight"}


def test_the_flat_layouts_beam_cells_become_metres_at_its_metres_per_cell():
    config = FilterConfig.from_dict({"sigma_hit": 5, "lambda_short": 0.05, "metres_per_cell": 0.1, "table_width": 300})
    assert config.beam.sigma_hit == pytest.approx(0.5) and config.beam.lambda_short == pytest.approx(0.5)
    assert config.beam.metres_per_cell == 0.1 and config.beam.table_width == 300
    # A table width alone keeps the layout's 0.2 m cells: the table spans the same 60 m.
    assert FilterConfig.from_dict({"table_width": 300}).beam.metres_per_cell == 0.2
    # A nested value is already in metres, and wins over a flat one.
    mixed = FilterConfig.from_dict({"sigma_hit": 5, "beam": {"sigma_hit": 0.3}})
    assert mixed.beam.sigma_hit == 0.3 and mixed.beam.metres_per_cell == 0.2
    # Flat cells in the table cells the file ends up with: the beam section's.
    mixed = FilterConfig.from_dict({"sigma_hit": 5, "beam": {"metres_per_cell": 0.05}})
    assert mixed.beam.sigma_hit == pytest.approx(0.25) and mixed.beam.metres_per_cell == 0.05
    assert FilterConfig.from_dict({"metres_per_cell": 0.0}).beam.metres_per_cell == 0.0  # nothing in cells
    with pytest.raises(LocalizerError, match="sigma_hit are in table cells.*metres_per_cell 0.0"):
        FilterConfig.from_dict({"sigma_hit": 5, "metres_per_cell": 0})


@pytest.mark.parametrize(
    "values, message",
    [
        ({"particle": 10}, "unknown filter parameter.*particle"),
        ({"beam": {"sigma": 1}}, r"beam: unknown parameter\(s\) sigma"),
        ({"particles": 0}, "particles must be >= 1"),
        ({"particles": 2.5}, "particles: bad value"),
        ({"method": "magic"}, "method must be one of"),
        ({"resampler": "lottery"}, "resampler"),
        ({"resample_threshold": 1.5}, "threshold must be in"),
        ({"deterministic": "yes"}, "deterministic: bad value"),
        ({"squash": True}, "squash: bad value"),
        ({"method": 3}, "method: bad value"),
        ({"odom_alpha1": -1}, "alpha1 must be >= 0"),
        ({"keep_modes": -1}, "keep_modes must be >= 0"),
        ({"mode_particles": 0}, "mode_particles must be >= 1"),
        ({"mode_log_floor": 0}, "mode_log_floor must be > 0"),
        ({"sensor_model": "sonar"}, "sensor_model must be one of"),
        ({"scan": 3}, "unknown filter parameter.*scan"),
        ({"beam": {"sigma_hit": float("nan")}}, "beam.sigma_hit: bad value"),
    ],
)
def test_bad_config(values, message):
    with pytest.raises(LocalizerError, match=message):
        FilterConfig.from_dict(values)


def test_bad_run_config():
    with pytest.raises(LocalizerError, match=r"unknown configuration key\(s\): partikles"):
        RunConfig.from_dict({"partikles": 1})
    with pytest.raises(LocalizerError, match="laser: expected a mapping"):
        RunConfig.from_dict({"laser": 5})
    with pytest.raises(LocalizerError, match="laser.offset: bad value"):
        RunConfig.from_dict({"laser": {"offset": [1, 2]}})
    with pytest.raises(LocalizerError, match="beams must be >= 1"):
        RunConfig.from_dict({"laser_beams": 0})


def test_motion_model_parameters_are_their_noise_models():
    config = FilterConfig.from_dict({"motion_model": "gaussian", "gaussian": {"k_rot": 0.3}})
    assert config.motion == GaussianNoise(k_rot=0.3)
    assert FilterConfig().motion == OdometryNoise(0.05, 0.05, 0.05, 0.01)


def test_update_gates():
    gate = UpdateParams(min_d=0.2, min_a=0.5)
    assert not gate.due([0.1, 0.1, 0.3])
    assert gate.due([0.15, 0.15, 0.0]) and gate.due([0.0, 0.0, -0.6])
    assert UpdateParams(min_d=0.0, min_a=0.0).due([0.0, 0.0, 0.0])
