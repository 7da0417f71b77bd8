"""The env's infos: the same numeric keys for every agent, at reset and at every step.

Numbers and bools only, never NaN (which equals nothing, so seed tests could not compare
them): -1 where a value is not known, e.g. ``ade`` / ``fde`` / ``substituted_id`` outside
dataset scenes. ``reward_<term>`` are the weighted reward terms (they sum to the reward),
``active`` is 0 for an agent kept but finished (``keep_agents``).

Example:
    >>> info = full_info({"progress": 0.3}, active=True)
    >>> tuple(info) == INFO_KEYS, info["progress"], info["ade"], info["active"]
    (True, 0.3, -1.0, 1)
"""

from __future__ import annotations

import math
from typing import Any

from crowdsim.rewards import RobotOutcome

INFO_KEYS: tuple[str, ...] = (
    "step", "time", "active", "ped_ped_contacts", "ped_wall_contacts", "wall_corrections",
    "pedestrians_present", "nan_events", "distance_to_goal", "progress", "speed", "collision",
    "robot_ped_contacts", "robot_wall_contact", "min_clearance", "stl_velocity_violation",
    "stl_heading_violation", "reached_goal", "fell", "action_nonfinite", "action_clipped",
    "reward_progress", "reward_stl", "reward_collision", "reward_goal", "substituted_id",
    "displacement_error", "ade", "fde",
)  # fmt: skip


def outcome_info(out: RobotOutcome) -> dict[str, Any]:
    """A robot's outcome as info entries."""
    return {
        "distance_to_goal": out.distance_to_goal,
        "progress": out.progress,
        "speed": out.speed,
        "collision": out.collided,
        "robot_ped_contacts": out.pedestrian_contacts,
        "robot_wall_contact": out.wall_contact,
        "min_clearance": out.min_clearance,
        "stl_velocity_violation": out.stl_velocity,
        "stl_heading_violation": out.stl_heading,
        "reached_goal": out.reached_goal,
        "fell": out.fell,
    }


_INFO_DEFAULTS: dict[str, Any] = {
    **dict.fromkeys(INFO_KEYS, 0),
    **dict.fromkeys(
        ("distance_to_goal", "progress", "speed", "stl_velocity_violation",
         "stl_heading_violation", "reward_progress", "reward_stl", "reward_collision",
         "reward_goal", "time"), 0.0),
    **dict.fromkeys(("collision", "robot_wall_contact", "reached_goal", "fell",
                     "action_nonfinite", "action_clipped"), False),
    "min_clearance": math.inf,
    "substituted_id": -1,
    "displacement_error": -1.0,
    "ade": -1.0,
    "fde": -1.0,
}  # fmt: skip


def full_info(values: dict[str, Any], active: bool) -> dict[str, Any]:
    """Every key of :data:`INFO_KEYS`, in that order, defaults where ``values`` lacks one."""
    info = {k: values.get(k, _INFO_DEFAULTS[k]) for k in INFO_KEYS}
    info["active"] = int(active)
    return info
