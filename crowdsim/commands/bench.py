"""`crowdsim bench [--planner P ...] [--quick] [--backend lip|mujoco]`: the benchmark suite.

Runs every case of the fixed, versioned suite (``--list`` prints it) for each planner, 20
seeds per case (3 with ``--quick``), on the sweep machinery: ``--workers N`` or
``--ray-address`` run on Ray, and running the same command into the same ``--out`` again
resumes (finished episodes are skipped). Writes ``DIR/bench.json`` (settings, suite version,
one row per episode, intervals, summary, paired tests), ``DIR/bench.md`` (one table per case,
one summary row per planner, the paired tests against the first planner or ``--reference``)
and ``DIR/bench.png``. A planner is ``cvae_stl`` / ``cvae_nostl`` (weights with the case's
scene held out), a registered name (``straight``, ``social_force``, ``cvm``), or any
importable ``package.module:Class`` that follows the planner protocol (docs/architecture.md).
Exit code 0 when every episode finished, 1 when some failed, 2 for bad arguments, 130 when
interrupted. See docs/benchmark.md.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from crowdsim.errors import UserError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--planner",
        action="append",
        default=None,
        help="planner (repeat): cvae_stl, cvae_nostl, straight, social_force, cvm, cvm_s, shipped "
        "weights, a .pt file or package.module:Class (default: the five shipped planners)",
    )
    parser.add_argument("--list", action="store_true", help="print the suite's cases and exit")
    parser.add_argument("--quick", action="store_true", help="3 seeds per case instead of 20")
    parser.add_argument(
        "--backend", choices=["lip", "mujoco"], default="lip", help="backend of every robot"
    )
    parser.add_argument(
        "--case", dest="cases", action="append", default=None, metavar="NAME",
        help="run only this case (repeat; the result is marked 'custom')",
    )  # fmt: skip
    parser.add_argument(
        "--seeds", default=None,
        help="seeds instead of the suite's (START:STOP, N, comma list; marked 'custom')",
    )  # fmt: skip
    parser.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
        help="override a key of every case, e.g. --set duration=10 (marked 'custom')",
    )  # fmt: skip
    parser.add_argument(
        "--reference", default=None, help="planner the paired tests compare against (default "
        "the first)",
    )  # fmt: skip
    parser.add_argument(
        "--workers", type=int, default=None,
        help="episodes at a time (default 1: in this process; >1: a local Ray runtime)",
    )  # fmt: skip
    parser.add_argument(
        "--ray-address", default=None, metavar="ADDR",
        help="run on an existing Ray cluster (ray://HEAD:10001 or HEAD:6379)",
    )  # fmt: skip
    parser.add_argument(
        "--ray-runtime-env", default=None, metavar="JSON",
        help='Ray runtime_env for the workers, e.g. \'{"env_vars": {"CROWDSIM_DATA": "/d"}}\'',
    )  # fmt: skip
    parser.add_argument("--out", default=None, help="output folder (default bench/FORM-TIME)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def _list() -> int:
    from crowdsim.bench import CASES, SUITE_NAME, SUITE_VERSION
    from crowdsim.bench.suite import FULL_SEEDS, QUICK_SEEDS

    print(f"{SUITE_NAME} {SUITE_VERSION}: {len(CASES)} cases, {FULL_SEEDS} seeds each "
          f"({QUICK_SEEDS} with --quick)")  # fmt: skip
    for c in CASES:
        print(f"  {c.name:14s} {c.kind:13s} {c.crowd:21s} weights: {c.weights_scene:6s} {c.what}")
    return 0


def run(args: argparse.Namespace) -> int:
    if args.list:
        return _list()
    from crowdsim.bench import SHIPPED, run_bench
    from crowdsim.commands._progress import EpisodeProgress
    from crowdsim.commands.sweep import parse_runtime_env
    from crowdsim.sweep import parse_seeds

    if args.workers is not None and args.workers < 1:
        raise UserError(f"--workers {args.workers}: allowed: a positive integer")
    seeds = parse_seeds(args.seeds) if args.seeds is not None else None
    planners = args.planner or list(SHIPPED)
    workers = args.workers if (args.workers is not None or args.ray_address) else 1
    form = "quick" if args.quick else "full"
    out = Path(args.out) if args.out else Path("bench") / f"{form}-{time.strftime('%Y%m%d-%H%M%S')}"
    progress = EpisodeProgress("bench", out, quiet=args.quiet)
    with progress.running():
        result = run_bench(
            planners, out, quick=args.quick, backend=args.backend, cases=args.cases,
            seeds=seeds, overrides=args.overrides, reference=args.reference, workers=workers,
            ray_address=args.ray_address, runtime_env=parse_runtime_env(args.ray_runtime_env),
            on_start=progress.on_start, on_row=progress.on_row,
            command="crowdsim bench " + " ".join(sys.argv[2:]),
        )  # fmt: skip
    print(f"{'planner':28s} robot episodes  success        at-fault contacts/episode")
    for name, s in result.summary.items():
        succ, fault = s.get("success"), s.get("collisions.at_fault")
        print(f"{name:28s} {s['robot_episodes']:14d}  {_iv(succ):14s} {_iv(fault)}")
    for planner, cases in result.skipped.items():
        if cases:
            print(f"{planner}: no weights for {', '.join(cases)} (left out)", file=sys.stderr)
    if result.failed:
        print(f"{result.failed} episodes failed; their errors are in {out / 'summary.md'}",
              file=sys.stderr)  # fmt: skip
    names = ", ".join(p.name for p in result.files)
    print(f"wrote {out}/: {names}", file=sys.stderr)
    return 1 if result.failed else 0


def _iv(iv: dict | None) -> str:
    if not iv or iv["estimate"] is None:
        return "-"
    if iv["low"] is None:
        return f"{iv['estimate']:.2f}"
    return f"{iv['estimate']:.2f} [{iv['low']:.2f}, {iv['high']:.2f}]"
