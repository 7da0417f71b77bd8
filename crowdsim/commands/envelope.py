"""`crowdsim envelope`: measure Digit's safe locomotion envelope in MuJoCo.

    crowdsim envelope --json envelope.json --plot docs/images/digit_envelope.png --write
    crowdsim envelope --quick            # a 4-trial smoke run (seconds)

Runs the grid of robot/envelope.py (commanded sagittal speed x heading change per step x
lateral speed, held or stepped for 10 s, over seeds), prints the falls per cell, the safe box
(x0.9) and the safe limits (the box capped at the published bounds; ``--uncapped``: the box);
``--write`` puts the limits into robot/limits.py as ``MEASURED`` (only that statement changes),
after checking that they are consistent (robot.envelope.consistency_problems). ``--from-json``
re-derives limits and plot from an earlier --json without running:

    crowdsim envelope --from-json docs/digit_envelope.json --write
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from crowdsim.commands._outputs import check_output_file
from crowdsim.errors import UserError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", type=Path, default=None, help="write rows + trials here")
    parser.add_argument("--plot", type=Path, default=None, help="write the envelope figure")
    parser.add_argument("--write", action="store_true", help="write MEASURED in robot/limits.py")
    parser.add_argument("--seeds", type=int, default=2, help="seeds per cell (default 2)")
    parser.add_argument("--duration", type=float, default=10.0, help="test command time, s")
    parser.add_argument("--workers", type=int, default=1, help="parallel processes")
    parser.add_argument("--quick", action="store_true", help="tiny grid (smoke test)")
    parser.add_argument("--from-json", type=Path, default=None, help="reuse an earlier --json")
    parser.add_argument("--force", action="store_true", help="overwrite --json/--plot files")
    parser.add_argument(
        "--uncapped", action="store_true", help="limits = the safe box, not capped at published"
    )


def run(args: argparse.Namespace) -> int:
    from dataclasses import asdict, replace

    from tqdm import tqdm

    from robot.envelope import (
        QUICK_GRID,
        EnvelopeGrid,
        measure,
        safe_box,
        safe_limits,
        write_limits,
    )
    from robot.limits import PUBLISHED

    if args.seeds < 1 or args.workers < 1 or not args.duration > 0:
        raise UserError("--seeds, --workers and --duration must be positive")
    check_output_file(args.json, args.force, "--json")
    check_output_file(args.plot, args.force, "--plot")
    if args.from_json is not None:
        try:
            saved = json.loads(args.from_json.read_text())
            grid = EnvelopeGrid(**{k: tuple(v) if isinstance(v, list) else v
                                   for k, v in saved["grid"].items()})  # fmt: skip
            rows, trials = saved["rows"], saved["trials"]
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise UserError(f"--from-json {args.from_json}: not an envelope file ({exc})") from exc
    else:
        grid = QUICK_GRID if args.quick else EnvelopeGrid(duration=args.duration)
        if not args.quick:
            grid = replace(grid, seeds=tuple(range(args.seeds)))
        n = len(grid.cells())
        with tqdm(total=n, desc="envelope trials", unit="trial") as bar:
            rows, trials = measure(grid, workers=args.workers, progress=lambda _r: bar.update(1))
    box = safe_box(rows, grid)
    limits = safe_limits(rows, grid, cap=None if args.uncapped else PUBLISHED)
    print(f"{'v_sag':>6} {'dth':>5} {'v_lat':>5} {'mode':>8}  falls")
    for r in rows:
        print(
            f"{r['v_sag']:6.2f} {r['dth']:5.2f} {r['v_lat']:5.2f} {r['mode']:>8}  "
            f"{r['falls']}/{r['trials']}"
        )
    if limits is None:
        print("no safe cell: no limits derived")
    else:
        for name, lim in (("safe box", box), ("safe limits", limits)):
            print(
                f"{name}: v_sag {lim.v_sag_min:+.3f}..{lim.v_sag_max:+.3f} m/s, "
                f"|dth| <= {lim.dth_max:.4f} rad/step, |v_lat| <= {lim.v_lat_max:.3f} m/s"
            )
    if args.json is not None:
        out = {
            "grid": asdict(grid),
            "rows": rows,
            "trials": trials,
            "limits": None if limits is None else limits.as_dict(),
        }
        args.json.write_text(json.dumps(out, indent=1))
        print(f"wrote {args.json}", file=sys.stderr)
    if args.plot is not None:
        from robot.plots import plot_envelope

        plot_envelope(rows, args.plot, None if limits is None else limits.as_dict())
        print(f"wrote {args.plot}", file=sys.stderr)
    if args.write:
        if limits is None:
            raise UserError("--write: no safe cell was found, robot/limits.py left unchanged")
        try:
            path = write_limits(limits)
        except ValueError as exc:
            raise UserError(f"--write: {exc}; robot/limits.py left unchanged") from exc
        print(f"wrote MEASURED into {path}")
    return 0
