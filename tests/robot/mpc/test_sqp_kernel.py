"""The SQP iterations in one compiled call (robot/mpc/sqp_kernel.py) plan bitwise as the
Python loop of robot/mpc/sqp.py: closed loops among pedestrians (restarts, slack, re-plans,
the saddle check), a region's change rows, a failing first QP."""

from __future__ import annotations

import numpy as np
import pytest

from robot.limits import DEFAULT_LIMITS, MEASURED
from robot.lip import LipState
from robot.mpc import MpcConfig, StepPlanner, apply_first_step
from robot.mpc.sqp import SequentialQp


def _closed_loop(planner: StepPlanner, limits, steps: int = 14) -> list:
    """Plans of a short closed loop: an oncoming, a crossing and a standing pedestrian."""
    state = LipState(0.0, 0.0, 0.05, 0.4)
    goal = np.array([6.0, 0.3])
    peds = np.array([[3.0, 0.1, -0.6, 0.0], [2.5, -2.0, 0.0, 0.7], [4.0, 0.6, 0.0, 0.0]])
    plans = []
    planner.reset()
    for _ in range(steps):
        d = goal - np.array([state.x, state.y])
        reach = min(np.hypot(*d), 0.3 * planner.config.horizon)
        path = np.array([state.x, state.y]) + np.outer(
            np.arange(1, planner.config.horizon + 1) / planner.config.horizon * reach,
            d / max(np.hypot(*d), 1e-9),
        )
        res = planner.solve(state, path, goal, peds)
        plans.append(res)
        state = apply_first_step(state, res, limits)
        peds = peds.copy()
        peds[:, :2] += limits.step_time * peds[:, 2:4]
    return plans


@pytest.mark.parametrize("limits", [DEFAULT_LIMITS, MEASURED], ids=["default", "measured"])
def test_compiled_iterations_plan_bitwise_as_the_python_loop(limits, monkeypatch) -> None:
    cfg = MpcConfig(qp_solver="daqp")
    compiled = StepPlanner(cfg, limits)
    assert compiled.sqp._compiled_iterations() is not None
    fast = _closed_loop(compiled, limits)
    monkeypatch.setattr(SequentialQp, "_compiled_iterations", lambda self: None)
    slow = _closed_loop(StepPlanner(cfg, limits), limits)
    assert len({r.status for r in fast}) > 0
    for a, b in zip(fast, slow, strict=True):
        assert (a.status, a.iterations, a.qp_iterations) == (b.status, b.iterations,
                                                            b.qp_iterations)  # fmt: skip
        np.testing.assert_array_equal(a.inputs, b.inputs)
        np.testing.assert_array_equal(a.states, b.states)
        assert a.cost == b.cost and a.max_slack == b.max_slack
    assert sum(r.iterations for r in fast) > len(fast)  # more than one QP a step somewhere


def test_a_failing_first_qp_is_a_safe_stop_in_the_compiled_iterations(monkeypatch) -> None:
    """DAQP failing on every QP (an iteration limit of -1): the compiled iterations report the
    failed first QP and the plan is a safe stop, as from the Python loop, which fails alike."""
    from robot.mpc import daqp_c, qp_daqp

    c = qp_daqp.c_solver(qp_daqp.ITER_LIMIT)  # (the solver the QP forms use)
    if c is None:
        pytest.skip("the installed DAQP's structs are not known here")
    path = np.column_stack([0.2 * np.arange(1, 9), np.zeros(8)])
    peds = np.array([[1.5, 0.0, -0.4, 0.0]])
    monkeypatch.setattr(c, "settings", daqp_c.DaqpC(iter_limit=-1).settings)
    plans = []
    for python_loop in (False, True):
        if python_loop:
            monkeypatch.setattr(SequentialQp, "_compiled_iterations", lambda self: None)
        planner = StepPlanner(MpcConfig(qp_solver="daqp"))
        resets = []
        planner.sqp.on_failure = lambda r=resets: r.append(1)
        plans.append(planner.solve(LipState(0.0, 0.0, 0.0, 0.5), path, path[-1], peds))
        assert plans[-1].status == "safe_stop" and resets == [1]
    np.testing.assert_array_equal(plans[0].inputs, plans[1].inputs)
    assert plans[0].iterations == plans[1].iterations == 1
