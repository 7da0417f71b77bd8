"""Uniform-grid neighbour search shared by the social-force and ORCA kernels (numba).

A counting sort of points into square cells of side >= the interaction cutoff: a point's
neighbours are in its own and the 8 surrounding cells, so each query is O(local density).
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True)
def build_grid(pts: np.ndarray, valid: np.ndarray, cell: float):
    """Bucket the valid rows of ``pts`` (m, >=2). Returns (origin, nx, ny, start, order)."""
    m = pts.shape[0]
    xmin = 1e300
    ymin = 1e300
    xmax = -1e300
    ymax = -1e300
    for i in range(m):
        if valid[i]:
            xmin = min(xmin, pts[i, 0])
            ymin = min(ymin, pts[i, 1])
            xmax = max(xmax, pts[i, 0])
            ymax = max(ymax, pts[i, 1])
    if xmin > xmax:
        xmin = ymin = 0.0
        xmax = ymax = 0.0
    nx = int((xmax - xmin) / cell) + 1
    ny = int((ymax - ymin) / cell) + 1
    # a huge sparse extent would make a huge grid: cap the cell count, enlarge the cells
    while nx * ny > 4 * m + 64:
        cell *= 2.0
        nx = int((xmax - xmin) / cell) + 1
        ny = int((ymax - ymin) / cell) + 1
    counts = np.zeros(nx * ny + 1, np.int64)
    key = np.full(m, -1, np.int64)
    for i in range(m):
        if valid[i]:
            cx = int((pts[i, 0] - xmin) / cell)
            cy = int((pts[i, 1] - ymin) / cell)
            key[i] = cx * ny + cy
            counts[key[i] + 1] += 1
    start = np.cumsum(counts)
    fill = start[:-1].copy()
    order = np.empty(start[-1], np.int64)
    for i in range(m):
        if key[i] >= 0:
            order[fill[key[i]]] = i
            fill[key[i]] += 1
    origin = np.array([xmin, ymin, cell])
    return origin, nx, ny, start, order


@numba.njit(cache=True)
def cell_of(x: float, y: float, origin: np.ndarray, nx: int, ny: int):
    cx = int(np.floor((x - origin[0]) / origin[2]))
    cy = int(np.floor((y - origin[1]) / origin[2]))
    return cx, cy


@numba.njit(cache=True)
def closest_on_segment(px: float, py: float, seg: np.ndarray):
    """Closest point of segment seg = (ax, ay, bx, by) to (px, py)."""
    ax, ay, bx, by = seg[0], seg[1], seg[2], seg[3]
    dx = bx - ax
    dy = by - ay
    ll = dx * dx + dy * dy
    t = 0.0
    if ll > 0.0:
        t = ((px - ax) * dx + (py - ay) * dy) / ll
        t = min(1.0, max(0.0, t))
    return ax + t * dx, ay + t * dy
