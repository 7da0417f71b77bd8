"""The last metre and a half to the goal: a straight reference for the MPC.

The learned planners are trained on pedestrian tracks whose goal lies metres ahead; within
about a metre of it the CVAE's samples wander off (demo seed 13, Digit in MuJoCo: 0.61 m from
the goal at 30 s with the planner's path pointing 75 degrees away from it, 0.63 m at 40 s,
never inside the 0.5 m tolerance).  Within ``APPROACH_RADIUS`` of the goal the robot stack
replaces the planner's path by the straight line to the goal, walked at the path's own pace
but no slower than ``APPROACH_SPEED``, ending at the goal.  The MPC's CBF keeps Digit off the
people (and walls) on that line as on any path; the goal itself is the robot's business, so
this is part of its stack and not of the planner (whose weights stay as trained).

Example:
    >>> import numpy as np
    >>> here, goal = np.zeros(2), np.array([1.0, 0.0])
    >>> wandering = np.column_stack([np.zeros(8), 0.05 * np.arange(1, 9)])  # the planner's
    >>> approach_path(here, wandering, goal, step_time=0.4)[[0, -1]].round(2).tolist()
    [[0.12, 0.0], [0.96, 0.0]]
    >>> far = np.array([5.0, 0.0])  # beyond the radius: the planner's path is kept
    >>> bool(np.array_equal(approach_path(here, wandering, far, 0.4), wandering))
    True
"""

from __future__ import annotations

import numpy as np

APPROACH_RADIUS = 1.5  # m from the CoM to the goal: within it the reference is the straight line
# m/s: the slowest pace of that line (the planners slow down over their last metre, as the
# people they learned from do; at 0.3 m/s the last 1.5 m take 5 s)
APPROACH_SPEED = 0.3


def approach_path(
    here: np.ndarray, path: np.ndarray, goal: np.ndarray, step_time: float
) -> np.ndarray:
    """The reference waypoints (M, 2) from the CoM ``here`` (2,): the planner's ``path``
    (M, 2) unless the ``goal`` (2,) is within ``APPROACH_RADIUS``; then M points on the
    straight line to the goal spaced by the path's own step lengths (at least
    ``APPROACH_SPEED * step_time``), none beyond the goal."""
    here = np.asarray(here, float).reshape(2)
    path = np.asarray(path, float).reshape(-1, 2)
    to_goal = np.asarray(goal, float).reshape(2) - here
    dist = float(np.linalg.norm(to_goal))
    if not np.isfinite(dist) or dist > APPROACH_RADIUS or dist < 1e-9:
        return path
    return _line(here, path, to_goal, dist, step_time)


def goalward_path(
    here: np.ndarray, path: np.ndarray, goal: np.ndarray, step_time: float
) -> np.ndarray:
    """``path`` (M, 2) unless its last waypoint lies behind the CoM ``here`` (2,) as seen
    from the ``goal`` (2,) (the path leads away from it); then the straight line to the goal
    as in :func:`approach_path`, at the path's pace (at least ``APPROACH_SPEED``).

    Why: in a head-on stream the MPC's barrier turns Digit aside (its backward speed is
    bounded by 0.1 m/s) and the learned planner, which extrapolates the robot's own recent
    motion, then leads on the way Digit faces: in the ORCA corridor (MuJoCo) Digit turned
    round at 6-10 s and walked 3 m back with the oncoming people, to stand among them at
    their goals until 20-30 s (seeds 1 and 10; docs/scenarios.md, issue 14 session 11).

        >>> here, goal = np.zeros(2), np.array([5.0, 0.0])
        >>> back = np.column_stack([-0.2 * np.arange(1, 9), np.zeros(8)])
        >>> goalward_path(here, back, goal, 0.4)[[0, -1]].round(2).tolist()
        [[0.2, 0.0], [1.6, 0.0]]
        >>> aside = np.column_stack([np.zeros(8), 0.2 * np.arange(1, 9)])  # not away: kept
        >>> bool(np.array_equal(goalward_path(here, aside, goal, 0.4), aside))
        True
    """
    here = np.asarray(here, float).reshape(2)
    path = np.asarray(path, float).reshape(-1, 2)
    to_goal = np.asarray(goal, float).reshape(2) - here
    dist = float(np.linalg.norm(to_goal))
    if not np.isfinite(dist) or dist < 1e-9 or float(np.dot(path[-1] - here, to_goal)) >= 0.0:
        return path
    return _line(here, path, to_goal, dist, step_time)


def _line(
    here: np.ndarray, path: np.ndarray, to_goal: np.ndarray, dist: float, step_time: float
) -> np.ndarray:
    """M points on the segment from ``here`` towards the goal, spaced by the path's own step
    lengths (at least ``APPROACH_SPEED * step_time``), none beyond the goal."""
    steps = np.linalg.norm(np.diff(np.vstack([here, path]), axis=0), axis=1)
    arc = np.minimum(np.cumsum(np.maximum(steps, APPROACH_SPEED * step_time)), dist)
    return here + arc[:, None] * (to_goal / dist)
