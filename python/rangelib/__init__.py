"""rangelib: fast 2D ray casting on occupancy grids.

The ray casters share one batched API (``calc_range``, ``calc_range_many``,
``calc_range_repeat_angles``, ``eval_sensor_model``) over numpy arrays, in the world frame
(metres, radians); the work is done in C++ with the GIL released.
"""

from rangelib._rangelib import (
    CDDT,
    Bresenham,
    FilterCore,
    GiantLUT,
    LikelihoodField,
    LogOddsGrid,
    OccupancyGrid,
    RayMarching,
    ResamplePlan,
    SensorTable,
    cluster_labels,
    draw,
    draw_counts,
    estimate_pose,
    hardware_threads,
    kld_particles,
    occupied_buckets,
    philox4x32,
    sampler_uniforms,
)

__all__ = ["OccupancyGrid", "Bresenham", "RayMarching", "CDDT", "GiantLUT", "SensorTable", "LikelihoodField", "LogOddsGrid",
           "hardware_threads", "FilterCore", "ResamplePlan", "philox4x32", "sampler_uniforms", "draw", "draw_counts", "cluster_labels",
           "occupied_buckets", "kld_particles", "estimate_pose"]
