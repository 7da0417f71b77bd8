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
    _padded: tuple[np.ndarray, np.ndarray] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        walls = np.asarray(self.segments, float).reshape(-1, 2, 2)
        object.__setattr__(self, "_all", np.concatenate([walls, outline_edges(self.polygons)]))
        object.__setattr__(self, "_padded", padded_polygons(self.polygons))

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
        d = segment_distance(points, segs)
        # inside any polygon (touching pieces both hold their shared edge)
        return np.where(inside_polygons(points, *self._padded), -d, d)


def segment_distance(points: np.ndarray, segs: np.ndarray) -> np.ndarray:
    """(n,) distance of each of ``points`` (n, 2) to the nearest of ``segs`` (m, 2, 2), m > 0.

    >>> segment_distance(np.array([[5.0, 2.0], [-3.0, 4.0]]), np.array([[[0.0, 0.0], [10.0, 0.0]]]))
    array([2., 5.])
    """
    a, b = segs[None, :, 0], segs[None, :, 1]
    ab = b - a
    t = np.clip(((points[:, None] - a) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-18), 0, 1)
    return np.linalg.norm(points[:, None] - (a + t[..., None] * ab), axis=-1).min(axis=1)


def padded_polygons(polygons: tuple[np.ndarray, ...]) -> tuple[np.ndarray, np.ndarray]:
    """The convex polygons' vertices and edges (p, v, 2), padded to one length by repeating
    a last vertex: a zero edge, whose cross product is 0, on both sides of every point."""
    polys = [np.asarray(p, float).reshape(-1, 2) for p in polygons]
    width = max((len(p) for p in polys), default=0)
    vertices = np.array([np.concatenate([p, p[-1:].repeat(width - len(p), 0)]) for p in polys])
    vertices = vertices.reshape(len(polys), width, 2)
    return vertices, np.roll(vertices, -1, axis=1) - vertices


def inside_polygons(points: np.ndarray, vertices: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """(n,) whether each point lies inside (or on an edge of) any of the convex polygons of
    :func:`padded_polygons`: on one side of all of its edges."""
    rel = points[:, None, None, :] - vertices[None]  # (n, polygons, vertices, 2)
    cross = edges[None, ..., 0] * rel[..., 1] - edges[None, ..., 1] * rel[..., 0]
    return ((cross >= 0).all(axis=2) | (cross <= 0).all(axis=2)).any(axis=1)
