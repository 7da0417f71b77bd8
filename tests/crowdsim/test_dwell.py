"""People who jostle in place are given their velocity over seconds (crowdsim.dwell)."""

from __future__ import annotations

import numpy as np
import pytest

import crowdsim.dwell as dwell_module
import crowdsim.robot_backends  # noqa: F401 - registers the stacks
from crowdsim.backend import make_backend
from crowdsim.dwell import DWELL_DISTANCE, DWELL_STEPS, DwellVelocities


def test_a_person_back_and_forth_dwells_a_walker_and_a_newcomer_do_not() -> None:
    dwell = DwellVelocities(step_time=0.4)
    ids = np.array([1, 2, 3])
    for k in range(DWELL_STEPS + 1):
        jostler = [0.3 * (k % 2), 0.0, 1.5 if k % 2 else -1.5, 0.0]  # 0.3 m each way a step
        walker = [0.3 * k, 5.0, 0.75, 0.0]  # 0.75 m/s, straight on
        stander = [9.0, 9.0, 0.2, 0.0]  # still, reporting a jitter
        peds, dwelling = dwell(np.array([jostler, walker, stander]), ids)
        if k < DWELL_STEPS:  # not seen over a whole window yet
            assert not dwelling.any()
    assert dwelling.tolist() == [True, False, True]
    np.testing.assert_allclose(peds[0], [0.0, 0.0, 0.0, 0.0])  # back where it was 4 s ago
    np.testing.assert_allclose(peds[1, 2:], [0.75, 0.0])  # its own velocity
    np.testing.assert_allclose(peds[2, 2:], [0.0, 0.0])
    # a person never seen before does not dwell; one missing from a call starts again
    peds, dwelling = dwell(np.array([[0.0, 0.0, 1.0, 0.0], [0.0, 7.0, 1.0, 0.0]]), np.array([1, 4]))
    assert dwelling.tolist() == [True, False]
    _, dwelling = dwell(np.array([[9.0, 9.0, 0.2, 0.0]]), np.array([3]))
    assert not dwelling.any()


def test_a_person_starting_off_leaves_the_dwell_test_within_three_steps() -> None:
    dwell = DwellVelocities(step_time=0.4)
    for _ in range(DWELL_STEPS + 1):
        _, dwelling = dwell(np.array([[0.0, 0.0, 0.0, 0.0]]), np.array([7]))
    assert dwelling.all()
    x, left = 0.0, None
    for k in range(1, 6):  # walks off at 1.2 m/s
        x += 1.2 * 0.4
        peds, dwelling = dwell(np.array([[x, 0.0, 1.2, 0.0]]), np.array([7]))
        if not dwelling[0]:
            left = k
            break
    assert left is not None and left <= 3 and x >= DWELL_DISTANCE
    np.testing.assert_allclose(peds[0, 2:], [1.2, 0.0])


def test_without_ids_or_after_a_reset_nothing_dwells() -> None:
    dwell = DwellVelocities(step_time=0.4, steps=2)
    peds = np.array([[1.0, 2.0, 0.5, 0.5]])
    for _ in range(3):
        out, dwelling = dwell(peds, None)
        np.testing.assert_array_equal(out, peds)
        assert not dwelling.any()
    for _ in range(3):
        dwell(peds, np.array([1]))
    dwell.reset()
    out, dwelling = dwell(peds, np.array([1]))
    assert not dwelling.any()


def _walk_past_a_jostling_person(steps: int = 40) -> float | None:
    """LIP stack to a goal 3 m ahead; a person 1.4 m beside Digit's line, 2 m ahead, steps
    0.5 m towards the line and back every step (1.25 m/s each way, its velocity reported as
    it moves), as social-force people waiting at their goals step aside and back (corridor_sf).
    At its nearest it is 0.9 m off the line, clear of the barrier's 0.7 m. Returns the time
    the goal tolerance (0.5 m) is first reached, None if never."""
    robot = make_backend("lip")
    robot.reset(np.zeros(2), 0.0)
    robot.ids_provider = lambda: np.array([5])
    goal = np.array([3.0, 0.0])
    for k in range(steps):
        s = robot.state()
        here = np.array([s.x, s.y])
        towards = k % 2 == 0  # it is at 1.4 m, about to step in; or at 0.9 m, about to step out
        person = np.array([[2.0, 1.4 if towards else 0.9, 0.0, -1.25 if towards else 1.25]])
        robot.begin_step(here + np.column_stack([0.3 * np.arange(1, 9), np.zeros(8)]), goal,
                         person)  # fmt: skip
        for _ in range(8):
            s = robot.advance(0.05, person)
        robot.end_step()
        assert robot.contacts == []
        if np.hypot(s.x - goal[0], s.y - goal[1]) < 0.5:
            return (k + 1) * 0.4
    return None


def test_digit_walks_past_a_person_jostling_in_place(monkeypatch: pytest.MonkeyPatch) -> None:
    reached = _walk_past_a_jostling_person()
    assert reached is not None and reached <= 10.0
    # the velocity over the last step, extrapolated over the horizon, walks the person across
    # Digit's way every other step: the barrier holds it off for the whole 16 s
    monkeypatch.setattr(dwell_module, "DWELL_RADIUS", 0.0)
    assert _walk_past_a_jostling_person() is None
