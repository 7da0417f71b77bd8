"""Projection of a path onto Digit's envelope (heading change clamped, then speed, per step).

Used for the envelope-compliant ground truth of the evaluation (humans often walk outside
Digit's envelope), for the "project a no-STL plan afterwards" baseline and for the straight
planner. Step by step, the projected path aims at the original waypoint p_k from the
projected p_(k-1). With a box the direction of that step is clamped to within ``dth_max`` of
the previous heading, then its length along that direction is clamped to [0, s_max] where
s_max keeps both v_sag <= v_max and |v_lat| <= v_lat_max (a backward step would turn the
heading by pi, so steps never go backward). Steps shorter than 1 mm keep the previous
heading, like the STL signals.

With a speed-dependent region (``limits.is_region``) the turn a step may take depends on the
step's own speed, |dth| < f(v) and |v_lat| <= g(v) at v = the step's sagittal speed: the step
is the point nearest to the aim among those Digit may step to (each turn's longest step found
by bisection on its length), so a sharp turn slows down rather than stopping, as Digit has
to. Where no such point is nearer than standing still (the aim behind the robot) it turns on
the spot: a 2 mm step at the largest turn towards the aim.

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
# a region's candidate turns per step: this many between no turn and the largest turn
_TURNS = 160
# m: the step of a turn on the spot (above MIN_STEP, so that the heading turns)
_TURN_STEP = 2.0 * MIN_STEP


def project_paths(
    paths: np.ndarray, heading0: np.ndarray, limits: LocomotionLimits = DEFAULT_LIMITS
) -> np.ndarray:
    """Project paths (..., 8, 2) with initial headings (...) onto phi_vel and phi_dth."""
    paths = np.asarray(paths, dtype=np.float64)
    heading = np.broadcast_to(np.asarray(heading0, dtype=np.float64), paths.shape[:-2]).copy()
    region = _RegionSteps(limits) if limits.is_region else None
    out = np.empty_like(paths)
    prev = np.zeros(paths.shape[:-2] + (2,))
    for k in range(paths.shape[-2]):
        e = paths[..., k, :] - prev
        want = wrap_angle(np.arctan2(e[..., 1], e[..., 0]) - heading)
        if region is None:
            turn, s = _box_step(e, heading, want, limits)
        else:
            turn, s = region.step(e, heading, want)
        direction = heading + turn
        step = s[..., None] * np.stack([np.cos(direction), np.sin(direction)], -1)
        moving = s >= MIN_STEP
        # a sub-millimetre step keeps the heading; drop it so the signal stays exact
        step = np.where(moving[..., None], step, 0.0)
        heading = np.where(moving, wrap_angle(direction), heading)
        prev = prev + step
        out[..., k, :] = prev
    return out


def _box_step(
    e: np.ndarray, heading: np.ndarray, want: np.ndarray, limits: LocomotionLimits
) -> tuple[np.ndarray, np.ndarray]:
    """A box's step towards ``e``: the turn clamped to dth_max, then the length along it."""
    t = limits.step_time
    dth_max = float(limits.dth_max) * (1.0 - _MARGIN)
    turn = np.clip(want, -dth_max, dth_max)
    direction = heading + turn
    u = np.stack([np.cos(direction), np.sin(direction)], -1)
    # largest step along u that keeps v_sag <= v_max and |v_lat| <= v_lat_max
    cos_t, sin_t = np.cos(turn), np.abs(np.sin(turn))
    with np.errstate(divide="ignore"):
        s_sag = np.where(cos_t > 0, limits.v_sag_max * t / cos_t, np.inf)
        s_lat = np.where(sin_t > 0, limits.v_lat_max * t / sin_t, np.inf)
    s_max = np.minimum(s_sag, s_lat) * (1.0 - _MARGIN)
    return turn, np.clip(np.sum(e * u, axis=-1), 0.0, s_max)


class _RegionSteps:
    """The steps a region allows: at turn th, every length s in [0, S(th)] with
    |th| < f(v) and s |sin th| / T <= g(v), v = s cos th / T <= v_max (f, g at the step's
    sagittal speed v, both shrunk by the margin)."""

    def __init__(self, limits: LocomotionLimits) -> None:
        self.limits = limits
        largest = float(limits.dth_limit(0.0)) * (1.0 - _MARGIN) ** 2
        self.turns = np.linspace(0.0, largest, _TURNS + 1)[:-1]  # f(0) itself is not strict
        self.longest = self.longest_steps(self.turns)

    def inside(self, s: np.ndarray, turn: np.ndarray) -> np.ndarray:
        lim, t, keep = self.limits, self.limits.step_time, 1.0 - _MARGIN
        v = s * np.cos(turn) / t
        lat = s * np.abs(np.sin(turn)) / t
        return (
            (v <= lim.v_sag_max * keep)
            & (np.abs(turn) < lim.dth_limit(v) * keep)
            & (lat <= lim.v_lat_limit(v) * keep)
        )

    def longest_steps(self, turn: np.ndarray) -> np.ndarray:
        """S(turn): the longest allowed step at each turn, by bisection on its length (64
        halvings from [0, v_max T / cos]; the lower end is always inside where the turn is
        allowed at rest, else 0)."""
        reach = self.limits.v_sag_max * self.limits.step_time / np.maximum(np.cos(turn), 1e-9)
        lo, hi = np.zeros_like(reach), reach.copy()
        for _ in range(64):
            mid = 0.5 * (lo + hi)
            good = self.inside(mid, turn)
            lo, hi = np.where(good, mid, lo), np.where(good, hi, mid)
        return np.where(self.inside(reach, turn), reach, lo)

    def step(
        self, e: np.ndarray, heading: np.ndarray, want: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(turn, length) of the allowed step nearest to ``e``: the wanted turn if its step
        reaches ``e``, else the nearest of it and the candidate turns towards it, each with
        its length clamped to [0, S(turn)]."""
        sign = np.where(want < 0, -1.0, 1.0)
        turn = np.minimum(np.abs(want), self.turns[-1])
        along = np.hypot(e[..., 0], e[..., 1]) * np.cos(np.abs(want) - turn)
        longest = self.longest_steps(turn)
        s = np.clip(along, 0.0, longest)
        short = (along > longest) | (np.abs(want) > self.turns[-1])
        if np.any(short):
            i = np.nonzero(short)
            turn[i], s[i] = self._nearest(e[i], heading[i], sign[i], turn[i], s[i], along[i])
        # nothing nearer than standing still: turn on the spot towards the aim
        spin = (s < MIN_STEP) & (np.hypot(e[..., 0], e[..., 1]) >= MIN_STEP) & (want != 0)
        if np.any(spin):
            turn = np.where(spin, np.minimum(np.abs(want), self._spot_turn()), turn)
            s = np.where(spin, _TURN_STEP, s)
        return sign * turn, s

    def _nearest(
        self,
        e: np.ndarray,
        heading: np.ndarray,
        sign: np.ndarray,
        turn: np.ndarray,
        s: np.ndarray,
        along: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """The nearest to ``e`` (n, 2) of the step (turn, s) and the candidate turns'."""
        direction = heading[:, None] + sign[:, None] * self.turns
        along_c = e[:, None, 0] * np.cos(direction) + e[:, None, 1] * np.sin(direction)
        s_c = np.clip(along_c, 0.0, self.longest)
        turns = np.concatenate([turn[:, None], np.broadcast_to(self.turns, s_c.shape)], -1)
        steps = np.concatenate([s[:, None], s_c], -1)
        alongs = np.concatenate([along[:, None], along_c], -1)
        # |e - s u|^2 = |e|^2 - 2 s (e . u) + s^2; |e|^2 is the same for every candidate
        best = np.argmin(steps * steps - 2.0 * steps * alongs, axis=-1)[:, None]
        return (
            np.take_along_axis(turns, best, -1)[:, 0],
            np.take_along_axis(steps, best, -1)[:, 0],
        )

    def _spot_turn(self) -> float:
        """The largest candidate turn allowed with a step of _TURN_STEP."""
        ok = self.inside(np.full_like(self.turns, _TURN_STEP), self.turns)
        return float(self.turns[ok][-1])
