"""ALIP closed forms (robot/alip.py) and the walker's per-tick scalar version of them."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from robot.alip import AlipParams, momentum_targets, next_offset, plan_foot, predict

P = AlipParams(mass=48.0, height=1.02, step_time=0.4)


def test_worked_numbers_of_facts() -> None:
    lt = P.omega * P.step_time
    assert math.cosh(lt) == pytest.approx(1.873, abs=2e-3)
    assert math.sinh(lt) / P.omega == pytest.approx(0.511, abs=2e-3)
    assert P.periodic_lateral_speed * 0.4 == pytest.approx(0.342, abs=2e-3)
    half = 0.5 * lt
    assert P.mean_speed_factor == pytest.approx(half / math.tanh(half))


def test_predict_matches_integrated_alip() -> None:
    x0, L0, t = 0.07, -3.0, 0.3

    def f(_t: float, s: np.ndarray) -> list[float]:
        return [s[1] / (P.mass * P.height), P.mass * P.gravity * s[0]]

    sol = solve_ivp(f, (0.0, t), [x0, L0], rtol=1e-10, atol=1e-12)
    x_T, L_T = predict(P, x0, L0, t)
    assert float(x_T) == pytest.approx(sol.y[0, -1], rel=1e-6)
    assert float(L_T) == pytest.approx(sol.y[1, -1], rel=1e-6)


def test_foot_placement_reaches_the_target_one_step_later() -> None:
    x, L = np.array([0.05, -0.1]), np.array([20.0, 5.0])
    L_des = momentum_targets(P, 0.6, 0.1, 0.4, next_stance_is_left=True)
    foot, x_T, L_T = plan_foot(P, x, L, 0.25, L_des)
    # After the switch the CoM is x_T - foot from the new contact; one step later:
    _, L_end = predict(P, x_T - foot, L_T, P.step_time)
    np.testing.assert_allclose(L_end, L_des, rtol=1e-9)
    np.testing.assert_allclose(next_offset(P, L_T, L_des), x_T - foot, rtol=1e-12)


def test_periodic_gait_is_a_fixed_point() -> None:
    # Starting a step at the periodic state, the planned step width is W and the state repeats.
    W, mh = 0.4, P.mass * P.height
    v = P.periodic_lateral_speed * W
    x0, L0 = W / 2, -mh * v  # left of the right foot, moving right
    L_des = momentum_targets(P, 0.0, 0.0, W, next_stance_is_left=True)
    foot, x_T, L_T = plan_foot(P, np.array([0.0, x0]), np.array([0.0, L0]), P.step_time, L_des)
    assert foot[1] == pytest.approx(W, abs=1e-9)
    assert x_T[1] == pytest.approx(-x0 + W, abs=1e-9)
    assert L_T[1] == pytest.approx(-L0, abs=1e-9)


def test_walker_target_equals_closed_forms() -> None:
    from robot.sim import DigitSim

    sim = DigitSim(seed=0, n_pedestrian_slots=1)
    sim.set_command(0.4, 0.1, 0.05)
    sim.advance(sim.start_delay + 0.6)  # mid-step of walking step 1
    c, d, m = sim.controller, sim.data, sim.map
    st = c.state
    t_rem = st.step_end - sim.time
    target = c._alip_target(d, t_rem)
    piv = d.xanchor[m.ankle_joint[st.stance]]
    r = d.subtree_com[m.pelvis] - piv
    L = d.subtree_angmom[m.pelvis] + m.mass * np.cross(r, d.subtree_linvel[m.pelvis])
    ch, sh = math.cos(st.heading_next), math.sin(st.heading_next)
    x = np.array([ch * r[0] + sh * r[1], -sh * r[0] + ch * r[1]])
    La = np.array([-sh * L[0] + ch * L[1], -(ch * L[0] + sh * L[1])])
    L_des = momentum_targets(
        c.alip,
        st.command.v_sag + st.speed_bias,
        st.command.v_lat,
        c.params.step_width + st.width_bias,
        next_stance_is_left=st.stance == 1,
    )
    off, _, _ = plan_foot(c.alip, x, La, t_rem, L_des)
    sole = d.site_xpos[m.soles[st.stance]][:2]
    expect = sole + off[0] * np.array([ch, sh]) + off[1] * np.array([-sh, ch])
    np.testing.assert_allclose(target, expect, atol=1e-12)
