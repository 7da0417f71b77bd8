"""People who jostle in place, as the robot's barrier sees them: their velocity over seconds.

The MPC's CBF extrapolates each person's velocity over its horizon (8 steps, 3.2 s).  People
waiting at their goals in a crowd do not stand still: they step aside from the robot and back
into their places, pushed by their neighbours.  In the social-force corridor (corridor_sf,
Digit in MuJoCo and LIP, seeds 0-5, the robot within 3.5 m of its goal) about half of the plans
needed CBF slack, every time for people 1-2.3 m away closing at 0.6-1.4 m/s over the last
0.4 s step, whose displacement over the last 4 s was a median 0.3 m/s, most of it away
(docs/scenarios.md, session 13).  Extrapolated over 3.2 s such a step is a person walking 2-4 m
into Digit; the plan in slack slows to its 0.34 m/s cap or steps back, and Digit stood off
the waiting people until the episode ended.

A tracker tells a person who jostles from one who walks by the window it looks over:
:class:`DwellVelocities` keeps each person's positions (by id) at the robot's last
``DWELL_STEPS`` plans; a person whose net displacement over them is below ``DWELL_DISTANCE``
(0.25 m/s over 4 s: a slow walk is 0.6 m/s) is taken to dwell, and given that displacement
over the window's duration as its velocity.  A person who starts off again moves out of the
test within about a second (1.2 m/s: three steps); the robot stack applies it only within
``DWELL_RADIUS`` of its goal, where it must come up to people waiting at or near their own
(:mod:`crowdsim.robot_backends`).

Example:
    >>> import numpy as np
    >>> dwell = DwellVelocities(step_time=0.4, steps=2)
    >>> for x in (0.0, 0.3, 0.1):  # back and forth, 0.75 m/s over its last step
    ...     peds, dwelling = dwell(np.array([[x, 0.0, -0.5, 0.0]]), np.array([3]))
    >>> peds.round(3).tolist(), dwelling.tolist()  # 0.1 m in 0.8 s
    ([[0.1, 0.0, 0.125, 0.0]], [True])
"""

from __future__ import annotations

from collections import deque

import numpy as np

DWELL_STEPS = 10  # robot steps (0.4 s each) a person's net displacement is taken over: 4 s
DWELL_DISTANCE = 1.0  # m: below this over the window a person dwells
# m from the robot's goal within which its barrier takes dwellers' velocities over the window:
# the people waiting at the corridor's end stand 0.2-3.4 m from Digit's goal, and Digit meets
# them 3.4-3.5 m from it (corridor_sf, x 16 m)
DWELL_RADIUS = 4.0


class DwellVelocities:
    """Velocities of people who jostle in place: their net displacement over the window."""

    def __init__(
        self, step_time: float, steps: int = DWELL_STEPS, distance: float = DWELL_DISTANCE
    ) -> None:
        self.step_time = float(step_time)
        self.steps = int(steps)
        self.distance = float(distance)
        self._seen: dict[int, deque] = {}

    def reset(self) -> None:
        """Forget every person (a new episode)."""
        self._seen = {}

    def __call__(
        self, peds: np.ndarray, ids: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray]:
        """``peds`` (n, 4) [x, y, vx, vy] with each dweller's velocity replaced by its net
        displacement over the last ``steps`` calls divided by their duration, and the (n,)
        mask of dwellers.  ``ids`` (n,) name the rows (None: nothing changed or remembered);
        a person missing from a call is forgotten (its window starts again)."""
        peds = np.asarray(peds, float).reshape(-1, 4)
        dwelling = np.zeros(peds.shape[0], bool)
        if ids is None or len(ids) != peds.shape[0]:
            return peds, dwelling
        out = peds.copy()
        seen: dict[int, deque] = {}
        window = self.steps * self.step_time
        for j, pid in enumerate(np.asarray(ids, np.int64).tolist()):
            track = self._seen.get(pid)
            if track is None:
                track = deque(maxlen=self.steps + 1)
            track.append(peds[j, :2].copy())
            seen[pid] = track
            if len(track) <= self.steps:
                continue  # not seen over a whole window yet
            net = track[-1] - track[0]
            if float(np.hypot(net[0], net[1])) < self.distance:
                out[j, 2:4] = net / window
                dwelling[j] = True
        self._seen = seen
        return out, dwelling

    def near_goal(
        self,
        seen: np.ndarray,
        ids: np.ndarray | None,
        peds: np.ndarray,
        here: np.ndarray,
        goal: np.ndarray,
    ) -> np.ndarray:
        """``peds`` (n, 4), the rows of ``seen`` as the barrier takes them so far, with each
        dweller's velocity replaced by its net one when the robot at ``here`` (2,) is within
        ``DWELL_RADIUS`` of its ``goal`` (2,); everyone's positions are remembered either way."""
        slow, dwelling = self(seen, ids)
        near = float(np.linalg.norm(np.asarray(goal, float) - np.asarray(here, float)))
        if not dwelling.any() or near >= DWELL_RADIUS:
            return peds
        peds = np.array(peds, float)
        peds[dwelling, 2:4] = slow[dwelling, 2:4]
        return peds


__all__ = ["DWELL_RADIUS", "DwellVelocities"]
