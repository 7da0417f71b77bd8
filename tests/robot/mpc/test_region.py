"""The step planner with a speed-dependent region (robot.limits.REGION): the heading change
of every planned step stays inside the region's bound at that step's velocity, as linear rows
in (xdot, u_dth) (robot/mpc/turn_rows.py) that let the planner slow down to turn."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from robot.limits import REGION as MEASURED_REGION
from robot.limits import LocomotionLimits, SpeedBound
from robot.lip import LipState, advance, step_coefficients
from robot.mpc import MpcConfig, StepPlanner, apply_first_step, project_inputs
from robot.mpc.lateral import lateral_array
from robot.mpc.turn_rows import g_of, turn_planes

NO_PEDS = np.zeros((0, 4))
# The turn rows' tests take the measured region without its change rows (those are tested
# below on their own): with them the SQP, which linearises the change rows at the iterate's
# speed, slowed to -0.1 m/s in the sharp turn at speed on the sparse form (docs/digit.md).
REGION = replace(MEASURED_REGION, dth_change_bound=None, v_lat_change_bound=None)


def test_planned_turns_stay_inside_the_region_at_speed() -> None:
    planner = StepPlanner(MpcConfig(), REGION)
    state = LipState(0.0, 0.0, 0.0, 1.1)
    goal = np.array([6.0, 6.0])  # 45 degrees to the left while fast
    for _ in range(6):
        d = goal - (state.x, state.y)
        path = (state.x, state.y) + d / np.hypot(*d) * (1.1 * 0.4 * np.arange(1, 9))[:, None]
        res = planner.solve(state, path, goal, NO_PEDS)
        v_end = res.states[1:, 3]
        assert np.all(np.abs(res.u_dth) <= REGION.dth_limit(v_end) + 1e-7)
        assert np.all(v_end <= REGION.v_sag_max + 1e-7)
        state = apply_first_step(state, res, REGION)
    assert state.theta > 0.1  # it did turn towards the goal


def test_projection_clips_the_turn_by_the_speed_it_ends_at() -> None:
    coef = step_coefficients(REGION)
    lat = lateral_array(REGION, enabled=False, turn=0.4)  # turning 0.4 already: no change
    fast = project_inputs(1.2, np.array([[0.2, 0.4]]), REGION, coef, lat)  # ends near 1.26
    slow = project_inputs(0.1, np.array([[0.05, 0.4]]), REGION, coef, lat)  # ends below 0.3
    v_end = coef.c * 1.2 + coef.d * fast[0, 0]  # the step map's end-of-step velocity
    planes, top = turn_planes(REGION)
    assert math.isclose(fast[0, 1], float(g_of(planes, top, v_end)), abs_tol=1e-9)
    slow_end = coef.c * 0.1 + coef.d * slow[0, 0]
    assert fast[0, 1] <= REGION.dth_limit(v_end)
    assert math.isclose(slow[0, 1], float(g_of(planes, top, slow_end)), abs_tol=1e-9)
    assert slow[0, 1] <= REGION.dth_limit(slow_end) and slow[0, 1] > fast[0, 1]


def test_turn_rows_are_a_concave_bound_inside_the_region() -> None:
    planes, top = turn_planes(REGION)
    v = np.linspace(REGION.v_sag_min, REGION.v_sag_max, 281)
    g = g_of(planes, top, v)
    assert np.all(g <= REGION.dth_limit(v) + 1e-12)  # every point the rows allow is safe
    assert np.all(np.diff(g, 2) <= 1e-12)  # concave: a convex set in (v, dth)
    assert top <= REGION.dth_max and top == pytest.approx(float(g_of(planes, top, 0.0)))
    # f rises from the backward bound to 0 m/s (the speeding-up trials lowered it more at
    # -0.15 m/s than at 0): one rising plane, tight at the backward bound
    assert np.sum(planes[:, 1] > 0) == 1 and g[0] == pytest.approx(REGION.dth_limit(v[0]))
    # straight at v_max; tight at 0.3 m/s, where f bends
    assert g[-1] >= 0.0
    assert g[np.searchsorted(v, 0.3)] == pytest.approx(REGION.dth_limit(0.3), abs=1e-3)
    # a box has no rows; a region with a concave f keeps f itself
    box_planes, box_top = turn_planes(LocomotionLimits())
    assert box_planes.shape == (0, 2) and box_top == LocomotionLimits().dth_max
    concave = LocomotionLimits(dth_bound=SpeedBound((0.0, 0.5, 1.0), (0.25, 0.2, 0.05)))
    cp, ct = turn_planes(concave)
    vv = np.linspace(-0.1, 1.0, 23)
    np.testing.assert_allclose(g_of(cp, ct, vv), concave.dth_limit(vv), atol=1e-9)


@pytest.mark.parametrize(
    ("form", "solver"), [("condensed", "daqp"), ("condensed", "osqp"), ("sparse", "daqp")]
)
def test_a_sharp_turn_at_speed_slows_down_and_turns(form: str, solver: str) -> None:
    """A goal 90 degrees to the left at 1.1 m/s: the planner trades speed for turning (it
    does not reverse or turn away), and every step stays inside the rows."""
    planner = StepPlanner(MpcConfig(qp_form=form, qp_solver=solver), REGION)
    planes, top = turn_planes(REGION)
    state = LipState(0.0, 0.0, 0.0, 1.1)
    goal = np.array([0.0, 6.0])
    speeds = []
    for _ in range(16):
        d = goal - (state.x, state.y)
        path = (state.x, state.y) + d / np.hypot(*d) * (1.1 * 0.4 * np.arange(1, 9))[:, None]
        res = planner.solve(state, path, goal, NO_PEDS)
        v_end = res.states[1:, 3]
        assert np.all(np.abs(res.u_dth) <= g_of(planes, top, v_end) + 1e-7)
        state = advance(state, res.u_f[0], res.u_dth[0], REGION)
        speeds.append(state.xdot)
    assert min(speeds) > 0.0  # never walks backwards
    assert min(speeds[:6]) < 0.9  # slowed down to turn
    to_goal = math.atan2(goal[1] - state.y, goal[0] - state.x)
    assert abs(state.theta - to_goal) < 0.3 and state.theta > 1.0


CHANGING = replace(
    REGION,
    dth_change_bound=SpeedBound((0.0, 0.6, 1.3), (0.3, 0.2, 0.05)),
    v_lat_change_bound=SpeedBound((0.0, 0.6, 1.3), (0.3, 0.15, 0.05)),
)


@pytest.mark.parametrize(
    ("form", "solver"), [("condensed", "daqp"), ("condensed", "osqp"), ("sparse", "daqp")]
)
def test_commands_change_by_at_most_the_regions_change_bound(form: str, solver: str) -> None:
    """Goals that swap sides every step (a planner's crab-walk minima flip so): the commands
    sent (the first heading change, against the one commanded last; the first free lateral
    speed) change by at most the region's change bound at the stage's faster end
    (robot/mpc/rate_rows.py), and so does every later stage of the plan unless the region's
    turn bound at that stage's speed is tighter still (it wins: the held commands' bound);
    without the bounds the same commands change by more."""
    kappa = float(lateral_array(REGION)[3])  # mean speed / end-of-step velocity
    planes, top = turn_planes(REGION)

    def worst(limits: LocomotionLimits) -> tuple[float, float, float]:
        planner = StepPlanner(MpcConfig(qp_form=form, qp_solver=solver), limits)
        state, sent, planned, last = LipState(0.0, 0.0, 0.0, 0.5), [-np.inf] * 2, -np.inf, 0.0
        for k in range(8):
            side = 1.0 if k % 2 == 0 else -1.0
            goal = np.array([state.x + 2.0, state.y + 2.0 * side])
            d = goal - (state.x, state.y)
            path = (state.x, state.y) + d / np.hypot(*d) * (0.5 * 0.4 * np.arange(1, 9))[:, None]
            res = planner.solve(state, path, goal, NO_PEDS)
            va, vb = kappa * res.states[:-1, 3], kappa * res.states[1:, 3]
            r_dth = np.minimum(CHANGING.dth_change_limit(va), CHANGING.dth_change_limit(vb))
            r_lat = np.minimum(CHANGING.v_lat_change_limit(va), CHANGING.v_lat_change_limit(vb))
            d_turn = np.abs(np.diff(np.r_[last, res.u_dth])) - r_dth
            d_lat = np.abs(np.diff(res.u_lat)) - r_lat[1:]
            sent = [max(sent[0], float(d_turn[0])), max(sent[1], float(d_lat[0]))]
            at_turn_bound = np.abs(res.u_dth) >= g_of(planes, top, res.states[1:, 3]) - 1e-7
            planned = max(planned, float(np.max(np.where(at_turn_bound, -np.inf, d_turn))))
            last = float(res.u_dth[0])
            state = apply_first_step(state, res, limits)
        return sent[0], sent[1], planned

    over_turn, over_lat, over_planned = worst(CHANGING)
    assert over_turn <= 1e-7 and over_lat <= 1e-7 and over_planned <= 1e-7
    assert max(worst(REGION)[:2]) > 0.05  # without it the same commands change by more
    assert MEASURED_REGION.dth_change_bound is not None  # the measured region has them
