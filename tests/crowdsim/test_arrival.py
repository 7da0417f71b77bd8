"""What people do at their goal (``arrival``, crowdsim/pedestrians/grid.py): with "hold" the
goal is a point a displaced person walks back to; with "wait" an arrived person waits in a
zone around it; with "yield" (the default) it also steps out of a robot's way."""

from __future__ import annotations

import numpy as np
import pytest

from crowdsim.errors import UserError
from crowdsim.pedestrians import CrowdState, Orca, SocialForce, Surroundings
from crowdsim.world import Obstacles, World, WorldConfig

MODELS = (SocialForce, Orca)


def _robot_walks_to_the_persons_goal(model_cls, arrival: str, seed: int = 0):
    """A person standing at its goal (the origin); a robot walks at it at 0.3 m/s along a line
    0.1 m off, from 4 m away, and stops on the goal. Returns the closest centre distance and
    the distance at the end (25 s)."""
    crowd = CrowdState.create([[0.0, 0.0]], [[0.0, 0.0]])
    world = World(crowd, model_cls({"arrival": arrival}), Obstacles.box(-6, -3, 3, 3),
                  n_robots=1, config=WorldConfig())  # fmt: skip
    robot = np.array([[-4.0, 0.1, 0.3, 0.0]])
    world.reset(np.random.default_rng(seed), robot_positions=robot[:, :2])
    dt = world.config.substep
    closest = np.inf
    for _ in range(int(25.0 / dt)):
        if robot[0, 0] >= 0.0:
            robot[0, 2] = 0.0
        robot[0, 0] += robot[0, 2] * dt
        world.substep(robot.copy())
        closest = min(closest, float(np.linalg.norm(world.pedestrians()[0, :2] - robot[0, :2])))
    return closest, float(np.linalg.norm(world.pedestrians()[0, :2] - robot[0, :2]))


@pytest.mark.parametrize("model_cls", MODELS)
def test_an_arrived_person_makes_room_for_a_robot_walking_to_its_spot(model_cls) -> None:
    closest, end = _robot_walks_to_the_persons_goal(model_cls, "yield")
    held_closest, held_end = _robot_walks_to_the_persons_goal(model_cls, "hold")
    seen = WorldConfig().robot_seen_radius + 0.25  # the discs as the people see them touch
    assert held_end < seen + 0.25  # held to its goal: it stays in the robot's way
    assert end > seen + 0.6  # it stepped aside: out of the robot's way by 0.6 m
    assert closest > held_closest + 0.3


def _velocity_after_arriving(model_cls, arrival: str, moved_to, new_goal=None) -> np.ndarray:
    """A person arrives at its goal (the origin) in one call, is then moved to ``moved_to``
    (and its goal to ``new_goal``); its planned velocity from there, standing, no one near."""
    params = {"arrival": arrival}
    params["fluctuation" if model_cls is SocialForce else "perturbation"] = 0.0
    model = model_cls(params)
    crowd = CrowdState.create([[0.1, 0.0]], [[0.0, 0.0]])
    model.reset(crowd, np.random.default_rng(0))
    model.velocities(crowd, Surroundings.empty(), 0.05)
    crowd.position[0] = moved_to
    if new_goal is not None:
        crowd.goal[0] = new_goal
    return model.velocities(crowd, Surroundings.empty(), 0.05)[0]


@pytest.mark.parametrize("model_cls", MODELS)
def test_a_waiting_person_does_not_walk_back_inside_its_zone(model_cls) -> None:
    for arrival in ("wait", "yield"):
        np.testing.assert_array_equal(
            _velocity_after_arriving(model_cls, arrival, [0.9, 0.0]), [0.0, 0.0]
        )
        back = _velocity_after_arriving(model_cls, arrival, [2.5, 0.0])  # 0.5 m beyond it
        assert back[0] < -0.01 and abs(back[1]) < 1e-12
    assert _velocity_after_arriving(model_cls, "hold", [0.9, 0.0])[0] < -0.01


@pytest.mark.parametrize("model_cls", MODELS)
def test_a_new_goal_is_sought_after_waiting_at_the_old_one(model_cls) -> None:
    # the mixed model's way back to a recording moves the goal: the person seeks it
    v = _velocity_after_arriving(model_cls, "yield", [0.1, 0.0], new_goal=[1.0, 0.0])
    assert v[0] > 0.01


@pytest.mark.parametrize("model_cls", MODELS)
def test_nobody_arrived_means_the_old_trajectories_bitwise(model_cls) -> None:
    # two people walking past each other and a robot, goals 10 m away: nobody arrives
    def run(arrival: str) -> np.ndarray:
        crowd = CrowdState.create([[0.0, 0.0], [6.0, 0.2]], [[10.0, 0.0], [-4.0, 0.2]])
        world = World(crowd, model_cls({"arrival": arrival}), Obstacles.box(-6, -3, 12, 3),
                      n_robots=1)  # fmt: skip
        robot = np.array([[3.0, -1.0, 0.0, 0.4]])
        world.reset(np.random.default_rng(3), robot_positions=robot[:, :2])
        out = []
        for _ in range(80):
            robot[0, 1] += 0.4 * world.config.substep
            world.substep(robot.copy())
            out.append(world.pedestrians().copy())
        return np.array(out)

    np.testing.assert_array_equal(run("yield"), run("hold"))


@pytest.mark.parametrize("model_cls", MODELS)
def test_arrival_is_checked(model_cls) -> None:
    with pytest.raises(UserError, match="arrival must be one of hold, wait, yield"):
        model_cls({"arrival": "stay"})
    with pytest.raises(UserError, match="wait_radius must be a positive number"):
        model_cls({"wait_radius": 0.0})


@pytest.mark.parametrize("model", ["social_force", "orca"])
def test_a_scenario_names_the_old_behaviour(model) -> None:
    from crowdsim.scenario import validate_scenario
    from crowdsim.scenario_scene import scenario_scene

    def params_of(params: dict):
        crowd = {"reactive": {"model": model, "params": params,
                              "flows": [{"kind": "corridor", "count": 4}]}}  # fmt: skip
        robot = {"backend": "lip", "planner": {"name": "straight"}}
        sc = validate_scenario({"version": 1, "name": "x", "crowd": crowd, "robots": [robot]})
        return scenario_scene(sc, seed=0, n_steps=2).model.params

    assert params_of({}).arrival == "yield"
    assert params_of({"arrival": "hold"}).arrival == "hold"


@pytest.mark.parametrize("model_cls", MODELS)
def test_the_mixed_models_people_do_not_wait(model_cls) -> None:
    # they leave at their goal and rejoin their recording at a moving point: "hold", bitwise
    from crowdsim.data.reader import Tracks
    from crowdsim.pedestrians import MixedModel, ReplayModel

    pos = np.stack([np.arange(10) * 0.5, np.zeros(10)], axis=1)[:, None, :]
    replay = ReplayModel(Tracks("line", np.arange(10) * 10, np.array([1]), pos))
    assert MixedModel(replay, model_cls()).reactive.params.arrival == "hold"
