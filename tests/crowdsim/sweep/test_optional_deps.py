"""The sweep without its optional dependencies: no pyarrow -> CSV; no Ray -> in-process."""

from __future__ import annotations

import sys

import pytest

from crowdsim.errors import UserError
from crowdsim.sweep import expand_tasks, run_sweep
from crowdsim.sweep import store as store_mod

from .fakes import fake_episode, fake_loader


def test_without_pyarrow_the_table_is_csv(tmp_path, monkeypatch) -> None:
    monkeypatch.setattr(store_mod, "have_pyarrow", lambda: False)
    tasks = expand_tasks(["a.yaml"], [0, 1, 2, 3], loader=fake_loader)
    result = run_sweep(tasks, tmp_path, episode_fn=fake_episode)
    assert result.table.name == "episodes.csv" and not (tmp_path / "episodes.parquet").exists()
    again = run_sweep(tasks, tmp_path, episode_fn=fake_episode)
    assert again.ran == 0 and again.rows == result.rows  # CSV reads back exactly


def test_a_parquet_folder_without_pyarrow_is_a_user_error(tmp_path, monkeypatch) -> None:
    pytest.importorskip("pyarrow")
    tasks = expand_tasks(["a.yaml"], [0], loader=fake_loader)
    run_sweep(tasks, tmp_path, episode_fn=fake_episode)
    monkeypatch.setattr(store_mod, "have_pyarrow", lambda: False)
    with pytest.raises(UserError, match="needs pyarrow"):
        run_sweep(tasks, tmp_path, episode_fn=fake_episode)


def test_without_ray_one_worker_runs_in_process(tmp_path, monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    tasks = expand_tasks(["a.yaml"], [0, 1], loader=fake_loader)
    assert run_sweep(tasks, tmp_path, workers=1, episode_fn=fake_episode).ran == 2
    with pytest.raises(UserError, match="Ray is not installed"):
        run_sweep(tasks, tmp_path / "two", workers=2, episode_fn=fake_episode)
