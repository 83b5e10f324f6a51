"""range_libc side by side: the harness's end of ``range_libc_worker``'s protocol.

range_libc lives in a venv of its own (``DEST/venv``, built by
/work/shared/tools/range_libc/build.sh), so ``RangeLibc`` runs ``range_libc_worker.py`` there as
a subprocess, hands it the map and the harness's queries as files, and asks it to time one call
at a time, so that its calls and ours can alternate in one run.

range_libc's frame: for a map image loaded from a PNG its poses are ``(row, column, heading)``
in pixels with the image's top row at row 0, the heading turning from +row towards +column;
ranges and max range are in pixels. It is known to fail on non-square maps and off-map queries
(DESIGN.md), so both are refused here.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

import rangelib

WORKER = Path(__file__).with_name("range_libc_worker.py")


def to_range_libc_frame(grid: rangelib.OccupancyGrid, poses: np.ndarray) -> np.ndarray:
    """World poses in range_libc's frame for ``grid`` saved as ``save_map_image`` saves it.

    Parameters
    ----------
    grid : rangelib.OccupancyGrid
        The grid; its top row is the image's row 0.
    poses : ndarray, shape (N, 3)
        ``(x, y, theta)``, metres and radians, world frame; inside the grid.

    Returns
    -------
    ndarray, shape (N, 3), float32
        ``(row, column, heading)``: pixels from the image's top-left corner, radians.
    """
    poses = np.asarray(poses, np.float64)
    cells = grid.world_to_cell(poses[:, :2])  # (column, cells up from the bottom)
    h, w = grid.shape
    if not np.all((cells >= 0) & (cells < [w, h])):
        raise ValueError("range_libc is only given queries inside the grid (it fails on others)")
    heading = poses[:, 2] - grid.origin[2] + np.pi / 2
    return np.ascontiguousarray(np.c_[h - cells[:, 1], cells[:, 0], heading], np.float32)


def save_map_image(grid: rangelib.OccupancyGrid, path: Path) -> None:
    """``grid`` as a PNG range_libc reads: occupied cells black (0), free white (255), top row first."""
    h, w = grid.shape
    if h != w:
        raise ValueError(f"range_libc needs a square map (it fails on others); this one is {h} x {w} cells")
    Image.fromarray(np.where(np.flipud(grid.occupied), 0, 255).astype(np.uint8)).save(path)


class RangeLibc:
    """A range_libc worker process on one map and one set of queries.

    Parameters
    ----------
    dest : str or Path
        A range_libc build: ``DEST/pywrapper`` holds the module, ``DEST/venv/bin/python`` runs it.
    """

    def __init__(self, dest: str | Path) -> None:
        dest = Path(dest)
        python = dest / "venv" / "bin" / "python"
        if not python.exists() or not (dest / "pywrapper").is_dir():
            raise ValueError(f"{dest} is not a range_libc build (no venv/bin/python or pywrapper; see its build.sh)")
        self._process = subprocess.Popen(
            [str(python), str(WORKER), str(dest)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
        )

    def request(self, op: str, **fields: Any) -> dict[str, Any]:
        """Sends one request and returns the worker's reply; raises RuntimeError on its errors."""
        assert self._process.stdin is not None and self._process.stdout is not None
        self._process.stdin.write(json.dumps({"op": op, **fields}) + "\n")
        self._process.stdin.flush()
        line = self._process.stdout.readline()
        if not line:
            raise RuntimeError(f"the range_libc worker exited (status {self._process.wait()}) on {op!r}")
        reply = json.loads(line)
        if "error" in reply:
            raise RuntimeError(f"range_libc worker, {op}: {reply['error']}")
        return reply

    def load(
        self,
        grid: rangelib.OccupancyGrid,
        directory: Path,
        poses: np.ndarray,
        fan_poses: np.ndarray,
        angles: np.ndarray,
        observed: np.ndarray,
        table: np.ndarray,
    ) -> None:
        """Gives the worker the map and the queries, saved in ``directory``.

        Parameters
        ----------
        poses, fan_poses : ndarray, shape (N, 3) and (P, 3)
            Random queries and fan poses, world frame, metres and radians.
        angles : ndarray, shape (K,)
            Beam angles relative to the heading, radians.
        observed : ndarray, shape (K,)
            Observed ranges, metres.
        table : ndarray, shape (T, T)
            The sensor table indexed ``[observed, expected]`` in cells.
        """
        directory = Path(directory)
        save_map_image(grid, directory / "map.png")
        arrays = {
            "many": to_range_libc_frame(grid, poses),
            "fan_poses": to_range_libc_frame(grid, fan_poses),
            "angles": np.asarray(angles, np.float32),
            "observed": np.asarray(observed, np.float32) / np.float32(grid.resolution),
            "table": np.ascontiguousarray(table, np.float64),
        }
        for name, array in arrays.items():
            np.save(directory / f"{name}.npy", array)
        self.request("load", map=str(directory / "map.png"), dir=str(directory))
        self._directory = directory

    def build(self, method: str, max_range_cells: float, theta_bins: int) -> float:
        """Builds range_libc's ``method`` (a name of rangelib.bench.METHODS); CPU seconds."""
        reply = self.request("build", method=method, max_range=max_range_cells, theta_bins=theta_bins)
        return float(reply["seconds"])

    def time(self, call: str, cpu: bool) -> float:
        """Seconds of one ``call`` ("many", "repeat" or "sensor"): the worker's CPU or wall time."""
        return float(self.request("time", call=call, clock="cpu" if cpu else "wall")["seconds"])

    def ranges(self) -> np.ndarray:
        """``calc_range_many`` of the loaded queries, shape (N,), in cells."""
        path = self._directory / "ranges.npy"
        self.request("ranges", out=str(path))
        return np.load(path).astype(np.float64)

    def close(self) -> None:
        """Ends the worker."""
        stdin, stdout = self._process.stdin, self._process.stdout
        assert stdin is not None and stdout is not None
        try:
            if self._process.poll() is None:
                stdin.write(json.dumps({"op": "quit"}) + "\n")
            stdin.close()
        except BrokenPipeError:  # it has already exited
            pass
        self._process.wait()
        stdout.close()

    def __enter__(self) -> RangeLibc:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
