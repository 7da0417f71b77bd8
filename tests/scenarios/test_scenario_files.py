"""Every shipped scenario validates and runs in a short form (lip mostly, one MuJoCo)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from crowdsim.runner import run_episode
from crowdsim.scenario import builtin_scenario_path, load_scenario

ROOT = Path(__file__).parents[2]
FILES = sorted((ROOT / "scenarios").glob("*.yaml")) + [builtin_scenario_path("demo")]
DATASET = {"zara1_substitution", "univ_substitution", "zara1_fig5", "univ_fig5", "mixed_zara1",
           "zara1_two_robots", "zara1_four_robots", "zara1_with_flow",
           "zara1_geometry"}  # fmt: skip
MUJOCO_SHORT = "zara1_fig5"  # the one file run with its MuJoCo backend in CI


def test_the_issue_scenarios_are_shipped() -> None:
    names = {p.stem for p in FILES}
    needed = {"zara1_substitution", "univ_substitution", "crossing", "corridor", "circle_swap",
              "mixed_zara1", "two_robots", "demo", "zara1_fig5", "univ_fig5", "head_on",
              "zara1_two_robots", "zara1_four_robots", "zara1_with_flow",
           "zara1_geometry"}  # fmt: skip
    assert needed <= names


@pytest.mark.parametrize("path", FILES, ids=[p.stem for p in FILES])
def test_scenario_validates_and_runs_short(path: Path, request, monkeypatch) -> None:
    if path.stem in DATASET:
        data = request.getfixturevalue("data_dir")
        monkeypatch.setenv("CROWDSIM_DATA", str(data))
    sc = load_scenario(path)
    assert sc.name == path.stem
    backend = None if path.stem == MUJOCO_SHORT else "lip"
    res = run_episode(sc, backend=backend, duration=1.6)
    assert res.record.n_frames >= 2
    assert set(res.metrics["robots"]) == set(sc.robot_ids)
    for rid in sc.robot_ids:
        track = res.record.robots[rid]
        assert np.isfinite(track.com[: res.record.n_frames]).all()
        assert res.metrics["robots"][rid]["path_length"] > 0.0
    if sc.crowd.dataset is not None and sc.crowd.dataset.substitute is not None:
        assert res.metrics["substituted_id"] is not None
        for rid, robot in zip(sc.robot_ids, sc.robots, strict=True):
            if robot.substitute is not False:  # each substituting robot: its own ADE
                assert res.metrics["robots"][rid]["ade"] is not None
                assert res.metrics["robots"][rid]["substituted_id"] is not None
