"""The barrier takes people's velocities from their displacement over the robot's last step."""

from __future__ import annotations

import numpy as np

import crowdsim.robot_backends  # noqa: F401 - registers the stacks
from crowdsim.backend import make_backend
from crowdsim.tracked_velocity import GOAL_RADIUS, StepVelocities


def test_displacement_over_the_step_replaces_the_velocity_of_people_seen_before() -> None:
    tracks = StepVelocities(step_time=0.4)
    first = np.array([[0.0, 0.0, 0.8, 0.0], [3.0, 1.0, 0.0, -0.5]])
    np.testing.assert_array_equal(tracks(first, np.array([4, 9])), first)  # nobody seen yet
    # person 9 moved 0.1 m in y and reports a jitter; person 2 is new; person 4 has gone
    now = np.array([[3.0, 0.9, 1.0, 1.0], [5.0, 5.0, 0.3, 0.1]])
    out = tracks(now, np.array([9, 2]))
    np.testing.assert_allclose(out[0], [3.0, 0.9, 0.0, -0.25])
    np.testing.assert_array_equal(out[1], now[1])
    again = tracks(np.array([[0.4, 0.0, 0.0, 0.0]]), np.array([4]))  # 4 unseen last step
    np.testing.assert_array_equal(again, [[0.4, 0.0, 0.0, 0.0]])


def test_without_ids_or_after_a_reset_nothing_changes() -> None:
    tracks = StepVelocities(step_time=0.4)
    peds = np.array([[1.0, 2.0, 0.5, 0.5]])
    np.testing.assert_array_equal(tracks(peds, None), peds)
    tracks(peds, np.array([1]))
    tracks.reset()
    np.testing.assert_array_equal(tracks(peds + 1.0, np.array([1])), peds + 1.0)



def test_only_people_standing_and_only_near_the_goal_get_the_tracked_velocity() -> None:
    tracks = StepVelocities(step_time=0.4)
    ids = np.array([1, 2])
    tracks(np.array([[0.0, 0.0, 0.0, 0.0], [5.0, 0.0, 0.0, 0.0]]), ids)
    # person 1 jostles in place (0.1 m/s over the step), person 2 walks off at 1.2 m/s and
    # reports 1.3 m/s: a walker keeps its own velocity
    now = np.array([[0.04, 0.0, 0.9, -0.4], [5.48, 0.0, 1.3, 0.0]])
    np.testing.assert_allclose(tracks(now, ids), [[0.04, 0.0, 0.1, 0.0], [5.48, 0.0, 1.3, 0.0]])
    near, far = np.zeros(2), np.array([GOAL_RADIUS + 0.1, 0.0])
    later = now + [0.0, 0.0, 0.0, 0.0]
    out = tracks.seen(later, lambda: ids, here=near, goal=far)  # the robot far from its goal
    np.testing.assert_array_equal(out, later)
    out = tracks.seen(later, lambda: ids, here=near, goal=near + 1.0)  # near it: tracked
    np.testing.assert_allclose(out[0, 2:], [0.0, 0.0])


def _walk_to_a_goal_beside_a_jostling_person(with_ids: bool, steps: int = 30) -> float | None:
    """LIP stack to a goal 2 m ahead; a person stands 0.8 m beside the goal (clear of the
    barrier's 0.7 m) and reports +-0.6 m/s across Digit's line every other step, as ORCA
    people waiting at their goals do. Returns the time the goal tolerance (0.5 m) is first
    reached, None if never."""
    robot = make_backend("lip")
    robot.reset(np.zeros(2), 0.0)
    if with_ids:
        robot.ids_provider = lambda: np.array([5])
    goal = np.array([2.0, 0.0])
    for k in range(steps):
        s = robot.state()
        here = np.array([s.x, s.y])
        person = np.array([[2.0, 0.8, 0.0, 0.6 if k % 2 else -0.6]])
        robot.begin_step(here + np.column_stack([0.3 * np.arange(1, 9), np.zeros(8)]), goal,
                         person)  # fmt: skip
        for _ in range(8):
            s = robot.advance(0.05, person)
        robot.end_step()
        if np.hypot(s.x - goal[0], s.y - goal[1]) < 0.5:
            return (k + 1) * 0.4
    return None


def test_a_person_jostling_in_place_beside_the_goal_does_not_hold_digit_off_it() -> None:
    reached = _walk_to_a_goal_beside_a_jostling_person(with_ids=True)
    assert reached is not None and reached <= 4.0
    # the instantaneous velocity, extrapolated over the horizon, puts the person on the goal
    # every other step: the barrier holds Digit off it for the whole 12 s
    assert _walk_to_a_goal_beside_a_jostling_person(with_ids=False) is None
