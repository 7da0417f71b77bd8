"""The low level's one-step sagittal lag in the step planner (robot/mpc/sagittal_lag.py): xdot_1
fixed at the speed already commanded, xdot_2 sent, on every QP form and back end and in the
IPOPT reference; off by default (the LIP low level walks a command within its step)."""

from __future__ import annotations

import numpy as np
import pytest

from robot.lip import LipState
from robot.mpc import MpcConfig, StepPlanner, build_problem
from robot.mpc.qp import QP_BACKENDS

PATH = np.column_stack([0.24 * np.arange(1, 9), np.zeros(8)])
GOAL = np.array([5.0, 0.0])
FORMS = [("condensed", s, True) for s in QP_BACKENDS] + [("sparse", s, False) for s in QP_BACKENDS]


@pytest.mark.parametrize(("qp_form", "qp_solver", "lateral"), FORMS)
def test_the_first_step_ends_at_the_speed_already_commanded(
    qp_form: str, qp_solver: str, lateral: bool
) -> None:
    cfg = MpcConfig(sagittal_lag=True, qp_form=qp_form, qp_solver=qp_solver, lateral=lateral)
    planner = StepPlanner(cfg)
    state = LipState(0.0, 0.0, 0.0, 0.5)
    planner.sagittal = 0.35  # a slow-down sent at the last step boundary
    res = planner.solve(state, PATH, GOAL, np.zeros((0, 4)))
    assert res.status == "solved"
    assert res.states[1, 3] == pytest.approx(0.35, abs=1e-9)
    # the command sent is the plan's xdot_2 (walked at the touchdown after next), remembered
    assert res.v_sag_cmd == res.states[2, 3] == planner.sagittal
    assert res.states[2, 3] > 0.45  # and the plan speeds up again towards the path's 0.6 m/s
    off = StepPlanner(MpcConfig(qp_form=qp_form, qp_solver=qp_solver, lateral=lateral))
    plain = off.solve(state, PATH, GOAL, np.zeros((0, 4)))
    assert plain.v_sag_cmd == plain.states[1, 3] and plain.states[1, 3] > 0.5


def test_after_a_reset_the_first_step_holds_the_speed() -> None:
    planner = StepPlanner(MpcConfig(sagittal_lag=True))
    res = planner.solve(LipState(0.0, 0.0, 0.0, 0.3), PATH, GOAL, np.zeros((0, 4)))
    assert res.states[1, 3] == pytest.approx(0.3, abs=1e-9)
    planner.reset()
    assert planner.sagittal is None


def test_a_safe_stop_keeps_the_committed_first_step() -> None:
    planner = StepPlanner(MpcConfig(sagittal_lag=True))
    planner.sagittal = 0.6
    res = planner.sqp.safe_stop(LipState(0.0, 0.0, 0.0, 0.6), None, sagittal=0.6, notify=False)
    assert res.states[1, 3] == pytest.approx(0.6, abs=1e-9)
    assert res.v_sag_cmd == res.states[2, 3] < 0.6  # it brakes from the step after


def test_ipopt_solves_the_same_program_with_the_lag() -> None:
    pytest.importorskip("casadi")
    from robot.mpc.reference import IpoptStepPlanner

    cfg = MpcConfig(sagittal_lag=True)
    planner = StepPlanner(cfg)
    state = LipState(0.0, 0.0, 0.1, 0.5)
    peds = np.array([[2.5, 0.6, -0.4, 0.0]])
    prob = build_problem(state, PATH, GOAL, peds, cfg, planner.limits, sagittal=0.3)
    planner.sagittal = 0.3
    res = planner.solve(state, PATH, GOAL, peds)
    ref = IpoptStepPlanner(cfg, planner.limits).solve(prob)
    assert ref.success, ref.status
    assert ref.states[1, 3] == pytest.approx(0.3, abs=1e-6)
    assert res.cost <= 1.02 * ref.cost
