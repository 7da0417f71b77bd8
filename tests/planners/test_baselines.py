import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

import planners
from planners.baselines import ConstantVelocity, StraightToGoal
from planners.cvae import example_inputs
from planners.projection import project_paths
from planners.stl import LocomotionSpecs
from robot.limits import DEFAULT_LIMITS as LIM


def test_cvm_repeats_the_last_displacement():
    obs = example_inputs(2)
    obs["ego_past"][1, -2] = [-0.3, 0.1]  # last step of robot 1 is (0.3, -0.1)
    out = ConstantVelocity().plan(obs, samples=3)
    assert out.shape == (2, 3, 8, 2)
    np.testing.assert_allclose(out[1, 0, -1], [8 * 0.3, -8 * 0.1], atol=1e-6)
    np.testing.assert_array_equal(out[:, 0], out[:, 2])  # deterministic


def test_cvm_s_rotates_with_25_degree_spread_and_is_seeded():
    obs = example_inputs(1)
    cvm_s = planners.make_planner("cvm_s")
    out = cvm_s.plan(obs, samples=2000, seed=1)
    angles = np.arctan2(out[0, :, 0, 1], out[0, :, 0, 0])
    assert np.degrees(angles.std()) == pytest.approx(25.0, rel=0.08)
    np.testing.assert_allclose(np.linalg.norm(out[0, :, 0], axis=-1), 0.4, rtol=1e-5)
    np.testing.assert_array_equal(out, cvm_s.plan(obs, samples=2000, seed=1))


def test_straight_to_goal_stops_at_the_goal_and_respects_the_envelope():
    obs = example_inputs(2)
    obs["goal"][1] = [0.0, 1.0]  # goal to the left: must turn at <= dth_max per step
    speed = 0.8 * LIM.v_sag_max  # inside the envelope (0.8 m/s published)
    out = StraightToGoal(speed=speed).plan(obs, samples=2)
    assert out.shape == (2, 2, 8, 2)
    np.testing.assert_allclose(out[0, 0, -1], [8 * speed * LIM.step_time, 0.0], atol=1e-5)
    rho = LocomotionSpecs().robustness(torch.from_numpy(out[:, 0]), torch.zeros(2))
    assert (rho["velocity"] >= -1e-6).all() and (rho["heading"] >= -1e-6).all()
    near = example_inputs(1)
    near["goal"][0] = [0.5, 0.0]
    np.testing.assert_allclose(StraightToGoal().plan(near)[0, 0, -1], [0.5, 0.0], atol=1e-5)


def test_compliant_paths_are_left_alone():
    step = 0.75 * LIM.v_sag_max * LIM.step_time  # 0.3 m published
    path = np.array([[[step * k, 0.0] for k in range(1, 9)]])
    np.testing.assert_allclose(project_paths(path, np.zeros(1)), path, atol=1e-9)


def test_projection_clamps_a_u_turn():
    back = np.array([[[-0.3 * k, 0.0] for k in range(1, 9)]])  # straight behind the robot
    out = project_paths(back, np.zeros(1))
    s = LocomotionSpecs().signals(torch.from_numpy(out), torch.zeros(1))
    assert (s.v_sag >= 0).all()  # never walks backward


@settings(max_examples=40, deadline=None, database=None)
@given(
    st.lists(st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0)), min_size=8, max_size=8),
    st.floats(-math.pi, math.pi),
)
def test_projected_paths_satisfy_both_specs(steps, heading0):
    path = np.cumsum(np.array(steps), axis=0)[None]
    out = project_paths(path, np.array([heading0]))
    rho = LocomotionSpecs().robustness(torch.from_numpy(out), torch.tensor([heading0]))
    assert float(rho["velocity"][0]) >= -1e-6
    assert float(rho["heading"][0]) >= -1e-6
