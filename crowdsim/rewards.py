"""The robot's per-step reward, one function per term, from its :class:`RobotOutcome`.

Two scales (``EnvConfig.reward_scale``):

- ``"planner"`` (default): the weights of :class:`~crowdsim.env_config.RewardConfig` times the
  raw quantities, progress in metres, the STL violation ReLU(-rho) of the commanded path
  (unbounded: a random 8 m path costs about 10 per step), -collision, +goal.
- ``"bounded"``: every term is first normalised to [-1, 1] (progress by the farthest one step
  can go, v_sag_max * T; the STL violation by 1 - exp(-v), which saturates at 1), and the total
  is the weighted mean, so the reward of every step lies in [-1, 1].

Each term is reported in the step's infos as ``reward_<term>`` (its weighted contribution).

Example:
    >>> from crowdsim.env_config import RewardConfig
    >>> out = RobotOutcome(progress=0.2, distance_to_goal=3.0, speed=0.5, collided=False,
    ...                    reached_goal=False, fell=False, stl_velocity=0.0, stl_heading=0.1)
    >>> total, terms = robot_reward(out, RewardConfig(), "planner", max_progress=0.27)
    >>> round(total, 3), sorted(terms)
    (0.1, ['reward_collision', 'reward_goal', 'reward_progress', 'reward_stl'])
    >>> total, _ = robot_reward(out, RewardConfig(), "bounded", max_progress=0.27)
    >>> -1.0 <= total <= 1.0
    True
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from crowdsim.env_config import RewardConfig

REWARD_SCALES = ("planner", "bounded")
TERMS = ("progress", "stl", "collision", "goal")


@dataclass(frozen=True)
class RobotOutcome:
    """What one env step did to one robot (the env's infos and rewards are built from it)."""

    progress: float  # m of distance to the goal gained this step
    distance_to_goal: float  # m, after the step
    speed: float  # m/s, after the step
    collided: bool  # touched a pedestrian or a wall during the step
    reached_goal: bool
    fell: bool
    stl_velocity: float  # ReLU(-rho) of phi_vel of the commanded path
    stl_heading: float  # ReLU(-rho) of phi_dth of the commanded path
    min_clearance: float = math.inf  # m, closest surface gap to a pedestrian in the step
    pedestrian_contacts: int = 0  # pedestrians touched in the step
    wall_contact: bool = False

    @property
    def done(self) -> bool:
        """Reached or fell (a collision ends the episode only if the config says so)."""
        return self.reached_goal or self.fell


def progress_term(out: RobotOutcome, bounded: bool, max_progress: float) -> float:
    if not bounded:
        return out.progress
    return max(-1.0, min(1.0, out.progress / max_progress))


def stl_term(out: RobotOutcome, bounded: bool) -> float:
    violation = out.stl_velocity + out.stl_heading
    return -(1.0 - math.exp(-violation)) if bounded else -violation


def collision_term(out: RobotOutcome) -> float:
    return -1.0 if out.collided else 0.0


def goal_term(out: RobotOutcome) -> float:
    return 1.0 if out.reached_goal else 0.0


def robot_reward(
    out: RobotOutcome, weights: RewardConfig, scale: str, max_progress: float
) -> tuple[float, dict[str, float]]:
    """(total, {"reward_<term>": weighted term}) for one robot and step."""
    bounded = scale == "bounded"
    raw = {
        "progress": progress_term(out, bounded, max_progress),
        "stl": stl_term(out, bounded),
        "collision": collision_term(out),
        "goal": goal_term(out),
    }
    norm = 1.0
    if bounded:
        norm = sum(abs(getattr(weights, t)) for t in TERMS) or 1.0
    terms = {f"reward_{t}": getattr(weights, t) * raw[t] / norm for t in TERMS}
    total = terms["reward_progress"] + terms["reward_stl"]
    total += terms["reward_collision"] + terms["reward_goal"]
    return float(total), terms


def pedestrian_reward(
    progress: float, collided: bool, reached: bool, weights: RewardConfig, scale: str,
    max_progress: float,
) -> float:
    """A pedestrian agent's reward: the robot's terms without the STL one."""
    out = RobotOutcome(progress, 0.0, 0.0, collided, reached, False, 0.0, 0.0)
    if scale == "bounded":
        w = RewardConfig(weights.progress, weights.collision, 0.0, weights.goal)
        return robot_reward(out, w, scale, max_progress)[0]
    w = weights
    return float(w.progress * progress - w.collision * collided + w.goal * reached)
