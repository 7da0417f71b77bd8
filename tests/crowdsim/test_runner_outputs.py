"""`crowdsim run` keeps its results: a too-large playback is thinned, a failed output is a note."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import crowdsim.runner as runner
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
