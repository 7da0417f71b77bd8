"""Lateral velocity in the step planner: the drift a step walks sideways, and the envelope's
|v_lat| <= g(v_sag) rows.

The walker (robot/walker.py) takes a lateral velocity per step: the ALIP lateral momentum
target at the end of the NEXT step, m H (+-periodic + v_lat) (robot/alip.py).  On the LIP a
step whose lateral velocity runs from e_q at its start to e_(q+1) at its end moves the CoM
sideways by

    dy_q = tanh(wT/2) / w * (e_q + e_(q+1))

(the periodic sway of the step width cancels within each step: it starts at +-P and ends at
-+P).  The planner's third input ``v_lat,q`` is e_(q+1), the lateral drift velocity at the end
of step q, in the frame of the heading th_q, so ``dy_q = h (e_q + v_lat,q)`` with
``h = tanh(wT/2)/w`` and e_0 given.  Because the walker's command for a step sets the momentum
one step later, e_1 = v_lat,0 was commanded at the last step boundary: it is fixed (equal to
the last command) and the command sent now is ``v_lat,1``.  e_0 is the command before that.

The envelope (robot/limits.py) bounds the lateral speed by the mean sagittal speed of the same
command: |v_lat,q| <= g(kappa xdot_q) for q >= 1, where xdot_q is the end-of-step velocity the
low level is commanded with beside it and kappa = tanh(wT/2)/(wT/2) its mean-speed factor.  g
is piecewise linear but not concave (flat, falling, flat), so the set is not convex; each QP
takes the segment of g at the iterate's speed as two linear rows (+-v_lat - g' kappa xdot <=
...), and the projected rollout of the line search clips to g itself, so every iterate holds
the bound exactly.

The per-problem array ``lat`` the compiled kernels take: (e_0, e_1, v_lat_max, kappa, h, n,
speeds (n), values (n)) with n = 0 for a box, then the change bounds' data (u_dth,(-1),
dth_step_max, v_lat_step_max; robot/mpc/rate_rows.py), last the sagittal lag's (flag, xdot_1;
robot/mpc/sagittal_lag.py).

Example:
    >>> import numpy as np
    >>> from robot.limits import REGION
    >>> lat = lateral_array(REGION, 0.0, 0.1)
    >>> kappa = lat[KAPPA]  # mean speed / end-of-step velocity of steady walking
    >>> [round(float(lateral_limit(lat, v / kappa)), 3) for v in (0.5, 0.9, 1.1)]
    [0.3, 0.187, 0.075]
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from robot.limits import LocomotionLimits

E0, E1, VMAX, KAPPA, DRIFT, NKNOTS = range(6)


def lateral_array(
    limits: LocomotionLimits,
    e0: float = 0.0,
    e1: float = 0.0,
    enabled: bool = True,
    turn: float = 0.0,
    sagittal: float | None = None,
    previous: float | None = None,
    step: float | None = None,
) -> np.ndarray:
    """The kernels' lateral data of one problem (see the module docstring); ``enabled=False``:
    no lateral motion (v_lat_max 0, e_0 = e_1 = 0).  Its tail holds the region's change
    bounds and ``turn``, the heading change commanded last (robot/mpc/rate_rows.py), then
    the sagittal lag's (flag, xdot_1): ``sagittal`` is the end-of-step speed already
    commanded for this step, None without the lag, and the bound on the commanded speed's
    change, ``step`` (end-of-step m/s) from ``previous`` (the command sent last; either None:
    no bound; robot/mpc/sagittal_lag.py)."""
    from robot.mpc.rate_rows import rate_tail
    from robot.mpc.sagittal_lag import lag_tail

    half = 0.5 * limits.omega * limits.step_time
    g = limits.v_lat_bound if enabled else None
    knots = [] if g is None else [len(g.speeds), *g.speeds, *g.values]
    head = [float(e0), float(e1)] if enabled else [0.0, 0.0]
    vmax = float(limits.v_lat_max) if enabled else 0.0
    return np.array(
        [*head, vmax, math.tanh(half) / half, math.tanh(half) / limits.omega,
         *(knots or [0]), *rate_tail(limits, turn), *lag_tail(sagittal, previous, step)]
    )  # fmt: skip


@njit(cache=True)
def lateral_segment(lat, v_mean):  # pragma: no cover - compiled
    """g and its slope dg/dv at the mean speed ``v_mean`` (the segment above a knot; zero
    slope beyond the ends), g capped at v_lat_max (slope 0 where the cap binds)."""
    vmax = lat[VMAX]
    n = int(lat[NKNOTS])
    if n == 0:
        return vmax, 0.0
    v = lat[NKNOTS + 1 : NKNOTS + 1 + n]
    b = lat[NKNOTS + 1 + n : NKNOTS + 1 + 2 * n]
    if v_mean < v[0]:
        g, slope = b[0], 0.0
    elif v_mean >= v[n - 1]:
        g, slope = b[n - 1], 0.0
    else:
        i = 0
        while v[i + 1] <= v_mean:
            i += 1
        slope = (b[i + 1] - b[i]) / (v[i + 1] - v[i])
        g = b[i] + slope * (v_mean - v[i])
    if g >= vmax:
        return vmax, 0.0
    return max(g, 0.0), slope


@njit(cache=True)
def lateral_limit(lat, xdot):  # pragma: no cover - compiled
    """The largest |v_lat| commanded beside the end-of-step velocity ``xdot``."""
    return lateral_segment(lat, lat[KAPPA] * xdot)[0]


@njit(cache=True)
def project_lateral(lat, q, xdot_q, value):  # pragma: no cover - compiled
    """Stage q's lateral input inside its bounds: e_1 at q = 0 (already commanded), else
    clipped to +-g(kappa xdot_q)."""
    if q == 0:
        return lat[E1]
    lim = lateral_limit(lat, xdot_q)
    return min(max(value, -lim), lim)


@njit(cache=True)
def drifts(u, lat):  # pragma: no cover - compiled
    """Each step's sideways CoM motion dy_q = h (e_q + v_lat,q) (N,)."""
    n = u.shape[0]
    out = np.empty(n)
    prev = lat[E0]
    for q in range(n):
        out[q] = lat[DRIFT] * (prev + u[q, 2])
        prev = u[q, 2]
    return out


@njit(cache=True)
def write_lateral_rows(
    s, u, lat, input_row0, lateral_row0, xdot_pos, ax, lo, hi
):  # pragma: no cover - compiled
    """Bounds of the lateral input rows (input row block from ``input_row0``, 3 per stage, the
    third) and of the lateral rows (from ``lateral_row0``, 2 per stage: +v_lat and -v_lat
    against g's segment at the iterate), and the rows' xdot entries ``ax[xdot_pos[2 (q-1) +
    i]]`` (q >= 1) in delta form; stage 0 is fixed (its row 0 <= dv_lat,0 <= 0).  On a flat
    segment of g (every stage of a box) the input row is |v_lat| <= g and the lateral rows
    are free: no row repeats another (an exact solver's multipliers would split between
    them)."""
    n = u.shape[0]
    big = 1.0e30
    kappa = lat[KAPPA]
    vmax = lat[VMAX]
    for q in range(n):
        r = input_row0 + 3 * q + 2
        if q == 0:
            lo[r], hi[r] = 0.0, 0.0
        else:
            lo[r], hi[r] = -vmax - u[q, 2], vmax - u[q, 2]
        if lo[r] > hi[r]:
            lo[r] = hi[r]
        ra, rb = lateral_row0 + 2 * q, lateral_row0 + 2 * q + 1
        lo[ra], lo[rb] = -big, -big
        hi[ra], hi[rb] = big, big
        if q == 0:
            continue
        g, slope = lateral_segment(lat, kappa * s[q, 3])
        ax[xdot_pos[2 * (q - 1)]] = -slope * kappa
        ax[xdot_pos[2 * (q - 1) + 1]] = -slope * kappa
        if slope == 0.0:  # a flat segment: the input row holds |v_lat| <= g on its own
            lo[r], hi[r] = -g - u[q, 2], g - u[q, 2]
            if lo[r] > 0.0:
                lo[r] = 0.0
            if hi[r] < 0.0:
                hi[r] = 0.0
            continue
        hi[ra] = g - u[q, 2]
        hi[rb] = g + u[q, 2]
        if hi[ra] < 0.0:  # the iterate is outside (it never is: relaxed to it)
            hi[ra] = 0.0
        if hi[rb] < 0.0:
            hi[rb] = 0.0


def lateral_rollout(
    s0: np.ndarray, inputs: np.ndarray, lat: np.ndarray, limits: LocomotionLimits
) -> np.ndarray:
    """States S_0..S_N (N+1, 4) under inputs (N, 3) (u_f, u_dth, v_lat) with the lateral
    drift of ``lat`` (no projection: robot.lip.rollout plus the sideways steps)."""
    from robot.lip import rollout

    u = np.ascontiguousarray(inputs, dtype=float)
    s = rollout(s0, u[:, :2], limits)
    if u.shape[1] < 3:
        return s
    dy = drifts(u, np.asarray(lat, float))
    th = s[:-1, 2]
    s[1:, 0] -= np.cumsum(np.sin(th) * dy)
    s[1:, 1] += np.cumsum(np.cos(th) * dy)
    return s
