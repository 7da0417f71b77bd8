"""The low levels under the robot stack: when a commanded speed shows in the walk."""

from __future__ import annotations

import numpy as np

from crowdsim.low_levels import LipLowLevel, MujocoLowLevel
from robot.limits import DEFAULT_LIMITS


def touchdown_speeds(low, commands: list[float]) -> list[float]:
    """The sagittal CoM velocity at each touchdown (before each command)."""
    low.reset(np.zeros(2), 0.0)
    speeds = []
    for v in commands:
        speeds.append(low.lip_state().xdot)
        low.command(0.0, 0.0, v, 0.0, 0.0)
        for _ in range(8):
            low.advance(DEFAULT_LIMITS.step_time / 8)
        low.end_step()
    speeds.append(low.lip_state().xdot)
    return speeds


def test_mujoco_digit_reaches_a_commanded_speed_one_step_late() -> None:
    """A stop commanded at touchdown k: the speed at k + 1 is still the old one, at k + 2 it
    has dropped (the walker aims each step's foot at the end of the next step, robot/alip.py),
    while the MPC's LIP model has the new speed at k + 1 (docs/scenarios.md, issue 14's third
    round: sending the MPC's speed of the step after next instead made the demo worse)."""
    k = 12
    stop_at_k = [0.3] * 4 + [0.6] * 8 + [0.0, 0.0]
    v = touchdown_speeds(MujocoLowLevel(DEFAULT_LIMITS, seed=0), stop_at_k)
    assert v[k] > 0.55 and v[k + 1] > 0.55  # the stop has not started at k + 1
    assert v[k + 2] < 0.45


def test_the_lip_low_level_has_the_commanded_speed_at_the_next_touchdown() -> None:
    from robot.lip import advance

    low = LipLowLevel(DEFAULT_LIMITS)
    low.reset(np.zeros(2), 0.0)
    expected = advance(low.lip_state(), 0.05, 0.0, DEFAULT_LIMITS).xdot
    low.command(0.05, 0.0, expected, 0.0, 0.0)
    for _ in range(8):
        low.advance(DEFAULT_LIMITS.step_time / 8)
    low.end_step()
    assert low.lip_state().xdot == expected
