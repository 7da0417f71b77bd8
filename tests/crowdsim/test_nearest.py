"""The ring search on the fine grid keeps exactly the neighbours, in the order, that the 3 x 3
scan of the coarse grid kept (what ORCA used before): on random crowds, on lattices full of
exactly tied distances, sparse and dense, with robots among the sources and absent ones."""

from __future__ import annotations

import numpy as np
import pytest

from crowdsim.pedestrians.grid import build_grid
from crowdsim.pedestrians.nearest import nearest, nearest_3x3, ranked_fine_grid


def _sources(kind: str, n: int, side: float, rng: np.random.Generator) -> np.ndarray:
    if kind == "lattice":  # many exactly equal distances
        k = int(np.ceil(np.sqrt(n)))
        xy = np.stack(np.meshgrid(np.arange(k), np.arange(k)), -1).reshape(-1, 2)[:n]
        xy = xy * (side / k) + 0.25
    else:
        xy = rng.uniform(0.0, side, (n, 2))
    out = np.zeros((n + 2, 5))
    out[:n, :2] = xy
    out[n:, :2] = rng.uniform(0.0, side, (2, 2))  # two robots
    out[:, 2:4] = rng.normal(0.0, 1.0, (n + 2, 2))
    out[:, 4] = 0.3
    return out


@pytest.mark.parametrize("kind", ["random", "lattice"])
@pytest.mark.parametrize("n, side", [(5, 4.0), (300, 40.0), (1200, 20.0), (600, 12.0)])
@pytest.mark.parametrize("reach, kmax", [(4.0, 10), (2.0, 3), (6.0, 25)])
def test_ring_search_keeps_the_3x3_scans_neighbours_in_its_order(kind, n, side, reach, kmax):
    rng = np.random.default_rng(n + kmax)
    sources = _sources(kind, n, side, rng)
    valid = rng.random(n + 2) > 0.1
    valid[n:] = True
    origin, nx, ny, start, order = build_grid(sources, valid, reach)
    rank, f_origin, f_nx, f_ny, f_start, f_order = ranked_fine_grid(sources, valid, reach, order)
    want_idx, want_d2 = np.empty(kmax, np.int64), np.empty(kmax)
    got_idx, got_d2, got_rank = np.empty(kmax, np.int64), np.empty(kmax), np.empty(kmax, np.int64)
    found = 0
    for i in np.flatnonzero(valid[:n]):
        px, py = sources[i, 0], sources[i, 1]
        want = nearest_3x3(i, px, py, sources, origin, nx, ny, start, order, reach, kmax,
                         want_idx, want_d2)  # fmt: skip
        got = nearest(i, px, py, sources, rank, f_origin, f_nx, f_ny, f_start, f_order, reach,
                      kmax, got_idx, got_d2, got_rank)  # fmt: skip
        assert got == want
        assert np.array_equal(got_idx[:got], want_idx[:want])
        assert np.array_equal(got_d2[:got], want_d2[:want])
        found += got
    assert found > 0
