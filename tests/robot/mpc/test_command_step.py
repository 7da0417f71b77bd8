"""MpcConfig.sagittal_step: the speed a plan commands stays within what the walker takes.

MuJoCo Digit's walker accepts a new mean-speed command at most WalkerParams.max_speed_step from
the one before (robot/walker.py); the LIP's foot and CoM bounds let a plan brake from 0.6 to
-0.1 m/s in one step, and the planner planned on from a brake that was never walked
(corridor_sf, docs/scenarios.md session 13).  The commanded end-of-step speed (xdot_1; with the
sagittal lag xdot_2) stays within ``sagittal_step / kappa`` of the command sent last."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robot.gait import WalkerParams
from robot.limits import REGION
from robot.lip import LipState
from robot.mpc import MpcConfig, StepPlanner

STACK = {"n_pedestrians": 12, "cbf_range": 3.0, "cbf_radius": 0.7}
HALF = 0.5 * REGION.omega * REGION.step_time
DV = MpcConfig().sagittal_step * HALF / math.tanh(HALF)  # end-of-step m/s


def _plan(last: float | None, xdot: float = 0.6, person: bool = True, **settings):  # noqa: ANN003, ANN202
    """Digit walks ``xdot`` after commanding ``last``; someone stands 1 m ahead, just off its
    path (the plan needs slack) or nobody is near."""
    planner = StepPlanner(MpcConfig.from_settings({**STACK, **settings}), REGION)
    planner.sagittal = last
    state = LipState(0.0, 0.0, 0.0, xdot)
    path = np.column_stack([0.25 * np.arange(1, 9), np.zeros(8)])
    peds = np.array([[1.0, 0.05, -0.3, 0.0]]) if person else np.zeros((0, 4))
    return planner.solve(state, path, np.array([6.0, 0.0]), peds)


def test_the_default_is_what_the_walker_takes() -> None:
    assert MpcConfig().sagittal_step == WalkerParams().max_speed_step


@pytest.mark.parametrize("form", [{}, {"qp_form": "sparse", "lateral": False},
                                  {"qp_solver": "osqp"}])  # fmt: skip
def test_a_brake_for_someone_ahead_stays_within_the_walkers_step(form: dict) -> None:
    res = _plan(1.07, **form)
    assert res.status == "slack"  # the slowed re-plan (top 0.34 m/s) wants a deeper brake
    assert res.v_sag_cmd == pytest.approx(1.07 - DV, abs=1e-6)  # as deep as the walker takes
    assert np.all(res.states[2:, 3] <= MpcConfig().slack_speed + 1e-7)  # then slow
    free = _plan(1.07, sagittal_step=None, **form)
    assert free.v_sag_cmd < 0.0  # without the bound: a brake to walking backwards


def test_speeding_up_is_bounded_too_and_nothing_else_moves() -> None:
    res = _plan(0.2, xdot=0.25, person=False)
    assert res.v_sag_cmd <= 0.2 + DV + 1e-7
    assert res.v_sag_cmd > 0.2 + DV - 0.05  # it speeds up as far as it may
    free = _plan(0.2, xdot=0.25, person=False, sagittal_step=None)
    assert free.v_sag_cmd > 0.2 + DV + 0.1
    # no command sent yet (a reset): no bound
    first = _plan(None, xdot=0.25, person=False)
    assert first.v_sag_cmd == pytest.approx(free.v_sag_cmd, abs=1e-9)


def test_with_the_lag_the_command_sent_is_bounded() -> None:
    res = _plan(1.07, sagittal_lag=True)
    assert res.states[1, 3] == pytest.approx(1.07, abs=1e-6)  # xdot_1: already commanded
    assert res.v_sag_cmd >= 1.07 - DV - 1e-7  # xdot_2, the command now


def test_config_rejects_a_bad_step() -> None:
    with pytest.raises(ValueError):
        MpcConfig(sagittal_step=0.0)
