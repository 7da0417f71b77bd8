"""A social planner written outside crowdsim: it follows the planner protocol and nothing else.

The protocol (docs/architecture.md, "Planners from outside the package"): an object with
``plan(observation, samples=1, seed=0) -> (B, K, 8, 2)``. ``observation`` is a dict of
batched arrays, positions in metres relative to each robot at the current step, world-aligned
axes, one frame per 0.4 s:

- ``ego_past`` (B, 8, 2): the robot's last 8 positions (the last is 0),
- ``neighbours`` (B, M, 8, 2) and ``neighbour_mask`` (B, M, 8) bool: the M nearest people's
  last 8 positions and which frames were observed,
- ``goal`` (B, 2): the goal, ``heading`` (B,): the robot's heading (rad).

The answer is K sampled paths of 8 waypoints each (the positions at +0.4 s ... +3.2 s,
relative to the robot); crowdsim's MPC tracks the first sample within Digit's envelope.

This one scores straight paths in 15 directions around the goal direction against the
people's constant-velocity futures and walks the best: progress to the goal minus a penalty
for passing closer than ``clearance`` metres. Run it beside a shipped planner (from the
repository root; the folder holding this file on PYTHONPATH makes it importable):

    PYTHONPATH=examples crowdsim compare scenarios/crossing.yaml --backend lip --seeds 0:3 \\
        --planner clearance_planner:ClearancePlanner --planner straight

or name it in a scenario file: ``planner: {name: "clearance_planner:ClearancePlanner",
params: {speed: 0.5}}`` (``params`` go to the constructor).

Example:
    >>> import numpy as np
    >>> obs = {"ego_past": np.zeros((1, 8, 2)), "neighbours": np.zeros((1, 1, 8, 2)),
    ...        "neighbour_mask": np.zeros((1, 1, 8), bool), "goal": np.array([[4.0, 0.0]]),
    ...        "heading": np.zeros(1)}
    >>> paths = ClearancePlanner(speed=0.5).plan(obs, samples=2)
    >>> paths.shape, paths[0, 0, :2].astype(float).round(2).tolist()
    ((1, 2, 8, 2), [[0.2, 0.0], [0.4, 0.0]])
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

STEP_S = 0.4  # the dataset's (and Digit's) step: one waypoint per step
HORIZON = 8


class ClearancePlanner:
    """Straight paths in ``directions`` headings within +-``spread`` rad of the goal
    direction at ``speed`` m/s; the one with the most progress that keeps ``clearance``
    metres from everyone's constant-velocity prediction (deterministic: ``seed`` unused)."""

    def __init__(
        self,
        speed: float = 0.6,
        clearance: float = 1.0,
        directions: int = 15,
        spread: float = 1.2,
        weight: float = 10.0,
    ) -> None:
        if speed <= 0 or clearance < 0 or directions < 1:
            raise ValueError("ClearancePlanner: speed > 0, clearance >= 0, directions >= 1")
        self.speed = speed
        self.clearance = clearance
        self.offsets = np.linspace(-spread, spread, directions) if directions > 1 else np.zeros(1)
        self.weight = weight

    def plan(
        self, observation: Mapping[str, np.ndarray], samples: int = 1, seed: int | None = 0
    ) -> np.ndarray:
        goal = np.asarray(observation["goal"], np.float64)  # (B, 2)
        people = np.asarray(observation["neighbours"], np.float64)  # (B, M, 8, 2)
        seen = np.asarray(observation["neighbour_mask"], bool)  # (B, M, 8)
        dist = np.linalg.norm(goal, axis=-1)  # (B,)
        # candidate paths (B, D, 8, 2): straight, stopping at the goal's distance
        angles = np.arctan2(goal[:, 1], goal[:, 0])[:, None] + self.offsets[None]  # (B, D)
        unit = np.stack([np.cos(angles), np.sin(angles)], axis=-1)  # (B, D, 2)
        travel = np.minimum(self.speed * STEP_S * np.arange(1, HORIZON + 1)[None], dist[:, None])
        paths = unit[:, :, None, :] * travel[:, None, :, None]  # (B, D, 8, 2)
        # people's constant-velocity futures from their last two frames (B, M, 8, 2)
        velocity = np.where(
            (seen[..., -1] & seen[..., -2])[..., None], people[..., -1, :] - people[..., -2, :], 0.0
        )
        future = people[..., -1:, :] + velocity[..., None, :] * np.arange(1, HORIZON + 1)[:, None]
        present = seen[..., -1]  # (B, M): only people seen now count
        gap = np.linalg.norm(paths[:, :, None] - future[:, None], axis=-1)  # (B, D, M, 8)
        gap = np.where(present[:, None, :, None], gap, np.inf).min(axis=(2, 3))  # (B, D)
        progress = dist[:, None] - np.linalg.norm(goal[:, None] - paths[:, :, -1], axis=-1)
        cost = -progress + self.weight * np.maximum(self.clearance - gap, 0.0)
        best = paths[np.arange(len(goal)), np.argmin(cost, axis=1)]  # (B, 8, 2)
        return np.repeat(best[:, None], samples, axis=1).astype(np.float32)
