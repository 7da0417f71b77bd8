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


def planned_speed_errors(low, sagittal_lag: bool, steps: int = 16) -> list[float]:
    """|xdot walked - xdot_1 planned| at each touchdown of a straight walk whose path speed
    changes every 4 steps (0.6, 0.2, 0.675, 0.1 m/s), the robot stack on ``low``."""
    from crowdsim.robot_backends import RobotStack
    from robot.mpc import MpcConfig

    robot = RobotStack(low, MpcConfig(sagittal_lag=sagittal_lag))
    robot.reset(np.zeros(2), 0.0)
    speeds, x_path, planned, errors = (0.6, 0.2, 0.675, 0.1), 0.0, None, []
    for i in range(steps):
        if planned is not None:
            errors.append(abs(robot.low.lip_state().xdot - planned))
        v = np.array([speeds[(i + q) // 4 % 4] for q in range(1, 9)])
        path = np.column_stack([x_path + 0.4 * np.cumsum(v), np.zeros(8)])
        x_path += 0.4 * v[0]
        robot.begin_step(path, np.array([x_path + 30.0, 0.0]), np.zeros((0, 4)))
        planned = float(robot.last.mpc_states[1, 3])
        for _ in range(8):
            robot.advance(DEFAULT_LIMITS.step_time / 8, np.zeros((0, 4)))
        robot.end_step()
    return errors


def test_the_lag_model_brings_the_planned_speed_closer_to_what_mujoco_digit_walks() -> None:
    """MpcConfig(sagittal_lag=True) (robot/mpc/sagittal_lag.py, an option, off by default):
    MuJoCo Digit walks the planned end-of-step speed closer than with the paper's model (at 25
    steps: median 0.100 -> 0.044 m/s, benchmarks/lateral_tracking.py); the LIP stack keeps the
    paper's model and walks its plan exactly."""
    assert max(planned_speed_errors(LipLowLevel(DEFAULT_LIMITS), False)) < 1e-9
    lagged = planned_speed_errors(MujocoLowLevel(DEFAULT_LIMITS, seed=0), True)
    plain = planned_speed_errors(MujocoLowLevel(DEFAULT_LIMITS, seed=0), False)
    assert np.median(lagged) < 0.7 * np.median(plain)
    assert np.percentile(lagged, 90) < np.percentile(plain, 90)


def test_mujoco_digit_stepping_in_place_reports_no_sway_as_its_velocity() -> None:
    """Stepping in place, Digit's CoM sways sideways at up to about 0.4 m/s, alternating each
    step; the walking velocity the low level reports (what contacts are attributed with) is
    near zero, as the LIP low level's is; walking sideways, it is the drift."""
    low = MujocoLowLevel(DEFAULT_LIMITS, seed=0, n_slots=0)
    low.reset(np.zeros(2), 0.0)
    sway, reported = [], []
    for k in range(10):
        low.command(0.0, 0.0, 0.0, 0.0, 0.0)
        for _ in range(8):
            low.advance(DEFAULT_LIMITS.step_time / 8)
            if k >= 3:  # the first steps from standing still shift the weight
                sway.append(abs(low.sim.com_velocity()[1]))
                reported.append(np.hypot(*low.walking_velocity()))
        low.end_step()
    assert not low.fell
    assert max(sway) > 0.25  # the sway is there
    assert max(reported) < 0.05  # crowdsim.metrics.FAULT_SPEED: not moving into anyone


def _flow_reference(low: LipLowLevel) -> tuple[np.ndarray, np.ndarray, float]:
    """The LIP flow as robot.lip.continuous_lip gives it (the low level's formula, written
    with the library's arrays): what the low level's memoised flow must equal bit for bit."""
    import math

    from robot.lip import continuous_lip, wrap_angle

    s, lim = low.state, low.limits
    th = s.theta
    e = np.array([math.cos(th), math.sin(th)])
    if low._tau <= 0.0:
        return np.array([s.x, s.y]), s.xdot * e, th
    p, v = continuous_lip(-low._u_f, s.xdot, low._tau, lim)
    pos = np.array([s.x, s.y]) + (float(p) + low._u_f) * e
    vel = float(v) * e
    e_start, e_end = low._lat
    if e_start or e_end:
        w, t_step = lim.omega, lim.step_time
        y0 = (e_end - math.cosh(w * t_step) * e_start) / (w * math.sinh(w * t_step))
        py, vy = continuous_lip(y0, e_start, low._tau, lim)
        side = np.array([-e[1], e[0]])
        pos = pos + (float(py) - y0) * side
        vel = vel + float(vy) * side
    frac = low._tau / lim.step_time
    return pos, vel, wrap_angle(float(th + frac * low._u_dth))


def test_the_lip_flow_is_continuous_lip_bit_for_bit_and_its_memo_is_not_shared() -> None:
    rng = np.random.default_rng(4)
    low = LipLowLevel()
    low.reset(rng.normal(size=2), float(rng.uniform(-3, 3)))
    checked = 0
    for step in range(60):
        low.command(rng.uniform(-0.3, 0.1), rng.uniform(-0.2, 0.2), 0.5, 0.0,
                    rng.uniform(-0.2, 0.2) if step % 3 else 0.0)  # fmt: skip
        for sub in range(8):
            if step % 7 == 3 and sub == 5:  # an obstacle stops the CoM mid-step
                low.block(low.com() + 0.01)
            low.advance(0.05)
            want = _flow_reference(low)
            for _ in range(2):  # asked again within the substep: the memo, the same bits
                pos, vel, th = low.position_velocity()
                assert pos.tobytes() == want[0].tobytes() and vel.tobytes() == want[1].tobytes()
                assert th == want[2]
                pos += 1.0  # a caller's change to its copy leaves the low level's alone
                checked += 1
        low.end_step()
    assert checked == 60 * 8 * 2
