"""ParticleFilter options that only the configuration tests named, each with its effect on the
filter: the Gaussian motion model's sigmas, the casters' heading bins, KLD-sampling's epsilon
and z, the estimator and its cluster size."""

from __future__ import annotations

import numpy as np
import pytest
from drives import room_map

from localizer.core.config import FilterConfig
from localizer.core.filter import ParticleFilter


def pf(**changes) -> ParticleFilter:
    return ParticleFilter(room_map(), FilterConfig().updated({"ray_casting.threads": 1, **changes}), range_max=8.0)


def test_the_gaussian_motion_model_spreads_particles_by_its_sigmas() -> None:
    f = pf(motion_model="gaussian", particles=40_000, initial_particles_factor=1.0, **{
        "gaussian.sigma_x": 0.02, "gaussian.sigma_y": 0.05, "gaussian.sigma_theta": 0.1,
        "gaussian.k_trans": 0.0, "gaussian.k_rot": 0.0})
    f.particles = np.tile([2.0, 3.0, 0.0], (f.n, 1))  # heading 0: robot axes are the map's
    f.predict(np.array([0.5, 0.0, 0.0]))
    np.testing.assert_allclose(f.particles.std(axis=0), [0.02, 0.05, 0.1], rtol=0.03)
    np.testing.assert_allclose(f.particles.mean(axis=0), [2.5, 3.0, 0.0], atol=2e-3)


def test_theta_bins_reach_the_beam_models_caster() -> None:
    assert pf(**{"ray_casting.theta_bins": 36}).sensor_model.caster.theta_bins == 36
    assert pf(**{"ray_casting.theta_bins": 0}).sensor_model.caster.theta_bins == 1440  # rangelib's default


def kld_size(**changes) -> int:
    f = pf(particles=100, initial_particles_factor=200.0, **{"resampling.keep_modes": 0, **changes})
    f.initialize_global()  # 20,000 particles over the room: many occupied bins
    f.resample()
    return f.n


def test_kld_sampling_sizes_the_cloud_by_epsilon_and_z() -> None:
    base = kld_size(**{"resampling.kld_epsilon": 0.5})  # under the 20,000 cap
    assert 100 < base < 20_000
    # n ~ (k - 1) / (2 epsilon) (Fox 2003): ten times the bound, a tenth of the particles.
    assert kld_size(**{"resampling.kld_epsilon": 5.0}) == pytest.approx(base / 10, rel=0.05)
    assert kld_size(**{"resampling.kld_epsilon": 0.5, "resampling.kld_z": 4.0}) > base  # a higher quantile asks for more


def test_the_mean_estimator_averages_where_the_cluster_one_picks_the_heaviest() -> None:
    heavy, light = np.array([2.0, 3.0, 0.2]), np.array([8.0, 5.0, 0.2])
    for estimator, expected in (("mean", 0.6 * heavy + 0.4 * light), ("cluster", heavy)):
        f = pf(particles=1000, initial_particles_factor=1.0, **{"estimate.estimator": estimator})
        f.particles = np.vstack([np.tile(heavy, (500, 1)), np.tile(light, (500, 1))])
        f.weights = np.r_[np.full(500, 0.6 / 500), np.full(500, 0.4 / 500)]
        np.testing.assert_allclose(f.estimate().pose, expected, atol=1e-9)
    # Clusters of 7 m buckets join the two: the cluster estimator then averages them too.
    f = pf(particles=1000, initial_particles_factor=1.0, **{"estimate.cluster_xy": 7.0})
    f.particles = np.vstack([np.tile(heavy, (500, 1)), np.tile(light, (500, 1))])
    f.weights = np.r_[np.full(500, 0.6 / 500), np.full(500, 0.4 / 500)]
    np.testing.assert_allclose(f.estimate().pose[:2], (0.6 * heavy + 0.4 * light)[:2], atol=1e-9)
