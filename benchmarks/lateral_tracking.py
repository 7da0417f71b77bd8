"""How true the step planner's model of a step is to what the low level walks, lateral drift
included: per walking step, the MPC's predicted S_1 against the state the low level reports at
the next step boundary (``low.lip_state()``, the state the next plan starts from).

Scenes (each 25 walking steps, DEFAULT_LIMITS, MpcConfig()):
  corridor  the head-on pedestrian of tests/crowdsim/test_robot_backends.py (2 m walled
            corridor, pedestrian at 1 m/s 0.4 m off the centre line): Digit side-steps
  shift     open floor, the planner's path on a line 0.5 m to the left of Digit from the
            start: the MPC moves over with lateral steps and turns
  speeds    open floor, straight path whose speed changes every 5 steps (0.6, 0.2, 0.675,
            0.3, 0.0 m/s): the sagittal commands change, as when people cross in front

    python -m benchmarks.lateral_tracking [--backends lip,mujoco] [--steps 25] [--json OUT]
        [--scenes corridor,shift,speeds] [--lag off,on]

``--lag``: the MPC's model of the low level's one-step sagittal lag (MpcConfig.sagittal_lag,
robot/mpc/sagittal_lag.py; off by default): off, on, or both (comma-separated) one after the
other in the same run.

Prints, per backend and scene, medians and 95th percentiles over the steps of: the position
error |p_walked - p_planned| (m), its lateral part (across the heading at the step's start),
the lateral drift walked vs planned (m per step), its sagittal part (along the heading), the
end-of-step velocity error (m/s), the largest |v_lat| commanded and the largest sideways drift
planned for a step.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
from pathlib import Path

import numpy as np

WALLS = np.array([[[-2.0, -1.0], [14.0, -1.0]], [[-2.0, 1.0], [14.0, 1.0]]])


SPEEDS = (0.6, 0.2, 0.675, 0.3, 0.0)  # the speeds scene's path speed, 5 steps each
LAG = {"off": False, "on": True}


def run_scene(backend: str, scene: str, steps: int, lag: str = "off") -> dict[str, float]:
    import crowdsim.robot_backends as rb
    from crowdsim.world import Obstacles
    from robot.mpc import MpcConfig

    low = rb.LipLowLevel() if backend == "lip" else rb.MujocoLowLevel()
    robot = rb.RobotStack(low, MpcConfig(sagittal_lag=LAG[lag]))
    if scene == "corridor":
        robot.set_obstacles(Obstacles(segments=WALLS))
        ped = np.array([[7.0, 0.4, -1.0, 0.0]])
        line = 0.0
    else:
        ped = np.zeros((0, 4))
        line = 0.5
    robot.reset(np.zeros(2), 0.0)
    pos_err, lat_err, drift_err, vel_err, lat_cmd, drifts = [], [], [], [], [], []
    sag_err = []
    plan = None
    x_path = 0.0
    for i in range(steps):
        s = robot.low.lip_state()
        if plan is not None:
            p1, th0, start, drift = plan
            d = np.array([s.x, s.y]) - p1[:2]
            side = np.array([-math.sin(th0), math.cos(th0)])
            pos_err.append(float(np.hypot(*d)))
            lat_err.append(float(d @ side))
            sag_err.append(float(d @ np.array([math.cos(th0), math.sin(th0)])))
            drift_err.append(float((np.array([s.x, s.y]) - start) @ side - drift))
            vel_err.append(float(s.xdot - p1[3]))
        st = robot.state()
        if scene == "speeds":  # the path's speed changes every 5 steps
            v = np.array([SPEEDS[(i + q) // 5 % len(SPEEDS)] for q in range(1, 9)])
            path = np.column_stack([x_path + 0.4 * np.cumsum(v), np.zeros(8)])
            x_path += 0.4 * v[0]
            goal = np.array([x_path + 30.0, 0.0])
        else:
            path = np.column_stack([st.x + 0.24 * np.arange(1, 9), np.full(8, line)])
            goal = np.array([12.0, line])
        robot.begin_step(path, goal, ped)
        r = robot.last
        lat_cmd.append(abs(r.v_lat_cmd))
        res_states = r.mpc_states
        th0 = float(res_states[0, 2])
        side = np.array([-math.sin(th0), math.cos(th0)])
        drift = float((res_states[1, :2] - res_states[0, :2]) @ side)
        plan = (res_states[1].copy(), th0, np.array([s.x, s.y]), drift)
        drifts.append(abs(drift))
        for _ in range(8):
            if ped.shape[0]:
                ped[:, :2] += 0.05 * ped[:, 2:]
            robot.advance(0.05, ped)
        robot.end_step()
        if robot.fell:
            break

    def stats(xs: list[float]) -> tuple[float, float]:
        a = np.abs(np.asarray(xs))
        return float(np.median(a)), float(np.percentile(a, 95))

    out = {"backend": backend, "scene": scene, "lag": robot.mpc.config.sagittal_lag,
           "steps": len(lat_cmd), "fell": robot.fell,
           "contacts": len(robot.contacts), "max_v_lat_cmd": float(max(lat_cmd)),
           "max_planned_drift": float(max(drifts))}  # fmt: skip
    for key, xs in (("position_error", pos_err), ("lateral_error", lat_err),
                    ("drift_error", drift_err), ("sagittal_error", sag_err),
                    ("velocity_error", vel_err)):  # fmt: skip
        out[key + "_median"], out[key + "_p95"] = stats(xs)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--backends", default="lip,mujoco")
    ap.add_argument("--steps", type=int, default=25)
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--scenes", default="corridor,shift,speeds")
    ap.add_argument("--lag", default="off")
    args = ap.parse_args(argv)
    rows = []
    cases = itertools.product(
        args.backends.split(","), args.scenes.split(","), args.lag.split(",")
    )
    for backend, scene, lag in cases:
        row = run_scene(backend, scene, args.steps, lag)
        rows.append(row)
        print(
            f"{backend:7s} {scene:9s} lag {row['lag']!s:5s} steps {row['steps']:2d} "
            f"fell {row['fell']!s:5s} "
            f"contacts {row['contacts']}  |v_lat| cmd <= {row['max_v_lat_cmd']:.3f}  "
            f"drift planned <= {row['max_planned_drift']:.3f} m  "
            f"pos err {row['position_error_median']:.3f}/{row['position_error_p95']:.3f} m  "
            f"lateral {row['lateral_error_median']:.3f}/{row['lateral_error_p95']:.3f} m  "
            f"sagittal {row['sagittal_error_median']:.3f}/{row['sagittal_error_p95']:.3f} m  "
            f"drift {row['drift_error_median']:.3f}/{row['drift_error_p95']:.3f} m  "
            f"xdot {row['velocity_error_median']:.3f}/{row['velocity_error_p95']:.3f} m/s"
            "  (median/p95)"
        )
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
