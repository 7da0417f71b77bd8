"""Several crowd envs stepped by several processes as one Stable-Baselines3 ``VecEnv``.

``crowdsim.vec_env(n_envs, n_procs, **config)``: ``n_envs`` copies of
``crowdsim.parallel_env(**config)`` stepped by ``n_procs`` processes, this one among them:
while the ``n_procs - 1`` worker processes step their share, this process steps its own
instead of waiting, so 2 processes keep 2 cores busy (SB3's ``SubprocVecEnv`` and
SuperSuit's ``concat_vec_envs_v1`` leave their parent idle, a third process). Actions,
observations, rewards and dones travel through shared memory (as Gymnasium's
``AsyncVectorEnv(shared_memory=True)``); per step a worker gets one byte and sends back its
envs' infos (numbers only, :data:`crowdsim.env_infos.INFO_KEYS`), nothing is deep-copied.

Slots are agents, as SuperSuit's ``pettingzoo_env_to_vec_env_v1``: env i's agents are slots
``i * n_agents ...`` (``num_envs`` = n_envs x agents; several agents need
``keep_agents=True``, all with one observation and action space). An env whose agents are
all done is reset in the same step (SB3's convention): its slots' infos carry
``terminal_observation`` and ``TimeLimit.truncated``. ``seed(s)`` (or ``seed=s``) gives env i
the seed ``s + i`` at the next ``reset()``; later resets continue each env's own generator.
The same seeds and actions give the same observations, rewards and dones, bit for bit, for
every ``n_procs`` and as the envs stepped one after the other (tested).

Example:
    >>> import numpy as np
    >>> venv = vec_env(n_envs=2, n_procs=1, seed=0, flatten_observation=True,
    ...                normalize_actions=True, reward_scale="bounded")
    >>> venv.reset().shape
    (2, 789)
    >>> obs, rewards, dones, infos = venv.step(np.zeros((2, 8, 2), np.float32))
    >>> rewards.dtype, dones.tolist(), infos[1]["step"]
    (dtype('float32'), [False, False], 1)
    >>> venv.close()
"""

from __future__ import annotations

import multiprocessing as mp
import pickle
import traceback
from collections.abc import Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices

from crowdsim.errors import CrowdsimError, UserError
from crowdsim.vector_groups import (
    EnvGroup,
    SharedBuffers,
    WorkerFailure,
    probe_spaces,
    stop_workers,
)

_STEP = b"s"  # the only message a worker gets per step


def _worker(conn: Any, config: dict, env_ids: range, agents: int, buffers: SharedBuffers,
            index: int) -> None:  # fmt: skip
    """A worker process: builds its envs, then answers the parent's messages until closed."""
    try:
        group = EnvGroup(config, env_ids, agents, buffers, index)
        conn.send(None)
        while True:
            msg = conn.recv_bytes()
            if msg == _STEP:
                conn.send(group.step())
                continue
            cmd, data = pickle.loads(msg)
            if cmd == "reset":
                conn.send(group.reset(*data))
            elif cmd == "call":
                conn.send(group.call(*data))
            elif cmd == "close":
                for env in group.envs:
                    env.close()
                conn.send(None)
                return
    except (EOFError, KeyboardInterrupt):
        return
    except BaseException:  # noqa: BLE001 - handed to the parent, which raises it
        conn.send(WorkerFailure(traceback.format_exc()))



class CrowdVecEnv(VecEnv):
    """``n_envs`` crowd envs as one SB3 ``VecEnv``, stepped by ``n_procs`` processes (this one
    steps the first share itself)."""

    def __init__(self, n_envs: int = 2, n_procs: int = 2, seed: int | None = None,
                 start_method: str | None = None, **config: Any) -> None:  # fmt: skip
        if n_envs < 1 or not 1 <= n_procs <= n_envs:
            raise UserError(f"vec_env: need 1 <= n_procs <= n_envs, got n_procs={n_procs}, "
                            f"n_envs={n_envs}")  # fmt: skip
        n_agents, obs_space, act_space = probe_spaces(config, "vec_env")
        self.n_agents, self.n_envs = n_agents, n_envs
        ctx = mp.get_context(start_method or "forkserver")
        self._buffers = SharedBuffers(obs_space, act_space, n_envs * n_agents, n_procs, ctx)
        sizes = [n_envs // n_procs + (p < n_envs % n_procs) for p in range(n_procs)]
        bounds = np.concatenate([[0], np.cumsum(sizes)]).tolist()
        self._ranges = [range(bounds[p], bounds[p + 1]) for p in range(n_procs)]
        self._local = EnvGroup(config, self._ranges[0], self.n_agents, self._buffers, 0)
        self._conns, self._procs = [], []
        for p, env_ids in enumerate(self._ranges[1:], 1):
            mine, theirs = ctx.Pipe()
            args = (theirs, config, env_ids, self.n_agents, self._buffers, p)
            proc = ctx.Process(target=_worker, args=args, daemon=True)
            proc.start()
            theirs.close()
            self._conns.append(mine)
            self._procs.append(proc)
        self._closed = False
        self._answers()  # every worker has built its envs
        super().__init__(n_envs * self.n_agents, obs_space, act_space)
        if seed is not None:
            self.seed(seed)

    # --- the step -----------------------------------------------------------------------
    def reset(self) -> Any:
        seeds = [self._seeds[i * self.n_agents] for i in range(self.n_envs)]
        options = [self._options[i * self.n_agents] for i in range(self.n_envs)]
        for conn, ids in zip(self._conns, self._ranges[1:], strict=True):
            conn.send_bytes(pickle.dumps(("reset", ([seeds[i] for i in ids],
                                                    [options[i] for i in ids]))))  # fmt: skip
        ids = self._ranges[0]
        infos = self._local.reset([seeds[i] for i in ids], [options[i] for i in ids])
        self.reset_infos = infos + sum(self._answers(), [])
        self._reset_seeds()
        self._reset_options()
        return self._observations()

    def step_async(self, actions: np.ndarray) -> None:
        np.copyto(self._buffers.actions, np.asarray(actions).reshape(self._buffers.actions.shape),
                  casting="unsafe")  # the action space's dtype, as SuperSuit's buffers  # fmt: skip
        for conn in self._conns:
            conn.send_bytes(_STEP)

    def step_wait(self) -> tuple[Any, np.ndarray, np.ndarray, list[dict]]:
        infos = self._local.step() + sum(self._answers(), [])  # ours while they step theirs
        buf = self._buffers
        return self._observations(), buf.rewards.copy(), buf.ends.any(axis=0), infos

    @property
    def process_clocks(self) -> np.ndarray:
        """Each process's CPU clock (``time.process_time()``, this process first) at the end
        of its share of the last step: what a step cost each (benchmarks/env_throughput.py)."""
        return self._buffers.clocks.copy()

    @property
    def worker_pids(self) -> list[int]:
        return [proc.pid for proc in self._procs]

    def _observations(self) -> Any:
        obs = self._buffers.obs
        return {k: v.copy() for k, v in obs.items()} if isinstance(obs, dict) else obs.copy()

    def _answers(self) -> list[Any]:
        out = []
        for conn in self._conns:
            try:
                got = conn.recv()
            except EOFError:
                raise CrowdsimError("vec_env: a worker process died") from None
            if isinstance(got, WorkerFailure):
                raise CrowdsimError(f"vec_env: a worker failed:\n{got.text}")
            out.append(got)
        return out

    # --- SB3's VecEnv interface ---------------------------------------------------------
    def _envs_of(self, indices: VecEnvIndices) -> list[int]:
        """The envs of the slot indices (each env once, in order)."""
        if indices is None:
            slots: Sequence[int] = range(self.num_envs)
        elif isinstance(indices, int):
            slots = [indices]
        else:
            slots = list(indices)
        return list(dict.fromkeys(s // self.n_agents for s in slots))

    def _call(self, name: str, args: tuple, kwargs: dict | None, indices: VecEnvIndices) -> list:
        out = []
        for i in self._envs_of(indices):
            p = next(p for p, ids in enumerate(self._ranges) if i in ids)
            data = (i - self._ranges[p].start, name, args, kwargs)
            if p == 0:
                out.append(self._local.call(*data))
            else:
                self._conns[p - 1].send_bytes(pickle.dumps(("call", data)))
                got = self._conns[p - 1].recv()
                if isinstance(got, WorkerFailure):
                    raise CrowdsimError(f"vec_env: a worker failed:\n{got.text}")
                out.append(got)
        return out

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return self._call(attr_name, (), None, indices)

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        self._call("__setattr__", (attr_name, value), {}, indices)

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None,
                   **method_kwargs: Any) -> list[Any]:  # fmt: skip
        return self._call(method_name, method_args, method_kwargs, indices)

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        return [False] * len(self._envs_of(indices))  # the envs are never wrapped

    def get_images(self) -> list[np.ndarray | None]:
        return self.env_method("render")

    def close(self) -> None:
        if getattr(self, "_closed", True):
            return
        self._closed = True
        stop_workers(self._conns, self._procs)
        for env in self._local.envs:
            env.close()

    def __del__(self) -> None:
        self.close()


def vec_env(n_envs: int = 2, n_procs: int = 2, seed: int | None = None,
            start_method: str | None = None, **config: Any) -> CrowdVecEnv:  # fmt: skip
    """:class:`CrowdVecEnv` of ``n_envs`` envs ``crowdsim.parallel_env(**config)``."""
    return CrowdVecEnv(n_envs, n_procs, seed, start_method, **config)
