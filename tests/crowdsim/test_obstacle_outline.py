"""Touching convex pieces of one obstacle: the shared edges are not walls."""

from __future__ import annotations

import numpy as np

from crowdsim.obstacle_outline import outline_edges
from crowdsim.world import Obstacles

SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])


def _naive(polys) -> np.ndarray:
    return np.concatenate([np.stack([p, np.roll(p, -1, axis=0)], axis=1) for p in polys])


def test_apart_polygons_keep_every_edge_in_order() -> None:
    polys = (SQUARE, SQUARE + [3.0, 0.0], SQUARE[::-1] + [0.0, 3.0])
    assert np.array_equal(outline_edges(polys), _naive(polys))


def test_a_shared_edge_is_dropped_from_both_pieces() -> None:
    edges = outline_edges((SQUARE, SQUARE + [1.0, 0.0]))
    assert edges.shape == (6, 2, 2)
    mids = edges.mean(axis=1)
    assert not np.any(np.isclose(mids[:, 0], 1.0) & np.isclose(mids[:, 1], 0.5))


def test_a_corner_on_a_longer_edge_splits_it() -> None:
    """A 2 m wide piece under two 1 m ones: the long top edge is wholly inside."""
    wide = np.array([[0.0, -1.0], [2.0, -1.0], [2.0, 0.0], [0.0, 0.0]])
    edges = outline_edges((wide, SQUARE, SQUARE + [1.0, 0.0]))
    length = np.linalg.norm(edges[:, 1] - edges[:, 0], axis=1).sum()
    assert np.isclose(length, 2 + 1 + 1 + 2 + 2)  # bottom, sides, the two tops (2 x 1)
    clearance = Obstacles(polygons=(wide, SQUARE)).clearance(np.array([[0.5, 0.0], [0.5, 3.0]]))
    assert clearance[0] < 0 and np.isclose(clearance[1], 2.0)


def test_overlapping_polygons_keep_an_edge_that_is_partly_outside() -> None:
    shifted = SQUARE + [0.5, 0.5]
    assert outline_edges((SQUARE, shifted)).shape == (8, 2, 2)
