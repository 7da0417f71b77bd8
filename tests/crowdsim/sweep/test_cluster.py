"""Sweeps on a running Ray cluster: `--ray-address` from another process, and worker crashes.

The "cluster" is a local Ray runtime this module starts once; one sweep is a separate
`crowdsim sweep` process that connects to it by address, as it would to a remote head node.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from crowdsim.sweep import expand_tasks, run_sweep
from crowdsim.sweep.store import is_timing, read_rows

from . import fakes

ray = pytest.importorskip("ray")
SCENARIO = Path(__file__).resolve().parents[3] / "scenarios" / "corridor.yaml"


@pytest.fixture(scope="module")
def cluster():
    os.environ["RAY_USAGE_STATS_ENABLED"] = "0"
    ray.init(
        address="local", num_cpus=2, include_dashboard=False, log_to_driver=False,
        logging_level="error",
    )  # fmt: skip
    try:
        yield ray.get_runtime_context().gcs_address
    finally:
        ray.shutdown()


def test_sweep_joins_an_existing_cluster_and_leaves_it_running(cluster, tmp_path) -> None:
    out = tmp_path / "sweep"
    cmd = [
        sys.executable, "-m", "crowdsim.cli", "sweep", str(SCENARIO), "--seeds", "0:3",
        "--backend", "lip", "--set", "duration=1.2",
        "--set", "robots.0.planner={name: straight}", "--ray-address", cluster,
        "--out", str(out), "--quiet",
    ]  # fmt: skip
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=240)
    assert done.returncode == 0, done.stderr[-2000:]
    rows = read_rows(out)
    assert sorted(r["seed"] for r in rows) == [0, 1, 2]
    assert all(r["status"] == "ok" for r in rows)
    # the sweep did not shut the cluster down
    assert ray.cluster_resources().get("CPU") == 2
    assert ray.get(ray.remote(lambda: 41 + 1).remote()) == 42


def _strip(rows):
    return [{k: v for k, v in r.items() if not is_timing(k)} for r in rows]


def test_ray_rows_equal_in_process_and_crashes_are_recorded(cluster, tmp_path) -> None:
    # the workers cannot import this test folder: ship the stand-in by value
    ray.cloudpickle.register_pickle_by_value(sys.modules[fakes.__name__])
    tasks = expand_tasks(["a.yaml", "b.yaml"], list(range(6)), loader=fakes.fake_loader)
    on_ray = run_sweep(tasks, tmp_path / "ray", workers=2, episode_fn=fakes.crashing_episode)
    assert ray.is_initialized()  # a runtime the sweep did not start stays up
    local = run_sweep(tasks, tmp_path / "local", episode_fn=fakes.fake_episode)
    crashed = [r for r in on_ray.rows if r["seed"] == 4]
    assert len(crashed) == 2 and all(r["status"] == "failed" for r in crashed)
    assert all("Worker" in r["error"] or "Actor" in r["error"] for r in crashed), crashed
    others_ray = [r for r in _strip(on_ray.rows) if r["seed"] != 4]
    others_local = [r for r in _strip(local.rows) if r["seed"] != 4]
    assert others_ray == others_local  # same rows, same order, whatever the worker order
    assert on_ray.failed == 4  # seed 3 raised in the episode, seed 4 killed its worker
