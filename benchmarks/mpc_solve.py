"""Step-planner solve time: OSQP sequential QP (robot/mpc/) against CasADi + IPOPT.

The standard set: seeded crowded scenes (Digit walking 8 m to a goal through a crowd of 10
pedestrians on constant-velocity tracks: oncoming close to its line, crossing, standing or
strolling), played in closed loop with the LIP step map for 25 walking steps each.  At every
step the SQP solves the program (warm-started, as in an episode) and IPOPT solves the very
same program (built once in CasADi with the problem data as parameters, started from the
same initial guess).  Three closed loops run on the same scenes, each with IPOPT on its own
problems: the default SQP, the SQP with restarts whenever a pedestrian binds ("binding_*"),
the real-time-iteration mode, one QP per step ("rti_*"), and the SQP on the sparse QP form
(states and inputs as variables, ``MpcConfig(qp_form="sparse")``, "sparse_*").

    python -m benchmarks.mpc_solve --json OUT [--scenes 12] [--steps 25] [--seed 0]
                                   [--envelope default|published|measured|region]
                                   [--cbf default|stack] [--speed 0.7]
                                   [--loops sqp,binding,rti,sparse] [--qp-solvers osqp,daqp]
                                   [--mpc KEY=VALUE ...] [--basins N]

Every loop runs once per QP back end of ``--qp-solvers`` (default: all of
robot.mpc.qp.QP_BACKENDS), on the same scenes, each with IPOPT on its own problems in the
same run.

``--loops`` runs only the named loops (their keys only; default: all four): ``--loops sqp``
is the quick check of the default SQP on another scene set.  ``--mpc KEY=VALUE`` (repeat)
changes an ``MpcConfig`` setting of every loop, e.g. ``--mpc osqp_rho=0.1``.

``--envelope`` picks the bounds: ``default`` = robot/limits.py's DEFAULT_LIMITS, or a named
envelope (robot.limits.envelope): ``published`` (the published Digit figures), ``measured``
(the measured box), ``region`` (the speed-dependent region: turn bound f and lateral bound g
of the speed, the MPC's turn and lateral rows, IPOPT's g).  ``--cbf stack``: the robot stack's
CBF (crowdsim.robot_backends.stack_mpc_config: a row for everyone predicted within 3 m of the
reference path, at most 12) instead of MpcConfig's 3 closest.  ``--speed``: the mean speed of
the straight-to-goal path (m/s).  The envelope and avoidance set is
``--envelope region --cbf stack --speed 1.0`` (g falls from 0.3 to 0.075 m/s and f from 0.4
to 0.26 rad between 0.6 and 1.0 m/s, so the rows bind).

Every problem is built as the planner builds its own, with the lateral velocities already
commanded (``StepPlanner.lateral``), so IPOPT solves the same program.  A plan that needed CBF
slack is re-planned by the planner (``MpcConfig.slack_speed``: its speeds capped; robot/mpc/
slack_replan.py), and the plan it returns answers that re-plan's program: there IPOPT solves
the re-plan's program too, from the plan the re-plan starts from, its cost is the one the
gap compares with, and its time is the sum of IPOPT's two solves (as the planner's is of its
two).

Keys of OUT: ``rows``, one per loop and QP back end (``loop``, ``qp_solver`` and the keys
below without prefix); ``median_ms_by_qp_solver`` / ``cpu_median_ms_by_qp_solver`` /
``speedup_by_qp_solver`` / ``cpu_speedup_by_qp_solver``: {back end: {loop: value}};
``load_average``: the machine's 1-minute load at the start and end.  The flat keys below
(with the prefixes binding_, rti_, sparse_) are those of the default back end
(``default_qp_solver``):
  median_ms, p95_ms, ipopt_median_ms  wall time per solve; speedup = IPOPT / SQP medians
  cpu_median_ms, ipopt_cpu_median_ms, cpu_speedup  thread CPU time (steadier when the
                                      machine is shared); cpu_p95_ms its 95th percentile
  cost_gap, cost_gap_median           95th percentile / median of
                                      (J_sqp - J_ipopt) / max(J_ipopt, 1), IPOPT on the
                                      program the plan answers (a re-plan's where one was made)
  cost_gap_first_program              95th percentile with IPOPT on the first program always
                                      (a re-planned plan on that program's objective: what
                                      the re-plan's cap costs is in it)
  replanned                           plans re-planned in CBF slack (slack_speed)
  h_min_plan_feasible                 smallest planned h over the feasible problems that
                                      start outside every disc, h(S_0) >= 0 (the paper's case)
  feasible_violations                 feasible problems whose SQP plan needed CBF slack
  feasible_first_plan_violations      ... whose first plan (before a re-plan) needed it
  infeasible_problems                 problems IPOPT also needs slack for (non-reactive
                                      pedestrians walking into the robot)
  h_min                               smallest h of the executed path against every
                                      pedestrian, infeasible encounters included
  mean_sqp_iterations, statuses, n_problems, command
  basins (with --basins N)            the N largest gaps re-solved: the SQP from its own plan
                                      (3x the iterations) and from IPOPT's answer, IPOPT from
                                      the SQP's plan; both staying put: separate local minima
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np
import yaml
from tqdm import tqdm

from robot.limits import DEFAULT_LIMITS, ENVELOPE_NAMES, LocomotionLimits, envelope
from robot.lip import LipState
from robot.mpc import MpcConfig, StepPlanner, apply_first_step, build_problem
from robot.mpc.qp import QP_BACKENDS
from robot.mpc.reference import IpoptStepPlanner

GOAL_DISTANCE = 8.0  # m
N_PEDESTRIANS = 10
MEAN_SPEED = 0.7  # m/s, mean speed of the straight-to-goal path


def scene(seed: int) -> tuple[LipState, np.ndarray, np.ndarray]:
    """Robot start, goal, pedestrians (n, 4) of one seeded crowded scene."""
    rng = np.random.default_rng(seed)
    start = LipState(0.0, 0.0, float(rng.uniform(-0.3, 0.3)), float(rng.uniform(0.0, 0.6)))
    goal = np.array([GOAL_DISTANCE, rng.uniform(-1.0, 1.0)])
    peds = []
    for i in range(N_PEDESTRIANS):
        kind = i % 3
        if kind == 0:  # oncoming, passing close to the robot's line
            p = [rng.uniform(3.0, 9.0), rng.choice([-1.0, 1.0]) * rng.uniform(0.5, 1.5)]
            v = [-rng.uniform(0.3, 1.0), rng.uniform(-0.1, 0.1)]
        elif kind == 1:  # crossing
            side = rng.choice([-1.0, 1.0])
            p = [rng.uniform(1.5, 7.0), side * rng.uniform(1.5, 4.0)]
            v = [rng.uniform(-0.2, 0.2), -side * rng.uniform(0.3, 1.0)]
        else:  # standing or strolling near the line
            p = [rng.uniform(1.5, 7.0), rng.uniform(-1.5, 1.5)]
            v = rng.uniform(-0.2, 0.2, 2).tolist()
        peds.append(p + list(v))
    return start, goal, np.array(peds)


def straight_path(
    state: LipState, goal: np.ndarray, n: int, speed: float = MEAN_SPEED,
    limits: LocomotionLimits = DEFAULT_LIMITS,
) -> np.ndarray:  # fmt: skip
    """The straight-to-goal baseline planner: n waypoints at the mean speed (stopping there)."""
    pos = np.array([state.x, state.y])
    d = goal - pos
    dist = float(np.hypot(*d))
    step = speed * limits.step_time
    s = np.minimum(step * np.arange(1, n + 1), dist)
    return pos + (d / max(dist, 1e-9)) * s[:, None]


# name -> (RTI mode, MpcConfig overrides, key prefix in OUT)
LOOPS = {
    "sqp": (False, {}, ""),
    "binding": (False, {"restarts": "binding"}, "binding_"),
    "rti": (True, {}, "rti_"),
    "sparse": (False, {"qp_form": "sparse"}, "sparse_"),
}


def run(
    scenes: int,
    steps: int,
    seed: int,
    rti: bool,
    ipopt: IpoptStepPlanner,
    desc: str,
    limits: LocomotionLimits = DEFAULT_LIMITS,
    speed: float = MEAN_SPEED,
    **kw,
):
    cfg = MpcConfig.from_settings({"rti": rti, **kw})
    planner = StepPlanner(cfg, limits)
    replan = planner.slack_replan
    # IPOPT on the program each plan answers: the first plan's limits (without the change
    # bounds with change_rows "slack"), and a re-plan's (slack_speed's cap) where one was made
    peers = {limits: ipopt}

    def peer(lim: LocomotionLimits) -> IpoptStepPlanner:
        if lim not in peers:
            peers[lim] = IpoptStepPlanner(ipopt.config, lim)
        return peers[lim]

    rec = {"ms": [], "ipopt_ms": [], "cpu": [], "ipopt_cpu": [], "gap": [], "status": {}}
    rec.update(viol=0, h_min=np.inf, h_plan=np.inf, infeasible=0, iters=[], replanned=0)
    rec.update(gap_first=[], first_viol=0, answered=[])
    bar = tqdm(total=scenes * steps, desc=desc, leave=False)
    for k in range(scenes):
        state, goal, peds = scene(seed + k)
        planner.reset()
        for _ in range(steps):
            path = straight_path(state, goal, cfg.horizon, speed, limits)
            # the planner's own problem: with the lateral velocities it has commanded
            commanded = {"lateral": planner.lateral, "turn": planner.turn,
                         "sagittal": planner.sagittal}  # fmt: skip
            prob = build_problem(state, path, goal, peds, cfg, replan.first_limits, **commanded)
            init = planner.peek_initial_inputs(prob)
            c0 = time.thread_time()
            res = planner.solve(state, path, goal, peds)
            c1 = time.thread_time()
            ref = peer(replan.first_limits).solve(prob, init)
            c2 = time.thread_time()
            ipopt_cpu, ipopt_ms, first = c2 - c1, ref.solve_time, res
            answered, answered_prob, answered_lim = ref, prob, replan.first_limits
            if replan.replanned_with is not None:
                # the plan answers the re-plan's program, solved from the plan it replaced
                # (as the planner's re-plan starts): IPOPT solves that program too, and the
                # planner's two solves are compared with IPOPT's two
                rec["replanned"] += 1
                first = replan.replaced
                slow = build_problem(state, path, goal, peds, cfg, replan.replanned_with,
                                     **commanded)  # fmt: skip
                c2 = time.thread_time()
                answered = peer(replan.replanned_with).solve(slow, first.inputs)
                answered_prob, answered_lim = slow, replan.replanned_with
                ipopt_cpu += time.thread_time() - c2
                ipopt_ms += answered.solve_time
            rec["cpu"].append(1e3 * (c1 - c0))
            rec["ipopt_cpu"].append(1e3 * ipopt_cpu)
            rec["ms"].append(1e3 * res.solve_time)
            rec["ipopt_ms"].append(1e3 * ipopt_ms)
            rec["iters"].append(res.iterations)
            rec["gap"].append((res.cost - answered.cost) / max(abs(answered.cost), 1.0))
            # (for --basins: the program, the plan and IPOPT's answer)
            rec["answered"].append((answered_prob, answered_lim, res, answered))
            # the plan against IPOPT on the first program (until the re-plan was compared with
            # its own program, the only comparison): a re-planned plan, on the first program's
            # objective, then carries what the cap costs
            cost = res.cost
            if answered is not ref:
                u = res.inputs
                cost = planner.sqp.evaluate(prob, planner.sqp.rollout(prob, u), u)[0]
            rec["gap_first"].append((cost - ref.cost) / max(abs(ref.cost), 1.0))
            rec["status"][res.status] = rec["status"].get(res.status, 0) + 1
            ref_feasible = float(np.max(ref.slack, initial=0.0)) <= 1e-6
            h0 = float(np.min(prob.h_values(prob.s0[None])[0], initial=np.inf))
            if ref_feasible and h0 >= 0.0:  # the paper's setting: h(S_0) >= 0, feasible
                rec["h_plan"] = min(rec["h_plan"], res.min_h)
                if res.max_slack > cfg.slack_tol:
                    rec["viol"] += 1
                if first.max_slack > cfg.slack_tol:
                    rec["first_viol"] += 1  # (re-planned without slack or not)
            else:
                rec["infeasible"] += 1
            state = apply_first_step(state, res, limits)
            peds = peds.copy()
            peds[:, :2] += limits.step_time * peds[:, 2:4]
            d = np.hypot(peds[:, 0] - state.x, peds[:, 1] - state.y)
            rec["h_min"] = min(rec["h_min"], float(np.min(d)) / cfg.radius - 1.0)
            bar.update()
    bar.close()
    return rec


def basins(rec: dict, count: int, settings: dict) -> list[dict]:
    """The ``count`` problems with the largest cost gaps: whether the SQP stopped early or
    at a stationary point of its own (a separate local minimum).  Each is solved again by a
    fresh SQP (``settings``, no RTI, no restarts) from its plan with 3x the iterations and from
    IPOPT's answer, and by IPOPT from the SQP's plan (costs on the program the plan answers)."""
    out, peers = [], {}
    cfg = MpcConfig.from_settings({**settings, "rti": False, "restarts": "never"})
    for i in np.argsort(rec["gap"])[::-1][:count]:
        prob, lim, res, ref = rec["answered"][i]
        if lim not in peers:
            peers[lim] = (StepPlanner(cfg, lim).sqp, IpoptStepPlanner(cfg, lim))
        sqp, peer = peers[lim]
        sqp.reset()
        own = sqp.solve(prob, (res.inputs, None), max_iter=3 * cfg.max_iter)
        sqp.reset()
        theirs = sqp.solve(prob, (ref.inputs, None))
        ipopt = peer.solve(prob, res.inputs)
        out.append({
            "problem": int(i), "gap": float(rec["gap"][i]), "sqp_cost": res.cost,
            "ipopt_cost": ref.cost, "sqp_from_its_plan": own.cost,
            "sqp_from_its_plan_qps": own.iterations, "sqp_from_ipopt": theirs.cost,
            "ipopt_from_sqp_plan": ipopt.cost,
        })  # fmt: skip
    return out


def summarise(rec: dict, prefix: str = "") -> dict:
    ms, ip = np.array(rec["ms"]), np.array(rec["ipopt_ms"])
    cpu, ipc = np.array(rec["cpu"]), np.array(rec["ipopt_cpu"])
    gap = np.array(rec["gap"])
    return {
        f"{prefix}median_ms": float(np.median(ms)),
        f"{prefix}p95_ms": float(np.percentile(ms, 95)),
        f"{prefix}ipopt_median_ms": float(np.median(ip)),
        f"{prefix}speedup": float(np.median(ip) / np.median(ms)),
        f"{prefix}cost_gap": float(np.percentile(gap, 95)),
        f"{prefix}cost_gap_median": float(np.median(gap)),
        f"{prefix}cost_gap_first_program": float(np.percentile(rec["gap_first"], 95)),
        f"{prefix}cpu_median_ms": float(np.median(cpu)),
        f"{prefix}cpu_p95_ms": float(np.percentile(cpu, 95)),
        f"{prefix}ipopt_cpu_median_ms": float(np.median(ipc)),
        f"{prefix}cpu_speedup": float(np.median(ipc) / np.median(cpu)),
        f"{prefix}h_min": float(rec["h_min"]),
        f"{prefix}h_min_plan_feasible": float(rec["h_plan"]),
        f"{prefix}feasible_violations": int(rec["viol"]),
        f"{prefix}feasible_first_plan_violations": int(rec["first_viol"]),
        f"{prefix}replanned": int(rec["replanned"]),
        f"{prefix}infeasible_problems": int(rec["infeasible"]),
        f"{prefix}mean_sqp_iterations": float(np.mean(rec["iters"])),
        f"{prefix}statuses": rec["status"],
    }


def _mpc_settings(pairs: list[str]) -> dict:
    """``KEY=VALUE`` strings as MpcConfig settings (values parsed as YAML), checked."""
    out = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep:
            raise ValueError(f"{pair!r}: want KEY=VALUE")
        out[key] = yaml.safe_load(value)
    MpcConfig.from_settings(out)  # unknown keys and bad values: ValueError with the key
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", type=Path, default=None, help="write the figures here")
    ap.add_argument("--scenes", type=int, default=12)
    ap.add_argument("--steps", type=int, default=25)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--envelope", choices=("default", *ENVELOPE_NAMES), default="default")
    ap.add_argument("--cbf", choices=("default", "stack"), default="default",
                    help="stack: the robot stack's CBF (everyone within 3 m, <= 12)")  # fmt: skip
    ap.add_argument("--speed", type=float, default=MEAN_SPEED,
                    help="mean speed of the straight-to-goal path, m/s")  # fmt: skip
    ap.add_argument("--loops", default=",".join(LOOPS), help="comma-separated: " + ",".join(LOOPS))
    ap.add_argument("--qp-solvers", default=",".join(QP_BACKENDS),
                    help="comma-separated QP back ends: " + ",".join(QP_BACKENDS))  # fmt: skip
    ap.add_argument("--basins", type=int, default=0, metavar="N",
                    help="re-solve the N largest cost gaps (stopped early?)")  # fmt: skip
    ap.add_argument("--mpc", action="append", default=[], metavar="KEY=VALUE",
                    help="an MpcConfig setting for every loop (repeat)")  # fmt: skip
    args = ap.parse_args(argv)
    try:
        settings = _mpc_settings(args.mpc)
    except ValueError as exc:
        print(f"error: --mpc: {exc}", file=sys.stderr)
        return 2
    loops = [x for x in args.loops.split(",") if x]
    if not loops or any(x not in LOOPS for x in loops):
        print(f"error: --loops {args.loops!r}; allowed: {', '.join(LOOPS)}", file=sys.stderr)
        return 2
    solvers = [x for x in args.qp_solvers.split(",") if x]
    if not solvers or any(x not in QP_BACKENDS for x in solvers) or "qp_solver" in settings:
        print(f"error: --qp-solvers {args.qp_solvers!r}; allowed: {', '.join(QP_BACKENDS)} "
              "(not --mpc qp_solver=...)", file=sys.stderr)  # fmt: skip
        return 2
    if args.json is not None and args.json.exists():
        print(f"error: {args.json} exists; not overwriting", file=sys.stderr)
        return 2
    if not 0.0 < args.speed <= 2.0:
        print(f"error: --speed {args.speed}: must be in (0, 2] m/s", file=sys.stderr)
        return 2
    if args.cbf == "stack":
        from crowdsim.robot_backends import CBF_RANGE, CBF_ROWS

        settings = {"n_pedestrians": CBF_ROWS, "cbf_range": CBF_RANGE, **settings}
    lim = envelope(None if args.envelope == "default" else args.envelope)
    ipopt = IpoptStepPlanner(MpcConfig.from_settings(settings), lim)
    common = (args.scenes, args.steps, args.seed)
    default = MpcConfig().qp_solver
    out: dict = {"default_qp_solver": default, "rows": []}
    load = [os.getloadavg()[0]]
    for name in loops:
        rti, kw, prefix = LOOPS[name]
        for solver in solvers:
            rec = run(*common, rti, ipopt, f"{name} {solver}", lim, args.speed,
                      **{**settings, **kw, "qp_solver": solver})  # fmt: skip
            row = summarise(rec)
            if args.basins > 0:
                row["basins"] = basins(rec, args.basins, {**settings, **kw, "qp_solver": solver})
                for b in row["basins"]:
                    print(f"{name}/{solver} problem {b['problem']}: gap {b['gap']:.2%}, SQP "
                          f"{b['sqp_cost']:.4g} -> {b['sqp_from_its_plan']:.4g} from its plan "
                          f"({b['sqp_from_its_plan_qps']} QPs), {b['sqp_from_ipopt']:.4g} from "
                          f"IPOPT's {b['ipopt_cost']:.4g}; IPOPT from the SQP's plan "
                          f"{b['ipopt_from_sqp_plan']:.4g}")  # fmt: skip
            out["rows"].append({"loop": name, "qp_solver": solver, **row})
            if solver == default or (default not in solvers and solver == solvers[0]):
                out.update(summarise(rec, prefix))
            out["n_problems"] = len(rec["ms"])
    load.append(os.getloadavg()[0])
    for key in ("median_ms", "cpu_median_ms", "speedup", "cpu_speedup"):
        out[f"{key}_by_qp_solver"] = {
            solver: {r["loop"]: r[key] for r in out["rows"] if r["qp_solver"] == solver}
            for solver in solvers
        }
    out["load_average"] = load
    out["envelope"] = lim.as_dict()
    out["envelope_name"], out["cbf"], out["path_speed"] = args.envelope, args.cbf, args.speed
    out["command"] = "python -m benchmarks.mpc_solve " + " ".join(argv or sys.argv[1:])
    keys = ("median_ms", "p95_ms", "ipopt_median_ms", "speedup", "cpu_speedup", "cost_gap")
    keys += ("cpu_median_ms", "cpu_p95_ms", "ipopt_cpu_median_ms", "mean_sqp_iterations")
    print(f"load average (1 min) at start / end: {load[0]:.2f} / {load[1]:.2f}")
    keys += ("cost_gap_first_program", "replanned")
    for key in keys + ("h_min_plan_feasible", "feasible_violations"):
        cells = [f"{r['loop']}/{r['qp_solver']} {r[key]:.4g}" for r in out["rows"]]
        print(f"{key:>20}: " + "   ".join(cells))
    if args.json is not None:
        args.json.write_text(json.dumps(out, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
