"""The RobotBackend interface, its registry and the MPC-free LIP tracker."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from crowdsim.backend import (
    LipBackend,
    RobotBackend,
    RobotState,
    RobotStates,
    backend_names,
    make_backend,
)
from crowdsim.errors import UserError
from robot.limits import DEFAULT_LIMITS

LIM = DEFAULT_LIMITS


def walk_step(backend, path, substeps: int = 8):
    backend.begin_step(path, path[-1], np.zeros((0, 4)))
    poses = [backend.advance(LIM.step_time / substeps, np.zeros((0, 4))) for _ in range(substeps)]
    return poses, backend.end_step()


def test_registry() -> None:
    assert {"lip", "lip_direct"} <= set(backend_names())
    assert isinstance(make_backend("lip_direct"), LipBackend)
    assert isinstance(make_backend("crowdsim.backend:LipBackend"), LipBackend)
    assert isinstance(make_backend("lip_direct"), RobotBackend)
    with pytest.raises(UserError, match="unknown robot backend 'segway'"):
        make_backend("segway")
    with pytest.raises(UserError, match="bad parameters"):
        make_backend("lip_direct", wheels=3)


def test_straight_walk_converges_to_the_commanded_speed() -> None:
    b = LipBackend()
    s = b.reset(np.zeros(2), 0.0, np.random.default_rng(0))
    v = LIM.v_sag_max  # the envelope's top speed (1.0 m/s published)
    for _ in range(6):
        path = s.position + np.stack([v * LIM.step_time * np.arange(1, 9), np.zeros(8)], axis=1)
        poses, info = walk_step(b, path)
        s = poses[-1]
    assert info["v_sag_end"] == pytest.approx(v) and s.vx == pytest.approx(v)
    assert abs(s.y) < 1e-12 and not info["fell"]


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.tuples(st.floats(-3, 3), st.floats(-3, 3)), min_size=8, max_size=8),
    st.floats(-math.pi, math.pi),
)
def test_every_step_respects_the_envelope(waypoints, heading) -> None:
    b = LipBackend()
    s = b.reset(np.array([1.0, 2.0]), heading, np.random.default_rng(0))
    for _ in range(3):
        path = s.position + np.array(waypoints)
        poses, info = walk_step(b, path)
        prev, s = s, poses[-1]
        assert abs(info["dtheta"]) <= LIM.dth_max + 1e-12
        assert LIM.v_sag_min - 1e-9 <= info["v_sag_end"] <= LIM.v_sag_max + 1e-9
        assert LIM.u_f_min - 1e-12 <= info["u_f"] <= LIM.u_f_max + 1e-12
        assert abs(info["v_lat"]) <= LIM.v_lat_max + 1e-12
        dth = math.atan2(math.sin(s.heading - prev.heading), math.cos(s.heading - prev.heading))
        assert abs(dth) <= LIM.dth_max + 1e-9
        assert -math.pi < s.heading <= math.pi
        # lock-step: consecutive substep poses are continuous (no teleport)
        steps = np.diff([p.position for p in [prev, *poses]], axis=0)
        assert (np.linalg.norm(steps, axis=1) < 2.0 * LIM.step_time / 8 * 1.5).all()


def test_nan_path_holds_position() -> None:
    b = LipBackend()
    b.reset(np.zeros(2), 0.0, np.random.default_rng(0))
    poses, _ = walk_step(b, np.full((8, 2), np.nan))
    assert np.isfinite(poses[-1].as_array()).all()


def test_robot_state_array() -> None:
    s = RobotState(1.0, 2.0, 0.5, 0.1, 0.2, True)
    assert s.as_array().tolist() == [1.0, 2.0, 0.5, 0.1, 0.2, 1.0]


def test_robot_states_views_read_and_write_the_array() -> None:
    states = RobotStates.zeros(3)
    states[2] = RobotState(1.0, 2.0, 0.5, 0.3, -0.4, True)
    states.position[0] = (5.0, 6.0)  # a view: writes the state
    assert states.array[:, :2].tolist() == [[5.0, 6.0], [0.0, 0.0], [1.0, 2.0]]
    assert states.fell.tolist() == [False, False, True]
    assert states.speed[2] == 0.5 and states.heading[2] == 0.5
    assert states[2] == RobotState(1.0, 2.0, 0.5, 0.3, -0.4, True)
    proxy = states.proxy()
    assert proxy.flags.c_contiguous and proxy[2].tolist() == [1.0, 2.0, 0.3, -0.4]
    with pytest.raises(ValueError, match=r"\(m, 6\)"):
        RobotStates(np.zeros((2, 4)))


def test_env_robots_are_the_backends_states() -> None:
    from crowdsim.env import parallel_env

    env = parallel_env(backend="lip_direct")
    obs, _ = env.reset(seed=0)
    goal = obs["digit_0"]["goal"]
    path = (np.linspace(0.4, 3.2, 8)[:, None] * goal / np.linalg.norm(goal)).astype(np.float32)
    env.step({"digit_0": path})
    robots = env.robots
    assert robots[0] == env.backends[0].state() and not robots.fell[0]
    np.testing.assert_array_equal(robots.array, env.robot_states)
    robots.position[0] = 0.0  # a copy: the env's state stays
    assert env.robots[0] == env.backends[0].state()
