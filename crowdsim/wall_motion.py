"""The barrier's wall points, moving along their walls with the robot.

The robot stack hands the MPC's CBF each nearby wall as points (crowdsim.wall_rows: the
closest point and one either side along it), which the barrier extrapolates at their velocity
over its horizon, as it does people. At rest, the point ahead of a robot walking along a wall
closes in at the robot's speed, and the barrier's decay (h_(q+1) >= 0.7 h_q, h = d / 0.7 - 1)
lets it gain only about 0.14 m a step on it: on a path 0.8 m beside a straight wall at
0.75 m/s, Digit walked 0.42 m/s (LIP and MuJoCo alike; corridor_sf spent 40-56% of its
stretch between the two crowds within 0.9 m of a wall at 0.50-0.54 m/s; docs/scenarios.md,
session 13). The closest point of a straight wall moves with a robot walking along it; here
each point does, on the segment it lies on, but no faster than keeps it on that segment over
the horizon (no wall is beyond its end).

Example:
    >>> import numpy as np
    >>> wall = np.array([[[0.0, 1.0], [10.0, 1.0]]])
    >>> pts = np.array([[2.0, 1.0, 0.0, 0.0], [9.5, 1.0, 0.0, 0.0]])
    >>> along_walls(pts, wall, np.array([0.8, 0.3]), horizon=3.2).round(3).tolist()
    [[2.0, 1.0, 0.8, 0.0], [9.5, 1.0, 0.156, 0.0]]
"""

from __future__ import annotations

import numpy as np


def along_walls(
    walls: np.ndarray, segments: np.ndarray, velocity: np.ndarray, horizon: float
) -> np.ndarray:
    """The wall points ``walls`` (k, 4) [x, y, vx, vy], each given the component of the
    robot's ``velocity`` (2,) along the segment of ``segments`` (s, 2, 2) nearest it, at most
    the speed that brings it to that segment's end in ``horizon`` s."""
    walls = np.asarray(walls, float).reshape(-1, 4)
    segs = np.asarray(segments, float).reshape(-1, 2, 2)
    if walls.shape[0] == 0 or segs.shape[0] == 0:
        return walls
    a, ab = segs[:, 0], segs[:, 1] - segs[:, 0]
    length = np.maximum(np.linalg.norm(ab, axis=1), 1e-12)
    e = ab / length[:, None]
    p = walls[:, :2]
    t = np.clip(((p[:, None] - a[None]) * e[None]).sum(-1), 0.0, length[None])  # (k, s)
    gap = np.linalg.norm(p[:, None] - (a[None] + t[..., None] * e[None]), axis=-1)
    seg = np.argmin(gap, axis=1)
    at = t[np.arange(p.shape[0]), seg]
    along = e[seg] @ np.asarray(velocity, float).reshape(2)  # (k,) signed speed along it
    room = np.where(along >= 0.0, length[seg] - at, at)
    speed = np.sign(along) * np.minimum(np.abs(along), room / float(horizon))
    out = walls.copy()
    out[:, 2:4] = speed[:, None] * e[seg]
    return out


__all__ = ["along_walls"]
