"""examples/clearance_planner.py: a planner from outside the package, named on the CLI and in
YAML, runs through `crowdsim compare` beside a shipped planner."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from crowdsim.cli import main

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
SPEC = "clearance_planner:ClearancePlanner"

SCENE = """\
version: 1
name: tiny_crossing
seed: 0
duration: 2.4
crowd:
  reactive:
    model: social_force
    flows:
      - {kind: crossing, count: 6}
robots:
  - id: digit_0
    backend: lip
    planner: {name: straight}
"""


@pytest.fixture
def importable(monkeypatch: pytest.MonkeyPatch) -> None:
    """examples/ on the import path, as PYTHONPATH=examples gives it to the CLI."""
    monkeypatch.syspath_prepend(str(EXAMPLES))


def _obs(people: list[tuple[float, float]]) -> dict[str, np.ndarray]:
    m = len(people)
    neighbours = np.zeros((1, m, 8, 2))
    neighbours[0, :, :, :] = np.asarray(people, float)[:, None, :]  # standing still
    return {"ego_past": np.zeros((1, 8, 2)), "neighbours": neighbours,
            "neighbour_mask": np.ones((1, m, 8), bool), "goal": np.array([[5.0, 0.0]]),
            "heading": np.zeros(1)}  # fmt: skip


def test_it_keeps_clear_of_a_person_on_the_straight_path(importable: None) -> None:
    import planners

    planner = planners.make_planner(SPEC, speed=0.6, clearance=1.0)
    person = np.array([1.5, 0.0])
    path = planner.plan(_obs([tuple(person)]), samples=3)
    assert path.shape == (1, 3, 8, 2) and path.dtype == np.float32
    assert np.linalg.norm(path[0, 0] - person, axis=-1).min() >= 1.0 - 1e-6
    assert path[0, 0, -1, 0] > 1.0  # still making progress towards the goal
    free = planner.plan(_obs([(0.0, -4.0)]))  # nobody near: straight at the goal
    np.testing.assert_allclose(free[0, 0, :, 1], 0.0, atol=1e-6)
    batched = planner.plan({k: np.concatenate([v, v]) for k, v in _obs([(1.5, 0.0)]).items()})
    np.testing.assert_array_equal(batched[0], batched[1])


def test_compare_runs_it_beside_a_shipped_planner(
    importable: None, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scene = tmp_path / "tiny.yaml"
    scene.write_text(SCENE)
    out = tmp_path / "cmp"
    args = ["compare", str(scene), "--planner", SPEC, "--planner", "straight", "--seeds", "0:2",
            "--backend", "lip", "--out", str(out), "--quiet"]  # fmt: skip
    assert main(args) == 0
    assert SPEC in capsys.readouterr().out
    data = json.loads((out / "compare.json").read_text())
    assert [s["planner"] for s in data["summaries"]] == [SPEC, "straight"]
    mine = data["episodes"][SPEC][0]["robots"]["digit_0"]
    assert mine["path_length"] > 0.5  # it walked (2.4 s)
    assert data["paired_tests"][0]["reference"] == SPEC
    assert f"| {SPEC} | 2 |" in (out / "compare.md").read_text()


def test_yaml_params_reach_it_and_a_bad_name_is_one_line(
    importable: None, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from crowdsim.runner import make_planner
    from crowdsim.scenario import load_scenario

    scene = tmp_path / "tiny.yaml"
    scene.write_text(
        SCENE.replace("{name: straight}", f'{{name: "{SPEC}", params: {{speed: 0.4}}}}')
    )
    planner = make_planner(load_scenario(scene).robots[0].planner)
    assert type(planner).__name__ == "ClearancePlanner" and planner.speed == 0.4
    args = ["compare", str(scene), "--planner", "clearance_planner:NoSuch", "--seeds", "0",
            "--backend", "lip", "--quiet"]  # fmt: skip
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "clearance_planner:NoSuch" in err[0]


def test_its_docstring_example_runs(importable: None) -> None:
    import doctest

    import clearance_planner

    assert doctest.testmod(clearance_planner).failed == 0


def test_an_installed_entry_point_names_it(tmp_path: Path) -> None:
    """A package that declares ``[project.entry-points."crowdsim.planners"]`` (here its
    installed metadata, a dist-info folder) makes its name a planner name, in a fresh
    process as a user's shell would run it."""
    import os
    import subprocess
    import sys

    root = EXAMPLES.parent
    site = tmp_path / "site"
    info = site / "clearance_plugin-0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: clearance-plugin\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[crowdsim.planners]\nclearance = {SPEC}\n")
    scene = tmp_path / "tiny.yaml"
    scene.write_text(SCENE)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), str(EXAMPLES), str(root)])}

    def cli(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, "-m", "crowdsim.cli", *args], cwd=tmp_path,
                              env=env, capture_output=True, text=True, timeout=300)  # fmt: skip

    listed = cli("list", "planners")
    assert listed.returncode == 0 and "clearance" in listed.stdout, listed.stderr[-2000:]
    out = tmp_path / "cmp"
    ran = cli("compare", str(scene), "--planner", "clearance", "--planner", "straight",
              "--seeds", "0", "--backend", "lip", "--out", str(out), "--quiet")  # fmt: skip
    assert ran.returncode == 0, ran.stderr[-2000:]
    data = json.loads((out / "compare.json").read_text())
    assert [s["planner"] for s in data["summaries"]] == ["clearance", "straight"]
