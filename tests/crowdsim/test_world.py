"""World: walls hold at high density, no pass-through, contacts counted and attributed."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from crowdsim.errors import UserError
from crowdsim.pedestrians import CrowdState, Drive, PedestrianModel, SocialForce
from crowdsim.world import Obstacles, World, WorldConfig


class Push(PedestrianModel):
    """Every pedestrian walks straight at its goal at 1.5 m/s whatever is in the way."""

    name = "push"

    def drive(self, crowd, surroundings, clock):
        d = crowd.goal - crowd.position
        n = np.linalg.norm(d, axis=1, keepdims=True)
        return Drive.reactive(crowd, 1.5 * d / np.maximum(n, 1e-9))


def grid(n: int, x0: float, y0: float, spacing: float = 0.6) -> np.ndarray:
    side = int(np.ceil(np.sqrt(n)))
    g = np.stack(np.meshgrid(np.arange(side), np.arange(side)), -1).reshape(-1, 2)[:n]
    return g * spacing + [x0, y0]


def test_walls_hold_at_high_density() -> None:
    # 150 pedestrians in a 8 x 8 m room all pushing toward a goal 20 m beyond its east wall
    start = grid(150, 0.6, 0.6)
    crowd = CrowdState.create(start, np.tile([28.0, 4.0], (150, 1)))
    world = World(crowd, Push(), Obstacles.box(0, 0, 8, 8), n_robots=0)
    world.reset(np.random.default_rng(0))
    walls = 0
    for _ in range(25):  # 10 s of pressure
        walls = max(walls, len(world.step().ped_wall))
    p = world.crowd.position
    assert (p > 0.0).all() and (p < 8.0).all()  # nobody crossed a wall
    assert walls > 10  # and they were pressing against it
    d = np.linalg.norm(p[:, None] - p[None], axis=-1) + np.eye(150) * 9
    assert d.min() > 0.5 - 0.05  # crushed together, yet nobody inside anybody


def test_pedestrians_do_not_pass_through_each_other_and_contacts_are_counted() -> None:
    crowd = CrowdState.create([[0.0, 0.0], [3.0, 0.0]], [[6.0, 0.0], [-3.0, 0.0]])
    world = World(crowd, Push(), n_robots=0)
    world.reset(np.random.default_rng(0))
    contacts = 0
    for _ in range(10):
        contacts += len(world.step().ped_ped)
        p = world.crowd.position
        assert p[0, 0] < p[1, 0]  # order along the line never flips
    assert contacts > 0


@pytest.mark.parametrize("model", [Push(), SocialForce()])
def test_reported_contacts_touch_in_their_substep(model) -> None:
    # Chipmunk keeps a pair's arbiter cached for two steps after the discs part: the contact
    # record lists only pairs that touch in the substep itself (centres <= 0.5 m apart then)
    crowd = CrowdState.create(grid(60, 0.6, 0.6, 0.55), np.tile([[2.5, 2.5]], (60, 1)))
    world = World(crowd, model, Obstacles.box(0, 0, 6, 6), n_robots=0)
    world.reset(np.random.default_rng(0))
    checked = 0
    for _ in range(80):
        world.substep(np.zeros((0, 4)))
        chunks = world.contacts._pair_chunks
        pairs = chunks.pop() if chunks else np.zeros((0, 2), np.int64)
        p = world.crowd.position  # ids are the indices here
        gap = np.linalg.norm(p[pairs[:, 0]] - p[pairs[:, 1]], axis=1)
        assert (gap <= 0.5 + 1e-9).all(), gap.max()
        checked += pairs.shape[0]
    assert checked > 100  # the crowd was in contact


def test_robot_contacts_are_attributed_and_the_robot_pushes() -> None:
    crowd = CrowdState.create([[2.0, 0.0]], [[2.0, 0.0]], ids=np.array([42]))
    # HM95 alone: the person does not anticipate the robot (the power law would step back),
    # and holds its goal (a waiting person who yields would step aside)
    model = SocialForce({"fluctuation": 0.0, "robot_avoidance": "hm95", "arrival": "hold"})
    world = World(crowd, model, n_robots=1)
    world.reset(np.random.default_rng(0), robot_positions=np.array([[1.2, 0.0]]))
    hit, clearance = False, np.inf
    for k in range(1, 33):  # the robot walks at 1 m/s into the standing pedestrian
        if k % 8 == 1:
            world.begin_step()
        world.substep(np.array([[1.2 + 0.05 * k, 0.0, 1.0, 0.0]]))
        hit |= (0, 42) in world.contacts.robot_ped
        clearance = min(clearance, float(world.contacts.min_clearance[0]))
    assert hit and clearance < 0.0
    assert world.crowd.position[0, 0] > 2.3  # pushed ahead by the robot's disc


def _insisting_pedestrian_past_a_standing_robot(push_force: float) -> tuple[float, float]:
    """A pedestrian driven at 1.5 m/s straight through a robot standing at the origin: its
    x after 2.4 s and how far the robot's disc was shoved."""
    crowd = CrowdState.create([[2.0, 0.05]], [[-6.0, 0.05]], ids=np.array([3]))
    world = World(crowd, Push(), n_robots=1, config=WorldConfig(max_drive_force=push_force))
    world.reset(np.random.default_rng(0), robot_positions=np.array([[0.0, 0.0]]))
    shoved = 0.0
    for _ in range(6):
        world.step()
        shoved = max(shoved, float(np.hypot(*world._disc_state[0, :2])))
    return float(world.crowd.position[0, 0]), shoved


def test_the_robot_pushes_with_a_finite_force() -> None:
    """A pedestrian pushing harder than the robot's pull onto its pose (ROBOT_PUSH_FORCE)
    shoves the standing robot's disc aside and gets past (a kinematic proxy of infinite mass
    would stop it dead)."""
    from crowdsim.world import ROBOT_PUSH_FORCE

    assert 300.0 < ROBOT_PUSH_FORCE < 450.0  # 0.8 x 47.9 kg x g
    x, shoved = _insisting_pedestrian_past_a_standing_robot(push_force=2.0 * ROBOT_PUSH_FORCE)
    assert x < -0.6  # through where the robot stands
    assert shoved > 0.1


def test_a_person_pushes_no_harder_than_a_human_push() -> None:
    """With the default cap (PEDESTRIAN_PUSH_FORCE, about 225 N, below the robot's 376 N)
    the insisting pedestrian's impact moves the standing robot's disc 0.2 m and it slides
    round the robot; uncapped its drive (about 1.8 kN) shoved the disc almost 1 m."""
    from crowdsim.world import PEDESTRIAN_PUSH_FORCE, ROBOT_PUSH_FORCE

    assert 150.0 < PEDESTRIAN_PUSH_FORCE < ROBOT_PUSH_FORCE
    _, shoved = _insisting_pedestrian_past_a_standing_robot(push_force=PEDESTRIAN_PUSH_FORCE)
    assert shoved < 0.3
    _, shoved_free = _insisting_pedestrian_past_a_standing_robot(push_force=np.inf)
    assert shoved_free > 0.8


def test_no_nan_reaches_the_state() -> None:
    class Bad(Push):
        def drive(self, crowd, surroundings, clock):
            return Drive.reactive(crowd, np.full((crowd.n, 2), np.nan))

    world = World(CrowdState.create([[0.0, 0.0]], [[1.0, 0.0]]), Bad(), n_robots=0)
    world.reset(np.random.default_rng(0))
    world.step()
    assert np.isfinite(world.crowd.position).all() and world.nan_events == 8


def test_config_validation() -> None:
    with pytest.raises(UserError, match="multiple"):
        WorldConfig(step_time=0.4, substep=0.03).validate()


def test_leave_at_goal_removes_arrived_pedestrians() -> None:
    crowd = CrowdState.create([[0.0, 0.0], [0.0, 2.0]], [[2.0, 0.0], [30.0, 2.0]])
    world = World(crowd, Push(), n_robots=0, config=WorldConfig(leave_at_goal=True))
    world.reset(np.random.default_rng(0))
    for _ in range(5):
        world.step()
    assert world.crowd.active.tolist() == [False, True]
    assert world.pedestrians().shape == (1, 4)


def test_polygons_hold_too() -> None:
    square = np.array([[2.0, -1.0], [3.0, -1.0], [3.0, 1.0], [2.0, 1.0]])
    start = grid(9, 0.0, -0.6)
    crowd = CrowdState.create(start, np.tile([6.0, 0.05], (9, 1)))
    world = World(crowd, Push(), Obstacles(polygons=(square,)), n_robots=0)
    world.reset(np.random.default_rng(0))
    for _ in range(10):
        world.step()
        # discs slide round the block: centres stay outside it, at most a few cm of overlap
        assert world.obstacles.clearance(world.crowd.position).min() > 0.15
    assert (world.crowd.position[:, 0] > 3.0).any()  # and some got past it


def test_reset_takes_a_new_crowd_with_its_own_discs() -> None:
    crowd = CrowdState.create([[0.0, 0.0], [3.0, 0.0]], [[0.0, 0.0], [3.0, 0.0]])
    world = World(crowd, Push(), n_robots=0)
    big = CrowdState.create([[0.0, 0.0], [1.2, 0.0]], [[0.0, 0.0], [1.2, 0.0]], radius=0.7)
    world.reset(np.random.default_rng(0), crowd=big)
    world.step()  # the 0.7 m discs 1.2 m apart overlap by 0.2 m: the physics separates them
    assert np.linalg.norm(world.crowd.position[0] - world.crowd.position[1]) > 1.3
    with pytest.raises(UserError, match="built for 2"):
        world.reset(np.random.default_rng(0), crowd=CrowdState.create([[0.0, 0.0]], [[1.0, 0.0]]))


@settings(max_examples=12, deadline=None)
@given(
    n=st.integers(2, 40),
    seed=st.integers(0, 2**31 - 1),
    speed=st.floats(0.2, 3.0),
)
def test_any_pushing_crowd_stays_inside_its_box_and_finite(n, seed, speed) -> None:
    rng = np.random.default_rng(seed)
    start = grid(n, 0.5, 0.5, spacing=0.55)
    goal = rng.uniform(-20, 20, (n, 2))  # anywhere, mostly outside the 4 x 4 m box

    class Fast(Push):
        def drive(self, crowd, surroundings, clock):
            d = crowd.goal - crowd.position
            unit = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-9)
            return Drive.reactive(crowd, speed * unit)

    world = World(CrowdState.create(start, goal), Fast(), Obstacles.box(0, 0, 4, 4), n_robots=0)
    world.reset(rng)
    for _ in range(6):
        world.step()
    p = world.crowd.position
    assert np.isfinite(p).all() and (p > 0).all() and (p < 4).all()


@pytest.mark.slow
def test_walls_hold_for_a_thousand_pedestrians() -> None:
    """Long form of test_walls_hold_at_high_density: 1000 pushing for 20 s in 18 x 18 m."""
    start = grid(1000, 0.6, 0.6, spacing=0.55)
    crowd = CrowdState.create(start, np.tile([60.0, 9.0], (1000, 1)))
    world = World(crowd, Push(), Obstacles.box(0, 0, 18, 18), n_robots=0)
    world.reset(np.random.default_rng(0))
    for _ in range(50):
        world.step()
    p = world.crowd.position
    assert (p > 0.0).all() and (p < 18.0).all()
