from __future__ import annotations

import pytest

from crowdsim.sweep import expand_tasks, run_sweep
from crowdsim.sweep.store import is_timing, read_rows

from .fakes import fake_episode, fake_loader


def _tasks(seeds=range(6)):
    return expand_tasks(["a.yaml", "b.yaml"], list(seeds), ["k=1", "k=2"], loader=fake_loader)


def test_rows_failures_and_summary(tmp_path) -> None:
    tasks = _tasks()
    result = run_sweep(tasks, tmp_path, episode_fn=fake_episode)
    assert (result.total, result.ran, result.skipped) == (24, 24, 0)
    assert result.failed == 4  # seed 3 of each (scenario, k)
    assert [r["task_id"] for r in result.rows] == [t.task_id for t in tasks]
    bad = [r for r in result.rows if r["status"] == "failed"]
    assert {r["seed"] for r in bad} == {3}
    assert all(r["error"].startswith("ValueError: planner diverged at seed 3") for r in bad)
    ok = result.rows[0]
    assert ok["set.k"] == "1" and ok["overrides"] == "k=1" and ok["scenario"] == "a"
    ref = fake_episode(tasks[0].spec, tasks[0].seed, None)["robots"]["digit_0"]
    assert ok["digit_0.min_distance"] == ref["min_distance"]
    assert ok["digit_0.collisions.total"] == ref["collisions"]["total"]
    summary = (tmp_path / "summary.md").read_text()
    assert summary.count("planner diverged at seed 3") == 4
    assert "24 episodes, 20 ok, 4 failed, 4 groups." in summary


class Interrupt:
    """An episode function that is interrupted (Ctrl-C) after ``after`` episodes."""

    def __init__(self, after: int) -> None:
        self.after, self.calls = after, []

    def __call__(self, spec, seed, backend):
        if len(self.calls) == self.after:
            raise KeyboardInterrupt
        self.calls.append((spec["file"], spec["k"], seed))
        return fake_episode(spec, seed, backend)


def test_interrupted_sweep_resumes_and_skips_finished(tmp_path) -> None:
    tasks = _tasks()
    first = Interrupt(after=7)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(tasks, tmp_path, episode_fn=first)
    assert len(read_rows(tmp_path)) == 7  # all finished rows were kept
    assert "17 of 24 episodes have not run yet" in (tmp_path / "summary.md").read_text()

    second = Interrupt(after=10**6)
    started = []
    result = run_sweep(
        tasks, tmp_path, episode_fn=second, on_start=lambda total, done: started.append(done)
    )
    assert started == [7] and result.skipped == 7 and result.ran == 17
    ran_before = set(first.calls)
    assert not ran_before & set(second.calls)  # nothing ran twice
    assert len(first.calls) == 7 and len(second.calls) == 17
    assert len(result.rows) == 24
    # the resumed table equals an uninterrupted sweep's, row for row
    fresh = run_sweep(tasks, tmp_path / "fresh", episode_fn=fake_episode)
    strip = lambda rows: [{k: v for k, v in r.items() if not is_timing(k)} for r in rows]  # noqa: E731
    assert strip(result.rows) == strip(fresh.rows)
    # a third run has nothing to do; --retry-failed reruns only the failed ones
    assert run_sweep(tasks, tmp_path, episode_fn=second).ran == 0
    assert run_sweep(tasks, tmp_path, episode_fn=fake_episode, retry_failed=True).ran == 4


def test_extending_a_sweep_reuses_its_episodes(tmp_path) -> None:
    run_sweep(_tasks(range(3)), tmp_path, episode_fn=fake_episode)
    more = run_sweep(_tasks(range(6)), tmp_path, episode_fn=fake_episode)
    assert (more.skipped, more.ran) == (12, 12)
    fewer = run_sweep(_tasks(range(2)), tmp_path, episode_fn=fake_episode)
    assert fewer.ran == 0
    assert "also holds 16 rows of other sweeps" in (tmp_path / "summary.md").read_text()
    assert len(read_rows(tmp_path)) == 24


def test_never_writes_into_a_folder_that_is_not_a_sweep(tmp_path) -> None:
    from crowdsim.errors import UserError

    (tmp_path / "summary.md").write_text("my notes")
    with pytest.raises(UserError, match="not a sweep folder"):
        run_sweep(_tasks(range(1)), tmp_path, episode_fn=fake_episode)
    assert (tmp_path / "summary.md").read_text() == "my notes"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.md"]
