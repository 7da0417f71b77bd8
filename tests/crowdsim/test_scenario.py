"""Scenario schema: loading, overrides, and one-line errors naming file, line, key, value."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from crowdsim.errors import UserError
from crowdsim.scenario import (
    Scenario,
    apply_override,
    builtin_scenario_path,
    load_scenario,
    point_blocked,
)

GOOD = """\
version: 1
name: tiny
seed: 3
duration: 4.0
crowd:
  reactive:
    model: social_force
    flows:
      - {kind: crossing, count: 4}
obstacles:
  - {kind: box, center: [3.0, 4.0], size: [1.0, 1.0]}
robots:
  - id: digit_0
    start: [0.0, 0.0]
    goal: [6.0, 0.0]
    backend: lip
    planner: {name: straight}
"""


def write(tmp_path: Path, text: str, name: str = "s.yaml") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def error_of(path: Path, overrides: tuple[str, ...] = ()) -> str:
    with pytest.raises(UserError) as info:
        load_scenario(path, overrides)
    message = str(info.value)
    assert "\n" not in message
    return message


def test_good_scenario_loads(tmp_path: Path) -> None:
    sc = load_scenario(write(tmp_path, GOOD))
    assert isinstance(sc, Scenario)
    assert sc.name == "tiny" and sc.seed == 3 and sc.duration == 4.0
    assert sc.robot_ids == ["digit_0"]
    assert sc.crowd.reactive is not None and sc.crowd.reactive.count == 4
    assert sc.base_dir == tmp_path.resolve()


def test_overrides_parse_yaml_values_and_index_paths(tmp_path: Path) -> None:
    path = write(tmp_path, GOOD)
    sc = load_scenario(
        path,
        [
            "duration=2.5",
            "robots.0.backend=mujoco",
            "robots[0].goal=[5, 1]",
            "crowd.reactive.flows.0.count=7",
            "crowd.reactive.flows.0.offset=[1, 2]",
            "world.substep=0.1",
        ],
    )
    assert sc.duration == 2.5
    assert sc.robots[0].backend == "mujoco"
    assert sc.robots[0].goal == (5.0, 1.0)
    assert sc.crowd.reactive.flows[0].count == 7
    assert sc.crowd.reactive.flows[0].offset == (1.0, 2.0)
    assert sc.world.substep == 0.1


def test_override_appends_a_robot() -> None:
    data = {"robots": [{"start": [0, 0], "goal": [1, 0]}]}
    apply_override(data, "robots.1={start: [0, 1], goal: [2, 1], planner: {name: straight}}")
    assert len(data["robots"]) == 2 and data["robots"][1]["goal"] == [2, 1]


def test_unknown_key_names_path_line_and_allowed(tmp_path: Path) -> None:
    text = GOOD.replace("    backend: lip\n", "    backend: lip\n    speed: 2\n")
    msg = error_of(write(tmp_path, text))
    assert "s.yaml:17:" in msg
    assert "robots[0].speed: unknown key" in msg
    assert "goal_tolerance" in msg and "backend" in msg


def test_wrong_type_names_value_and_allowed(tmp_path: Path) -> None:
    msg = error_of(write(tmp_path, GOOD.replace("backend: lip", "backend: wheels")))
    assert "s.yaml:16: robots[0].backend: got 'wheels'" in msg
    assert "allowed: mujoco, lip" in msg
    msg = error_of(write(tmp_path, GOOD.replace("duration: 4.0", "duration: soon")))
    assert "s.yaml:4: duration: got 'soon'" in msg and "number" in msg


def test_error_from_an_override_names_it(tmp_path: Path) -> None:
    msg = error_of(write(tmp_path, GOOD), ("crowd.reactive.flows.0.kind=spiral",))
    assert "override crowd.reactive.flows.0.kind=spiral" in msg
    assert "allowed: crossing, corridor, circle" in msg


def test_missing_file_and_bad_yaml(tmp_path: Path) -> None:
    msg = error_of(tmp_path / "nope.yaml")
    assert "nope.yaml: scenario file not found" in msg
    msg = error_of(write(tmp_path, "version: 1\nname: [unclosed\n"))
    assert "invalid YAML" in msg


def test_missing_dataset_file(tmp_path: Path) -> None:
    text = (
        "version: 1\nname: d\ncrowd:\n  dataset:\n    files: [missing.txt]\n"
        "    substitute: auto\nrobots:\n  - {substitute: true, planner: {name: straight}}\n"
    )
    msg = error_of(write(tmp_path, text))
    assert "s.yaml:5: crowd.dataset.files[0]" in msg and "missing.txt" in msg
    assert "not found" in msg


def test_missing_checkpoint(tmp_path: Path) -> None:
    text = GOOD.replace("{name: straight}", "{name: cvae, checkpoint: nothing_here}")
    msg = error_of(write(tmp_path, text))
    assert "robots[0].planner.checkpoint: got 'nothing_here'" in msg


def test_goal_inside_an_obstacle(tmp_path: Path) -> None:
    msg = error_of(write(tmp_path, GOOD), ("robots.0.goal=[3.2, 4.1]",))
    assert "robots[0].goal: got [3.2, 4.1]" in msg and "obstacles[0]" in msg
    msg = error_of(write(tmp_path, GOOD.replace("goal: [6.0, 0.0]", "goal: [3.0, 4.0]")))
    assert "s.yaml:15: robots[0].goal" in msg


def test_version_and_required_keys(tmp_path: Path) -> None:
    assert "version: got 2; allowed: 1" in error_of(
        write(tmp_path, GOOD.replace("version: 1", "version: 2"))
    )
    no_robots = GOOD.split("robots:")[0]
    assert "robots: missing required key" in error_of(write(tmp_path, no_robots))
    msg = error_of(write(tmp_path, GOOD.replace("    goal: [6.0, 0.0]\n", "")))
    assert "robots[0]" in msg and "both 'start' and 'goal'" in msg
    no_flow = GOOD.replace("    start: [0.0, 0.0]\n    goal: [6.0, 0.0]\n", "")
    no_flow = no_flow.split("crowd:")[0] + "obstacles:" + no_flow.split("obstacles:")[1]
    assert "no crowd.reactive flow" in error_of(write(tmp_path, no_flow))


def test_substitution_needs_dataset_substitute(tmp_path: Path) -> None:
    text = GOOD.replace("    start: [0.0, 0.0]\n    goal: [6.0, 0.0]\n", "    substitute: true\n")
    msg = error_of(write(tmp_path, text))
    assert "crowd.dataset.substitute" in msg


def test_point_blocked_geometry() -> None:
    sc = load_scenario(builtin_scenario_path("demo"), ["robots.0.planner={name: straight}"])
    assert sc.obstacles == []
    from crowdsim.scenario import Box, Segment

    box = Box(center=(0.0, 0.0), size=(2.0, 2.0))
    wall = Segment(points=[(5.0, -1.0), (5.0, 1.0)])
    assert point_blocked((0.2, 0.1), [box], 0.3) == 0
    assert point_blocked((1.2, 0.0), [box], 0.3) == 0  # within clearance of the edge
    assert point_blocked((1.5, 0.0), [box], 0.3) == -1
    assert point_blocked((5.1, 0.0), [box, wall], 0.3) == 1
