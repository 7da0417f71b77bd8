"""The env passes the RL libraries' own checkers: PettingZoo's test suite and Gymnasium's."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import (
    api_test,
    max_cycles_test,
    parallel_api_test,
    parallel_seed_test,
    render_test,
    seed_test,
)

import crowdsim
from crowdsim import crowdsim_v0
from crowdsim.env_infos import INFO_KEYS
from crowdsim.errors import UserError

FAST = {"backend": "lip_direct"}
LEARNING = {"flatten_observation": True, "normalize_actions": True, "reward_scale": "bounded"}


def test_pettingzoo_parallel_tests_on_the_default_stack() -> None:
    parallel_api_test(crowdsim_v0.parallel_env(max_cycles=10), num_cycles=12)
    parallel_seed_test(lambda: crowdsim_v0.parallel_env(max_cycles=8), num_cycles=10)


def test_pettingzoo_aec_tests() -> None:
    api_test(crowdsim_v0.env(max_cycles=8, **FAST), num_cycles=10)
    seed_test(lambda: crowdsim_v0.env(max_cycles=8, **FAST), num_cycles=10)


def test_max_cycles_and_render_tests() -> None:
    max_cycles_test(crowdsim_v0)
    render_test(lambda render_mode=None: crowdsim_v0.env(max_cycles=3, render_mode=render_mode,
                                                          **FAST))  # fmt: skip


@pytest.mark.parametrize(
    "config",
    [
        {},
        {**LEARNING, "keep_agents": True, "n_robots": 2, "pedestrian_agents": 2},
    ],
)
def test_learning_options_pass_the_parallel_tests(config) -> None:
    kw = {**FAST, "max_steps": 10, **config}
    parallel_api_test(crowdsim.parallel_env(**kw), num_cycles=12)
    parallel_seed_test(lambda: crowdsim.parallel_env(**kw), num_cycles=10)


@pytest.mark.parametrize("config", [{}, LEARNING])
def test_gymnasium_check_env_on_the_single_agent_view(config) -> None:
    check_env(crowdsim.gym_env(max_steps=10, **FAST, **config), skip_render_check=False)


def test_registered_gymnasium_id() -> None:
    import gymnasium

    env = gymnasium.make("crowdsim.gymnasium_env:Crowd-v0", max_steps=3, **FAST)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)


def test_infos_have_the_same_numeric_keys_at_reset_and_every_step() -> None:
    env = crowdsim.parallel_env(n_robots=2, pedestrian_agents=1, max_steps=6, **FAST)
    obs, infos = env.reset(seed=0)
    seen = [infos]
    while env.agents:
        *_, infos = env.step({a: env.action_space(a).sample() for a in env.agents})
        seen.append(infos)
    for infos in seen:
        for info in infos.values():
            assert tuple(info) == INFO_KEYS
            assert all(isinstance(v, (bool, int, float)) for v in info.values())
            assert all(np.isfinite(v) or v == np.inf for v in info.values())


def test_spaces_state_and_unknown_agents() -> None:
    env = crowdsim.parallel_env(scene="crossing", n_pedestrians=8, **FAST)
    env.reset(seed=0)
    for agent in ("bogus", "digit_9"):
        with pytest.raises(UserError, match="unknown agent"):
            env.observation_space(agent)
        with pytest.raises(UserError, match="unknown agent"):
            env.action_space(agent)
    for space in env.observation_space("digit_0").values():
        assert len(space.shape) >= 1 and space.dtype == np.float32
    shapes = set()
    for _ in range(25):  # pedestrians leave the crossing: the state keeps its size
        if not env.agents:
            env.reset()
        env.step({a: env.action_space(a).sample() for a in env.agents})
        assert env.state_space.contains(env.state())
        shapes.add(env.state().shape)
    assert shapes == {env.state_space.shape}


def test_flat_observation_is_the_dict_in_the_documented_layout() -> None:
    from crowdsim.obs_spec import OBSERVATION_SPEC

    flat = crowdsim.parallel_env(flatten_observation=True, **FAST)
    nested = crowdsim.parallel_env(**FAST)
    a, _ = flat.reset(seed=3)
    b, _ = nested.reset(seed=3)
    np.testing.assert_array_equal(a["digit_0"], OBSERVATION_SPEC.flatten(b["digit_0"]))
    back = OBSERVATION_SPEC.unflatten(a["digit_0"])
    for key, value in b["digit_0"].items():
        np.testing.assert_array_equal(back[key], value)


def test_normalized_random_actions_stay_inside_the_envelope_and_rewards_are_bounded() -> None:
    env = crowdsim.parallel_env(max_steps=30, **FAST, **LEARNING)
    env.reset(seed=1)
    env.action_space("digit_0").seed(1)
    while env.agents:
        _, rew, _, _, infos = env.step({"digit_0": env.action_space("digit_0").sample()})
        info = infos["digit_0"]
        assert info["stl_velocity_violation"] < 1e-6 and info["stl_heading_violation"] < 1e-6
        assert -1.0 <= rew["digit_0"] <= 1.0
        terms = sum(info[k] for k in ("reward_progress", "reward_stl", "reward_collision",
                                      "reward_goal"))  # fmt: skip
        assert terms == pytest.approx(rew["digit_0"])


def test_keep_agents_masks_finished_robots_until_the_episode_ends() -> None:
    custom = {"bounds": [0, 0, 10, 6], "robots": [{"start": [1, 2], "goal": [1.5, 2]},
                                                  {"start": [1, 4], "goal": [9, 4]}]}  # fmt: skip
    env = crowdsim.parallel_env(scene="custom", custom=custom, n_robots=2, keep_agents=True,
                                max_steps=8, **FAST)  # fmt: skip
    env.reset(seed=0)
    near = np.column_stack([np.full(8, 0.5), np.zeros(8)]).astype(np.float32)
    masked = []
    while env.agents:
        _, rew, term, trunc, infos = env.step({a: near for a in env.agents})
        masked.append(infos["digit_0"]["active"] == 0)
        assert env.agents in ([], ["digit_0", "digit_1"])
    assert any(masked) and term["digit_0"] and trunc["digit_1"]
