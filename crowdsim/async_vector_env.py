"""Crowd envs stepped asynchronously by worker processes, EnvPool's ``send`` / ``recv``.

A lock-step vector env (:func:`crowdsim.vec_env`, SB3's and Gymnasium's) waits at every step
for its slowest env. A lip env's step costs 1.8-3.6 ms (p10-p90; the MPC's SQP takes 1 to 10
QPs), so with one env a process two processes wait about 15% of each step for the slower one
and can give at most about 1.7x one process (docs/rl.md, "Throughput"). Here no env waits for
another: ``recv()`` returns the first ``batch_size`` envs whose step has finished and
``send(actions, env_ids)`` steps just those again, as EnvPool's asynchronous mode does
(Weng et al. 2022, "EnvPool: A Highly Parallel Reinforcement Learning Environment Execution
Engine", NeurIPS Datasets and Benchmarks). With ``batch_size = n_envs`` it is a lock step.

``n_envs`` copies of ``crowdsim.parallel_env(**config)`` live in ``n_procs`` worker processes
(env i in worker ``i % n_procs``); this process only routes. Slots are agents, as in
:mod:`crowdsim.vector_env` (env i's agents are slots ``i * n_agents ...``; several agents
need ``keep_agents=True``). Observations, actions, rewards and dones travel through shared
memory; a worker gets a few bytes per step and answers with the env's infos (numbers only,
plus ``terminal_observation`` when the episode ended: the env is then reset in the same step,
SB3's convention). Env i's first reset gets ``seed + i``; later resets continue its own
generator. Each env's episode depends only on its seed and on the actions sent to it, never
on the order in which envs finish (tested against the envs stepped by hand).

Example:
    >>> import numpy as np
    >>> pool = async_vec_env(n_envs=2, n_procs=1, batch_size=1, seed=0,
    ...                      flatten_observation=True, normalize_actions=True)
    >>> pool.async_reset()
    >>> obs, rewards, terminated, truncated, infos, env_ids = pool.recv()
    >>> obs.shape, env_ids.tolist()
    ((1, 789), [0])
    >>> pool.send(np.zeros((1, 8, 2), np.float32), env_ids)
    >>> sorted(int(pool.recv()[-1][0]) for _ in range(2))
    [0, 1]
    >>> pool.close()
"""

from __future__ import annotations

import multiprocessing as mp
import pickle
import struct
import traceback
from collections import deque
from multiprocessing.connection import wait
from typing import Any

import gymnasium
import numpy as np

from crowdsim.errors import CrowdsimError, UserError
from crowdsim.vector_groups import (
    EnvGroup,
    SharedBuffers,
    WorkerFailure,
    probe_spaces,
    stop_workers,
)

_INDEX = struct.Struct("<I")  # a step message: the env's index within its worker
Batch = tuple[Any, np.ndarray, np.ndarray, np.ndarray, list[dict], np.ndarray]


def _worker(conn: Any, config: dict, env_ids: list[int], agents: int, buffers: SharedBuffers,
            index: int) -> None:  # fmt: skip
    """A worker: steps or resets one of its envs per message, answers (env id, infos)."""
    try:
        groups = [EnvGroup(config, range(i, i + 1), agents, buffers, index) for i in env_ids]
        conn.send(None)
        while True:
            msg = conn.recv_bytes()
            if len(msg) == _INDEX.size:
                (e,) = _INDEX.unpack(msg)
                conn.send((env_ids[e], groups[e].step_env(0)))
                continue
            cmd, data = pickle.loads(msg)
            if cmd == "reset":
                e, seed, options = data
                conn.send((env_ids[e], groups[e].reset_env(0, seed, options)))
            elif cmd == "close":
                for group in groups:
                    group.envs[0].close()
                conn.send(None)
                return
    except (EOFError, KeyboardInterrupt):
        return
    except BaseException:  # noqa: BLE001 - handed to the parent, which raises it
        conn.send(WorkerFailure(traceback.format_exc()))



class CrowdAsyncVecEnv:
    """``n_envs`` crowd envs in ``n_procs`` worker processes, stepped as their answers come.

    Attributes:
        num_envs: envs (not slots).
        n_agents: slots per env.
        batch_size: envs per :meth:`recv`.
        single_observation_space, single_action_space: one slot's spaces.
    """

    def __init__(self, n_envs: int = 4, n_procs: int = 2, batch_size: int | None = None,
                 seed: int | None = None, start_method: str | None = None,
                 **config: Any) -> None:  # fmt: skip
        batch_size = n_envs if batch_size is None else batch_size
        if n_envs < 1 or not 1 <= n_procs <= n_envs or not 1 <= batch_size <= n_envs:
            raise UserError(f"async_vec_env: need 1 <= n_procs <= n_envs and 1 <= batch_size "
                            f"<= n_envs, got n_envs={n_envs}, n_procs={n_procs}, "
                            f"batch_size={batch_size}")  # fmt: skip
        n_agents, obs_space, act_space = probe_spaces(config, "async_vec_env")
        self.num_envs, self.n_agents, self.batch_size = n_envs, n_agents, batch_size
        self.single_observation_space: gymnasium.Space = obs_space
        self.single_action_space: gymnasium.spaces.Box = act_space
        self._seed = seed
        ctx = mp.get_context(start_method or "forkserver")
        self._buffers = SharedBuffers(obs_space, act_space, n_envs * n_agents, n_procs, ctx)
        # env i lives in worker i % n_procs, as its (i // n_procs)-th env
        self._where = [(i % n_procs, i // n_procs) for i in range(n_envs)]
        self._conns, self._procs = [], []
        for p in range(n_procs):
            mine, theirs = ctx.Pipe()
            env_ids = list(range(p, n_envs, n_procs))
            args = (theirs, config, env_ids, self.n_agents, self._buffers, p)
            proc = ctx.Process(target=_worker, args=args, daemon=True)
            proc.start()
            theirs.close()
            self._conns.append(mine)
            self._procs.append(proc)
        self._closed = False
        for conn in self._conns:  # every worker has built its envs
            self._receive(conn)
        self._busy = np.zeros(n_envs, bool)  # sent, answer not yet returned by recv()
        self._ready: deque[tuple[int, list[dict]]] = deque()  # answered, not yet returned

    # --- EnvPool's interface ------------------------------------------------------------
    def async_reset(self) -> None:
        """Reset every env (env i's first reset: ``seed + i``); the answers come by recv()."""
        if self._busy.any():
            raise UserError("async_vec_env: async_reset() while envs are stepping: recv() "
                            "their answers first")  # fmt: skip
        self._ready.clear()
        for i, (p, e) in enumerate(self._where):
            seed = None if self._seed is None else self._seed + i
            self._conns[p].send_bytes(pickle.dumps(("reset", (e, seed, None))))
        self._seed = None  # later resets continue each env's generator
        self._busy[:] = True

    def send(self, actions: np.ndarray, env_ids: np.ndarray | list[int]) -> None:
        """Step envs ``env_ids`` (each one recv() returned) with ``actions``: their slots'
        actions, shape ``(len(env_ids) * n_agents, *action_shape)``."""
        ids = np.asarray(env_ids, dtype=np.int64).reshape(-1)
        if ids.size == 0:
            return
        if ids.min() < 0 or ids.max() >= self.num_envs or len(set(ids.tolist())) < ids.size:
            raise UserError("async_vec_env.send: env ids must be distinct, in "
                            f"0..{self.num_envs - 1}")
        if self._busy[ids].any():
            raise UserError("async_vec_env.send: env(s) "
                            f"{ids[self._busy[ids]].tolist()} still stepping: recv() them first")
        shape = (ids.size, self.n_agents, *self.single_action_space.shape)
        acts = np.asarray(actions).reshape(shape)
        slots = self._buffers.actions.reshape((self.num_envs, *shape[1:]))
        for i, a in zip(ids.tolist(), acts, strict=True):
            np.copyto(slots[i], a, casting="unsafe")  # the action space's dtype
            p, e = self._where[i]
            self._busy[i] = True
            self._conns[p].send_bytes(_INDEX.pack(e))

    def recv(self) -> Batch:
        """(observations, rewards, terminated, truncated, infos, env_ids) of the first
        ``batch_size`` envs that finished, slot-major (env ``env_ids[j]``'s agents are rows
        ``j * n_agents ...``); blocks until that many have."""
        if self._busy.sum() < self.batch_size and len(self._ready) < self.batch_size:
            raise UserError(f"async_vec_env.recv: fewer than batch_size={self.batch_size} envs "
                            "stepping: send() actions first")  # fmt: skip
        while len(self._ready) < self.batch_size:
            for conn in wait(self._conns):
                while conn.poll():
                    self._ready.append(self._receive(conn))
        batch = [self._ready.popleft() for _ in range(self.batch_size)]
        ids = np.array([i for i, _ in batch], dtype=np.int64)
        self._busy[ids] = False
        slots = (ids[:, None] * self.n_agents + np.arange(self.n_agents)).reshape(-1)
        buf = self._buffers
        obs = buf.obs
        obs = {k: v[slots] for k, v in obs.items()} if isinstance(obs, dict) else obs[slots]
        infos = [info for _, slot_infos in batch for info in slot_infos]
        return obs, buf.rewards[slots], buf.ends[0, slots], buf.ends[1, slots], infos, ids

    def reset(self) -> tuple[Any, list[dict]]:
        """Reset every env and wait for all: (observations of all slots in env order, infos)."""
        self.async_reset()
        got: dict[int, list[dict]] = {}
        while len(got) < self.num_envs:
            for conn in wait(self._conns):
                while conn.poll():
                    i, infos = self._receive(conn)
                    got[i] = infos
        self._busy[:] = False
        obs = self._buffers.obs
        obs = {k: v.copy() for k, v in obs.items()} if isinstance(obs, dict) else obs.copy()
        return obs, [info for i in range(self.num_envs) for info in got[i]]

    def step(self, actions: np.ndarray, env_ids: np.ndarray | list[int]) -> Batch:
        """send() then recv()."""
        self.send(actions, env_ids)
        return self.recv()

    @property
    def worker_pids(self) -> list[int]:
        return [proc.pid for proc in self._procs]

    def _receive(self, conn: Any) -> Any:
        try:
            got = conn.recv()
        except EOFError:
            raise CrowdsimError("async_vec_env: a worker process died") from None
        if isinstance(got, WorkerFailure):
            raise CrowdsimError(f"async_vec_env: a worker failed:\n{got.text}")
        return got

    def close(self) -> None:
        """Stop the workers (answers still in flight are dropped)."""
        if getattr(self, "_closed", True):
            return
        self._closed = True
        stop_workers(self._conns, self._procs)

    def __enter__(self) -> CrowdAsyncVecEnv:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        self.close()


def async_vec_env(n_envs: int = 4, n_procs: int = 2, batch_size: int | None = None,
                  seed: int | None = None, start_method: str | None = None,
                  **config: Any) -> CrowdAsyncVecEnv:  # fmt: skip
    """:class:`CrowdAsyncVecEnv` of ``n_envs`` envs ``crowdsim.parallel_env(**config)``."""
    return CrowdAsyncVecEnv(n_envs, n_procs, batch_size, seed, start_method, **config)
