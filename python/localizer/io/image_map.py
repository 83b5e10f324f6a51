"""The parameters of a plain image map (``map:`` in a configuration file, ``--resolution`` ...).

A ROS map_server YAML and a CMU ``.dat`` state their resolution, origin and thresholds; a plain
image (``.png``, ``.pgm``, ...) does not, so the user gives them. They apply to plain images only:
giving them for a map that states its own is an error, not a silent override.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from localizer.core.grid_map import Map
from localizer.core.params import Params, param
from localizer.errors import LocalizerError
from localizer.io.maps import DEFAULT_FREE_THRESH, DEFAULT_OCCUPIED_THRESH, IMAGE_SUFFIXES, load_map


@dataclass(frozen=True)
class ImageMap(Params):
    """How a plain image map lies in the world (YAML and .dat maps state it themselves)."""

    section = "map"

    resolution: float = param(0.0, "metres per pixel of a plain image map (0 = not given)")
    origin: tuple[float, float, float] = param((0.0, 0.0, 0.0), "world pose (x, y, yaw) of the image's lower-left corner, metres, radians")
    negate: bool = param(False, "light pixels are occupied instead of dark ones")
    occupied_thresh: float = param(DEFAULT_OCCUPIED_THRESH, "a pixel is occupied when its darkness (0..1) is above")
    free_thresh: float = param(DEFAULT_FREE_THRESH, "... and free when it is below (unknown between)")

    def problems(self) -> list[str]:
        problems = [] if self.resolution >= 0 else ["resolution must be > 0 metres per pixel (0 = not given)"]
        if not 0 <= self.free_thresh <= self.occupied_thresh <= 1:
            problems.append("thresholds must satisfy 0 <= free_thresh <= occupied_thresh <= 1")
        return problems

    def load(self, path: Path, given: tuple[str, ...] = ()) -> Map:
        """Load the map at ``path``: a plain image with these parameters, other formats as they say.

        Parameters
        ----------
        path : Path
        given : tuple of str
            Names of the parameters the user set (flags or the ``map:`` section): an error for a
            map that states its own.

        Raises
        ------
        LocalizerError
            For a plain image without a resolution, parameters given for a YAML or .dat map, and
            whatever :func:`localizer.io.maps.load_map` raises.
        """
        if not str(path).lower().endswith(IMAGE_SUFFIXES):
            if given:
                raise LocalizerError(
                    f"{path}: {', '.join(given)} appl{'ies' if len(given) == 1 else 'y'} to plain image maps; "
                    "this map states its own (edit its file instead)"
                )
            return load_map(path)
        if self.resolution <= 0:
            raise LocalizerError(
                f"{path}: a plain image map needs its resolution: --resolution METRES_PER_PIXEL "
                "(and --origin X Y YAW), or 'map: {resolution: ...}' in the --config file"
            )
        return load_map(path, resolution=self.resolution, origin=self.origin, negate=self.negate,
                        occupied_thresh=self.occupied_thresh, free_thresh=self.free_thresh)
