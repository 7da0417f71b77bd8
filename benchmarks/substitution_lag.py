"""Where a substituting robot loses pace: planner, MPC or avoidance, step by step.

Runs the LIP substitution episodes of docs/reproduction.md (Fig. 5b: ``crowd.dataset.substitute:
random``, seeds 0..19) for one planner checkpoint and records, at every 0.4 s step, the mean
speed of the planner's path (|p_8| / 3.2 s), the end-of-step velocity the MPC commanded, the
one the same MPC commands on the same path with nobody around (a copy of the planner solved
without pedestrians: what the CBF costs), and the robot's LIP velocity. Per episode it reports
ADE / FDE, whether the goal was reached, the pedestrian's own mean speed (path length of the
ground truth over its duration) and the medians of those signals; at the end the medians over
the episodes.

    python -m benchmarks.substitution_lag scenarios/zara1_substitution.yaml \\
        --checkpoint zara1_stl --seeds 0:20 --json out.json

The MPC's bounds are on the end-of-step velocity, 1.125 x the mean speed of a steady step
(robot/limits.py), so a plan of mean speed v asks for about 1.125 v.
"""

from __future__ import annotations

import argparse
import copy
import json
import statistics
from pathlib import Path
from typing import Any

import numpy as np

import crowdsim.robot_backends as rb
from crowdsim.runner import run_episode
from crowdsim.scenario import load_scenario

BRAKE = 0.3  # m/s: a step whose command is this far below the pedestrian-free one is a brake


class StepLog:
    """Wraps RobotStack.begin_step to log each plan (restored by :meth:`close`)."""

    def __init__(self) -> None:
        self.rows: list[dict[str, float]] = []
        self._orig = rb.RobotStack.begin_step
        log = self

        def begin_step(stack: rb.RobotStack, path_world: Any, goal_world: Any, peds: Any) -> None:
            state = stack.low.lip_state()
            anchor = stack.low.position_velocity()[0]
            path = np.asarray(path_world, float).reshape(-1, 2)
            free = copy.deepcopy(stack.mpc)  # same warm start and memory, nobody around
            shifted = path + (np.array([state.x, state.y]) - anchor)
            alone = free.solve(state, shifted, np.asarray(goal_world, float), np.zeros((0, 4)))
            log._orig(stack, path_world, goal_world, peds)
            log.rows.append({
                "plan_speed": float(np.linalg.norm(path[-1] - anchor) / (0.4 * path.shape[0])),
                "v_cmd": float(stack.last.v_sag_cmd),
                "v_cmd_alone": float(alone.v_sag_cmd),
                "xdot": float(state.xdot),
            })  # fmt: skip

        rb.RobotStack.begin_step = begin_step

    def close(self) -> None:
        rb.RobotStack.begin_step = self._orig


def ground_truth_speed(gt: np.ndarray) -> float:
    pts = gt[~np.isnan(gt[:, 0])]
    if pts.shape[0] < 2:
        return float("nan")
    return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum() / (0.4 * (pts.shape[0] - 1)))


def episode(sc: Any, seed: int) -> dict[str, Any]:
    log = StepLog()
    try:
        res = run_episode(sc, seed=seed, backend="lip")
    finally:
        log.close()
    rid = sc.robot_ids[0]
    m = res.metrics["robots"][rid]
    gt = np.asarray(res.record.robots[rid].ground_truth, float)
    rows = log.rows
    med = lambda k: float(np.median([r[k] for r in rows]))  # noqa: E731
    brakes = sum(r["v_cmd"] < r["v_cmd_alone"] - BRAKE for r in rows)
    return {
        "seed": seed,
        "pedestrian": res.metrics.get("substituted_id"),
        "ade": m["ade"],
        "fde": m["fde"],
        "reached_goal": bool(m["reached_goal"]),
        "time_to_goal": m.get("time_to_goal"),
        "pedestrian_speed": ground_truth_speed(gt),
        "plan_speed": med("plan_speed"),
        # the first plan is made from the pedestrian's recorded past, the later ones from the
        # robot's own: their difference is what continuing the robot's past costs
        "first_plan_speed": rows[0]["plan_speed"] if rows else float("nan"),
        "robot_speed": float(m["mean_speed"]),
        "v_cmd": med("v_cmd"),
        "v_cmd_alone": med("v_cmd_alone"),
        "brake_steps": int(brakes),
        "steps": len(rows),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", help="a dataset substitution scenario (LIP is used)")
    parser.add_argument("--checkpoint", required=True, help="planner weights (name or file)")
    parser.add_argument("--seeds", default="0:20", help="A:B (default 0:20)")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="K=V")
    parser.add_argument("--json", default=None, help="write every episode's figures here")
    args = parser.parse_args(argv)
    lo, hi = (int(v) for v in args.seeds.split(":"))
    overrides = [
        "crowd.dataset.substitute=random",
        f"robots.0.planner.checkpoint={args.checkpoint}",
        *args.overrides,
    ]
    sc = load_scenario(args.scenario, overrides)
    rows = []
    for seed in range(lo, hi):
        r = episode(sc, seed)
        rows.append(r)
        print(
            f"seed {seed:2d} ped {r['pedestrian']}: ADE {r['ade']:.2f} FDE {r['fde']:.2f} "
            f"goal {'yes' if r['reached_goal'] else 'no '} | pedestrian "
            f"{r['pedestrian_speed']:.2f} m/s, first plan {r['first_plan_speed']:.2f}, plan "
            f"{r['plan_speed']:.2f}, MPC {r['v_cmd']:.2f} "
            f"(alone {r['v_cmd_alone']:.2f}) "
            f"brakes {r['brake_steps']}/{r['steps']}, robot {r['robot_speed']:.2f}",
            flush=True,
        )
    med = lambda k: statistics.median(r[k] for r in rows)  # noqa: E731
    summary = {
        "checkpoint": args.checkpoint,
        "episodes": len(rows),
        "median_ade": med("ade"),
        "goals_reached": sum(r["reached_goal"] for r in rows),
        "median_pedestrian_speed": med("pedestrian_speed"),
        "median_first_plan_speed": med("first_plan_speed"),
        "median_plan_speed": med("plan_speed"),
        "median_robot_speed": med("robot_speed"),
        "median_v_cmd": med("v_cmd"),
        "median_v_cmd_alone": med("v_cmd_alone"),
        "brake_steps": sum(r["brake_steps"] for r in rows),
        "steps": sum(r["steps"] for r in rows),
    }
    print(
        f"{args.checkpoint}: median ADE {summary['median_ade']:.2f} m, goals "
        f"{summary['goals_reached']}/{len(rows)}; medians: pedestrian "
        f"{summary['median_pedestrian_speed']:.2f} m/s, first plan "
        f"{summary['median_first_plan_speed']:.2f}, plan {summary['median_plan_speed']:.2f}, "
        f"MPC end velocity {summary['median_v_cmd']:.2f} (alone "
        f"{summary['median_v_cmd_alone']:.2f}); brake steps {summary['brake_steps']}/"
        f"{summary['steps']}; robot {summary['median_robot_speed']:.2f}"
    )
    if args.json:
        Path(args.json).write_text(json.dumps({"summary": summary, "episodes": rows}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
