"""DAQP's C solver called from compiled code (robot/mpc/daqp_c.py): bitwise what daqp.solve
gives, and the back end's fallback to daqp.solve."""

from __future__ import annotations

import numpy as np
import pytest

from robot.mpc import MpcConfig, StepPlanner, daqp_c
from robot.mpc.qp import make_qp_backend

needs_c = pytest.mark.skipif(daqp_c.c_solver() is None,
                             reason="the installed DAQP's structs are not known here")  # fmt: skip


def _random_qp(rng: np.random.Generator, n: int, ms: int, ma: int):
    """A strictly convex QP: H (n, n), f, A (ma, n), bounds (ms simple ones first), a random
    warm-start sense (0 or active at one bound); some are infeasible."""
    b = rng.normal(size=(n, n))
    H = b @ b.T + 0.1 * np.eye(n)  # noqa: N806
    f = rng.normal(size=n)
    A = rng.normal(size=(ma, n))  # noqa: N806
    bu = rng.uniform(0.0, 1.0, ms + ma)
    bl = -rng.uniform(0.0, 1.0, ms + ma)
    if rng.random() < 0.2:  # an empty interval: infeasible
        bl[rng.integers(ms + ma)] = 2.0
    sense = rng.choice(np.array([0, 0, 1, 3], dtype=np.int32), ms + ma)
    return H, f, A, bu, bl, sense


@needs_c
def test_the_c_path_solves_bitwise_like_daqp_solve() -> None:
    import daqp

    c = daqp_c.c_solver()
    rng = np.random.default_rng(0)
    flags = set()
    for _ in range(200):
        n, ma = int(rng.integers(1, 12)), int(rng.integers(0, 20))
        ms = int(rng.integers(0, n + 1)) if ma else int(rng.integers(1, n + 1))
        H, f, A, bu, bl, sense = _random_qp(rng, n, ms, ma)  # noqa: N806
        want = daqp.solve(H, f, A, bu, bl, sense.copy(), iter_limit=c.iter_limit)
        x, lam = np.zeros(n), np.zeros(ms + ma)
        flag, iters = daqp_c.quadprog(c.address, c.settings, H, f, A, bu, bl, sense, n,
                                      ms + ma, ms, x, lam, *c.scratch())  # fmt: skip
        flags.add(int(flag))
        assert flag == want[2] and iters == want[3]["iterations"]
        if flag > 0:
            np.testing.assert_array_equal(x, want[0])
            np.testing.assert_array_equal(lam, want[3]["lam"])
    assert {1, -1} <= flags  # optimal and infeasible problems both met


def test_rows_without_a_finite_bound_change_no_bit_of_daqps_answer() -> None:
    """qp_daqp._gather leaves out the general rows with no finite bound that the warm start
    does not mark active (padding pedestrians' CBF rows): DAQP never adds such a row, so with
    them left out its answer, multipliers and iteration count are bitwise the same."""
    import daqp

    from robot.mpc.qp import QP_INF

    rng = np.random.default_rng(1)
    dropped = 0
    for _ in range(200):
        n, ma = int(rng.integers(2, 12)), int(rng.integers(2, 24))
        ms = int(rng.integers(0, n + 1))
        H, f, A, bu, bl, sense = _random_qp(rng, n, ms, ma)  # noqa: N806
        free = ms + np.flatnonzero(rng.random(ma) < 0.4)
        bu[free], bl[free] = QP_INF, -QP_INF
        out = free[sense[free] == 0]  # (a warm-active one stays in)
        keep = np.setdiff1d(np.arange(ms + ma), out)
        dropped += out.size
        full = daqp.solve(H, f, A, bu, bl, sense.copy(), iter_limit=1000)
        part = daqp.solve(H, f, A[keep[keep >= ms] - ms], bu[keep], bl[keep],
                          sense[keep].copy(), iter_limit=1000)  # fmt: skip
        assert part[2] == full[2] and part[3]["iterations"] == full[3]["iterations"]
        if full[2] > 0:
            np.testing.assert_array_equal(part[0], full[0])
            np.testing.assert_array_equal(part[3]["lam"], full[3]["lam"][keep])
            assert not np.any(full[3]["lam"][out])
    assert dropped > 500


def test_an_unknown_daqp_version_falls_back_to_daqp_solve(monkeypatch) -> None:
    daqp_c.c_solver.cache_clear()
    monkeypatch.setattr(daqp_c.metadata, "version", lambda name: "0.0.1")
    try:
        assert daqp_c.c_solver() is None
    finally:
        daqp_c.c_solver.cache_clear()


def test_the_back_end_answers_the_same_with_and_without_the_c_path(
    straight_path, monkeypatch
) -> None:
    """Closed loop among pedestrians: the planner with daqp.solve behind its back end plans
    bitwise what it plans with the compiled path."""
    from robot.lip import LipState, advance

    plans = []
    import robot.mpc.qp_daqp as qp_daqp

    for compiled in (True, False):
        if not compiled:
            monkeypatch.setattr(qp_daqp, "c_solver", lambda iter_limit: None)
        planner = StepPlanner(MpcConfig(qp_solver="daqp"))
        state = LipState(0.0, 0.0, 0.1, 0.5)
        goal = np.array([5.0, 0.0])
        peds = np.array([[2.0, 0.2, -0.4, 0.0], [3.0, -0.8, 0.0, 0.3]])
        out = []
        for _ in range(8):
            res = planner.solve(state, straight_path(state, goal), goal, peds)
            out.append((res.states.copy(), res.qp_iterations, res.status))
            state = advance(state, res.u_f[0], res.u_dth[0])
            peds = peds.copy()
            peds[:, :2] += 0.4 * peds[:, 2:]
        plans.append(out)
    for (s1, i1, st1), (s2, i2, st2) in zip(*plans, strict=True):
        np.testing.assert_array_equal(s1, s2)
        assert (i1, st1) == (i2, st2)


def test_the_back_end_answers_a_tiny_qp_the_same_on_either_path(monkeypatch) -> None:
    import scipy.sparse as sp

    import robot.mpc.qp_daqp as qp_daqp

    P, A = sp.csc_matrix(np.eye(2)), sp.csc_matrix(np.eye(2))  # noqa: N806
    args = (P, np.array([-1.0, 0.0]), A, np.full(2, -0.5), np.full(2, 0.5), MpcConfig())
    a = make_qp_backend("daqp", *args).solve()
    monkeypatch.setattr(qp_daqp, "c_solver", lambda iter_limit: None)
    b = make_qp_backend("daqp", *args).solve()
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.y, b.y)
    assert a.objective == b.objective and a.iterations == b.iterations


def test_a_copied_back_end_solves_in_its_own_buffers() -> None:
    """A deep copy (or an unpickled one) writes its structs afresh at each solve: it answers
    like the original and leaves the original's answer buffers alone."""
    import copy
    import pickle

    import scipy.sparse as sp

    P, A = sp.csc_matrix(np.eye(2)), sp.csc_matrix(np.eye(2))  # noqa: N806
    qp = make_qp_backend("daqp", P, np.array([-1.0, 0.0]), A, np.full(2, -0.5),
                         np.full(2, 0.5), MpcConfig())  # fmt: skip
    first = qp.solve()
    for other in (copy.deepcopy(qp), pickle.loads(pickle.dumps(qp))):
        before = qp._x.copy()
        other.update(np.array([0.0, 1.0]), np.full(2, -0.5), np.full(2, 0.5), P.data, A.data)
        np.testing.assert_array_equal(other.solve().x, [0.0, -0.5])
        np.testing.assert_array_equal(qp._x, before)
    np.testing.assert_array_equal(qp.solve().x, first.x)
