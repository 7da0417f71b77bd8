"""ORCA pedestrians keep off a robot by its seen radius (Digit's legs), not its 0.3 m disc."""

import numpy as np

from crowdsim.pedestrians import CrowdState, Orca, SocialForce
from crowdsim.world import ROBOT_SEEN_RADIUS, Obstacles, World, WorldConfig

ROBOT = np.array([[5.0, 0.0, 0.0, 0.0]])  # standing in the person's way


def _closest(model, config: WorldConfig) -> float:
    """Closest centre distance of a person walking from 10 m at a standing robot (slightly
    off its line, so that it can pass)."""
    crowd = CrowdState.create([[0.0, 0.05]], [[10.0, 0.05]])
    world = World(crowd, model, Obstacles.box(-1, -3, 11, 3), n_robots=1, config=config)
    world.reset(np.random.default_rng(0), robot_positions=ROBOT[:, :2])
    closest = np.inf
    for _ in range(400):
        world.substep(ROBOT)
        closest = min(closest, float(np.linalg.norm(world.pedestrians()[0, :2] - ROBOT[0, :2])))
    return closest


def test_orca_people_keep_the_legs_reach_off_the_robot() -> None:
    seen = _closest(Orca(), WorldConfig())
    disc = _closest(Orca(), WorldConfig(robot_seen_radius=WorldConfig().robot_radius))
    assert ROBOT_SEEN_RADIUS > WorldConfig().robot_radius
    assert seen >= ROBOT_SEEN_RADIUS + 0.25 - 0.02  # the legs' reach plus the person's radius
    assert disc < seen - 0.1  # seen as the disc, they pass closer


def test_the_hm95_potential_has_no_radius() -> None:
    # Helbing & Molnar's potential is of the centres' distance: the seen radius changes nothing
    hm95 = {"fluctuation": 0.0, "robot_avoidance": "hm95"}
    a = _closest(SocialForce(hm95), WorldConfig())
    b = _closest(SocialForce(hm95), WorldConfig(robot_seen_radius=0.3))
    assert a == b


def test_social_force_people_anticipate_the_seen_radius() -> None:
    # the power law's time to collision is to the discs' touching: the legs' reach counts
    seen = _closest(SocialForce({"fluctuation": 0.0}), WorldConfig())
    disc = _closest(SocialForce({"fluctuation": 0.0}), WorldConfig(robot_seen_radius=0.3))
    assert seen >= ROBOT_SEEN_RADIUS + 0.25 - 0.02
    assert disc < seen - 0.1
