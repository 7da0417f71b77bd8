"""Soak: N social-force pedestrians for T simulated seconds through ``crowdsim run``, RSS sampled.

Each configuration runs the real command (``python -m crowdsim.cli run SCENARIO --out DIR
--quiet``) in a child process: Digit (LIP backend, the straight-to-goal planner, the MPC) walks
east towards a goal it cannot reach in T, through ``ceil(N / 100)`` crossing flows of
social-force pedestrians side by side (30 m apart, no walls), so the episode runs its whole
duration. (The shipped CVAE planner, given a goal kilometres away, outside what it was trained
on, drifts sideways at 0.1 m/s instead.) The child's resident memory (``/proc/PID/statm``) is
sampled every ``--interval`` seconds of wall-clock; its peak is the kernel's high-water mark
(``ru_maxrss`` from ``wait4`` of that child). A 2 s run of the same scene goes first, not
measured, so that numba's caches are filled (``--no-warm-up`` skips it). Reported per
configuration: the RSS after the first minute of wall-clock (imports, compiled kernels and
the first simulated minutes are in by then), the peak and their ratio,
the wall time, and what the run left (metrics.json ``complete``, steps, episode.npz and
playback.html sizes, the playback's thinning note).

Issue 17's goal: 500 pedestrians for 9000 s finish with metrics, episode and playback, peak
RSS within 1.5x of the RSS at the first minute::

    python -m benchmarks.soak --peds 500 --duration 9000 --json soak.json

Several sizes at once (the linear-in-N check): ``--peds 100,250,500 --duration 600``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PER_FLOW = 100  # the crossing flow places about 118 people at most (seeded)
FLOW_SPACING = 30.0  # m between flows (each is about 19 m square)
FIRST_MINUTE = 60.0  # s of wall-clock


def scenario_yaml(peds: int, duration: float) -> str:
    """The soak's scenario: flows side by side along x, Digit walking east through them."""
    n_flows = max(1, math.ceil(peds / PER_FLOW))
    counts = [peds // n_flows + (1 if i < peds % n_flows else 0) for i in range(n_flows)]
    flows = "\n".join(
        f"      - {{kind: crossing, count: {c}, offset: [{i * FLOW_SPACING:g}, 0], walls: false}}"
        for i, c in enumerate(counts)
    )
    goal_x = n_flows * FLOW_SPACING + 1.5 * duration  # beyond reach (Digit walks < 1 m/s)
    return f"""version: 1
name: soak_{peds}
seed: 0
duration: {duration:g}
crowd:
  reactive:
    model: social_force
    flows:
{flows}
robots:
  - id: digit_0
    backend: lip
    start: [1.5, 1.5]
    goal: [{goal_x:g}, 1.5]
    planner: {{name: straight}}
"""


def _rss_mb(pid: int) -> float | None:
    try:
        with open(f"/proc/{pid}/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
    except (OSError, IndexError, ValueError):
        return None


def _command(scenario: Path, out: Path) -> list[str]:
    return [sys.executable, "-m", "crowdsim.cli", "run", str(scenario), "--out", str(out),
            "--force", "--quiet"]  # fmt: skip


def _warm_up(peds: int, work: Path, env: dict) -> None:
    """A 2 s run of the same scene first (not measured): numba's caches are dropped when the
    sources change, and a run that compiles its kernels holds ~100 MB more from its first
    minute on, which would flatter the ratio."""
    scenario = work / f"warm_{peds}.yaml"
    scenario.write_text(scenario_yaml(peds, 2.0))
    subprocess.run(_command(scenario, work / f"warm_{peds}"), cwd=ROOT, env=env, check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip


def soak(peds: int, duration: float, work: Path, interval: float, warm: bool = True) -> dict:
    """One configuration in a child process; see the module docstring."""
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    if warm:
        _warm_up(peds, work, env)
    scenario = work / f"soak_{peds}.yaml"
    scenario.write_text(scenario_yaml(peds, duration))
    out = work / f"soak_{peds}_{duration:g}"
    cmd = _command(scenario, out)
    log = (work / f"soak_{peds}_{duration:g}.log").open("w")
    t0 = time.monotonic()
    child = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT)
    samples: list[tuple[float, float]] = []
    while True:
        pid, status, usage = os.wait4(child.pid, os.WNOHANG)  # this child's own peak
        if pid:
            break
        rss = _rss_mb(child.pid)
        if rss:  # None or 0 (exited, not reaped yet)
            samples.append((round(time.monotonic() - t0, 1), round(rss, 1)))
        time.sleep(interval)
    child.returncode = os.waitstatus_to_exitcode(status)
    wall = time.monotonic() - t0
    peak = usage.ru_maxrss / 1024  # KiB -> MiB
    log.close()
    first = [r for t, r in samples if t <= FIRST_MINUTE]
    at_first_minute = first[-1] if first else None
    row: dict = {
        "peds": peds,
        "duration": duration,
        "exit_code": child.returncode,
        "wall_s": round(wall, 1),
        "rss_first_minute_mb": at_first_minute,
        "peak_rss_mb": round(peak, 1),
        "max_sampled_rss_mb": max((r for _, r in samples), default=None),
        "peak_over_first_minute": round(peak / at_first_minute, 3) if at_first_minute else None,
        "samples": samples[:: max(1, len(samples) // 60)],
        "out": str(out),
    }
    metrics_path = out / "metrics.json"
    if metrics_path.is_file():
        m = json.loads(metrics_path.read_text())
        row.update(
            complete=m.get("complete"),
            steps=m.get("steps"),
            simulated_time=m.get("simulated_time"),
            real_time_factor=m.get("real_time_factor"),
            notes=m.get("notes"),
        )
    for name in ("episode.npz", "playback.html", "summary.png"):
        path = out / name
        row[name] = path.stat().st_size if path.is_file() else None
    return row


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--peds", default="500", help="pedestrian counts, comma separated")
    ap.add_argument("--duration", type=float, default=9000.0, help="simulated seconds")
    ap.add_argument("--interval", type=float, default=1.0, help="s between RSS samples")
    ap.add_argument("--work", default=None, help="folder for scenarios and outputs (default: tmp)")
    ap.add_argument("--json", default=None, help="write the rows here")
    ap.add_argument(
        "--no-warm-up",
        action="store_true",
        help="measure without the 2 s run that fills numba's caches first",
    )
    args = ap.parse_args(argv)
    work = Path(args.work or tempfile.mkdtemp(prefix="crowdsim-soak-"))
    work.mkdir(parents=True, exist_ok=True)
    rows = []
    for peds in (int(p) for p in args.peds.split(",")):
        row = soak(peds, args.duration, work, args.interval, warm=not args.no_warm_up)
        rows.append(row)
        brief = {k: v for k, v in row.items() if k != "samples"}
        print(json.dumps(brief), flush=True)
    result = {"load": os.getloadavg(), "cpus": os.cpu_count(), "rows": rows}
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=1) + "\n")
    return 0 if all(r["exit_code"] == 0 and r.get("complete") for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
