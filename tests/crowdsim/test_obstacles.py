"""A box between start and goal: the stack walks round it (both backends), never through."""

from __future__ import annotations

import numpy as np
import pytest

from crowdsim.routing import route_waypoint
from crowdsim.runner import run_episode
from crowdsim.scenario import load_scenario
from crowdsim.world import Obstacles

BOX_SCENE = """
version: 1
name: box_detour
duration: {duration}
crowd:
  reactive: {{model: social_force, flows: []}}
obstacles:
  - {{kind: box, center: [3.0, 0.0], size: [1.0, {length}]}}
robots:
  - {{id: digit_0, start: [0.0, 0.0], goal: [6.0, 0.0], backend: {backend},
     planner: {{name: cvae, checkpoint: zara1_stl}}}}
"""


def test_route_goes_round_the_box_and_keeps_its_clearance() -> None:
    box = np.array([[2.5, -1.5], [3.5, -1.5], [3.5, 1.5], [2.5, 1.5]])
    obstacles = Obstacles(polygons=(box,))
    here, goal = np.zeros(2), np.array([6.0, 0.0])
    seen = []
    for _ in range(12):  # hop from corner to corner
        w = route_waypoint(here, goal, obstacles, clearance=0.6)
        seen.append(w)
        if np.allclose(w, goal):
            break
        here = w
    assert np.allclose(seen[-1], goal) and len(seen) == 3  # two corners, then the goal
    assert all(abs(w[1]) > 1.5 + 0.6 for w in seen[:-1])
    assert np.allclose(route_waypoint(here, goal, obstacles, 0.6), goal)  # in sight
    # a wall with the goal behind it: round one of its ends
    wall = Obstacles(segments=np.array([[[3.0, -2.0], [3.0, 2.0]]]))
    w = route_waypoint(np.zeros(2), goal, wall, clearance=0.6)
    assert abs(w[1]) > 2.0


def _episode(tmp_path, backend: str, duration: float, length: float):
    path = tmp_path / "box.yaml"
    path.write_text(BOX_SCENE.format(duration=duration, length=length, backend=backend))
    return run_episode(load_scenario(path), seed=0)


@pytest.mark.parametrize(("backend", "length"), [("lip", 8.0), ("lip", 3.0), ("mujoco", 3.0)])
def test_stack_walks_round_a_box_on_both_backends(tmp_path, backend: str, length: float) -> None:
    """The issue's 1 m x 8 m box on the LIP; a 1 m x 3 m one for Digit in MuJoCo (CPU)."""
    res = _episode(tmp_path, backend, duration=40.0, length=length)
    m = res.metrics["robots"]["digit_0"]
    com = res.record.robots["digit_0"].com
    com = com[~np.isnan(com[:, 0])]
    inside = (np.abs(com[:, 0] - 3.0) < 0.5 + 0.3) & (np.abs(com[:, 1]) < 0.5 * length + 0.3)
    assert not inside.any()  # the CoM disc never overlaps the box
    assert m["reached_goal"] and m["falls"] == 0
    assert m["collisions"]["robot_hit_obstacle"] == 0
    assert np.abs(com[:, 1]).max() > 0.5 * length  # it went round
