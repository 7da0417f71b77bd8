"""A low level that reaches a commanded sagittal speed one step late: the step planner's model.

MuJoCo Digit's ALIP walker aims its sagittal momentum at the end of the NEXT step: a speed
commanded at touchdown k is walked at k + 2, and the end of the step now walking (k + 1) is
set by the command sent at k - 1 (tests/crowdsim/test_low_levels.py: a stop commanded at k is
still 0.62 m/s at k + 1 and 0.37 at k + 2).  The LIP low level walks a command within its step,
as the seed paper's model assumes.  With ``MpcConfig(sagittal_lag=True)`` the planner models
the lag (an option, off by default on both stacks: on MuJoCo it halves the planned-vs-walked
speed error but made the demo's 18 seeds worse, docs/mpc.md) as it does the lateral input's
(robot/mpc/lateral.py): xdot_1 is fixed at the command
already sent, so the first foot placement is fixed, u_f,0 = (xdot_1 - c xdot_0) / d (clipped to
the u_f bounds), and the command sent now is the plan's xdot_2 (``MpcResult.v_sag_cmd``).  The
QP's u_f,0 row is fixed (0 <= du_f,0 <= 0, both forms) and the rows that only u_f,0 moves
(xdot_1's bounds, step 0's CoM offset) are free: the speed is what it already is.

The same low level takes a new mean-speed command at most ``WalkerParams.max_speed_step``
(0.4 m/s) from the one before (robot/walker.py ``_accepted``); a larger jump is walked over
several steps.  The LIP's own bounds let a plan's first step brake from 0.6 to -0.1 m/s, and
the planner then planned on from a brake the walker never walked (corridor_sf, MuJoCo: commands
1.07, -0.10, 1.15, 0.46, 0.64, -0.05 m/s in six steps, then a fall; docs/scenarios.md, session
13).  With ``MpcConfig.sagittal_step`` the speed the plan commands (xdot_1, with the lag
xdot_2) stays within that of the command sent last: the projection clips it and the QP's
velocity row of that step holds it (:func:`command_stage`, :func:`command_speeds`).

The per-problem data sits at the very end of the lateral array (robot.mpc.lateral_array):
(flag, xdot_1, dv, v_last): flag 0 = no lag; dv (end-of-step m/s, 0 = no bound) the largest
change of the commanded speed from ``v_last``, the command sent last.

Example:
    >>> from robot.limits import MEASURED
    >>> from robot.mpc.lateral import lateral_array
    >>> lat = lateral_array(MEASURED, sagittal=0.4)
    >>> bool(lagged(lat)), float(lat[-3]), command_stage(lat)
    (True, 0.4, -1)
    >>> bool(lagged(lateral_array(MEASURED)))
    False
    >>> lat = lateral_array(MEASURED, previous=0.8, step=0.45)
    >>> command_stage(lat), float(lat[-2]), float(lat[-1])
    (0, 0.45, 0.8)
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from robot.limits import LocomotionLimits


def lag_tail(
    sagittal: float | None, previous: float | None = None, step: float | None = None
) -> list[float]:
    """The lateral array's last four entries: (1, xdot_1) with the lag, (0, 0) without, then
    (dv, v_last): the commanded speed's largest change ``step`` (end-of-step m/s) from
    ``previous``, the command sent last, or (0, 0) without either."""
    tail = [0.0, 0.0]
    if sagittal is not None:
        v = float(sagittal)
        tail = [1.0, v if math.isfinite(v) else 0.0]
    if previous is None or step is None or not math.isfinite(float(previous)) or step <= 0.0:
        return [*tail, 0.0, 0.0]
    return [*tail, float(step), float(previous)]


@njit(cache=True)
def lagged(lat):  # pragma: no cover - compiled
    return lat[lat.shape[0] - 4] != 0.0


@njit(cache=True)
def fixed_foot(lat, xdot0, lims, coef4):  # pragma: no cover - compiled
    """u_f,0 that ends step 0 at the xdot_1 already commanded, inside the u_f bounds."""
    uf = (lat[lat.shape[0] - 3] - coef4[2] * xdot0) / coef4[3]
    return min(max(uf, lims[0]), lims[1])


@njit(cache=True)
def command_stage(lat):  # pragma: no cover - compiled
    """The stage whose end speed is the command sent now (0; 1 with the lag), -1 without a
    bound on its change."""
    if lat[lat.shape[0] - 2] <= 0.0:
        return -1
    return 1 if lagged(lat) else 0


@njit(cache=True)
def command_speeds(lat, v_min, v_max):  # pragma: no cover - compiled
    """The command stage's end-speed bounds: [v_min, v_max] within dv of the command sent
    last; where they do not meet (a slowed re-plan's top below what the walker brakes to), the
    walker's nearest edge: it walks no deeper a brake whatever is planned."""
    dv, v_last = lat[lat.shape[0] - 2], lat[lat.shape[0] - 1]
    lo, hi = max(v_min, v_last - dv), min(v_max, v_last + dv)
    if lo > hi:
        lo = v_last - dv if v_last - dv > v_max else v_last + dv
        hi = lo
    return lo, hi


@njit(cache=True)
def write_lag_rows(lat, s, n, k, input_row0, lo, hi):  # pragma: no cover - compiled
    """With the lag: du_f,0 fixed at 0 (the iterate holds the fixed foot), xdot_1's bound row
    and step 0's CoM row free (only u_f,0 moves them).  With a bound on the command's change
    (:func:`command_stage`): the command stage's velocity row bounds the speeds of
    :func:`command_speeds` (its v_min, v_max read back from the row, written by
    robot/mpc/linearisation.py as bound - the iterate's speed), where the iterate ``s`` holds
    them (the projection drops them where the foot and CoM bounds leave no room).  Rows as
    robot/mpc/layout.py: the velocity rows end where the input rows start, the CoM rows follow
    the k n slack rows."""
    big = 1.0e30
    v0 = input_row0 - n
    if lagged(lat):
        lo[input_row0], hi[input_row0] = 0.0, 0.0
        lo[v0], hi[v0] = -big, big
        c0 = input_row0 + 3 * n + k * n
        lo[c0], hi[c0] = -big, big
    q = command_stage(lat)
    if q < 0 or q >= n:
        return
    v = s[q + 1, 3]
    vlo, vhi = command_speeds(lat, lo[v0 + q] + v, hi[v0 + q] + v)
    if v < vlo - 1e-9 or v > vhi + 1e-9:
        return
    lo[v0 + q], hi[v0 + q] = vlo - v, vhi - v


def fix_first_foot(
    u: np.ndarray, xdot0: float, lat: np.ndarray, limits: LocomotionLimits
) -> np.ndarray:
    """A copy of ``u`` (N, 3) with u_f,0 the fixed foot where ``lat`` has the lag (safe stops,
    the IPOPT reference)."""
    from robot.lip import step_coefficients
    from robot.mpc.problem import kernel_limits

    lat = np.asarray(lat, float)
    u = np.array(u, dtype=float)
    if lagged(lat):
        lims, coef4 = kernel_limits(limits, step_coefficients(limits))
        u[0, 0] = fixed_foot(lat, float(xdot0), lims, coef4)
    return u


def sagittal_command(states: np.ndarray, lat: np.ndarray) -> float:
    """The sagittal speed to send the low level: xdot_2 with the lag, else xdot_1."""
    return float(states[2 if lagged(np.asarray(lat, float)) else 1, 3])


def lagged_safe_stop(
    u: np.ndarray, xdot0: float, lat: np.ndarray, limits: LocomotionLimits
) -> np.ndarray:
    """Safe-stop inputs ``u`` (robot.mpc.result.safe_stop_inputs) for a lagging low level:
    step 0 ends at the speed already commanded, the braking starts from there (a copy)."""
    from robot.lip import step_coefficients
    from robot.mpc.result import safe_stop_inputs

    u = fix_first_foot(u, xdot0, lat, limits)
    if lagged(np.asarray(lat, float)) and u.shape[0] > 1:
        k = step_coefficients(limits)
        xdot1 = k.c * float(xdot0) + k.d * u[0, 0]
        u[1:, :2] = safe_stop_inputs(xdot1, u.shape[0] - 1, limits)[:, :2]
    return u
