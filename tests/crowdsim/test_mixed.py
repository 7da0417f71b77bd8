"""Mixed: replay until a robot comes near, then reactive (and optionally back)."""

from __future__ import annotations

import numpy as np

from crowdsim.data.reader import Tracks
from crowdsim.pedestrians import MixedModel, ReplayModel, SocialForce
from crowdsim.world import World


def straight(n_rows: int = 30) -> Tracks:
    pos = np.stack([np.arange(n_rows) * 0.5, np.zeros(n_rows)], axis=1)[:, None, :]
    return Tracks("line", np.arange(n_rows) * 10, np.array([1]), pos)


def run(model, robot_xy, steps: int) -> World:
    world = World(model.initial_crowd(), model, n_robots=1)
    world.reset(np.random.default_rng(0), robot_positions=np.array([robot_xy]))
    for _ in range(steps):
        world.step()
    return world


def test_far_robot_leaves_the_replay_untouched() -> None:
    tracks = straight()
    world = run(MixedModel(ReplayModel(tracks)), [0.0, 50.0], 10)
    np.testing.assert_array_equal(world.crowd.position[0], tracks.positions[10, 0])


def test_robot_in_the_way_makes_the_pedestrian_react() -> None:
    tracks = straight()
    model = MixedModel(ReplayModel(tracks), SocialForce({"fluctuation": 0.0}), switch_radius=2.0)
    world = run(model, [5.0, 0.05], 15)  # the robot stands on the recorded path
    assert model.is_reactive[0]
    x, y = world.crowd.position[0]
    # it left the recorded line (y = 0) round the robot; the robot's disc pushes with a finite
    # force (crowdsim.world.ROBOT_PUSH_FORCE), so the deflection is the model's, not a shove
    assert x > 5.5 and abs(y) > 0.1


def test_switch_back_rejoins_the_recording() -> None:
    tracks = straight()
    model = MixedModel(
        ReplayModel(tracks), SocialForce({"fluctuation": 0.0}), switch_radius=2.0,
        switch_back=True, back_radius=2.5, rejoin_tolerance=0.3,
    )  # fmt: skip
    world = run(model, [3.0, 0.6], 26)
    assert not model.is_reactive[0]
    np.testing.assert_array_equal(world.crowd.position[0], tracks.positions[26, 0])


def test_a_pedestrian_whose_first_frame_is_inside_a_robot_waits_until_there_is_room() -> None:
    # recorded along +x at 0.5 m a frame from frame 2 (x = 1 m) on; the robot stands at x = 1.1
    pos = np.stack([np.arange(30) * 0.5, np.zeros(30)], axis=1)[:, None, :]
    pos[:2] = np.nan
    tracks = Tracks("late", np.arange(30) * 10, np.array([1]), pos)
    model = MixedModel(ReplayModel(tracks), SocialForce({"fluctuation": 0.0}), switch_radius=2.0)
    world = World(model.initial_crowd(), model, n_robots=1)
    world.reset(np.random.default_rng(0), robot_positions=np.array([[1.1, 0.0]]))
    touched, waited = set(), False
    for _ in range(3):
        world.step()
        touched |= world.contacts.robot_ped
        waited |= bool(model.waiting[0])
        assert not (world.crowd.active[0] and abs(world.crowd.position[0, 0] - 1.1) < 0.5)
    assert waited and not world.crowd.active[0]  # held out at frames 2: it would overlap
    for _ in range(3):
        world.step()
        touched |= world.contacts.robot_ped
    # its recorded position cleared the disc: it entered there, never inside the robot
    assert world.crowd.active[0] and model.seen[0] and not model.waiting[0]
    assert world.crowd.position[0, 0] > 1.6
    assert not touched


def test_a_pedestrian_clear_of_every_robot_enters_on_its_first_frame() -> None:
    tracks = straight()
    model = MixedModel(ReplayModel(tracks), SocialForce({"fluctuation": 0.0}), switch_radius=2.0)
    world = run(model, [0.0, 0.6], 1)  # the disc (0.3 m) and the person's (about 0.25) do not touch
    assert world.crowd.active[0] and model.seen[0] and not model.waiting[0]
