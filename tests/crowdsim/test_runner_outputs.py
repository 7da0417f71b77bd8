"""`crowdsim run` keeps its results: a too-large playback is thinned, a failed output is a note."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import crowdsim.episode_outputs as runner
from crowdsim.cli import main
from crowdsim.render.playback import viewer_js, write_playback

ARGS = ["--set", "robots.0.planner={name: straight}", "--backend", "lip", "--duration", "4"]
# a goal 9 km away (no walls): the episode runs its whole duration
FAR = ["--set", "crowd.reactive.flows=[{kind: crossing, count: 16, walls: false}]",
       "--set", "robots.0.start=[1.5, 1.5]", "--set", "robots.0.goal=[9000, 1.5]"]  # fmt: skip


def _run(out: Path) -> int:
    return main(["run", *ARGS, "--out", str(out), "--quiet"])


def test_playback_over_its_limit_is_thinned_with_a_note(tmp_path, monkeypatch, capsys):
    limits = []

    def small(record, path, **kwargs):  # a budget a little under this record's full page
        full = write_playback(record, tmp_path / "full.html").stat().st_size
        limits.append(full - (full - len(viewer_js())) // 10)
        return write_playback(record, path, **kwargs, max_bytes=limits[0])

    monkeypatch.setattr(runner, "_playback_writer", lambda: small)
    out = tmp_path / "run"
    assert _run(out) == 0
    assert (out / "playback.html").stat().st_size <= limits[0]
    notes = json.loads((out / "metrics.json").read_text())["notes"]
    assert any(n.startswith("playback.html: 1 frame in") for n in notes), notes
    assert "note: playback.html: 1 frame in" in capsys.readouterr().err
    assert {"episode.npz", "scenario.yaml", "summary.png"} <= {p.name for p in out.iterdir()}


def test_a_failing_output_keeps_the_others(tmp_path, monkeypatch):
    def broken(*_a, **_k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(runner, "_playback_writer", lambda: broken)
    monkeypatch.setattr("crowdsim.plots.write_episode_plots", broken)
    out = tmp_path / "run"
    assert _run(out) == 0
    names = {p.name for p in out.iterdir()}
    assert {"metrics.json", "episode.npz", "scenario.yaml"} <= names
    assert "playback.html" not in names
    notes = json.loads((out / "metrics.json").read_text())["notes"]
    assert "playback.html not written: OSError: [Errno 28] No space left on device" in notes
    assert any(n.startswith("figures not written") for n in notes)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


@pytest.mark.parametrize("budget", [10])
def test_an_impossible_budget_still_writes_the_page(tmp_path, budget):
    from crowdsim.recording import EpisodeRecord

    rec = EpisodeRecord.empty(dt=0.4, n_steps=3, ped_ids=[1], robot_ids=[])
    notes: list[str] = []
    write_playback(rec, tmp_path / "p.html", max_bytes=budget, notes=notes)
    assert (tmp_path / "p.html").is_file() and f"over max_bytes={budget}" in notes[-1]


def test_stale_partial_folders_of_dead_processes_are_removed(tmp_path):
    from crowdsim.commands.run import prepare_out_dir

    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    out = tmp_path / "run"
    stale = [tmp_path / f".run.partial-{dead.pid}", tmp_path / f".run.old-{dead.pid}"]
    live = tmp_path / f".run.partial-{os.getppid()}"  # a live process's (a parallel run)
    for folder in [*stale, live]:
        folder.mkdir()
        (folder / "metrics.json").write_text("{}")
    tmp = prepare_out_dir(out, force=False)
    assert tmp.is_dir() and live.is_dir()
    assert not any(p.exists() for p in stale)


def _frames_flushed(folder: Path) -> bool:
    """Whether a run's stream has written its first frames (files flush every 64 frames)."""
    data = [f for f in folder.glob(".run.partial-*/episode.stream/*") if f.name != "header.json"]
    return any(f.stat().st_size > 0 for f in data)


@pytest.mark.usefixtures("sigint_reaches_children")
@pytest.mark.parametrize(("sig", "code", "how"), [(signal.SIGTERM, 143, "terminated (SIGTERM)"),
                                               (signal.SIGINT, 130, "interrupted (SIGINT)")])
def test_a_signal_keeps_the_steps_reached_marked_incomplete(tmp_path, sig, code, how):
    out = tmp_path / "run"
    standing = [*FAR, *ARGS[:-1], "3000"]  # never arrives, nor ends before the signal
    cmd = [sys.executable, "-m", "crowdsim.cli", "run", *standing, "--out", str(out)]
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True, cwd=tmp_path, env=env)
    deadline = time.monotonic() + 240
    while not _frames_flushed(tmp_path):  # inside the episode loop, whatever the load
        assert time.monotonic() < deadline and proc.poll() is None
        time.sleep(0.2)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == code, err
    last = "crowdsim run: " + ("terminated (SIGTERM)" if code == 143 else "interrupted")
    assert err.strip().splitlines()[-1] == last
    assert f"crowdsim run: partial result (complete: false) in {out}" in err
    assert "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # no partial folder left
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["complete"] is False
    assert metrics["incomplete_reason"].startswith(f"{how} at "), metrics["incomplete_reason"]
    from crowdsim.recording import EpisodeRecord

    rec = EpisodeRecord.load(out / "episode.npz")
    assert rec.n_frames == metrics["steps"] + 1 >= 2
    assert {"playback.html", "summary.png"} <= {p.name for p in out.iterdir()}
    assert not (out / "episode.stream").exists()


def test_time_limit_ends_the_run_with_its_steps(tmp_path, capsys):
    out = tmp_path / "run"
    # 7500 steps: several times what the lip stack walks in 3 s (about 450 steps/s), so the
    # limit, not the episode's end, stops it on a fast machine too (600 s, 1500 steps, did not)
    standing = [*FAR, *ARGS[:-1], "3000"]
    args = ["run", *standing, "--out", str(out), "--quiet", "--time-limit", "3"]
    assert main(args) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["complete"] is False
    assert metrics["incomplete_reason"].startswith("time limit of 3 s (wall-clock) reached at")
    assert 0 < metrics["steps"] < 7500
    assert any(n.startswith("incomplete: time limit") for n in metrics["notes"])
    assert "note: incomplete: time limit" in capsys.readouterr().err


def test_an_error_while_stepping_keeps_the_steps_before_it(tmp_path, monkeypatch):
    from crowdsim.recording import EpisodeRecord
    from crowdsim.runner import run_episode
    from crowdsim.scenario import builtin_scenario_path, load_scenario
    from planners.baselines import StraightToGoal

    calls = []

    def failing(self, obs, samples=1, seed=0, **kw):
        calls.append(seed)
        if len(calls) == 4:
            raise RuntimeError("planner exploded")
        return real(self, obs, samples=samples, seed=seed, **kw)

    real = StraightToGoal.plan
    monkeypatch.setattr(StraightToGoal, "plan", failing)
    sc = load_scenario(builtin_scenario_path("demo"), ["robots.0.planner={name: straight}"])
    with pytest.raises(RuntimeError, match="planner exploded"):
        run_episode(sc, seed=0, backend="lip", duration=20, out_dir=tmp_path)
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["complete"] is False and metrics["steps"] == 3
    assert metrics["incomplete_reason"] == "RuntimeError: planner exploded at 1.2 s of 20 s"
    assert EpisodeRecord.load(tmp_path / "episode.npz").n_frames == 4
    assert not (tmp_path / "episode.stream").exists()


def test_a_complete_run_says_so(tmp_path):
    assert _run(tmp_path / "run") == 0
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["complete"] is True and metrics["incomplete_reason"] is None
