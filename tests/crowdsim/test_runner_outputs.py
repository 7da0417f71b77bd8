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


def test_sigterm_is_handled_like_ctrl_c(tmp_path):
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "crowdsim.cli", "run", *ARGS[:-1], "600", "--out", str(out)]
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True, cwd=tmp_path, env=env)
    deadline = time.monotonic() + 240
    while not list(tmp_path.glob(".run.partial-*")) and time.monotonic() < deadline:
        time.sleep(0.2)
    time.sleep(1.0)  # inside the episode loop
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err
    assert err.strip().splitlines()[-1] == "crowdsim run: terminated (SIGTERM)"
    assert "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # no partial folder left
