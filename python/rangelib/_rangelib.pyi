# Types of the compiled module (cpp/bindings); tests/rangelib/test_stubs.py checks them against it.
import os
from typing import Sequence, type_check_only

import numpy as np
import numpy.typing as npt

_Path = str | bytes | os.PathLike[str] | os.PathLike[bytes]
_Ranges = npt.NDArray[np.float32] | npt.NDArray[np.float64]

def hardware_threads() -> int: ...

class SensorTable:
    def __init__(self, table: npt.ArrayLike) -> None: ...
    @property
    def size(self) -> int: ...

class OccupancyGrid:
    def __init__(
        self,
        occupied: npt.ArrayLike,
        resolution: float = 1.0,
        origin: Sequence[float] = [0.0, 0.0, 0.0],
    ) -> None: ...
    @property
    def shape(self) -> tuple[int, int]: ...
    @property
    def resolution(self) -> float: ...
    @property
    def origin(self) -> tuple[float, float, float]: ...
    @property
    def occupied(self) -> npt.NDArray[np.bool_]: ...
    def distance_transform(self) -> npt.NDArray[np.float32]: ...
    def world_to_cell(self, points: npt.ArrayLike) -> npt.NDArray[np.float64]: ...
    def cell_to_world(self, cells: npt.ArrayLike) -> npt.NDArray[np.float64]: ...

@type_check_only
class _Method:
    """The queries every method shares (no such class at runtime)."""

    @property
    def grid(self) -> OccupancyGrid: ...
    @property
    def max_range(self) -> float: ...
    @property
    def memory_bytes(self) -> int: ...
    def calc_range(self, x: float, y: float, theta: float) -> float: ...
    def calc_range_many(
        self, poses: npt.ArrayLike, *, out: _Ranges | None = None, threads: int = 0
    ) -> _Ranges: ...
    def calc_range_repeat_angles(
        self,
        poses: npt.ArrayLike,
        angles: npt.ArrayLike,
        *,
        out: _Ranges | None = None,
        threads: int = 0,
    ) -> _Ranges: ...
    def eval_sensor_model(
        self,
        poses: npt.ArrayLike,
        angles: npt.ArrayLike,
        observed: npt.ArrayLike,
        table: SensorTable | npt.ArrayLike,
        *,
        metres_per_cell: float | None = None,
        sensor_offset: Sequence[float] = [0.0, 0.0, 0.0],
        squash: float = 1.0,
        log: bool = False,
        out: npt.NDArray[np.float64] | None = None,
        threads: int = 0,
    ) -> npt.NDArray[np.float64]: ...

class Bresenham(_Method):
    def __init__(self, grid: OccupancyGrid, max_range: float) -> None: ...

class RayMarching(_Method):
    def __init__(self, grid: OccupancyGrid, max_range: float) -> None: ...

class CDDT(_Method):
    def __init__(
        self,
        grid: OccupancyGrid,
        max_range: float,
        theta_bins: int = 1440,
        prune: bool = False,
        max_bytes: int = 4294967296,
    ) -> None: ...
    @staticmethod
    def build_bytes(grid: OccupancyGrid, theta_bins: int = 1440) -> int: ...
    def prune(self, free: npt.ArrayLike | None = None) -> CDDT: ...
    @property
    def pruned(self) -> bool: ...
    @property
    def theta_bins(self) -> int: ...
    @property
    def intervals(self) -> int: ...
    def save(self, path: _Path) -> None: ...
    @staticmethod
    def load(path: _Path, grid: OccupancyGrid, max_bytes: int = 4294967296) -> CDDT: ...

class GiantLUT(_Method):
    def __init__(
        self,
        grid: OccupancyGrid,
        max_range: float,
        theta_bins: int = 108,
        max_bytes: int = 4294967296,
    ) -> None: ...
    @staticmethod
    def build_bytes(grid: OccupancyGrid, theta_bins: int = 108) -> int: ...
    @property
    def theta_bins(self) -> int: ...
    def save(self, path: _Path) -> None: ...
    @staticmethod
    def load(path: _Path, grid: OccupancyGrid, max_bytes: int = 4294967296) -> GiantLUT: ...

class LikelihoodField:
    def __init__(self, grid: OccupancyGrid, max_dist: float = 2.0, unknown: npt.ArrayLike | None = None) -> None: ...
    @property
    def grid(self) -> OccupancyGrid: ...
    @property
    def max_dist(self) -> float: ...
    @property
    def unknown_is_far(self) -> bool: ...
    @property
    def memory_bytes(self) -> int: ...
    def distance(self, points: npt.ArrayLike) -> npt.NDArray[np.float64]: ...
    def eval_sensor_model(
        self,
        poses: npt.ArrayLike,
        angles: npt.ArrayLike,
        ranges: npt.ArrayLike,
        *,
        sigma_hit: float,
        z_hit: float,
        z_rand: float,
        range_max: float,
        laser_pose: Sequence[float] = [0.0, 0.0, 0.0],
        squash: float = 1.0,
        log: bool = True,
        threads: int = 0,
        out: npt.NDArray[np.float64] | None = None,
        beam_skip: tuple[float, float, float] | None = None,
        skipped: npt.NDArray[np.bool_] | None = None,
    ) -> npt.NDArray[np.float64]: ...

class LogOddsGrid:
    def __init__(
        self,
        shape: Sequence[int],
        resolution: float,
        origin: Sequence[float] = [0.0, 0.0, 0.0],
        *,
        l_occ: float = 0.8472978603872037,
        l_free: float = -0.4054651081081643,
        l_0: float = 0.0,
        l_min: float = -2.0,
        l_max: float = 3.5,
        alpha: float = 0.0,
        clear_range: float = 0.0,
    ) -> None: ...
    @property
    def shape(self) -> tuple[int, int]: ...
    @property
    def resolution(self) -> float: ...
    @property
    def origin(self) -> tuple[float, float, float]: ...
    @property
    def params(self) -> dict[str, float]: ...
    @property
    def logodds(self) -> npt.NDArray[np.float32]: ...
    def integrate(
        self,
        poses: npt.ArrayLike,
        angles: npt.ArrayLike,
        ranges: npt.ArrayLike,
        max_range: float,
        *,
        threads: int = 0,
    ) -> None: ...

_Estimate = tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], float, int]

class ResamplePlan:
    def __init__(
        self,
        sampler: str,
        *,
        threshold: float,
        cell_xy: float,
        cell_theta: float,
        epsilon: float,
        z: float,
        low: int,
        high: int,
        keep_modes: int = 0,
        mode_particles: int = 100,
        wanted: int = 0,
        log_floor: float = 100.0,
    ) -> None: ...
    @property
    def threshold(self) -> float: ...

class FilterCore:
    def __init__(self, seed: int) -> None: ...
    @property
    def size(self) -> int: ...
    @property
    def seed(self) -> int: ...
    @property
    def streams(self) -> int: ...
    @property
    def particles(self) -> npt.NDArray[np.float64]: ...
    @property
    def weights(self) -> npt.NDArray[np.float64]: ...
    @property
    def ess(self) -> float: ...
    def log_likelihoods(self) -> npt.NDArray[np.float64]: ...
    def set_particles(self, poses: npt.ArrayLike) -> None: ...
    def set_weights(self, weights: npt.ArrayLike) -> None: ...
    def predict(self, delta: tuple[float, float, float], *, threads: int = 0) -> None: ...
    def predict_gaussian(
        self,
        delta: tuple[float, float, float],
        *,
        sigma_x: float,
        sigma_y: float,
        sigma_theta: float,
        k_trans: float,
        k_rot: float,
        threads: int = 0,
    ) -> None: ...
    def predict_odometry(
        self,
        delta: tuple[float, float, float],
        *,
        alpha1: float,
        alpha2: float,
        alpha3: float,
        alpha4: float,
        threads: int = 0,
    ) -> None: ...
    def weigh(self, *, threads: int = 0) -> float | None: ...
    def update(self, plan: ResamplePlan, *, threads: int = 0) -> tuple[float | None, bool]: ...
    def resample_by(self, plan: ResamplePlan, *, count: int | None = None, threads: int = 0) -> bool: ...
    def kld_count(
        self,
        sampler: str,
        draw: int,
        *,
        cell_xy: float,
        cell_theta: float,
        epsilon: float,
        z: float,
        low: int,
        high: int,
        threads: int = 0,
    ) -> int: ...
    def draw(self, sampler: str, count: int, *, threads: int = 0) -> npt.NDArray[np.int64]: ...
    def resample(
        self,
        sampler: str,
        count: int,
        *,
        keep_modes: int = 0,
        mode_particles: int = 100,
        wanted: int = 0,
        log_floor: float = 100.0,
        cell_xy: float = 0.5,
        cell_theta: float = 0.17453292519943295,
        threads: int = 0,
    ) -> bool: ...
    def replace(self, indices: npt.ArrayLike, poses: npt.ArrayLike) -> None: ...
    def estimate(
        self, cluster: bool, *, cell_xy: float = 0.5, cell_theta: float = 0.17453292519943295, threads: int = 0
    ) -> _Estimate: ...

def philox4x32(seed: int, stream: int, index: int) -> tuple[int, int, int, int]: ...
def sampler_uniforms(seed: int, stream: int, count: int) -> npt.NDArray[np.float64]: ...
def draw(
    sampler: str, weights: npt.ArrayLike, n: int, *, seed: int, stream: int, threads: int = 0
) -> npt.NDArray[np.int64]: ...
def draw_counts(
    sampler: str, weights: npt.ArrayLike, n: int, *, seed: int, stream: int, threads: int = 0
) -> npt.NDArray[np.int64]: ...
def cluster_labels(poses: npt.ArrayLike, cell_xy: float, cell_theta: float, *, threads: int = 0) -> npt.NDArray[np.int64]: ...
def occupied_buckets(poses: npt.ArrayLike, cell_xy: float, cell_theta: float, *, threads: int = 0) -> int: ...
def kld_particles(bins: int, epsilon: float, z: float, low: int, high: int) -> int: ...
def estimate_pose(
    poses: npt.ArrayLike,
    weights: npt.ArrayLike,
    cluster: bool,
    *,
    cell_xy: float = 0.5,
    cell_theta: float = 0.17453292519943295,
    threads: int = 0,
) -> _Estimate: ...
