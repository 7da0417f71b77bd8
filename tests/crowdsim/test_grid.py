"""The neighbour grid's helpers: the far-segment test never skips a segment the exact tests
would keep (so the kernels' results do not change)."""

from __future__ import annotations

import numpy as np

from crowdsim.pedestrians.grid import beyond_reach, closest_on_segment


def _crosses(p0, p1, a, b) -> bool:
    def orient(u, v, w):
        return (v[0] - u[0]) * (w[1] - u[1]) - (v[1] - u[1]) * (w[0] - u[0])

    return orient(a, b, p0) * orient(a, b, p1) < 0 and orient(p0, p1, a) * orient(p0, p1, b) < 0


def test_a_segment_beyond_reach_is_farther_than_reach_and_never_crossed() -> None:
    rng = np.random.default_rng(0)
    skipped = 0
    for _ in range(20000):
        seg = rng.uniform(-3, 3, 4)
        if rng.random() < 0.3:  # axis-aligned walls, as in rooms
            seg[3] = seg[1]
        p0 = rng.uniform(-4, 4, 2)
        p1 = p0 + rng.normal(0, 0.5, 2)
        reach = rng.choice([0.05, 2.0, 4.0])
        if not beyond_reach(p0[0], p0[1], p1[0], p1[1], seg, reach):
            continue
        skipped += 1
        for p in (p0, p1):
            q = np.array(closest_on_segment(p[0], p[1], seg))
            assert np.hypot(*(p - q)) > reach
        assert not _crosses(p0, p1, seg[:2], seg[2:])
    assert skipped > 5000
