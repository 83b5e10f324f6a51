"""Occupancy-grid mapping with known poses: scans at map-frame poses -> a log-odds grid -> a map.

:mod:`~localizer.mapping.config` holds the parameters (the inverse sensor model, thresholds),
:mod:`~localizer.mapping.poses` matches scans to a trajectory by stamp, and
:mod:`~localizer.mapping.builder` integrates them (:class:`rangelib.LogOddsGrid`, the C++ kernel)
into a :class:`~localizer.core.grid_map.Map`. Scans come from any iterable of records, so any
reader (CMU logs, ROS bags, a simulation) feeds it.
"""

from localizer.mapping.builder import MapBuilder, build_map, scan_extent
from localizer.mapping.config import MappingConfig
from localizer.mapping.poses import PosedScans, match_scans

__all__ = ["MapBuilder", "MappingConfig", "PosedScans", "build_map", "match_scans", "scan_extent"]
