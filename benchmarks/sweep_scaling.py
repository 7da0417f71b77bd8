"""Sweep throughput: episodes per minute with 1 and 2 Ray workers, and in-process vs Ray.

The same sweep (the real runner, ``lip`` backend: ``scenarios/crossing.yaml`` and
``scenarios/corridor.yaml`` x seeds, ``--duration`` simulated seconds each, the shipped STL
CVAE planner ``univ_stl``) runs in three ways, interleaved over
``--repeats`` rounds, each into a fresh folder:

- ``inprocess``: ``--workers 1`` without Ray (the episodes one after another in this process);
- ``ray-1``: a local Ray runtime with one worker; ``ray-2``: with two workers.

For each run: the wall time of the whole ``run_sweep`` call (Ray start and shutdown included)
and the steady-state rate (episodes finished after every worker's first one, over the time
they took: no runtime start, no first-episode imports), the CPU seconds per episode and the
cores the episodes got (their CPU time over the time from the first episode's start to the
last one's end: on a machine shared with other work this, not the worker count, caps the
speed-up). Every run's rows must equal the in-process rows (metrics without wall-clock
columns); the script fails otherwise. Run it on a tree nobody edits meanwhile: Ray workers
import the code afresh, and a changed module changes their episodes.

    python benchmarks/sweep_scaling.py --json OUT [--episodes 120] [--duration 20] [--repeats 3]

Keys of OUT: per mode (``inprocess``, ``ray-1``, ``ray-2``) ``wall_s`` (median),
``epm`` (episodes/min end to end, median), ``steady_epm``, ``episode_cpu_s``,
``cores_used`` (medians), ``runs`` (all of them);
``speedup_2_workers`` (ray-2 / ray-1 steady_epm), ``speedup_2_workers_end_to_end``,
``ray1_over_inprocess_wall`` and ``ray2_over_inprocess_wall`` (wall time ratios),
``rows_identical``, ``episodes``, ``duration``, ``cpus``, ``loadavg_before/after``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

from crowdsim.sweep import expand_tasks, run_sweep
from crowdsim.sweep.store import is_timing

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = [ROOT / "scenarios" / "crossing.yaml", ROOT / "scenarios" / "corridor.yaml"]
MODES = {"inprocess": ("inprocess", 1), "ray-1": ("ray", 1), "ray-2": ("ray", 2)}


def one_run(tasks: list, mode: str) -> tuple[dict, list[dict]]:
    executor, workers = MODES[mode]
    done: list[float] = []  # completion times, in completion order
    cpu_done: list[float] = []  # CPU seconds of those episodes
    starts: list[float] = []  # when they started
    with tempfile.TemporaryDirectory(prefix=f"sweep-bench-{mode}-") as out:
        t0 = time.perf_counter()
        result = run_sweep(
            tasks,
            out,
            workers=workers,
            executor=executor,
            on_row=lambda row: (
                done.append(time.perf_counter()),
                cpu_done.append(row["episode_cpu_s"] or 0.0),
                starts.append(done[-1] - (row["episode_wall_s"] or 0.0)),
            ),
        )
        wall = time.perf_counter() - t0
    n = len(tasks)
    if result.failed:
        errors = {r["error"] for r in result.rows if r["status"] != "ok"}
        raise SystemExit(f"{mode}: {result.failed} episodes failed: {sorted(errors)[:3]}")
    # steady state: the episodes that finished after each worker had finished its first
    warm = done[workers - 1]
    steady = (n - workers) / (done[-1] - warm) * 60.0 if done[-1] > warm else float("nan")
    # CPU the episodes got (summed over workers): with other load on the machine this, not
    # the worker count, bounds the speed-up
    # (from the first episode's start to the last one's end)
    window = done[-1] - min(starts)
    run = {
        "wall_s": wall,
        "epm": n / wall * 60.0,
        "steady_epm": steady,
        "episode_cpu_s": sum(cpu_done) / n,
        "cores_used": sum(cpu_done) / window if window > 0 else float("nan"),
    }
    return run, result.rows


def comparable(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if not is_timing(k)} for r in rows]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", required=True, help="write the results here")
    parser.add_argument("--episodes", type=int, default=120, help="episodes per sweep (even)")
    parser.add_argument("--duration", type=float, default=20.0, help="simulated s per episode")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    # one thread per episode everywhere (Ray workers run with OMP_NUM_THREADS=1 too)
    import torch

    torch.set_num_threads(1)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    seeds = list(range(max(1, args.episodes // len(SCENARIOS))))
    overrides = [f"duration={args.duration}", "robots.0.planner={name: cvae, checkpoint: univ_stl}"]
    tasks = expand_tasks(SCENARIOS, seeds, overrides, backend="lip")
    load_before = os.getloadavg()
    runs: dict[str, list[dict]] = {m: [] for m in MODES}
    reference = None
    identical = True
    for rep in range(args.repeats):
        for mode in MODES:
            run, rows = one_run(tasks, mode)
            runs[mode].append(run)
            rows = comparable(rows)
            if reference is None:
                reference = rows
            if rows != reference:
                identical = False
                for a, b in zip(reference, rows, strict=True):
                    diff = {k: (a[k], b.get(k)) for k in a if a[k] != b.get(k)}
                    if diff:
                        print(f"{mode}: {a['scenario']} seed {a['seed']}: {diff}", file=sys.stderr)
            print(
                f"round {rep + 1}/{args.repeats} {mode:9s} wall {run['wall_s']:6.1f} s  "
                f"{run['epm']:6.1f} ep/min  steady {run['steady_epm']:6.1f} ep/min",
                file=sys.stderr,
            )
    out: dict = {
        "episodes": len(tasks),
        "duration": args.duration,
        "repeats": args.repeats,
        "cpus": os.cpu_count(),
        "loadavg_before": load_before,
        "loadavg_after": os.getloadavg(),
        "rows_identical": identical,
    }
    for mode, rs in runs.items():
        out[mode] = {
            key: statistics.median(r[key] for r in rs)
            for key in ("wall_s", "epm", "steady_epm", "episode_cpu_s", "cores_used")
        }
        out[mode]["runs"] = rs
    out["speedup_2_workers"] = out["ray-2"]["steady_epm"] / out["ray-1"]["steady_epm"]
    out["speedup_2_workers_end_to_end"] = out["ray-2"]["epm"] / out["ray-1"]["epm"]
    out["ray1_over_inprocess_wall"] = out["ray-1"]["wall_s"] / out["inprocess"]["wall_s"]
    out["ray2_over_inprocess_wall"] = out["ray-2"]["wall_s"] / out["inprocess"]["wall_s"]
    Path(args.json).write_text(json.dumps(out, indent=2) + "\n")
    print(
        "| mode | wall (s) | episodes/min | steady episodes/min | CPU s/episode | cores used |",
        file=sys.stderr,
    )
    print("|---|---|---|---|---|---|", file=sys.stderr)
    for mode in MODES:
        m = out[mode]
        print(
            f"| {mode} | {m['wall_s']:.1f} | {m['epm']:.1f} | {m['steady_epm']:.1f} | "
            f"{m['episode_cpu_s']:.2f} | {m['cores_used']:.2f} |",
            file=sys.stderr,
        )
    print(
        f"2 workers / 1 worker: {out['speedup_2_workers']:.2f}x steady, "
        f"{out['speedup_2_workers_end_to_end']:.2f}x end to end; rows identical: {identical}",
        file=sys.stderr,
    )
    return 0 if identical else 1


if __name__ == "__main__":
    raise SystemExit(main())
