"""CMU robot logs (``robotdata*.log[.gz]``): odometry and laser records, read as a stream.

The format (``FORMAT.txt`` of the CMU 16-831 data): one record per line,

- ``O x y theta ts``: odometry pose and timestamp;
- ``L x y theta xl yl thetal r1 .. rK ts``: the robot pose and the laser pose when the scan was
  taken, ``K`` ranges counter-clockwise from the right, and the timestamp.

Positions and ranges are in centimetres in the files and in metres here; angles are radians and
timestamps seconds in both. Poses are in the odometry frame, whose only meaning in a map is the
increments between them.
"""

from __future__ import annotations

import gzip
import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Union

import numpy as np

from localizer.errors import LocalizerError

CM_PER_M = 100.0


@dataclass(frozen=True)
class LaserLayout:
    """Geometry of a planar laser scanner, in the CMU logs' convention.

    The ``beams`` readings of a scan are spread counter-clockwise over ``fov``, the first at
    ``-fov / 2`` and one every ``fov / beams`` (so the CMU laser's 180 beams run from -90 to +89
    degrees).

    Attributes
    ----------
    beams : int
        Readings per scan.
    fov : float
        Field of view, radians.
    offset : tuple of float
        Laser pose ``(x, y, theta)`` in the robot frame, metres and radians.
    max_range : float
        Readings at or above it hit nothing (saturated), metres.
    """

    beams: int
    fov: float
    offset: tuple[float, float, float]
    max_range: float

    def angles(self) -> np.ndarray:
        """Beam angles relative to the laser heading, shape (beams,), radians."""
        return -self.fov / 2 + (self.fov / self.beams) * np.arange(self.beams)


#: The SICK laser of the CMU Wean Hall robot: 180 beams from -90 deg, one per degree, 25 cm
#: ahead of the robot centre, saturating at 8183 cm (robotdata2 also reports 8187-8191 cm for
#: nothing hit: readings at or above ``max_range`` are saturated).
CMU_LASER = LaserLayout(beams=180, fov=math.pi, offset=(0.25, 0.0, 0.0), max_range=81.83)


@dataclass(frozen=True)
class Odometry:
    """An ``O`` record.

    Attributes
    ----------
    t : float
        Timestamp, seconds.
    pose : ndarray, shape (3,)
        Odometry pose ``(x, y, theta)``, metres and radians.
    line : int
        Line number in the file (1-based); 0 for records not read from a file.
    """

    t: float
    pose: np.ndarray
    line: int = 0


@dataclass(frozen=True)
class Laser:
    """An ``L`` record.

    Attributes
    ----------
    t : float
        Timestamp, seconds.
    pose : ndarray, shape (3,)
        Odometry pose of the robot when the scan was taken, metres and radians.
    laser_pose : ndarray, shape (3,)
        Odometry pose of the laser when the scan was taken, metres and radians.
    ranges : ndarray, shape (K,)
        Readings counter-clockwise from the first beam, metres.
    line : int
        Line number in the file (1-based); 0 for records not read from a file.
    """

    t: float
    pose: np.ndarray
    laser_pose: np.ndarray
    ranges: np.ndarray
    line: int = 0


Record = Union[Odometry, Laser]


def _open_text(path: Path) -> IO[str]:
    """Open a log as text, gunzipping it when it starts with the gzip magic bytes."""
    try:
        with open(path, "rb") as raw:
            magic = raw.read(2)
        if magic == b"\x1f\x8b":
            return gzip.open(path, "rt", encoding="ascii", errors="replace")
        return open(path, "rt", encoding="ascii", errors="replace")
    except FileNotFoundError:
        raise LocalizerError(f"{path}: no such log file") from None
    except IsADirectoryError:
        raise LocalizerError(f"{path}: is a directory, not a log file") from None
    except OSError as error:
        raise LocalizerError(f"{path}: cannot read log: {error.strerror or error}") from None


def _pose_m(values: list[float]) -> np.ndarray:
    """(x cm, y cm, theta rad) -> (x m, y m, theta rad)."""
    return np.array([values[0] / CM_PER_M, values[1] / CM_PER_M, values[2]])


def parse_cmu_line(text: str, line: int = 0) -> Record | None:
    """One log line -> its record, ``None`` for a blank line.

    Raises
    ------
    ValueError
        With a short reason, when the line is not a well-formed ``O`` or ``L`` record.
    """
    fields = text.split()
    if not fields:
        return None
    kind, rest = fields[0], fields[1:]
    try:
        values = [float(v) for v in rest]
    except ValueError:
        raise ValueError("a field is not a number") from None
    if not all(math.isfinite(v) for v in values):
        raise ValueError("a field is not finite")
    if kind == "O":
        if len(values) != 4:
            raise ValueError(f"an O line has 4 numbers (x y theta ts), found {len(values)}")
        return Odometry(t=values[3], pose=_pose_m(values[:3]), line=line)
    if kind == "L":
        if len(values) < 8:
            raise ValueError(f"an L line has 6 pose values, the ranges and ts, found {len(values)} numbers")
        ranges = np.array(values[6:-1]) / CM_PER_M
        if np.any(ranges < 0):
            raise ValueError("a range is negative")
        return Laser(t=values[-1], pose=_pose_m(values[:3]), laser_pose=_pose_m(values[3:6]), ranges=ranges, line=line)
    raise ValueError(f"unknown record type {kind[:20]!r} (expected O or L)")


class CmuLogReader(Iterator[Record]):
    """Streaming iterator over the records of a CMU log, plain or gzipped.

    Parameters
    ----------
    path : str or Path
        The log file.
    skip_bad_lines : bool
        Skip malformed lines (their numbers are kept in ``bad_lines``) instead of raising.

    Raises
    ------
    LocalizerError
        On a missing or unreadable file, and on a malformed line (naming the file and line) unless
        ``skip_bad_lines``.
    """

    def __init__(self, path: str | Path, *, skip_bad_lines: bool = False) -> None:
        self.path = Path(path)
        self.skip_bad_lines = skip_bad_lines
        self.bad_lines: list[int] = []
        self._file = _open_text(self.path)
        self._line = 0

    def __iter__(self) -> "CmuLogReader":
        return self

    def __next__(self) -> Record:
        while True:
            try:
                text = self._file.readline()
            except (OSError, EOFError) as error:
                self.close()
                raise LocalizerError(f"{self.path}: cannot read past line {self._line}: {error}") from None
            if not text:
                self.close()
                raise StopIteration
            self._line += 1
            try:
                record = parse_cmu_line(text, self._line)
            except ValueError as error:
                if not self.skip_bad_lines:
                    self.close()
                    raise LocalizerError(
                        f"{self.path}:{self._line}: malformed log line: {error} "
                        "(--skip-bad-lines skips such lines)"
                    ) from None
                self.bad_lines.append(self._line)
                continue
            if record is not None:
                return record

    def close(self) -> None:
        """Close the file (done automatically at the end or on an error)."""
        self._file.close()

    def __enter__(self) -> "CmuLogReader":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_cmu_log(path: str | Path, *, skip_bad_lines: bool = False) -> CmuLogReader:
    """Stream the records of a CMU log (plain or ``.gz``); see :class:`CmuLogReader`."""
    return CmuLogReader(path, skip_bad_lines=skip_bad_lines)


def _format_pose(pose: np.ndarray) -> str:
    """(x m, y m, theta rad) -> "x y theta" in centimetres and radians."""
    x, y, theta = pose
    return f"{x * CM_PER_M:.6f} {y * CM_PER_M:.6f} {theta:.9f}"


def format_cmu_line(record: Record) -> str:
    """A record -> its log line (centimetres, no newline)."""
    if isinstance(record, Odometry):
        return f"O {_format_pose(record.pose)} {record.t:.6f}"
    # Ranges to 0.01 mm, printed without trailing zeros (the CMU files hold whole centimetres).
    ranges = " ".join(f"{r:.3f}".rstrip("0").rstrip(".") for r in np.asarray(record.ranges) * CM_PER_M)
    return f"L {_format_pose(record.pose)} {_format_pose(record.laser_pose)} {ranges} {record.t:.6f}"


def write_cmu_log(path: str | Path, records: Iterable[Record]) -> int:
    """Write records as a CMU log (centimetres, as the CMU files); gzipped if ``path`` ends in .gz.

    Returns
    -------
    int
        The number of records written.
    """
    path = Path(path)
    opener = gzip.open if path.suffix == ".gz" else open
    count = 0
    with opener(path, "wt", encoding="ascii") as out:
        for record in records:
            out.write(format_cmu_line(record) + "\n")
            count += 1
    return count


def count_scans(path: str | Path) -> int:
    """Number of ``L`` lines of a log (a quick pass, for progress bars); malformed lines count too."""
    with _open_text(Path(path)) as f:
        try:
            return sum(1 for line in f if line.lstrip().startswith("L"))
        except (OSError, EOFError) as error:
            raise LocalizerError(f"{path}: cannot read: {error}") from None
