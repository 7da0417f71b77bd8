"""`crowdsim eval-planner`: a planner checkpoint against ETH/UCY ground truth and baselines.

Example:
    crowdsim eval-planner --checkpoint zara1_stl --holdout zara1 --json zara1_stl.json
    crowdsim eval-planner --checkpoint my.pt --test-files my_scene.txt --samples 20
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--checkpoint", required=True, help="checkpoint file, or a shipped name like zara1_stl"
    )
    where = parser.add_mutually_exclusive_group(required=True)
    where.add_argument("--holdout", help="evaluate on the all_data files of this scene")
    where.add_argument("--test-files", nargs="+", metavar="F", help="files in the ETH/UCY format")
    parser.add_argument("--samples", type=int, default=20, help="K samples per window")
    parser.add_argument(
        "--seed", type=int, default=0, help="seed of the planner's samples (default 0)"
    )
    parser.add_argument(
        "--nostl-checkpoint",
        default=None,
        help="no-STL model for the 'project afterwards' baseline (default: the checkpoint "
        "itself if it has no STL, else the shipped HOLDOUT_nostl weights)",
    )
    parser.add_argument(
        "--envelope",
        default=None,
        metavar="NAME",
        help="the envelope of the specs, the compliant ground truth and the projection: "
        "published, measured or region (default: robot/limits.py DEFAULT_LIMITS)",
    )
    parser.add_argument("--data", default=None, help="ETH/UCY folder (default: CROWDSIM_DATA)")
    parser.add_argument("--json", default=None, metavar="OUT", help="write the metrics here")
    parser.add_argument("--plots", default=None, metavar="DIR", help="violin plots (Fig. 5a)")
    parser.add_argument("--threads", type=int, default=1, help="torch CPU threads (default 1)")
    parser.add_argument("--force", action="store_true", help="overwrite an existing --json file")


def _resolve_checkpoint(value: str) -> Path:
    from planners import weights_path

    path = Path(value)
    if not path.exists() and not path.suffix and "/" not in value:
        return weights_path(value)
    return path


def run(args: argparse.Namespace) -> int:
    import torch
    from tqdm import tqdm

    from crowdsim.data import leave_one_out, resolve_data_dir, scene_by_name
    from crowdsim.errors import UserError
    from planners import WEIGHTS_DIR, load_planner
    from planners.data import windows_of_files
    from planners.evaluate import evaluate
    from robot.limits import envelope

    if args.samples < 1:
        raise UserError(f"--samples must be >= 1, got {args.samples}")
    try:
        limits = envelope(args.envelope)
    except ValueError as exc:
        raise UserError(f"--envelope: {exc}") from None
    if args.json and Path(args.json).exists() and not args.force:
        raise UserError(f"{args.json} exists; pass --force to overwrite it")
    torch.set_num_threads(max(1, args.threads))
    checkpoint = _resolve_checkpoint(args.checkpoint)
    if not checkpoint.is_file():
        raise UserError(f"{checkpoint}: no such checkpoint file")
    if args.holdout:
        scene = scene_by_name(args.holdout)
        files = leave_one_out(scene.name, resolve_data_dir(args.data, source="--data")).test
        scene_label = scene.name
    else:
        files = tuple(Path(f) for f in args.test_files)
        scene_label = "custom"
    missing = [str(f) for f in files if not Path(f).is_file()]
    if missing:
        raise UserError(f"no such test file: {missing[0]}")
    planner = load_planner(checkpoint)
    cfg = planner.info.train_config if planner.info else {}
    is_stl = bool(cfg.get("stl", True))
    windows = windows_of_files(files)
    if len(windows) == 0:
        raise UserError("no evaluation windows in the test files (each needs 16 frames)")

    if args.nostl_checkpoint:
        nostl_path = _resolve_checkpoint(args.nostl_checkpoint)
        nostl = load_planner(nostl_path)
        source = str(args.nostl_checkpoint)
    elif not is_stl:
        nostl, source = planner, f"{args.checkpoint} (itself)"
    elif args.holdout and (WEIGHTS_DIR / f"{scene_label}_nostl.pt").is_file():
        nostl = load_planner(WEIGHTS_DIR / f"{scene_label}_nostl.pt")
        source = f"shipped {scene_label}_nostl"
    else:
        nostl, source = planner, f"{args.checkpoint} (no no-STL model given: itself projected)"

    runs = 3 + (1 if nostl is not None else 0)
    bar = tqdm(total=runs * len(windows), unit="window", file=sys.stderr)
    result = evaluate(
        planner,
        windows,
        samples=args.samples,
        seed=args.seed,
        nostl_planner=nostl,
        nostl_source=source,
        progress=bar.update,
        limits=limits,
    )
    bar.close()
    report = {
        "checkpoint": str(args.checkpoint),
        "test": scene_label,
        "test_files": [Path(f).name for f in files],
        "stl": is_stl,
        "ego_history": planner.config.ego_history,
        "ego_past": planner.config.ego_past,
        **result.report,
    }
    if args.json:
        out = Path(args.json)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(report, indent=2) + "\n")
        print(f"wrote {out}", file=sys.stderr)
    if args.plots:
        from planners.plots import draw_violins, save_metrics

        kind = "stl" if is_stl else "nostl"
        label = f"{scene_label}_{kind}" + ("" if planner.config.ego_history else "-noego")
        save_metrics(args.plots, label, result.model)
        figure = draw_violins(args.plots)
        print(f"plots: {figure}", file=sys.stderr)
    _print_table(report)
    return 0


def _print_table(report: dict) -> None:
    rows = [("model", report)] + [(k, v) for k, v in report["baselines"].items()]
    k = report["samples"]
    print(
        f"{report['test']}: {report['n_windows']} windows, K = {k}, seed {report['seed']}; "
        f"ground truth violates velocity {report['gt_velocity_violation_rate']:.1%}, heading "
        f"{report['gt_heading_violation_rate']:.1%}; compliance cost ADE "
        f"{report['compliance_cost_ade']:.3f} m"
    )
    print(
        f"{'':18} {'minADE':>7} {'minFDE':>7} {'ADE_c':>7} {'FDE_c':>7} {'v-viol':>7} {'h-viol':>7}"
    )
    for name, r in rows:
        print(
            f"{name:18} {r['ade']:7.3f} {r['fde']:7.3f} {r['ade_compliant']:7.3f} "
            f"{r['fde_compliant']:7.3f} {r['velocity_violation_rate']:7.1%} "
            f"{r['heading_violation_rate']:7.1%}"
        )
