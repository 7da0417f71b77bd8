"""`crowdsim train`: train the CVAE social path planner on a leave-one-out ETH/UCY split.

Example:
    crowdsim train --holdout zara1 --out zara1_stl.pt
    crowdsim train --holdout univ --no-stl --out univ_nostl.pt
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--holdout", required=True, help="held-out test scene (eth, hotel, ...)")
    parser.add_argument("--no-stl", action="store_true", help="train without the STL losses")
    parser.add_argument(
        "--alpha", type=float, default=None, help="weight of both STL losses (default 1)"
    )
    parser.add_argument("--alpha-heading", type=float, default=None, help="weight of L_dth")
    parser.add_argument("--alpha-vel", type=float, default=None, help="weight of L_vel")
    parser.add_argument(
        "--no-ego-history",
        action="store_true",
        help="the paper's inputs only (no encoder of the robot's own past positions)",
    )
    parser.add_argument(
        "--no-ego-past",
        action="store_true",
        help="the robot's own encoder sees its current heading only, not its past positions "
        "(the plan's pace does not continue the robot's own lag)",
    )
    parser.add_argument(
        "--robustness",
        choices=["exact", "logsumexp"],
        default="exact",
        help="STL robustness in the loss: exact min/max, or its logsumexp smoothing "
        "(default exact)",
    )
    parser.add_argument(
        "--target",
        choices=["raw", "compliant"],
        default="raw",
        help="reconstruct the recorded future (raw, the paper) or its projection onto the "
        "envelope (compliant)",
    )
    parser.add_argument(
        "--epochs",
        type=int,
        default=None,
        help="maximum epochs (default 100; early stopping on val)",
    )
    parser.add_argument(
        "--stl-margin",
        type=float,
        default=0.0,
        help="hinge margin of the STL losses as a fraction of v_max and dth_max (default 0)",
    )
    parser.add_argument(
        "--stl-margin-per-bound",
        action="store_true",
        help="the --stl-margin fraction of each bound (v_sag, the region's lateral and turn "
        "bounds at the path's speed) instead of that fraction of v_max and dth_max",
    )
    parser.add_argument(
        "--lag-augmentation",
        type=float,
        default=0.0,
        metavar="P",
        help="share of training windows whose ego history is slowed down by a factor drawn "
        "from U(0, 1), heading and future kept (teaches catching up after a lag; default 0)",
    )
    parser.add_argument(
        "--rest-augmentation",
        type=float,
        default=0.0,
        metavar="P",
        help="share of training windows whose ego history is replaced by standing still, "
        "heading and future kept (teaches starting from rest; default 0)",
    )
    parser.add_argument(
        "--envelope",
        default=None,
        metavar="NAME",
        help="the envelope the STL losses and compliant targets use: published, measured or "
        "region (default: robot/limits.py DEFAULT_LIMITS)",
    )
    parser.add_argument(
        "--seed", type=int, default=0, help="seed of initialisation and batches (default 0)"
    )
    parser.add_argument("--threads", type=int, default=1, help="torch CPU threads (default 1)")
    parser.add_argument("--data", default=None, help="ETH/UCY folder (default: CROWDSIM_DATA)")
    parser.add_argument(
        "--out", default=None, help="checkpoint file (default: HOLDOUT_stl.pt / HOLDOUT_nostl.pt)"
    )
    parser.add_argument("--force", action="store_true", help="overwrite an existing --out file")


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from crowdsim.data import leave_one_out, resolve_data_dir, scene_by_name
    from crowdsim.errors import UserError
    from planners.checkpoint import save_checkpoint
    from planners.data import load_split
    from planners.train import TrainConfig, Trainer
    from robot.limits import envelope

    try:
        limits = envelope(args.envelope)
    except ValueError as exc:
        raise UserError(f"--envelope: {exc}") from None
    scene = scene_by_name(args.holdout)
    stl = not args.no_stl
    out = Path(args.out or f"{scene.name}_{'stl' if stl else 'nostl'}.pt")
    if out.exists() and not args.force:
        raise UserError(f"{out} exists; pass --force to overwrite it")
    if args.no_stl and any(a is not None for a in (args.alpha, args.alpha_heading, args.alpha_vel)):
        raise UserError("--alpha* and --no-stl exclude each other")
    config = TrainConfig(holdout=scene.name, stl=stl, seed=args.seed, threads=args.threads)
    alpha = 1.0 if args.alpha is None else args.alpha
    changes: dict = {
        "alpha_heading": alpha if args.alpha_heading is None else args.alpha_heading,
        "alpha_vel": alpha if args.alpha_vel is None else args.alpha_vel,
        "robustness": args.robustness,
        "target": args.target,
        "stl_margin": args.stl_margin,
        "rest_augmentation": args.rest_augmentation,
        "stl_margin_per_bound": args.stl_margin_per_bound,
        "lag_augmentation": args.lag_augmentation,
    }
    if args.epochs is not None:
        changes["epochs"] = args.epochs
    if args.no_ego_history:
        changes["model"] = {**config.model, "ego_history": False}
    if args.no_ego_past:
        changes["model"] = {**changes.get("model", config.model), "ego_past": False}
    config = TrainConfig.from_dict({**config.to_dict(), **changes})

    data_dir = resolve_data_dir(args.data, source="--data")
    split = leave_one_out(scene.name, data_dir)
    windows = load_split(scene.name, data_dir)
    trainer = Trainer(config, windows.train, windows.val, limits)
    print(
        f"training on {len(windows.train)} windows, selecting on {len(windows.val)} val windows "
        f"(test scene {scene.name} unseen); {'STL' if stl else 'no STL'}, "
        f"ego history {'on' if config.model_config.ego_history else 'off'}"
        f"{'' if config.model_config.ego_past else ' (heading only)'}",
        file=sys.stderr,
    )
    bar = tqdm(total=config.epochs, unit="epoch", file=sys.stderr)

    def progress(log) -> None:  # noqa: ANN001 - EpochLog
        bar.update(1)
        bar.set_postfix(
            loss=f"{log.train_loss:.3f}",
            val_minADE=f"{log.val_min_ade:.3f}",
            val_viol=f"{log.val_heading_violation + log.val_velocity_violation:.3f}",
            best="*" if log.best else "",
        )

    result = trainer.run(progress)
    bar.close()
    metrics = result.metrics()
    metrics["n_train_windows"] = len(windows.train)
    metrics["n_val_windows"] = len(windows.val)
    split_files = {
        "train_files": [p.name for p in split.train],
        "val_files": [p.name for p in split.val],
    }
    train_config = {**config.to_dict(), "limits": limits.as_dict(), **split_files}
    save_checkpoint(out, result.model, train_config, metrics, force=args.force)
    print(
        f"best epoch {metrics['best_epoch']}/{metrics['epochs_run']}: val minADE_"
        f"{config.val_samples} {metrics['val_min_ade']:.3f} m, val violation heading "
        f"{metrics['val_heading_violation']:.4f} rad, velocity "
        f"{metrics['val_velocity_violation']:.4f} m/s; {metrics['train_seconds']:.0f} s wall, "
        f"{metrics['train_cpu_seconds']:.0f} s CPU ({metrics['seconds_per_epoch']:.2f} s/epoch) "
        f"; wrote {out}",
        file=sys.stderr,
    )
    return 0
