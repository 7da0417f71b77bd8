"""Acceptance: a small sweep of the real runner (lip backend) through a local Ray runtime
equals the same episodes run one by one; the CLI end to end, with resume and failures."""

from __future__ import annotations

import math
import os
from pathlib import Path

import pytest

from crowdsim.cli import main
from crowdsim.metrics import flatten_metrics
from crowdsim.runner import run_episode
from crowdsim.scenario import load_scenario
from crowdsim.sweep import expand_tasks, run_sweep
from crowdsim.sweep.store import META_COLUMNS, is_timing, read_rows

SCENARIOS = Path(__file__).resolve().parents[3] / "scenarios"
PAIR = [SCENARIOS / "crossing.yaml", SCENARIOS / "corridor.yaml"]
# short episodes with the learned planner (a shipped checkpoint: torch inference in every
# step, in the test process and in the Ray workers alike)
SHORT = ["duration=3.2", "robots.0.planner={name: cvae, checkpoint: univ_stl}"]


def _equal(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b and type(a) is type(b)


def test_ray_sweep_rows_equal_episodes_run_one_by_one(tmp_path, monkeypatch) -> None:
    ray = pytest.importorskip("ray")
    monkeypatch.setenv("RAY_USAGE_STATS_ENABLED", "1")  # the executor must turn it off
    tasks = expand_tasks(PAIR, [0, 1, 2], SHORT, backend="lip")
    assert len(tasks) == 6
    result = run_sweep(tasks, tmp_path, workers=2, executor="ray")
    assert result.failed == 0, [r["error"] for r in result.rows]
    assert not ray.is_initialized()  # a short-lived local runtime: gone with the sweep
    assert os.environ["RAY_USAGE_STATS_ENABLED"] == "0"
    rows = read_rows(tmp_path)  # read back from episodes.parquet
    assert len(rows) == 6
    for task, row in zip(tasks, rows, strict=True):
        assert (row["task_id"], row["seed"], row["scenario"]) == (
            task.task_id, task.seed, task.scenario,
        )  # fmt: skip
        sc = load_scenario(task.scenario_file, list(task.overrides))
        alone = flatten_metrics(run_episode(sc, seed=task.seed, backend="lip").metrics)
        metrics = {k: v for k, v in row.items() if k not in META_COLUMNS and not is_timing(k)}
        expected = {k: v for k, v in alone.items() if k not in META_COLUMNS and not is_timing(k)}
        assert metrics.keys() >= expected.keys()
        diff = {k: (metrics[k], v) for k, v in expected.items() if not _equal(metrics[k], v)}
        assert not diff, (task.scenario, task.seed, diff)
        assert expected["digit_0.path_length"] > 0.5  # the robot walked
    # different seeds give different episodes (the seed reaches the episode)
    assert len({r["digit_0.min_distance"] for r in rows}) > 3


def test_cli_sweep_resumes_and_records_failures(tmp_path, capsys) -> None:
    out = tmp_path / "sweep"
    base = ["sweep", str(PAIR[1]), "--seeds", "0:2", "--backend", "lip", "--out", str(out)]
    base += [f"--set={s}" for s in SHORT]
    assert main([*base, "--quiet"]) == 0
    first = read_rows(out)
    assert len(first) == 2 and all(r["status"] == "ok" for r in first)
    # an unknown key is refused before anything runs
    assert main([*base, "--seeds", "0:3", "--set", "mpc_bad=1"]) == 2
    capsys.readouterr()
    # a larger sweep into the same folder: 3 seeds x 2 MPC settings. {} is the default, so
    # seeds 0 and 1 of it are the episodes already done (same task ids): skipped. An MPC
    # weight the runner rejects fails every episode of its group: recorded, not dropped.
    grid = [*base, "--seeds", "0:3", "--set", "robots.0.mpc.params={no_such_weight: 1.0}"]
    grid += ["--set", "robots.0.mpc.params={}"]
    assert main(grid) == 1  # some episodes failed
    err = capsys.readouterr().err
    assert "resuming" in err and "2 of 6 episodes already finished" in err
    assert "3 episodes failed" in err
    rows = read_rows(out)
    assert len(rows) == 6
    bad = [r for r in rows if r["status"] == "failed"]
    good = [r for r in rows if r["status"] == "ok"]
    assert len(bad) == 3 and all("no_such_weight" in r["error"] for r in bad)
    assert [r["seed"] for r in good] == [0, 1, 2]
    assert [r["digit_0.min_distance"] for r in good[:2]] == [
        r["digit_0.min_distance"] for r in first
    ]
    # resumed rows take this sweep's labels, so the summary has one group per setting
    assert {r["overrides"] for r in good} == {"; ".join([*SHORT, "robots.0.mpc.params={}"])}
    summary = (out / "summary.md").read_text()
    assert summary.count("no_such_weight") >= 3
    assert "6 episodes, 3 ok, 3 failed, 2 groups." in summary
    assert (out / "episodes.parquet").is_file() and (out / "sweep.json").is_file()
