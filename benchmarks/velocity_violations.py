"""What a planner's samples violate in phi_vel, bound by bound and step by step.

``crowdsim eval-planner`` counts a sample as a velocity violation when the exact robustness of
phi_vel = always(v_min <= v_sag <= v_max and |v_lat| <= g(v_sag)) is negative
(planners/stl.py). This splits that share, on the same windows, K and seed, into:

- ``sag_max`` / ``sag_min``: some step's v_sag above v_max / below v_min;
- ``lat_first``: |v_lat| > g(v_sag) at the first step, where v_lat is measured across the
  robot's own heading th_0 (a lateral velocity the robot would have to walk);
- ``lat_turn``: |v_lat| > g(v_sag) only at later steps, where the signals measure v_lat
  across the previous step's direction, so that v_lat = |d_k| / T * sin(dth_k) is the turn
  of the path seen sideways. ``lat_turn_in_region`` counts those of them whose every such
  step turns by less than f(v_sag): a LIP that walks the path by turning at each step
  (robot/lip.py: a step advances along the heading, the heading changes between steps) stays
  inside the region's turn bound with no lateral velocity at all;
- ``rate_lip``: phi_vel measured the way the LIP walks a path (robot/lip.py, the MPC's
  v_lat in robot/mpc/lateral.py: across the robot's own heading): the first step against th_0
  as above, each later step along its own direction (v_sag = |d_k| / T, v_lat = 0; its turn
  is phi_dth's), so a turn is not counted a second time as lateral velocity;
- ``rate``: the share eval-planner reports (any of the above but ``rate_lip``), and ``rate_f32`` /
  ``rate_f64``: that share from stlcgpp's float32 robustness and from the float64 closed
  form (planners.stl.path_margins), to show whether rounding at the bounds matters.

On the held-out scene's test windows (eval-planner's) or on its val windows (``--split
val``: the ones to choose a model by):

    python -m benchmarks.velocity_violations --holdout zara1 --checkpoint zara1_stl \\
        --checkpoint zara1_nostl --split val --json out.json
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import torch

from crowdsim.data import leave_one_out
from planners import load_planner, weights_path
from planners.data import windows_of_files
from planners.evaluate import robustness, sample_planner
from planners.stl import LocomotionSpecs, path_margins, path_signals
from robot.limits import envelope


def breakdown(paths: np.ndarray, heading: np.ndarray, limits: Any) -> dict[str, float]:
    """Shares of the samples ``paths`` (N, K, 8, 2), headings (N,), by what they violate."""
    n, k = paths.shape[:2]
    h = np.repeat(heading.astype(np.float64), k)
    flat = paths.reshape(n * k, *paths.shape[2:]).astype(np.float64)
    sig = path_signals(flat, h, limits.step_time)
    v, lat, dth = sig.v_sag, np.abs(sig.v_lat), np.abs(sig.dth)
    g, f = limits.v_lat_limit(v), limits.dth_limit(v)
    sag_max = (v > limits.v_sag_max).any(1)
    sag_min = (v < limits.v_sag_min).any(1)
    lat_steps = lat > g
    lat_first = lat_steps[:, 0]
    later = lat_steps[:, 1:].any(1)
    lat_turn = later & ~lat_first & ~sag_max & ~sag_min
    turns_ok = np.where(lat_steps[:, 1:], dth[:, 1:] < f[:, 1:], True).all(1)
    steps = np.diff(flat, axis=1, prepend=np.zeros_like(flat[:, :1]))
    speed = np.linalg.norm(steps, axis=-1) / limits.step_time
    walked = np.where(np.arange(v.shape[1]) == 0, v, speed)  # the first step against th_0
    lip = (walked > limits.v_sag_max).any(1) | (walked < limits.v_sag_min).any(1) | lat_first
    specs = LocomotionSpecs(limits, "exact")
    rho32 = robustness(paths, heading.astype(np.float64), specs)["velocity"].reshape(-1)
    rho64 = path_margins(flat, h, limits)["velocity"]
    return {
        "rate": float((rho32 < 0).mean()),
        "rate_f32": float((rho32 < 0).mean()),
        "rate_f64": float((rho64 < 0).mean()),
        "rate_lip": float(lip.mean()),
        "sag_max": float(sag_max.mean()),
        "sag_min": float(sag_min.mean()),
        "lat_first": float(lat_first.mean()),
        "lat_later": float(later.mean()),
        "lat_turn": float(lat_turn.mean()),
        "lat_turn_in_region": float((lat_turn & turns_ok).mean()),
        "samples": int(n * k),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--holdout", required=True, help="eth, hotel, univ, zara1 or zara2")
    parser.add_argument("--checkpoint", action="append", required=True, help="repeat")
    parser.add_argument("--split", choices=("test", "val"), default="test")
    parser.add_argument("--envelope", default="region", help="default region")
    parser.add_argument("--samples", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    limits = envelope(args.envelope)
    split = leave_one_out(args.holdout, os.environ["CROWDSIM_DATA"])
    windows = windows_of_files(split.test if args.split == "test" else split.val)
    heading = np.asarray(windows.heading, np.float64)
    gt = breakdown(windows.future[:, None].astype(np.float64), heading, limits)
    out: dict[str, Any] = {"windows": len(windows), "split": args.split, "recorded": gt}
    print(f"{args.holdout} {args.split}: {len(windows)} windows; recorded futures: {_fmt(gt)}")
    for name in args.checkpoint:
        path = Path(name)  # a file, or a shipped name (as eval-planner takes it)
        planner = load_planner(path if path.exists() or path.suffix else weights_path(name))
        paths = sample_planner(planner, windows, args.samples, args.seed)
        out[name] = breakdown(paths, heading, limits)
        print(f"{name}: {_fmt(out[name])}")
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1))
    return 0


def _fmt(r: dict[str, float]) -> str:
    keys = ("rate_f32", "rate_f64", "rate_lip", "sag_max", "sag_min", "lat_first", "lat_later",
            "lat_turn", "lat_turn_in_region")  # fmt: skip
    return ", ".join(f"{k} {r[k]:.4f}" for k in keys)


if __name__ == "__main__":
    raise SystemExit(main())
