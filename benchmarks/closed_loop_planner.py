"""What a planner does near people in closed loop: pace, commands and MPC status by distance.

Runs a scenario (default: the built-in demo) for each planner on the same seeds and logs every
step of the robot stack: the distance to the nearest person the MPC sees, the plan's first-step
speed and pace (|p_1| / 0.4 s, |p_8| / 3.2 s), its speed towards that person, the robot's speed,
the MPC's commanded end-of-step speed and its status (``slack``: the CBF rows needed slack).
Prints per planner the outcome (success, contacts, robot at fault, falls), those figures
averaged in bins of the distance, the time of the first approach within 1 m and the share of
slack plans that command >= 1 m/s or <= 0 m/s; and before each contact the four steps that led
to it. ``--paths`` changes the planner's paths before the MPC gets them (an experiment, not a
robot): ``envelope:NAME`` projects them onto that envelope (planners/projection.py, e.g.
``envelope:measured``: the box's speeds), ``scale:K`` stretches them by K and projects them
onto ``REGION``.

    python -m benchmarks.closed_loop_planner --backend lip --seeds 0:48 \\
        --planner zara1_stl --planner zara1_stl_box --json out.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

import crowdsim.robot_backends as rb
from crowdsim.runner import STEP_TIME, run_episode
from crowdsim.scenario import load_scenario
from planners.projection import project_paths
from robot.limits import REGION, envelope

DEMO = Path(__file__).resolve().parents[1] / "crowdsim" / "scenarios" / "demo.yaml"
BINS = (0.0, 1.0, 1.5, 2.0, 3.0, np.inf)  # m, centre distance to the nearest person


def transform(paths: str | None, rel: np.ndarray, heading: float) -> np.ndarray:
    """The experiment's change of one path ``rel`` (8, 2), relative to the robot."""
    if not paths:
        return rel
    kind, _, arg = paths.partition(":")
    if kind == "scale":
        return project_paths(rel[None] * float(arg), np.array([heading]), REGION)[0]
    if kind == "envelope":
        return project_paths(rel[None], np.array([heading]), envelope(arg))[0]
    raise SystemExit(f"--paths {paths!r}: use envelope:NAME or scale:K")


class StepLog:
    """Wraps ``RobotStack.begin_step`` to log every step; restored by :meth:`close`."""

    def __init__(self, paths: str | None = None) -> None:
        self.rows: list[dict[str, float | str]] = []
        self._orig = rb.RobotStack.begin_step
        log = self

        def begin_step(stack: Any, path_world: Any, goal_world: Any, pedestrians: Any) -> None:
            state = stack.low.lip_state()
            here = np.array([state.x, state.y])
            anchor = stack.low.position_velocity()[0]
            path = np.asarray(path_world, float).reshape(-1, 2)
            path = transform(paths, path - anchor, state.theta) + anchor
            log._orig(stack, path, goal_world, pedestrians)
            peds = np.asarray(pedestrians, float).reshape(-1, 4)
            r = stack.last
            d = np.linalg.norm(peds[:, :2] - here, axis=1) if len(peds) else np.array([np.inf])
            i = int(np.argmin(d))
            n = (peds[i, :2] - here) / max(float(d[i]), 1e-9) if len(peds) else np.zeros(2)
            first = path[0] - anchor
            log.rows.append({
                "d_near": float(d[i]),
                "plan_first": float(np.linalg.norm(first) / STEP_TIME),
                "plan_pace": float(np.linalg.norm(path[-1] - anchor) / (len(path) * STEP_TIME)),
                "plan_towards": float(first @ n / STEP_TIME),
                "speed": float(np.linalg.norm(stack.low.position_velocity()[1])),
                "v_cmd": float(r.v_sag_cmd),
                "status": r.status,
            })  # fmt: skip

        rb.RobotStack.begin_step = begin_step

    def close(self) -> None:
        rb.RobotStack.begin_step = self._orig


def planner_overrides(name: str) -> list[str]:
    if name in ("straight", "social_force"):
        return [f"robots.0.planner={{name: {name}}}"]
    return [f"robots.0.planner={{name: cvae, checkpoint: {name}}}"]


def run(scenario: str, name: str, seeds: list[int], backend: str, paths: str | None,
        overrides: list[str]) -> list[dict[str, Any]]:  # fmt: skip
    sc = load_scenario(scenario, planner_overrides(name) + overrides)
    rid = sc.robot_ids[0]
    episodes = []
    for seed in seeds:
        log = StepLog(paths)
        try:
            res = run_episode(sc, seed=seed, backend=backend)
        finally:
            log.close()
        m = res.metrics["robots"][rid]
        c = m["collisions"]
        episodes.append({
            "planner": name, "seed": seed, "success": bool(m["success"]),
            "reached": bool(m["reached_goal"]), "falls": int(m["falls"]),
            "contacts": int(c["total"]), "at_fault": int(c["at_fault"]),
            "events": c["events"], "log": log.rows,
        })  # fmt: skip
        print(f"{name} seed {seed}: success {m['success']}, contacts {c['total']}, "
              f"at fault {c['at_fault']}, falls {m['falls']}", flush=True)  # fmt: skip
    return episodes


def report(episodes: list[dict[str, Any]]) -> str:
    steps = [s for e in episodes for s in e["log"]]
    d = np.array([s["d_near"] for s in steps])
    lines = [
        f"success {sum(e['success'] for e in episodes)}/{len(episodes)}, contacts "
        f"{sum(e['contacts'] for e in episodes)}, robot at fault "
        f"{sum(e['at_fault'] for e in episodes)}, falls {sum(e['falls'] for e in episodes)}",
        "| nearest person (m) | steps | plan first step (m/s) | plan pace (m/s) | plan towards "
        "the person (m/s) | robot speed (m/s) | commanded v_sag (m/s) | slack share |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for lo, hi in zip(BINS[:-1], BINS[1:], strict=True):
        sel = [s for s, x in zip(steps, d, strict=True) if lo <= x < hi]
        if not sel:
            continue
        mean = {k: np.mean([s[k] for s in sel]) for k in
                ("plan_first", "plan_pace", "plan_towards", "speed", "v_cmd")}  # fmt: skip
        slack = np.mean([s["status"] == "slack" for s in sel])
        lines.append(
            f"| {lo:g}-{hi:g} | {len(sel)} | {mean['plan_first']:.2f} | "
            f"{mean['plan_pace']:.2f} | {mean['plan_towards']:.2f} | {mean['speed']:.2f} | "
            f"{mean['v_cmd']:.2f} | {slack:.2f} |"
        )
    first = []
    for e in episodes:
        near = np.flatnonzero(np.array([s["d_near"] for s in e["log"]]) < 1.0)
        first.append(near[0] * STEP_TIME if near.size else np.nan)
    slack_cmd = np.array([s["v_cmd"] for s in steps if s["status"] == "slack"])
    fast = float(np.mean(slack_cmd >= 1.0)) if slack_cmd.size else float("nan")
    stop = float(np.mean(slack_cmd <= 0.0)) if slack_cmd.size else float("nan")
    lines.append(
        f"first person within 1 m: median {np.nanmedian(first):.1f} s; slack plans "
        f"{slack_cmd.size}, commanding >= 1 m/s {fast:.0%}, <= 0 m/s {stop:.0%}"
    )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default=str(DEMO), help="scenario YAML (default: demo)")
    parser.add_argument("--planner", action="append", required=True, help="name (repeat)")
    parser.add_argument("--seeds", default="0:18", help="A:B or a list S,S,... (default 0:18)")
    parser.add_argument("--backend", default="lip", help="lip or mujoco (default lip)")
    parser.add_argument("--paths", default=None, help="envelope:NAME or scale:K (see above)")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="K=V")
    parser.add_argument("--json", default=None, help="write every episode and step here")
    args = parser.parse_args(argv)
    if ":" in args.seeds:
        lo, hi = (int(v) for v in args.seeds.split(":"))
        seeds = list(range(lo, hi))
    else:
        seeds = [int(v) for v in args.seeds.split(",")]
    table = {}
    for name in args.planner:
        table[name] = run(args.scenario, name, seeds, args.backend, args.paths, args.overrides)
    for name, episodes in table.items():
        print(f"\n{name}" + (f" (paths {args.paths})" if args.paths else "") + ": "
              + report(episodes))  # fmt: skip
    if args.json:
        Path(args.json).write_text(json.dumps(table))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
