"""crowdsim.lateral_check: a lateral step is checked against where people are when it is
walked (a step from now), and the stack sends and remembers the checked command."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from crowdsim.lateral_check import LATERAL_GAP, checked_lateral
from crowdsim.robot_backends import mpc_lip_backend

R, PR = 0.3, 0.25


def check(v_lat, peds, speed=0.0, heading=0.0, turn=0.0, drift=(0.0, 0.0)) -> float:
    return checked_lateral(np.zeros(2), heading, speed, turn, v_lat, drift,
                           np.asarray(peds, float), R, PR)  # fmt: skip


def test_no_step_towards_a_person_at_digits_side_when_it_is_walked() -> None:
    side = [[0.0, 0.75, 0.0, 0.0]]  # standing 0.2 m of gap to the left
    assert check(0.25, side) == 0.0
    assert check(-0.25, side) == -0.25  # away from them: as planned
    far = [[0.0, R + PR + LATERAL_GAP + 0.2, 0.0, 0.0]]
    assert check(0.25, far) == 0.25  # farther than the gap a step from now: as planned
    assert check(0.03, side) == 0.03  # slower than the sway: not a step towards them


def test_the_check_looks_a_step_ahead_for_digit_and_the_people() -> None:
    ahead_left = [[0.5, 0.75, 0.0, 0.0]]  # Digit walks up beside them within this step
    assert check(0.25, ahead_left, speed=0.0) == 0.25  # standing: 0.35 m of gap when walked
    assert check(0.25, ahead_left, speed=1.0) == 0.0  # at 1 m/s it is beside them then
    leaving = [[0.0, 0.75, 0.0, 1.0]]  # beside Digit now, walking away at 1 m/s
    assert check(0.25, leaving) == 0.25
    # the drift already commanded for this step carries Digit towards them too
    assert check(0.25, [[0.0, 0.9, 0.0, 0.0]], drift=(0.27, 0.27)) == 0.0
    assert check(0.25, [[0.0, 0.9, 0.0, 0.0]]) == 0.25


def test_the_side_is_that_of_the_walked_step_and_bad_rows_are_ignored() -> None:
    # Digit faces +y: its left is -x
    assert check(0.25, [[-0.75, 0.0, 0.0, 0.0]], heading=np.pi / 2) == 0.0
    assert check(0.25, [[0.75, 0.0, 0.0, 0.0]], heading=np.pi / 2) == 0.25
    assert check(0.25, [[np.nan, 0.75, 0.0, 0.0]]) == 0.25
    assert check(0.25, np.zeros((0, 4))) == 0.25


def test_the_stack_sends_and_remembers_the_checked_command() -> None:
    """The stack replaces a lateral command towards someone near by 0, sends that, and its
    planner takes it as walked (its lateral memory); switched off, the plan's goes out."""
    for check_on, sent in ((True, 0.0), (False, 0.25)):
        robot = mpc_lip_backend(lateral_check=check_on)
        state = robot.reset(np.zeros(2), 0.0)
        person = np.array([[0.0, 0.75, 0.0, 0.0]])  # standing at Digit's left
        path = np.column_stack([0.3 * np.arange(1, 9), 0.2 * np.arange(1, 9)])
        robot.begin_step(path, np.array([4.0, 2.0]), person)
        assert robot.mpc.lateral[1] == robot.last.v_lat_cmd  # what was sent is remembered
        plan = SimpleNamespace(dth_cmd=0.0, v_lat_cmd=0.25, status="solved")
        lip = robot.low.lip_state()
        if robot.lateral_check:
            robot._check_lateral(lip, plan, (0.0, 0.0), person)
        assert plan.v_lat_cmd == sent
        assert state.x == 0.0
