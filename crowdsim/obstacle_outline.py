"""The outline of touching convex polygons: their edges less those shared inside the union.

A concave obstacle (a scene's measured building, crowdsim/data/scene_geometry.py) is stored
as convex pieces that share edges, because Pymunk, MuJoCo and the MPC take convex shapes.
The shared edges lie inside the obstacle: a pedestrian model repelled by them, an MPC
barrier spent on them, or a playback drawing them would see walls that are not there. An
edge is split where another polygon's corner lies on it, and a piece of edge is dropped when
another polygon holds it (both ends) and the area just beyond it. Polygons that do not touch
keep every edge, in their order.

Example:
    >>> import numpy as np
    >>> left = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    >>> right = left + [1.0, 0.0]
    >>> len(outline_edges((left,))), len(outline_edges((left, right)))  # 8 edges less 2
    (4, 6)
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

_ON = 1e-9  # m: a corner this close to an edge lies on it
_BEYOND = 1e-6  # m: the probe just outside an edge


def _inside_closed(point: np.ndarray, poly: np.ndarray) -> bool:
    """``point`` inside the convex ``poly`` or on its boundary (either orientation)."""
    edges = np.roll(poly, -1, axis=0) - poly
    rel = point - poly
    cross = edges[:, 0] * rel[:, 1] - edges[:, 1] * rel[:, 0]
    scale = _ON * np.linalg.norm(edges, axis=1)
    return bool((cross >= -scale).all() or (cross <= scale).all())


def _split_at_corners(a: np.ndarray, b: np.ndarray, corners: np.ndarray) -> list[np.ndarray]:
    """The edge ab cut at each of ``corners`` lying strictly inside it."""
    d = b - a
    length2 = float(d @ d)
    if length2 == 0.0 or corners.shape[0] == 0:
        return [np.stack([a, b])]
    rel = corners - a
    t = rel @ d / length2
    off = np.abs(d[0] * rel[:, 1] - d[1] * rel[:, 0]) / np.sqrt(length2)
    cuts = np.unique(t[(off < _ON) & (t > 1e-12) & (t < 1 - 1e-12)])
    pts = [a, *(a + ti * d for ti in cuts), b]
    return [np.stack([p, q]) for p, q in zip(pts[:-1], pts[1:], strict=True)]


def outline_edges(polygons: Sequence[np.ndarray]) -> np.ndarray:
    """(k, 2, 2) edges of ``polygons`` (each (v, 2), convex) on the outline of their union."""
    polys = [np.asarray(p, float).reshape(-1, 2) for p in polygons]
    if not polys:
        return np.zeros((0, 2, 2))
    boxes = np.array([[*p.min(axis=0), *p.max(axis=0)] for p in polys])
    out: list[np.ndarray] = []
    for i, poly in enumerate(polys):
        lo, hi = boxes[i, :2] - 2 * _ON, boxes[i, 2:] + 2 * _ON
        near = [
            j for j in range(len(polys))
            if j != i and (boxes[j, :2] <= hi).all() and (boxes[j, 2:] >= lo).all()
        ]  # fmt: skip
        edges = np.stack([poly, np.roll(poly, -1, axis=0)], axis=1)
        if not near:  # the common case: a polygon touching no other keeps its edges
            out.append(edges)
            continue
        x, y = poly[:, 0], poly[:, 1]
        ccw = float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))) > 0
        corners = np.concatenate([polys[j] for j in near])
        for a, b in edges:
            for piece in _split_at_corners(a, b, corners):
                p, q = piece
                d = q - p
                normal = np.array([d[1], -d[0]]) / max(float(np.hypot(*d)), 1e-18)
                probe = (p + q) / 2 + (normal if ccw else -normal) * _BEYOND
                shared = any(
                    _inside_closed(p, polys[j]) and _inside_closed(q, polys[j])
                    and _inside_closed(probe, polys[j])
                    for j in near
                )  # fmt: skip
                if not shared:
                    out.append(piece[None])
    return np.concatenate(out, axis=0) if out else np.zeros((0, 2, 2))
