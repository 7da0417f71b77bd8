"""MpcConfig.change_rows: the limits' change bounds (robot/mpc/rate_rows.py) always, or only in
a step whose plan without them needs CBF slack ("slack": that step is re-planned with them)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from robot.limits import MEASURED, REGION
from robot.lip import LipState
from robot.mpc import MpcConfig, StepPlanner

# the measured box with the region's change bounds (the scenario key
# robots.N.mpc.limits.change_bounds: region)
BOX = replace(
    MEASURED, dth_change_bound=REGION.dth_change_bound, v_lat_change_bound=REGION.v_lat_change_bound
)
STATE = LipState(0.0, 0.0, 0.0, 0.6)
PATH = np.column_stack([0.24 * np.arange(1, 9), np.zeros(8)])
GOAL = np.array([5.0, 0.0])


def _plan(limits, mode: str, peds: np.ndarray):  # noqa: ANN202 - MpcResult
    """The change bounds alone: no slowed re-plan in slack (tests/robot/mpc/test_slack_speed.py)."""
    cfg = MpcConfig(change_rows=mode, slack_speed=None)
    return StepPlanner(cfg, limits).solve(STATE, PATH, GOAL, peds)


def test_in_slack_the_commands_change_by_at_most_the_bound() -> None:
    """Someone walking at Digit inside the barrier's disc: the box alone plans bang-bang
    (the first turn at -dth_max, the next at +dth_max); with change_rows "slack" the plan is
    re-planned with the change bounds (0.13 rad and m/s per step at 0.6 m/s, the turn
    against the one commanded last, 0)."""
    peds = np.array([[0.8, 0.15, -0.6, 0.0]])
    free = _plan(MEASURED, "always", peds)
    assert free.status == "slack"
    assert abs(free.u_dth[1] - free.u_dth[0]) > 0.4  # a reversal at the bounds
    res = _plan(BOX, "slack", peds)
    assert res.status == "slack"
    r = float(REGION.dth_change_limit(0.6))
    assert abs(res.dth_cmd) <= r + 1e-7
    assert np.all(np.abs(np.diff(res.u_dth[:2])) <= r + 1e-7)
    assert abs(res.u_lat[1] - res.u_lat[0]) <= float(REGION.v_lat_change_limit(0.6)) + 1e-7


def test_without_slack_the_change_bounds_do_not_hold() -> None:
    """A person standing off the path, no slack: the plan is the box's (the rows are in the
    layout with free bounds), while "always" holds the bounds and changes the plan."""
    peds = np.array([[0.9, -0.3, 0.0, 0.0]])
    free = _plan(MEASURED, "always", peds)
    res = _plan(BOX, "slack", peds)
    assert free.status != "slack" and res.status != "slack"
    assert abs(res.v_lat_cmd - free.v_lat_cmd) < 1e-6 and abs(res.dth_cmd - free.dth_cmd) < 1e-6
    assert abs(res.v_lat_cmd) > float(REGION.v_lat_change_limit(0.6)) + 0.05
    held = _plan(BOX, "always", peds)  # held at every step: another plan
    assert abs(held.v_lat_cmd - free.v_lat_cmd) > 0.05


def test_change_rows_is_checked() -> None:
    with pytest.raises(ValueError, match="MpcConfig.change_rows"):
        MpcConfig(change_rows="sometimes")


def test_a_slowed_replan_stays_below_the_slack_speed_and_within_the_wider_bounds() -> None:
    """MpcConfig.slack_speed: the re-plan of a slack step walks at most that fast, where the
    region's change bounds are 0.3 per step (below 0.3 m/s mean speed), not 0.13; outside
    slack the plan is the box's."""
    peds = np.array([[0.8, 0.15, -0.6, 0.0]])
    cfg = MpcConfig(change_rows="slack", slack_speed=0.34)
    res = StepPlanner(cfg, BOX).solve(STATE, PATH, GOAL, peds)
    assert res.status == "slack"
    assert np.all(res.states[1:, 3] <= 0.34 + 1e-7)
    assert abs(res.dth_cmd) <= 0.3 + 1e-7
    assert np.all(np.abs(np.diff(res.u_lat)) <= 0.3 + 1e-7)
    calm = np.zeros((0, 4))
    free = _plan(MEASURED, "always", calm)
    same = StepPlanner(cfg, BOX).solve(STATE, PATH, GOAL, calm)
    assert abs(same.v_sag_cmd - free.v_sag_cmd) < 1e-6 and same.v_sag_cmd > 0.34


def test_slack_speed_is_checked() -> None:
    with pytest.raises(ValueError, match="MpcConfig.slack_speed"):
        MpcConfig(slack_speed=0.0)
