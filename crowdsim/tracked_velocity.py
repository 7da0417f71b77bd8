"""People's velocities as the robot's barrier sees them: the displacement over the last step.

The MPC's CBF extrapolates each person's velocity over its horizon (8 steps, 3.2 s). A
person's instantaneous velocity is what its crowd model commanded in the last 50 ms substep,
and a person standing still jostles: ORCA people waiting at their goals among others, in the
ORCA corridor with Digit in MuJoCo, were seen within 1.5 m of Digit at a median 0.12 m/s, p90
0.30 and up to 1.4 m/s (seed 2, its last 18 s), which over 3.2 s reads as a person about to
walk 1 m into Digit. The barrier then needed slack at nearly every step, and Digit stepped back
(its -0.1 m/s bound) and forth 1.0-1.5 m short of its goal until the episode ended
(docs/scenarios.md, issue 14 session 11). A tracker estimates a velocity from a person's
positions over a window; over one walking step (0.4 s) the same people move at a median
0.10 m/s, p90 0.19, at most 0.53. A walking person's displacement velocity lags its
instantaneous one by half a step (0.2 s).

:class:`StepVelocities` keeps each person's position (by id) from the robot's last plan; a
person who moved slower than ``STANDING_SPEED`` over that step is given its displacement over
the step divided by its duration, anyone else (and a person seen for the first time) keeps its
own velocity. The robot stack (:mod:`crowdsim.robot_backends`) applies it within
``GOAL_RADIUS`` of its goal to what its barrier, yield rule and lateral check see; without the
people's ids it changes nothing.

Example:
    >>> import numpy as np
    >>> tracks = StepVelocities(step_time=0.4)
    >>> first = tracks(np.array([[0.0, 0.0, 0.9, 0.0]]), np.array([7]))
    >>> first.tolist()  # a person seen for the first time: its own velocity
    [[0.0, 0.0, 0.9, 0.0]]
    >>> tracks(np.array([[0.04, 0.0, -0.5, 0.3]]), np.array([7])).round(3).tolist()
    [[0.04, 0.0, 0.1, 0.0]]
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

# m/s: below this over the last step a person is taken to stand (a slow walk is 0.6 m/s,
# the flows' slowest preferred speed); a person walking faster keeps its own velocity
STANDING_SPEED = 0.5
# m from the robot's goal within which its barrier takes the tracked velocities: where it must
# come up to people waiting at or near their own goals; farther out it takes the people's own.
# Applied everywhere, the social-force demo (MuJoCo) lost seeds 0, 8 and 12 of its 18 to
# contacts, and with STANDING_SPEED still seed 8 (the robot at fault at 11.4 s): a person
# starting off again reads slower over the last step than it walks (docs/scenarios.md)
GOAL_RADIUS = 3.0


class StepVelocities:
    """Displacement velocities of people over the robot's last step, by id."""

    def __init__(self, step_time: float) -> None:
        self.step_time = float(step_time)
        self._before: dict[int, np.ndarray] = {}

    def reset(self) -> None:
        """Forget every person (a new episode)."""
        self._before = {}

    def __call__(self, peds: np.ndarray, ids: np.ndarray | None) -> np.ndarray:
        """``peds`` (n, 4) [x, y, vx, vy] with the velocity of each person seen at the last
        call replaced by its displacement since then over ``step_time``; ``ids`` (n,) name the
        rows (None: ``peds`` unchanged, nothing remembered)."""
        peds = np.asarray(peds, float).reshape(-1, 4)
        if ids is None or len(ids) != peds.shape[0]:
            return peds
        out = peds.copy()
        seen: dict[int, np.ndarray] = {}
        for j, pid in enumerate(np.asarray(ids, np.int64).tolist()):
            before = self._before.get(pid)
            if before is not None:
                moved = (peds[j, :2] - before) / self.step_time
                if float(np.hypot(moved[0], moved[1])) < STANDING_SPEED:
                    out[j, 2:4] = moved
            seen[pid] = peds[j, :2].copy()
        self._before = seen
        return out

    def seen(
        self,
        peds: np.ndarray,
        ids_provider: Callable[[], np.ndarray] | None,
        here: np.ndarray,
        goal: np.ndarray,
    ) -> np.ndarray:
        """What the robot at ``here`` (2,) with its ``goal`` (2,) takes as the people's state:
        within ``GOAL_RADIUS`` of the goal a call with the ids from ``ids_provider`` (the
        robot stack's; None: no ids), farther away ``peds`` as they are (the positions are
        remembered either way)."""
        tracked = self(peds, ids_provider() if ids_provider is not None else None)
        near = float(np.linalg.norm(np.asarray(goal, float) - np.asarray(here, float)))
        return tracked if near < GOAL_RADIUS else np.asarray(peds, float).reshape(-1, 4)


__all__ = ["StepVelocities"]
