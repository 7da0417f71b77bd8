"""Projection of a path onto Digit's envelope (heading change clamped, then speed, per step).

Used for the envelope-compliant ground truth of the evaluation (humans often walk outside
Digit's envelope) and for the "project a no-STL plan afterwards" baseline. Step by step, the
projected path aims at the original waypoint p_k from the projected p_(k-1): the direction of
that step is clamped to within ``dth_max`` of the previous heading, then its length along that
direction is clamped to [0, s_max] where s_max keeps both v_sag <= v_max and |v_lat| <=
v_lat_max (a backward step would turn the heading by pi, so steps never go backward). Steps
shorter than 1 mm keep the previous heading, like the STL signals. With a speed-dependent
region (``limits.is_region``) the turn is clamped to the largest bound at rest, and the length
then also to the speed at which the region still allows that turn and that lateral speed
(found by bisection): a sharp turn at speed slows down, as Digit has to.

Example:
    >>> import numpy as np
    >>> fast = np.array([[[0.8 * k, 0.0] for k in range(1, 9)]])  # 2 m/s
    >>> step = DEFAULT_LIMITS.v_sag_max * DEFAULT_LIMITS.step_time  # the longest step
    >>> bool(np.allclose(project_paths(fast, np.zeros(1))[0, :2, 0], [step, 2 * step]))
    True
"""

from __future__ import annotations

import numpy as np

from planners.stl import MIN_STEP
from robot.limits import DEFAULT_LIMITS, LocomotionLimits
from robot.lip import wrap_angle

# keep projected signals strictly inside the bounds despite float rounding
_MARGIN = 1e-6


def project_paths(
    paths: np.ndarray, heading0: np.ndarray, limits: LocomotionLimits = DEFAULT_LIMITS
) -> np.ndarray:
    """Project paths (..., 8, 2) with initial headings (...) onto phi_vel and phi_dth."""
    paths = np.asarray(paths, dtype=np.float64)
    heading = np.broadcast_to(np.asarray(heading0, dtype=np.float64), paths.shape[:-2]).copy()
    t = limits.step_time
    dth_max = float(limits.dth_limit(0.0) if limits.is_region else limits.dth_max)
    dth_max *= 1.0 - _MARGIN
    out = np.empty_like(paths)
    prev = np.zeros(paths.shape[:-2] + (2,))
    for k in range(paths.shape[-2]):
        e = paths[..., k, :] - prev
        want = np.arctan2(e[..., 1], e[..., 0])
        turn = wrap_angle(want - heading)
        turn = np.clip(turn, -dth_max, dth_max)
        direction = heading + turn
        u = np.stack([np.cos(direction), np.sin(direction)], -1)
        # largest step along u that keeps v_sag <= v_max and |v_lat| <= v_lat_max
        cos_t, sin_t = np.cos(turn), np.abs(np.sin(turn))
        with np.errstate(divide="ignore"):
            s_sag = np.where(cos_t > 0, limits.v_sag_max * t / cos_t, np.inf)
            s_lat = np.where(sin_t > 0, limits.v_lat_max * t / sin_t, np.inf)
        s_max = np.minimum(s_sag, s_lat)
        if limits.is_region:
            s_max = _region_step(s_max, turn, limits)
        s_max = s_max * (1.0 - _MARGIN)
        s = np.clip(np.sum(e * u, axis=-1), 0.0, s_max)
        step = s[..., None] * u
        moving = s >= MIN_STEP
        # a sub-millimetre step keeps the heading; drop it so the signal stays exact
        step = np.where(moving[..., None], step, 0.0)
        heading = np.where(moving, wrap_angle(direction), heading)
        prev = prev + step
        out[..., k, :] = prev
    return out


def _region_step(s_box: np.ndarray, turn: np.ndarray, limits: LocomotionLimits) -> np.ndarray:
    """The longest step (<= s_box) at ``turn`` whose mean sagittal speed still allows |turn|
    (strictly) and whose lateral speed is inside the region: bisection on the step length
    (64 halvings; the lower end is always inside, a zero step is)."""
    t = limits.step_time
    cos_t, sin_t = np.cos(turn), np.abs(np.sin(turn))
    reach = np.where(np.isfinite(s_box), s_box, limits.v_sag_max * t)

    def inside(s: np.ndarray) -> np.ndarray:
        v = s * cos_t / t
        return (np.abs(turn) < limits.dth_limit(v)) & (s * sin_t / t <= limits.v_lat_limit(v))

    ok = inside(reach)
    lo, hi = np.zeros_like(reach), reach.copy()
    for _ in range(64):
        mid = 0.5 * (lo + hi)
        good = inside(mid)
        lo, hi = np.where(good, mid, lo), np.where(good, hi, mid)
    return np.where(ok, reach, lo)
