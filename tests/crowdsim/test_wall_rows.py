"""The MPC's wall barrier points (crowdsim/wall_rows.py) and the LIP stack in a doorway: a
robot started in a 1.0 m passage gets out without touching, passes a gap it fits through and
stays out of one it does not."""

from __future__ import annotations

import numpy as np
import pytest

import crowdsim.robot_backends as rb
from crowdsim.runner import run_episode
from crowdsim.scenario import load_scenario
from crowdsim.wall_rows import wall_points
from crowdsim.world import Obstacles

R, REACH = 0.7, 0.35  # the stack's barrier disc; robot radius + wall half thickness


def _barrier_holds(point: np.ndarray, pts: np.ndarray) -> bool:
    return bool((np.linalg.norm(pts[:, :2] - point, axis=1) >= R - 1e-9).all())


def _passage(width: float, length: float = 6.0) -> np.ndarray:
    h = width / 2
    return np.array([[[-length, -h], [length, -h]], [[-length, h], [length, h]]])


def test_a_passage_gets_rows_on_both_sides_and_its_centre_holds_the_barrier() -> None:
    """1.0 m between the walls: the 0.7 m disc cannot hold anywhere against points on the
    walls; here the centre band holds it and a CoM near either wall does not."""
    for off in (0.0, 0.03, -0.04):
        pts, nearest = wall_points(np.array([0.0, off]), _passage(1.0), R, REACH)
        assert nearest == pytest.approx(0.5 - abs(off))
        assert (pts[:, 1] > 0).any() and (pts[:, 1] < 0).any()  # both sides
        assert _barrier_holds(np.array([0.0, 0.0]), pts)
        for y in (0.5 - REACH - 0.05, -(0.5 - REACH - 0.05)):  # 5 cm from touching
            assert not _barrier_holds(np.array([0.0, y]), pts)
    # wide passages and single walls keep the full disc: the points lie on the walls
    for walls in (_passage(3.0), _passage(3.0)[:1]):
        pts, _ = wall_points(np.zeros(2), walls, R, REACH)
        assert np.allclose(np.abs(pts[:, 1]), 1.5)


def test_a_passage_too_narrow_for_digit_keeps_the_full_disc() -> None:
    pts, _ = wall_points(np.zeros(2), _passage(0.8), R, REACH)
    assert np.allclose(np.abs(pts[:, 1]), 0.4)  # on the walls: the barrier keeps Digit out


def test_two_edges_of_one_corner_are_one_side() -> None:
    """The nearest two segments are a box corner's edges (one side); the wall across gets
    the second row set, not the corner's other edge."""
    box = np.array([[0.5, -3.0], [3.0, -3.0], [3.0, -0.5], [0.5, -0.5]])
    obstacles = Obstacles(segments=np.array([[[-3.0, 0.55], [3.0, 0.55]]]), polygons=(box,))
    here = np.array([0.1, -0.05])  # 0.45-0.6 m from the corner (0.5, -0.5) and the wall
    pts, _ = wall_points(here, obstacles.all_segments(), R, REACH)
    assert (pts[:, 1] > 0.3).any(), "the wall across has rows"
    assert _barrier_holds(here + np.array([-0.2, 0.05]), pts)  # the way out is open


def test_a_concave_corner_keeps_the_full_disc() -> None:
    """Two walls meeting at a right angle: nothing passes between them, no margin given."""
    walls = np.array([[[0.0, 0.0], [4.0, 0.0]], [[0.0, 0.0], [0.0, 4.0]]])
    pts, _ = wall_points(np.array([0.6, 0.6]), walls, R, REACH)
    on_wall = (np.abs(pts[:, 0]) < 1e-9) | (np.abs(pts[:, 1]) < 1e-9)
    assert on_wall.all()


def test_side_points_stay_on_their_segment() -> None:
    wall = np.array([[[0.0, 1.0], [0.2, 1.0]]])  # 0.2 m long: no point beyond its ends
    pts, _ = wall_points(np.array([0.1, 0.0]), wall, R, REACH)
    assert ((pts[:, 0] >= -1e-9) & (pts[:, 0] <= 0.2 + 1e-9)).all()
    assert wall_points(np.array([0.1, -3.0]), wall, R, REACH)[0].shape == (0, 4)  # far


def _walk_through(width: float, steps: int = 30) -> tuple[list[float], list]:
    """The LIP stack on a straight path along y = 0 through a gap of ``width`` in a wall at
    x = 2 (two 0.4 m thick boxes), goal at x = 6."""
    h = width / 2
    boxes = (np.array([[1.8, h], [2.2, h], [2.2, 4.0], [1.8, 4.0]]),
             np.array([[1.8, -4.0], [2.2, -4.0], [2.2, -h], [1.8, -h]]))  # fmt: skip
    robot = rb.mpc_lip_backend()
    robot.set_obstacles(Obstacles(polygons=boxes))
    robot.reset(np.zeros(2), 0.0)
    xs = []
    for _ in range(steps):
        s = robot.state()
        path = np.column_stack([s.x + 0.3 * np.arange(1, 9), np.zeros(8)])
        robot.begin_step(path, np.array([6.0, 0.0]), np.zeros((0, 4)))
        for _ in range(8):
            xs.append(robot.advance(0.05, np.zeros((0, 4))).x)
        robot.end_step()
    return xs, robot.contacts


def test_the_lip_stack_passes_a_gap_it_fits_and_stops_before_one_it_does_not() -> None:
    xs, contacts = _walk_through(1.0)
    assert max(xs) > 3.5 and contacts == []  # through the 1.0 m gap (the disc is 1.4 m)
    xs, contacts = _walk_through(0.8)
    assert max(xs) < 1.8 - 0.3 and contacts == []  # 0.8 m: Digit stops short, untouched


DOORWAY = """
version: 1
name: doorway
duration: 16.0
crowd:
  reactive: {{model: social_force, flows: []}}
obstacles:
  - {{kind: box, center: [0.0, 2.3], size: [0.4, 3.6]}}
  - {{kind: box, center: [0.0, -2.3], size: [0.4, 3.6]}}
robots:
  - {{id: digit_0, start: {start}, goal: [3.0, 2.5], backend: lip, planner: {{name: straight}}}}
"""


@pytest.mark.parametrize("start", [[0.0, 0.0], [0.0, 0.03], [-0.1, -0.04]])
def test_a_robot_started_in_a_doorway_gets_out_without_touching(tmp_path, start) -> None:
    """A 1.0 m doorway between two boxes (0.4 m thick), Digit started in it (a start the
    scene checks allow: 0.47-0.5 m from both sides), its goal beyond and to the side; the
    whole stack on the LIP backend (route goals, MPC, the CoM disc stopped at walls)."""
    path = tmp_path / "doorway.yaml"
    path.write_text(DOORWAY.format(start=start))
    res = run_episode(load_scenario(path), seed=0)
    m = res.metrics["robots"]["digit_0"]
    assert m["collisions"]["total"] == 0, m["collisions"]["events"]
    assert m["reached_goal"] and m["success"]
