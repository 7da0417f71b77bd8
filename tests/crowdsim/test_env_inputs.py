"""The env refuses what is not an action, a seed or a call order, in one clear line."""

from __future__ import annotations

import numpy as np
import pytest

from crowdsim.env import parallel_env
from crowdsim.errors import UserError


@pytest.fixture
def env():
    env = parallel_env(scene="crossing", n_robots=1, n_pedestrians=4, seed=0)
    yield env
    env.close()


def test_step_before_reset_and_negative_seed(env):
    with pytest.raises(UserError, match=r"step\(\) before reset\(\)"):
        env.step({})
    for seed in (-1, 1.5, True):
        with pytest.raises(UserError, match="seed must be an integer >= 0"):
            env.reset(seed=seed)
    env.reset(seed=np.int64(3))


@pytest.mark.parametrize(
    ("action", "message"),
    [
        (np.zeros((4, 4)), r"shape \(8, 2\) or \(16,\), got \(4, 4\)"),
        (np.zeros((2, 8)), r"got \(2, 8\)"),
        (np.zeros((1, 8, 2)), r"got \(1, 8, 2\)"),
        (np.zeros((8, 2), complex), "real numbers.*complex128"),
        (np.zeros((8, 2), bool), "real numbers.*bool"),
        ([[0.0], [0.0, 0.0]], "real numbers.*object"),
    ],
)
def test_actions_of_another_shape_or_kind_are_refused(env, action, message):
    env.reset(seed=0)
    with pytest.raises(UserError, match=f"action for digit_0 must .*{message}"):
        env.step({"digit_0": action})


def test_lists_flat_and_integer_paths_are_the_same_action(env):
    path = np.tile([[0.1, 0.0]], (8, 1)).cumsum(axis=0)
    results = []
    for action in (path, path.reshape(16), path.tolist(), path.astype(np.float32)):
        env.reset(seed=0)
        obs, *_ = env.step({"digit_0": action})
        results.append(obs["digit_0"]["velocity"])
    assert all(np.allclose(r, results[0], atol=1e-6) for r in results)
    env.reset(seed=0)
    env.step({"digit_0": np.zeros((8, 2), dtype=np.int64)})
