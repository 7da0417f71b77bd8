"""Where the ADE of a substituting robot comes from: planner, robot, or envelope.

Runs the LIP substitution episodes of docs/reproduction.md (Fig. 5b: ``crowd.dataset.substitute:
random``) for each planner and, on the same seeds, two references that need no planner:

- ``oracle``: the same robot stack (MPC, LIP, the crowd, the same start from rest) handed the
  pedestrian's own next 8 recorded positions as its path at every step: what the robot can
  do with a perfect plan (the start from rest, the MPC's turning and avoidance, the region);
- ``oracle_blind``: the oracle with nobody in the MPC (its barrier sees no pedestrian; the
  crowd is still there and contacts still count): what avoiding people costs the oracle;
- ``oracle_speed`` (``--oracles``): the blind oracle whose MPC keeps only the envelope's
  speed bounds (the region's turn and lateral bounds by speed and its change bounds dropped;
  |dth| and |v_lat| at the envelope's caps): what the region's other rows cost. Like the
  blind one, a diagnosis, not a robot;
- ``speed_cap``: no dynamics either: a point moving along the recorded track, never ahead of
  the pedestrian, at most at the MPC's top mean speed (``v_sag_max`` is the end-of-step
  velocity the MPC bounds, a steady step's mean is v_sag_max / 1.125); also ``speed_cap_mean``
  at ``v_sag_max`` itself as a mean: what the top speed alone costs against people's speeds;
- ``envelope``: the pedestrian's recorded track projected onto the envelope
  (planners/projection.py, from its start heading, the whole track as one path): what the
  region's speed and turn bounds alone cost, with no dynamics and no start from rest.

Per episode: ADE (the env's, mean |robot - recorded| over the recorded frames), the
pedestrian's and the robot's mean speed over the recorded frames, the error split into lag
along the recorded track (mean of s_ped(t) - s(robot's nearest point on the track)) and
offset across it (mean distance to the track), the error at 3.2 s (8 steps: the start), and
the plan's mean pace (|p_8| / 3.2 s, median over the steps). Medians over the episodes.

Without ``--planner`` only the references run (the tracks come from the scene).
``--start walking`` starts the LIP robot of every episode (planner and oracle) in the
replaced pedestrian's step instead of at rest (:class:`WalkingStart`): what the start from
rest costs.

    python -m benchmarks.substitution_ade scenarios/zara1_substitution.yaml \\
        --planner zara1_stl --planner straight \\
        --set robots.0.mpc.limits.envelope=region --seeds 0:20 --json out.json
    python -m benchmarks.substitution_ade scenarios/zara1_substitution.yaml \\
        --oracles oracle,oracle_blind,oracle_speed --seeds 0:20 --json ladder.json
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path
from typing import Any

import numpy as np

import crowdsim.robot_backends as rb
import crowdsim.runner as runner
from crowdsim.low_levels import LipLowLevel
from crowdsim.runner import STEP_TIME, run_episode
from crowdsim.scenario import load_scenario
from crowdsim.scenario_scene import scenario_scene
from planners.projection import project_paths
from robot.limits import ROBOT_RADIUS, envelope
from robot.lip import LipState, mean_to_end_velocity

START_STEPS = 8  # the error at 3.2 s: what the start from rest has cost by then
ORACLES = ("oracle", "oracle_blind", "oracle_speed")


def slack_kind(state: LipState, plan: np.ndarray, peds: np.ndarray, step_time: float) -> str:
    """Who a plan in CBF slack could not keep out of the barrier's disc, roughly: the
    pedestrian (rows x, y, vx, vy) whose constant-velocity line comes closest to the plan's
    states ``plan`` (N+1, 4), named by where it is (ahead of or behind the robot's heading),
    which way it walks (the robot's way or not) and whether the two are closing or opening."""
    k = np.arange(plan.shape[0])[:, None, None]
    pred = peds[None, :, :2] + k * step_time * peds[None, :, 2:]
    j = int(np.argmin(np.linalg.norm(plan[:, None, :2] - pred, axis=-1).min(0)))
    fwd = np.array([np.cos(state.theta), np.sin(state.theta)])
    rel = peds[j, :2] - np.array([state.x, state.y])
    v_rel = peds[j, 2:] - state.xdot * fwd
    ahead = "ahead" if rel @ fwd > 0 else "behind"
    way = "same_way" if peds[j, 2:] @ fwd > 0.5 * np.linalg.norm(peds[j, 2:]) else "other_way"
    closing = "closing" if rel @ v_rel < 0 else "opening"
    return f"{ahead}_{way}_{closing}"


class OraclePaths:
    """Replaces every path the robot stack gets by the pedestrian's next 8 recorded positions
    (the last one held past the end of the track); restored by :meth:`close`. Counts the
    steps whose plan needed CBF slack, by :func:`slack_kind` (``slack``)."""

    def __init__(self, track: np.ndarray, blind: bool = False) -> None:
        self.track = track  # (T, 2) recorded positions at the env's frames
        self.blind = blind  # the MPC sees nobody
        self.calls = 0
        self.slack: dict[str, int] = {}
        self.trace: list[str] = []  # per step: command, status, nearest person (--trace)
        self._orig = rb.RobotStack.begin_step
        oracle = self

        def begin_step(stack: rb.RobotStack, path_world: Any, goal_world: Any, peds: Any) -> None:
            k = oracle.calls
            rows = np.minimum(np.arange(k + 1, k + 9), len(oracle.track) - 1)
            oracle.calls += 1
            seen = np.zeros((0, 4)) if oracle.blind else peds
            state = stack.low.lip_state()
            oracle._orig(stack, oracle.track[rows], goal_world, seen)
            people = np.asarray(seen, float).reshape(-1, 4)
            last = stack.last
            if last is not None and last.status == "slack" and people.shape[0]:
                kind = slack_kind(state, last.mpc_states, people, STEP_TIME)
                oracle.slack[kind] = oracle.slack.get(kind, 0) + 1
            if last is not None:
                crowd = np.asarray(peds, float).reshape(-1, 4)
                gap = np.linalg.norm(crowd[:, :2] - [state.x, state.y], axis=1)
                j = int(np.argmin(gap)) if gap.size else -1
                near = f"{gap[j]:.2f} m at {np.hypot(*crowd[j, 2:]):.2f} m/s" if gap.size else "-"
                oracle.trace.append(
                    f"t {k * STEP_TIME:4.1f} s: speed {state.xdot:5.2f}, command "
                    f"{last.v_sag_cmd:5.2f} m/s, dth {last.dth_cmd:+.2f} rad, {last.status}, "
                    f"nearest {near}"
                )

        rb.RobotStack.begin_step = begin_step

    def close(self) -> None:
        rb.RobotStack.begin_step = self._orig


class WalkingStart:
    """The LIP robot starts in the replaced pedestrian's step instead of at rest: facing the
    way it walked in the recorded step that ends at the substitution (the first recorded step
    where it has no past), with the end-of-step velocity of steady walking at that step's mean
    speed, capped at the envelope's v_sag_max (the MPC's bound on it); restored by
    :meth:`close`. The MuJoCo backend starts standing, so this exists for the LIP only."""

    def __init__(self, sc: Any, seed: int, limits: Any) -> None:
        sub = scenario_scene(sc, seed, round(sc.duration / STEP_TIME)).robots[0].substitution
        past = np.asarray(sub.past, float).reshape(-1, 2)
        if past.shape[0] and not np.isnan(past[-1, 0]):
            step = sub.start - past[-1]
        else:
            step = sub.ground_truth_at(1) - sub.start
        self.mean_speed = float(np.linalg.norm(step) / limits.step_time)
        self.heading = float(np.arctan2(step[1], step[0]))
        self.xdot = float(min(mean_to_end_velocity(self.mean_speed, limits), limits.v_sag_max))
        self._orig = LipLowLevel.reset
        start = self

        def reset(low: LipLowLevel, position: np.ndarray, heading: float) -> None:
            start._orig(low, position, heading)
            low.state = LipState(low.state.x, low.state.y, start.heading, start.xdot)
            low._next = low.state

        LipLowLevel.reset = reset

    def close(self) -> None:
        LipLowLevel.reset = self._orig


class SpeedRowsOnly:
    """Every robot stack the runner builds gets its envelope without the speed-dependent turn
    and lateral bounds and without the change bounds (|dth| <= dth_max, |v_lat| <=
    v_lat_max, the speed bounds kept); restored by :meth:`close`. A diagnosis only."""

    def __init__(self) -> None:
        self._orig = runner._limits_for
        orig = self._orig

        def limits_for(robot: Any) -> Any:
            return orig(robot).with_updates(
                dth_bound=None, v_lat_bound=None, dth_change_bound=None, v_lat_change_bound=None
            )

        runner._limits_for = limits_for

    def close(self) -> None:
        runner._limits_for = self._orig


def _episode(sc: Any, seed: int, walking: bool, limits: Any) -> Any:
    start = WalkingStart(sc, seed, limits) if walking else None
    try:
        return run_episode(sc, seed=seed, backend="lip")
    finally:
        if start is not None:
            start.close()


def recorded_track(gt: np.ndarray) -> np.ndarray:
    """The recorded frames (rows with a position) as a (T, 2) track, held at its last one."""
    valid = ~np.isnan(gt[:, 0])
    last = int(np.flatnonzero(valid)[-1])
    track = gt[: last + 1].copy()
    for k in range(1, len(track)):  # a frame missing inside the track: the one before
        if np.isnan(track[k, 0]):
            track[k] = track[k - 1]
    return track


def scene_track(sc: Any, seed: int) -> np.ndarray:
    """The substituted pedestrian's recorded track at the env's frames (the runner's)."""
    n = round(sc.duration / STEP_TIME)
    sub = scenario_scene(sc, seed, n).robots[0].substitution
    gt = np.full((n + 1, 2), np.nan)
    for k in range(n + 1):
        p = sub.ground_truth_at(k)
        if p is not None:
            gt[k] = p
    return recorded_track(gt)


def recorded_clearance(sc: Any, seed: int, disc: float) -> dict[str, float]:
    """How close the replaced pedestrian came to anyone else in the recording: the smallest
    distance, and the share of its frames with someone within ``disc`` (the barrier's)."""
    n = round(sc.duration / STEP_TIME)
    sub = scenario_scene(sc, seed, n).robots[0].substitution
    rec = sub.remaining
    rows = np.searchsorted(rec.frames, sub.ground_truth_frames)
    ok = rows < len(rec.frames)
    ok[ok] = rec.frames[rows[ok]] == sub.ground_truth_frames[ok]
    d = np.linalg.norm(rec.positions[rows[ok]] - sub.ground_truth[ok][:, None], axis=-1)
    nearest = np.where(np.isnan(d), np.inf, d).min(axis=1)[: n + 1]
    return {"closest": float(nearest.min()), "share_within_disc": float((nearest < disc).mean())}


def along_and_across(track: np.ndarray, pos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per frame: the lag along ``track`` (arc length of the track at that frame minus that
    of the point of the track nearest to ``pos``) and the distance across to it."""
    seg = np.diff(track, axis=0)
    length = np.linalg.norm(seg, axis=1)
    s_at = np.concatenate([[0.0], np.cumsum(length)])
    rel = pos[:, None, :] - track[None, :-1, :]  # (F, S, 2)
    t = np.clip(np.sum(rel * seg[None], -1) / np.maximum(length**2, 1e-12)[None], 0.0, 1.0)
    near = track[None, :-1, :] + t[..., None] * seg[None]
    dist = np.linalg.norm(pos[:, None, :] - near, axis=-1)
    best = np.argmin(dist, axis=1)
    rows = np.arange(len(pos))
    s_near = s_at[best] + t[rows, best] * length[best]
    return s_at[: len(pos)] - s_near, dist[rows, best]


def decompose(pos: np.ndarray, track: np.ndarray, step_time: float) -> dict[str, float]:
    """The figures of one robot path ``pos`` (F, 2, frames 0..) against ``track`` (T, 2)."""
    n = min(len(pos), len(track))
    pos, ref = pos[:n], track[:n]
    err = np.linalg.norm(pos - ref, axis=1)  # the env's ADE: every frame, the start too
    lag, across = along_and_across(track, pos)
    duration = step_time * (n - 1)
    return {
        "ade": float(err.mean()),
        "lag": float(lag.mean()),
        "across": float(across.mean()),
        "error_at_start": float(err[min(START_STEPS, len(err) - 1)]),
        "pedestrian_speed": float(np.linalg.norm(np.diff(ref, axis=0), axis=1).sum() / duration),
        "robot_speed": float(np.linalg.norm(pos[-1] - pos[0]) / duration),
        "robot_path_speed": float(np.linalg.norm(np.diff(pos, axis=0), axis=1).sum() / duration),
    }


def planner_episode(
    sc: Any, seed: int, walking: bool = False, limits: Any = None
) -> tuple[dict[str, Any], np.ndarray]:
    res = _episode(sc, seed, walking, limits)
    rid = sc.robot_ids[0]
    rt = res.record.robots[rid]
    track = recorded_track(np.asarray(rt.ground_truth, float))
    com = np.asarray(rt.com, float)
    out = decompose(com, track, STEP_TIME)
    m = res.metrics["robots"][rid]
    out["env_ade"] = m["ade"]
    out["reached_goal"] = bool(m["reached_goal"])
    plans = np.asarray(rt.planner_path, float)
    ok = ~np.isnan(plans[:, -1, 0])
    pace = np.linalg.norm(plans[ok, -1] - com[ok], axis=1) / (8 * STEP_TIME)
    out["plan_pace"] = float(np.median(pace)) if pace.size else float("nan")
    out["pedestrian"] = res.metrics.get("substituted_id")
    return out, track


def oracle_episode(
    sc: Any,
    seed: int,
    track: np.ndarray,
    blind: bool = False,
    walking: bool = False,
    limits: Any = None,
    speed_rows_only: bool = False,
    trace: bool = False,
) -> dict[str, Any]:
    oracle = OraclePaths(track, blind)
    rows = SpeedRowsOnly() if speed_rows_only else None
    try:
        res = _episode(sc, seed, walking, limits)
    finally:
        oracle.close()
        if rows is not None:
            rows.close()
    rt = res.record.robots[sc.robot_ids[0]]
    out = decompose(np.asarray(rt.com, float), track, STEP_TIME)
    out["reached_goal"] = bool(res.metrics["robots"][sc.robot_ids[0]]["reached_goal"])
    out["steps"] = oracle.calls
    out["slack_steps"] = oracle.slack
    if trace:
        print("\n".join(oracle.trace))
    return out


def envelope_reference(track: np.ndarray, limits: Any) -> dict[str, float]:
    """The recorded track projected onto ``limits`` from its start heading."""
    d = track[1:] - track[0]
    first = np.flatnonzero(np.linalg.norm(np.diff(track, axis=0), axis=1) > 1e-3)
    step = track[first[0] + 1] - track[first[0]] if first.size else np.array([1.0, 0.0])
    heading = np.arctan2(step[1], step[0])
    projected = project_paths(d[None], np.array([heading]), limits)[0] + track[0]
    pos = np.concatenate([track[:1], projected])
    return decompose(pos, track, limits.step_time)


def speed_cap_reference(track: np.ndarray, cap: float, step_time: float) -> dict[str, float]:
    """A point on the recorded track from its start, each step as far as the pedestrian got
    but at most ``cap`` x T along the track further: the lag that the top speed alone makes."""
    seg = np.linalg.norm(np.diff(track, axis=0), axis=1)
    s_ped = np.concatenate([[0.0], np.cumsum(seg)])
    s = np.zeros_like(s_ped)
    for k in range(1, len(s)):
        s[k] = min(s_ped[k], s[k - 1] + cap * step_time)
    pos = np.stack([np.interp(s, s_ped, track[:, i]) for i in (0, 1)], axis=1)
    return decompose(pos, track, step_time)


def median_row(rows: list[dict[str, Any]]) -> dict[str, float]:
    keys = [k for k, v in rows[0].items() if isinstance(v, float)]
    out = {k: statistics.median(r[k] for r in rows) for k in keys}
    out["goals"] = sum(bool(r.get("reached_goal")) for r in rows)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", help="a dataset substitution scenario (LIP is used)")
    parser.add_argument(
        "--planner", action="append", default=[], help="name (repeat; none: the references only)"
    )
    parser.add_argument("--seeds", default="0:20", help="A:B (default 0:20)")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="K=V")
    parser.add_argument("--no-oracle", action="store_true", help="skip the oracle episodes")
    parser.add_argument(
        "--oracles",
        default="oracle,oracle_blind",
        help=f"the oracle episodes to run, comma-separated of {', '.join(ORACLES)} "
        "(default oracle,oracle_blind)",
    )
    parser.add_argument("--json", default=None, help="write every episode's figures here")
    parser.add_argument(
        "--trace", action="store_true", help="print the oracles' steps (command, status, nearest)"
    )
    parser.add_argument(
        "--start",
        choices=("rest", "walking"),
        default="rest",
        help="the LIP robot's start: at rest (the env's, default) or in the replaced "
        "pedestrian's step (its speed, capped at v_sag_max, and direction)",
    )
    args = parser.parse_args(argv)
    oracles = [o for o in args.oracles.split(",") if o]
    unknown = sorted(set(oracles) - set(ORACLES))
    if unknown:
        parser.error(f"--oracles: {', '.join(unknown)}: allowed {', '.join(ORACLES)}")
    lo, hi = (int(v) for v in args.seeds.split(":"))
    base = ["crowd.dataset.substitute=random", *args.overrides]
    table: dict[str, list[dict[str, Any]]] = {}
    tracks: dict[int, np.ndarray] = {}
    walking = args.start == "walking"
    sc = load_scenario(args.scenario, base + ["robots.0.planner={name: straight}"])
    limits = envelope(sc.robots[0].mpc.limits.envelope)
    for name in args.planner:
        spec = (
            [f"robots.0.planner.checkpoint={name}"]
            if name not in ("straight", "social_force")
            else [f"robots.0.planner={{name: {name}}}"]
        )
        psc = load_scenario(args.scenario, base + spec)
        for seed in range(lo, hi):
            row, tracks[seed] = planner_episode(psc, seed, walking, limits)
            row["seed"] = seed
            table.setdefault(name, []).append(row)
            print(f"{name} seed {seed}: " + _fmt(row), flush=True)
    mpc_limits = runner._limits_for(sc.robots[0])
    top_mean = mpc_limits.v_sag_max / float(mean_to_end_velocity(1.0, mpc_limits))
    disc = ROBOT_RADIUS + sc.crowd.radius + rb.CBF_CLEARANCE  # the barrier's (the stack's)
    for seed in range(lo, hi):
        if seed not in tracks:
            tracks[seed] = scene_track(sc, seed)
        refs = {
            "envelope": envelope_reference(tracks[seed], limits),
            "speed_cap": speed_cap_reference(tracks[seed], top_mean, STEP_TIME),
            "speed_cap_mean": speed_cap_reference(tracks[seed], mpc_limits.v_sag_max, STEP_TIME),
        }
        refs["recorded"] = recorded_clearance(sc, seed, disc)
        for name, ref in refs.items():
            ref["seed"] = seed
            table.setdefault(name, []).append(ref)
        if args.no_oracle:
            continue
        for name in oracles:
            blind = name != "oracle"
            row = oracle_episode(sc, seed, tracks[seed], blind, walking, limits,
                                 speed_rows_only=name == "oracle_speed",
                                 trace=args.trace)  # fmt: skip
            row["seed"] = seed
            table.setdefault(name, []).append(row)
            print(f"{name} seed {seed}: " + _fmt(row), flush=True)
    summary = {name: median_row(rows) for name, rows in table.items()}
    for name, rows in table.items():  # the oracles' slack steps, summed over the episodes
        if "slack_steps" in rows[0]:
            kinds: dict[str, int] = {}
            for r in rows:
                for kind, n in r["slack_steps"].items():
                    kinds[kind] = kinds.get(kind, 0) + n
            summary[name]["steps"] = sum(r["steps"] for r in rows)
            summary[name]["slack_steps"] = dict(sorted(kinds.items()))
    for name, s in summary.items():
        print(f"median {name:18s} " + _fmt(s))
        if s.get("slack_steps"):
            n = sum(s["slack_steps"].values())
            print(f"       {name} in CBF slack: {n} of {s['steps']} steps, {s['slack_steps']}")
    if args.json:
        Path(args.json).write_text(json.dumps({"summary": summary, "episodes": table}, indent=1))
    return 0


def _fmt(r: dict[str, Any]) -> str:
    keys = ("ade", "lag", "across", "error_at_start", "pedestrian_speed", "robot_speed",
            "plan_pace", "closest", "share_within_disc")  # fmt: skip
    parts = [f"{k} {r[k]:.2f}" for k in keys if k in r]
    if "goals" in r:
        parts.append(f"goals {r['goals']}")
    return ", ".join(parts)


if __name__ == "__main__":
    raise SystemExit(main())
