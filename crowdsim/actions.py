"""Action spaces of the env's agents and the normalised-action option.

A robot's action is the planner's 8-waypoint path relative to the robot (world axes), clipped
to +-``ACTION_LIMIT`` m; a pedestrian agent's is a velocity (2,), clipped to
+-``PED_SPEED_LIMIT`` m/s. With ``normalize_actions=True`` both are in [-1, 1]:

- robot: row k = (speed, turn) of step k; speed -1..1 maps to 0..v_sag_max and turn to -b..b
  (times 0.999: the heading spec is strict), b the turn bound of the locomotion limits at
  that speed v (a region's f(v), a box's dth_max) and at most asin(g(v) / v), so that the
  step's sideways part stays inside the lateral bound g (a region's g falls to 0.075 m/s at
  speed); waypoint k is waypoint k-1 plus T * speed along the heading turned by turn: every
  path is inside the envelope per waypoint (a random action costs no STL penalty; the
  bounds do not grow with speed above 0, and a turned step's sagittal speed is lower). No backward
  steps: the specs take a step's heading from its displacement, so one would turn by pi.
- pedestrian: the velocity divided by ``PED_SPEED_LIMIT``.

Example:
    >>> import numpy as np
    >>> full = np.tile([1.0, 0.0], (8, 1))  # top speed, straight on
    >>> path = normalized_path(full, heading=0.0)
    >>> path[-1].round(2).tolist()  # 8 steps of 1.15 m/s (the region's top) x 0.4 s along +x
    [3.68, 0.0]
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium
import numpy as np

from crowdsim.data.windows import FUTURE_LEN
from crowdsim.errors import UserError
from robot.limits import DEFAULT_LIMITS, LocomotionLimits

ACTION_LIMIT = 8.0  # m: waypoints farther than this from the robot are clipped
PED_SPEED_LIMIT = 2.5  # m/s: pedestrian-agent velocity actions are clipped to this
STRICT = 0.999  # |dth| < dth_max is strict in the heading spec
TURN_MIN_STEP = 2e-3  # m: shorter steps keep the heading (the spec holds it below 1 mm)


def robot_action_space(normalized: bool, flat: bool = False) -> gymnasium.spaces.Box:
    """(8, 2), or (16,) = the rows one after the other with ``flat`` (RLlib takes 1-D Boxes)."""
    bound = 1.0 if normalized else ACTION_LIMIT
    shape = (FUTURE_LEN * 2,) if flat else (FUTURE_LEN, 2)
    return gymnasium.spaces.Box(-bound, bound, shape, np.float32)


def pedestrian_action_space(normalized: bool) -> gymnasium.spaces.Box:
    bound = 1.0 if normalized else PED_SPEED_LIMIT
    return gymnasium.spaces.Box(-bound, bound, (2,), np.float32)


def normalized_path(
    action: np.ndarray, heading: float, limits: LocomotionLimits = DEFAULT_LIMITS
) -> np.ndarray:
    """(8, 2) path relative to the robot from a normalised action (8, 2) in [-1, 1]."""
    a = np.clip(np.asarray(action, float).reshape(FUTURE_LEN, 2), -1.0, 1.0)
    length = 0.5 * (a[:, 0] + 1.0) * limits.v_sag_max * limits.step_time
    v = length / limits.step_time
    sideways = np.arcsin(np.clip(limits.v_lat_limit(v) / np.maximum(v, 1e-9), 0.0, 1.0))
    turn = a[:, 1] * STRICT * np.minimum(limits.dth_limit(v), sideways)
    # a step too short to carry a heading (planners.stl.MIN_STEP) does not turn either
    theta = heading + np.cumsum(np.where(length >= TURN_MIN_STEP, turn, 0.0))
    step = length[:, None] * np.column_stack([np.cos(theta), np.sin(theta)])
    return np.cumsum(step, axis=0)


def clean_action(
    agent: str, action: Any, space: gymnasium.spaces.Box, hold_on_nonfinite: bool
) -> tuple[np.ndarray, bool, bool]:
    """(action as float64 in the space's bounds, had non-finite values, was clipped).

    Non-finite entries become 0; ``hold_on_nonfinite`` zeroes the whole action (a robot then
    holds its position rather than walk a half-broken path)."""
    allowed = action_shapes(space)
    try:
        raw = np.asarray(action)
    except (TypeError, ValueError):  # ragged nested lists
        raw = np.asarray(None)
    if raw.dtype.kind not in "iuf":  # bool, complex, strings, objects: not a command
        raise UserError(
            f"action for {agent} must be real numbers of shape {_shapes(allowed)}, got dtype "
            f"{raw.dtype}"
        )
    if raw.shape not in allowed:  # exactly: a (4, 4) or transposed (2, 8) is a caller's bug
        raise UserError(f"action for {agent} must have shape {_shapes(allowed)}, got {raw.shape}")
    a = raw.astype(np.float64).reshape(space.shape)
    nonfinite = not np.isfinite(a).all()
    if nonfinite:
        a = np.zeros(space.shape) if hold_on_nonfinite else np.where(np.isfinite(a), a, 0.0)
    clipped = np.clip(a, space.low, space.high)
    return clipped, bool(nonfinite), bool((clipped != a).any())


def _shapes(allowed: tuple[tuple[int, ...], ...]) -> str:
    return " or ".join(str(s) for s in allowed)


def action_shapes(space: gymnasium.spaces.Box) -> tuple[tuple[int, ...], ...]:
    """The shapes an action of ``space`` may come in: its own and, for a path, flat.

    >>> action_shapes(robot_action_space(normalized=False))
    ((8, 2), (16,))
    """
    flat = (int(np.prod(space.shape)),)
    return (space.shape,) if space.shape == flat else (space.shape, flat)


def max_step_progress(limits: LocomotionLimits = DEFAULT_LIMITS) -> float:
    """The farthest a robot gets towards its goal in one step (m), for bounded rewards."""
    return max(limits.v_sag_max * limits.step_time, math.ulp(1.0))
