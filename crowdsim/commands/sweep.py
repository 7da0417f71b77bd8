"""`crowdsim sweep SCENARIO...`: scenarios x seeds x overrides, each episode a task.

One row per episode goes to ``DIR/episodes.parquet`` (``.csv`` without pyarrow), the means
with 95% confidence intervals per group to ``DIR/summary.md``. Running the same command into
the same ``--out`` again resumes: finished episodes are skipped. ``--workers 1`` (the
default) runs in this process without Ray; more workers or ``--ray-address`` run on Ray.
The exit code is 0 when every episode finished, 1 when some failed (their errors are in the
table and the summary), 2 for bad arguments, 130 when interrupted. See docs/sweeps.md.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from crowdsim.errors import UserError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenarios", nargs="+", metavar="SCENARIO", help="scenario YAML files")
    parser.add_argument(
        "--seeds",
        default="0:10",
        help="seeds: START:STOP (STOP excluded), START:STOP:STEP, N, or a comma list "
        "(default 0:10)",
    )
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario key; repeat a key to sweep its values "
        "(--set crowd.radius=0.2 --set crowd.radius=0.3)",
    )
    parser.add_argument(
        "--backend", metavar="NAME", default=None,
        help="robot stack for every robot (the names of crowdsim.scenario.BACKENDS: "
        "crowdsim list backends; default: the scenario's)",
    )  # fmt: skip
    parser.add_argument(
        "--workers",
        type=int,
        default=None,
        help="episodes at a time (default 1: in this process; >1: a local Ray runtime; with "
        "--ray-address: the cluster's CPUs)",
    )
    parser.add_argument(
        "--ray-address",
        default=None,
        metavar="ADDR",
        help="run on an existing Ray cluster (ray://HEAD:10001 or HEAD:6379)",
    )
    parser.add_argument(
        "--ray-runtime-env",
        default=None,
        metavar="JSON",
        help='Ray runtime_env for the workers, e.g. \'{"env_vars": {"CROWDSIM_DATA": "/d"}}\'',
    )
    parser.add_argument(
        "--executor",
        choices=["auto", "ray", "inprocess"],
        default="auto",
        help="auto (default): in-process for one worker, else Ray",
    )
    parser.add_argument("--out", default=None, help="output folder (default: sweeps/NAME-TIME)")
    parser.add_argument(
        "--retry-failed", action="store_true", help="on resume, rerun failed episodes too"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def parse_runtime_env(text: str | None) -> dict | None:
    """The --ray-runtime-env JSON object (None when not given); a one-line error otherwise."""
    if text is None:
        return None
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise UserError(
            f"--ray-runtime-env: not JSON ({exc.msg} at column {exc.pos + 1})"
        ) from None
    if not isinstance(value, dict):
        raise UserError("--ray-runtime-env: expected a JSON object")
    return value


def run(args: argparse.Namespace) -> int:
    from rich.console import Console
    from rich.table import Table

    from crowdsim.commands._progress import EpisodeProgress
    from crowdsim.sweep import expand_tasks, parse_seeds, run_sweep, summarize

    if args.workers is not None and args.workers < 1:
        raise UserError(f"--workers {args.workers}: allowed: a positive integer")
    seeds = parse_seeds(args.seeds)
    runtime_env = parse_runtime_env(args.ray_runtime_env)
    tasks = expand_tasks(args.scenarios, seeds, args.overrides, backend=args.backend)
    workers = args.workers if (args.workers is not None or args.ray_address) else 1
    if args.out:
        out = Path(args.out)
    else:
        stamp = time.strftime("%Y%m%d-%H%M%S")
        out = Path("sweeps") / f"{Path(args.scenarios[0]).stem}-{stamp}"
    manifest = {
        "scenarios": [str(Path(p).resolve()) for p in args.scenarios],
        "seeds": args.seeds,
        "overrides": list(args.overrides),
        "backend": args.backend,
        "episodes": len(tasks),
        "command": "crowdsim sweep " + " ".join(sys.argv[2:]),
    }
    console = Console(stderr=True)
    progress = EpisodeProgress("sweep", out, quiet=args.quiet)
    with progress.running():
        result = run_sweep(
            tasks,
            out,
            workers=workers,
            executor=args.executor,
            ray_address=args.ray_address,
            runtime_env=runtime_env,
            retry_failed=args.retry_failed,
            on_start=progress.on_start,
            on_row=progress.on_row,
            manifest=manifest,
            title=f"Sweep: {', '.join(Path(p).stem for p in args.scenarios)}",
        )

    table = Table(title=f"sweep: {result.total} episodes ({result.skipped} resumed)")
    for col in ("group", "episodes", "failed", "success (95% CI)", "robot at fault"):
        table.add_column(col, justify="left" if col == "group" else "right")
    for g in summarize(result.rows):
        cells = []
        for s in g.stat("success"):
            ci = "" if s.low != s.low else f" [{s.low:.2f}, {s.high:.2f}]"
            cells.append(f"{s.mean:.2f}{ci}")
        # robot-at-fault contacts over the group's episodes (mean x n: a count)
        fault = "; ".join(f"{round(s.mean * s.n)}" for s in g.stat("collisions.at_fault"))
        table.add_row(
            g.label, str(g.episodes), str(g.failed), "; ".join(cells) or "-", fault or "-"
        )
    console.print(table)
    if result.failed:
        print(
            f"{result.failed} episodes failed; their errors are in {result.summary}",
            file=sys.stderr,
        )
    print(f"wrote {result.table} and {result.summary}", file=sys.stderr)
    return 1 if result.failed else 0
