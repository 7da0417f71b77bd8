"""crowdsim as a PettingZoo environment package, laid out as PettingZoo's own are.

``parallel_env(**config)`` is the native :class:`~crowdsim.env.CrowdEnv` (a ParallelEnv);
``raw_env(**config)`` its AEC view (agents act in turn, the step runs when the last live agent
has acted) and ``env(**config)`` that view behind PettingZoo's order-enforcing wrapper.
Every keyword is an :class:`~crowdsim.env_config.EnvConfig` field (``render_mode`` and
``max_cycles`` included).

Example:
    >>> from crowdsim import crowdsim_v0
    >>> aec = crowdsim_v0.env(max_cycles=3)
    >>> aec.reset(seed=0)
    >>> steps = 0
    >>> for agent in aec.agent_iter():
    ...     obs, reward, terminated, truncated, info = aec.last()
    ...     aec.step(None if terminated or truncated else aec.action_space(agent).sample())
    ...     steps += 1
    >>> steps  # three cycles, then the agent's final (truncated) turn
    4
"""

from __future__ import annotations

from typing import Any

from pettingzoo import AECEnv
from pettingzoo.utils.conversions import parallel_to_aec_wrapper
from pettingzoo.utils.wrappers import OrderEnforcingWrapper

from crowdsim.env import CrowdEnv
from crowdsim.env import parallel_env as _parallel_env

__all__ = ["env", "parallel_env", "raw_env"]


def parallel_env(**config: Any) -> CrowdEnv:
    """The parallel environment (see :mod:`crowdsim.env`)."""
    return _parallel_env(**config)


def raw_env(**config: Any) -> AECEnv:
    """The AEC view of :func:`parallel_env`, unwrapped."""
    return parallel_to_aec_wrapper(_parallel_env(**config))


def env(**config: Any) -> AECEnv:
    """The AEC view with PettingZoo's order-enforcing wrapper (what ``api_test`` takes)."""
    return OrderEnforcingWrapper(raw_env(**config))
