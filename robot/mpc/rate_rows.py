"""A region's bound on how fast the commands change: linear rows of the step planner's QPs.

Commands that change every step are harder to walk than the same commands held: in MuJoCo,
sign flips every step of the lateral speed (0.6 m/s, +-0.25 m/s) and of the heading change
(1.0 m/s, +-0.2617 rad) fell inside the region that held and stepped commands had measured
(robot/envelope.py, the ``flipped`` and ``random`` trials).  A region therefore also bounds the
change from one step's command to the next, by the speed (robot/limits.py):

    |u_dth,q - u_dth,(q-1)| <= r_dth(v_q),   |v_lat,q - v_lat,(q-1)| <= r_lat(v_q),

with u_dth,(-1) the heading change commanded at the last step boundary (the planner remembers
it, as it does the lateral inputs), v_lat,0 fixed by the command before, and r(v_q) the bound
at both ends of the stage, min(r(kappa xdot_q), r(kappa xdot_(q+1))) (the speed changes over
a step; the measured bound is not monotone in speed).  The rows' entries are constant (+1,
-1); their bounds are r at the iterate's speeds (delta form), and the projected rollout clips
every change to r at its own rolled-out speeds, so every iterate holds them exactly unless
the region's turn bound there is tighter (it wins: the held commands' bound).  A box has
none.

The per-problem data sits at the tail of the lateral array (robot.mpc.lateral.lateral_array):
(u_dth,(-1), n, speeds (n), r_dth (n), r_lat (n)), n = 0 without bounds.

Example:
    >>> from robot.limits import MEASURED, REGION
    >>> has_rate_rows(MEASURED), has_rate_rows(REGION)
    (False, True)
"""

from __future__ import annotations

import numpy as np
from numba import njit

from robot.limits import LocomotionLimits
from robot.mpc.qp import QP_INF

NO_BOUND = 1.0e30  # a change bound the limits do not have (the projection's clip is exact)
N_RATE_ROWS = 2  # per stage: the heading change's, the lateral speed's


def has_rate_rows(limits: LocomotionLimits) -> bool:
    return limits.dth_change_bound is not None or limits.v_lat_change_bound is not None


def rate_tail(limits: LocomotionLimits, turn: float = 0.0) -> list[float]:
    """The lateral array's tail: the last heading change commanded, then both change bounds
    on common speed knots (a missing one: NO_BOUND)."""
    if not has_rate_rows(limits):
        return [float(turn), 0.0]
    bounds = [b for b in (limits.dth_change_bound, limits.v_lat_change_bound) if b is not None]
    v = np.unique(np.concatenate([np.asarray(b.speeds, float) for b in bounds]))
    r_dth = limits.dth_change_limit(v) * np.ones_like(v)
    r_lat = limits.v_lat_change_limit(v) * np.ones_like(v)
    r_dth = np.where(np.isfinite(r_dth), r_dth, NO_BOUND)
    r_lat = np.where(np.isfinite(r_lat), r_lat, NO_BOUND)
    return [float(turn), float(v.size), *v, *r_dth, *r_lat]


@njit(cache=True)
def _interp(x, xs, ys):  # pragma: no cover - compiled
    n = xs.shape[0]
    if x <= xs[0]:
        return ys[0]
    if x >= xs[n - 1]:
        return ys[n - 1]
    i = 0
    while xs[i + 1] <= x:
        i += 1
    return ys[i] + (ys[i + 1] - ys[i]) * (x - xs[i]) / (xs[i + 1] - xs[i])


@njit(cache=True)
def rate_start(lat):  # pragma: no cover - compiled
    """Index of the change bounds' tail in a lateral array (after g's knots)."""
    return 6 + 2 * int(lat[5])


@njit(cache=True)
def last_turn(lat):  # pragma: no cover - compiled
    at = rate_start(lat)
    return lat[at] if lat.shape[0] > at else 0.0


@njit(cache=True)
def change_limits(lat, xdot_a, xdot_b):  # pragma: no cover - compiled
    """(r_dth, r_lat) of a stage whose end-of-step velocities are xdot_a, xdot_b: each bound
    at both mean speeds kappa xdot, the smaller; NO_BOUND without bounds."""
    at = rate_start(lat)
    if lat.shape[0] < at + 2 or lat[at + 1] == 0.0:
        return NO_BOUND, NO_BOUND
    n = int(lat[at + 1])
    xs = lat[at + 2 : at + 2 + n]
    rd, rl = lat[at + 2 + n : at + 2 + 2 * n], lat[at + 2 + 2 * n : at + 2 + 3 * n]
    va, vb = lat[3] * xdot_a, lat[3] * xdot_b  # lat[3]: kappa, the mean-speed factor
    return (min(_interp(va, xs, rd), _interp(vb, xs, rd)),
            min(_interp(va, xs, rl), _interp(vb, xs, rl)))  # fmt: skip


@njit(cache=True)
def write_rate_bounds(s, u, lat, rows, lo, hi):  # pragma: no cover - compiled
    """Bounds of the delta QP's change rows at the iterate (s, u).  ``rows`` (N, 2): row 0 of
    stage q is du_dth,q - du_dth,(q-1) (q = 0: du_dth,0 alone, the last command constant),
    row 1 dv_lat,q - dv_lat,(q-1) (q = 0: free, v_lat,0 is fixed).  An iterate outside a row
    is not made worse (as linearisation.relax_missed_bounds)."""
    turn = last_turn(lat)
    for q in range(rows.shape[0]):
        r_dth, r_lat = change_limits(lat, s[q, 3], s[q + 1, 3])
        for c in range(2):
            row = rows[q, c]
            r = r_dth if c == 0 else r_lat
            if (c == 1 and q == 0) or r >= NO_BOUND:
                lo[row], hi[row] = -QP_INF, QP_INF
                continue
            prev = (turn if q == 0 else u[q - 1, 1]) if c == 0 else u[q - 1, 2]
            change = u[q, 1 + c] - prev
            lo[row], hi[row] = -r - change, r - change
            if lo[row] > 0.0:
                lo[row] = 0.0
            if hi[row] < 0.0:
                hi[row] = 0.0


def rate_row_entries(
    rows: np.ndarray, dth_cols: np.ndarray, lat_cols: np.ndarray
) -> tuple[list[int], list[int], list[float]]:
    """A's constant entries of the change rows (row, column, value), both QP forms."""
    ar: list[int] = []
    ac: list[int] = []
    av: list[float] = []
    for q in range(rows.shape[0]):
        for c, cols in ((0, dth_cols), (1, lat_cols)):
            ar.append(int(rows[q, c]))
            ac.append(int(cols[q]))
            av.append(1.0)
            if q >= 1:
                ar.append(int(rows[q, c]))
                ac.append(int(cols[q - 1]))
                av.append(-1.0)
    return ar, ac, av
