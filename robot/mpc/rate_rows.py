"""A region's bound on how fast the commands change: linear rows of the step planner's QPs.

Commands that change every step are harder to walk than the same commands held: in MuJoCo,
sign flips every step of the lateral speed (0.6 m/s, +-0.25 m/s) and of the heading change
(1.0 m/s, +-0.2617 rad) fell inside the region that held and stepped commands had measured
(robot/envelope.py, the ``flipped`` and ``random`` trials).  A region therefore also bounds the
change from one step's command to the next, by the speed (robot/limits.py):

    |u_dth,q - u_dth,(q-1)| <= r_dth(kappa xdot_e),   |v_lat,q - v_lat,(q-1)| <= r_lat(kappa xdot_e)

for both ends e = q, q + 1 of the stage (the speed changes over a step), with u_dth,(-1) the
heading change commanded at the last step boundary (the planner remembers it, as it does the
lateral inputs) and v_lat,0 fixed by the command before.

The measured bound is a staircase in speed (0.3 rad up to 0.3 m/s, 0.13 to 0.6, ...: the
last safe candidate of each speed).  Taken at the iterate's speed it has no slope, so no QP
saw that slowing down buys agility (IPOPT did: SQP-IPOPT cost gaps up to 1.5 with these rows;
docs/digit.md).  The planner takes instead the staircase's greatest convex minorant r over
the mean speeds the MPC can command (kappa [v_sag_min, v_sag_max]; :func:`change_knots`):
piecewise linear through the staircase's lower corners, so r <= the measured bound
everywhere.  Each QP takes a piece of r at the iterate's speed (the one that holds LOOK_AHEAD
faster: below a kink, the flatter one), as rows with a speed entry,

    du - r'(v) kappa dxdot_e <= r(v) - (u_q - u_(q-1)),   du + r'(v) kappa dxdot_e >= -r(v) - ...,

four per bound and stage (two ends, two signs), and because r is convex each of its pieces
lies below r at every speed: every QP step satisfies r itself (no linearisation error to
mend).
The projected rollout clips every change to r at its own rolled-out speeds (the smaller of
both ends), so every iterate holds them exactly unless the region's turn bound there is
tighter (it wins: the held commands' bound).  The IPOPT reference imposes the same r
(robot/mpc/reference.py).  A box has none.

Faster than the MPC commands (only a step's start, the speed walked, gets there) r is the
measured bound, at most r at the top, and no row looks ahead past the top: a slowed re-plan
(robot/mpc/slack_replan.py, top 0.34 m/s) keeps its own r at its speeds, and its first step
changes the commands no more than the region allows from the speed walked.

The per-problem data sits at the tail of the lateral array (robot.mpc.lateral.lateral_array):
(u_dth,(-1), n, speeds (n), r_dth (n), r_lat (n), top), r's knots in mean speed and the
fastest mean speed commanded, n = 0 (and no top) without bounds.

Example:
    >>> from robot.limits import MEASURED, REGION
    >>> has_rate_rows(MEASURED), has_rate_rows(REGION)
    (False, True)
    >>> v, r_dth, _ = change_knots(REGION)
    >>> bool(np.all(r_dth <= REGION.dth_change_limit(v) + 1e-12))  # under the measured bound
    True
    >>> top = v <= 1.03  # the mean speeds it commands (REGION: up to 1.022 m/s)
    >>> bool(np.all(np.diff(np.diff(r_dth[top]) / np.diff(v[top])) >= -1e-12))  # convex there
    True
    >>> float(np.interp(1.2, v, r_dth))  # faster: the measured bound (0 above 1.15 m/s mean)
    0.0
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numba import njit

from robot.limits import LocomotionLimits, SpeedBound
from robot.mpc.lateral import KAPPA, lateral_segment
from robot.mpc.qp import QP_INF

NO_BOUND = 1.0e30  # a change bound the limits do not have (the projection's clip is exact)
# per stage: (heading change, lateral speed) x (end q, end q + 1) x (upper, lower)
# m/s (mean speed): each QP takes the piece of r that holds this much faster than the iterate.
# Below a kink, r's own tangent (the steeper piece) would forbid speeding up past it with the
# change at the bound, and the SQP stopped there (a plan 13% above IPOPT's, whose
# start from that plan went on to IPOPT's cost); the flatter piece is below r too (r is
# convex), by at most the slope change x this.
LOOK_AHEAD = 0.02
N_RATE_ROWS = 8


def has_rate_rows(limits: LocomotionLimits) -> bool:
    return limits.dth_change_bound is not None or limits.v_lat_change_bound is not None


def _mean_speeds(limits: LocomotionLimits) -> tuple[float, float]:
    """The mean speeds kappa xdot of the end-of-step velocities the MPC may command."""
    half = 0.5 * limits.omega * limits.step_time
    kappa = math.tanh(half) / half
    return kappa * limits.v_sag_min, kappa * limits.v_sag_max


def convex_minorant(bound: SpeedBound, lo: float, hi: float) -> tuple[np.ndarray, np.ndarray]:
    """Knots (speeds, values) of the greatest convex function <= ``bound`` on [lo, hi]: the
    lower convex hull of its knots there and its values at lo and hi.

        >>> stairs = SpeedBound(speeds=(0.0, 0.3, 0.31, 1.0), values=(0.3, 0.3, 0.13, 0.13))
        >>> v, r = convex_minorant(stairs, 0.0, 1.0)
        >>> v.tolist(), r.tolist()
        ([0.0, 0.31, 1.0], [0.3, 0.13, 0.13])
    """
    v = np.unique(np.r_[lo, hi, [s for s in bound.speeds if lo < s < hi]])
    b = np.asarray(bound(v), float)
    hull: list[int] = []
    for i in range(v.size):  # monotone chain: drop a point above the chord of its neighbours
        while len(hull) >= 2:
            a, m = hull[-2], hull[-1]
            cross = (v[m] - v[a]) * (b[i] - b[a]) - (b[m] - b[a]) * (v[i] - v[a])
            if cross > 1e-15:  # m lies below the chord a-i: convex so far
                break
            hull.pop()
        hull.append(i)
    return v[hull], b[hull]


def change_knots(limits: LocomotionLimits) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The planner's change bounds: speeds (mean, m/s) and r_dth, r_lat there, each the convex
    minorant of the limits' bound over the MPC's mean speeds (a missing one: inf)."""
    lo, hi = _mean_speeds(limits)
    parts = [None if b is None else _planner_bound(b, lo, hi)
             for b in (limits.dth_change_bound, limits.v_lat_change_bound)]  # fmt: skip
    v = np.unique(np.concatenate([p[0] for p in parts if p is not None]))
    r = [np.full(v.shape, np.inf) if p is None else np.interp(v, *p) for p in parts]
    return v, r[0], r[1]


def _planner_bound(bound: SpeedBound, lo: float, hi: float) -> tuple[np.ndarray, np.ndarray]:
    """r's knots: the convex minorant on [lo, hi], then beyond hi the measured bound, at most
    r(hi).  Beyond hi only a step's start is met, the speed walked when the plan starts (a
    slowed re-plan caps its speeds at 0.34 m/s while Digit may walk 1 m/s): held flat at r(hi)
    there, the 0.34 m/s bound (0.26) let such a re-plan's first step turn 0.26 rad more than
    the step before at 0.85 m/s, where the measured bound is 0.03 (univ_fig5 seed 6 fell)."""
    v, r = convex_minorant(bound, lo, hi)
    above = np.array([s for s in bound.speeds if s > hi], float)
    return np.r_[v, above], np.r_[r, np.minimum(r[-1], np.asarray(bound(above), float))]


def rate_tail(limits: LocomotionLimits, turn: float = 0.0) -> list[float]:
    """The lateral array's tail: the last heading change commanded, then both change bounds
    (:func:`change_knots`) on common speed knots (a missing one: NO_BOUND)."""
    return [float(turn), *_knot_tail(limits)]


@lru_cache(maxsize=32)
def _knot_tail(limits: LocomotionLimits) -> tuple[float, ...]:
    """:func:`rate_tail` after ``turn``: a function of the (frozen) limits alone, computed
    once per limits (the convex minorants cost about 0.3 ms, at every problem built)."""
    if not has_rate_rows(limits):
        return (0.0,)
    v, r_dth, r_lat = change_knots(limits)
    r_dth = np.where(np.isfinite(r_dth), r_dth, NO_BOUND)
    r_lat = np.where(np.isfinite(r_lat), r_lat, NO_BOUND)
    top = _mean_speeds(limits)[1]  # the fastest mean speed the MPC commands (change_segments)
    return (float(v.size), *map(float, v), *map(float, r_dth), *map(float, r_lat), float(top))


@njit(cache=True)
def _segment(x, xs, ys):  # pragma: no cover - compiled
    """The piecewise-linear y(x) through (xs, ys), flat beyond the ends, and its slope (the
    segment above a knot)."""
    n = xs.shape[0]
    if x < xs[0]:
        return ys[0], 0.0
    if x >= xs[n - 1]:
        return ys[n - 1], 0.0
    i = 0
    while xs[i + 1] <= x:
        i += 1
    slope = (ys[i + 1] - ys[i]) / (xs[i + 1] - xs[i])
    return ys[i] + slope * (x - xs[i]), slope


@njit(cache=True)
def rate_start(lat):  # pragma: no cover - compiled
    """Index of the change bounds' tail in a lateral array (after g's knots)."""
    return 6 + 2 * int(lat[5])


@njit(cache=True)
def last_turn(lat):  # pragma: no cover - compiled
    at = rate_start(lat)
    return lat[at] if lat.shape[0] > at else 0.0


@njit(cache=True)
def change_segments(lat, xdot, ahead=0.0):  # pragma: no cover - compiled
    """(r_dth, dr_dth/dxdot, r_lat, dr_lat/dxdot) at the end-of-step velocity ``xdot`` (r at
    the mean speed kappa xdot); NO_BOUND and 0 without bounds.  With ``ahead`` > 0: the
    piece of r that holds ``ahead`` m/s faster, its line at kappa xdot (r is convex up to
    the top speed the MPC commands, so each of its pieces lies below it there), at most the
    piece that ends at that top: beyond it r is the measured bound, for the speed walked."""
    at = rate_start(lat)
    if lat.shape[0] < at + 2 or lat[at + 1] == 0.0:
        return NO_BOUND, 0.0, NO_BOUND, 0.0
    n = int(lat[at + 1])
    xs = lat[at + 2 : at + 2 + n]
    kappa = lat[3]  # the mean-speed factor
    v = kappa * xdot
    x, reach = v + ahead, ahead
    top = lat[at + 2 + 3 * n]
    if ahead > 0.0 and v <= top <= x:  # no look-ahead past the commanded speeds
        x = top - 1.0e-9
        reach = x - v
    rd, sd = _segment(x, xs, lat[at + 2 + n : at + 2 + 2 * n])
    rl, sl = _segment(x, xs, lat[at + 2 + 2 * n : at + 2 + 3 * n])
    return rd - sd * reach, kappa * sd, rl - sl * reach, kappa * sl


@njit(cache=True)
def same_pieces(lat, s_a, s_b):  # pragma: no cover - compiled
    """Whether the QPs at rollouts s_a and s_b take the same pieces of the change bounds r
    and of the lateral bound g at every end-of-step velocity (their speed-coupled rows are
    then the same linear functions)."""
    for q in range(s_a.shape[0]):
        _, sa, _, la = change_segments(lat, s_a[q, 3], LOOK_AHEAD)
        _, sb, _, lb = change_segments(lat, s_b[q, 3], LOOK_AHEAD)
        if sa != sb or la != lb:
            return False
        if lateral_segment(lat, lat[KAPPA] * s_a[q, 3])[1] != lateral_segment(
            lat, lat[KAPPA] * s_b[q, 3]
        )[1]:
            return False
    return True


@njit(cache=True)
def change_limits(lat, xdot_a, xdot_b):  # pragma: no cover - compiled
    """(r_dth, r_lat) of a stage whose end-of-step velocities are xdot_a, xdot_b: each bound
    at both ends, the smaller; NO_BOUND without bounds."""
    da, _, la, _ = change_segments(lat, xdot_a)
    db, _, lb, _ = change_segments(lat, xdot_b)
    return min(da, db), min(la, lb)


@njit(cache=True)
def write_rate_bounds(s, u, lat, rows, xdot_at, ax, lo, hi):  # pragma: no cover - compiled
    """Bounds and speed entries of the delta QP's change rows at the iterate (s, u).  ``rows``
    (N, 8): stage q's row 4c + 2e (+1 for the lower one) bounds the change of input c (0: the
    heading change, 1: the lateral speed) by r's tangent at the end-of-step velocity
    xdot_(q+e); its entries are +-1 on the inputs (rate_row_entries) and -+r' on xdot_(q+e),
    at ``ax[xdot_at[q, row]]`` (-1: xdot_0, a constant).  The lateral rows of stage 0 are
    free (v_lat,0 is fixed).  An iterate outside a row is not made worse (as
    linearisation.relax_missed_bounds)."""
    turn = last_turn(lat)
    for q in range(rows.shape[0]):
        for e in range(2):
            rd, sd, rl, sl = change_segments(lat, s[q + e, 3], LOOK_AHEAD)
            for c in range(2):
                r, slope = (rd, sd) if c == 0 else (rl, sl)
                up, down = rows[q, 4 * c + 2 * e], rows[q, 4 * c + 2 * e + 1]
                free = (c == 1 and q == 0) or r >= NO_BOUND
                if xdot_at[q, 4 * c + 2 * e] >= 0:
                    ax[xdot_at[q, 4 * c + 2 * e]] = 0.0 if free else -slope
                    ax[xdot_at[q, 4 * c + 2 * e + 1]] = 0.0 if free else slope
                lo[up], hi[down] = -QP_INF, QP_INF
                if free:
                    hi[up], lo[down] = QP_INF, -QP_INF
                    continue
                prev = (turn if q == 0 else u[q - 1, 1]) if c == 0 else u[q - 1, 2]
                change = u[q, 1 + c] - prev
                hi[up] = max(r - change, 0.0)
                lo[down] = min(-r - change, 0.0)


def rate_row_entries(
    rows: np.ndarray, dth_cols: np.ndarray, lat_cols: np.ndarray, xdot_cols: np.ndarray
) -> tuple[list[int], list[int], list[float], list[int], list[int], np.ndarray]:
    """A's entries of the change rows, both QP forms: the constant ones (row, column, value;
    +1 on input q, -1 on input q - 1), then the speed entries' (row, column) and, (N, 8), each
    row's index among them (-1: none).  ``xdot_cols`` (N + 1): the column of xdot_0..xdot_N
    (-1: a constant)."""
    ar: list[int] = []
    ac: list[int] = []
    av: list[float] = []
    vr: list[int] = []
    vc: list[int] = []
    at = np.full(rows.shape, -1, dtype=np.int64)
    for q in range(rows.shape[0]):
        for c, cols in ((0, dth_cols), (1, lat_cols)):
            for e in range(2):
                for side in range(2):
                    row = int(rows[q, 4 * c + 2 * e + side])
                    ar.append(row)
                    ac.append(int(cols[q]))
                    av.append(1.0)
                    if q >= 1:
                        ar.append(row)
                        ac.append(int(cols[q - 1]))
                        av.append(-1.0)
                    if xdot_cols[q + e] >= 0:
                        at[q, 4 * c + 2 * e + side] = len(vr)
                        vr.append(row)
                        vc.append(int(xdot_cols[q + e]))
    return ar, ac, av, vr, vc, at
