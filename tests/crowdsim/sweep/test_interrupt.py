"""A real `crowdsim sweep` process interrupted with Ctrl-C (SIGINT), then resumed."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from crowdsim.sweep.store import JOURNAL, read_rows

SCENARIO = Path(__file__).resolve().parents[3] / "scenarios" / "corridor.yaml"


def _command(out: Path) -> list[str]:
    return [
        sys.executable, "-m", "crowdsim.cli", "sweep", str(SCENARIO), "--seeds", "0:8",
        "--backend", "lip", "--set", "duration=2.4", "--set", "robots.0.planner={name: straight}",
        "--out", str(out), "--quiet",
    ]  # fmt: skip


def _journal_rows(out: Path) -> int:
    try:
        return sum(1 for line in (out / JOURNAL).read_text().splitlines() if line.strip())
    except FileNotFoundError:
        return 0


@pytest.mark.usefixtures("sigint_reaches_children")
def test_sigint_keeps_finished_episodes_and_resume_skips_them(tmp_path) -> None:
    out = tmp_path / "sweep"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(_command(out), env=env, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 600  # a loaded machine takes minutes to start the sweep
    while _journal_rows(out) < 2 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert proc.poll() is None, proc.stderr.read()  # still running: interrupt it
    assert _journal_rows(out) >= 2, "no two episodes finished within the deadline"
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "rerun the same command to resume" in err
    kept = read_rows(out)
    assert 2 <= len(kept) < 8  # the finished ones are in the table, the rest is not
    assert not (out / JOURNAL).exists() and not (out / ".sweep.lock").exists()
    assert "have not run yet" in (out / "summary.md").read_text()

    done = subprocess.run(_command(out), env=env, capture_output=True, text=True, timeout=180)
    errors = [r["error"] for r in read_rows(out) if r["status"] != "ok"]
    assert done.returncode == 0, (errors, done.stderr)
    assert f"{len(kept)} of 8 episodes already finished" in done.stderr
    rows = read_rows(out)
    assert sorted(r["seed"] for r in rows) == list(range(8))
    before = {r["task_id"]: r["episode_wall_s"] for r in kept}
    after = {r["task_id"]: r["episode_wall_s"] for r in rows}
    assert all(after[t] == w for t, w in before.items())  # not rerun: the same rows
    assert json.loads((out / "sweep.json").read_text())["episodes"] == 8
