"""The env's STL term: ReLU(-rho) of phi_vel and phi_dth of each commanded path, per step.

The same numbers as :meth:`planners.stl.LocomotionSpecs.margins` (the planner's own
specification code, exact robustness in closed form), bit for bit (tested), at a tenth of its
cost for a handful of 8-waypoint paths: the arithmetic runs in NumPy (IEEE, the same
operations in the same order) and only the transcendental functions (atan2, sin, cos) go
through torch, batched into four calls, so they are torch's own results wherever torch runs.
Per env step the torch form cost about 380 us of a 3 ms lip step (12 pedestrians), almost
all of it per-operation overhead on tensors of eight elements.

Example:
    >>> import numpy as np
    >>> from robot.limits import DEFAULT_LIMITS
    >>> straight = np.array([[[0.2 * k, 0.0] for k in range(1, 9)]])  # 0.5 m/s straight on
    >>> violations = stl_violations(straight, np.zeros(1), DEFAULT_LIMITS)
    >>> violations.shape, float(violations.max())
    ((1, 2), 0.0)
"""

from __future__ import annotations

import numpy as np
import torch

from planners.stl import MIN_STEP
from robot.limits import LocomotionLimits, SpeedBound

_STEPS = np.arange(64)  # waypoint indices (paths have 8)


def _torch(fn, x: np.ndarray) -> np.ndarray:  # noqa: ANN001 - a torch elementwise function
    return fn(torch.from_numpy(x)).numpy()


def _speed_bound(bound: SpeedBound, v: np.ndarray) -> np.ndarray:
    """planners.stl.speed_bound in NumPy (the same sums in the same order)."""
    out = np.full_like(v, bound.values[0])
    for i in range(len(bound.speeds) - 1):
        v0, v1 = bound.speeds[i], bound.speeds[i + 1]
        slope = (bound.values[i + 1] - bound.values[i]) / (v1 - v0)
        out = out + slope * (np.clip(v, v0, v1) - v0)
    return out


def _region_margin(
    bound: SpeedBound | None, cap: float, x: np.ndarray, v: np.ndarray
) -> np.ndarray:
    limit = np.full_like(v, cap)
    if bound is not None:
        limit = np.minimum(limit, _speed_bound(bound, v))
    return np.minimum(limit - x, limit + x)


def stl_margins(
    paths: np.ndarray, heading0: np.ndarray, limits: LocomotionLimits
) -> tuple[np.ndarray, np.ndarray]:
    """rho of phi_vel and phi_dth, each (m,), of float64 paths (m, 8, 2) relative to the
    robots, which head ``heading0`` (m,) now (planners.stl.path_signals' signals)."""
    paths = np.asarray(paths, np.float64)
    m, n = paths.shape[0], paths.shape[1]
    d = paths.copy()  # p_k - p_(k-1), p_0 - 0
    np.subtract(paths[:, 1:], paths[:, :-1], out=d[:, 1:])
    dx, dy = d[..., 0], d[..., 1]
    moving = np.sqrt(dx * dx + dy * dy) >= MIN_STEP
    safe = np.where(moving[..., None], d, 1.0)  # atan2 of a zero step is never gathered
    raw = torch.atan2(torch.from_numpy(safe[..., 1]), torch.from_numpy(safe[..., 0])).numpy()
    # the heading of step k: that of the last moving step up to k (heading0 before any)
    last = np.maximum.accumulate(np.where(moving, _STEPS[:n], -1), axis=-1)
    headings = np.empty((m, n + 1))
    headings[:, 0] = heading0
    headings[:, 1:] = raw
    heading = headings[np.arange(m)[:, None], last + 1]
    both = np.empty((m, 2 * n))  # [previous heading, heading change]: one sin, one cos call
    both[:, 0] = heading0
    both[:, 1:n] = heading[:, :-1]
    np.subtract(heading, both[:, :n], out=both[:, n:])
    sin, cos = _torch(torch.sin, both), _torch(torch.cos, both)
    c, s = cos[:, :n], sin[:, :n]
    # contiguous, as planners.stl.wrap_angle has them: torch's atan2 rounds differently on
    # strided input (another kernel); the raw headings above are strided there too
    wrapped = torch.atan2(torch.from_numpy(sin[:, n:].copy()), torch.from_numpy(cos[:, n:].copy()))
    dth = wrapped.numpy()
    v_sag = (dx * c + dy * s) / limits.step_time
    v_lat = (-dx * s + dy * c) / limits.step_time
    sag = np.minimum(limits.v_sag_max - v_sag, v_sag - limits.v_sag_min)
    if limits.is_region:
        lat = _region_margin(limits.v_lat_bound, limits.v_lat_max, v_lat, v_sag)
        head = _region_margin(limits.dth_bound, limits.dth_max, dth, v_sag)
    else:
        lat = np.minimum(limits.v_lat_max - v_lat, v_lat + limits.v_lat_max)
        head = limits.dth_max - np.abs(dth)
    return np.minimum(sag, lat).min(-1), head.min(-1)


def stl_violations(
    paths: np.ndarray, heading0: np.ndarray, limits: LocomotionLimits
) -> np.ndarray:
    """(m, 2) ReLU(-rho) of phi_vel, phi_dth of each path (see :func:`stl_margins`)."""
    vel, head = stl_margins(paths, heading0, limits)
    return np.maximum(-np.stack([vel, head], -1), 0.0)
