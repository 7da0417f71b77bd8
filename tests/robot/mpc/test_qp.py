"""QP back ends (robot/mpc/qp.py): the OSQP back end, the registry, and a failing solver."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from robot.limits import DEFAULT_LIMITS as LIM
from robot.lip import LipState
from robot.mpc import MpcConfig, StepPlanner, safe_stop_inputs
from robot.mpc.qp import QP_BACKENDS, QP_INF, OsqpBackend, QpSolution, QpStatus, make_qp_backend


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


@pytest.mark.parametrize("qp_solver", ["osqp", "daqp"])
def test_a_failing_solver_gives_a_safe_stop(
    qp_solver, monkeypatch, straight_path, check_bounds
) -> None:
    from robot.mpc.qp_daqp import DaqpBackend

    cfg = MpcConfig(qp_solver=qp_solver)
    planner = StepPlanner(cfg)
    failed = QpSolution(QpStatus.FAILED, 0, np.full(64, np.nan), np.zeros(128))
    # every solver of the planner (the full and the slack-free condensed QP)
    backend = {"osqp": OsqpBackend, "daqp": DaqpBackend}[qp_solver]
    monkeypatch.setattr(backend, "solve", lambda self: failed)
    if qp_solver == "daqp":  # and the compiled load-and-solve (robot/mpc/condensed_daqp.py)
        import robot.mpc.condensed as condensed

        fused = condensed.load_solve_daqp

        def fails(*args):
            convex, _, iters, dz, y, _ = fused(*args)
            return convex, False, iters, np.full_like(dz, np.nan), y, 0.0

        monkeypatch.setattr(condensed, "load_solve_daqp", fails)
        # and the compiled SQP iterations (robot/mpc/sqp_kernel.py), which call the fused
        # kernel from compiled code: DAQP stops at its iteration limit (-1: at once)
        from robot.mpc import daqp_c, qp_daqp

        c = qp_daqp.c_solver(qp_daqp.ITER_LIMIT)  # (the solver the QP forms use)
        if c is not None:
            monkeypatch.setattr(c, "settings", daqp_c.DaqpC(iter_limit=-1).settings)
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


def _random_condensed_qp(soft: bool = True, seed: int = 3):
    """A condensed QP of the planner, written at a random iterate near three pedestrians
    (``soft``: every CBF row with a slack, else only the missed ones): (P upper, q, A, lo,
    hi) as the QP form hands them to a back end."""
    from robot.lip import rollout
    from robot.mpc import build_problem
    from robot.mpc.condensed import CondensedQp

    cfg = MpcConfig()
    rng = np.random.default_rng(seed)
    path = np.column_stack([0.2 * np.arange(1, 9), 0.05 * np.arange(1, 9)])
    peds = np.array([[1.0, 0.4, -0.3, 0.1], [2.0, -0.2, 0.0, 0.0], [0.6, 0.9, 0.2, -0.2]])
    prob = build_problem(LipState(0.0, 0.0, 0.3, 0.4), path, np.array([3.0, 1.0]), peds, cfg)
    qp = CondensedQp(cfg)
    u = prob.u_ref + rng.uniform(-0.02, 0.02, prob.u_ref.shape)
    s = rollout(prob.s0, u)
    qp.load(prob.kernel_arrays, s, u, rng.normal(size=qp.layout.n_rows) * 0.1, soft)
    return qp.matrices()


@pytest.mark.parametrize("soft", [False, True])
def test_daqp_matches_precise_osqp_on_a_planner_qp(soft) -> None:
    """Same QP, both back ends: DAQP's answer is OSQP's at eps 1e-9 (x and multipliers), in
    the full QP's variables and rows also when DAQP eliminated the fixed slacks."""
    P, q, A, lo, hi = _random_condensed_qp(soft)  # noqa: N806
    from robot.mpc.layout import CondensedLayout

    fixed = np.flatnonzero((hi == 0.0) & (lo == 0.0))
    fixed = np.setdiff1d(fixed, CondensedLayout(8, 3).input_rows[0, 2])  # v_lat,0: commanded
    # the rest: slack bounds of hard CBF rows
    assert (fixed.size > 0) != soft
    tight = MpcConfig(osqp_eps=1e-9, osqp_max_iter=100000, osqp_polish=True)
    ref = make_qp_backend("osqp", P, q, A, lo, hi, tight).solve()
    sol = make_qp_backend("daqp", P, q, A, lo, hi, MpcConfig()).solve()
    assert ref.status is QpStatus.SOLVED and sol.status is QpStatus.SOLVED
    np.testing.assert_allclose(sol.x, ref.x, atol=1e-6)
    np.testing.assert_allclose(sol.y, ref.y, atol=1e-5 * max(1.0, np.abs(ref.y).max()))
    Pf = (P + sp.triu(P, 1).T).toarray()  # noqa: N806
    assert sol.objective == pytest.approx(0.5 * sol.x @ Pf @ sol.x + q @ sol.x, rel=1e-9)
    assert np.all(A @ sol.x >= lo - 1e-6) and np.all(A @ sol.x <= hi + 1e-6)


def test_daqp_warm_start_from_the_active_set_gives_the_same_answer() -> None:
    P, q, A, lo, hi = _random_condensed_qp()  # noqa: N806
    qp = make_qp_backend("daqp", P, q, A, lo, hi, MpcConfig())
    cold = qp.solve()
    qp.warm_start(np.zeros(P.shape[0]), cold.y)
    warm = qp.solve()
    np.testing.assert_allclose(warm.x, cold.x, atol=1e-9)
    assert warm.iterations < cold.iterations


def test_daqp_eliminates_fixed_variables_and_keeps_equalities() -> None:
    """min x0^2 + x1^2 + x2^2 - 2 x0 with x2 fixed at 0.3 by its bound row, x0 + x1 = 1 (an
    equality row) and x0 <= 0.8: x = (0.8, 0.2, 0.3); the fixed bound's multiplier is minus
    its stationarity, -(2 x2) = -0.6."""
    P = sp.csc_matrix(2.0 * np.eye(3))  # noqa: N806
    A = sp.csc_matrix(np.array([[1.0, 0, 0], [0, 0, 1.0], [1.0, 1.0, 0]]))  # noqa: N806
    lo, hi = np.array([-QP_INF, 0.3, 1.0]), np.array([0.8, 0.3, 1.0])
    sol = make_qp_backend("daqp", P, np.array([-2.0, 0, 0]), A, lo, hi, MpcConfig()).solve()
    assert sol.status is QpStatus.SOLVED
    np.testing.assert_allclose(sol.x, [0.8, 0.2, 0.3], atol=1e-12)
    # stationarity P x + q + A^T y = 0 in every variable
    np.testing.assert_allclose(P @ sol.x + np.array([-2.0, 0, 0]) + A.T @ sol.y, 0.0, atol=1e-12)
    assert sol.y[1] == pytest.approx(-0.6)


def test_daqp_reports_an_infeasible_qp_as_failed() -> None:
    P, A = sp.csc_matrix(np.eye(2)), sp.csc_matrix(np.array([[1.0, 1.0], [1.0, -1.0]]))  # noqa: N806
    sol = make_qp_backend("daqp", P, np.zeros(2), A, np.array([2.0, 2.0]), np.array([QP_INF,
                          QP_INF]), MpcConfig()).solve()  # fmt: skip
    assert sol.status is QpStatus.SOLVED  # x = (2, 0) is feasible
    A2 = sp.csc_matrix(np.array([[1.0, 0.0], [1.0, 0.0]]))  # noqa: N806
    bad = make_qp_backend("daqp", P, np.zeros(2), A2, np.array([1.0, -QP_INF]),
                          np.array([QP_INF, 0.0]), MpcConfig()).solve()  # fmt: skip
    assert bad.status is QpStatus.FAILED and not bad.usable
