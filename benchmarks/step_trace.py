"""Per-step trace of the robot stack's episodes: MPC status, commands, speed walked, the slack
re-plan and the nearest people, one JSON per episode (docs/scenarios.md, session 13: falls).

Runs a ``crowdsim bench`` or ``sweep`` command in this process (``--workers 1``) with
:meth:`crowdsim.robot_backends.RobotStack.begin_step` wrapped; each episode's steps go to
``OUT_trace/<scenario>_<seed>.json`` (``--out OUT`` as given to the command).
``--show FILE [T [WINDOW]]`` prints the steps of the WINDOW s (default 3) before T (default:
the fall, else the last step).  ``--plot OUT.png T0 T1 FILE TITLE [FILE TITLE]`` draws the
commands, the walker's accepted command (its per-step clip, robot/walker.py, reconstructed
from the commands) and the speed walked (docs/img/falls_s13_corridor_sf_seed0.png).

    python -m benchmarks.step_trace bench --backend mujoco --planner cvae_stl \\
        --case corridor_sf --seeds 0:20 --workers 1 --out OUT
    python -m benchmarks.step_trace --show OUT_trace/corridor_sf_0.json
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

ROWS: list[dict[str, Any]] = []


def _wrap() -> None:
    import crowdsim.robot_backends as rb

    begin = rb.RobotStack.begin_step

    def begin_step(self, path_world, goal_world, pedestrians) -> None:  # noqa: ANN001
        st = self.low.lip_state()
        begin(self, path_world, goal_world, pedestrians)
        r, rep = self.last, self.mpc.slack_replan.replaced
        peds = np.asarray(pedestrians, float)
        peds = peds.reshape(-1, peds.shape[-1]) if peds.size else np.zeros((0, 4))
        near = []
        if peds.shape[0]:
            d = np.linalg.norm(peds[:, :2] - np.array([st.x, st.y]), axis=1)
            near = [[round(float(d[j]), 3), *np.round(peds[j, :4], 3).tolist()]
                    for j in np.argsort(d)[:3]]  # fmt: skip
        ROWS.append({
            "t": round(float(self.low.time), 2), "x": st.x, "y": st.y, "th": st.theta,
            "xdot": st.xdot, "status": r.status, "v_cmd": r.v_sag_cmd, "dth": r.dth_cmd,
            "vlat": r.v_lat_cmd, "min_h": r.min_h,
            "plan_v": [float(v) for v in r.mpc_states[:4, 3]],
            "replaced": None if rep is None else
            [float(rep.v_sag_cmd), float(rep.dth_cmd), float(rep.min_h), float(rep.max_slack)],
            "near": near,
        })  # fmt: skip

    rb.RobotStack.begin_step = begin_step


def _traced_episodes(out: Path) -> None:
    import crowdsim.sweep.execute as ex

    real = ex.real_episode

    def episode(spec: Any, seed: int, backend: str | None) -> Any:  # noqa: ANN401
        ROWS.clear()
        metrics = real(spec, seed, backend)
        r = next(iter(metrics["robots"].values()))
        keys = ("success", "reached_goal", "time_to_goal", "falls", "fall_time")
        doc = {"summary": {k: r[k] for k in keys}, "events": r["collisions"]["events"],
               "rows": ROWS}  # fmt: skip
        (out / f"{spec.name}_{seed}.json").write_text(json.dumps(doc))
        return metrics

    ex.real_episode = episode


def show(path: str, t_end: float | None = None, window: float = 3.0) -> None:
    doc = json.loads(Path(path).read_text())
    print(doc["summary"])
    for e in doc["events"]:
        print("contact", e)
    rows = doc["rows"]
    t_end = t_end if t_end is not None else (doc["summary"]["fall_time"] or rows[-1]["t"])
    for r in rows:
        if t_end - window <= r["t"] <= t_end + 0.5:
            rep = r["replaced"]
            if rep is not None:
                rep = f" re-planned from v {rep[0]:+.2f} dth {rep[1]:+.3f} h {rep[2]:+.2f}"
            print(f"{r['t']:5.1f} walked {r['xdot']:+.2f} {r['status']:8s} v {r['v_cmd']:+.2f} "
                  f"dth {r['dth']:+.3f} v_lat {r['vlat']:+.2f} h {r['min_h']:+.2f}{rep or ''} "
                  f"nearest {r['near'][:1]}")  # fmt: skip


def plot(out: str, t0: float, t1: float, runs: list[tuple[str, str]]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from robot.gait import WalkerParams
    from robot.limits import DEFAULT_LIMITS
    from robot.mpc.lateral import KAPPA, lateral_array

    kappa, dv = float(lateral_array(DEFAULT_LIMITS)[KAPPA]), WalkerParams().max_speed_step
    fig, axes = plt.subplots(len(runs), 1, figsize=(8, 2.75 * len(runs)), squeeze=False)
    for ax, (path, title) in zip(axes[:, 0], runs, strict=True):
        doc = json.loads(Path(path).read_text())
        t, cmd, acc, walked, slack, a = [], [], [], [], [], None
        for r in doc["rows"]:
            m = kappa * r["v_cmd"]
            a = m if a is None else min(max(m, a - dv), a + dv)  # the walker's clip
            if t0 <= r["t"] <= t1:
                t.append(r["t"])
                cmd.append(r["v_cmd"])
                acc.append(a / kappa)
                walked.append(r["xdot"])
                slack.append(r["status"] == "slack")
        ax.step(t, cmd, where="post", label="MPC command (end-of-step)")
        ax.step(t, acc, where="post", ls="--", label="walker's accepted command")
        ax.plot(t, walked, "k.-", label="walked (LIP state at the step's start)")
        for ti, sl in zip(t, slack, strict=True):
            if sl:
                ax.axvspan(ti, ti + 0.4, color="r", alpha=0.12, lw=0)
        fall = doc["summary"]["fall_time"]
        if fall:
            ax.axvline(fall, color="r", lw=2)
            ax.text(fall, 1.05, " fall", color="r")
        ax.set_title(title, fontsize=9)
        ax.set_ylabel("m/s")
        ax.set_ylim(-0.4, 1.3)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7, loc="lower left")
    axes[-1, 0].set_xlabel("t (s); red bands: plans in CBF slack")
    fig.tight_layout()
    fig.savefig(out, dpi=90)


def main(argv: list[str]) -> int:
    if argv[:1] == ["--show"]:
        show(argv[1], *(float(a) for a in argv[2:4]))
        return 0
    if argv[:1] == ["--plot"]:
        rest = argv[4:]
        plot(argv[1], float(argv[2]), float(argv[3]), list(zip(rest[::2], rest[1::2], strict=True)))
        return 0
    from crowdsim.cli import main as cli

    _wrap()
    if "--out" in argv:
        out = Path(argv[argv.index("--out") + 1] + "_trace")
        out.mkdir(parents=True, exist_ok=True)
        _traced_episodes(out)
    return cli(argv)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
