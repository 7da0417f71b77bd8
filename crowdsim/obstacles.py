"""Static obstacles of a scene: wall segments and convex polygons, and the clearance to them.

Example:
    >>> import numpy as np
    >>> box = Obstacles.box(0.0, 0.0, 4.0, 2.0)
    >>> box.all_segments().shape, box.clearance(np.array([[1.0, 1.0]])).tolist()
    ((4, 2, 2), [1.0])
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from crowdsim.obstacle_outline import outline_edges


@dataclass(frozen=True)
class Obstacles:
    """Static geometry: wall segments (k, 2, 2) and convex polygons (each (v, 2))."""

    segments: np.ndarray = field(default_factory=lambda: np.zeros((0, 2, 2)))
    polygons: tuple[np.ndarray, ...] = ()
    # walls + the polygons' outline (computed once: convex pieces of one obstacle share edges)
    _all: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        walls = np.asarray(self.segments, float).reshape(-1, 2, 2)
        object.__setattr__(self, "_all", np.concatenate([walls, outline_edges(self.polygons)]))

    @staticmethod
    def box(xmin: float, ymin: float, xmax: float, ymax: float) -> Obstacles:
        """Four walls around a rectangle."""
        c = np.array([[xmin, ymin], [xmax, ymin], [xmax, ymax], [xmin, ymax]], float)
        return Obstacles(segments=np.stack([c, np.roll(c, -1, axis=0)], axis=1))

    def with_segments(self, segments: np.ndarray) -> Obstacles:
        segs = np.concatenate([self.segments, np.asarray(segments, float).reshape(-1, 2, 2)])
        return Obstacles(segments=segs, polygons=self.polygons)

    def all_segments(self) -> np.ndarray:
        """Walls plus polygon edges (less the edges touching polygons share: the outline of
        their union, crowdsim/obstacle_outline.py): what the models are repelled by."""
        return self._all.copy()

    def clearance(self, points: np.ndarray) -> np.ndarray:
        """(n,) distance of each point to the nearest obstacle (negative inside a polygon)."""
        points = np.asarray(points, float).reshape(-1, 2)
        segs = self.all_segments()
        if segs.shape[0] == 0:
            return np.full(points.shape[0], np.inf)
        a, b = segs[None, :, 0], segs[None, :, 1]
        ab = b - a
        t = np.clip(
            ((points[:, None] - a) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-18), 0, 1
        )
        d = np.linalg.norm(points[:, None] - (a + t[..., None] * ab), axis=-1).min(axis=1)
        inside = np.zeros(points.shape[0], bool)
        for poly in self.polygons:  # inside any (touching pieces both hold their shared edge)
            inside |= _inside_convex(points, poly)
        return np.where(inside, -d, d)


def _inside_convex(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    edges = np.roll(poly, -1, axis=0) - poly
    rel = points[:, None, :] - poly[None]
    cross = edges[None, :, 0] * rel[..., 1] - edges[None, :, 1] * rel[..., 0]
    return (cross >= 0).all(axis=1) | (cross <= 0).all(axis=1)
