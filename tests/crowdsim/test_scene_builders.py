"""Scenes built directly (crowdsim/scene_builders.py) from tiny synthetic crowds and recordings."""

from __future__ import annotations

import numpy as np
import pytest

from crowdsim.data.reader import tracks_from_rows
from crowdsim.env import CrowdEnv
from crowdsim.env_config import EnvConfig
from crowdsim.errors import UserError
from crowdsim.pedestrians import CrowdState, SocialForce
from crowdsim.scene_builders import crowd_scene, replay_scene, robot_slots
from crowdsim.world import Obstacles, WorldConfig

ENV = EnvConfig(backend="lip_direct")


def _walk() -> np.ndarray:
    """(t, id, x, y) rows: pedestrians 1-3 walk east at 1 m/s, 3 m apart; 3 enters at frame 50."""
    return np.array([(10 * k, pid, 0.4 * k, 3.0 * pid) for k in range(20) for pid in (1, 2, 3)
                     if not (pid == 3 and k < 5)], float)  # fmt: skip


def _rollout(env: CrowdEnv, steps: int = 3) -> list[np.ndarray]:
    obs, _ = env.reset(seed=4)
    out = [env.world.crowd.position.copy()]
    for _ in range(steps):
        obs, *_ = env.step({a: np.full((8, 2), 0.3, np.float32) for a in env.agents})
        out += [env.world.crowd.position.copy(), *(obs[a]["ego_past"] for a in sorted(obs))]
    return out


def test_robot_slots_face_their_goals_unless_told() -> None:
    slots = robot_slots([[0, 0], [1, 1]], [[2, 0], [1, -1]])
    assert [s.heading for s in slots] == [0.0, -np.pi / 2]
    assert robot_slots([[0, 0]], [[2, 0]], heading=[1.5])[0].heading == 1.5
    assert slots[1].start.tolist() == [1.0, 1.0] and slots[1].substitution is None


def test_a_crowd_scene_runs_in_the_env_the_same_for_the_same_seed() -> None:
    crowd = CrowdState.create([[6.0, 0.2], [6.0, 1.5]], [[0.0, 0.2], [0.0, 1.5]])
    wall = Obstacles(np.array([[[0.0, -1.0], [6.0, -1.0]]]))
    scene = crowd_scene(crowd, robot_slots([[0.0, 0.0]], [[6.0, 0.0]]), obstacles=wall,
                        world=WorldConfig(leave_at_goal=True))  # fmt: skip
    assert scene.bounds == (-2.0, -3.0, 8.0, 3.5)  # everything and 2 m around it
    assert isinstance(scene.model, SocialForce) and scene.redraw is None
    a, b = _rollout(CrowdEnv(ENV, scene=scene)), _rollout(CrowdEnv(ENV, scene=scene))
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert a[-2][0, 0] < 6.0 - 0.5  # the people walk towards the robot's start
    assert np.array_equal(scene.crowd.position, crowd.position)  # the scene kept its copy


def test_a_crowd_scene_refuses_a_robot_in_a_wall_and_too_many_agents() -> None:
    crowd = CrowdState.create([[3.0, 2.0]], [[0.0, 2.0]])
    box = Obstacles(polygons=(np.array([[1.0, -1.0], [2.0, -1.0], [2.0, 1.0], [1.0, 1.0]]),))
    with pytest.raises(UserError, match=r"^robot start 0 at \[1.5, 0.0\] is inside an obstacle$"):
        crowd_scene(crowd, robot_slots([[1.5, 0.0]], [[4.0, 0.0]]), obstacles=box)
    with pytest.raises(UserError, match="pedestrian_agents=2 but the scene has 1 pedestrians"):
        crowd_scene(crowd, robot_slots([[0.0, 0.0]], [[4.0, 0.0]]), pedestrian_agents=2)
    with pytest.raises(UserError, match="outside the world"):
        crowd_scene(crowd, robot_slots([[0.0, 0.0]], [[9.0, 0.0]]), bounds=(-1, -1, 5, 3))


def test_a_recording_in_memory_replays_with_a_robot_in_a_pedestrians_place() -> None:
    tracks = tracks_from_rows(_walk())
    scene = replay_scene(tracks, substitutes=[1], observed_frames=3)
    sub = scene.robots[0].substitution
    assert sub.ped_id == 1 and sub.start_frame == 20  # after its first 3 frames
    assert np.allclose(scene.robot_start, [[0.8, 3.0]])
    assert np.allclose(scene.robot_goal, [[7.6, 3.0]])
    assert scene.robot_heading.tolist() == [0.0]
    assert sorted(scene.replay.ids.tolist()) == [2, 3]  # the substituted one is out
    assert scene.max_steps == 17  # what is left of the recording (2 x its track is longer)
    env = CrowdEnv(ENV, scene=scene)
    obs, _ = env.reset(seed=0)
    past = obs["digit_0"]["ego_past"]
    assert np.allclose(past[-3:], [[-0.8, 0.0], [-0.4, 0.0], [0.0, 0.0]], atol=1e-6)
    for k in range(1, 4):  # pedestrian 2 walks its recorded track
        env.step({"digit_0": np.zeros((8, 2), np.float32)})
        j = int(np.flatnonzero(env.world.crowd.ids == 2)[0])
        assert env.world.crowd.position[j] == pytest.approx([0.4 * (2 + k), 6.0])


def test_a_robot_substituting_nobody_walks_its_own_start_and_goal() -> None:
    tracks = tracks_from_rows(_walk())
    scene = replay_scene(tracks, substitutes=[None], starts=[[0.0, -3.0]], goals=[[5.0, -3.0]])
    assert scene.robots[0].substitution is None and scene.replay.ids.tolist() == [1, 2, 3]
    assert scene.max_steps == 19  # the whole recording
    with pytest.raises(UserError, match=r"^robot 0 substitutes nobody: give its robot_start "):
        replay_scene(tracks, substitutes=[None])
    with pytest.raises(UserError, match="pedestrian_agents=3 but only 2 pedestrians are present"):
        replay_scene(tracks, substitutes=[None], starts=[[0.0, -3.0]], goals=[[5.0, -3.0]],
                     pedestrian_agents=3)  # fmt: skip


def test_reactive_people_beside_a_recording_are_numbered_after_its_ids() -> None:
    tracks = tracks_from_rows(_walk())
    flow = CrowdState.create([[8.0, -4.0], [8.0, -6.0]], [[0.0, -4.0], [0.0, -6.0]])
    scene = replay_scene(tracks, substitutes=[2], beside=(flow, SocialForce()))
    assert scene.crowd.ids.tolist()[-2:] == [4, 5] and flow.ids.tolist() == [0, 1]
    first = _rollout(CrowdEnv(ENV, scene=scene), steps=2)
    assert all(np.array_equal(x, y) for x, y in
               zip(first, _rollout(CrowdEnv(ENV, scene=scene), steps=2), strict=True))  # fmt: skip


def test_the_scene_example_of_docs_architecture_runs(capsys) -> None:
    from pathlib import Path

    text = (Path(__file__).parents[2] / "docs" / "architecture.md").read_text()
    block = text.split("A Scene by hand")[1].split("```python\n")[1].split("```")[0]
    exec(compile(block, "docs/architecture.md", "exec"), {})  # noqa: S102 - the page's own code
    assert "[[0.8 3. ]]" in capsys.readouterr().out


def test_a_recording_is_given_as_tracks_rows_or_a_file_alike(tmp_path) -> None:
    rows = _walk()
    path = tmp_path / "walk.txt"
    path.write_text(
        "".join(f"{int(f)}\t{int(p)}\t{float(x)!r}\t{float(y)!r}\n" for f, p, x, y in rows)
    )
    scenes = [replay_scene(src, substitutes=[2], observed_frames=2)
              for src in (tracks_from_rows(rows), rows, path, str(path))]  # fmt: skip
    for other in scenes[1:]:
        assert np.array_equal(other.robot_start, scenes[0].robot_start)
        assert np.array_equal(other.crowd.position, scenes[0].crowd.position)
        assert np.array_equal(other.replay.ids, scenes[0].replay.ids)


@pytest.mark.parametrize("kind", ["crowd", "replay"])
def test_envs_of_hand_built_scenes_pass_the_pettingzoo_parallel_tests(kind: str) -> None:
    from pettingzoo.test import parallel_api_test, parallel_seed_test

    if kind == "crowd":
        crowd = CrowdState.create([[6.0, 0.2], [6.0, 1.5]], [[0.0, 0.2], [0.0, 1.5]])
        scene = crowd_scene(crowd, robot_slots([[0.0, 0.0]], [[6.0, 0.0]]), max_steps=8,
                            pedestrian_agents=1)  # fmt: skip
    else:
        scene = replay_scene(_walk(), substitutes=[1], observed_frames=3, max_steps=8)
    parallel_api_test(CrowdEnv(ENV, scene=scene), num_cycles=10)
    parallel_seed_test(lambda: CrowdEnv(ENV, scene=scene), num_cycles=8)
