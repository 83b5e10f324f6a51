"""Worker that times range_libc's calls for ``python -m rangelib.bench --range-libc DEST``.

range_libc (the CDDT paper's library, the project's speed reference) is built into a venv of its
own (``DEST/venv``, see /work/shared/tools/range_libc/README.md), so the harness runs this file as
a script with ``DEST/venv/bin/python``; it imports only numpy, the standard library and
``range_libc`` (from ``DEST/pywrapper``), never rangelib.

Protocol: one JSON object per line on stdin, one JSON reply per line on stdout (``{"error": msg}``
when a request fails). Requests:

- ``{"op": "load", "map": PNG, "dir": D}``: the map (dark pixels, grey < 128, occupied) and the
  queries saved in ``D`` as float32 ``.npy`` files in range_libc's frame and pixels: ``many``
  (N, 3), ``fan_poses`` (P, 3), ``angles`` (K,), ``observed`` (K,), and ``table`` (T, T) float64.
  Reply ``{"width": W, "height": H}``.
- ``{"op": "build", "method": "bl"|"rm"|"cddt"|"pcddt"|"glt", "max_range": px, "theta_bins": B}``:
  reply ``{"seconds": CPU seconds of the build}`` (pcddt: CDDT then ``prune()``).
- ``{"op": "time", "call": "many"|"repeat"|"sensor", "clock": "cpu"|"wall"}``: one call of
  ``calc_range_many`` / ``calc_range_repeat_angles`` /
  ``calc_range_repeat_angles_eval_sensor_model`` (range_libc's fused cast + table, set once by
  ``set_sensor_model``); reply ``{"seconds": s}``, this thread's CPU time (range_libc has one thread)
  or wall time.
- ``{"op": "ranges", "out": PATH}``: ``calc_range_many`` of the N queries saved to PATH (.npy,
  float32 pixels); reply ``{}``.
- ``{"op": "quit"}``.

usage: DEST/venv/bin/python range_libc_worker.py DEST
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np


class Worker:
    """The loaded map, queries and the current method, driven by the requests."""

    def __init__(self, range_libc: Any) -> None:
        self.rl = range_libc
        self.omap: Any = None
        self.method: Any = None
        self.arrays: dict[str, np.ndarray] = {}
        self.outputs: dict[str, np.ndarray] = {}

    def load(self, map: str, dir: str) -> dict[str, Any]:
        self.omap = self.rl.PyOMap(map.encode(), 128.0)
        if self.omap.error():
            raise ValueError(f"range_libc could not load {map}")
        f32 = {"many", "fan_poses", "angles", "observed"}
        self.arrays = {
            name: np.ascontiguousarray(np.load(Path(dir) / f"{name}.npy"), np.float32 if name in f32 else np.float64)
            for name in ("many", "fan_poses", "angles", "observed", "table")
        }
        a = self.arrays
        self.outputs = {
            "many": np.zeros(len(a["many"]), np.float32),
            "repeat": np.zeros(len(a["fan_poses"]) * len(a["angles"]), np.float32),
            "sensor": np.zeros(len(a["fan_poses"]), np.float64),
        }
        return {"width": self.omap.width(), "height": self.omap.height()}

    def build(self, method: str, max_range: float, theta_bins: int) -> dict[str, Any]:
        rl, start = self.rl, time.thread_time()
        if method == "bl":
            m = rl.PyBresenhamsLine(self.omap, max_range)
        elif method == "rm":
            m = rl.PyRayMarching(self.omap, max_range)
        elif method in ("cddt", "pcddt"):
            m = rl.PyCDDTCast(self.omap, max_range, theta_bins)
            if method == "pcddt":
                m.prune()
        elif method == "glt":
            m = rl.PyGiantLUTCast(self.omap, max_range, theta_bins)
        else:
            raise ValueError(f"unknown method {method!r}")
        seconds = time.thread_time() - start
        m.set_sensor_model(self.arrays["table"])  # appends rows in range_libc: once per method
        self.method = m
        return {"seconds": seconds}

    def call(self, call: str) -> None:
        a, out, m = self.arrays, self.outputs, self.method
        if call == "many":
            m.calc_range_many(a["many"], out["many"])
        elif call == "repeat":
            m.calc_range_repeat_angles(a["fan_poses"], a["angles"], out["repeat"])
        elif call == "sensor":
            m.calc_range_repeat_angles_eval_sensor_model(a["fan_poses"], a["angles"], a["observed"], out["sensor"])
        else:
            raise ValueError(f"unknown call {call!r}")

    def time(self, call: str, clock: str) -> dict[str, Any]:
        if self.method is None:
            raise ValueError("no method built")
        read = time.thread_time if clock == "cpu" else time.perf_counter
        start = read()
        self.call(call)
        return {"seconds": read() - start}

    def ranges(self, out: str) -> dict[str, Any]:
        self.call("many")
        np.save(out, self.outputs["many"])
        return {}


def serve(worker: Worker, requests: Any, replies: Any) -> None:
    """Answers each request line until ``quit`` or end of input."""
    for line in requests:
        request = json.loads(line)
        op = request.pop("op", None)
        if op == "quit":
            return
        try:
            if op not in ("load", "build", "time", "ranges"):
                raise ValueError(f"unknown op {op!r}")
            reply = getattr(worker, op)(**request)
        except Exception as error:  # reported to the harness, which raises it
            reply = {"error": f"{type(error).__name__}: {error}"}
        replies.write(json.dumps(reply) + "\n")
        replies.flush()


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print(__doc__.strip().splitlines()[-1], file=sys.stderr)
        return 2
    sys.path.insert(0, str(Path(argv[0]) / "pywrapper"))
    replies = os.fdopen(os.dup(1), "w")
    os.dup2(2, 1)  # range_libc prints progress to stdout: keep it off the replies
    import range_libc

    serve(Worker(range_libc), sys.stdin, replies)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
