"""OSQP sequential-QP step planner: steady state, bounds, CBF in closed loop, IPOPT agreement."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robot.limits import DEFAULT_LIMITS
from robot.lip import LipState, advance, rollout, steady_state_foot_placement, steady_step_length
from robot.mpc import StepPlanner, apply_first_step, safe_stop_inputs
from robot.mpc import planner as mpc_module
from robot.mpc.problem import MpcConfig, build_problem

LIM = DEFAULT_LIMITS
CFG = MpcConfig()
NO_PEDS = np.zeros((0, 4))


@pytest.fixture(scope="module")
def planner() -> StepPlanner:
    return StepPlanner(CFG)


def _straight_path(state: LipState, goal: np.ndarray, speed: float | None = None) -> np.ndarray:
    speed = 0.7 * LIM.v_sag_max if speed is None else speed  # 0.7 m/s published
    pos = np.array([state.x, state.y])
    d = goal - pos
    dist = float(np.hypot(*d))
    s = np.minimum(speed * LIM.step_time * np.arange(1, CFG.horizon + 1), dist)
    return pos + d / max(dist, 1e-9) * s[:, None]


def _check_bounds(res, tol: float = 1e-7) -> None:
    assert np.all(np.isfinite(res.states)) and np.all(np.isfinite(res.u_f))
    assert np.all(res.u_f >= LIM.u_f_min - tol) and np.all(res.u_f <= LIM.u_f_max + tol)
    assert np.all(np.abs(res.u_dth) <= LIM.dth_max + tol)
    v = res.states[1:, 3]
    assert np.all(v >= LIM.v_sag_min - tol) and np.all(v <= LIM.v_sag_max + tol)
    from robot.lip import com_offset_end

    offset = com_offset_end(res.states[:-1, 3], res.u_f)
    assert np.all(np.abs(offset) <= LIM.com_offset_max + tol)
    # the predicted states are the LIP rollout of the planned inputs
    traj = rollout(res.states[0], np.column_stack([res.u_f, res.u_dth]))
    np.testing.assert_allclose(traj[:, :2], res.states[:, :2], atol=1e-9)


@pytest.mark.parametrize("frac", [0.3, 0.6, 0.9])
def test_straight_path_is_tracked_at_the_analytical_steady_state(planner, frac) -> None:
    planner.reset()
    v = frac * LIM.v_sag_max  # 0.3, 0.6, 0.9 m/s with the published envelope
    step = float(steady_step_length(v))
    theta = 0.4
    heading = np.array([math.cos(theta), math.sin(theta)])
    path = np.outer(step * np.arange(1, 9), heading) + np.array([1.0, 2.0])
    state = LipState(1.0, 2.0, theta, v)
    res = planner.solve(state, path, path[-1], NO_PEDS)
    assert res.status == "solved"
    np.testing.assert_allclose(res.u_f, steady_state_foot_placement(v), atol=1e-6)
    np.testing.assert_allclose(res.u_dth, 0.0, atol=1e-6)
    np.testing.assert_allclose(res.states[1:, :2], path, atol=1e-5)
    assert res.v_sag_cmd == pytest.approx(v, abs=1e-6)
    assert res.dth_cmd == pytest.approx(0.0, abs=1e-6)
    assert res.min_h == math.inf


def test_closed_loop_from_rest_reaches_the_path_speed(planner) -> None:
    planner.reset()
    v = 0.8 * LIM.v_sag_max  # 0.8 m/s with the published envelope
    step = float(steady_step_length(v))
    state = LipState(0.0, 0.0, 0.0, 0.0)
    for _ in range(15):
        path = np.column_stack([state.x + step * np.arange(1, 9), np.zeros(8)])
        res = planner.solve(state, path, path[-1] + [5.0, 0.0], NO_PEDS)
        _check_bounds(res)
        nxt = apply_first_step(state, res)
        assert nxt == advance(state, res.u_f[0], res.u_dth[0])
        # the plan's predicted next state is what the step map gives
        np.testing.assert_allclose(nxt.as_array(), res.states[1], atol=1e-12)
        state = nxt
    assert state.xdot == pytest.approx(v, abs=0.05)
    assert abs(state.y) < 1e-4 and abs(state.theta) < 1e-4


def test_turning_path_changes_heading_within_bounds(planner) -> None:
    planner.reset()
    state = LipState(0.0, 0.0, 0.0, 0.5)
    goal = np.array([0.0, 4.0])  # 90 degrees to the left
    for _ in range(12):
        res = planner.solve(state, _straight_path(state, goal), goal, NO_PEDS)
        _check_bounds(res)
        state = advance(state, res.u_f[0], res.u_dth[0])
    assert state.theta == pytest.approx(math.atan2(4.0 - state.y, -state.x), abs=0.3)


@settings(
    max_examples=25,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(
    v0=st.floats(LIM.v_sag_min, LIM.v_sag_max),
    th0=st.floats(-math.pi, math.pi),
    speed=st.floats(0.0, 1.6),
    turn=st.floats(-1.0, 1.0),
    seed=st.integers(0, 10_000),
    n_peds=st.integers(0, 6),
)
def test_bounds_hold_on_random_problems(planner, v0, th0, speed, turn, seed, n_peds) -> None:
    rng = np.random.default_rng(seed)
    state = LipState(rng.uniform(-2, 2), rng.uniform(-2, 2), th0, v0)
    heading = th0 + turn * np.arange(1, 9) / 8
    steps = speed * LIM.step_time * np.column_stack([np.cos(heading), np.sin(heading)])
    path = np.array([state.x, state.y]) + np.cumsum(steps, axis=0)
    peds = np.column_stack(
        [
            state.x + rng.uniform(-4, 4, n_peds),
            state.y + rng.uniform(-4, 4, n_peds),
            rng.uniform(-1.2, 1.2, (n_peds, 2)),
        ]
    )
    planner.reset()
    res = planner.solve(state, path, path[-1] + rng.uniform(-3, 3, 2), peds)
    assert res.status in ("solved", "max_iter", "slack", "safe_stop")
    _check_bounds(res)
    assert math.isfinite(res.v_sag_cmd) and math.isfinite(res.dth_cmd)
    assert res.v_sag_cmd == res.states[1, 3] and res.dth_cmd == res.u_dth[0]


@pytest.mark.parametrize(
    "ped0", [[6.0, 0.1, -0.6, 0.0], [7.0, -0.05, -1.0, 0.0], [4.0, 0.3, -0.4, 0.0]]
)
def test_closed_loop_head_on_encounter_keeps_h_nonnegative(ped0) -> None:
    planner = StepPlanner(CFG)
    state = LipState(0.0, 0.0, 0.0, 0.5)
    goal = np.array([10.0, 0.0])
    ped = np.array(ped0)
    ped[2:] *= LIM.v_sag_max  # walking speeds relative to the envelope (as given: published)
    hs = []
    for _ in range(20):
        res = planner.solve(state, _straight_path(state, goal), goal, ped[None])
        assert res.status in ("solved", "max_iter")  # feasible encounters: no slack needed
        assert res.min_h >= -1e-6
        state = advance(state, res.u_f[0], res.u_dth[0])
        ped[:2] += LIM.step_time * ped[2:]
        hs.append(math.hypot(state.x - ped[0], state.y - ped[1]) / CFG.radius - 1.0)
    assert min(hs) >= 0.0
    assert state.x > ped[0]  # it got past the pedestrian, not just stood still


@pytest.mark.parametrize(
    "bad",
    [
        {"horizon": 1},
        {"gamma": 0.0},
        {"restarts": "sometimes"},
        {"running_weights": (1,)},
        {"restart_bearing": 1.5},
        {"restart_side_turn": -0.1},
        {"slack_retry_penalty": 0.5},
        {"osqp_scaling": -1},
        {"max_iter": 2.5},
        {"osqp_polish": "yes"},
        {"gamma": "x"},
    ],
)
def test_bad_config_is_rejected_with_its_key(bad) -> None:
    key = next(iter(bad))
    with pytest.raises(ValueError, match=key if key != "running_weights" else "weights"):
        MpcConfig(**bad)


def test_k_closest_pedestrians_are_used() -> None:
    state = LipState(0.0, 0.0, 0.0, 0.5)
    path = _straight_path(state, np.array([5.0, 0.0]))
    peds = np.array(
        [
            [20.0, 0.0, 0, 0],
            [1.5, 0.3, 0, 0],
            [30.0, 5.0, 0, 0],
            [2.5, -0.4, 0, 0],
            [3.0, 0.8, 0, 0],
        ]
    )
    prob = build_problem(state, path, np.array([5.0, 0.0]), peds, CFG)
    assert sorted(prob.ped_index.tolist()) == [1, 3, 4]
    # constant-velocity predictions over the horizon
    moving = np.array([[1.0, 1.0, 0.5, -0.25]])
    prob = build_problem(state, path, np.array([5.0, 0.0]), moving, CFG)
    np.testing.assert_allclose(prob.peds[8, 0], [1.0 + 0.5 * 3.2, 1.0 - 0.25 * 3.2])
    assert prob.active.tolist() == [1.0, 0.0, 0.0]


def test_matches_ipopt_on_random_instances() -> None:
    pytest.importorskip("casadi")
    from robot.mpc.reference import IpoptStepPlanner

    ipopt = IpoptStepPlanner(CFG)
    planner = StepPlanner(CFG)
    rng = np.random.default_rng(7)
    gaps = []
    for _ in range(20):
        state = LipState(0.0, 0.0, rng.uniform(-0.3, 0.3), rng.uniform(0.0, 0.8) * LIM.v_sag_max)
        goal = np.array([rng.uniform(3, 6), rng.uniform(-2, 2)])
        path = _straight_path(state, goal, rng.uniform(0.3, 1.0) * LIM.v_sag_max)
        n = rng.integers(0, 4)
        peds = np.column_stack(
            [rng.uniform(1.0, 4.0, n), rng.uniform(-1.5, 1.5, n), rng.uniform(-0.5, 0.5, (n, 2))]
        )
        # keep the start outside every pedestrian's disc (h(S_0) >= 0, as in the paper)
        keep = np.hypot(peds[:, 0], peds[:, 1]) > 1.5 * CFG.radius
        prob = build_problem(state, path, goal, peds[keep], CFG)
        res = planner.plan_problem(prob, prob.u_ref)
        ref = ipopt.solve(prob, prob.u_ref)
        assert ref.success
        _check_bounds(res)
        gaps.append((res.cost - ref.cost) / max(abs(ref.cost), 1.0))
    assert max(gaps) <= 0.02, gaps


def _derivative_problem(cfg: MpcConfig, nrow: int):
    """(problem, inputs, duals) of the finite-difference tests: three pedestrians near a
    slanted path, seeded random inputs and QP duals for ``nrow`` rows."""
    rng = np.random.default_rng(1)
    state = LipState(0.0, 0.0, 0.3, 0.5)
    path = np.column_stack([0.2 * np.arange(1, 9), 0.05 * np.arange(1, 9)])
    peds = np.array([[1.0, 0.5, -0.3, 0.1], [2, -0.2, 0, 0], [0.5, 1.0, 0.2, -0.2]])
    prob = build_problem(state, path, np.array([3.0, 1.0]), peds, cfg)
    u = rng.uniform(-0.05, 0.2, (8, 2))
    return prob, u, rng.normal(size=nrow)


def test_qp_derivatives_match_finite_differences(planner) -> None:
    """The in-place A values are the constraint Jacobian; P (unclipped) the Lagrangian
    Hessian; q the objective gradient."""
    lay = planner._lay
    prob, u, y = _derivative_problem(CFG, lay.nrow)
    s = rollout(prob.s0, u)
    no_clip = StepPlanner(MpcConfig(hessian_floor=-1e12))
    no_clip._load_qp(prob, s, u, y)
    coef = no_clip._coef

    def unpack(z):
        return np.vstack([prob.s0, z[lay.iS]]), z[lay.iU], z[lay.iE]

    def cons(z):
        S, U, E = unpack(z)
        c = np.zeros(lay.nrow)
        dx = coef.a * S[:-1, 3] + coef.b * U[:, 0]
        phi = np.column_stack(
            [
                S[:-1, 0] + np.cos(S[:-1, 2]) * dx,
                S[:-1, 1] + np.sin(S[:-1, 2]) * dx,
                S[:-1, 2] + U[:, 1],
                coef.c * S[:-1, 3] + coef.d * U[:, 0],
            ]
        )
        c[lay.r_dyn] = S[1:] - phi
        c[lay.r_com] = coef.a * S[:-1, 3] - coef.c * U[:, 0]
        c[lay.r_v] = S[1:, 3]
        c[lay.r_u] = U
        c[lay.r_e] = E
        c[lay.r_cbf] = prob.cbf_values(S) + E
        return c

    def lag(z):
        S, U, E = unpack(z)
        return prob.tracking_cost(S, U) + prob.slack_cost(E) + y @ cons(z)

    z = np.zeros(lay.nvar)
    z[lay.iS], z[lay.iU] = s[1:], u
    eye = np.eye(lay.nvar)
    eps = 1e-6
    jac = np.array([(cons(z + eps * e) - cons(z - eps * e)) / (2 * eps) for e in eye]).T
    A = no_clip._A.copy()
    A.data = no_clip._Ax.copy()
    np.testing.assert_allclose(A.toarray(), jac, atol=1e-6)
    P = no_clip._P.copy()
    P.data = no_clip._Px.copy()
    P = P.toarray()
    P = np.triu(P) + np.triu(P, 1).T
    h = 1e-4
    idx = np.r_[lay.iS[:3].ravel(), lay.iU[:3].ravel()]  # a few stages are enough
    for i in idx:
        for j in idx:
            ei, ej = eye[i] * h, eye[j] * h
            fd = (lag(z + ei + ej) - lag(z + ei - ej) - lag(z - ei + ej) + lag(z - ei - ej)) / (
                4 * h * h
            )
            assert P[i, j] == pytest.approx(fd, abs=2e-3)
    grad = np.array([(lag(z + eps * e) - lag(z - eps * e)) / (2 * eps) for e in eye])
    grad -= jac.T @ y  # objective gradient only
    free = np.r_[lay.iS.ravel(), lay.iU.ravel()]
    np.testing.assert_allclose(no_clip._q[free], grad[free], atol=1e-5)


def test_osqp_failure_gives_a_safe_stop(planner, monkeypatch) -> None:
    planner.reset()

    lay = planner._lay
    failed = (-1, 0, np.full(lay.nvar, np.nan), np.zeros(lay.nrow))  # status, iters, x, y
    # every OSQP solver of the planner (the full and the slack-free condensed QP)
    monkeypatch.setattr(mpc_module._Qp, "solve", lambda self: failed)
    v0 = 0.9 * LIM.v_sag_max  # 0.9 m/s published
    state = LipState(0.0, 0.0, 0.2, v0)
    res = planner.solve(state, _straight_path(state, np.array([5.0, 0.0])), [5.0, 0.0], NO_PEDS)
    assert res.status == "safe_stop"
    _check_bounds(res)
    np.testing.assert_array_equal(res.u_dth, 0.0)
    assert res.v_sag_cmd < state.xdot
    assert np.all(np.diff(np.abs(res.states[:, 3])) <= 1e-12)
    np.testing.assert_allclose(res.u_f, safe_stop_inputs(v0, CFG.horizon)[:, 0])


def test_non_finite_inputs_never_raise_or_give_nan(planner) -> None:
    planner.reset()
    state = LipState(0.0, 0.0, 0.0, 0.5)
    path = _straight_path(state, np.array([4.0, 0.0]))
    peds = np.array([[2.0, 0.5, np.nan, 0.0], [3.0, -0.5, 0.0, 0.0]])
    res = planner.solve(state, path, np.array([np.inf, 0.0]), peds)
    assert res.status != "safe_stop" and np.all(np.isfinite(res.states))
    assert res.pedestrians.tolist() == [0]  # the NaN row was dropped (index among finite rows)
    bad = planner.solve(LipState(np.nan, 0.0, 0.0, 0.5), path, np.array([4.0, 0.0]), peds)
    assert bad.status == "safe_stop" and np.all(np.isfinite(bad.u_f))
    short = planner.solve(state, path[:3], np.array([4.0, 0.0]), np.zeros((0, 4)))
    assert short.u_f.shape == (CFG.horizon,)


def test_rti_mode_solves_one_qp_per_call() -> None:
    planner = StepPlanner(MpcConfig(rti=True))
    state = LipState(0.0, 0.0, 0.0, 0.5)
    goal = np.array([6.0, 0.0])
    ped = np.array([[5.0, 0.4, -0.5, 0.0]])
    for _ in range(8):
        res = planner.solve(state, _straight_path(state, goal), goal, ped)
        assert res.iterations == 1
        _check_bounds(res)
        state = advance(state, res.u_f[0], res.u_dth[0])
        ped[:, :2] += LIM.step_time * ped[:, 2:]


def test_deterministic_and_reset(planner, capfd) -> None:
    state = LipState(0.0, 0.0, 0.0, 0.5)
    path = _straight_path(state, np.array([4.0, 0.0]))
    peds = np.array([[2.5, 0.2, -0.5, 0.0]])
    planner.reset()
    a = planner.solve(state, path, np.array([4.0, 0.0]), peds)
    planner.solve(state, path, np.array([4.0, 0.0]), peds)
    planner.reset()
    b = planner.solve(state, path, np.array([4.0, 0.0]), peds)
    np.testing.assert_array_equal(a.u_f, b.u_f)
    np.testing.assert_array_equal(a.states, b.states)
    # library code never prints (OSQP's C messages included)
    out, err = capfd.readouterr()
    assert out == "" and err == ""


def test_condensed_qp_derivatives_match_finite_differences() -> None:
    """Condensed form (variables w = (xdot_(q+1), u_dth,q), du = T dw): q is the objective's
    gradient in w, the CBF and velocity rows of A are the Jacobians, P (unclipped) is the
    Hessian of the Lagrangian with the CBF duals."""
    cfg = MpcConfig(qp_form="condensed", condensed_floor=-1e12)
    pl = StepPlanner(cfg)
    lay = pl._clay
    prob, u, y = _derivative_problem(cfg, lay.nrow)
    pl._qp = None  # fill the buffers only (the unclipped P is not a valid OSQP matrix)
    pl._load_cqp(prob, rollout(prob.s0, u), u, y, True)
    tm = pl._c_tmat

    def states(w):
        return rollout(prob.s0, (tm @ w).reshape(8, 2))

    def f(w):
        return prob.tracking_cost(states(w), (tm @ w).reshape(8, 2))

    def g(w):
        return prob.cbf_values(states(w)).ravel()

    def lag(w):
        return f(w) + y[lay.r_cbf.ravel()] @ g(w)

    w0 = np.linalg.solve(tm, u.ravel())
    eye, eps = np.eye(16), 1e-6
    grad = np.array([(f(w0 + eps * e) - f(w0 - eps * e)) / (2 * eps) for e in eye])
    np.testing.assert_allclose(pl._cq[:16], grad, atol=1e-4)
    A = pl._cA.copy()
    A.data = pl._cAx.copy()
    A = A.toarray()
    jac = np.array([(g(w0 + eps * e) - g(w0 - eps * e)) / (2 * eps) for e in eye]).T
    np.testing.assert_allclose(A[lay.r_cbf.ravel(), :16], jac, atol=1e-6)
    jv = np.array(
        [(states(w0 + eps * e)[1:, 3] - states(w0 - eps * e)[1:, 3]) / (2 * eps) for e in eye]
    ).T
    np.testing.assert_allclose(A[lay.r_v, :16], jv, atol=1e-6)
    P = pl._cP.copy()
    P.data = pl._cPx.copy()
    P = P.toarray()
    P = (np.triu(P) + np.triu(P, 1).T)[:16, :16]
    h = 1e-4
    fd = np.empty((16, 16))
    for i in range(16):
        for j in range(16):
            ei, ej = eye[i] * h, eye[j] * h
            fd[i, j] = (
                lag(w0 + ei + ej) - lag(w0 + ei - ej) - lag(w0 - ei + ej) + lag(w0 - ei - ej)
            ) / (4 * h * h)
    np.testing.assert_allclose(P, fd, atol=2e-3 * max(1.0, np.abs(fd).max()))


@pytest.mark.parametrize("form", ["condensed", "sparse"])
def test_both_qp_forms_pass_a_pedestrian(form) -> None:
    planner = StepPlanner(MpcConfig(qp_form=form))
    state = LipState(0.0, 0.0, 0.0, 0.5)
    goal = np.array([8.0, 0.0])
    ped = np.array([5.0, 0.15, -0.5, 0.0])
    for _ in range(15):
        res = planner.solve(state, _straight_path(state, goal), goal, ped[None])
        assert res.status in ("solved", "max_iter") and res.min_h >= -1e-6
        _check_bounds(res)
        state = advance(state, res.u_f[0], res.u_dth[0])
        ped[:2] += LIM.step_time * ped[2:]
    assert state.x > ped[0]


def test_a_plan_left_with_slack_is_re_solved_with_a_larger_penalty() -> None:
    """A plan that cuts into a disc although the problem is feasible: the penalty raise
    from it finds a plan that meets every CBF row, cheaper on the original objective."""
    planner = StepPlanner(CFG)
    state = LipState(0.0, 0.0, 0.0, 0.6 * LIM.v_sag_max)
    goal = np.array([6.0, 0.0])
    ped = np.array([[1.5, 0.0, 0.0, 0.0]])  # standing on the line, h(S_0) > 0
    prob = build_problem(state, _straight_path(state, goal), goal, ped, CFG, LIM)
    assert prob.h_values(prob.s0[None])[0].min() > 0.0
    u_f = float(steady_state_foot_placement(state.xdot, LIM))
    straight = np.column_stack([np.full(CFG.horizon, u_f), np.zeros(CFG.horizon)])  # into it
    s = rollout(prob.s0, straight)
    cost, g = planner._evaluate(prob, s, straight)
    slack = float(np.max(-g))
    assert slack > 10 * CFG.slack_tol
    first = planner._result(prob, s, straight, "slack", 1, 0, cost, slack)
    res = planner._raise_penalty(prob, first)
    assert res.status != "slack" and res.max_slack <= CFG.slack_tol
    assert res.cost < first.cost and res.min_h >= -1e-6
    _check_bounds(res)
