"""The observation spec is the one spelling of the observation: the env, the dataset windows
and the planners agree with it."""

from __future__ import annotations

from dataclasses import fields

import numpy as np

from crowdsim.data.windows import Windows
from crowdsim.env import CrowdEnv
from crowdsim.env_config import EnvConfig
from crowdsim.obs_spec import OBSERVATION_SPEC, PLANNER_KEYS
from crowdsim.pedestrians import CrowdState
from crowdsim.scene_builders import crowd_scene, robot_slots
from planners.cvae import OBSERVATION_KEYS


def _scene():  # noqa: ANN202 - Scene
    crowd = CrowdState.create([[3.0, 1.0], [3.0, -1.0]], [[-3.0, 1.0], [-3.0, -1.0]])
    return crowd_scene(crowd, robot_slots([[0.0, 0.0]], [[5.0, 0.0]]))


def test_the_planner_keys_are_the_windows_and_the_cvae_inputs() -> None:
    windows = Windows(**{f.name: np.zeros((1, 8, 2)) for f in fields(Windows)})
    assert PLANNER_KEYS == OBSERVATION_KEYS == tuple(windows.observation())


def test_the_env_observes_exactly_the_spec_and_flattens_by_it() -> None:
    env = CrowdEnv(EnvConfig(backend="lip_direct"), scene=_scene())
    obs, _ = env.reset(seed=0)
    space = OBSERVATION_SPEC.dict_space()
    assert tuple(obs["digit_0"]) == OBSERVATION_SPEC.names
    assert space.contains(obs["digit_0"])
    flat_env = CrowdEnv(EnvConfig(backend="lip_direct", flatten_observation=True), scene=_scene())
    flat, _ = flat_env.reset(seed=0)
    assert OBSERVATION_SPEC.flat_space().contains(flat["digit_0"])
    np.testing.assert_array_equal(flat["digit_0"], OBSERVATION_SPEC.flatten(obs["digit_0"]))
    back = OBSERVATION_SPEC.unflatten(flat["digit_0"])
    for name in OBSERVATION_SPEC.names:
        np.testing.assert_array_equal(back[name], obs["digit_0"][name])
