"""`crowdsim envelope`: measure Digit's safe locomotion envelope in MuJoCo.

    crowdsim envelope --json envelope.json --plot docs/images/digit_envelope.png --write
    crowdsim envelope --quick            # a 4-trial smoke run (seconds)

Runs the grid of robot/envelope.py (commanded sagittal speed x (heading change per step,
lateral speed) corners, held or stepped for 8 s), prints the falls per cell and the safe
region (|dth| <= f(v_sag), |v_lat| <= g(v_sag), piecewise linear; the backward speed capped
at the published bound, ``--uncapped``: not); ``--write`` puts it into robot/limits.py as
``MEASURED`` (only that statement changes), after checking that it is consistent
(robot.envelope.consistency_problems). ``--from-json`` re-derives the region and plot from an
earlier --json without running; a grid without corners (the old product grid) gives the safe
box (robot.envelope.safe_limits) instead. The region's turn bound at each slow speed is then
scaled by the speeding-up trials (robot/envelope_ramps.py: from the slow speed's corner up to
every faster speed whose turn bound is smaller; ``--ramps`` runs them on a --from-json
region). ``--validate N`` walks N commands at the region's
edge (a random speed, the turn and lateral bounds there) on seeds never used for measuring:

    crowdsim envelope --from-json docs/digit_envelope.json --write

``--walker NAME=VALUE`` (repeatable) walks every trial with that setting of the walking
controller (robot.gait.WalkerParams) over its default; the --json file's grid records them
(``walker``), and a --from-json run takes the file's unless --walker is given:

    crowdsim envelope --walker stance_yaw_moment_cost=0.1 --json env.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from crowdsim.commands._outputs import check_output_file
from crowdsim.commands._walker import add_walker_argument, walker_settings_of
from crowdsim.errors import UserError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", type=Path, default=None, help="write rows + trials here")
    parser.add_argument("--plot", type=Path, default=None, help="write the envelope figure")
    parser.add_argument("--write", action="store_true", help="write MEASURED in robot/limits.py")
    parser.add_argument(
        "--seeds", type=int, default=4,
        help="seeds per corner, shared out over the modes in turn (default 4: one per mode)",
    )  # fmt: skip
    parser.add_argument("--duration", type=float, default=8.0, help="test command time, s")
    parser.add_argument("--workers", type=int, default=1, help="parallel processes")
    parser.add_argument("--quick", action="store_true", help="tiny grid (smoke test)")
    parser.add_argument("--from-json", type=Path, default=None, help="reuse an earlier --json")
    parser.add_argument(
        "--validate", type=int, default=0,
        help="N trials at the region's edge (seeds 1000 on) and N of commands changing every "
        "step inside it (seeds 2000 on, robot/changing_commands.py), seeds never measured on",
    )  # fmt: skip
    parser.add_argument(
        "--validate-duration", type=float, default=20.0,
        help="length of each changing-command validation trial, s (default 20)",
    )  # fmt: skip
    parser.add_argument(
        "--changes", action="store_true",
        help="with --from-json: run the trials of commands changing every step on its region "
        "(a fresh run always does)",
    )  # fmt: skip
    parser.add_argument(
        "--ramps", action="store_true",
        help="with --from-json: run the speeding-up trials on its region (a fresh run always does)",
    )  # fmt: skip
    parser.add_argument("--force", action="store_true", help="overwrite --json/--plot files")
    parser.add_argument(
        "--uncapped", action="store_true", help="limits = the safe box, not capped at published"
    )
    add_walker_argument(parser)


def run(args: argparse.Namespace) -> int:
    from dataclasses import asdict, replace

    from tqdm import tqdm

    from robot.envelope import (
        QUICK_GRID,
        REGION_GRID,
        EnvelopeGrid,
        measure,
        safe_box,
        safe_limits,
        safe_region,
        validate,
        write_limits,
    )
    from robot.envelope_changes import (
        change_cells,
        measure_changes,
        shrink_corners,
        with_change_bounds,
    )
    from robot.envelope_ramps import measure_ramps, ramp_cells, ramp_scales, with_ramp_bounds
    from robot.limits import PUBLISHED

    if (args.seeds < 1 or args.workers < 1 or not args.duration > 0 or args.validate < 0
            or not args.validate_duration > 0):  # fmt: skip
        raise UserError(
            "--seeds, --workers, --duration and --validate-duration must be positive, "
            "--validate >= 0"
        )
    walker = walker_settings_of(args.walker)
    check_output_file(args.json, args.force, "--json")
    check_output_file(args.plot, args.force, "--plot")
    if args.from_json is not None:
        try:
            saved = json.loads(args.from_json.read_text())
            grid = EnvelopeGrid(**{k: tuple(v) if isinstance(v, list) else v
                                   for k, v in saved["grid"].items()})  # fmt: skip
            rows, trials = saved["rows"], saved["trials"]
            validation = saved.get("validation", [])
            changing = saved.get("validation_changing", [])
            changes = saved.get("changes", [])
            ramps = saved.get("ramps", [])
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise UserError(f"--from-json {args.from_json}: not an envelope file ({exc})") from exc
        if args.walker:
            grid = replace(grid, walker=tuple(walker.items()))
    else:
        grid = QUICK_GRID if args.quick else replace(REGION_GRID, duration=args.duration)
        if not args.quick:
            grid = replace(grid, seeds=tuple(range(args.seeds)))
        grid = replace(grid, walker=tuple(walker.items()))
    if grid.walker:
        told = ", ".join(f"{k}={v}" for k, v in grid.walker)
        print(f"walking controller: {told} (over robot.gait.WalkerParams' defaults)")
    if args.from_json is None:
        n = len(grid.cells())
        with tqdm(total=n, desc="envelope trials", unit="trial") as bar:
            rows, trials = measure(grid, workers=args.workers, progress=lambda _r: bar.update(1))
        validation, changing, changes, ramps = [], [], [], []
    cap = None if args.uncapped else PUBLISHED
    if grid.corners is not None:
        box = limits = safe_region(rows, grid, cap=cap)
        if args.changes and args.from_json is not None:
            changes = []
            if grid.change_rates is None:
                grid = replace(grid, change_rates=REGION_GRID.change_rates)
        while limits is not None and grid.change_rates is not None:
            # every corner's changing trials; where all fell, the next smaller corner's
            if grid.smaller_corners:
                limits = shrink_corners(limits, changes, rows, grid)
            n = len(change_cells(limits, grid, changes))
            if not n:
                break
            with tqdm(total=n, desc="changing-command trials", unit="trial") as bar:
                changes = changes + measure_changes(
                    limits, grid, args.workers, lambda _r: bar.update(1), changes
                )
        if limits is not None and changes:
            box = limits = with_change_bounds(limits, changes, grid)
        if args.ramps and args.from_json is not None:
            ramps = []
        if limits is not None and grid.change_rates is not None and not ramps:
            n = len(ramp_cells(limits))
            with tqdm(total=n, desc="speeding-up trials", unit="trial") as bar:
                ramps = measure_ramps(limits, args.workers, lambda _r: bar.update(1),
                                      grid.params())  # fmt: skip
        if limits is not None and ramps:
            box = limits = with_ramp_bounds(limits, ramps)
            told = ", ".join(f"x{s:g} at {v:g}" for v, s in ramp_scales(ramps).items())
            print(f"speeding-up trials: {sum(t['fell'] for t in ramps)} falls in {len(ramps)}; "
                  f"turn bound {told} m/s")  # fmt: skip
    else:
        box = safe_box(rows, grid)
        limits = safe_limits(rows, grid, cap=cap)
    print(f"{'v_sag':>6} {'dth':>5} {'v_lat':>5} {'mode':>8}  falls")
    for r in rows:
        print(
            f"{r['v_sag']:6.2f} {r['dth']:5.2f} {r['v_lat']:5.2f} {r['mode']:>8}  "
            f"{r['falls']}/{r['trials']}"
        )
    if limits is None:
        print("no safe cell: no limits derived")
    else:
        for name, lim in (("safe box", box), ("safe limits", limits))[limits.is_region :]:
            print(
                f"{name}: v_sag {lim.v_sag_min:+.3f}..{lim.v_sag_max:+.3f} m/s, "
                f"|dth| <= {lim.dth_max:.4f} rad/step, |v_lat| <= {lim.v_lat_max:.3f} m/s"
            )
        for name, bound in (("|dth| <=", limits.dth_bound), ("|v_lat| <=", limits.v_lat_bound),
                            ("|change of dth| per step <=", limits.dth_change_bound),
                            ("|change of v_lat| per step <=", limits.v_lat_change_bound)):
            if bound is not None:
                knots = ", ".join(
                    f"{b:g} at {v:g}" for v, b in zip(bound.speeds, bound.values, strict=True)
                )
                print(f"region {name} {knots} (m/s; linear between)")
    if args.validate and limits is not None:
        with tqdm(total=args.validate, desc="validation trials", unit="trial") as bar:
            validation = validate(limits, args.validate, grid.duration, args.workers,
                                  lambda _r: bar.update(1), grid.params())  # fmt: skip
    if args.validate and limits is not None:
        from robot.changing_commands import validate_changing

        with tqdm(total=args.validate, desc="changing-command trials", unit="trial") as bar:
            changing = validate_changing(limits, args.validate, args.validate_duration,
                                         args.workers, lambda _r: bar.update(1),
                                         params=grid.params())  # fmt: skip
    if changing:
        falls = [t for t in changing if t["fell"]]
        print(
            f"validation: {len(falls)} falls in {len(changing)} trials of commands changing every "
            f"step (seeds {changing[0]['seed']}..{changing[-1]['seed']}); largest joint speed / "
            f"limit {max(t['max_joint_speed_ratio'] for t in changing):.2f}"
        )
        for t in falls:
            print(f"  fell: seed {t['seed']} at {t['fall_time']:.1f} s ({t['fall_reason']})")
    if validation:
        falls = [t for t in validation if t["fell"]]
        worst = max(t["max_joint_speed_ratio"] for t in validation)
        print(
            f"validation: {len(falls)} falls in {len(validation)} trials at the region's edge "
            f"(seeds {validation[0]['seed']}..{validation[-1]['seed']}); largest joint speed / "
            f"limit {worst:.2f}"
        )
        for t in falls:
            print(f"  fell: v {t['v_sag']:g} dth {t['dth']:g} v_lat {t['v_lat']:g} {t['mode']}")
    if args.json is not None:
        out = {
            "grid": asdict(grid),
            "rows": rows,
            "trials": trials,
            "limits": None if limits is None else limits.as_dict(),
            "validation": validation,
            "changes": changes,
            "ramps": ramps,
            "validation_changing": changing,
        }
        args.json.write_text(json.dumps(out, indent=1))
        print(f"wrote {args.json}", file=sys.stderr)
    if args.plot is not None:
        from robot.plots import plot_envelope, plot_region

        if grid.corners is not None:
            plot_region(rows, args.plot, limits)
        else:
            plot_envelope(rows, args.plot, None if limits is None else limits.as_dict())
        print(f"wrote {args.plot}", file=sys.stderr)
    if args.write:
        if limits is None:
            raise UserError("--write: no safe cell was found, robot/limits.py left unchanged")
        try:
            path = write_limits(limits)
        except ValueError as exc:
            raise UserError(f"--write: {exc}; robot/limits.py left unchanged") from exc
        print(f"wrote {'REGION' if limits.is_region else 'MEASURED'} into {path}")
    return 0
