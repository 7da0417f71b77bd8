"""The Ray executor on a short-lived local runtime, with the stand-in episode (fast)."""

from __future__ import annotations

import sys

import pytest

from crowdsim.sweep import expand_tasks, run_sweep
from crowdsim.sweep.execute import RayExecutor, make_executor
from crowdsim.sweep.store import is_timing

from . import fakes

ray = pytest.importorskip("ray")


def _strip(rows):
    return [{k: v for k, v in r.items() if not is_timing(k)} for r in rows]


def test_ray_rows_equal_in_process_and_crashes_are_recorded(tmp_path, monkeypatch) -> None:
    # the workers cannot import this test folder: ship the stand-in by value
    ray.cloudpickle.register_pickle_by_value(sys.modules[fakes.__name__])
    monkeypatch.setenv("RAY_USAGE_STATS_ENABLED", "1")  # the executor must turn it off
    tasks = expand_tasks(["a.yaml", "b.yaml"], list(range(6)), loader=fakes.fake_loader)
    on_ray = run_sweep(tasks, tmp_path / "ray", workers=2, episode_fn=fakes.crashing_episode)
    assert not ray.is_initialized()  # the runtime lived only as long as the sweep
    import os

    assert os.environ["RAY_USAGE_STATS_ENABLED"] == "0"
    local = run_sweep(tasks, tmp_path / "local", episode_fn=fakes.fake_episode)
    crashed = [r for r in on_ray.rows if r["seed"] == 4]
    assert len(crashed) == 2 and all(r["status"] == "failed" for r in crashed)
    assert all("Worker" in r["error"] or "Actor" in r["error"] for r in crashed), crashed
    others_ray = [r for r in _strip(on_ray.rows) if r["seed"] != 4]
    others_local = [r for r in _strip(local.rows) if r["seed"] != 4]
    assert others_ray == others_local  # same rows, same order, whatever the worker order
    assert on_ray.failed == 4  # seed 3 raised in the episode, seed 4 killed its worker


def test_executor_choice() -> None:
    from crowdsim.errors import UserError
    from crowdsim.sweep.execute import InProcessExecutor

    assert isinstance(make_executor(workers=1), InProcessExecutor)
    assert isinstance(make_executor(workers=2), RayExecutor)
    assert isinstance(make_executor(workers=1, executor="ray"), RayExecutor)
    assert isinstance(make_executor(workers=None, address="ray://h:10001"), RayExecutor)
    with pytest.raises(UserError, match="workers"):
        make_executor(workers=0)
    with pytest.raises(UserError, match="one episode at a time"):
        make_executor(workers=2, executor="inprocess")
