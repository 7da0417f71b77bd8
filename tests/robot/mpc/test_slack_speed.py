"""MpcConfig.slack_speed: a plan that needs CBF slack does not hurry past the person.

The L1-penalised slack is least when the plan gets the robot past the person fast; on the demo
(MuJoCo, REGION) such plans sped up to 1.1 m/s towards people 0.7 m ahead, and Digit, which
walks a stop a step late, walked into them.  A plan in slack is re-planned with its end-of-step
speeds at most ``slack_speed`` (robot/mpc/slack_replan.py)."""

from __future__ import annotations

import math

import numpy as np

from robot.limits import REGION
from robot.lip import LipState
from robot.mpc import MpcConfig, StepPlanner, apply_first_step

# the robot stack's barrier (crowdsim.robot_backends: everyone within 3 m, both bodies + 0.15 m)
STACK = {"n_pedestrians": 12, "cbf_range": 3.0, "cbf_radius": 0.7}
GOAL_AHEAD = 6.0


def _path(state: LipState) -> np.ndarray:
    return np.column_stack([state.x + 0.29 * np.arange(1, 9), np.zeros(8)])


def _slow_person_ahead(**settings) -> tuple[LipState, object]:  # noqa: ANN003 - MpcConfig keys
    """Digit walks 0.7 m/s on a straight path with nobody near (a warm planner), then finds
    someone 0.7 m ahead and 0.27 m to its right who walks slowly across its path (a social-force
    person who has just turned; demo seed 10 at 16.0 s in Digit's frame)."""
    planner = StepPlanner(MpcConfig.from_settings({**STACK, **settings}), REGION)
    state = LipState(0.0, 0.0, 0.0, 0.7)
    for _ in range(5):
        res = planner.solve(state, _path(state), np.array([state.x + GOAL_AHEAD, 0.0]),
                            np.zeros((0, 4)))  # fmt: skip
        state = apply_first_step(state, res, REGION)
    state = LipState(state.x, state.y, state.theta, 0.73)
    person = np.array([[state.x + 0.7, -0.27, -0.15, 0.2]])
    res = planner.solve(state, _path(state), np.array([state.x + GOAL_AHEAD, 0.0]), person)
    return state, res


def test_a_plan_in_slack_brakes_and_does_not_speed_up_towards_the_person() -> None:
    state, res = _slow_person_ahead()
    assert res.status == "slack"
    assert res.v_sag_cmd < state.xdot - 0.3  # the first step brakes
    assert np.all(res.states[1:, 3] <= max(state.xdot, MpcConfig().slack_speed) + 1e-7)
    # without the re-plan the plan hurries past the person at the region's top speed, deeper in
    # the barrier's disc
    _, fast = _slow_person_ahead(slack_speed=None)
    assert fast.states[1:, 3].max() > 1.0
    assert res.min_h > fast.min_h + 0.2


def test_outside_slack_the_speed_is_not_capped() -> None:
    planner = StepPlanner(MpcConfig(**STACK), REGION)
    state = LipState(0.0, 0.0, 0.0, 0.7)
    res = planner.solve(state, _path(state), np.array([GOAL_AHEAD, 0.0]), np.zeros((0, 4)))
    assert res.status in ("solved", "max_iter")
    assert res.v_sag_cmd > MpcConfig().slack_speed + 0.2


def test_the_replan_says_which_program_its_plan_answers() -> None:
    """benchmarks/mpc_solve.py has IPOPT solve the program a re-planned plan answers (the
    capped one) from the plan it replaced: the planner records both."""
    planner = StepPlanner(MpcConfig(**STACK), REGION)
    record = planner.slack_replan
    state = LipState(0.0, 0.0, 0.0, 0.7)
    for _ in range(5):  # _slow_person_ahead's scene
        res = planner.solve(state, _path(state), np.array([state.x + GOAL_AHEAD, 0.0]),
                            np.zeros((0, 4)))  # fmt: skip
        assert record.replanned_with is None and record.replaced is None
        state = apply_first_step(state, res, REGION)
    state = LipState(state.x, state.y, state.theta, 0.73)
    person = np.array([[state.x + 0.7, -0.27, -0.15, 0.2]])
    res = planner.solve(state, _path(state), np.array([state.x + GOAL_AHEAD, 0.0]), person)
    assert np.array_equal(res.inputs, _slow_person_ahead()[1].inputs)
    assert record.replanned_with is not None
    assert record.replanned_with.v_sag_max == MpcConfig().slack_speed
    assert record.replaced is not None and record.replaced.status == "slack"
    assert record.replaced.states[1:, 3].max() > MpcConfig().slack_speed  # the uncapped plan
    planner.reset()
    assert record.replanned_with is None and record.replaced is None



def test_a_replan_keeps_the_change_bounds_at_the_speed_walked() -> None:
    """The slowed re-plan's first heading change differs from the last one by no more than
    the region allows at the speed Digit walks when the step starts (univ_fig5 seed 6: walking
    0.85 m/s, its re-plan turned 0.28 rad after 0.02, the change bound of 0.34 m/s taken at
    every speed, and Digit fell): the region's measured bound there (rate_rows.change_knots)."""
    from robot.mpc.lateral import KAPPA, lateral_array

    planner = StepPlanner(MpcConfig(**STACK), REGION)
    state = LipState(0.0, 0.0, 0.0, 0.9)
    for _ in range(5):  # straight at about 0.9 m/s, nobody near
        res = planner.solve(state, _path(state), np.array([state.x + GOAL_AHEAD, 0.0]),
                            np.zeros((0, 4)))  # fmt: skip
        state = apply_first_step(state, res, REGION)
    state = LipState(state.x, state.y, state.theta, 0.9)
    turn, planner_last = planner.turn, planner.sagittal
    person = np.array([[state.x + 0.9, -0.2, -0.3, 0.25]])  # close ahead, crossing
    res = planner.solve(state, _path(state), np.array([state.x + GOAL_AHEAD, 0.0]), person)
    assert planner.slack_replan.replanned_with is not None  # the re-plan ran
    # and braked, as far as the walker takes from the last command (MpcConfig.sagittal_step)
    half = 0.5 * REGION.omega * REGION.step_time
    deepest = planner_last - MpcConfig().sagittal_step * half / math.tanh(half)
    assert res.states[1, 3] <= max(MpcConfig().slack_speed, deepest) + 1e-7
    walked = float(lateral_array(REGION)[KAPPA]) * state.xdot  # mean speed
    assert abs(res.u_dth[0] - turn) <= float(REGION.dth_change_limit(walked)) + 1e-6
