"""A procedural office floor: rooms off two crossing corridors, doors, and some furniture.

The map of ``localizer demo``: realistic in size (about 50 x 30 m at 5 cm), built in code so the
demo needs no data files, and deterministic from a seed. Rooms differ in width and depth and
hold different furniture, so that no two places look alike to a laser (a floor of identical
rooms could not be localized globally).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from localizer.core.grid_map import Map


@dataclass(frozen=True)
class FloorPlan:
    """Parameters of the procedural floor (metres).

    Attributes
    ----------
    width, height : float
        Size of the floor along x and y.
    resolution : float
        Metres per cell.
    wall : float
        Wall thickness.
    corridor : float
        Corridor width.
    room_width : (float, float)
        Range of room widths along the corridor.
    door_width : (float, float)
        Range of door widths.
    furniture_per_room : (int, int)
        Range of the number of furniture blocks per room.
    furniture_size : (float, float)
        Range of the side of a furniture block.
    gap : float
        Least free gap kept around furniture (to walls and other furniture), so that free space
        stays connected for a robot narrower than this.
    """

    width: float = 50.0
    height: float = 30.0
    resolution: float = 0.05
    wall: float = 0.15
    corridor: float = 2.4
    room_width: tuple[float, float] = (4.0, 9.0)
    door_width: tuple[float, float] = (1.0, 1.4)
    furniture_per_room: tuple[int, int] = (1, 4)
    furniture_size: tuple[float, float] = (0.4, 1.6)
    gap: float = 0.9


class _Canvas:
    """An occupancy mask drawn on in world metres (origin at the lower-left corner)."""

    def __init__(self, plan: FloorPlan) -> None:
        self.res = plan.resolution
        self.occupied = np.zeros((round(plan.height / self.res), round(plan.width / self.res)), dtype=bool)

    def _cells(self, lo: float, hi: float, n: int) -> slice:
        return slice(max(0, int(round(lo / self.res))), min(n, int(round(hi / self.res))))

    def box(self, x0: float, y0: float, x1: float, y1: float, value: bool = True) -> None:
        """Set the cells of the rectangle [x0, x1] x [y0, y1] (metres)."""
        h, w = self.occupied.shape
        self.occupied[self._cells(y0, y1, h), self._cells(x0, x1, w)] = value


def _split(rng: np.random.Generator, lo: float, hi: float, widths: tuple[float, float]) -> list[float]:
    """Random cut positions dividing [lo, hi] into pieces with widths in ``widths`` (the last may be wider)."""
    cuts = [lo]
    while hi - cuts[-1] > 2 * widths[1]:
        cuts.append(cuts[-1] + rng.uniform(*widths))
    if hi - cuts[-1] > widths[1]:
        cuts.append((cuts[-1] + hi) / 2)
    return cuts + [hi]


def build_demo_map(seed: int = 0, plan: FloorPlan = FloorPlan()) -> Map:
    """Build the procedural floor.

    A horizontal corridor across the floor and a vertical one at a random x split it into four
    blocks; each block is a row of rooms of random widths, each with a door onto the corridor,
    some deep rooms split into a front and a back room, some neighbours joined by a door, and
    furniture blocks in each room.

    Parameters
    ----------
    seed : int
        Seed of the layout; the same seed gives the same map.
    plan : FloorPlan
        Sizes.

    Returns
    -------
    Map
        Origin ``(0, 0, 0)``: the floor spans ``[0, width] x [0, height]`` metres. No unknown cells.
    """
    rng = np.random.default_rng(seed)
    canvas = _Canvas(plan)
    t = plan.wall
    W, H = plan.width, plan.height
    # Outer walls (the blocks draw theirs; these close the corridor ends).
    canvas.box(0, 0, W, t)
    canvas.box(0, H - t, W, H)
    canvas.box(0, 0, t, H)
    canvas.box(W - t, 0, W, H)
    cy = rng.uniform(0.4, 0.55) * H  # lower edge of the horizontal corridor
    cx = rng.uniform(0.35, 0.6) * W  # left edge of the vertical corridor
    c = plan.corridor
    blocks = [  # room blocks (x0, x1, y0, y1) and the side facing the horizontal corridor
        (0.0, cx, 0.0, cy, "top"),
        (cx + c, W, 0.0, cy, "top"),
        (0.0, cx, cy + c, H, "bottom"),
        (cx + c, W, cy + c, H, "bottom"),
    ]
    doors: list[tuple[float, float]] = []  # door centres, kept clear of furniture
    rooms: list[tuple[float, float, float, float]] = []
    for x0, x1, y0, y1, side in blocks:
        # The block's outline; its wall along the horizontal corridor gets the doors.
        canvas.box(x0, y0, x1, y0 + t)
        canvas.box(x0, y1 - t, x1, y1)
        canvas.box(x0, y0, x0 + t, y1)
        canvas.box(x1 - t, y0, x1, y1)
        wall_y = y1 - t if side == "top" else y0
        inner_y0, inner_y1 = y0 + t, y1 - t
        cuts = _split(rng, x0 + t, x1 - t, plan.room_width)
        for left, right in zip(cuts[:-1], cuts[1:]):
            if left > x0 + t:
                canvas.box(left - t / 2, y0, left + t / 2, y1)
                if rng.random() < 0.3:  # a door to the neighbour
                    door = rng.uniform(*plan.door_width)
                    dy = rng.uniform(inner_y0 + 0.5, inner_y1 - door - 0.5)
                    canvas.box(left - t, dy, left + t, dy + door, False)
                    doors.append((left, dy + door / 2))
            door = rng.uniform(*plan.door_width)
            dx = rng.uniform(left + 0.5, right - door - 0.5)
            canvas.box(dx, wall_y - t, dx + door, wall_y + 2 * t, False)
            doors.append((dx + door / 2, wall_y + t / 2))
            depth = inner_y1 - inner_y0
            if depth > 9.0 and rng.random() < 0.6:  # a back room behind the front room
                split = inner_y0 + rng.uniform(0.4, 0.6) * depth
                canvas.box(left, split - t / 2, right, split + t / 2)
                inner = rng.uniform(*plan.door_width)
                ix = rng.uniform(left + 0.5, right - inner - 0.5)
                canvas.box(ix, split - t, ix + inner, split + t, False)
                doors.append((ix + inner / 2, split))
                rooms += [(left, right, inner_y0, split - t / 2), (left, right, split + t / 2, inner_y1)]
            else:
                rooms.append((left, right, inner_y0, inner_y1))
    _furnish(canvas, rng, plan, rooms, doors)
    return Map.from_occupancy(canvas.occupied, plan.resolution, (0.0, 0.0, 0.0))


def _furnish(
    canvas: _Canvas,
    rng: np.random.Generator,
    plan: FloorPlan,
    rooms: list[tuple[float, float, float, float]],
    doors: list[tuple[float, float]],
) -> None:
    """Place furniture blocks in each room, ``plan.gap`` clear of walls, doors and each other."""
    g = plan.gap
    for x0, x1, y0, y1 in rooms:
        placed: list[tuple[float, float, float, float]] = []
        for _ in range(rng.integers(plan.furniture_per_room[0], plan.furniture_per_room[1] + 1)):
            for _attempt in range(20):
                w, h = rng.uniform(*plan.furniture_size, size=2)
                if x1 - x0 - w < 2 * g + 0.2 or y1 - y0 - h < 2 * g + 0.2:
                    break
                bx = rng.uniform(x0 + g + 0.1, x1 - g - 0.1 - w)
                by = rng.uniform(y0 + g + 0.1, y1 - g - 0.1 - h)
                box = (bx, by, bx + w, by + h)
                near_door = any(bx - 2 * g < px < box[2] + 2 * g and by - 2 * g < py < box[3] + 2 * g for px, py in doors)
                overlaps = any(bx - g < q[2] and q[0] < box[2] + g and by - g < q[3] and q[1] < box[3] + g for q in placed)
                if not (near_door or overlaps):
                    placed.append(box)
                    canvas.box(*box)
                    break
