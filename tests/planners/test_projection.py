import math

import numpy as np
import pytest
import torch
from hypothesis import example, given, settings
from hypothesis import strategies as st

from planners.baselines import StraightToGoal
from planners.cvae import example_inputs
from planners.projection import project_paths
from planners.stl import MIN_STEP, LocomotionSpecs
from robot.limits import MEASURED, PUBLISHED, REGION
from robot.lip import wrap_angle

BOXES = [pytest.param(MEASURED, id="measured"), pytest.param(PUBLISHED, id="published")]


def _box_projection_before_regions(paths, heading0, limits):
    """The box projection as it was before regions took the bound at the step's speed."""
    heading = np.broadcast_to(np.asarray(heading0, float), paths.shape[:-2]).copy()
    t, dth_max = limits.step_time, float(limits.dth_max) * (1.0 - 1e-6)
    out, prev = np.empty_like(paths), np.zeros(paths.shape[:-2] + (2,))
    for k in range(paths.shape[-2]):
        e = paths[..., k, :] - prev
        turn = np.clip(wrap_angle(np.arctan2(e[..., 1], e[..., 0]) - heading), -dth_max, dth_max)
        direction = heading + turn
        u = np.stack([np.cos(direction), np.sin(direction)], -1)
        cos_t, sin_t = np.cos(turn), np.abs(np.sin(turn))
        with np.errstate(divide="ignore"):
            s_sag = np.where(cos_t > 0, limits.v_sag_max * t / cos_t, np.inf)
            s_lat = np.where(sin_t > 0, limits.v_lat_max * t / sin_t, np.inf)
        s = np.clip(np.sum(e * u, axis=-1), 0.0, np.minimum(s_sag, s_lat) * (1.0 - 1e-6))
        moving = s >= MIN_STEP
        prev = prev + np.where(moving[..., None], s[..., None] * u, 0.0)
        heading = np.where(moving, wrap_angle(direction), heading)
        out[..., k, :] = prev
    return out


def _signals(path, heading0, limits):
    return LocomotionSpecs(limits).signals(torch.from_numpy(path), torch.as_tensor(heading0))


@pytest.mark.parametrize("limits", BOXES)
def test_a_box_projects_bitwise_as_before(limits):
    rng = np.random.default_rng(3)
    paths = np.cumsum(rng.uniform(-0.6, 0.6, (500, 8, 2)), axis=1)
    heading0 = rng.uniform(-math.pi, math.pi, 500)
    expected = _box_projection_before_regions(paths, heading0, limits)
    np.testing.assert_array_equal(project_paths(paths, heading0, limits), expected)


@settings(max_examples=40, deadline=None, database=None)
@example([(0.0, 0.0)] * 7 + [(-0.5, -0.5)], -2.883943946808027)
@given(
    st.lists(st.tuples(st.floats(-0.6, 0.6), st.floats(-0.6, 0.6)), min_size=8, max_size=8),
    st.floats(-math.pi, math.pi),
)
def test_region_projections_satisfy_the_regions_specs(steps, heading0):
    path = np.cumsum(np.array(steps), axis=0)[None]
    out = project_paths(path, np.array([heading0]), REGION)
    # heading0 in float64 as the projection had it: a float32 heading moves dth by up to
    # 1e-7 rad, more than the projection's margin at a 0.46 m step (-2.88 rad, found by hypothesis)
    heading = torch.tensor([heading0], dtype=torch.float64)
    rho = LocomotionSpecs(REGION).robustness(torch.from_numpy(out), heading)
    assert float(rho["velocity"][0]) >= 0.0
    assert float(rho["heading"][0]) >= 0.0


def test_region_leaves_an_allowed_path_alone():
    step = 0.9 * REGION.step_time  # 0.9 m/s straight on, then gentle turns f(0.9) allows
    turns = np.cumsum([0.0, 0.1, 0.2, 0.2, 0.0, -0.2, -0.1, 0.0])
    path = np.cumsum(step * np.stack([np.cos(turns), np.sin(turns)], -1), axis=0)[None]
    np.testing.assert_allclose(project_paths(path, np.zeros(1), REGION), path, atol=1e-9)


def test_region_takes_the_turn_bound_at_the_steps_speed():
    # 0.3 rad at 0.9 m/s: allowed at rest (f(0) = 0.36) but not at speed (f(0.9) = 0.2617)
    step = 0.9 * REGION.step_time
    path = np.array([[[step * math.cos(0.3), step * math.sin(0.3)]]])
    s = _signals(project_paths(path, np.zeros(1), REGION), np.zeros(1), REGION)
    v, dth = float(s.v_sag[0, 0]), float(s.dth[0, 0])
    assert abs(dth) < float(REGION.dth_limit(v))
    assert v > 0.5  # it slows down or turns less, it does not stop


def test_region_sharp_turn_slows_down_instead_of_standing_still():
    left = np.array([[[0.0, 0.32 * k] for k in range(1, 9)]])  # 90 deg left at 0.8 m/s
    out = project_paths(left, np.zeros(1), REGION)
    s = _signals(out, np.zeros(1), REGION)
    assert (np.linalg.norm(np.diff(out[0], axis=0, prepend=0.0), axis=-1) >= MIN_STEP).all()
    assert float(s.heading[0, -1]) > 1.0  # has turned most of the way
    assert np.linalg.norm(out[0, -1] - left[0, -1]) < np.linalg.norm(left[0, -1]) - 1.0


def test_region_turns_on_the_spot_towards_an_aim_behind():
    back = np.array([[[-0.32 * k, 0.0] for k in range(1, 9)]])
    out = project_paths(back, np.zeros(1), REGION)
    s = _signals(out, np.zeros(1), REGION)
    assert float(s.v_sag[0, 0]) < 0.01 and float(s.dth[0, 0]) > 0.3  # a turn on the spot
    assert abs(float(s.heading[0, -1])) > 2.0 and out[0, -1, 0] < -0.5  # then walks back


def test_straight_planner_on_the_region_reaches_a_goal_to_its_left():
    obs = example_inputs(1)
    goal, position, heading = np.array([0.0, 3.0]), np.zeros(2), 0.0
    planner = StraightToGoal(limits=REGION)
    for _ in range(15):  # walk the first step of each plan, 6 s
        obs["goal"][0], obs["heading"][0] = goal - position, heading
        first = planner.plan(obs)[0, 0, 0].astype(np.float64)
        if np.linalg.norm(first) >= MIN_STEP:
            heading = math.atan2(first[1], first[0])
        position = position + first
    assert np.linalg.norm(position - goal) < 0.3
