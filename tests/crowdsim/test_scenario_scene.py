"""A scenario's Scene (crowdsim/scenario_scene.py): flows, robots, recordings; no env keywords."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from crowdsim.errors import UserError
from crowdsim.scenario import load_scenario, validate_scenario
from crowdsim.scenario_scene import scenario_env_config, scenario_scene

STRAIGHT = {"backend": "lip", "planner": {"name": "straight"}}


def _synthetic(**robot: object) -> dict:
    return {"version": 1, "name": "x", "crowd": {"reactive": {"model": "social_force",
            "see_robots": False, "flows": [{"kind": "crossing", "count": 6}]}},
            "robots": [{**STRAIGHT, **robot}]}  # fmt: skip


def test_a_flow_scenario_draws_its_people_with_the_seed_and_places_its_robot() -> None:
    sc = validate_scenario(_synthetic(start=[1.0, 6.5], goal=[11.0, 6.5]))
    scene = scenario_scene(sc, seed=3, n_steps=7)
    assert scene.crowd.n == 6 and scene.max_steps == 7 and scene.redraw is None
    assert scene.robot_start.tolist() == [[1.0, 6.5]] and scene.robot_goal.tolist() == [[11.0, 6.5]]
    assert not scene.world_config.robots_visible  # see_robots: false
    assert not scene.world_config.leave_at_goal  # scenarios keep people at their goals
    again, other = scenario_scene(sc, 3, 7), scenario_scene(sc, 4, 7)
    assert np.array_equal(again.crowd.position, scene.crowd.position)
    assert not np.array_equal(other.crowd.position, scene.crowd.position)
    cfg = scenario_env_config(sc, 3, 7)
    assert (cfg.n_robots, cfg.max_steps, cfg.terminate_on_collision) == (1, 7, False)


def test_a_robot_without_a_start_takes_the_first_flows_robot_start() -> None:
    scene = scenario_scene(validate_scenario(_synthetic()), seed=0, n_steps=3)
    lo, hi = np.array(scene.bounds[:2]), np.array(scene.bounds[2:])
    assert ((scene.robot_start > lo) & (scene.robot_start < hi)).all()
    assert not np.array_equal(scene.robot_start, scene.robot_goal)


def _scenario(tmp_path: Path, start_frame: int):  # noqa: ANN202 - Scenario
    """Pedestrians 1 and 2 walk east at 1 m/s, 3 m apart, frames 0-290; robot takes over 1."""
    rows = [f"{10 * k} {pid} {0.4 * k:.2f} {3.0 * pid:.2f}" for k in range(30) for pid in (1, 2)]
    (tmp_path / "walk.txt").write_text("\n".join(rows) + "\n")
    (tmp_path / "s.yaml").write_text(
        "version: 1\nname: w\ncrowd:\n  dataset:\n    files: [walk.txt]\n    substitute: 1\n"
        f"    start_frame: {start_frame}\nrobots:\n  - {{substitute: true, backend: lip, "
        "planner: {name: straight}}\n"
    )
    return load_scenario(tmp_path / "s.yaml")


def test_a_recording_is_cut_at_start_frame_in_memory(tmp_path: Path) -> None:
    scene = scenario_scene(_scenario(tmp_path, 100), seed=0, n_steps=4)
    sub = scene.robots[0].substitution
    # the recording starts at frame 100; the robot takes over after 8 observed frames
    assert sub.ped_id == 1 and sub.start_frame == 170
    assert np.allclose(scene.robot_start, [[6.8, 3.0]])
    assert scene.replay.ids.tolist() == [2] and scene.max_steps == 4
    late = _scenario(tmp_path, 300)
    with pytest.raises(UserError, match=r"start_frame 300 is after the last frame of .*walk\.txt"):
        scenario_scene(late, seed=0, n_steps=4)


def test_leave_at_goal_lets_a_flow_scenarios_people_leave_at_their_goals() -> None:
    raw = _synthetic(start=[1.0, 6.5], goal=[11.0, 6.5])
    raw["crowd"]["reactive"]["leave_at_goal"] = True
    assert scenario_scene(validate_scenario(raw), seed=3, n_steps=7).world_config.leave_at_goal
