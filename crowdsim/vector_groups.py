"""The envs one process of a vector env steps, and the shared memory between the processes.

Used by :mod:`crowdsim.vector_env` (lock step, SB3's ``VecEnv``) and
:mod:`crowdsim.async_vector_env` (EnvPool's send / recv): one :class:`EnvGroup` per process
writes its envs' observations, rewards and dones into the :class:`SharedBuffers` slots of its
envs' agents (env i's agents are slots ``i * n_agents ...``).
"""

from __future__ import annotations

import pickle
import time
from collections.abc import Sequence
from typing import Any

import gymnasium
import numpy as np
from gymnasium.vector.utils import create_shared_memory, read_from_shared_memory

from crowdsim.env import CrowdEnv, parallel_env
from crowdsim.errors import UserError


class SharedBuffers:
    """The shared arrays of every slot: actions in; observations, rewards, dones out."""

    def __init__(self, obs_space: gymnasium.Space, act_space: gymnasium.spaces.Box,
                 slots: int, procs: int, ctx: Any) -> None:  # fmt: skip
        self.spaces, self.slots = (obs_space, act_space), slots
        self.shared = (
            create_shared_memory(obs_space, n=slots, ctx=ctx),
            create_shared_memory(act_space, n=slots, ctx=ctx),
            ctx.RawArray("f", slots),  # rewards, float32 as SB3's and SuperSuit's buffers
            ctx.RawArray("b", 2 * slots),  # terminated, truncated
            ctx.RawArray("d", procs),  # each process's CPU clock at the end of its last step
        )
        self.attach()

    def attach(self) -> None:
        """Numpy views of the shared arrays (again in each process)."""
        obs_shm, act_shm, rew_shm, done_shm, clock_shm = self.shared
        obs_space, act_space = self.spaces
        self.obs = read_from_shared_memory(obs_space, obs_shm, n=self.slots)
        self.actions = read_from_shared_memory(act_space, act_shm, n=self.slots)
        self.rewards = np.frombuffer(rew_shm, np.float32)
        self.ends = np.frombuffer(done_shm, np.int8).reshape(2, self.slots).view(bool)
        self.clocks = np.frombuffer(clock_shm, np.float64)

    def __getstate__(self) -> dict:
        return {"spaces": self.spaces, "slots": self.slots, "shared": self.shared}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self.attach()


def _write_obs(space: gymnasium.Space, views: Any, slot: int, value: Any) -> None:
    if isinstance(space, gymnasium.spaces.Dict):
        for key, sub in space.spaces.items():
            _write_obs(sub, views[key], slot, value[key])
    else:
        views[slot] = value


class EnvGroup:
    """The envs one process steps, slots ``first ...`` of the buffers."""

    def __init__(self, config: dict, env_ids: range, agents: int, buffers: SharedBuffers,
                 index: int) -> None:  # fmt: skip
        self.envs: list[CrowdEnv] = [parallel_env(**config) for _ in env_ids]
        self.first, self.agents, self.buffers = env_ids.start * agents, agents, buffers
        self.index = index  # of the process, 0 = the parent
        self.space = buffers.spaces[0]

    def _slots(self, e: int) -> range:
        start = self.first + e * self.agents
        return range(start, start + self.agents)

    def _write(self, e: int, obs: dict) -> None:
        env = self.envs[e]
        for slot, agent in zip(self._slots(e), env.possible_agents, strict=True):
            _write_obs(self.space, self.buffers.obs, slot, obs[agent])

    def reset(self, seeds: Sequence[int | None], options: Sequence[dict]) -> list[dict]:
        infos = []
        for e in range(len(self.envs)):
            infos += self.reset_env(e, seeds[e], options[e])
        return infos

    def reset_env(self, e: int, seed: int | None, options: dict | None) -> list[dict]:
        """Env e reset, its observations written; its slots' infos."""
        env = self.envs[e]
        obs, env_infos = env.reset(seed=seed, options=options or None)
        self._write(e, obs)
        return [env_infos.get(a, {}) for a in env.possible_agents]

    def step(self) -> list[dict]:
        infos = []
        for e in range(len(self.envs)):
            infos += self.step_env(e)
        self.buffers.clocks[self.index] = time.process_time()
        return infos

    def step_env(self, e: int) -> list[dict]:
        """Env e stepped with its slots' actions (reset if its episode ended, SB3's
        convention); its slots' infos."""
        buf, env = self.buffers, self.envs[e]
        slots = self._slots(e)
        live = set(env.agents)
        # copied: the env keeps its actions (it pickles by replaying them)
        pairs = zip(slots, env.possible_agents, strict=True)
        actions = {a: buf.actions[s].copy() for s, a in pairs if a in live}
        obs, rew, term, trunc, env_infos = env.step(actions)
        step_infos = []
        for s, a in zip(slots, env.possible_agents, strict=True):
            buf.rewards[s] = rew.get(a, 0.0)
            buf.ends[0, s], buf.ends[1, s] = term.get(a, False), trunc.get(a, False)
            info = env_infos.get(a, {})
            info["TimeLimit.truncated"] = bool(buf.ends[1, s] and not buf.ends[0, s])
            step_infos.append(info)
        if env.agents:
            self._write(e, obs)
        else:  # the episode is over: reset now (SB3's convention), last observation kept
            for info, a in zip(step_infos, env.possible_agents, strict=True):
                info["terminal_observation"] = obs[a]
            obs, _ = env.reset()
            self._write(e, obs)
        return step_infos

    def call(self, e: int, name: str, args: tuple, kwargs: dict | None) -> Any:
        """Attribute ``name`` of env e (``kwargs is None``), or its method called."""
        value = getattr(self.envs[e], name)
        return value if kwargs is None else value(*args, **kwargs)


class WorkerFailure:
    """What a worker sends instead of an answer when it raised: the traceback, for the parent
    to raise."""

    def __init__(self, text: str) -> None:
        self.text = text


def probe_spaces(config: dict, who: str) -> tuple[int, gymnasium.Space, gymnasium.spaces.Box]:
    """(agents per env, one slot's observation space, its action space) of
    ``parallel_env(**config)``, built here so the config's errors come in this process;
    UserError where the agents' spaces differ or several agents may leave mid-episode."""
    probe = parallel_env(**config)
    agents = probe.possible_agents
    obs_space, act_space = probe.observation_space(agents[0]), probe.action_space(agents[0])
    if any(probe.observation_space(a) != obs_space or probe.action_space(a) != act_space
           for a in agents):  # fmt: skip
        raise UserError(f"{who}: every agent needs the same observation and action space "
                        "(robots and pedestrian agents differ)")  # fmt: skip
    if len(agents) > 1 and not probe.config.keep_agents:
        raise UserError(f"{who} with several agents needs keep_agents=True (slots are agents "
                        "and may not disappear before the episode ends)")  # fmt: skip
    probe.close()
    return len(agents), obs_space, act_space


def stop_workers(conns: list[Any], procs: list[Any]) -> None:
    """Ask each worker to close its envs (dropping answers still in flight), then join it,
    terminating one that has not exited after 10 s."""
    for conn in conns:
        try:
            conn.send_bytes(pickle.dumps(("close", None)))
            while conn.recv() is not None:  # answers still in flight, then close's
                pass
        except (EOFError, OSError):
            pass
    for proc in procs:
        proc.join(timeout=10)
        if proc.is_alive():
            proc.terminate()
