"""The robot stack's last metre and a half: straight to the goal, whatever the planner says."""

from __future__ import annotations

import numpy as np
import pytest

import crowdsim.robot_backends  # noqa: F401 - registers the stacks
from crowdsim.backend import make_backend
from crowdsim.final_approach import APPROACH_RADIUS, APPROACH_SPEED, approach_path, goalward_path


def test_the_line_ends_at_the_goal_and_keeps_a_walking_pace() -> None:
    here, goal = np.array([1.0, 2.0]), np.array([1.9, 2.0])  # 0.9 m: 8 steps reach it
    standing = np.repeat(here[None], 8, axis=0)  # a planner that stopped short
    line = approach_path(here, standing, goal, 0.4)
    np.testing.assert_allclose(line[:, 1], 2.0)
    steps = np.diff(np.vstack([here, line]), axis=0)[:, 0]
    assert np.all(steps >= -1e-12) and line[-1, 0] == goal[0]
    assert steps[0] == pytest.approx(APPROACH_SPEED * 0.4)
    fast = here + np.column_stack([0.3 * np.arange(1, 9), np.zeros(8)])  # its own pace kept
    assert approach_path(here, fast, goal, 0.4)[0, 0] == pytest.approx(1.3)


def test_the_planners_path_is_kept_beyond_the_radius() -> None:
    here = np.zeros(2)
    path = np.column_stack([np.zeros(8), 0.3 * np.arange(1, 9)])
    goal = np.array([APPROACH_RADIUS + 0.01, 0.0])
    np.testing.assert_array_equal(approach_path(here, path, goal, 0.4), path)


def test_lip_stack_reaches_a_goal_its_planner_walks_past() -> None:
    """The path keeps going along +y past a goal 1 m to the right: the stack turns to it."""
    robot = make_backend("lip")
    robot.reset(np.zeros(2), 0.0)
    goal = np.array([1.0, 0.0])
    closest = np.inf
    for _ in range(15):
        s = robot.state()
        here = np.array([s.x, s.y])
        path = here + np.column_stack([np.zeros(8), 0.2 * np.arange(1, 9)])
        robot.begin_step(path, goal, np.zeros((0, 4)))
        for _ in range(8):
            s = robot.advance(0.05, np.zeros((0, 4)))
            closest = min(closest, float(np.hypot(s.x - goal[0], s.y - goal[1])))
        robot.end_step()
    assert closest < 0.2


def test_a_path_leading_away_from_the_goal_is_turned_towards_it() -> None:
    here, goal = np.array([1.0, 1.0]), np.array([6.0, 1.0])
    back = here - np.column_stack([0.25 * np.arange(1, 9), np.zeros(8)])
    line = goalward_path(here, back, goal, 0.4)
    np.testing.assert_allclose(line[:, 1], 1.0)
    np.testing.assert_allclose(np.diff(np.concatenate([[here[0]], line[:, 0]])), 0.25)
    ahead = here + np.column_stack([0.1 * np.arange(1, 9), -0.3 * np.arange(1, 9)])
    np.testing.assert_array_equal(goalward_path(here, ahead, goal, 0.4), ahead)


def test_lip_stack_walks_to_its_goal_while_its_planner_leads_back() -> None:
    """The planner keeps leading Digit back the way it came (as the CVAE does after the
    barrier has turned Digit round in a head-on stream): the stack walks to the goal."""
    robot = make_backend("lip")
    robot.reset(np.zeros(2), 0.0)
    goal = np.array([3.0, 0.0])
    closest = np.inf
    for _ in range(25):
        s = robot.state()
        here = np.array([s.x, s.y])
        path = here - np.column_stack([0.2 * np.arange(1, 9), np.zeros(8)])
        robot.begin_step(path, goal, np.zeros((0, 4)))
        for _ in range(8):
            s = robot.advance(0.05, np.zeros((0, 4)))
            closest = min(closest, float(np.hypot(s.x - goal[0], s.y - goal[1])))
        robot.end_step()
    assert closest < 0.5
