"""The playback's overlay data: a legend of what the scene holds, events, title, speeds."""

from __future__ import annotations

import numpy as np
import pytest

from crowdsim.outcome import measured_speed, reached_time
from crowdsim.recording import PED_REACTIVE
from crowdsim.render.scene import ROOT, build_scene
from crowdsim.render.story import episode_story, legend_entries

EPS = 1e-3


def _keys(rec) -> list[str]:  # noqa: ANN001
    return [e["key"] for e in legend_entries(build_scene(rec, robot_fps=None))]


def test_legend_lists_what_the_scene_holds(episode):
    rec = episode()
    keys = _keys(rec)
    assert keys == ["ped_replay", "ped_reactive", "ped_agent", "ghost", "goal", "path", "mpc",
                    "steps", "wall"]  # fmt: skip
    # nothing that is not drawn: one pedestrian kind, no substitution, no walls, no plans
    rec.ped_kind[:] = PED_REACTIVE
    rec.robots["digit_0"].ground_truth = None
    rec.obstacles = np.zeros((0, 2, 2))
    rec.robots["digit_0"].mpc_footsteps[:] = np.nan
    assert _keys(rec) == ["ped_reactive", "goal", "path", "steps"]


def test_contacts_and_fall_appear_in_legend_scene_and_events(episode):
    rec = episode(duration=4.0)
    track = rec.robots["digit_0"]
    track.contacts = np.array([[1.2, 10, 1.0], [2.8, 11, 0.0]])
    track.fell, track.fall_time = True, 3.2
    scene = build_scene(rec, robot_fps=None)
    assert {"contact", "fall"} <= {e["key"] for e in legend_entries(scene)}
    disc = f"{ROOT}/robots/digit_0/contacts/c0/disc"
    assert not scene.visible(disc, 1.2 - 0.2) and scene.visible(disc, 1.2)
    fall = f"{ROOT}/robots/digit_0/fall/bar0"
    assert not scene.visible(fall, 3.0) and scene.visible(fall, 3.2)
    story = episode_story(rec, scene)
    assert [(e["kind"], e["time"]) for e in story["events"]] == [
        ("contact", 1.2), ("contact", 2.8), ("fall", 3.2)
    ]  # fmt: skip
    assert "digit_0 walked into person 10" in story["events"][0]["label"]
    assert "person 11 walked into digit_0" in story["events"][1]["label"]
    outcome = story["robots"]["digit_0"]["outcome"]
    assert outcome == "digit_0: did not reach its goal, 2 contacts (1.2 s, 2.8 s), fell at 3.2 s"


def test_goal_reached_within_the_tolerance(episode):
    rec = episode(duration=4.0)
    track = rec.robots["digit_0"]
    track.goal[:] = [2.0, 0.0]  # com = (0.8 t, 0): within 0.5 m from t = 1.875 s
    assert reached_time(track, rec.times) == pytest.approx(2.0)
    track.goal_tolerance = 0.1
    assert reached_time(track, rec.times) == pytest.approx(2.4)
    story = episode_story(rec)
    assert story["events"][0] == {
        "time": pytest.approx(2.4), "kind": "goal", "robot": "digit_0",
        "label": "digit_0 reached its goal",
    }  # fmt: skip


def test_title_names_each_field(episode):
    rec = episode()
    rec.meta = {"scenario": "demo", "planners": "zara1_stl", "backends": "mujoco", "seed": "3"}
    assert episode_story(rec)["title"] == [
        ("scenario", "demo"), ("planner", "zara1_stl"), ("backend", "mujoco"), ("seed", "3")
    ]  # fmt: skip


def test_speed_and_commands_per_frame(episode):
    rec = episode(duration=4.0)
    rec.robots["digit_0"].commands[:] = [0.6, -0.05]
    robot = episode_story(rec)["robots"]["digit_0"]
    np.testing.assert_allclose(robot["speed"], 0.8, atol=1e-9)
    assert robot["v_cmd"][0] == 0.6 and robot["dth_cmd"][0] == -0.05
    # a sway of +-0.1 m each step is averaged away by the centred difference
    com = np.c_[0.3 * np.arange(11), 0.1 * (-1) ** np.arange(11)]
    assert np.ptp(measured_speed(com, 0.4)[1:-1]) < 0.05


def test_follow_track_is_the_com_in_viewer_coordinates(episode):
    rec = episode(duration=2.0)
    scene = build_scene(rec, robot_fps=None)
    follow = episode_story(rec, scene)["robots"]["digit_0"]["follow"]
    com = rec.robots["digit_0"].com
    np.testing.assert_allclose(np.array(follow)[:, 0], com[:, 0] + scene.offset[0], atol=1e-3)
    np.testing.assert_allclose(np.array(follow)[:, 1], -(com[:, 1] + scene.offset[1]), atol=1e-3)
