"""ORCA: the 2D linear programs and a 50-agent circle swap without overlaps."""

from __future__ import annotations

import math

import numpy as np
import pytest

from crowdsim.errors import UserError
from crowdsim.pedestrians import CrowdState, Orca, Surroundings
from crowdsim.pedestrians.orca import _lp2, _lp3
from crowdsim.world import Obstacles, World


def test_lp2_projects_the_preferred_velocity_onto_the_permitted_half_plane() -> None:
    nrm = np.array([[-1.0, 0.0]])  # permitted: v_x <= 0.5
    pts = np.array([[0.5, 0.0]])
    fail, vx, vy = _lp2(nrm, pts, 1, 2.0, np.array([1.0, 0.3]), False)
    assert fail == 1 and vx == pytest.approx(0.5) and vy == pytest.approx(0.3)


def test_lp3_minimises_the_largest_violation_of_contradicting_constraints() -> None:
    nrm = np.array([[1.0, 0.0], [-1.0, 0.0]])  # v_x >= 1 and v_x <= -1
    pts = np.array([[1.0, 0.0], [-1.0, 0.0]])
    fail, vx, vy = _lp2(nrm, pts, 2, 2.0, np.zeros(2), False)
    assert fail == 1
    vx, vy = _lp3(nrm, pts, 2, 0, fail, 2.0, vx, vy)
    assert vx == pytest.approx(0.0, abs=1e-9)


def circle(n: int, radius: float) -> CrowdState:
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    p = radius * np.stack([np.cos(a), np.sin(a)], axis=1)
    return CrowdState.create(p, -p)


def test_orca_circle_swap_of_50_agents_has_no_overlaps() -> None:
    crowd = circle(50, 8.0)
    model = Orca()
    model.reset(crowd, np.random.default_rng(0))
    closest = np.inf
    for _ in range(1200):  # 60 s, pure ORCA kinematics (no physics to hide mistakes)
        crowd.velocity = model.velocities(crowd, Surroundings.empty(), 0.05)
        crowd.position = crowd.position + 0.05 * crowd.velocity
        d = np.linalg.norm(crowd.position[:, None] - crowd.position[None], axis=-1)
        closest = min(closest, (d + np.eye(50) * 1e9).min())
    assert closest >= 0.5  # two radii of 0.25 m: never overlapping
    left = np.linalg.norm(crowd.position - crowd.goal, axis=1)
    # nobody deadlocked: all got across; arrivals standing on the packed ring may keep a few
    # latecomers a step short of their own goal
    assert (left < 1.5).all() and (left < 0.3).sum() >= 45


def test_orca_in_the_world_keeps_walls_and_reaches_goals() -> None:
    crowd = circle(50, 8.0)
    crowd.position += 10.0
    crowd.goal += 10.0
    world = World(crowd, Orca(), Obstacles.box(0, 0, 20, 20), n_robots=0)
    world.reset(np.random.default_rng(0))
    contacts = 0
    for _ in range(150):
        contacts += len(world.step().ped_ped)
    assert contacts == 0
    left = np.linalg.norm(world.crowd.position - world.crowd.goal, axis=1)
    assert (left < 3.0).all() and (left < 0.3).sum() >= 45  # all crossed the 16 m circle


def test_orca_treats_a_robot_as_non_reciprocating() -> None:
    crowd = CrowdState.create([[0.0, 0.0]], [[6.0, 0.0]])
    crowd.velocity[:] = [[1.3, 0.0]]
    robot = Surroundings(np.zeros((0, 2, 2)), np.array([[2.0, 0.0, -1.0, 0.0, 0.3]]))
    v = Orca({"perturbation": 0.0}).velocities(crowd, robot, 0.05)
    assert abs(v[0, 1]) > 0.1 or v[0, 0] < 0.5  # it yields to the oncoming robot


def test_bad_parameters_are_user_errors() -> None:
    with pytest.raises(UserError, match="time_horizn"):
        Orca({"time_horizn": 1.0})
    with pytest.raises(UserError, match="positive"):
        Orca({"time_horizon": -1.0})


def test_jitter_from_one_draw_is_numpys_two_uniform_draws_bitwise() -> None:
    # Pedestrians 10 m apart, no walls, slow enough to stay inside the speed disc: ORCA
    # returns the jittered preferred velocity itself, so its bits show the jitter's.
    n = 400
    start = np.stack([10.0 * np.arange(n), np.zeros(n)], 1)
    crowd = CrowdState.create(start, start + [[30.0, 7.0]], speed=1.0)
    model = Orca({"perturbation": 0.05})
    model.reset(crowd, np.random.default_rng(11))
    got = model.velocities(crowd, Surroundings.empty(), 0.05)
    rng = np.random.default_rng(11)  # the two calls the jitter was drawn with before
    angle = rng.uniform(-np.pi, np.pi, n)
    size = 0.05 * rng.uniform(0.0, 1.0, n)
    dist = math.sqrt(30.0 * 30.0 + 7.0 * 7.0)
    scale = 1.0 * min(1.0, dist) / max(dist, 1e-9)
    want = [[30.0 * scale + (s * 1.0) * math.cos(a), 7.0 * scale + (s * 1.0) * math.sin(a)]
            for a, s in zip(angle.tolist(), size.tolist(), strict=True)]  # fmt: skip
    assert got.tobytes() == np.array(want).tobytes()
