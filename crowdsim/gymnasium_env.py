"""A single-agent Gymnasium view of the crowd environment: one robot, everything else the world.

``crowdsim.gym_env(**config)`` (or ``gymnasium.make("crowdsim.gymnasium_env:Crowd-v0", **config)``:
importing this module registers the id ``Crowd-v0``) wraps
:class:`~crowdsim.env.CrowdEnv` with one robot and no pedestrian agents: the same
observation (Dict, or one Box with ``flatten_observation=True``), action (the 8-waypoint
path, or [-1, 1] with ``normalize_actions=True``), reward and infos as the robot's.

Example:
    >>> env = gym_env(flatten_observation=True, normalize_actions=True, reward_scale="bounded")
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, env.action_space.shape
    ((789,), (8, 2))
    >>> obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    >>> -1.0 <= reward <= 1.0
    True
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np

from crowdsim.env import CrowdEnv, parallel_env
from crowdsim.errors import UserError

ENV_ID = "Crowd-v0"


class CrowdGymEnv(gymnasium.Env):
    """One robot of :class:`~crowdsim.env.CrowdEnv` as a gymnasium.Env."""

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 2.5}

    def __init__(self, **config: Any) -> None:
        for key in ("n_robots", "pedestrian_agents"):
            if config.get(key, 1 if key == "n_robots" else 0) != (1 if key == "n_robots" else 0):
                raise UserError(f"gym_env is single-agent: {key} must be left at its default")
        self.env: CrowdEnv = parallel_env(**config)
        self.agent = self.env.possible_agents[0]
        self.observation_space = self.env.observation_space(self.agent)
        self.action_space = self.env.action_space(self.agent)
        self.render_mode = self.env.render_mode
        self._last: tuple[Any, dict] | None = None

    def reset(
        self, *, seed: int | None = None, options: dict | None = None
    ) -> tuple[Any, dict[str, Any]]:
        super().reset(seed=seed)
        obs, infos = self.env.reset(seed=seed, options=options)
        return obs[self.agent], infos[self.agent]

    def step(self, action: np.ndarray) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        if self.agent not in self.env.agents:
            raise UserError("the episode is over: call reset()")
        obs, rew, term, trunc, infos = self.env.step({self.agent: action})
        a = self.agent
        return obs[a], rew[a], term[a], trunc[a], infos[a]

    def render(self) -> np.ndarray | None:
        return self.env.render()

    def close(self) -> None:
        self.env.close()


def gym_env(**config: Any) -> CrowdGymEnv:
    """The single-agent view (see the module docstring)."""
    return CrowdGymEnv(**config)


if ENV_ID not in gymnasium.registry:
    gymnasium.register(ENV_ID, entry_point="crowdsim.gymnasium_env:CrowdGymEnv")
