"""A pickled or deep-copied env continues its episode bitwise (vector envs and Ray rely on it)."""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

import crowdsim


def _actions(env, rng: np.random.Generator) -> dict:
    return {a: rng.uniform(-1, 1, env.action_space(a).shape).astype(np.float32)
            for a in env.agents}  # fmt: skip


def _continue(env, steps: int, seed: int) -> list[bytes]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(steps):
        if not env.agents:
            break
        obs, rew, term, trunc, infos = env.step(_actions(env, rng))
        for a in sorted(obs):
            o = obs[a] if isinstance(obs[a], dict) else {"flat": obs[a]}
            out += [o[k].tobytes() for k in sorted(o)]
            out += [np.float64(rew[a]).tobytes(),
                    repr((term[a], trunc[a], sorted(infos[a].items()))).encode()]  # fmt: skip
        out += [env.robot_states.tobytes(), env.world.crowd.position.tobytes(),
                env.world.crowd.velocity.tobytes(), env.state().tobytes()]  # fmt: skip
    return out


@pytest.mark.parametrize(
    "config",
    [
        {"backend": "lip", "n_pedestrians": 16, "normalize_actions": True},  # MPC + DAQP
        {"backend": "lip", "n_pedestrians": 8, "backend_params": {"mpc": {"qp_solver": "osqp"}}},
        {"backend": "lip_direct", "scene": "corridor", "n_pedestrians": 20, "n_robots": 2,
         "pedestrian_agents": 2, "terminate_on_collision": False},  # dense, with contacts
    ],
)
def test_restored_env_continues_the_episode_bitwise(config) -> None:
    env = crowdsim.parallel_env(max_steps=40, **config)
    env.reset(seed=5)
    _continue(env, 6, seed=1)  # some way into the episode
    clones = [copy.deepcopy(env), pickle.loads(pickle.dumps(env))]
    want = _continue(env, 12, seed=2)
    assert len(want) > 12
    for clone in clones:
        assert _continue(clone, 12, seed=2) == want


def test_unreset_env_pickles_and_later_episodes_do_not_depend_on_earlier_ones() -> None:
    env = crowdsim.parallel_env(backend="lip_direct", n_pedestrians=16, max_steps=15)
    fresh = pickle.loads(pickle.dumps(env))
    env.reset(seed=3)
    _continue(env, 15, seed=0)  # a whole first episode
    env.reset(seed=4)
    fresh.reset(seed=4)  # its first
    assert _continue(env, 10, seed=9) == _continue(fresh, 10, seed=9)


def test_restored_mujoco_env_continues_the_episode_bitwise() -> None:
    """The MuJoCo backend (the Digit model's state, its controller's and the MPC's), short:
    a few steps in, a few after (CI's form of the lip cases above)."""
    env = crowdsim.parallel_env(backend="mujoco", n_pedestrians=4, max_steps=20)
    env.reset(seed=5)
    _continue(env, 2, seed=1)
    clones = [copy.deepcopy(env), pickle.loads(pickle.dumps(env))]
    want = _continue(env, 3, seed=2)
    assert len(want) == 3 * 12  # three steps of the one robot, none ended the episode
    for clone in clones:
        assert _continue(clone, 3, seed=2) == want
