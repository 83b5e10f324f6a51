"""The simulated robot's path: a roadmap of the free space, routes on it, smoothed and timed.

Waypoints are joined by shortest paths on a coarse grid of the free space that prefer to keep
clear of walls, smoothed, and followed at bounded speed and turn rate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage, sparse
from scipy.sparse import csgraph

from localizer.core.grid_map import Map
from localizer.core.se2 import wrap_angle
from localizer.errors import LocalizerError


def _neighbours(array: np.ndarray, dr: int, dc: int) -> tuple[np.ndarray, np.ndarray]:
    """Views of a 2D array at every ``(r, c)`` and at ``(r + dr, c + dc)``, for the pairs inside it."""
    h, w = array.shape
    r0, r1 = max(0, -dr), h - max(0, dr)
    c0, c1 = max(0, -dc), w - max(0, dc)
    return array[r0:r1, c0:c1], array[r0 + dr : r1 + dr, c0 + dc : c1 + dc]


@dataclass(frozen=True)
class Roadmap:
    """The free space as a graph of coarse cells at least ``clearance`` from any non-free cell."""

    map: Map
    distance: np.ndarray  # (H, W) distance of each map cell to the nearest non-free cell, metres
    factor: int  # fine cells per coarse cell, along each axis
    clearance: np.ndarray  # (h, w) least clearance in each coarse cell, metres
    nodes: np.ndarray  # (V,) flat coarse indices of the graph's nodes (one connected component)
    graph: sparse.csr_matrix  # (V, V) edge costs

    @classmethod
    def build(cls, map: Map, clearance: float, cell: float = 0.1, preferred: float = 1.0) -> "Roadmap":
        fine = ndimage.distance_transform_edt(map.free) * map.resolution
        f = max(1, int(round(cell / map.resolution)))
        h, w = fine.shape[0] // f, fine.shape[1] // f
        coarse = fine[: h * f, : w * f].reshape(h, f, w, f).min(axis=(1, 3))
        labels, count = ndimage.label(coarse >= clearance, structure=np.ones((3, 3)))
        if count == 0:
            raise LocalizerError(f"the map has no free space {clearance} m clear of walls to drive in")
        largest = 1 + int(np.argmax(np.bincount(labels.ravel())[1:]))
        safe = labels == largest
        index = -np.ones((h, w), dtype=np.int64)
        nodes = np.flatnonzero(safe)
        index.ravel()[nodes] = np.arange(len(nodes))
        # Edges cost their length times a penalty for passing closer than `preferred` to walls,
        # so shortest paths keep to the middle of corridors and doorways.
        penalty = preferred / np.clip(coarse, 1e-6, preferred)
        rows, cols, costs = [], [], []
        for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
            a, b = _neighbours(index, dr, dc)
            pa, pb = _neighbours(penalty, dr, dc)
            both = (a >= 0) & (b >= 0)
            rows.append(a[both])
            cols.append(b[both])
            costs.append(np.hypot(dr, dc) * f * map.resolution * 0.5 * (pa[both] + pb[both]))
        n = len(nodes)
        graph = sparse.coo_matrix((np.concatenate(costs), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))
        return cls(map, fine, f, coarse, nodes, graph.tocsr())

    def world(self, node: np.ndarray) -> np.ndarray:
        """World (x, y) of the centres of graph nodes (V',) -> (V', 2)."""
        r, c = np.divmod(self.nodes[node], self.clearance.shape[1])
        return self.map.cell_to_world(np.column_stack([(c + 0.5) * self.factor, (r + 0.5) * self.factor]))

    def open_nodes(self, open_space: float = 0.8) -> np.ndarray:
        """(V,) bool: nodes with ``open_space`` metres of clearance (or the clearest quarter, if
        the map has little such space): waypoints away from walls."""
        clear = self.clearance.ravel()[self.nodes]
        return clear >= min(open_space, np.quantile(clear, 0.75))

    def random_node(self, rng: np.random.Generator) -> int:
        """A random open node."""
        return int(rng.choice(np.flatnonzero(self.open_nodes())))

    def route(self, start: int, length: float, rng: np.random.Generator, leg: tuple[float, float] = (5.0, 25.0)) -> np.ndarray:
        """A polyline (P, 2), world metres, at least ``length`` long: shortest paths from ``start``
        through random waypoints, each ``leg`` metres of path cost from the previous one."""
        points = [self.world(np.array([start]))]
        total, node = 0.0, start
        open_nodes = self.open_nodes()
        while total < length:
            cost, predecessors = csgraph.dijkstra(self.graph, directed=False, indices=node, return_predecessors=True)
            candidates = np.flatnonzero(open_nodes & (cost >= leg[0]) & (cost <= leg[1]))
            if len(candidates) == 0:
                candidates = np.flatnonzero(np.isfinite(cost) & (cost > 0))
                if len(candidates) == 0:
                    raise LocalizerError("the map's free space is too small to drive in")
            goal = int(rng.choice(candidates))
            path = [goal]
            while path[-1] != node:
                path.append(int(predecessors[path[-1]]))
            xy = self.world(np.array(path[::-1][1:]))
            total += float(np.sum(np.linalg.norm(np.diff(np.vstack([points[-1][-1:], xy]), axis=0), axis=1)))
            points.append(xy)
            node = goal
        return np.vstack(points)


def _smooth(polyline: np.ndarray, sigma: float, spacing: float) -> np.ndarray:
    """Resample a polyline (P, 2) every ``spacing`` metres and smooth it with a Gaussian of
    ``sigma`` metres of arc length -> (Q, 2)."""
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(polyline, axis=0), axis=1))])
    samples = np.arange(0.0, s[-1], spacing)
    xy = np.column_stack([np.interp(samples, s, polyline[:, 0]), np.interp(samples, s, polyline[:, 1])])
    if sigma > 0:
        xy = ndimage.gaussian_filter1d(xy, sigma / spacing, axis=0, mode="nearest")
    return xy


def _timed(xy: np.ndarray, speed: float, max_turn_rate: float) -> tuple[np.ndarray, np.ndarray]:
    """Poses along a smooth path with the heading of its tangent, and the time the robot needs to
    reach each: every step takes long enough for both the top speed and the top turn rate (so the
    robot slows in bends and turns in place where the path reverses).

    Returns
    -------
    times : (Q,) seconds from the start; poses : (Q, 3) with the heading unwrapped.
    """
    step = np.diff(xy, axis=0)
    direction = np.unwrap(np.arctan2(step[:, 1], step[:, 0]))
    # At each point the mean direction of the segments before and after it: the chord of an arc
    # runs along the mean of the tangents at its ends, so the robot moves along its heading.
    heading = np.concatenate([direction[:1], (direction[:-1] + direction[1:]) / 2, direction[-1:]])
    dt = np.maximum(np.linalg.norm(step, axis=1) / speed, np.abs(np.diff(heading)) / max_turn_rate)
    return np.concatenate([[0.0], np.cumsum(dt)]), np.column_stack([xy, heading])


def drive(
    roadmap: Roadmap, start: int, speed: float, max_turn_rate: float, clearance: float, duration: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """A timed smooth path from a roadmap node lasting at least ``duration`` seconds: (times, poses)."""
    length = speed * duration * 1.2 + 1.0
    margin = roadmap.map.resolution  # distances are measured between cell centres
    while True:
        polyline = roadmap.route(start, length, rng)
        # Smoothing cuts corners: use the widest smoothing that keeps the clearance.
        for sigma in (0.6, 0.3, 0.15, 0.0):
            xy = _smooth(polyline, sigma, spacing=0.02)
            rows, cols, inside = roadmap.map.cell_index(xy)
            if np.all(inside) and roadmap.distance[rows, cols].min() >= clearance - margin:
                break
        times, poses = _timed(xy, speed, max_turn_rate)
        if times[-1] >= duration:
            return times, poses
        length *= 2


def sample_path(times: np.ndarray, poses: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Poses (M, 3) at times ``at`` by linear interpolation (heading unwrapped, then wrapped)."""
    out = np.column_stack([np.interp(at, times, poses[:, k]) for k in range(3)])
    out[:, 2] = wrap_angle(out[:, 2])
    return out
