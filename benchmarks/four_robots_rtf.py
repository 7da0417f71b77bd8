"""Real-time factor of four Digits in ZARA1 (issue 22), the scene geometry on and off, for one
or more checkouts in the same run.

Runs ``crowdsim run scenarios/zara1_four_robots.yaml`` (four robots substituted for four
recorded pedestrians, MuJoCo) as its own process in each checkout, so each figure is what a
user's ``crowdsim run`` reports: ``real_time_factor`` of metrics.json (simulated time over the
wall time of the episode loop). Beside it: the loop's CPU real-time factor (simulated time
over the process's CPU seconds between the run's first and last progress update, which the
machine's load inflates far less than the wall time), the process's CPU seconds (all of it:
imports, model build, the loop, the outputs) and the load average before each run. One
untimed run per checkout and setting first (numba caches warm, as after any first run); then
the timed runs interleaved (checkout by checkout, setting by setting, repeat by repeat), so
that a change in the machine's load falls on all of them alike. The peer of a change is the
checkout before it, e.g. a ``git archive`` export of main:

    mkdir ../base && git archive main | tar -x -C ../base
    CROWDSIM_DATA=DIR python benchmarks/four_robots_rtf.py \\
        --checkout ../base --checkout . --repeats 3 --json out.json

The episodes' results (metrics.json less its timings) must be equal across checkouts for the
comparison to be one of speed: ``same_results`` says whether they are.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = "scenarios/zara1_four_robots.yaml"
SETTINGS = {"geometry": [], "no_geometry": ["--set", "crowd.dataset.geometry=false"]}
PROGRESS = re.compile(r"\b(\d+)/\d+ \[")  # the run's progress bar: steps done / steps
TIMINGS = {"wall_time", "real_time_factor", "planner_ms", "mpc_ms"}


def _without_timings(value: object) -> object:
    if isinstance(value, dict):
        return {k: _without_timings(v) for k, v in value.items() if k not in TIMINGS}
    if isinstance(value, list):
        return [_without_timings(v) for v in value]
    return value


def _cpu_seconds(pid: int) -> float:
    """utime + stime of a running process (Linux /proc), seconds."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def run_once(checkout: Path, setting: str, out: Path) -> dict:
    """One ``crowdsim run`` of the scenario in ``checkout`` (its own sources: cwd first on
    the path), returning its metrics and CPU seconds: the process's, and the episode loop's
    (read at the run's progress updates: step k done, CPU then), which the load inflates far
    less than the wall time."""
    cmd = [sys.executable, "-m", "crowdsim.cli", "run", SCENARIO, "--out", str(out)]
    load = os.getloadavg()[0]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    proc = subprocess.Popen(cmd + SETTINGS[setting], cwd=checkout, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)  # fmt: skip
    marks: list[tuple[int, float]] = []  # (steps done, process CPU s)
    tail, text = b"", []
    while chunk := os.read(proc.stderr.fileno(), 65536):
        cpu = _cpu_seconds(proc.pid) if proc.poll() is None else None
        *parts, tail = (tail + chunk).replace(b"\r", b"\n").split(b"\n")
        for part in parts:
            line = part.decode(errors="replace")
            text.append(line)
            if cpu is not None and (m := PROGRESS.search(line)):
                marks.append((int(m.group(1)), cpu))
    proc.wait()
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        last = next((t for t in reversed(text) if t.strip()), "")
        raise SystemExit(f"{checkout}: crowdsim run exited {proc.returncode} ({setting}): {last}")
    metrics = json.loads((out / "metrics.json").read_text())
    step = metrics["simulated_time"] / metrics["steps"]
    (k0, c0), (k1, c1) = marks[0], marks[-1]
    return {
        "rtf": metrics["real_time_factor"],
        "loop_wall_s": metrics["wall_time"],
        "loop_cpu_rtf": (k1 - k0) * step / (c1 - c0),
        "loop_cpu_steps": k1 - k0,
        "process_cpu_s": (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime),
        "load_1min_before": load,
        "results": _without_timings(metrics),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--checkout", action="append", type=Path, help="a crowdsim source tree (repeatable; "
        "default: this one)",
    )  # fmt: skip
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--settings", default="geometry,no_geometry",
                        help=f"comma-separated, of {', '.join(SETTINGS)}")  # fmt: skip
    parser.add_argument("--json", default=None, help="write the results here")
    args = parser.parse_args(argv)
    checkouts = [c.resolve() for c in (args.checkout or [ROOT])]
    settings = args.settings.split(",")
    if unknown := [s for s in settings if s not in SETTINGS]:
        print(f"--settings: unknown {', '.join(unknown)}; allowed: {', '.join(SETTINGS)}",
              file=sys.stderr)  # fmt: skip
        return 2
    if not os.environ.get("CROWDSIM_DATA"):
        print("CROWDSIM_DATA: not set; the ETH/UCY folder (all_data/, train/, val/)",
              file=sys.stderr)  # fmt: skip
        return 2
    runs: dict[str, dict[str, list[dict]]] = {str(c): {s: [] for s in settings} for c in checkouts}
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(-1, args.repeats):  # -1: the untimed warm-up round
            for c in checkouts:
                for s in settings:
                    out = Path(tmp) / f"{len(os.listdir(tmp))}"
                    r = run_once(c, s, out)
                    if k >= 0:
                        runs[str(c)][s].append(r)
                        print(f"{c} {s:12s} RTF {r['rtf']:.3f}, loop CPU RTF "
                              f"{r['loop_cpu_rtf']:.3f} ({r['loop_cpu_steps']} steps; process "
                              f"CPU {r['process_cpu_s']:.1f} s, load {r['load_1min_before']:.1f})",
                              file=sys.stderr)  # fmt: skip
    summary: dict = {"scenario": SCENARIO, "repeats": args.repeats, "checkouts": {}}
    for c, by_setting in runs.items():
        summary["checkouts"][c] = {
            s: {
                "rtf_median": statistics.median(r["rtf"] for r in rs),
                "rtf_runs": [r["rtf"] for r in rs],
                "loop_cpu_rtf_median": statistics.median(r["loop_cpu_rtf"] for r in rs),
                "loop_cpu_rtf_runs": [r["loop_cpu_rtf"] for r in rs],
                "process_cpu_s_median": statistics.median(r["process_cpu_s"] for r in rs),
                "load_1min_before": [r["load_1min_before"] for r in rs],
            }
            for s, rs in by_setting.items()
        }
    for s in settings:
        results = [r["results"] for by in runs.values() for r in by[s]]
        summary[f"same_results_{s}"] = all(r == results[0] for r in results)
    if len(checkouts) > 1:
        base = summary["checkouts"][str(checkouts[0])]
        summary["ratios_vs_first"] = {
            str(c): {s: {key: summary["checkouts"][str(c)][s][key] / base[s][key]
                         for key in ("rtf_median", "loop_cpu_rtf_median")}
                     for s in settings}
            for c in checkouts[1:]
        }  # fmt: skip
    text = json.dumps(summary, indent=2)
    if args.json:
        Path(args.json).write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
