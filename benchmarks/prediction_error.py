"""How far the MPC's pedestrian lines miss: constant velocity against social-force rollouts.

For every recorded frame of the given runs (``crowdsim run ... --out DIR``: DIR/episode.npz)
and every person within the MPC's sensing radius of Digit then, present over the next N frames:
the constant-velocity line (the velocity over the last frame, as the MPC would take it) and
the line fitted to a social-force rollout (crowdsim/prediction.py; Digit walking the
planner's path recorded at that frame, the scene's walls) are compared with where the person
then was at the N step boundaries. Prints the mean and median displacement error (ADE over
the N steps, FDE at the last) per method, and their ratio, per run and pooled.

    python -m benchmarks.prediction_error RUN_DIR [RUN_DIR ...] [--horizon 8] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from crowdsim.prediction import SocialForcePredictor
from crowdsim.robot_backends import SENSING_RADIUS


def episode_errors(run: Path, horizon: int, robot_repels: bool = True) -> dict[str, np.ndarray]:
    """Per (frame, person) sample: ADE and FDE of each method (m)."""
    z = np.load(run / "episode.npz")
    dt = float(z["dt"])
    pos = z["ped_positions"]  # (T, P, 2), NaN where absent
    rid = str(z["robot_ids"][0])
    com = z[f"robot/{rid}/com"]
    plan = z[f"robot/{rid}/planner_path"]  # (T, 8, 2) world
    walls = z["obstacles"].reshape(-1, 2, 2)
    end = len(com) if not bool(z[f"robot/{rid}/fell"]) else int(z[f"robot/{rid}/fall_time"] / dt)
    predictor = SocialForcePredictor(step_time=dt, horizon=horizon, robot_repels=robot_repels)
    rows: dict[str, list[float]] = {k: [] for k in ("cv_ade", "cv_fde", "sf_ade", "sf_fde")}
    for i in range(1, min(end, len(com)) - horizon):
        if np.isnan(com[i, 0]):
            continue
        future = pos[i + 1 : i + 1 + horizon]  # (N, P, 2)
        ok = ~np.isnan(pos[i - 1, :, 0]) & ~np.isnan(pos[i, :, 0])
        ok &= ~np.isnan(future[..., 0]).any(axis=0)
        ok &= np.linalg.norm(pos[i] - com[i], axis=1) < SENSING_RADIUS
        if not ok.any():
            continue
        # everyone present now is in the rollout (they push each other), scored where ok
        present = ~np.isnan(pos[i - 1, :, 0]) & ~np.isnan(pos[i, :, 0])
        peds = np.concatenate([pos[i, present], (pos[i, present] - pos[i - 1, present]) / dt],
                              axis=1)  # fmt: skip
        fitted = predictor.fitted(peds, com[i], plan[i, :horizon], walls)
        scored = ok[present]
        t = dt * np.arange(1, horizon + 1)
        truth = future[:, ok].transpose(1, 0, 2)  # (n, N, 2)
        for name, rows_v in (("cv", peds[scored, 2:4]), ("sf", fitted[scored, 2:4])):
            line = peds[scored, None, :2] + t[None, :, None] * rows_v[:, None]
            err = np.linalg.norm(line - truth, axis=2)
            rows[f"{name}_ade"].extend(err.mean(axis=1))
            rows[f"{name}_fde"].extend(err[:, -1])
    return {k: np.asarray(v) for k, v in rows.items()}


def summary(errors: dict[str, np.ndarray]) -> dict[str, float]:
    out: dict[str, float] = {"samples": int(errors["cv_ade"].size)}
    for k, v in errors.items():
        out[f"{k}_mean"] = float(v.mean()) if v.size else float("nan")
        out[f"{k}_median"] = float(np.median(v)) if v.size else float("nan")
    out["ade_ratio_mean"] = out["sf_ade_mean"] / out["cv_ade_mean"]
    out["fde_ratio_mean"] = out["sf_fde_mean"] / out["cv_fde_mean"]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--horizon", type=int, default=8)
    ap.add_argument("--json", type=Path)
    ap.add_argument("--robot-blind", action="store_true",
                    help="roll the people out without Digit's repulsion")
    args = ap.parse_args()
    pooled: dict[str, list[np.ndarray]] = {}
    report = {}
    for run in args.runs:
        e = episode_errors(run, args.horizon, robot_repels=not args.robot_blind)
        for k, v in e.items():
            pooled.setdefault(k, []).append(v)
        report[str(run)] = s = summary(e)
        print(f"{run}: n={s['samples']} ADE mean CV {s['cv_ade_mean']:.3f} SF "
              f"{s['sf_ade_mean']:.3f} ({s['ade_ratio_mean']:.2f}x), FDE mean CV "
              f"{s['cv_fde_mean']:.3f} SF {s['sf_fde_mean']:.3f} ({s['fde_ratio_mean']:.2f}x)")
    s = report["pooled"] = summary({k: np.concatenate(v) for k, v in pooled.items()})
    print(f"pooled: n={s['samples']} ADE mean/median CV {s['cv_ade_mean']:.3f}/"
          f"{s['cv_ade_median']:.3f} SF {s['sf_ade_mean']:.3f}/{s['sf_ade_median']:.3f} "
          f"({s['ade_ratio_mean']:.2f}x); FDE mean/median CV {s['cv_fde_mean']:.3f}/"
          f"{s['cv_fde_median']:.3f} SF {s['sf_fde_mean']:.3f}/{s['sf_fde_median']:.3f} "
          f"({s['fde_ratio_mean']:.2f}x)")
    if args.json:
        args.json.write_text(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
