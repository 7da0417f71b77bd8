"""Metrics on hand-made episodes with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from crowdsim.metrics import (
    ContactEvent,
    EpisodeLog,
    attribute_contact,
    attribute_obstacle_contact,
    episode_metrics,
    flatten_metrics,
)
from crowdsim.recording import EpisodeRecord
from robot.limits import DEFAULT_LIMITS as LIM

# 0.5 m/s straight: phi_vel's margin is the smallest of the sagittal margins (to v_sag_max and
# v_sag_min) and the lateral one, g at 0.5 m/s (the region's; a box's v_lat_max); phi_dth's
# bound at that speed is f(0.5) (a box: dth_max)
STRAIGHT_RHO_VEL = min(LIM.v_sag_max - 0.5, 0.5 - LIM.v_sag_min, float(LIM.v_lat_limit(0.5)))
DTH_BOUND = float(LIM.dth_limit(0.5))


def straight_record(speed: float = 0.5, steps: int = 10, ped_y: float = 2.0) -> EpisodeRecord:
    rec = EpisodeRecord.empty(dt=0.4, n_steps=steps, ped_ids=[7], robot_ids=["digit_0"])
    t = rec.robots["digit_0"]
    x = np.arange(steps + 1) * speed * 0.4
    t.com[:] = np.stack([x, np.zeros_like(x)], 1)
    t.heading[:] = 0.0
    t.goal[:] = [x[-1], 0.0]
    rec.ped_positions[:, 0] = np.stack([x, np.full_like(x, ped_y)], 1)  # walks alongside
    return rec


def test_straight_walk_navigation_metrics() -> None:
    rec = straight_record()
    m = episode_metrics(rec, EpisodeLog(wall_time=2.0, goal_tolerance={"digit_0": 0.1}))
    r = m["robots"]["digit_0"]
    assert m["real_time_factor"] == pytest.approx(4.0 / 2.0)
    assert r["success"] and r["reached_goal"] and r["falls"] == 0
    assert r["time_to_goal"] == pytest.approx(4.0)
    assert r["path_length"] == pytest.approx(2.0)
    assert r["min_distance"] == pytest.approx(2.0)
    assert r["min_clearance"] == pytest.approx(2.0 - 0.25 - 0.3)
    assert r["personal_space_intrusions"]["personal"]["time"] == 0.0
    assert r["jerk"] == pytest.approx(0.0, abs=1e-9)
    assert r["stl_robustness_velocity"] == pytest.approx(STRAIGHT_RHO_VEL, abs=1e-5)
    assert r["stl_robustness_heading"] == pytest.approx(DTH_BOUND, abs=1e-5)
    assert r["ade"] is None and r["fde"] is None
    assert r["min_obstacle_clearance"] is None  # no obstacles


def test_obstacle_clearance_is_the_closest_pass_of_the_disc() -> None:
    """A wall 1 m beside the path and a box corner the walk passes 0.5 m from (x = 1.0)."""
    rec = straight_record()
    box = np.array([[1.0, -2.0], [1.5, -2.0], [1.5, -0.5], [1.0, -0.5]])
    edges = np.stack([box, np.roll(box, -1, axis=0)], axis=1)
    rec.obstacles = np.concatenate([[[[0.0, 1.0], [2.0, 1.0]]], edges])
    r = episode_metrics(rec, EpisodeLog(wall_time=2.0))["robots"]["digit_0"]
    assert r["min_obstacle_clearance"] == pytest.approx(0.5 - 0.3)


def test_intrusion_zones_time_and_entries() -> None:
    # pedestrian 1.0 m beside the path: clearance 0.45 m -> inside personal, not intimate
    rec = straight_record(ped_y=1.0)
    r = episode_metrics(rec, EpisodeLog(wall_time=1.0))["robots"]["digit_0"]
    assert r["personal_space_intrusions"]["intimate"]["entries"] == 0
    personal = r["personal_space_intrusions"]["personal"]
    assert personal["entries"] == 1
    assert personal["time"] == pytest.approx(r["time_to_goal"] + 0.04, abs=0.05)
    # now 0.7 m beside: clearance 0.15 -> intimate
    rec = straight_record(ped_y=0.7)
    r = episode_metrics(rec, EpisodeLog(wall_time=1.0))["robots"]["digit_0"]
    assert r["personal_space_intrusions"]["intimate"]["entries"] == 1


def test_heading_violation_of_a_zigzag() -> None:
    rec = straight_record()
    rec.robots["digit_0"].heading[1::2] = 0.4  # turning 0.4 rad each way every step
    r = episode_metrics(rec, EpisodeLog(wall_time=1.0))["robots"]["digit_0"]
    assert r["stl_robustness_heading"] == pytest.approx(DTH_BOUND - 0.4, abs=1e-5)
    # lateral sway alternating step by step is walking, not a violation (averaged out)
    rec = straight_record()
    rec.robots["digit_0"].com[1::2, 1] = 0.1
    r = episode_metrics(rec, EpisodeLog(wall_time=1.0))["robots"]["digit_0"]
    assert r["stl_robustness_velocity"] == pytest.approx(STRAIGHT_RHO_VEL, abs=1e-5)
    assert r["jerk"] > 0


def test_ade_fde_against_ground_truth() -> None:
    rec = straight_record()
    track = rec.robots["digit_0"]
    track.ground_truth = track.com + np.array([0.0, 0.3])
    track.ground_truth[-3:] = np.nan  # GT ends early: compare where both exist
    r = episode_metrics(rec, EpisodeLog(wall_time=1.0))["robots"]["digit_0"]
    assert r["ade"] == pytest.approx(0.3) and r["fde"] == pytest.approx(0.3)


def test_fall_ends_success_and_executed_path() -> None:
    rec = straight_record()
    rec.robots["digit_0"].fell = True
    log = EpisodeLog(wall_time=1.0, fall_time={"digit_0": 1.2})
    r = episode_metrics(rec, log)["robots"]["digit_0"]
    assert r["falls"] == 1 and not r["success"] and r["fall_time"] == 1.2
    assert r["path_length"] == pytest.approx(3 * 0.2)
    assert r["fell_without_contact"]
    log.contacts.append(ContactEvent(2.0, "digit_0", 7, "person_hit_robot", 0.0, 1.0))
    assert episode_metrics(rec, log)["robots"]["digit_0"]["fell_without_contact"]  # after
    log.contacts.append(ContactEvent(1.0, "digit_0", 7, "person_hit_robot", 0.0, 1.0))
    assert not episode_metrics(rec, log)["robots"]["digit_0"]["fell_without_contact"]
    assert not episode_metrics(straight_record(), log)["robots"]["digit_0"]["fell_without_contact"]


def test_collisions_counted_with_attribution() -> None:
    rec = straight_record()
    log = EpisodeLog(wall_time=1.0)
    for who in ("robot_hit_person", "person_hit_robot", "robot_hit_person", "robot_hit_obstacle"):
        log.contacts.append(ContactEvent(1.0, "digit_0", 7, who, 0.5, 0.1))
    r = episode_metrics(rec, log)["robots"]["digit_0"]
    assert r["collisions"]["total"] == 4
    assert r["collisions"]["robot_hit_person"] == 2
    assert r["collisions"]["person_hit_robot"] == 1
    assert r["collisions"]["robot_hit_obstacle"] == 1
    assert r["collisions"]["at_fault"] == 3  # the robot's person and obstacle contacts
    assert not r["success"]


def test_an_obstacle_touch_alone_fails_the_episode() -> None:
    log = EpisodeLog(wall_time=1.0)
    log.contacts.append(ContactEvent(1.0, "digit_0", -1, "robot_hit_obstacle", 0.3, 0.0, "lip"))
    r = episode_metrics(straight_record(), log)["robots"]["digit_0"]
    assert r["reached_goal"] and not r["success"]


def test_a_wall_touch_people_pushed_digit_into_is_counted_apart() -> None:
    log = EpisodeLog(wall_time=1.0)
    log.contacts.append(ContactEvent(1.0, "digit_0", 7, "person_hit_robot", 0.0, 1.2))
    log.contacts.append(ContactEvent(1.2, "digit_0", -1, "pushed_into_obstacle", 0.3, 0.0))
    r = episode_metrics(straight_record(), log)["robots"]["digit_0"]
    assert r["collisions"]["total"] == 2 and r["collisions"]["at_fault"] == 0
    assert r["collisions"]["pushed_into_obstacle"] == 1 and not r["success"]


def test_obstacle_attribution_asks_who_moved_digit_there() -> None:
    assert attribute_obstacle_contact(0.0, pushed=True) == "pushed_into_obstacle"
    assert attribute_obstacle_contact(0.04, pushed=True) == "pushed_into_obstacle"  # sway
    assert attribute_obstacle_contact(0.2, pushed=True) == "robot_hit_obstacle"  # it walked
    assert attribute_obstacle_contact(0.0, pushed=False) == "robot_hit_obstacle"  # nobody


def test_attribution_compares_approach_speeds() -> None:
    who, rs, ps = attribute_contact([0, 0], [1.0, 0], [0.5, 0], [0.0, 0.0])
    assert who == "robot_hit_person" and rs == pytest.approx(1.0) and ps == 0.0
    who, _, ps = attribute_contact([0, 0], [0.0, 0.2], [0.5, 0], [-1.2, 0.0])
    assert who == "person_hit_robot" and ps == pytest.approx(1.2)


def test_attribution_needs_the_robot_to_move_into_the_person() -> None:
    # both nearly still (the robot sways 3 cm/s towards them, they step away): not the robot
    who, rs, ps = attribute_contact([0, 0], [0.03, 0.0], [0.5, 0], [0.02, 0.0])
    assert who == "person_hit_robot" and rs == pytest.approx(0.03) and ps == pytest.approx(-0.02)
    # the robot stepping backwards at 0.2 m/s into someone standing behind it: the robot
    who, rs, _ = attribute_contact([0, 0], [-0.2, 0.0], [-0.5, 0], [0.0, 0.0])
    assert who == "robot_hit_person" and rs == pytest.approx(0.2)
    # walking towards each other, the person faster: the person's share of the closing speed
    who, _, _ = attribute_contact([0, 0], [0.3, 0.0], [0.5, 0], [-1.0, 0.0])
    assert who == "person_hit_robot"
    # tangential motion only (passing side by side): nobody moved into anyone -> not the robot
    who, _, _ = attribute_contact([0, 0], [0.0, 0.5], [0.5, 0], [0.0, -0.5])
    assert who == "person_hit_robot"


def test_flatten_metrics_rows() -> None:
    m = episode_metrics(straight_record(), EpisodeLog(wall_time=1.0))
    row = flatten_metrics(m)
    assert row["digit_0.success"] is True
    assert "digit_0.collisions.total" in row and "digit_0.collisions.events" not in row
    assert row["digit_0.personal_space_intrusions.intimate.threshold"] == 0.45
    assert all(not isinstance(v, dict | list) for v in row.values())
    assert math.isclose(row["real_time_factor"], 4.0)


def test_path_ratio_irregularity_speed_of_a_straight_walk() -> None:
    r = episode_metrics(
        straight_record(), EpisodeLog(wall_time=1.0, goal_tolerance={"digit_0": 0.1})
    )
    r = r["robots"]["digit_0"]
    assert r["path_length_ratio"] == pytest.approx(1.0)
    assert r["path_irregularity"] == pytest.approx(0.0)
    assert r["mean_speed"] == pytest.approx(0.5) and r["max_speed"] == pytest.approx(0.5)
    assert r["mean_acceleration"] == pytest.approx(0.0, abs=1e-9)


def test_path_ratio_and_irregularity_of_a_detour() -> None:
    # out 1 m sideways and back while walking 2 m forward: path sqrt(2) * 2, two 90-degree
    # turns beyond the first heading (which faced the goal)
    rec = EpisodeRecord.empty(dt=0.4, n_steps=4, ped_ids=[7], robot_ids=["digit_0"])
    t = rec.robots["digit_0"]
    t.com[:] = [[0, 0], [0.5, 0.5], [1.0, 1.0], [1.5, 0.5], [2.0, 0.0]]
    t.heading[:] = [0.0, math.pi / 4, math.pi / 4, -math.pi / 4, -math.pi / 4]
    t.goal[:] = [2.0, 0.0]
    rec.ped_positions[:, 0] = [9.0, 9.0]
    r = episode_metrics(rec, EpisodeLog(wall_time=1.0, goal_tolerance={"digit_0": 0.1}))
    r = r["robots"]["digit_0"]
    length = 4 * math.hypot(0.5, 0.5)
    assert r["path_length_ratio"] == pytest.approx(length / 2.0)
    # rotation pi/4 + pi/2 = 3 pi/4; the goal was straight ahead (least 0)
    assert r["path_irregularity"] == pytest.approx(0.75 * math.pi / length)
    # a robot that never reaches its goal has no path ratio
    t.goal[:] = [20.0, 0.0]
    r = episode_metrics(rec, EpisodeLog(wall_time=1.0))["robots"]["digit_0"]
    assert r["path_length_ratio"] is None and r["path_irregularity"] is not None


def test_accelerating_walk_has_its_acceleration() -> None:
    rec = EpisodeRecord.empty(dt=0.4, n_steps=8, ped_ids=[7], robot_ids=["digit_0"])
    t = rec.robots["digit_0"]
    time = np.arange(9) * 0.4
    t.com[:] = np.stack([0.5 * 0.5 * time**2, np.zeros(9)], 1)  # a = 0.5 m/s^2 from rest
    t.heading[:] = 0.0
    t.goal[:] = [50.0, 0.0]
    rec.ped_positions[:, 0] = [9.0, 9.0]
    r = episode_metrics(rec, EpisodeLog(wall_time=1.0))["robots"]["digit_0"]
    assert r["mean_acceleration"] == pytest.approx(0.5) and r["max_acceleration"] == pytest.approx(
        0.5
    )
    assert r["max_speed"] == pytest.approx(0.5 * 0.4 * 7, rel=1e-9)
