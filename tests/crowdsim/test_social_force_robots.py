"""How social-force people perceive a robot: HM95's potential alone lets a person walk into a
robot it heads at; Karamouzas et al.'s power law ("power_law", the default) makes it slow down
and step aside before the discs touch (crowdsim/pedestrians/social_force.py)."""

from __future__ import annotations

import numpy as np
import pytest

from crowdsim.errors import UserError
from crowdsim.pedestrians import CrowdState, SocialForce, Surroundings
from crowdsim.world import Obstacles, World, WorldConfig

TOUCH = 0.3 + 0.25  # m: the robot's contact disc plus the person's


def _closest(avoidance: str, offset: float, robot_speed: float, seed: int = 0) -> float:
    """Closest centre distance of a person walking at 1.34 m/s from x = 0 to 12 m, ``offset``
    off the line of a robot standing at x = 8 m (or walking at it at ``robot_speed``)."""
    crowd = CrowdState.create([[0.0, offset]], [[12.0, offset]])
    model = SocialForce({"robot_avoidance": avoidance})
    world = World(crowd, model, Obstacles.box(-1, -3, 13, 3), n_robots=1, config=WorldConfig())
    robot = np.array([[8.0, 0.0, -robot_speed, 0.0]])
    world.reset(np.random.default_rng(seed), robot_positions=robot[:, :2])
    closest = np.inf
    for _ in range(int(12.0 / world.config.substep)):
        robot[0, 0] += robot[0, 2] * world.config.substep
        world.substep(robot.copy())
        closest = min(closest, float(np.linalg.norm(world.pedestrians()[0, :2] - robot[0, :2])))
    return closest


@pytest.mark.parametrize("offset", [0.05, 0.3])
@pytest.mark.parametrize("robot_speed", [0.0, 0.5])
def test_a_person_heading_at_a_robot_keeps_clear_of_it(offset, robot_speed) -> None:
    anticipating = _closest("power_law", offset, robot_speed)
    hm95 = _closest("hm95", offset, robot_speed)
    # the seen disc (0.45 m legs' reach + 0.25 m) less a few cm of the truncated force
    assert anticipating > WorldConfig().robot_seen_radius + 0.25 - 0.05
    assert hm95 < anticipating - 0.03
    if robot_speed == 0.0:
        assert hm95 < TOUCH  # HM95 alone: the person walks into a standing robot's disc


def _velocity(avoidance: str, person: list, robot: list) -> np.ndarray:
    crowd = CrowdState.create([person[:2]], [[person[0] + 10.0 * np.sign(person[2]), person[1]]])
    crowd.velocity[0] = person[2:]
    agents = np.array([robot + [WorldConfig().robot_seen_radius]])
    params = {"robot_avoidance": avoidance, "fluctuation": 0.0}
    return SocialForce(params).velocities(crowd, Surroundings(np.zeros((0, 2, 2)), agents), 0.05)


def test_the_anticipation_acts_seconds_before_contact() -> None:
    # 3 m ahead, 0.2 m to the side, closing at 1.3 m/s: about 1.8 s to contact
    person, robot = [0.0, 0.2, 1.3, 0.0], [3.0, 0.0, 0.0, 0.0]
    extra = (_velocity("power_law", person, robot)[0] - _velocity("hm95", person, robot)[0]) / 0.05
    assert extra[0] < -0.2  # m/s^2: brakes (HM95's potential is nil at 3 m)
    assert extra[1] > 0.05  # and steps to the side it is already on


def test_no_anticipation_when_not_closing() -> None:
    # a robot behind the person, or walking away from it as fast: HM95's term only, bitwise
    for robot in ([-2.0, 0.0, 0.0, 0.0], [2.0, 0.0, 1.3, 0.0]):
        person = [0.0, 0.1, 1.3, 0.0]
        np.testing.assert_array_equal(
            _velocity("power_law", person, robot), _velocity("hm95", person, robot)
        )


def test_robot_avoidance_is_checked() -> None:
    with pytest.raises(UserError, match="robot_avoidance must be one of hm95, power_law"):
        SocialForce({"robot_avoidance": "ttc"})
    with pytest.raises(UserError, match="numbers"):
        SocialForce({"ttc_k": "large"})
    with pytest.raises(UserError, match="positive"):
        SocialForce({"ttc_tau0": 0.0})


def test_a_scenario_names_the_old_behaviour() -> None:
    from crowdsim.scenario import validate_scenario
    from crowdsim.scenario_scene import scenario_scene

    def model_of(params: dict) -> SocialForce:
        crowd = {"reactive": {"model": "social_force", "params": params,
                              "flows": [{"kind": "crossing", "count": 4}]}}  # fmt: skip
        robot = {"backend": "lip", "planner": {"name": "straight"}}
        sc = validate_scenario({"version": 1, "name": "x", "crowd": crowd, "robots": [robot]})
        return scenario_scene(sc, seed=0, n_steps=2).model

    assert model_of({}).params.robot_avoidance == "power_law"
    old = model_of({"robot_avoidance": "hm95", "tau": 0.5})
    assert old.params.robot_avoidance == "hm95" and old.params.tau == 0.5
