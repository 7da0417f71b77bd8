"""crowdsim.vec_env: the same episodes, bit for bit, on any number of processes, as the envs
stepped one after the other and as SuperSuit's route; SB3's conventions at episode ends."""

from __future__ import annotations

import doctest

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import crowdsim  # noqa: E402
from crowdsim.env_infos import INFO_KEYS  # noqa: E402
from crowdsim.errors import UserError  # noqa: E402

CONFIG = {"backend": "lip_direct", "n_pedestrians": 6, "max_steps": 5, "reward_scale": "bounded",
          "flatten_observation": True, "normalize_actions": True}  # fmt: skip
STEPS = 12  # two episode ends per env (max_steps 5: the reset is inside steps 5 and 10)


def _actions(rng: np.random.Generator, n: int) -> np.ndarray:
    return rng.uniform(-1, 1, (n, 8, 2)).astype(np.float32)


def _rollout(venv, seed: int = 1) -> list[bytes]:
    rng = np.random.default_rng(seed)
    out = [venv.reset().tobytes()]
    for _ in range(STEPS):
        obs, rew, done, infos = venv.step(_actions(rng, venv.num_envs))
        out += [obs.tobytes(), rew.tobytes(), done.tobytes()]
        out += [repr([(k, info[k]) for k in INFO_KEYS]).encode() for info in infos]
        out += [info["terminal_observation"].tobytes() for info in infos
                if "terminal_observation" in info]  # fmt: skip
    return out


def _one_by_one(n_envs: int, seed: int, rollout_seed: int = 1) -> list[bytes]:
    """The same envs stepped in turn by hand, reset when their episode ends."""
    envs = [crowdsim.parallel_env(**CONFIG) for _ in range(n_envs)]
    rng = np.random.default_rng(rollout_seed)
    first = [env.reset(seed=seed + i)[0]["digit_0"] for i, env in enumerate(envs)]
    out = [np.stack(first).tobytes()]
    for _ in range(STEPS):
        acts = _actions(rng, n_envs)
        obs, rews, dones, infos, last = [], [], [], [], []
        for env, a in zip(envs, acts, strict=True):
            o, r, te, tr, inf = env.step({"digit_0": a})
            rews.append(r["digit_0"])
            dones.append(te["digit_0"] or tr["digit_0"])
            infos.append(inf["digit_0"])
            if not env.agents:
                last.append(o["digit_0"].tobytes())
                o, _ = env.reset()
            obs.append(o["digit_0"])
        out += [np.stack(obs).tobytes(), np.array(rews, np.float32).tobytes(),
                np.array(dones).tobytes()]  # fmt: skip
        out += [repr([(k, info[k]) for k in INFO_KEYS]).encode() for info in infos] + last
    return out


def test_same_episodes_bitwise_on_one_and_two_processes_and_stepped_by_hand() -> None:
    want = _one_by_one(3, seed=7)
    for n_procs in (1, 2, 3):
        venv = crowdsim.vec_env(3, n_procs, seed=7, **CONFIG)
        try:
            assert _rollout(venv) == want, n_procs
        finally:
            venv.close()


def test_same_observations_and_rewards_as_supersuits_route() -> None:
    """concat_vec_envs_v1 with one env per worker seeds worker i with seed + i, as vec_env
    seeds env i: the same seeds and actions give the same observations, rewards, dones."""
    ss = pytest.importorskip("supersuit")
    vec = ss.pettingzoo_env_to_vec_env_v1(crowdsim.parallel_env(**CONFIG))
    vec = ss.concat_vec_envs_v1(vec, 2, num_cpus=2, base_class="stable_baselines3")
    venv = crowdsim.vec_env(2, 2, seed=3, **CONFIG)
    try:
        first, _ = vec.venv.reset(seed=3)
        assert first.tobytes() == venv.reset().tobytes()
        rng = np.random.default_rng(0)
        for _ in range(STEPS):
            acts = _actions(rng, 2)
            theirs, ours = vec.step(acts), venv.step(acts)
            for a, b in zip(theirs[:3], ours[:3], strict=True):
                assert a.tobytes() == b.tobytes()
    finally:
        vec.close()
        venv.close()


def test_episode_end_follows_sb3s_convention() -> None:
    venv = crowdsim.vec_env(2, 2, seed=0, **CONFIG)
    try:
        venv.reset()
        assert len(venv.reset_infos) == 2 and venv.reset_infos[0]["step"] == 0
        rng = np.random.default_rng(0)
        for step in range(1, 6):
            obs, _, done, infos = venv.step(_actions(rng, 2))
            assert done.tolist() == [step == 5] * 2
            assert [i["TimeLimit.truncated"] for i in infos] == [step == 5] * 2
        for info, o in zip(infos, obs, strict=True):
            assert info["step"] == 5 and info["terminal_observation"].shape == (789,)
            assert info["terminal_observation"].tobytes() != o.tobytes()  # o: the new episode's
        assert venv.get_attr("steps") == [0, 0]
        assert venv.env_method("state", indices=[1])[0].ndim == 1
    finally:
        venv.close()


def test_bad_layouts_fail_with_one_line() -> None:
    with pytest.raises(UserError, match="n_procs"):
        crowdsim.vec_env(2, 3, **CONFIG)
    with pytest.raises(UserError, match="keep_agents"):
        crowdsim.vec_env(2, 1, n_robots=2, **CONFIG)
    with pytest.raises(UserError, match="same observation and action space"):
        crowdsim.vec_env(2, 1, pedestrian_agents=1, keep_agents=True, **CONFIG)


def test_sb3_ppo_learns_on_it() -> None:
    from stable_baselines3 import PPO

    venv = crowdsim.vec_env(2, 2, seed=0, **CONFIG)
    try:
        model = PPO("MlpPolicy", venv, n_steps=8, batch_size=8, n_epochs=1, device="cpu")
        model.learn(total_timesteps=16)
        assert model.num_timesteps == 16
    finally:
        venv.close()


def test_docstring_example() -> None:
    from crowdsim import vector_env

    result = doctest.testmod(vector_env, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0
