"""Fixtures shared by the rangelib and localizer tests: maps read once, on first use, and the
table of ray-casting methods (the registry the localizer builds its casters from)."""

from __future__ import annotations

from typing import Any

import pytest

import rangelib
from localizer.core.casters import METHODS, make_caster
from localizer.core.grid_map import Map
from localizer.io.maps import load_map
from shared_data import CDDT_MAPS, DATA, image_grid


@pytest.fixture(scope="session")
def synthetic_grid() -> rangelib.OccupancyGrid:
    """The CDDT paper's 1024 x 1024 synthetic map at 5 cm, origin (0, 0, 0)."""
    return image_grid(CDDT_MAPS / "synthetic.map.png", 0.05)


@pytest.fixture(scope="session")
def basement_grid() -> rangelib.OccupancyGrid:
    """range_libc's 1200 x 1200 basement benchmark map at 5 cm."""
    return image_grid(CDDT_MAPS / "basement_hallways_5cm.png", 0.05)


@pytest.fixture(scope="session")
def basement_map() -> Map:
    """The MIT Stata basement (map_server YAML, origin yaw 3.14)."""
    return load_map(DATA / "mit-stata" / "basement_fixed.map.yaml")


@pytest.fixture(scope="session")
def wean_map() -> Map:
    """The CMU Wean Hall map (beesoft .dat)."""
    return load_map(DATA / "cmu-wean" / "wean.dat.gz")


@pytest.fixture(params=list(METHODS))
def method(request: pytest.FixtureRequest) -> str:
    """Each ray-casting method name of the registry in turn."""
    return request.param


@pytest.fixture
def caster_of(method: str) -> Any:
    """Build ``method``'s caster: ``caster_of(grid, max_range, theta_bins=0)``."""

    def build(grid: rangelib.OccupancyGrid, max_range: float, theta_bins: int = 0) -> Any:
        return make_caster(grid, method, max_range, theta_bins)

    return build


@pytest.fixture(scope="session")
def ray_local():
    """One local Ray instance with 2 CPUs for the whole session (its start-up costs seconds), shut
    down at the end. The test extra installs Ray, so CI runs these tests."""
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, logging_level="WARNING")
    yield ray
    ray.shutdown()


@pytest.fixture(scope="session", autouse=True)
def user_cache(tmp_path_factory: pytest.TempPathFactory) -> Any:
    """The user's cache directory (XDG_CACHE_HOME) of the session, and of the commands it starts:
    a temporary one, so that tests neither fill nor read the real one."""
    with pytest.MonkeyPatch.context() as patch:
        directory = tmp_path_factory.mktemp("xdg-cache")
        patch.setenv("XDG_CACHE_HOME", str(directory))
        yield directory
