"""The k nearest sources of a point, found ring by ring on a fine grid (numba).

ORCA takes each pedestrian's ``max_neighbours`` closest sources within ``neighbour_dist``.
Scanning the 3 x 3 cells of a grid whose cell is that radius visits every source within
4-6 m, about 130 per pedestrian at 1.2 per m^2 and 330 at 3 per m^2, to keep 10 of them. Here
the sources are bucketed a second time into cells of a quarter of the radius, visited in rings
of growing distance, and the search stops once the k-th best is closer than any unvisited
ring can be. Below ``RING_MIN_PER_CELL`` sources per coarse cell ORCA keeps the 3 x 3 scan
(a sparse crowd gains nothing from the second grid).

The result is the list the 3 x 3 scan gives, bit for bit: the same k sources in the same order,
including ties. The scan kept, among sources at an equal squared distance, the one it met
first, i.e. the one earlier in the coarse grid's cell order (``build_grid``'s ``order``); here
each source carries that position as its ``rank`` and the k smallest by (squared distance,
rank) are kept. Squared distances are computed with the same expression (no fastmath).
"""

from __future__ import annotations

import numba
import numpy as np

from crowdsim.pedestrians.grid import build_grid, cell_of

RINGS_PER_RADIUS = 4  # fine cell = radius / 4
_BOUND_SLACK = 1e-9  # m: a source bucketed one cell off by rounding is still inside the bound


RING_MIN_PER_CELL = 4.0  # sources per coarse cell from which the ring search is faster


@numba.njit(cache=True)
def dense_enough(order, nx, ny):
    """Whether the ring search pays for its second grid: at N = 100 in the benchmark's 40 m
    room (one source per 4 m cell) the 3 x 3 scan was 16 % faster, at N = 1000 (ten) 1.5x
    slower."""
    return order.size >= RING_MIN_PER_CELL * nx * ny


@numba.njit(cache=True)
def ranked_fine_grid(sources, valid, radius, coarse_order):
    """Each source's position in the coarse grid's ``order`` as its ``rank`` (m,), and the
    fine grid (origin, nx, ny, start, order) of cell ``radius / RINGS_PER_RADIUS``."""
    rank = np.full(sources.shape[0], -1, np.int64)
    for idx in range(coarse_order.size):
        rank[coarse_order[idx]] = idx
    origin, nx, ny, start, order = build_grid(sources, valid, radius / RINGS_PER_RADIUS)
    return rank, origin, nx, ny, start, order


@numba.njit(cache=True)
def nearest(i, px, py, sources, rank, origin, nx, ny, start, order, reach, kmax, nb_idx, nb_d2,
            nb_rank):  # fmt: skip
    """The (at most) ``kmax`` sources other than i within ``reach`` of (px, py), nearest
    first, ties in rank order, into ``nb_idx`` / ``nb_d2`` / ``nb_rank``; returns their
    number. One loop, no helper calls: as calls, their array arguments cost more than the
    search (measured 2-4x slower)."""
    cell = origin[2]
    reach2 = reach * reach
    cx, cy = cell_of(px, py, origin, nx, ny)
    cnt = 0
    ring = 0
    while True:
        if ring > 0:
            # every point of ring r is at least (r - 1) cells away along x or y
            bound = (ring - 1) * cell - _BOUND_SLACK
            if bound > reach or (cnt == kmax and bound > 0.0 and bound * bound > nb_d2[kmax - 1]):
                break
        gap = 2 * ring if ring > 0 else 1  # a column inside the ring: its top and bottom cell
        for gx in range(max(cx - ring, 0), min(cx + ring + 1, nx)):
            full = gx == cx - ring or gx == cx + ring
            gy = cy - ring
            while gy <= cy + ring:
                if 0 <= gy < ny:
                    g = gx * ny + gy
                    for idx in range(start[g], start[g + 1]):
                        j = order[idx]
                        if j == i:
                            continue
                        ddx = sources[j, 0] - px
                        ddy = sources[j, 1] - py
                        d2 = ddx * ddx + ddy * ddy
                        if d2 > reach2:
                            continue
                        r = rank[j]
                        if cnt < kmax:
                            pos = cnt
                            cnt += 1
                        elif d2 < nb_d2[kmax - 1] or (
                            d2 == nb_d2[kmax - 1] and r < nb_rank[kmax - 1]
                        ):
                            pos = kmax - 1
                        else:
                            continue
                        while pos > 0 and (
                            nb_d2[pos - 1] > d2 or (nb_d2[pos - 1] == d2 and nb_rank[pos - 1] > r)
                        ):
                            nb_d2[pos] = nb_d2[pos - 1]
                            nb_idx[pos] = nb_idx[pos - 1]
                            nb_rank[pos] = nb_rank[pos - 1]
                            pos -= 1
                        nb_d2[pos] = d2
                        nb_idx[pos] = j
                        nb_rank[pos] = r
                gy += 1 if full else gap
        ring += 1
    return cnt


@numba.njit(cache=True)
def nearest_3x3(i, px, py, sources, origin, nx, ny, start, order, reach, kmax, nb_idx, nb_d2):
    """The ``kmax`` sources closest to (px, py) within ``reach`` among the 3 x 3 cells around
    it (cells at least ``reach`` wide), nearest first (insertion into the sorted buffers
    ``nb_idx`` / ``nb_d2``), without source ``i``: the search of a sparse crowd; returns how
    many."""
    reach2 = reach * reach
    cnt = 0
    cx, cy = cell_of(px, py, origin, nx, ny)
    for gx in range(max(cx - 1, 0), min(cx + 2, nx)):
        for gy in range(max(cy - 1, 0), min(cy + 2, ny)):
            g = gx * ny + gy
            for idx in range(start[g], start[g + 1]):
                j = order[idx]
                if j == i:
                    continue
                ddx = sources[j, 0] - px
                ddy = sources[j, 1] - py
                d2 = ddx * ddx + ddy * ddy
                if d2 > reach2:
                    continue
                if cnt < kmax:
                    pos = cnt
                    cnt += 1
                elif d2 < nb_d2[kmax - 1]:
                    pos = kmax - 1
                else:
                    continue
                while pos > 0 and nb_d2[pos - 1] > d2:
                    nb_d2[pos] = nb_d2[pos - 1]
                    nb_idx[pos] = nb_idx[pos - 1]
                    pos -= 1
                nb_d2[pos] = d2
                nb_idx[pos] = j
    return cnt
