"""Built ray-casting structures kept between runs, in the user's cache directory.

CDDT, PCDDT and GLT take longer to build than to read back (CDDT at 1440 bins on an 800 x 800
map: ~0.55 s of CPU to build, ~0.1 s to read and check), and a map is usually localized in many
times. ``localizer run`` therefore keeps each structure it builds in
``$XDG_CACHE_HOME/localizer/casters`` (``~/.cache/...`` without it), one entry per

    (the grid's shape, resolution, origin and occupied cells; method; theta_bins; range cap;
     the rangelib extension module's file: its path, size and modification time)

so an entry is only found by the exact inputs it was built from and by the build of rangelib
that built it. An entry is a structure file (``KEY.bin``, rangelib's ``save``) and ``KEY.json``,
which holds the file's size and CRC-32: an entry whose file does not match them, that rangelib
refuses to load (another grid, a corrupt header or table) or that loads with other parameters is
built again and replaced, never used. Files are written under temporary names and renamed into
place, so that concurrent runs see whole files only. The directory is kept under
:data:`MAX_TOTAL_BYTES`, least recently used entries removed first.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
import time
import zlib
from pathlib import Path
from typing import Any

import numpy as np
import rangelib

from localizer.core.casters import DISCRETIZED, METHODS, make_caster

#: The methods whose structures are kept (the others build in no time).
CACHED_METHODS = DISCRETIZED
#: A structure larger than this is not kept (a GLT of a large map can be gigabytes), bytes.
MAX_ENTRY_BYTES = 512 << 20
#: The cache directory is trimmed to this, bytes.
MAX_TOTAL_BYTES = 2 << 30


def default_directory() -> Path:
    """``$XDG_CACHE_HOME/localizer/casters``, or ``~/.cache/localizer/casters`` (XDG base directories)."""
    base = os.environ.get("XDG_CACHE_HOME", "")
    # The specification says a relative path is invalid and is to be ignored.
    root = Path(base) if os.path.isabs(base) else Path.home() / ".cache"
    return root / "localizer" / "casters"


def entry_key(grid: rangelib.OccupancyGrid, method: str, theta_bins: int, max_range: float) -> str:
    """The hex key of a structure: a hash of everything it depends on (see the module)."""
    module = Path(rangelib._rangelib.__file__).resolve()
    stat = module.stat()
    digest = hashlib.sha256()
    described = {
        "shape": list(grid.shape), "resolution": float(grid.resolution).hex(),
        "origin": [float(v).hex() for v in grid.origin], "method": method, "theta_bins": int(theta_bins),
        "max_range": float(max_range).hex(), "rangelib": [str(module), stat.st_size, stat.st_mtime_ns],
    }  # fmt: skip
    digest.update(json.dumps(described, sort_keys=True).encode())
    digest.update(np.packbits(np.asarray(grid.occupied, dtype=bool)).tobytes())
    return digest.hexdigest()[:32]


def cached_caster(
    grid: rangelib.OccupancyGrid, method: str, max_range: float, theta_bins: int = 0, directory: Path | None = None
) -> tuple[Any, bool]:
    """:func:`localizer.core.casters.make_caster`'s caster, read from the cache when it holds it.

    Parameters
    ----------
    grid : rangelib.OccupancyGrid
    method : str
        Ray-casting method; only CDDT, PCDDT and GLT are cached (the others build in no time).
    max_range : float
        The range cap, metres.
    theta_bins : int
        Heading bins, 0 = the method's default.
    directory : Path, optional
        The cache directory (default :func:`default_directory`).

    Returns
    -------
    caster, bool
        The caster, and whether it came from the cache.
    """
    method = method.lower()
    if method not in CACHED_METHODS:
        return make_caster(grid, method, max_range, theta_bins), False
    directory = default_directory() if directory is None else directory
    key = entry_key(grid, method, theta_bins, max_range)
    data, meta = directory / f"{key}.bin", directory / f"{key}.json"
    caster = _load(data, meta, grid, method, max_range, theta_bins)
    if caster is not None:
        return caster, True
    caster = make_caster(grid, method, max_range, theta_bins)
    if caster.memory_bytes <= MAX_ENTRY_BYTES:
        try:
            _store(caster, directory, data, meta)
            _trim(directory, keep=data)
        except OSError:
            pass  # a cache that cannot be written (read-only, full) only costs the next run a build
    return caster, False


def _crc32(path: Path) -> tuple[int, int]:
    """(size, CRC-32) of a file, read in blocks."""
    crc = size = 0
    with open(path, "rb") as stream:
        while block := stream.read(1 << 22):
            crc = zlib.crc32(block, crc)
            size += len(block)
    return size, crc


def _load(data: Path, meta: Path, grid: rangelib.OccupancyGrid, method: str, max_range: float, theta_bins: int) -> Any:
    """The entry's caster, or None when it is missing or not exactly what was asked for."""
    cls: Any = METHODS[method][0]  # CDDT or GiantLUT: both have load
    kwargs = METHODS[method][1]
    try:
        expected = json.loads(meta.read_text())
        if _crc32(data) != (expected["bytes"], expected["crc32"]):
            return None
        caster = cls.load(data, grid)
    except (OSError, ValueError, KeyError, TypeError):
        return None  # missing, unreadable, corrupt, or built for another grid: built again
    if caster.max_range != max_range or (theta_bins > 0 and caster.theta_bins != theta_bins):
        return None
    if getattr(caster, "pruned", False) != kwargs.get("prune", False):
        return None
    os.utime(meta)  # the entry's last use, for trimming
    return caster


def _store(caster: Any, directory: Path, data: Path, meta: Path) -> None:
    """Write the entry: the structure file, then its size and CRC-32, each renamed into place."""
    directory.mkdir(parents=True, exist_ok=True)
    handle, name = tempfile.mkstemp(dir=directory, prefix=data.name, suffix=".partial")
    os.close(handle)
    temporary = Path(name)
    try:
        caster.save(temporary)
        size, crc = _crc32(temporary)
        temporary.replace(data)
        temporary = meta.with_name(f"{meta.name}.{os.getpid()}.partial")
        temporary.write_text(json.dumps({"bytes": size, "crc32": crc, "theta_bins": caster.theta_bins,
                                         "max_range": caster.max_range}) + "\n")  # fmt: skip
        temporary.replace(meta)
    finally:
        temporary.unlink(missing_ok=True)


def _trim(directory: Path, keep: Path) -> None:
    """Remove the least recently used entries until the directory is under :data:`MAX_TOTAL_BYTES`,
    and the temporary files of runs that stopped while writing (an hour old)."""
    for partial in directory.glob("*.partial"):
        try:
            if time.time() - partial.stat().st_mtime > 3600:
                partial.unlink()
        except OSError:
            continue  # renamed or removed by its run meanwhile
    entries = []
    for data in directory.glob("*.bin"):
        meta = data.with_suffix(".json")
        try:
            used = meta.stat().st_mtime if meta.exists() else 0.0
            entries.append((used, data.stat().st_size, data, meta))
        except OSError:
            continue  # removed by another run meanwhile
    total = sum(size for _, size, _, _ in entries)
    for _, size, data, meta in sorted(entries, key=lambda entry: entry[0]):
        if total <= MAX_TOTAL_BYTES:
            break
        if data == keep:
            continue
        meta.unlink(missing_ok=True)
        data.unlink(missing_ok=True)
        total -= size
