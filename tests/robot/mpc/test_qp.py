"""QP back ends (robot/mpc/qp.py): the OSQP back end, the registry, and a failing solver."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from robot.limits import DEFAULT_LIMITS as LIM
from robot.lip import LipState
from robot.mpc import MpcConfig, StepPlanner, safe_stop_inputs
from robot.mpc.qp import QP_BACKENDS, OsqpBackend, QpSolution, QpStatus, make_qp_backend


def _box_qp(config: MpcConfig):
    """min (x0 - 1)^2 + x1^2 over -0.5 <= x <= 0.5: x = (0.5, 0), the upper bound of x0 active."""
    P, A = sp.csc_matrix(2.0 * np.eye(2)), sp.csc_matrix(np.eye(2))
    return make_qp_backend("osqp", sp.triu(P, format="csc"), np.array([-2.0, 0.0]), A,
                           np.full(2, -0.5), np.full(2, 0.5), config)  # fmt: skip


def test_osqp_solves_updates_in_place_and_gives_multipliers() -> None:
    qp = _box_qp(MpcConfig(osqp_eps=1e-8))
    sol = qp.solve()
    assert sol.status is QpStatus.SOLVED and sol.usable
    np.testing.assert_allclose(sol.x, [0.5, 0.0], atol=1e-6)
    assert sol.y[0] > 0.0 and abs(sol.y[1]) < 1e-6  # upper bound of x0 active
    qp.update(np.array([0.0, 2.0]), np.full(2, -0.5), np.full(2, 0.5),
              np.array([2.0, 2.0]), np.array([1.0, 1.0]))  # fmt: skip
    qp.warm_start(np.zeros(2), np.zeros(2))
    np.testing.assert_allclose(qp.solve().x, [0.0, -0.5], atol=1e-6)


def test_an_unknown_solver_is_refused_with_the_known_ones() -> None:
    assert "osqp" in QP_BACKENDS
    with pytest.raises(ValueError, match="qp_solver.*osqp"):
        MpcConfig(qp_solver="nosuch")


def test_a_failing_solver_gives_a_safe_stop(monkeypatch, straight_path, check_bounds) -> None:
    cfg = MpcConfig()
    planner = StepPlanner(cfg)
    failed = QpSolution(QpStatus.FAILED, 0, np.full(64, np.nan), np.zeros(128))
    # every solver of the planner (the full and the slack-free condensed QP)
    monkeypatch.setattr(OsqpBackend, "solve", lambda self: failed)
    v0 = 0.9 * LIM.v_sag_max  # 0.9 m/s published
    state = LipState(0.0, 0.0, 0.2, v0)
    res = planner.solve(state, straight_path(state, np.array([5.0, 0.0])), [5.0, 0.0],
                        np.zeros((0, 4)))  # fmt: skip
    assert res.status == "safe_stop"
    check_bounds(res)
    np.testing.assert_array_equal(res.u_dth, 0.0)
    assert res.v_sag_cmd < state.xdot
    assert np.all(np.diff(np.abs(res.states[:, 3])) <= 1e-12)
    np.testing.assert_allclose(res.u_f, safe_stop_inputs(v0, cfg.horizon)[:, 0])
