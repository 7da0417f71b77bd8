"""The Scene an env is built from: robot slots, fresh worlds, the env's view of it."""

from __future__ import annotations

import pickle

import numpy as np

import crowdsim
from crowdsim.env_config import EnvConfig
from crowdsim.env_scene import EnvScene, build_scene, scene_from_config
from crowdsim.scene import RobotSlot, Scene

CUSTOM = {
    "bounds": [0, 0, 10, 4],
    "pedestrians": [{"start": [8.0, 2.0], "goal": [1.0, 2.0]}],
    "robots": [{"start": [1, 1], "goal": [6, 3]}, {"start": [1, 3], "goal": [6, 1]}],
}


def _scene() -> Scene:
    cfg = EnvConfig(scene="custom", custom=CUSTOM, n_robots=2, backend="lip_direct")
    cfg.validate()
    return scene_from_config(cfg, np.random.default_rng(0))


def test_a_custom_scene_has_one_slot_per_robot_facing_its_goal() -> None:
    scene = _scene()
    assert scene.n_robots == 2 and all(isinstance(s, RobotSlot) for s in scene.robots)
    assert scene.robot_start.tolist() == [[1.0, 1.0], [1.0, 3.0]]
    assert scene.robot_goal.tolist() == [[6.0, 3.0], [6.0, 1.0]]
    assert np.allclose(scene.robot_heading, [np.arctan2(2, 5), np.arctan2(-2, 5)])
    assert scene.replay is None and scene.substitutions is None and scene.substitution is None
    assert scene.crowd.n == 1 and scene.ped_agents.tolist() == []  # pedestrian_agents=0


def test_every_world_of_a_scene_is_fresh_and_leaves_the_scene_as_it_was() -> None:
    scene = _scene()
    before = scene.crowd.position.copy()
    first = scene.new_world()
    first.reset(np.random.default_rng(0), robot_positions=scene.robot_start)
    for _ in range(8):
        first.substep(np.array([[1.0, 1.0, 0.0, 0.0], [1.0, 3.0, 0.0, 0.0]]))
    second = scene.new_world()
    assert second is not first and second.clock.tick == 0
    assert np.array_equal(scene.crowd.position, before)  # the world moved its own copy
    assert not np.array_equal(first.crowd.position, before)


def test_the_env_scene_reads_the_scene_which_pickles_without_a_world() -> None:
    cfg = EnvConfig(scene="custom", custom=CUSTOM, n_robots=2, backend="lip_direct")
    cfg.validate()
    env_scene = build_scene(cfg, np.random.default_rng(0))
    assert isinstance(env_scene, EnvScene) and isinstance(env_scene.scene, Scene)
    assert env_scene.bounds == env_scene.scene.bounds and env_scene.max_steps == 100
    assert np.array_equal(env_scene.robot_start, env_scene.scene.robot_start)
    copy = pickle.loads(pickle.dumps(env_scene.scene))  # a Scene travels (Ray, sweeps)
    assert np.array_equal(copy.robot_goal, env_scene.robot_goal)
    assert copy.new_world().crowd.n == env_scene.world.crowd.n


def test_the_env_steps_the_same_from_the_same_config() -> None:
    def rollout() -> list[np.ndarray]:
        env = crowdsim.parallel_env(scene="custom", custom=CUSTOM, n_robots=2,
                                    backend="lip_direct")  # fmt: skip
        obs, _ = env.reset(seed=1)
        out = []
        for _ in range(4):
            obs, *_ = env.step({a: np.zeros((8, 2), np.float32) for a in env.agents})
            out += [obs[a]["neighbours"] for a in sorted(obs)]
        return out

    assert all(np.array_equal(a, b) for a, b in zip(rollout(), rollout(), strict=True))


def _rollout(env, steps: int = 4) -> list[np.ndarray]:
    obs, _ = env.reset(seed=1)
    out = []
    for _ in range(steps):
        obs, *_ = env.step({a: np.full((8, 2), 0.3, np.float32) for a in env.agents})
        out += [obs[a][k] for a in sorted(obs) for k in ("ego_past", "neighbours")]
    return out


def test_an_env_given_the_scene_of_its_config_steps_as_the_config_alone() -> None:
    from crowdsim.env import CrowdEnv

    for kwargs in ({"scene": "crossing", "n_pedestrians": 6},
                   {"scene": "custom", "custom": CUSTOM, "n_robots": 2}):  # fmt: skip
        cfg = EnvConfig.from_kwargs(backend="lip_direct", **kwargs)
        cfg.validate()
        scene = scene_from_config(cfg, np.random.default_rng(cfg.seed or 0))
        a, b = _rollout(CrowdEnv(cfg)), _rollout(CrowdEnv(cfg, scene=scene))
        assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))


def test_a_hand_built_scene_runs_pickles_and_must_match_n_robots() -> None:
    from crowdsim.env import CrowdEnv
    from crowdsim.errors import UserError

    scene = _scene()  # two robot slots, one pedestrian
    cfg = EnvConfig.from_kwargs(backend="lip_direct", n_robots=2)
    env = CrowdEnv(cfg, scene=scene)
    env.reset(seed=2)
    env.step({a: np.full((8, 2), 0.3, np.float32) for a in env.agents})
    clone = pickle.loads(pickle.dumps(env))  # rebuilt from the scene as given, replayed
    assert np.array_equal(clone.robot_states, env.robot_states)
    assert clone.world.crowd.n == 1
    try:
        CrowdEnv(EnvConfig.from_kwargs(backend="lip_direct"), scene=scene)
    except UserError as exc:
        assert str(exc) == "scene has 2 robot slot(s) but n_robots=1"
    else:
        raise AssertionError("a scene of 2 robots ran with n_robots=1")
