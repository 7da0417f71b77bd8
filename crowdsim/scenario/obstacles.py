"""The ``obstacles`` section of a scenario (walls, polygons, boxes) and point tests against them.

Example:
    >>> box = Box(center=(0.0, 0.0), size=(2.0, 1.0))
    >>> point_blocked((0.5, 0.0), [box], 0.3), point_blocked((3.0, 0.0), [box], 0.3)
    (0, -1)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Annotated, Any, Literal

from pydantic import Field

from crowdsim.data.scene_geometry import load_geometry
from crowdsim.scenario.base import Point, StrictModel


class Segment(StrictModel):
    """A wall (or a polyline of walls): ``points`` are its vertices."""

    kind: Literal["wall"] = "wall"
    points: list[Point] = Field(min_length=2)


class Polygon(StrictModel):
    """A solid convex or concave polygon (counter-clockwise or clockwise)."""

    kind: Literal["polygon"] = "polygon"
    points: list[Point] = Field(min_length=3)


class Box(StrictModel):
    """A solid axis-aligned box centred at ``center`` with side lengths ``size``."""

    kind: Literal["box"] = "box"
    center: Point
    size: tuple[Annotated[float, Field(gt=0)], Annotated[float, Field(gt=0)]]

    def corners(self) -> list[Point]:
        (cx, cy), (w, h) = self.center, self.size
        return [
            (cx - w / 2, cy - h / 2),
            (cx + w / 2, cy - h / 2),
            (cx + w / 2, cy + h / 2),
            (cx - w / 2, cy + h / 2),
        ]


Obstacle = Annotated[Segment | Polygon | Box, Field(discriminator="kind")]


def _point_in_polygon(p: Point, poly: Sequence[Point]) -> bool:
    x, y = p
    inside = False
    n = len(poly)
    for i in range(n):
        (x0, y0), (x1, y1) = poly[i], poly[(i + 1) % n]
        if (y0 > y) != (y1 > y):
            xc = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
            if xc > x:
                inside = not inside
    return inside


def _segment_distance(p: Point, a: Point, b: Point) -> float:
    ax, ay = a
    dx, dy = b[0] - ax, b[1] - ay
    ll = dx * dx + dy * dy
    t = 0.0 if ll == 0 else max(0.0, min(1.0, ((p[0] - ax) * dx + (p[1] - ay) * dy) / ll))
    return math.hypot(p[0] - ax - t * dx, p[1] - ay - t * dy)


def obstacle_polylines(obstacles: Sequence[Segment | Polygon | Box]) -> list[tuple[list, bool]]:
    """Each obstacle as (vertices, closed)."""
    out = []
    for ob in obstacles:
        if isinstance(ob, Segment):
            out.append((list(ob.points), False))
        elif isinstance(ob, Polygon):
            out.append((list(ob.points), True))
        else:
            out.append((ob.corners(), True))
    return out


def point_blocked(p: Point, obstacles: Sequence[Segment | Polygon | Box], clearance: float) -> int:
    """Index of the first obstacle that ``p`` is inside of or within ``clearance`` of; -1."""
    for i, (pts, closed) in enumerate(obstacle_polylines(obstacles)):
        if closed and _point_in_polygon(p, pts):
            return i
        edges = list(zip(pts, pts[1:] + (pts[:1] if closed else []), strict=False))
        if any(_segment_distance(p, a, b) < clearance for a, b in edges):
            return i
    return -1


def scene_obstacles(scenario: Any) -> list[Segment | Polygon | Box]:
    """A :class:`~crowdsim.scenario.Scenario`'s obstacles: its own (``obstacles:``), then its
    dataset scene's measured polygons (crowdsim/data/scene_geometry.py) unless
    ``crowd.dataset.geometry: false``."""
    own = list(scenario.obstacles)
    ds = scenario.crowd.dataset
    if ds is None or not ds.uses_geometry:
        return own
    return own + [Polygon(points=[tuple(p) for p in poly.tolist()])
                  for poly in load_geometry(ds.scene).polygons]  # fmt: skip
