"""The region's coupled speed-turn bound as linear rows of the step planner's QPs.

The region of robot/limits.py bounds a step's heading change by a piecewise-linear f of its
speed, |u_dth,q| <= f(xdot_(q+1)).  f is a staircase of the measured grid, not concave, so
its hypograph is not convex; the QPs take the largest concave piecewise-linear g <= f on the
knots of f (a small LP: the most area under g, g >= 0 up to v_sag_max so that straight
walking at full speed stays allowed) and write it as half-planes
|u_dth,q| <= a_i + b_i xdot_(q+1), two rows per half-plane and stage (+ and - u_dth).  Every
point the rows allow is inside the region (g <= f), and the QP can trade speed for turning:
slow down to turn instead of turning the wrong way or reversing.  g's top, max g, is the
input rows' |u_dth| bound (no row needed for a flat piece).  The velocity is the end-of-step
velocity, as for the other bounds (about 1.12 x the mean speed that f is of: conservative
where f falls).

Example:
    >>> from robot.limits import REGION
    >>> planes, top = turn_planes(REGION)
    >>> round(top, 4), planes.shape[1]
    (0.355, 2)
    >>> bool(np.all(g_of(planes, top, np.linspace(-0.1, 1.3, 57)) <= REGION.dth_limit(
    ...     np.linspace(-0.1, 1.3, 57)) + 1e-9))
    True
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numba import njit
from scipy.optimize import linprog

from robot.limits import LocomotionLimits
from robot.mpc.qp import QP_INF


@lru_cache(maxsize=16)
def _planes(limits: LocomotionLimits) -> tuple[np.ndarray, float]:
    f = limits.dth_bound
    if f is None:
        return np.zeros((0, 2)), float(limits.dth_max)
    lo, hi = limits.v_sag_min, limits.v_sag_max
    v = np.unique(np.r_[lo, hi, [s for s in f.speeds if lo < s < hi]])
    cap = np.asarray(limits.dth_limit(v), float)
    n, h = v.size, np.diff(v)
    if n < 3:  # one segment: g = f there (linear, so concave)
        y = cap
    else:
        # maximise the trapezoid area of g; g_j <= f_j, g >= 0, slopes non-increasing
        weight = np.zeros(n)
        weight[:-1] += 0.5 * h
        weight[1:] += 0.5 * h
        rows = np.zeros((n - 2, n))
        for j in range(n - 2):  # s_(j+1) - s_j <= 0, s_j = (y_(j+1) - y_j) / h_j
            rows[j, j] += 1.0 / h[j]
            rows[j, j + 1] -= 1.0 / h[j] + 1.0 / h[j + 1]
            rows[j, j + 2] += 1.0 / h[j + 1]
        res = linprog(-weight, A_ub=rows, b_ub=np.zeros(n - 2),
                      bounds=list(zip(np.zeros(n), cap, strict=True)), method="highs")  # fmt: skip
        if res.status != 0:
            raise ValueError(f"no concave bound under the region's turn bound: {res.message}")
        y = np.minimum(res.x, cap)
    slope = np.diff(y) / h
    planes: list[tuple[float, float]] = []
    for j in np.flatnonzero(np.abs(slope) > 1e-9):  # rising pieces too (f may rise from
        # the backward bound: REGION's f is 0.28 at -0.15 m/s, 0.36 at 0)
        a, b = y[j] - slope[j] * v[j], slope[j]
        if planes and abs(planes[-1][1] - b) < 1e-9:  # collinear with the last piece
            continue
        planes.append((float(a), float(b)))
    return np.array(planes, dtype=float).reshape(-1, 2), float(y.max())


def turn_planes(limits: LocomotionLimits) -> tuple[np.ndarray, float]:
    """Half-planes (m, 2) rows (a_i, b_i): |u_dth| <= a_i + b_i xdot, and the top |u_dth| <=
    top; none and dth_max for a box."""
    planes, top = _planes(limits)
    return planes.copy(), top


def g_of(planes: np.ndarray, top: float, v: np.ndarray) -> np.ndarray:
    """The rows' bound on |u_dth| at end-of-step velocities v: min(top, a_i + b_i v), >= 0."""
    v = np.asarray(v, float)
    g = np.full(v.shape, top)
    for a, b in planes:
        g = np.minimum(g, a + b * v)
    return np.maximum(g, 0.0)


@njit(cache=True)
def write_turn_bounds(s, u, planes, rows, lo, hi):  # pragma: no cover - compiled
    """Bounds of the delta QP's turn rows at the iterate (s, u).  ``rows`` (N, 2m): for stage
    q and plane i, row 2i is u_dth,q - b_i xdot_(q+1) <= a_i, row 2i+1 is
    u_dth,q + b_i xdot_(q+1) >= -a_i (the rows' entries are constant: turn_row_entries)."""
    for q in range(rows.shape[0]):
        x, d = s[q + 1, 3], u[q, 1]
        for i in range(planes.shape[0]):
            a, b = planes[i, 0], planes[i, 1]
            up, down = rows[q, 2 * i], rows[q, 2 * i + 1]
            lo[up] = -QP_INF
            hi[up] = a - (d - b * x)
            lo[down] = -a - (d + b * x)
            hi[down] = QP_INF
            # an iterate outside the rows (only from a state outside the region): do not
            # make it worse, as linearisation.relax_missed_bounds does for the others
            if hi[up] < 0.0:
                hi[up] = 0.0
            if lo[down] > 0.0:
                lo[down] = 0.0


def turn_row_entries(
    planes: np.ndarray, rows: np.ndarray, xdot_cols: np.ndarray, dth_cols: np.ndarray
) -> tuple[list[int], list[int], list[float]]:
    """A's constant entries of the turn rows (row, column, value) given each stage's columns
    of its end-of-step velocity and heading change (both forms: states or condensed w)."""
    ar: list[int] = []
    ac: list[int] = []
    av: list[float] = []
    for q in range(rows.shape[0]):
        for i, (_a, b) in enumerate(planes):
            for r, sign in ((rows[q, 2 * i], -1.0), (rows[q, 2 * i + 1], 1.0)):
                ar += [int(r), int(r)]
                ac += [int(xdot_cols[q]), int(dth_cols[q])]
                av += [sign * float(b), 1.0]
    return ar, ac, av
