"""Distance metrics accumulated frame by frame, in memory bounded by the crowd, not the episode.

The distance metrics of :mod:`crowdsim.metrics` (``min_distance``, ``min_clearance``, Hall's
zones) are taken on ``DENSE`` samples per step, robot and pedestrian positions linearly
interpolated between frames. Resampling the whole episode at once holds (steps * DENSE,
pedestrians) floats several times over (15 GB for 500 people over 9000 s). Here each step
k -> k+1 is sampled when frame k+1 arrives and folded into running minima and zone counts:
memory O(DENSE * pedestrians), and the results are bitwise those of the whole-episode grid,
because every sample is computed with the same arithmetic at the same position
(``s_j = j * (1 / DENSE)`` is what ``np.linspace(0, T - 1, (T - 1) * DENSE + 1)`` gives for
every T) and minima and counts do not depend on the order they are taken in.

A robot's measured path ends at its goal or its fall (:func:`crowdsim.metrics.robot_metrics`),
which is only known later: the last steps stay pending until it is certain that they count.

Example:
    >>> import numpy as np
    >>> acc = ProximityMetrics({"digit_0": (np.array([9.0, 0.0]), 0.5, 0.3)}, [0.25])
    >>> for k in range(3):
    ...     acc.add_frame(np.array([[5.0, 0.0]]), {"digit_0": np.array([k * 1.0, 0.0])})
    >>> acc.robot("digit_0", end=3)["min_distance"]
    3.0
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from robot.limits import DEFAULT_LIMITS

INTIMATE = 0.45  # m, Hall 1966: intimate zone
PERSONAL = 1.2  # m, Hall 1966: personal zone
ZONES = (("intimate", INTIMATE), ("personal", PERSONAL))
DENSE = 10  # samples per 0.4 s step for distance-based metrics
# a fall not reported yet happened at the earliest this many frames back (the low level
# reports a fall within the step it happens in; one more frame of margin)
_FALL_MARGIN = 2


def goal_distance(com: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Distance of (T, 2) positions to the goal (the one expression the metrics use)."""
    return np.linalg.norm(com - goal, axis=1)


@dataclass
class _Run:
    """Summary of consecutive samples: minima and, per zone, inside counts and edges."""

    n: int = 0
    min_dist: float = np.inf
    min_clear: float = np.inf
    inside: tuple[int, ...] = (0, 0)  # samples inside each zone
    rises: tuple[int, ...] = (0, 0)  # outside -> inside transitions within the run
    first: tuple[bool, ...] = (False, False)  # first sample inside
    last: tuple[bool, ...] = (False, False)  # last sample inside

    def then(self, b: _Run) -> _Run:
        """This run followed by ``b``."""
        if self.n == 0:
            return b
        if b.n == 0:
            return self
        zones = range(len(ZONES))
        return _Run(
            self.n + b.n,
            min(self.min_dist, b.min_dist),
            min(self.min_clear, b.min_clear),
            tuple(self.inside[z] + b.inside[z] for z in zones),
            tuple(self.rises[z] + b.rises[z] + int(b.first[z] and not self.last[z]) for z in zones),
            self.first,
            b.last,
        )


def _summarise(c: np.ndarray, p: np.ndarray, ped_radius: np.ndarray, r_robot: float) -> _Run:
    """Samples of robot positions ``c`` (S, 2) and pedestrian positions ``p`` (S, P, 2)."""
    if p.shape[1] == 0:  # nobody: every sample is outside every zone
        return _Run(c.shape[0], np.inf, np.inf, (0, 0), (0, 0), (False, False), (False, False))
    dist = np.linalg.norm(p - c[:, None, :], axis=-1)  # (S, P)
    clear = np.where(np.isnan(dist), np.inf, dist - ped_radius[None, :] - r_robot)
    dist = np.where(np.isnan(dist), np.inf, dist)
    closest = clear.min(axis=1)
    inside = [closest < limit for _, limit in ZONES]
    return _Run(
        c.shape[0],
        float(dist.min()),
        float(clear.min()),
        tuple(int(i.sum()) for i in inside),
        tuple(int(np.sum(i[1:] & ~i[:-1])) for i in inside),
        tuple(bool(i[0]) for i in inside),
        tuple(bool(i[-1]) for i in inside),
    )


class _RobotProximity:
    """One robot's pending steps and folded totals."""

    def __init__(
        self,
        goal: np.ndarray,
        tolerance: float,
        radius: float,
        ped_radius: np.ndarray,
        dt: float,
        dense: int,
    ) -> None:
        self.goal = np.asarray(goal, float)
        self.tolerance = float(tolerance)
        self.radius = float(radius)
        self.ped_radius = ped_radius
        self.dense = dense
        self.step = np.float64(1.0) / dense  # = (T - 1) / ((T - 1) * dense) for every T
        self.frames = 0
        self.valid = 0  # frames with a position
        self.reached: int | None = None  # first frame within the goal tolerance
        self.fall_time: float | None = None
        self.dt = dt
        # (the fold of steps 0 .. n - 1, n) in one attribute: a signal's handler (Ctrl-C,
        # SIGTERM) runs between bytecodes, and the run's metrics are still computed after it
        self._folded: tuple[_Run, int] = (_Run(), 0)
        self.steps: dict[int, _Run] = {}  # pending step k (frames k, k + 1)
        self.ends: dict[int, _Run] = {}  # the grid's last sample if frame f were the last
        self.prev: tuple[np.ndarray, np.ndarray] | None = None

    def add(self, com: np.ndarray, ped: np.ndarray) -> None:
        f = self.frames
        com = np.asarray(com, float)
        if self.reached is None or f <= self.reached:
            if f == 0:  # a one-frame episode is its frame, not interpolated
                self.ends[0] = _summarise(com[None], ped[None], self.ped_radius, self.radius)
            else:
                self._sample_step(f - 1, self.prev, (com, ped))
        if not np.isnan(com[0]):
            self.valid += 1
            near = goal_distance(com[None], self.goal)[0] <= self.tolerance
            if near and self.reached is None:
                self.reached = f
        self.prev = (com, ped)
        self.frames = f + 1
        self._fold()

    def _sample_step(self, k: int, a: tuple, b: tuple) -> None:
        """Samples k * dense .. (k + 1) * dense - 1 and the one at frame k + 1 if it ends."""
        s = np.arange(k * self.dense, (k + 1) * self.dense, dtype=float) * self.step
        w = np.append(s - np.floor(s).astype(int), 1.0)  # floor(s) == k for these samples
        c = a[0] * (1 - w[:, None]) + b[0] * w[:, None]
        p = a[1] * (1 - w[:, None, None]) + b[1] * w[:, None, None]
        self.steps[k] = _summarise(c[:-1], p[:-1], self.ped_radius, self.radius)
        self.ends[k + 1] = _summarise(c[-1:], p[-1:], self.ped_radius, self.radius)

    def end_lower_bound(self) -> int:
        """The fewest frames the measured path can still end up with."""
        n = self.frames
        bound = self.reached + 1 if self.reached is not None else self.valid
        if self.fall_time is not None:
            bound = min(bound, int(np.floor(self.fall_time / self.dt + 1e-9)) + 1)
        else:
            bound = min(bound, n - _FALL_MARGIN)
        return max(bound, 1)

    def _fold(self) -> None:
        bound = self.end_lower_bound()
        while self.n_folded + 2 <= bound and self.n_folded in self.steps:
            k = self.n_folded
            self._folded = (self.folded.then(self.steps[k]), k + 1)  # one store, then drop
            self.steps.pop(k, None)
            self.ends.pop(k, None)

    @property
    def folded(self) -> _Run:
        """The steps folded so far, as one run."""
        return self._folded[0]

    @property
    def n_folded(self) -> int:
        """How many steps :attr:`folded` holds."""
        return self._folded[1]

    def result(self, end: int) -> _Run:
        """The samples of a path of ``end`` frames (every step before the last frame)."""
        if end < self.n_folded + 1 or end > self.frames:
            raise ValueError(
                f"proximity: a path of {end} frames, but {self.n_folded} steps are folded "
                f"and {self.frames} frames were seen"
            )
        run = self.folded
        for k in range(self.n_folded, end - 1):
            run = run.then(self.steps[k])
        return run.then(self.ends[end - 1])


class ProximityMetrics:
    """The distance metrics of every robot, fed one frame at a time (see the module).

    ``robots`` maps a robot id to (goal, goal tolerance, radius); ``ped_radius`` is (P,).
    """

    def __init__(
        self,
        robots: Mapping[str, tuple[Any, float, float]],
        ped_radius: Sequence[float] | np.ndarray,
        dt: float = DEFAULT_LIMITS.step_time,
        dense: int = DENSE,
    ) -> None:
        self.ped_radius = np.asarray(ped_radius, float)
        self.dt = float(dt)
        self.dense = int(dense)
        self.seen = np.zeros(self.ped_radius.shape[0], bool)  # ever present
        self.robots = {
            rid: _RobotProximity(goal, tol, radius, self.ped_radius, self.dt, self.dense)
            for rid, (goal, tol, radius) in robots.items()
        }

    def add_frame(self, ped_positions: np.ndarray, coms: Mapping[str, np.ndarray]) -> None:
        """Frame k: (P, 2) pedestrian positions (NaN absent) and each robot's position."""
        ped = np.array(ped_positions, float)  # a copy: the caller refills its buffer
        self.seen |= ~np.isnan(ped[:, 0])
        for rid, acc in self.robots.items():
            acc.add(np.array(coms[rid], float), ped)

    def note_fall(self, rid: str, fall_time: float | None) -> None:
        """The robot's fall time once known (s; None while it stands)."""
        acc = self.robots[rid]
        if fall_time is not None and acc.fall_time is None:
            acc.fall_time = float(fall_time)
            acc._fold()

    @property
    def pedestrians(self) -> int:
        """People present in at least one frame."""
        return int(self.seen.sum())

    def robot(self, rid: str, end: int) -> dict[str, Any]:
        """min_distance, min_clearance and the zones of a path of ``end`` frames."""
        run = self.robots[rid].result(end)
        sample_dt = self.dt / self.dense
        zones = {}
        for z, (name, limit) in enumerate(ZONES):
            entries = run.rises[z] + int(run.first[z])
            zones[name] = {
                "threshold": limit,
                "entries": int(entries),
                "time": float(np.int64(run.inside[z]) * sample_dt),
            }
        has_peds = self.ped_radius.shape[0] > 0
        return {
            "min_distance": run.min_dist if has_peds and np.isfinite(run.min_dist) else None,
            "min_clearance": run.min_clear if has_peds and np.isfinite(run.min_clear) else None,
            "personal_space_intrusions": zones,
        }
