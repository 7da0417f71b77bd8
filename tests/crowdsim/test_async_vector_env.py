"""crowdsim.async_vec_env: each env's episode, bit for bit, is the env stepped by hand with the
same actions, whatever the order in which envs finish; EnvPool's send / recv contract."""

from __future__ import annotations

import doctest

import numpy as np
import pytest

import crowdsim
from crowdsim import async_vector_env
from crowdsim.env_infos import INFO_KEYS
from crowdsim.errors import UserError

CONFIG = {"backend": "lip_direct", "n_pedestrians": 6, "max_steps": 5, "reward_scale": "bounded",
          "flatten_observation": True, "normalize_actions": True}  # fmt: skip
STEPS = 12  # steps per env: two episode ends each (max_steps 5)


def _action(rngs: list[np.random.Generator], i: int) -> np.ndarray:
    return rngs[i].uniform(-1, 1, (8, 2)).astype(np.float32)


def _record(obs, rew, term, trunc, info) -> list[bytes]:  # noqa: ANN001
    out = [np.asarray(obs).tobytes(), np.float32(rew).tobytes(), bytes([bool(term), bool(trunc)])]
    out.append(repr([(k, info[k]) for k in INFO_KEYS]).encode())
    if "terminal_observation" in info:
        out.append(np.asarray(info["terminal_observation"]).tobytes())
    return out


def _by_hand(n_envs: int, seed: int) -> list[list[bytes]]:
    """Each env stepped alone, reset in the step its episode ends (SB3's convention)."""
    out = []
    for i in range(n_envs):
        env = crowdsim.parallel_env(**CONFIG)
        rngs = [np.random.default_rng(100 + j) for j in range(n_envs)]
        rec = [env.reset(seed=seed + i)[0]["digit_0"].tobytes()]
        for _ in range(STEPS):
            o, r, te, tr, inf = env.step({"digit_0": _action(rngs, i)})
            info = dict(inf["digit_0"])
            info["TimeLimit.truncated"] = bool(tr["digit_0"] and not te["digit_0"])
            if not env.agents:
                info["terminal_observation"] = o["digit_0"]
                o, _ = env.reset()
            rec += _record(o["digit_0"], r["digit_0"], te["digit_0"], tr["digit_0"], info)
        out.append(rec)
        env.close()
    return out


def _pooled(n_envs: int, n_procs: int, batch_size: int, seed: int) -> list[list[bytes]]:
    rngs = [np.random.default_rng(100 + j) for j in range(n_envs)]
    recs: list[list[bytes]] = [[] for _ in range(n_envs)]
    steps = np.zeros(n_envs, int)
    with crowdsim.async_vec_env(n_envs, n_procs, batch_size, seed=seed, **CONFIG) as pool:
        pool.async_reset()
        first = np.ones(n_envs, bool)
        while True:
            obs, rew, term, trunc, infos, ids = pool.recv()
            for j, i in enumerate(ids.tolist()):
                if first[i]:
                    recs[i].append(obs[j].tobytes())
                    first[i] = False
                else:
                    recs[i] += _record(obs[j], rew[j], term[j], trunc[j], infos[j])
            go = [i for i in ids.tolist() if steps[i] < STEPS]
            steps[go] += 1
            pool.send(np.stack([_action(rngs, i) for i in go]) if go else [], go)
            if (steps == STEPS).all() and not pool._busy.any():  # every answer returned
                break
    return recs


@pytest.mark.parametrize(("n_procs", "batch_size"), [(1, 1), (2, 1), (2, 3)])
def test_each_env_is_the_env_stepped_by_hand(n_procs: int, batch_size: int) -> None:
    assert _pooled(3, n_procs, batch_size, seed=4) == _by_hand(3, seed=4)


def test_reset_returns_every_env_in_order_and_a_batch_is_that_many_envs() -> None:
    with crowdsim.async_vec_env(3, 2, 2, seed=0, **CONFIG) as pool:
        obs, infos = pool.reset()
        assert obs.shape == (3, *pool.single_observation_space.shape) and len(infos) == 3
        env = crowdsim.parallel_env(**CONFIG)
        assert obs[2].tobytes() == env.reset(seed=2)[0]["digit_0"].tobytes()
        pool.send(np.zeros((3, 8, 2), np.float32), [0, 1, 2])
        got = pool.recv()
        assert got[0].shape[0] == 2 and len(got[4]) == 2 and got[5].shape == (2,)


def test_misuse_gets_one_clear_error() -> None:
    with pytest.raises(UserError, match="batch_size"):
        crowdsim.async_vec_env(2, 1, 3, **CONFIG)
    with crowdsim.async_vec_env(2, 1, 1, seed=0, **CONFIG) as pool:
        with pytest.raises(UserError, match="send"):
            pool.recv()  # nothing in flight
        pool.async_reset()
        _, _, _, _, _, ids = pool.recv()
        with pytest.raises(UserError, match="still stepping"):
            pool.send(np.zeros((1, 8, 2), np.float32), [1 - int(ids[0])])
        with pytest.raises(UserError, match="distinct"):
            pool.send(np.zeros((2, 8, 2), np.float32), [int(ids[0])] * 2)


def test_docstring_example() -> None:
    assert doctest.testmod(async_vector_env, raise_on_error=True).attempted > 0
