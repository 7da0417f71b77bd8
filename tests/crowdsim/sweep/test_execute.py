"""Executor choice and one-line errors (the Ray runs are in test_cluster.py and
test_sweep_real.py)."""

from __future__ import annotations

import pytest

from crowdsim.errors import UserError
from crowdsim.sweep.execute import InProcessExecutor, RayExecutor, make_executor, one_line_error
from crowdsim.sweep.tasks import Task


def test_executor_choice() -> None:
    assert isinstance(make_executor(workers=1), InProcessExecutor)
    assert isinstance(make_executor(workers=2), RayExecutor)
    assert isinstance(make_executor(workers=1, executor="ray"), RayExecutor)
    assert isinstance(make_executor(workers=None, address="ray://h:10001"), RayExecutor)
    with pytest.raises(UserError, match="workers"):
        make_executor(workers=0)
    with pytest.raises(UserError, match="one episode at a time"):
        make_executor(workers=2, executor="inprocess")
    with pytest.raises(UserError, match="executor"):
        make_executor(executor="dask")


def test_failing_episode_is_a_row_with_one_line_error() -> None:
    def broken(spec, seed, backend):
        raise RuntimeError("MPC diverged\nsecond line of detail")

    rows = []
    InProcessExecutor(broken).run([Task("t", "s", "/s.yaml", 2, ("a=1",), "lip")], rows.append)
    (row,) = rows
    assert row["status"] == "failed" and row["seed"] == 2 and row["set.a"] == "1"
    assert row["error"].startswith("RuntimeError: MPC diverged (at test_execute.py:")
    assert "\n" not in row["error"]
    assert one_line_error(ValueError()) == "ValueError"


def test_an_episode_in_process_runs_torch_on_one_thread_as_in_ray_workers(monkeypatch) -> None:
    """--workers 1 and Ray's workers (OMP_NUM_THREADS=1) must round the planner's sums alike:
    on two threads corridor_sf seed 15 (MuJoCo) was a different episode in-process."""
    torch = pytest.importorskip("torch")
    import crowdsim.runner
    from crowdsim.sweep.execute import real_episode

    class Done:
        metrics = {"ok": 1}

    seen = []
    monkeypatch.setattr(crowdsim.runner, "run_episode",
                        lambda *a, **k: seen.append(torch.get_num_threads()) or Done())  # fmt: skip
    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        assert real_episode(object(), 0, "lip") == {"ok": 1}
    finally:
        torch.set_num_threads(before)
    assert seen == [1]
