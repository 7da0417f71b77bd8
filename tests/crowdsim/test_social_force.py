"""Social force: head-on pedestrians pass each other; walls repel; parameters validated."""

from __future__ import annotations

import numpy as np
import pytest

from crowdsim.errors import UserError
from crowdsim.pedestrians import CrowdState, SocialForce, Surroundings
from crowdsim.world import Obstacles, World


def test_head_on_pedestrians_pass_each_other() -> None:
    # exactly head-on on the corridor axis, 10 m apart, in a 3 m wide corridor
    crowd = CrowdState.create([[1.0, 1.5], [11.0, 1.5]], [[11.0, 1.5], [1.0, 1.5]])
    world = World(crowd, SocialForce(), Obstacles.box(0, 0, 12, 3), n_robots=0)
    world.reset(np.random.default_rng(0))
    closest, contacts = np.inf, 0
    for _ in range(30):
        contacts += len(world.step().ped_ped)
        p = world.crowd.position
        closest = min(closest, float(np.linalg.norm(p[0] - p[1])))
    p = world.crowd.position
    assert p[0, 0] > 9.0 and p[1, 0] < 3.0  # each reached the other side
    assert contacts == 0 and closest > 0.5  # they passed without touching


def test_walls_repel() -> None:
    crowd = CrowdState.create([[0.5, 0.3]], [[5.0, 0.3]])
    wall = np.array([[[0.0, 0.0], [6.0, 0.0]]])
    v = SocialForce().velocities(crowd, Surroundings(wall, np.zeros((0, 5))), 0.05)
    assert v[0, 1] > 0  # pushed away from the wall at y = 0


def test_robot_is_a_source_of_repulsion() -> None:
    crowd = CrowdState.create([[0.0, 0.0]], [[5.0, 0.0]])
    robot = Surroundings(np.zeros((0, 2, 2)), np.array([[1.0, 0.1, 0.0, 0.0, 0.3]]))
    alone = SocialForce().velocities(crowd, Surroundings.empty(), 0.05)
    near = SocialForce().velocities(crowd, robot, 0.05)
    assert near[0, 0] < alone[0, 0] and near[0, 1] < 0


def test_bad_parameters_are_user_errors() -> None:
    with pytest.raises(UserError, match="allowed"):
        SocialForce({"tua": 0.5})
    with pytest.raises(UserError, match="positive"):
        SocialForce({"tau": 0.0})
