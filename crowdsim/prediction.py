"""Pedestrian prediction for the MPC's barrier: social-force rollouts instead of constant velocity.

The MPC's CBF (robot/mpc) keeps Digit off each person's predicted line ``p + t v`` over its
horizon. With ``v`` the measured velocity (constant velocity, CV) the line ignores that
people turn to avoid each other, the walls and Digit itself.  :class:`SocialForcePredictor`
rolls the people near Digit forward over the MPC's horizon with the social force model
(Helbing & Molnar 1995; :class:`crowdsim.pedestrians.social_force.SocialForce`, its default
parameters, no fluctuation): each person keeps their current speed and heading as their
desired velocity (their goals are unknown to the robot), and is repelled by the others, by
the walls and by Digit walking its reference path.  The MPC still takes one line per person:
the velocity whose line from the current position best fits the rolled-out positions at the
step boundaries (least squares, ``v = sum t_k (p_k - p_0) / sum t_k^2``).

Measured (benchmarks/prediction_error.py, docs/scenarios.md): the error of that line against
what the people then did, beside constant velocity's, over recorded episodes.

Example:
    >>> import numpy as np
    >>> predictor = SocialForcePredictor(step_time=0.4, horizon=8)
    >>> # a person walking at 1 m/s straight at a robot standing 3 m ahead
    >>> peds = np.array([[3.0, 0.05, -1.0, 0.0]])
    >>> standing = np.zeros((8, 2))
    >>> fitted = predictor.fitted(peds, np.zeros(2), standing)
    >>> bool(fitted[0, 2] > -1.0), bool(fitted[0, 3] > 0.0)  # slows down and turns aside
    (True, True)
"""

from __future__ import annotations

import numpy as np

from crowdsim.pedestrians.base import CrowdState, Surroundings
from crowdsim.pedestrians.social_force import SocialForce
from robot.limits import PEDESTRIAN_RADIUS, ROBOT_RADIUS

AHEAD = 1.0e3  # s: a person's desired direction is their heading, this far out as a goal
MOVING = 0.05  # m/s: slower people have no heading; they are predicted standing


class SocialForcePredictor:
    """Social-force rollouts of the people near a robot over an MPC horizon.

    ``step_time`` (s) and ``horizon`` (steps) are the MPC's; ``substep`` (s, divides
    ``step_time``) the integration step; ``params`` override the social force parameters.
    """

    def __init__(
        self,
        step_time: float,
        horizon: int,
        substep: float = 0.1,
        robot_radius: float = ROBOT_RADIUS,
        ped_radius: float = PEDESTRIAN_RADIUS,
        params: dict | None = None,
        robot_repels: bool = True,
    ) -> None:
        self.robot_repels = bool(robot_repels)
        self.step_time = float(step_time)
        self.horizon = int(horizon)
        self.substeps = max(1, int(round(self.step_time / float(substep))))
        self.dt = self.step_time / self.substeps
        self.robot_radius = float(robot_radius)
        self.ped_radius = float(ped_radius)
        self.model = SocialForce({"fluctuation": 0.0, **(params or {})})
        self.model.reset(CrowdState.create(np.zeros((0, 2)), np.zeros((0, 2))),
                         np.random.default_rng(0))  # fmt: skip

    def rollout(
        self,
        peds: np.ndarray,
        robot: np.ndarray,
        robot_path: np.ndarray,
        segments: np.ndarray | None = None,
    ) -> np.ndarray:
        """Positions (n, horizon, 2) of the people ``peds`` (n, 4) ``[x, y, vx, vy]`` at the
        horizon's step boundaries, Digit at ``robot`` (2,) now and at ``robot_path``
        (horizon, 2) at the boundaries (straight between them), walls ``segments`` (k, 2, 2)."""
        peds = np.asarray(peds, float).reshape(-1, 4)
        n = peds.shape[0]
        out = np.zeros((n, self.horizon, 2))
        if n == 0:
            return out
        vel = peds[:, 2:4].copy()
        speed = np.linalg.norm(vel, axis=1)
        moving = speed > MOVING
        goal = np.where(moving[:, None], peds[:, :2] + AHEAD * vel, peds[:, :2])
        crowd = CrowdState.create(peds[:, :2].copy(), goal, radius=self.ped_radius,
                                  speed=np.where(moving, speed, 0.0))  # fmt: skip
        crowd.velocity[:] = np.where(moving[:, None], vel, 0.0)
        walls = np.zeros((0, 2, 2)) if segments is None else np.asarray(segments, float)
        here = np.asarray(robot, float).reshape(2)
        path = np.asarray(robot_path, float).reshape(-1, 2)
        agent = np.zeros((1, 5))
        agent[0, 4] = self.robot_radius
        for k in range(self.horizon):
            start = here if k == 0 else path[min(k - 1, len(path) - 1)]
            end = path[min(k, len(path) - 1)]
            agent[0, 2:4] = (end - start) / self.step_time
            for j in range(self.substeps):
                agent[0, :2] = start + (j / self.substeps) * (end - start)
                seen = agent if self.robot_repels else agent[:0]
                v = self.model.velocities(crowd, Surroundings(walls, seen), self.dt)
                v = np.where(moving[:, None], np.nan_to_num(v), 0.0)
                crowd.velocity[:] = v
                crowd.position[:] = crowd.position + self.dt * v
            out[:, k] = crowd.position
        return out

    def fitted(
        self,
        peds: np.ndarray,
        robot: np.ndarray,
        robot_path: np.ndarray,
        segments: np.ndarray | None = None,
    ) -> np.ndarray:
        """``peds`` (n, 4) with each velocity replaced by the line that fits its rollout."""
        peds = np.asarray(peds, float).reshape(-1, 4)
        positions = self.rollout(peds, robot, robot_path, segments)
        return np.concatenate([peds[:, :2], fit_velocity(peds[:, :2], positions,
                                                          self.step_time)], axis=1)  # fmt: skip


def fit_velocity(start: np.ndarray, positions: np.ndarray, step_time: float) -> np.ndarray:
    """(n, 2) the velocity of the line from ``start`` (n, 2) nearest (least squares) to the
    ``positions`` (n, K, 2) at t = step_time * (1..K)."""
    t = step_time * np.arange(1, positions.shape[1] + 1)
    return np.einsum("k,nkd->nd", t, positions - start[:, None]) / float(t @ t)
