"""A robot's gap to the obstacles: the same numbers as the plain sweep, and a bound that
never skips a touch."""

from __future__ import annotations

import numpy as np
import pytest

from crowdsim.obstacle_gap import ObstacleGap
from crowdsim.world import Obstacles


def _plain_gap(segments: np.ndarray, point: np.ndarray, obstacles) -> tuple[float, np.ndarray]:
    """The sweep as the robot stack wrote it before (np.clip, np.linalg.norm)."""
    a, b = segments[:, 0], segments[:, 1]
    ab = b - a
    t = np.clip(((point - a) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-18), 0.0, 1.0)
    closest = a + t[:, None] * ab
    d = np.linalg.norm(point - closest, axis=1)
    k = int(np.argmin(d))
    gap, away = float(d[k]), point - closest[k]
    if gap > 1e-9:
        normal = away / gap
    else:
        e = ab[k] / max(float(np.linalg.norm(ab[k])), 1e-12)
        normal = np.array([-e[1], e[0]])
    if len(obstacles.polygons) and float(obstacles.clearance(point[None])[0]) < 0.0:
        gap, normal = -gap, -normal
    return gap, normal


def _scene(polygons: bool) -> Obstacles:
    walls = np.array([[[0.0, 0.0], [12.0, 0.0]], [[12.0, 0.0], [12.0, 12.0]],
                      [[12.0, 12.0], [0.0, 12.0]], [[0.0, 12.0], [0.0, 0.0]]])  # fmt: skip
    boxes = (np.array([[3.0, 3.0], [5.0, 3.0], [5.0, 4.0], [3.0, 4.0]]),
             np.array([[5.0, 3.0], [6.0, 3.0], [6.0, 6.0], [5.0, 6.0]]))  # touching  # fmt: skip
    return Obstacles(segments=walls, polygons=boxes if polygons else ())


@pytest.mark.parametrize("polygons", [False, True])
def test_gap_equals_the_plain_sweep_bitwise(polygons) -> None:
    obstacles = _scene(polygons)
    segments = np.asarray(obstacles.all_segments(), float).reshape(-1, 2, 2)
    gaps = ObstacleGap(segments, obstacles)
    rng = np.random.default_rng(0)
    points = np.concatenate([rng.uniform(-1.0, 13.0, (3000, 2)), segments[:, 0]])  # on corners
    for point in points:
        got, want = gaps.gap(point), _plain_gap(segments, point, obstacles)
        assert got[0] == want[0] and np.array_equal(got[1], want[1])


def test_beyond_never_skips_a_point_within_the_distance() -> None:
    obstacles = _scene(True)
    gaps = ObstacleGap(obstacles.all_segments(), obstacles)
    rng = np.random.default_rng(1)
    point, skipped, threshold = np.array([6.0, 9.0]), 0, 0.42
    assert not gaps.beyond(point, threshold)  # nothing computed yet
    for _ in range(4000):  # a walk at up to 0.1 m a substep, into walls and boxes and out
        point = np.clip(point + rng.uniform(-0.1, 0.1, 2), -0.5, 12.5)
        if gaps.beyond(point, threshold):
            skipped += 1
            assert _plain_gap(gaps.segments, point, obstacles)[0] > threshold
        else:
            gaps.gap(point)
    assert skipped > 1000  # the point of it: most substeps far from walls skip the sweep
