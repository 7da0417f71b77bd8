"""`crowdsim compare SCENARIO --planner A --planner B [--seeds 0:20]`: one table of planners.

The same scenario, MPC and low level; only the social planner changes (every robot gets it). A
planner is named by a shipped checkpoint (``zara1_stl``, ``zara1_nostl``, ...), a ``.pt`` file,
a baseline (``straight``, ``social_force``), or any importable ``package.module:Class`` that
follows the planner protocol (docs/architecture.md; examples/clearance_planner.py). The table
has, per planner over the seeds: success rate, falls, collisions (robot hit person / person hit
robot), min distance, STL violations of the executed path (share of episodes with negative
robustness), time to goal. Under the table: 95% intervals (Wilson for rates, exact Poisson for
counts per robot episode, seeded bootstrap for mean times and distances) and the exact McNemar
test of each planner against the first on the same seeds (success, reached goal, no contact at
fault, no fall, no fall without contact; beside it the unpaired Fisher test), all from
crowdsim.stats. With ``--out DIR`` it writes ``compare.json`` (every episode's metrics, the
summaries with their intervals and the paired tests), ``compare.md`` (the tables) and
``compare.png`` (trajectories and commands of the first seed per planner, as in the seed paper's
Fig. 5c-d). ``crowdsim stats DIR/compare.json`` recomputes the intervals and tests of a finished
compare.
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import sys
from pathlib import Path
from typing import Any

from crowdsim.aggregate import metric_stat, numeric, paired_table, robot_rows
from crowdsim.aggregate import paired_tests as aggregate_paired_tests
from crowdsim.errors import UserError
from crowdsim.stats import Interval

# rho below -1e-3 counts as a violation: the MPC saturating a bound gives rho = -1e-7 (float32)
VIOLATION_TOL = 1e-3


def parse_seeds(text: str) -> list[int]:
    """``"0:20"`` -> 0..19, ``"3"`` -> [3], ``"0,4,7"`` -> [0, 4, 7]."""
    try:
        if ":" in text:
            a, b = text.split(":", 1)
            seeds = list(range(int(a), int(b)))
        else:
            seeds = [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise UserError(f"--seeds {text!r}: expected START:STOP, N or N,M,...") from None
    if not seeds or min(seeds) < 0:
        raise UserError(f"--seeds {text!r}: expected at least one seed >= 0")
    return seeds


def planner_override(name: str, n_robots: int) -> list[str]:
    """Scenario overrides that give every robot the planner ``name``: a registered planner
    other than "cvae" (or "package.module:Class"), else a CVAE checkpoint (file or shipped)."""
    from planners import PLANNERS

    if name != "cvae" and name in PLANNERS:
        spec = f"{{name: {name}}}"
    elif name.endswith(".pt"):
        spec = f"{{name: cvae, checkpoint: {json.dumps(str(Path(name).resolve()))}}}"
    else:
        spec = f"{{name: cvae, checkpoint: {name}}}"
    return [f"robots.{i}.planner={spec}" for i in range(n_robots)]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", help="scenario YAML")
    parser.add_argument(
        "--planner",
        action="append",
        required=True,
        help="planner: shipped checkpoint name, .pt file, registered name (straight) or an "
        "importable package.module:Class following the planner protocol (repeat)",
    )
    parser.add_argument("--seeds", default="0:20", help="seeds, e.g. 0:20 (default) or 0,3,5")
    parser.add_argument(
        "--backend", metavar="NAME", default=None,
        help="robot stack for every robot (the names of crowdsim.scenario.BACKENDS: "
        "crowdsim list backends; default: the scenario's)",
    )  # fmt: skip
    parser.add_argument("--duration", type=float, default=None, help="simulated seconds")
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario key for every planner, e.g. --set duration=20 (repeat)",
    )
    parser.add_argument("--out", default=None, help="folder for compare.json/.md/.png")
    parser.add_argument("--force", action="store_true", help="replace an existing --out folder")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def _mean(values: list[Any]) -> float | None:
    vals = [v for v in values if v is not None and not math.isnan(v)]
    return sum(vals) / len(vals) if vals else None


# compare.json's interval keys: the robot-row metric each is the statistic of
INTERVAL_METRICS = {
    "success_rate": "success",
    "reached_rate": "reached_goal",
    "fall_rate": "falls",
    "at_fault_per_episode": "collisions.at_fault",
    "collisions_per_episode": "collisions.total",
    "mean_min_distance": "min_distance",
    "mean_time_to_goal": "time_to_goal",
}


def intervals(rows: list[dict[str, Any]]) -> dict[str, Interval]:
    """95% intervals of the headline metrics over robot rows (crowdsim.aggregate)."""
    out = {}
    for key, col in INTERVAL_METRICS.items():
        values = [v for v in (numeric(r.get(col)) for r in rows) if v is not None]
        out[key] = metric_stat(col, values).as_interval()
    return out


def _interval_json(iv: Interval) -> dict[str, Any]:
    def num(x: float) -> float | None:
        return None if math.isnan(x) else x

    return {"estimate": num(iv.estimate), "low": num(iv.low), "high": num(iv.high),
            "method": iv.method, "n": iv.n}  # fmt: skip


def paired_tests(
    results: dict[str, list[dict[str, Any]]], reference: str | None = None
) -> list[dict[str, Any]]:
    """Each planner's episodes against ``reference``'s (default: the first) on the same
    seeds: :func:`crowdsim.aggregate.paired_tests` over their robot rows."""
    return aggregate_paired_tests({k: robot_rows(v) for k, v in results.items()}, reference)


def summarise(episodes: list[dict[str, Any]]) -> dict[str, Any]:
    """Aggregate robot-level metrics over episodes (every robot of every episode counts)."""
    rows = robot_rows(episodes)
    n = len(rows)

    def total(col: str) -> int:
        return sum(r.get(col, 0) for r in rows)

    return {
        "intervals": {k: _interval_json(iv) for k, iv in intervals(rows).items()},
        "episodes": len(episodes),
        "robots": n,
        "success_rate": sum(r["success"] for r in rows) / n,
        "reached_rate": sum(bool(r.get("reached_goal")) for r in rows) / n,
        "falls": total("falls"),
        "fall_rate": total("falls") / n,
        # falls with no contact before them: the locomotion failed, nobody knocked Digit over
        "falls_without_contact": total("fell_without_contact"),
        "collisions": total("collisions.total"),
        "at_fault": total("collisions.at_fault"),
        "robot_hit_person": total("collisions.robot_hit_person"),
        "person_hit_robot": total("collisions.person_hit_robot"),
        "robot_hit_obstacle": total("collisions.robot_hit_obstacle"),
        "pushed_into_obstacle": total("collisions.pushed_into_obstacle"),
        "min_distance": min(
            (r["min_distance"] for r in rows if r["min_distance"] is not None), default=None
        ),
        "mean_min_distance": _mean([r["min_distance"] for r in rows]),
        "velocity_violation_rate": sum(
            (r["stl_robustness_velocity"] or 0.0) < -VIOLATION_TOL for r in rows
        )
        / n,
        "heading_violation_rate": sum(
            (r["stl_robustness_heading"] or 0.0) < -VIOLATION_TOL for r in rows
        )
        / n,
        "mean_stl_robustness_velocity": _mean([r["stl_robustness_velocity"] for r in rows]),
        "mean_stl_robustness_heading": _mean([r["stl_robustness_heading"] for r in rows]),
        "intimate_time": _mean([r["personal_space_intrusions.intimate.time"] for r in rows]),
        "mean_time_to_goal": _mean([r["time_to_goal"] for r in rows]),
        "mean_ade": _mean([r["ade"] for r in rows]),
    }


def _f(v: Any, pct: bool = False) -> str:
    if v is None:
        return "-"
    if pct:
        return f"{100 * v:.0f}%"
    return f"{v:.3g}" if isinstance(v, float) else str(v)


TABLE_COLUMNS = (
    ("planner", lambda s: s["planner"]),
    ("episodes", lambda s: _f(s["episodes"])),
    (
        "success (reached goal)",
        lambda s: f"{_f(s['success_rate'], True)} ({_f(s['reached_rate'], True)})",
    ),
    ("falls", lambda s: f"{s['falls']}/{s['robots']}"),
    ("falls without contact", lambda s: f"{s['falls_without_contact']}/{s['robots']}"),
    ("robot at fault", lambda s: str(s["at_fault"])),
    (
        "collisions (robot/person hit, obstacle)",
        lambda s: (
            f"{s['collisions']} ({s['robot_hit_person']}/{s['person_hit_robot']}, "
            f"{s['robot_hit_obstacle']}"
            + (f" + {s['pushed_into_obstacle']} pushed" if s["pushed_into_obstacle"] else "")
            + ")"
        ),
    ),
    ("min distance (m)", lambda s: _f(s["min_distance"])),
    ("velocity violations", lambda s: _f(s["velocity_violation_rate"], True)),
    ("heading violations", lambda s: _f(s["heading_violation_rate"], True)),
    ("time to goal (s)", lambda s: _f(s["mean_time_to_goal"])),
)


def markdown_table(summaries: list[dict[str, Any]]) -> str:
    head = "| " + " | ".join(c for c, _ in TABLE_COLUMNS) + " |"
    sep = "|" + "|".join("---" for _ in TABLE_COLUMNS) + "|"
    body = ["| " + " | ".join(get(s) for _, get in TABLE_COLUMNS) + " |" for s in summaries]
    return "\n".join([head, sep, *body])


INTERVAL_ROWS = (
    ("success", "success_rate", True),
    ("reached goal", "reached_rate", True),
    ("falls", "fall_rate", True),
    ("contacts at fault per episode", "at_fault_per_episode", False),
    ("collisions per episode", "collisions_per_episode", False),
    ("mean min distance (m)", "mean_min_distance", False),
    ("mean time to goal (s)", "mean_time_to_goal", False),
)
METHOD_NAMES = {"wilson": "Wilson", "poisson": "exact Poisson", "bootstrap": "bootstrap"}


def _iv_cell(iv: dict[str, Any], pct: bool) -> str:
    if iv["estimate"] is None:
        return "-"
    if iv["low"] is None:
        return _f(iv["estimate"], pct)
    return f"{_f(iv['estimate'], pct)} [{_f(iv['low'], pct)}, {_f(iv['high'], pct)}]"


def interval_table(summaries: list[dict[str, Any]]) -> str:
    """Markdown: one row per metric, one column per planner, ``estimate [low, high]``."""
    head = "| metric (95% interval) | method | " + " | ".join(s["planner"] for s in summaries)
    lines = [head + " |", "|---|---|" + "---|" * len(summaries)]
    for label, key, pct in INTERVAL_ROWS:
        methods = {s["intervals"][key]["method"] for s in summaries} - {"none"}
        method = ", ".join(METHOD_NAMES[m] for m in sorted(methods)) or "-"
        cells = [_iv_cell(s["intervals"][key], pct) for s in summaries]
        lines.append(f"| {label} | {method} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def compare_markdown(summaries: list[dict[str, Any]], tests: list[dict[str, Any]]) -> str:
    """The text of compare.md: the table, the intervals, the paired tests."""
    parts = [markdown_table(summaries), "", "95% intervals over robot episodes "
             "(crowdsim.stats):", "", interval_table(summaries)]  # fmt: skip
    if tests:
        parts += ["", f"Paired on the same seeds against {tests[0]['reference']} (exact "
                  "McNemar: only the pairs where one planner has the outcome and the other "
                  "not count):", "", paired_table(tests)]  # fmt: skip
    return "\n".join(parts) + "\n"


def run(args: argparse.Namespace) -> int:
    from rich.console import Console
    from rich.table import Table
    from tqdm import tqdm

    from crowdsim.commands.run import commit_out_dir, one_thread, prepare_out_dir
    from crowdsim.runner import run_episode
    from crowdsim.scenario import load_scenario

    seeds = parse_seeds(args.seeds)
    import yaml

    try:
        raw = yaml.safe_load(Path(args.scenario).read_text())
        n_robots = len(raw.get("robots") or [None])
    except (OSError, yaml.YAMLError, AttributeError, TypeError):
        n_robots = 1  # load_scenario below reports the problem in one line
    scenarios = {
        p: load_scenario(args.scenario, [*args.overrides, *planner_override(p, n_robots)])
        for p in args.planner
    }
    if len(set(args.planner)) != len(args.planner):
        raise UserError("--planner: each planner once")
    base = next(iter(scenarios.values()))
    out = Path(args.out) if args.out else None
    tmp = prepare_out_dir(out, args.force) if out is not None else None
    one_thread()
    try:
        results: dict[str, list[dict[str, Any]]] = {}
        firsts = []
        bar = tqdm(
            total=len(seeds) * len(scenarios), desc="episodes", disable=args.quiet, file=sys.stderr
        )
        for label, sc in scenarios.items():
            results[label] = []
            for seed in seeds:
                res = run_episode(sc, seed=seed, backend=args.backend, duration=args.duration)
                results[label].append(res.metrics)
                if seed == seeds[0]:
                    firsts.append((label, res.record))
                bar.update(1)
        bar.close()
        summaries = [{"planner": k, **summarise(v)} for k, v in results.items()]
        tests = paired_tests(results)
        if tmp is not None and out is not None:
            from crowdsim.plots import plot_comparison

            payload = {
                "scenario": base.name,
                "seeds": seeds,
                "backend": args.backend,
                "summaries": summaries,
                "paired_tests": tests,
                "episodes": results,
            }
            (tmp / "compare.json").write_text(json.dumps(payload, indent=1, default=str))
            (tmp / "compare.md").write_text(compare_markdown(summaries, tests))
            plot_comparison(firsts, tmp / "compare.png", title=f"{base.name}, seed {seeds[0]}")
            commit_out_dir(tmp, out)
    except BaseException:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
        raise
    table = Table(title=f"{base.name}: {len(seeds)} seeds per planner")
    for col, _ in TABLE_COLUMNS:
        table.add_column(col, justify="left" if col == "planner" else "right")
    for s in summaries:
        table.add_row(*(get(s) for _, get in TABLE_COLUMNS))
    Console(width=160).print(table)
    print("95% intervals over robot episodes (crowdsim.stats):")
    print(interval_table(summaries))
    for t in tests:
        print(f"{t['planner']} vs {t['reference']}, {t['outcome']}: only {t['reference']} "
              f"{t['only_reference']}, only {t['planner']} {t['only_planner']} of {t['pairs']} "
              f"pairs, exact McNemar p = {t['p_value']:.3g}")  # fmt: skip
    if out is not None:
        names = ", ".join(sorted(p.name for p in out.iterdir()))
        print(f"wrote {out}/: {names} (compare.png: trajectories and commands, seed "
              f"{seeds[0]})", file=sys.stderr)  # fmt: skip
    return 0
