"""LIP step map against a numerical integration of the continuous LIP; ALIP closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from robot.limits import DEFAULT_LIMITS, GRAVITY
from robot.lip import (
    LipState,
    advance,
    alip_lateral_momentum_target,
    alip_next_com_offset,
    alip_predict_momentum,
    alip_sagittal_momentum_target,
    com_offset_end,
    continuous_lip,
    mean_to_end_velocity,
    rollout,
    sagittal_step,
    steady_state_foot_placement,
    steady_step_length,
    step_coefficients,
    step_states,
    wrap_angle,
)

LIM = DEFAULT_LIMITS
MASS = 47.9


def _integrate_lip(p0: float, v0: float, duration: float, omega: float) -> tuple[float, float]:
    sol = solve_ivp(
        lambda t, s: [s[1], omega**2 * s[0]], (0.0, duration), [p0, v0], rtol=1e-11, atol=1e-12
    )
    return float(sol.y[0, -1]), float(sol.y[1, -1])


@pytest.mark.parametrize(
    "xdot,u_f", [(0.0, 0.0), (0.5, 0.1), (1.0, 0.18), (-0.1, -0.05), (0.8, 0.4)]
)
def test_step_map_matches_continuous_lip(xdot: float, u_f: float) -> None:
    # the CoM starts u_f behind the new stance foot with velocity xdot
    p_end, v_end = _integrate_lip(-u_f, xdot, LIM.step_time, LIM.omega)
    dx, v1 = sagittal_step(xdot, u_f)
    assert dx == pytest.approx(p_end - (-u_f), abs=1e-9)
    assert v1 == pytest.approx(v_end, abs=1e-9)
    assert com_offset_end(xdot, u_f) == pytest.approx(p_end, abs=1e-9)
    p_cf, v_cf = continuous_lip(-u_f, xdot, LIM.step_time)
    assert (p_cf, v_cf) == pytest.approx((p_end, v_end), abs=1e-9)


def test_coefficients_follow_the_limits() -> None:
    k = step_coefficients(LIM)
    w = math.sqrt(GRAVITY / LIM.com_height)
    assert k.omega == pytest.approx(w)
    assert k.c == pytest.approx(1.873, abs=1e-3)  # FACTS.md worked numbers
    assert k.a == pytest.approx(0.511, abs=1e-3)
    other = step_coefficients(LIM.with_updates(com_height=0.9, step_time=0.35))
    assert other.c != pytest.approx(k.c)


def test_vectorised_step_and_rollout_agree_with_a_loop() -> None:
    rng = np.random.default_rng(3)
    s0 = np.array([0.5, -1.0, 2.9, 0.4])
    u = np.column_stack([rng.uniform(-0.1, 0.4, 8), rng.uniform(-0.26, 0.26, 8)])
    traj = rollout(s0, u)
    s = s0.copy()
    for q in range(8):
        dx, v1 = sagittal_step(s[3], u[q, 0])
        # the global CoM moves along the heading held during the step
        expect = np.array(
            [s[0] + math.cos(s[2]) * dx, s[1] + math.sin(s[2]) * dx, s[2] + u[q, 1], v1]
        )
        s = step_states(s, u[q])
        np.testing.assert_allclose(s, expect, atol=1e-12)
        np.testing.assert_allclose(traj[q + 1], s, atol=1e-12)
    batch = step_states(np.tile(s0, (5, 1)), u[:5])
    assert batch.shape == (5, 4)
    np.testing.assert_allclose(batch[2], step_states(s0, u[2]))


def test_steady_state_and_mean_speed() -> None:
    for v in (0.0, 0.3, 1.0):
        u = steady_state_foot_placement(v)
        _, v1 = sagittal_step(v, u)
        assert v1 == pytest.approx(v, abs=1e-12)
        # steady CoM offset is symmetric about the stance foot
        assert com_offset_end(v, u) == pytest.approx(u, abs=1e-12)
        mean = steady_step_length(v) / LIM.step_time
        assert mean_to_end_velocity(mean) == pytest.approx(v, abs=1e-12)


def test_advance_wraps_heading() -> None:
    s = LipState(0.0, 0.0, math.pi - 0.05, 0.5)
    nxt = advance(s, 0.1, 0.2)
    assert -math.pi < nxt.theta <= math.pi
    assert nxt.theta == pytest.approx(-math.pi + 0.15)
    assert wrap_angle(-math.pi) == pytest.approx(math.pi)
    assert nxt.x < 0.0  # walked along the old heading (about pi)


def _alip_ode(x_c: float, ang: float, duration: float, h: float) -> tuple[float, float]:
    # ALIP: x_c' = L / (m H), L' = m g x_c
    sol = solve_ivp(
        lambda t, s: [s[1] / (MASS * h), MASS * GRAVITY * s[0]],
        (0.0, duration),
        [x_c, ang],
        rtol=1e-11,
        atol=1e-12,
    )
    return float(sol.y[0, -1]), float(sol.y[1, -1])


def test_alip_momentum_prediction_matches_integration() -> None:
    h = LIM.com_height
    x_c, ang, tau = -0.05, 20.0, 0.27
    _, l_end = _alip_ode(x_c, ang, tau, h)
    assert alip_predict_momentum(x_c, ang, tau, MASS, h) == pytest.approx(l_end, rel=1e-8)


def test_alip_next_offset_reaches_the_target() -> None:
    h, t = LIM.com_height, LIM.step_time
    l_hat = alip_predict_momentum(0.08, 35.0, 0.0, MASS, h)
    l_des = alip_sagittal_momentum_target(0.6, MASS, h)
    x_next = alip_next_com_offset(l_des, l_hat, MASS, h, t)
    # a step started at x_c+ with momentum L_hat ends with the desired momentum
    _, l_end = _alip_ode(x_next, l_hat, t, h)
    assert l_end == pytest.approx(l_des, rel=1e-7)
    assert l_des == pytest.approx(MASS * h * 0.6)


def test_alip_lateral_target_periodic_velocity() -> None:
    per = alip_lateral_momentum_target(0.0, 1.0, MASS) / (MASS * LIM.com_height)
    assert per == pytest.approx(0.342, abs=2e-3)  # FACTS.md: periodic lateral velocity
    assert alip_lateral_momentum_target(0.0, -1.0, MASS) == pytest.approx(
        -per * MASS * LIM.com_height
    )
    both = alip_lateral_momentum_target(np.array([0.1, 0.1]), np.array([1.0, -1.0]), MASS)
    assert both[0] - both[1] == pytest.approx(2 * per * MASS * LIM.com_height)
