"""CMU robot logs (``robotdata*.log[.gz]``): odometry and laser records, read as a stream.

The format (``FORMAT.txt`` of the CMU 16-831 data): one record per line,

- ``O x y theta ts``: odometry pose and timestamp;
- ``L x y theta xl yl thetal r1 .. rK ts``: the robot pose and the laser pose when the scan was
  taken, ``K`` ranges counter-clockwise from the right, and the timestamp;
- ``LM x y theta n id1 r1 phi1 .. idn rn phin ts`` (this project's extension, not in the CMU
  files): the robot pose and ``n`` range-bearing landmark observations made from the robot
  centre, each a landmark id (-1: unknown), a range and a bearing relative to the robot heading
  (:class:`~localizer.io.records.LandmarkObservation`).

Positions and ranges are in centimetres in the files and in metres here; angles are radians and
timestamps seconds in both. Poses are in the odometry frame, whose only meaning in a map is the
increments between them. The file does not say which laser took the scans: the reader is told
(a :class:`~localizer.io.records.LaserLayout`, the CMU robot's by default) and yields
:class:`~localizer.io.records.Scan` records that carry it.
"""

from __future__ import annotations

import gzip
import math
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import IO

import numpy as np

from localizer.core.se2 import compose, relative
from localizer.errors import LocalizerError
from localizer.io.records import LandmarkObservation, LaserLayout, Odometry, Record, Scan

CM_PER_M = 100.0
#: Largest reading or odometry coordinate taken as real, metres: beyond it a value is corrupt
#: (and would overflow float32 arithmetic downstream).
MAX_VALUE_M = 1e5


#: The SICK laser of the CMU Wean Hall robot (:class:`LaserLayout`'s defaults).
CMU_LASER = LaserLayout()

# How far a log's laser pose (from its L lines) may be from the layout's mount, metres: the CMU
# logs interpolate both poses, so they agree to a few millimetres.
MOUNT_TOLERANCE = 0.05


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


def _fields(text: str) -> tuple[str, list[float]] | None:
    """A line's record type and its numbers, ``None`` for a blank line (ValueError if malformed)."""
    fields = text.split()
    if not fields:
        return None
    try:
        values = [float(v) for v in fields[1:]]
    except ValueError:
        raise ValueError("a field is not a number") from None
    if not all(math.isfinite(v) for v in values):
        raise ValueError("a field is not finite")
    kind = fields[0]
    if kind == "O" and len(values) != 4:
        raise ValueError(f"an O line has 4 numbers (x y theta ts), found {len(values)}")
    if kind == "L" and len(values) < 8:
        raise ValueError(f"an L line has 6 pose values, the ranges and ts, found {len(values)} numbers")
    if kind == "LM" and (len(values) < 5 or values[3] != int(values[3]) or len(values) != 5 + 3 * int(values[3])):
        raise ValueError(f"an LM line has x y theta n, n (id r phi) and ts, found {len(values)} numbers")
    if kind not in ("O", "L", "LM"):
        raise ValueError(f"unknown record type {kind[:20]!r} (expected O, L or LM)")
    return kind, values


def parse_cmu_line(text: str, laser: LaserLayout = CMU_LASER, source: str = "") -> Record | None:
    """One log line -> its record (a scan of ``laser``), ``None`` for a blank line.

    Raises
    ------
    ValueError
        With a short reason, when the line is not a well-formed ``O`` or ``L`` record.
    """
    parsed = _fields(text)
    if parsed is None:
        return None
    kind, values = parsed
    if max(abs(v) for v in values[:6 if kind == "L" else 3]) > MAX_VALUE_M * CM_PER_M:
        raise ValueError(f"a pose coordinate is over {MAX_VALUE_M:g} m")
    if kind == "O":
        return Odometry(stamp=values[3], pose=_pose_m(values[:3]), source=source)
    if kind == "LM":
        return _landmark_observation(values, source)
    ranges = np.array(values[6:-1]) / CM_PER_M
    if np.any(ranges < 0):
        raise ValueError("a range is negative")
    if np.any(ranges > MAX_VALUE_M):
        raise ValueError(f"a range is over {MAX_VALUE_M:g} m ({ranges.max() * CM_PER_M:g} cm): not a laser reading")
    return laser.scan(values[-1], ranges, _pose_m(values[:3]), source)


def _landmark_observation(values: list[float], source: str) -> LandmarkObservation:
    """An LM line's numbers -> its record (ValueError if malformed)."""
    triples = np.array(values[4:-1]).reshape(-1, 3)
    ids = triples[:, 0]
    if np.any(ids != np.round(ids)) or np.any(ids < -1):
        raise ValueError("a landmark id is not an integer >= -1")
    if np.any(triples[:, 1] < 0):
        raise ValueError("a landmark range is negative")
    return LandmarkObservation(
        values[-1], _pose_m(values[:3]), ids.astype(np.int64), triples[:, 1] / CM_PER_M, triples[:, 2].copy(), source=source
    )


class CmuLogReader(Iterator[Record]):
    """Streaming iterator over the records of a CMU log, plain or gzipped.

    Parameters
    ----------
    path : str or Path
        The log file.
    laser : LaserLayout
        The laser that took the scans (beam angles, range limit, mount pose).
    skip_bad_lines : bool
        Skip malformed lines (their numbers are kept in ``bad_lines``) instead of raising.

    Raises
    ------
    LocalizerError
        On a missing or unreadable file; on a malformed line (naming the file and line) unless
        ``skip_bad_lines``; on a scan whose beam count is not the laser's, or a first scan whose
        laser pose on the robot is not the layout's mount.
    """

    def __init__(self, path: str | Path, *, laser: LaserLayout = CMU_LASER, skip_bad_lines: bool = False) -> None:
        self.path = Path(path)
        self.laser = laser
        self.skip_bad_lines = skip_bad_lines
        self.bad_lines: list[int] = []
        self._file = _open_text(self.path)
        self._line = 0
        self._scans = 0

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
            where = f"{self.path}:{self._line}"
            try:
                record = parse_cmu_line(text, self.laser, where)
            except ValueError as error:
                if not self.skip_bad_lines:
                    self.close()
                    raise LocalizerError(
                        f"{self.path}:{self._line}: malformed log line: {error} "
                        "(--skip-bad-lines skips such lines)"
                    ) from None
                self.bad_lines.append(self._line)
                continue
            if isinstance(record, Scan):
                self._check_scan(record, text)
            if record is not None:
                return record

    def _check_scan(self, scan: Scan, text: str) -> None:
        """The scan is of :attr:`laser`: its beam count, and (first scan) its mount on the robot."""
        if len(scan.ranges) != self.laser.beams:
            self.close()
            raise LocalizerError(
                f"{scan.source}: a scan has {len(scan.ranges)} ranges but the laser has {self.laser.beams} beams"
            )
        self._scans += 1
        if self._scans == 1:
            values = [float(v) for v in text.split()[1:7]]
            seen = relative(_pose_m(values[:3]), _pose_m(values[3:6]))
            mount = np.asarray(self.laser.offset, dtype=float)
            if np.hypot(*(seen[:2] - mount[:2])) > MOUNT_TOLERANCE:
                self.close()
                raise LocalizerError(
                    f"{scan.source}: the log's laser sits at ({seen[0]:.3f}, {seen[1]:.3f}) m on the robot but the "
                    f"configured laser offset is ({mount[0]:.3f}, {mount[1]:.3f}) m"
                )

    def close(self) -> None:
        """Close the file (done automatically at the end or on an error)."""
        self._file.close()

    def __enter__(self) -> "CmuLogReader":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_cmu_log(path: str | Path, *, laser: LaserLayout = CMU_LASER, skip_bad_lines: bool = False) -> CmuLogReader:
    """Stream the records of a CMU log (plain or ``.gz``); see :class:`CmuLogReader`."""
    return CmuLogReader(path, laser=laser, skip_bad_lines=skip_bad_lines)


def _format_pose(pose: np.ndarray) -> str:
    """(x m, y m, theta rad) -> "x y theta" in centimetres and radians."""
    x, y, theta = pose
    return f"{x * CM_PER_M:.6f} {y * CM_PER_M:.6f} {theta:.9f}"


def format_cmu_line(record: Record) -> str:
    """A record -> its log line (centimetres, no newline); a scan's laser pose is its odometry
    pose composed with its mount."""
    if isinstance(record, Odometry):
        return f"O {_format_pose(record.pose)} {record.stamp:.6f}"
    if isinstance(record, LandmarkObservation):
        if np.any(np.asarray(record.sensor_pose) != 0):
            raise LocalizerError(f"{record.source or 'a landmark observation'}: an LM line holds observations from the robot centre only")
        triples = " ".join(
            f"{int(i)} {r * CM_PER_M:.6f} {phi:.9f}" for i, r, phi in zip(record.ids, record.ranges, record.bearings)
        )
        return f"LM {_format_pose(record.odometry)} {len(record.ids)} {triples + ' ' if triples else ''}{record.stamp:.6f}"
    # Ranges to 0.01 mm, printed without trailing zeros (the CMU files hold whole centimetres).
    ranges = " ".join(f"{r:.3f}".rstrip("0").rstrip(".") for r in np.asarray(record.ranges) * CM_PER_M)
    laser_pose = compose(record.odometry, record.laser_pose)
    return f"L {_format_pose(record.odometry)} {_format_pose(laser_pose)} {ranges} {record.stamp:.6f}"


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
        try:  # "L " or "L\t", not "LM"
            return sum(1 for line in f if line.lstrip()[:2].rstrip() == "L")
        except (OSError, EOFError) as error:
            raise LocalizerError(f"{path}: cannot read: {error}") from None
