"""The step planner (robot/mpc/planner.py): steady state, bounds, CBF in closed loop, IPOPT
agreement."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robot.limits import DEFAULT_LIMITS
from robot.lip import LipState, steady_state_foot_placement, steady_step_length
from robot.mpc import MpcConfig, StepPlanner, apply_first_step, build_problem
from robot.mpc.qp import QP_BACKENDS

LIM = DEFAULT_LIMITS
CFG = MpcConfig()
SOLVERS = sorted(QP_BACKENDS)  # every QP back end passes the closed-loop and accuracy tests
NO_PEDS = np.zeros((0, 4))


@pytest.fixture(scope="module")
def planner() -> StepPlanner:
    return StepPlanner(CFG)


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


def test_closed_loop_from_rest_reaches_the_path_speed(planner, check_bounds) -> None:
    planner.reset()
    v = 0.8 * LIM.v_sag_max  # 0.8 m/s with the published envelope
    step = float(steady_step_length(v))
    state = LipState(0.0, 0.0, 0.0, 0.0)
    for _ in range(15):
        path = np.column_stack([state.x + step * np.arange(1, 9), np.zeros(8)])
        res = planner.solve(state, path, path[-1] + [5.0, 0.0], NO_PEDS)
        check_bounds(res)
        nxt = apply_first_step(state, res)
        assert np.all(np.abs(res.u_lat) < 0.02)  # no reason to step sideways here
        # the plan's predicted next state is what the step map gives
        np.testing.assert_allclose(nxt.as_array(), res.states[1], atol=1e-12)
        state = nxt
    assert state.xdot == pytest.approx(v, abs=0.05)
    assert abs(state.y) < 1e-4 and abs(state.theta) < 1e-4


def test_turning_path_changes_heading_within_bounds(planner, straight_path, check_bounds) -> None:
    planner.reset()
    state = LipState(0.0, 0.0, 0.0, 0.5)
    goal = np.array([0.0, 4.0])  # 90 degrees to the left
    for _ in range(12):
        res = planner.solve(state, straight_path(state, goal), goal, NO_PEDS)
        check_bounds(res)
        state = apply_first_step(state, res)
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
def test_bounds_hold_on_random_problems(
    planner, v0, th0, speed, turn, seed, n_peds, check_bounds
) -> None:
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
    check_bounds(res)
    assert math.isfinite(res.v_sag_cmd) and math.isfinite(res.dth_cmd)
    assert res.v_sag_cmd == res.states[1, 3] and res.dth_cmd == res.u_dth[0]


@pytest.mark.parametrize("qp_solver", SOLVERS)
@pytest.mark.parametrize(
    "ped0", [[6.0, 0.1, -0.6, 0.0], [7.0, -0.05, -1.0, 0.0], [4.0, 0.3, -0.4, 0.0]]
)
def test_closed_loop_head_on_encounter_keeps_h_nonnegative(
    ped0, qp_solver, straight_path
) -> None:
    # the LIP's own bounds: without the walker's per-step speed change (MpcConfig.sagittal_step)
    # the encounters are feasible for them
    planner = StepPlanner(MpcConfig(qp_solver=qp_solver, sagittal_step=None))
    state = LipState(0.0, 0.0, 0.0, 0.5)
    goal = np.array([10.0, 0.0])
    ped = np.array(ped0)
    ped[2:] *= LIM.v_sag_max  # walking speeds relative to the envelope (as given: published)
    hs = []
    for _ in range(20):
        res = planner.solve(state, straight_path(state, goal), goal, ped[None])
        assert res.status in ("solved", "max_iter")  # feasible encounters: no slack needed
        assert res.min_h >= -1e-6
        state = apply_first_step(state, res)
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


def test_k_closest_pedestrians_are_used(straight_path) -> None:
    state = LipState(0.0, 0.0, 0.0, 0.5)
    path = straight_path(state, np.array([5.0, 0.0]))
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


@pytest.mark.parametrize("qp_solver", SOLVERS)
def test_matches_ipopt_on_random_instances(qp_solver, straight_path, check_bounds) -> None:
    pytest.importorskip("casadi")
    from robot.mpc.reference import IpoptStepPlanner

    ipopt = IpoptStepPlanner(CFG)
    # OSQP (ADMM, inexact QPs) needs more SQP iterations on the region's program: with the
    # default 10, one of these 20 stopped 2.5% above IPOPT (27.47 with 20, IPOPT 27.43)
    iters = {"osqp": 20}.get(qp_solver, CFG.max_iter)
    planner = StepPlanner(MpcConfig(qp_solver=qp_solver, max_iter=iters))
    rng = np.random.default_rng(7)
    gaps = []
    for _ in range(20):
        state = LipState(0.0, 0.0, rng.uniform(-0.3, 0.3), rng.uniform(0.0, 0.8) * LIM.v_sag_max)
        goal = np.array([rng.uniform(3, 6), rng.uniform(-2, 2)])
        path = straight_path(state, goal, rng.uniform(0.3, 1.0) * LIM.v_sag_max)
        n = rng.integers(0, 4)
        peds = np.column_stack(
            [rng.uniform(1.0, 4.0, n), rng.uniform(-1.5, 1.5, n), rng.uniform(-0.5, 0.5, (n, 2))]
        )
        # keep the start outside every pedestrian's disc (h(S_0) >= 0, as in the paper)
        keep = np.hypot(peds[:, 0], peds[:, 1]) > 1.5 * CFG.radius
        prob = build_problem(state, path, goal, peds[keep], CFG)
        # unrelated problems: no warm start from the last one (with the region's speeds, an
        # OSQP SQP warm-started from an unrelated plan hit max_iter 7% above IPOPT once)
        planner.reset()
        res = planner.plan_problem(prob, prob.u_ref)
        ref = ipopt.solve(prob, prob.u_ref)
        assert ref.success
        check_bounds(res)
        gaps.append((res.cost - ref.cost) / max(abs(ref.cost), 1.0))
    assert max(gaps) <= 0.02, gaps


def test_non_finite_inputs_never_raise_or_give_nan(planner, straight_path) -> None:
    planner.reset()
    state = LipState(0.0, 0.0, 0.0, 0.5)
    path = straight_path(state, np.array([4.0, 0.0]))
    peds = np.array([[2.0, 0.5, np.nan, 0.0], [3.0, -0.5, 0.0, 0.0]])
    res = planner.solve(state, path, np.array([np.inf, 0.0]), peds)
    assert res.status != "safe_stop" and np.all(np.isfinite(res.states))
    assert res.pedestrians.tolist() == [0]  # the NaN row was dropped (index among finite rows)
    bad = planner.solve(LipState(np.nan, 0.0, 0.0, 0.5), path, np.array([4.0, 0.0]), peds)
    assert bad.status == "safe_stop" and np.all(np.isfinite(bad.u_f))
    short = planner.solve(state, path[:3], np.array([4.0, 0.0]), np.zeros((0, 4)))
    assert short.u_f.shape == (CFG.horizon,)


def test_rti_mode_solves_one_qp_per_call(straight_path, check_bounds) -> None:
    planner = StepPlanner(MpcConfig(rti=True))
    state = LipState(0.0, 0.0, 0.0, 0.5)
    goal = np.array([6.0, 0.0])
    ped = np.array([[5.0, 0.4, -0.5, 0.0]])
    for _ in range(8):
        res = planner.solve(state, straight_path(state, goal), goal, ped)
        assert res.iterations == 1
        check_bounds(res)
        state = apply_first_step(state, res)
        ped[:, :2] += LIM.step_time * ped[:, 2:]


@pytest.mark.parametrize("qp_solver", SOLVERS)
def test_deterministic_and_reset(qp_solver, capfd, straight_path) -> None:
    planner = StepPlanner(MpcConfig(qp_solver=qp_solver))
    state = LipState(0.0, 0.0, 0.0, 0.5)
    path = straight_path(state, np.array([4.0, 0.0]))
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


@pytest.mark.parametrize("qp_solver", SOLVERS)
@pytest.mark.parametrize("form", ["condensed", "sparse"])
def test_both_qp_forms_pass_a_pedestrian(form, qp_solver, straight_path, check_bounds) -> None:
    # the LIP's own bounds (as the head-on encounters above)
    planner = StepPlanner(MpcConfig(qp_form=form, qp_solver=qp_solver, sagittal_step=None))
    state = LipState(0.0, 0.0, 0.0, 0.5)
    goal = np.array([8.0, 0.0])
    ped = np.array([5.0, 0.15, -0.5, 0.0])
    for _ in range(15):
        res = planner.solve(state, straight_path(state, goal), goal, ped[None])
        assert res.status in ("solved", "max_iter") and res.min_h >= -1e-6
        check_bounds(res)
        state = apply_first_step(state, res)
        ped[:2] += LIM.step_time * ped[2:]
    assert state.x > ped[0]


