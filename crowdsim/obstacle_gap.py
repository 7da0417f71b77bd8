"""A robot's gap to the scene's static obstacles (walls, polygon edges), asked every substep.

:meth:`ObstacleGap.gap` is the distance from a point to the nearest segment (negative inside
a polygon) and the unit normal from the obstacle to the free side. The LIP robot stack asks it
at every substep (8 an env step) to learn whether its CoM disc touches; far from every wall
the answer is "no" for many substeps running. The gap is 1-Lipschitz in the point (a
distance to a fixed set, its sign flipping only on the outline), so :meth:`beyond` answers
"certainly farther than d" from the last computed gap and how far the point has moved since,
without the sweep over the segments. Computed gaps are the same numbers as ever.

Example:
    >>> import numpy as np
    >>> walls = np.array([[[0.0, 0.0], [10.0, 0.0]]])  # one wall along y = 0
    >>> gaps = ObstacleGap(walls)
    >>> gap, normal = gaps.gap(np.array([5.0, 2.0]))
    >>> gap, normal.tolist()
    (2.0, [0.0, 1.0])
    >>> gaps.beyond(np.array([5.0, 1.9]), 1.5), gaps.beyond(np.array([5.0, 1.0]), 1.5)
    (True, False)
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

BOUND_SLACK = 1e-6  # m kept beyond the Lipschitz bound (the computed gaps' rounding)


class ObstacleGap:
    """The segments (k, 2, 2) of a scene's obstacles (``obstacles`` for the polygons' inside:
    a :class:`crowdsim.world.Obstacles`, or None for walls only)."""

    def __init__(self, segments: np.ndarray, obstacles: Any = None) -> None:
        self.segments = np.asarray(segments, float).reshape(-1, 2, 2)
        self._a = self.segments[:, 0]
        self._ab = self.segments[:, 1] - self._a
        sq = self._ab * self._ab
        self._den = np.maximum(sq[:, 0] + sq[:, 1], 1e-18)
        # only a polygon has an inside (walls are segments): skip the test where there is none
        has_inside = obstacles is not None and len(getattr(obstacles, "polygons", (1,))) > 0
        self._obstacles = obstacles if has_inside else None
        self._last: tuple[float, float, float] | None = None  # x, y, gap of the last answer

    def gap(self, point: np.ndarray) -> tuple[float, np.ndarray]:
        """Distance from ``point`` (2,) to the nearest segment (negative inside a polygon)
        and the unit normal pointing from the obstacle to the free side."""
        a, ab = self._a, self._ab
        w = (point - a) * ab  # two-term sums written out: the same numbers as .sum(-1)
        t = np.minimum(np.maximum((w[:, 0] + w[:, 1]) / self._den, 0.0), 1.0)
        closest = a + t[:, None] * ab
        e = point - closest
        e = e * e
        d = np.sqrt(e[:, 0] + e[:, 1])  # np.linalg.norm(point - closest, axis=1)'s sum
        k = int(d.argmin())
        gap, away = float(d[k]), point - closest[k]
        if gap > 1e-9:
            normal = away / gap
        else:  # on the segment: its left normal
            u = ab[k] / max(float(np.linalg.norm(ab[k])), 1e-12)
            normal = np.array([-u[1], u[0]])
        if self._obstacles is not None and float(self._obstacles.clearance(point[None])[0]) < 0:
            gap, normal = -gap, -normal  # inside a polygon: out through the nearest edge
        self._last = (float(point[0]), float(point[1]), gap)
        return gap, normal

    def beyond(self, point: np.ndarray, distance: float) -> bool:
        """Whether the gap at ``point`` is certainly more than ``distance`` (>= 0), by the
        last computed gap less the distance moved since (False when in doubt)."""
        if self._last is None:
            return False
        x, y, last = self._last
        moved = math.hypot(float(point[0]) - x, float(point[1]) - y)
        return last - moved > distance + BOUND_SLACK
