"""planners.stl.path_margins for one batch of finite float64 paths (m, 8, 2), in few calls.

The env's STL term asks for the margins of one or two paths at every step, where the
general code spends most of its time on some 45 small NumPy calls between torch's kernels.
Here torch's kernels (the step norms, atan2, sin, cos) run on arrays of the shapes and
strides the general code gives them, so they round the same, and the IEEE arithmetic around
them (differences, the held headings, the projections, the region bounds, the minima) runs in
three compiled loops doing the same operations in the same order, without fastmath: the
same bits (tests/planners/test_stl.py). Minima of finite numbers are exact whichever of two
equal values is kept (zeros here come from subtractions and are +0), so only finite input
comes here; anything else takes the general code.

Example:
    >>> import numpy as np
    >>> from planners.stl import path_margins
    >>> from robot.limits import DEFAULT_LIMITS
    >>> paths = np.cumsum(np.full((2, 8, 2), 0.1), axis=1)
    >>> fast = margins(paths, np.zeros(2), DEFAULT_LIMITS)
    >>> slow = path_margins(paths.astype(np.float32), np.zeros(2, np.float32))  # the general
    >>> bool(np.allclose(fast["velocity"], slow["velocity"], atol=1e-6))
    True
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import torch
from numba import njit

from robot.limits import LocomotionLimits, SpeedBound

_atan2, _sin, _cos, _from = torch.atan2, torch.sin, torch.cos, torch.from_numpy
_norm = torch.linalg.vector_norm
_NO_SEGMENTS = np.zeros((3, 0))


def usable(path: object, heading0: object) -> bool:
    """Whether ``margins`` takes these arguments: float64 arrays (m, 8, 2) and (m,), finite."""
    return (
        type(path) is np.ndarray and type(heading0) is np.ndarray
        and path.dtype == np.float64 and heading0.dtype == np.float64
        and path.ndim == 3 and path.shape[1:] == (8, 2) and heading0.shape == path.shape[:1]
        and bool(np.isfinite(path).all()) and bool(np.isfinite(heading0).all())
    )  # fmt: skip


def margins(path: np.ndarray, heading0: np.ndarray, limits: LocomotionLimits) -> dict:
    """path_margins(path, heading0, limits) for :func:`usable` arguments, bit for bit."""
    from planners.stl import MIN_STEP

    d = path.copy()  # _NumpyOps.step_of's differences and norms
    np.subtract(path[..., 1:, :], path[..., :-1, :], out=d[..., 1:, :])
    step = _norm(_from(d), dim=-1).numpy()
    safe, last = _held(d, step, MIN_STEP)
    raw = _atan2(_from(safe[..., 1]), _from(safe[..., 0])).numpy()
    heading, prev, turn = _headings(raw, last, heading0)
    prev_t, turn_t = _from(prev), _from(turn)
    c, s = _cos(prev_t).numpy(), _sin(prev_t).numpy()
    dth = _atan2(_sin(turn_t), _cos(turn_t)).numpy()
    velocity, head = np.empty(path.shape[0]), np.empty(path.shape[0])
    _bounded(d, c, s, dth, *_bounds(limits), velocity, head)
    return {"velocity": velocity, "heading": head}


def _bounds(lim: LocomotionLimits) -> tuple:
    """(step time, v_sag max, min, region?, lateral cap, its segments, turn cap, its)."""
    lat, turn = _segment_table(lim.v_lat_bound), _segment_table(lim.dth_bound)
    return (lim.step_time, lim.v_sag_max, lim.v_sag_min, lim.is_region, lim.v_lat_max, lat,
            lim.dth_max, turn)  # fmt: skip


@lru_cache(maxsize=64)
def bound_segments(bound: SpeedBound, dtype: np.dtype) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(v0, v1, slope) of each segment of ``bound``, in ``dtype`` (the values a Python float
    takes in arithmetic with an array of that dtype)."""
    v0 = [bound.speeds[i] for i in range(len(bound.speeds) - 1)]
    v1 = [bound.speeds[i + 1] for i in range(len(bound.speeds) - 1)]
    slope = [(bound.values[i + 1] - bound.values[i]) / (b - a)
             for i, (a, b) in enumerate(zip(v0, v1, strict=True))]  # fmt: skip
    return tuple(np.array(x, dtype=dtype) for x in (v0, v1, slope))


_SEGMENTS: dict[int, tuple[SpeedBound, np.ndarray]] = {}


def _segment_table(bound: SpeedBound | None) -> np.ndarray:
    """(3 + 1, k) v0, v1, slope of each segment and b(v_0) first (bound_segments'
    values in float64), (3, 0) without a bound."""
    if bound is None:
        return _NO_SEGMENTS
    got = _SEGMENTS.get(id(bound))
    if got is None or got[0] is not bound:
        v0, v1, slope = bound_segments(bound, np.dtype(np.float64))
        table = np.zeros((4, v0.size))
        table[0], table[1], table[2], table[3, 0] = v0, v1, slope, bound.values[0]
        got = _SEGMENTS[id(bound)] = (bound, table)
    return got[1]


@njit(cache=True)
def _held(d: np.ndarray, step: np.ndarray, min_step: float):  # noqa: ANN202 - compiled
    """np.where(moving, d, 1) and the last moving step up to each (-1 before any)."""
    m, n = step.shape
    safe = np.empty_like(d)
    last = np.empty((m, n), np.int64)
    for i in range(m):
        k = -1
        for j in range(n):
            if step[i, j] >= min_step:
                safe[i, j, 0], safe[i, j, 1] = d[i, j, 0], d[i, j, 1]
                k = j
            else:
                safe[i, j, 0], safe[i, j, 1] = 1.0, 1.0
            last[i, j] = k
    return safe, last


@njit(cache=True)
def _headings(raw: np.ndarray, last: np.ndarray, heading0: np.ndarray):  # noqa: ANN202
    """Each step's heading (the last moving step's, heading0 before any), the one before it
    and their difference."""
    m, n = raw.shape
    heading, prev, turn = np.empty((m, n)), np.empty((m, n)), np.empty((m, n))
    for i in range(m):
        before = heading0[i]
        for j in range(n):
            h = heading0[i] if last[i, j] < 0 else raw[i, last[i, j]]
            heading[i, j], prev[i, j] = h, before
            turn[i, j] = h - before
            before = h
    return heading, prev, turn


@njit(cache=True)
def _limit(v: float, cap: float, seg: np.ndarray) -> float:
    """min(cap, b(v)): b's terms summed from b(v_0) in segment order (np.add.accumulate)."""
    if seg.shape[1] == 0:
        return cap
    b = seg[3, 0]
    for k in range(seg.shape[1]):
        x = v if v > seg[0, k] else seg[0, k]  # np.maximum(v, v0), then np.minimum(., v1)
        x = x if x < seg[1, k] else seg[1, k]
        b = b + seg[2, k] * (x - seg[0, k])
    return cap if cap < b else b


@njit(cache=True)
def _bounded(  # noqa: ANN202 - compiled
    d, c, s, dth, step_time, v_max, v_min, region, lat_cap, lat_seg, dth_cap, dth_seg,
    velocity, heading,
):  # fmt: skip
    """path_margins' minima over the steps of each path (the same expressions)."""
    m, n = dth.shape
    for i in range(m):
        vel_min, head_min = np.inf, np.inf
        for j in range(n):
            d0, d1 = d[i, j, 0], d[i, j, 1]
            v_sag = (d0 * c[i, j] + d1 * s[i, j]) / step_time
            v_lat = (-d0 * s[i, j] + d1 * c[i, j]) / step_time
            a, b = v_max - v_sag, v_sag - v_min
            sag = a if a < b else b
            if region:
                g = _limit(v_sag, lat_cap, lat_seg)
                a, b = g - v_lat, g + v_lat
                lat = a if a < b else b
                f = _limit(v_sag, dth_cap, dth_seg)
                a, b = f - dth[i, j], f + dth[i, j]
                head = a if a < b else b
            else:
                a, b = lat_cap - v_lat, v_lat + lat_cap
                lat = a if a < b else b
                head = dth_cap - abs(dth[i, j])
            vel = sag if sag < lat else lat
            vel_min = vel if vel < vel_min else vel_min
            head_min = head if head < head_min else head_min
        velocity[i], heading[i] = vel_min, head_min
