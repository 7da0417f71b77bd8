"""Baseline planners with the same ``plan(observation, samples, seed)`` interface.

- :class:`ConstantVelocity`: CVM and CVM-S of Schoeller et al. 2020 ("What the constant
  velocity model can teach us about pedestrian motion prediction", RA-L): the last observed
  displacement repeated; CVM-S rotates it by an angle drawn from N(0, 25 deg) per sample.
  Both ignore the goal (evaluation baselines).
- :class:`StraightToGoal`: walk straight at the goal at a preferred speed, stop there, with
  the path projected onto Digit's envelope (turn-rate and speed limits).

Example:
    >>> from planners.baselines import ConstantVelocity, StraightToGoal
    >>> from planners.cvae import example_inputs
    >>> obs = example_inputs(2)
    >>> ConstantVelocity().plan(obs).shape
    (2, 1, 8, 2)
    >>> [round(float(x), 2) for x in StraightToGoal(speed=0.5).plan(obs)[0, 0, -1]]
    [1.6, 0.0]
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from crowdsim.data import FUTURE_LEN
from crowdsim.errors import UserError
from planners.cvae import example_inputs
from planners.planner import as_batch
from planners.projection import project_paths
from robot.limits import DEFAULT_LIMITS, LocomotionLimits

CVM_S_ANGLE_STD = math.radians(25.0)  # Schoeller et al. 2020, sampling variant


class ConstantVelocity:
    """CVM (``angle_std=0``) or CVM-S: the last displacement, optionally rotated per sample."""

    def __init__(self, angle_std: float = 0.0) -> None:
        self.angle_std = float(angle_std)
        self.name = "cvm_s" if self.angle_std > 0 else "cvm"

    @staticmethod
    def example_observation(batch: int = 1, seed: int = 0) -> dict[str, np.ndarray]:
        return example_inputs(batch, seed)

    def plan(
        self, observation: Mapping[str, np.ndarray], samples: int = 1, seed: int | None = 0
    ) -> np.ndarray:
        obs = as_batch(observation)
        past = obs["ego_past"].astype(np.float64)
        step = past[:, -1] - past[:, -2]  # (B, 2)
        b = step.shape[0]
        if self.angle_std > 0:
            rng = np.random.default_rng(seed)
            angle = rng.normal(0.0, self.angle_std, size=(b, samples))
        else:
            angle = np.zeros((b, samples))
        c, s = np.cos(angle), np.sin(angle)
        rotated = np.stack(
            [
                c * step[:, None, 0] - s * step[:, None, 1],
                s * step[:, None, 0] + c * step[:, None, 1],
            ],
            -1,
        )  # (B, K, 2)
        k = np.arange(1, FUTURE_LEN + 1, dtype=np.float64)
        return (rotated[:, :, None, :] * k[None, None, :, None]).astype(np.float32)


class StraightToGoal:
    """Straight at the goal at ``speed`` m/s (stopping there), projected onto the envelope."""

    name = "straight"

    def __init__(
        self,
        speed: float = 0.8,
        limits: LocomotionLimits = DEFAULT_LIMITS,
        respect_limits: bool = True,
    ) -> None:
        if speed <= 0:
            raise UserError(f"straight planner speed must be > 0 m/s, got {speed}")
        self.speed = float(speed)
        self.limits = limits
        self.respect_limits = respect_limits

    @staticmethod
    def example_observation(batch: int = 1, seed: int = 0) -> dict[str, np.ndarray]:
        return example_inputs(batch, seed)

    def plan(
        self, observation: Mapping[str, np.ndarray], samples: int = 1, seed: int | None = 0
    ) -> np.ndarray:
        obs = as_batch(observation)
        goal = obs["goal"].astype(np.float64)
        dist = np.linalg.norm(goal, axis=-1, keepdims=True)
        direction = np.divide(goal, dist, out=np.zeros_like(goal), where=dist > 0)
        travel = np.minimum(
            self.speed * self.limits.step_time * np.arange(1, FUTURE_LEN + 1)[None], dist
        )  # (B, 8)
        path = direction[:, None, :] * travel[..., None]
        if self.respect_limits:
            path = project_paths(path, obs["heading"].astype(np.float64), self.limits)
        path = path.astype(np.float32)
        return np.repeat(path[:, None], samples, axis=1)
