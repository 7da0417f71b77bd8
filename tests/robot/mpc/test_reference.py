"""The CasADi + IPOPT reference on the region's program: the lateral bound g(kappa xdot_q) held
exactly, and the SQP (both back ends) at IPOPT's cost on the same problems, lateral
velocities already commanded included."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from robot.limits import REGION as MEASURED_REGION
from robot.lip import LipState
from robot.mpc import MpcConfig, StepPlanner, build_problem
from robot.mpc.lateral import KAPPA, lateral_array
from robot.mpc.qp import QP_BACKENDS

CFG = MpcConfig()
# The region of the held and stepped trials (up to 1.3 m/s), without the change rows of
# commands that change every step: the SQP linearises those at the iterate's speed (no
# speed coupling) and ends above IPOPT on such problems (0.2-0.6 m/s: median +0.8%, 3 of 10
# above 2%, at most +10%; docs/digit.md), so the gap test takes the program both solve alike.
REGION = replace(MEASURED_REGION, v_sag_max=1.3, dth_change_bound=None, v_lat_change_bound=None)


def _instances(n: int, seed: int, limits=REGION):
    """Problems at speeds where the region's turn and lateral bounds fall (0.5-1.2 m/s, for
    ``limits`` up to its top speed), a goal off the heading, one pedestrian near the path,
    lateral velocities in g."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        v = rng.uniform(0.5, min(1.2, limits.v_sag_max - 0.05))
        state = LipState(0.0, 0.0, rng.uniform(-0.2, 0.2), v)
        goal = np.array([rng.uniform(4.0, 7.0), rng.uniform(-2.5, 2.5)])
        d = goal / np.hypot(*goal)
        path = d * (v * limits.step_time * np.arange(1, CFG.horizon + 1))[:, None]
        peds = np.array([[rng.uniform(2.0, 3.5), rng.uniform(-1.0, 1.0), -0.3, 0.0]])
        g = float(limits.v_lat_limit(v))
        lateral = (rng.uniform(-g, g), rng.uniform(-g, g))
        yield build_problem(state, path, goal, peds, CFG, limits, lateral=lateral)


def _with_turn(lat: np.ndarray, turn: float) -> np.ndarray:
    """A lateral array with another heading change commanded last (rate_rows.last_turn)."""
    from robot.mpc.rate_rows import rate_start

    out = lat.copy()
    out[rate_start(out)] = turn
    return out


def test_ipopt_holds_the_lateral_bound_of_the_speed() -> None:
    pytest.importorskip("casadi")
    from robot.mpc.reference import LATERAL_SMOOTHING, IpoptStepPlanner

    ipopt = IpoptStepPlanner(CFG, REGION)
    for prob in _instances(6, seed=3):
        ref = ipopt.solve(prob)
        assert ref.success, ref.status
        kappa = lateral_array(REGION)[KAPPA]
        g = REGION.v_lat_limit(kappa * ref.states[1:-1, 3])
        # (the reference rounds g's kinks from outside, by at most 2.25 x width / 2)
        assert np.all(np.abs(ref.inputs[1:, 2]) <= g + 1.2 * LATERAL_SMOOTHING)
        assert ref.inputs[0, 2] == pytest.approx(prob.lateral[1])


def test_rounded_bounds_lie_above_the_bounds_and_only_near_their_kinks() -> None:
    """The reference's rounded change and lateral bounds (REGION's, as IPOPT imposes them; the
    change bounds the planner's convex minorants, rate_rows.change_knots): never below the
    bound, above it by at most |slope change| x width / 2 near a kink, and the bound itself
    away from the kinks.  The earlier rounding raised everything beyond each downward kink:
    REGION's heading-change bound was 0.055 rad at 1 m/s (bound 0.03)."""
    ca = pytest.importorskip("casadi")
    from robot.mpc.rate_rows import change_knots
    from robot.mpc.reference import LATERAL_SMOOTHING, _change_bounds, _lateral_bound

    kappa = lateral_array(MEASURED_REGION)[KAPPA]
    x = ca.SX.sym("x")
    r_dth, r_lat = _change_bounds(MEASURED_REGION)
    rounded = ca.Function("b", [x], [r_dth(x), r_lat(x), _lateral_bound(MEASURED_REGION)(x)])
    xdot = np.linspace(-0.2, 1.6, 3601)
    got = np.array([np.array(rounded(v)).ravel() for v in xdot])
    mean = kappa * xdot
    knots, c_dth, c_lat = change_knots(MEASURED_REGION)
    exact = np.column_stack([np.interp(mean, knots, c_dth), np.interp(mean, knots, c_lat),
                             MEASURED_REGION.v_lat_limit(mean)])  # fmt: skip
    assert np.all(got >= exact - 1e-12)
    near = np.min(np.abs(mean[:, None] - knots[None, :]), axis=1) < 20 * LATERAL_SMOOTHING
    slopes = np.diff(c_dth) / np.diff(knots)
    assert np.all(got[:, :2] - exact[:, :2] <= np.abs(slopes).max() * LATERAL_SMOOTHING)
    assert np.all(got[~near, :2] - exact[~near, :2] < 1e-3)
    assert got[np.argmin(np.abs(xdot - 1.0)), 0] == pytest.approx(0.03, abs=1e-3)


@pytest.mark.parametrize("qp_solver", list(QP_BACKENDS))
def test_sqp_matches_ipopt_on_region_problems(qp_solver: str) -> None:
    """Both solvers find local optima of a non-convex program (either can be the better one
    on a problem: measured -13% .. +6.9% on single instances, one DAQP plan of the ten left
    with slack 0.0023 where IPOPT found none), so the gaps are judged as a set: the median
    near zero, most within 2%, at most one plan with slack."""
    pytest.importorskip("casadi")
    from robot.mpc.reference import IpoptStepPlanner

    ipopt = IpoptStepPlanner(CFG, REGION)
    planner = StepPlanner(MpcConfig(qp_solver=qp_solver), REGION)
    gaps, slack = [], 0
    for prob in _instances(10, seed=5):
        planner.reset()
        res = planner.plan_problem(prob, prob.u_ref)
        ref = ipopt.solve(prob, prob.u_ref)
        assert ref.success and ref.slack.max(initial=0.0) <= 1e-6, ref.status  # feasible
        slack += res.max_slack > CFG.slack_tol
        gaps.append((res.cost - ref.cost) / max(abs(ref.cost), 1.0))
    gaps = np.array(gaps)
    assert abs(np.median(gaps)) <= 0.005 and np.sum(gaps > 0.02) <= 1, gaps
    assert slack <= 1


@pytest.mark.parametrize("qp_solver", list(QP_BACKENDS))
def test_sqp_matches_ipopt_with_the_change_rows(qp_solver: str) -> None:
    """The measured region with its change rows (their bound a convex minorant with a speed
    term in every QP, robot/mpc/rate_rows.py): the SQP is not above IPOPT's optimum.  With
    the bound taken at the iterate's speed and no speed term, 9-11 of 20 such problems were
    more than 2% above IPOPT (at most +113%); now 1-2 (at most +3.7%), and where they differ
    most the SQP is the lower one (IPOPT started from the SQP's plan stays there: separate
    local minima)."""
    pytest.importorskip("casadi")
    from robot.mpc.reference import IpoptStepPlanner

    ipopt = IpoptStepPlanner(CFG, MEASURED_REGION)
    planner = StepPlanner(MpcConfig(qp_solver=qp_solver), MEASURED_REGION)
    rng = np.random.default_rng(7)
    gaps, slack = [], 0
    for prob in _instances(10, seed=6, limits=MEASURED_REGION):
        prob = replace(prob, lateral=_with_turn(prob.lateral, rng.uniform(-0.05, 0.05)))
        planner.reset()
        res = planner.plan_problem(prob, prob.u_ref)
        ref = ipopt.solve(prob, prob.u_ref)
        assert ref.success, ref.status
        slack += res.max_slack > CFG.slack_tol
        gaps.append((res.cost - ref.cost) / max(abs(ref.cost), 1.0))
    gaps = np.array(gaps)
    assert np.median(gaps) <= 0.005 and np.sum(gaps > 0.02) <= 1 and gaps.max() < 0.1, gaps
    assert slack == 0
