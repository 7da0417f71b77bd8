"""A dataset scenario takes its scene's measured obstacles unless ``geometry: false``."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pytest

from crowdsim.data.scene_geometry import load_geometry
from crowdsim.errors import UserError
from crowdsim.runner import run_episode
from crowdsim.scenario import Polygon, load_scenario, scene_obstacles
from crowdsim.world import Obstacles

SCENE = """\
version: 1
name: zara1_tiny
duration: 1.2
crowd:
  dataset: {{scene: zara1{extra}, switch_radius: 2.0, switch_model: social_force}}
obstacles:
  - {{kind: box, center: [8.0, 5.0], size: [0.4, 0.4]}}
robots:
  - {{id: digit_0, start: {start}, goal: [12.9, 11.0], backend: lip,
     planner: {{name: straight}}}}
"""


def _load(tmp_path: Path, extra: str = "", start: str = "[3.0, 5.0]"):
    path = tmp_path / "s.yaml"
    path.write_text(textwrap.dedent(SCENE.format(extra=extra, start=start)))
    return load_scenario(path)


def test_the_scene_geometry_is_on_by_default_and_follows_the_own_obstacles(
    tmp_path, data_dir, monkeypatch
) -> None:
    monkeypatch.setenv("CROWDSIM_DATA", str(data_dir))
    sc = _load(tmp_path)
    obstacles = scene_obstacles(sc)
    measured = load_geometry("zara1").polygons
    assert len(obstacles) == 1 + len(measured) and obstacles[0] == sc.obstacles[0]
    assert all(isinstance(ob, Polygon) for ob in obstacles[1:])
    assert np.allclose(obstacles[1].points, measured[0])
    off = _load(tmp_path, extra=", geometry: false")
    assert scene_obstacles(off) == list(off.obstacles)


def test_geometry_errors_name_the_key_and_the_polygon(tmp_path, data_dir, monkeypatch) -> None:
    monkeypatch.setenv("CROWDSIM_DATA", str(data_dir))
    with pytest.raises(UserError, match=r"robots\[0\]\.start: got \[5\.0, 10\.0\]; inside or "
                       r"within 0\.3 m of polygon \d+ of the zara1 scene geometry"):  # fmt: skip
        _load(tmp_path, start="[5.0, 10.0]")
    (tmp_path / "f.txt").write_text("0 1 0.0 0.0\n10 1 0.5 0.0\n")
    text = SCENE.format(extra="", start="[3.0, 5.0]").replace(
        "scene: zara1", "files: [f.txt], geometry: true"
    )
    (tmp_path / "files.yaml").write_text(text)
    with pytest.raises(UserError, match="'geometry: true' needs a scene with a measured geometry"):
        load_scenario(tmp_path / "files.yaml")


@pytest.mark.parametrize("backend", ["lip", "mujoco"])
def test_both_backends_run_with_the_measured_obstacles(
    tmp_path, data_dir, monkeypatch, backend: str
) -> None:
    """The env's world, the robot stack and the record hold the outline of the obstacles."""
    monkeypatch.setenv("CROWDSIM_DATA", str(data_dir))
    sc = _load(tmp_path)
    res = run_episode(sc, backend=backend, duration=1.2)
    polys = tuple(np.array(ob.points if isinstance(ob, Polygon) else ob.corners())
                  for ob in scene_obstacles(sc))  # fmt: skip
    expected = Obstacles(polygons=polys).all_segments()
    assert np.allclose(res.record.obstacles, expected)
    m = res.metrics["robots"]["digit_0"]
    assert m["collisions"]["robot_hit_obstacle"] == 0 and m["path_length"] > 0
    assert 0.0 < m["min_obstacle_clearance"] < 10.0  # the metrics see them
    from crowdsim.render.scene import build_scene  # the playback draws every outline edge

    paths = build_scene(res.record, robot_fps=None).object_paths()
    drawn = [p for p in paths if "/obstacles/" in p]
    assert len(drawn) == expected.shape[0]


def test_reactive_pedestrians_walk_round_the_measured_obstacles_not_through() -> None:
    """Social-force people on the ZARA1 walkway head for goals behind the northern obstacles:
    Pymunk's static polygons stop them (clearance >= their radius, less the solver's slop)."""
    from crowdsim.pedestrians import CrowdState, SocialForce
    from crowdsim.world import World

    obstacles = Obstacles(polygons=load_geometry("zara1").polygons)
    starts = np.array([[x, 5.5] for x in np.linspace(2.0, 10.0, 8)])
    goals = starts + [0.0, 6.0]  # inside the obstacles north of the walkway
    crowd = CrowdState.create(starts, goals)
    world = World(crowd, SocialForce(), obstacles, n_robots=1)
    world.reset(np.random.default_rng(0), robot_positions=np.array([[30.0, 30.0]]))
    closest = np.inf
    for _ in range(160):  # 8 s
        world.substep(np.array([[30.0, 30.0, 0.0, 0.0]]))
        pos = world.pedestrians()[:, :2]
        closest = min(closest, float((obstacles.clearance(pos) - crowd.radius).min()))
    assert closest > -0.02
    assert (world.pedestrians()[:, 1] > 6.5).any()  # they did walk up against them
