"""Trajectories in the TUM format: one pose per line, ``t x y z qx qy qz qw``.

Seconds and metres, ``z = 0`` and a yaw-only quaternion (w last), so that ``evo_ape tum gt est``
reads the files. Poses are ``(x, y, theta)`` of the robot centre in the map frame.
"""

from __future__ import annotations

from pathlib import Path
from types import TracebackType
from typing import IO

import numpy as np

from localizer.errors import LocalizerError


def format_stamp_ns(stamp_ns: int) -> str:
    """Integer nanoseconds -> exact decimal seconds with 9 digits (``1700000000.123456789``)."""
    stamp_ns = int(stamp_ns)
    sign = "-" if stamp_ns < 0 else ""
    seconds, nanoseconds = divmod(abs(stamp_ns), 1_000_000_000)
    return f"{sign}{seconds}.{nanoseconds:09d}"


def _format_line(t: float, pose: np.ndarray, stamp_ns: int | None = None) -> str:
    x, y, theta = (float(v) for v in pose)
    # A rotation by theta about +z: q = (0, 0, sin(theta/2), cos(theta/2)).
    qz, qw = np.sin(theta / 2.0), np.cos(theta / 2.0)
    stamp = f"{t:.6f}" if stamp_ns is None else format_stamp_ns(stamp_ns)
    return f"{stamp} {x:.6f} {y:.6f} 0.000000 0.000000 0.000000 {qz:.9f} {qw:.9f}\n"


class TumWriter:
    """Writes a TUM trajectory pose by pose, flushing each line.

    An interrupted run therefore leaves a valid file of the poses written so far.

    Examples
    --------
    >>> with TumWriter(path) as writer:  # doctest: +SKIP
    ...     writer.write(0.1, np.array([1.0, 2.0, 0.5]))
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._file: IO[str] | None = None

    def __enter__(self) -> "TumWriter":
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "w", encoding="ascii")
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()

    def write(self, t: float, pose: np.ndarray, stamp_ns: int | None = None) -> None:
        """Append the pose ``(x, y, theta)`` (metres, radians) at time ``t`` (seconds).

        With ``stamp_ns`` (integer nanoseconds) the time is printed exactly from it, with 9
        decimals; without, ``t`` with 6 (the format of the CMU path).
        """
        if self._file is None:
            raise RuntimeError("TumWriter.write outside its 'with' block")
        self._file.write(_format_line(float(t), np.asarray(pose, dtype=float).reshape(3), stamp_ns))
        self._file.flush()

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None


def write_tum(path: str | Path, times: np.ndarray, poses: np.ndarray, stamps_ns: np.ndarray | None = None) -> None:
    """Write a whole trajectory.

    Parameters
    ----------
    path : path
    times : array_like, shape (N,)
        Seconds.
    poses : array_like, shape (N, 3)
        ``(x, y, theta)``, metres and radians.
    stamps_ns : array_like of int, shape (N,), optional
        Exact times, integer nanoseconds: printed instead of ``times`` (see :meth:`TumWriter.write`).
    """
    times = np.asarray(times, dtype=float).reshape(-1)
    poses = np.asarray(poses, dtype=float).reshape(-1, 3)
    if len(times) != len(poses):
        raise ValueError(f"{len(times)} times but {len(poses)} poses")
    exact = [None] * len(times) if stamps_ns is None else [int(v) for v in np.asarray(stamps_ns).reshape(-1)]
    if len(exact) != len(times):
        raise ValueError(f"{len(times)} times but {len(exact)} stamps")
    with TumWriter(path) as writer:
        for t, pose, stamp_ns in zip(times, poses, exact):
            writer.write(t, pose, stamp_ns)


def read_tum(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Read a TUM trajectory; blank lines and ``#`` comments are skipped.

    Returns
    -------
    times : ndarray, shape (N,)
        Seconds.
    poses : ndarray, shape (N, 3)
        ``(x, y, theta)``: metres, and the yaw of the quaternion in radians, in (-pi, pi].
        ``z`` and any roll or pitch are ignored.

    Raises
    ------
    LocalizerError
        If the file is missing or a line is not 8 numbers (file and line number in the message).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="ascii", errors="replace")
    except OSError as error:
        raise LocalizerError(f"cannot read trajectory {path}: {error.strerror or error}") from error
    rows = []
    for number, line in enumerate(text.splitlines(), start=1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        fields = line.split()
        try:
            values = [float(v) for v in fields]
        except ValueError:
            values = []
        if len(values) != 8 or not np.all(np.isfinite(values)):
            raise LocalizerError(f"{path}:{number}: expected 't x y z qx qy qz qw' (8 numbers), got {line[:80]!r}")
        rows.append(values)
    data = np.asarray(rows, dtype=float).reshape(-1, 8)
    qx, qy, qz, qw = data[:, 4], data[:, 5], data[:, 6], data[:, 7]
    # Yaw of a general quaternion (ZYX convention); for yaw-only ones it is 2 atan2(qz, qw).
    yaw = np.arctan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    return data[:, 0].copy(), np.column_stack([data[:, 1], data[:, 2], yaw])
