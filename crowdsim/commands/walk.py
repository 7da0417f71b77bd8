"""`crowdsim walk`: walk Digit alone in MuJoCo under a velocity / heading command.

    crowdsim walk --speed 0.6 --turn 0.1 --duration 20
    crowdsim walk --random --duration 60 --seed 3 --json walk.json --plot walk.png
    crowdsim walk --speed 1.3 --walker stance_yaw_moment_cost=0.1   # a controller setting

Reports fell, fall_time, mean_speed, speed_error, heading_error, pelvis_yaw_pp (rad),
max_joint_speed_ratio and real_time_factor (see robot/trials.py for their definitions). The
speed is ramped from rest by 0.2 m/s per step.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from crowdsim.commands._outputs import check_output_file
from crowdsim.commands._walker import add_walker_argument, walker_settings_of
from crowdsim.errors import UserError
from robot.checks import check_int, check_number


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--speed", type=float, default=0.5, help="commanded forward (sagittal) speed, m/s"
    )
    parser.add_argument("--turn", type=float, default=0.0, help="heading change per step, rad")
    parser.add_argument("--lateral", type=float, default=0.0, help="lateral speed, m/s")
    parser.add_argument("--duration", type=float, default=10.0, help="walking time, s")
    parser.add_argument(
        "--seed", type=int, default=0, help="seed of the simulation and of --random (default 0)"
    )
    parser.add_argument(
        "--heading", type=float, default=0.0, help="initial heading, rad (default 0)"
    )
    parser.add_argument(
        "--random", action="store_true", help="seeded random commands inside the envelope"
    )
    parser.add_argument(
        "--limits", choices=("default", "region", "box", "published"), default="default",
        help="the envelope --random draws from: robot.limits DEFAULT_LIMITS (REGION since "
        "the MPC's change rows took speed terms), REGION (the measured speed-dependent "
        "region), MEASURED (the measured box) or PUBLISHED",
    )  # fmt: skip
    parser.add_argument("--model", type=Path, default=None, help="robot MJCF (default: ours)")
    parser.add_argument("--json", type=Path, default=None, help="write the report here")
    parser.add_argument("--plot", type=Path, default=None, help="write a figure of the walk")
    parser.add_argument("--force", action="store_true", help="overwrite --json/--plot files")
    add_walker_argument(parser)


# Hard caps of the flags (the envelope, robot/limits.py, only warns): beyond them a command
# is not an experiment but a typo (50 m/s) or a NaN that would break the controller.
SPEED_RANGE = (-1.0, 3.0)  # m/s: 3x Digit's top sagittal speed
LATERAL_MAX = 1.0  # m/s
TURN_MAX = math.pi / 2  # rad per step


def check_arguments(args: argparse.Namespace) -> None:
    """One line and exit 2 for a NaN, infinite or absurd value, before anything runs."""
    from crowdsim.scenario import MAX_DURATION  # the schema's cap (imported late: pydantic)

    check_number("--duration", args.duration, 0.0, MAX_DURATION, low_open=True, unit="s",
                 error=UserError)  # fmt: skip
    check_number("--speed", args.speed, *SPEED_RANGE, unit="m/s", error=UserError)
    check_number("--turn", args.turn, -TURN_MAX, TURN_MAX, unit="rad per step", error=UserError)
    check_number("--lateral", args.lateral, -LATERAL_MAX, LATERAL_MAX, unit="m/s", error=UserError)
    check_number("--heading", args.heading, -1e3, 1e3, unit="rad", error=UserError)
    check_int("--seed", args.seed, low=0, error=UserError)


def run(args: argparse.Namespace) -> int:
    import numpy as np
    from tqdm import tqdm

    from robot.gait import walker_params
    from robot.limits import DEFAULT_LIMITS, MEASURED, PUBLISHED, REGION
    from robot.sim import DigitSim
    from robot.trials import STEP, ramp_commands, random_commands, run_trial

    check_arguments(args)
    params = walker_params(walker_settings_of(args.walker))
    if args.model is not None and not args.model.is_file():
        raise UserError(f"--model {args.model}: no such file")
    check_output_file(args.json, args.force, "--json")
    check_output_file(args.plot, args.force, "--plot")
    n = max(1, int(round(args.duration / STEP)))
    if not args.random:
        from crowdsim.commands._envelope import envelope_warnings

        for line in envelope_warnings(args.speed, args.turn, args.lateral, DEFAULT_LIMITS):
            print(line, file=sys.stderr)
    if args.random:
        limits = {"default": DEFAULT_LIMITS, "region": REGION, "box": MEASURED,
                  "published": PUBLISHED}[args.limits]  # fmt: skip
        if limits is None:
            raise UserError("--limits region: robot/limits.py has no REGION written yet")
        commands = random_commands(np.random.default_rng(args.seed), n, limits)
    else:
        commands = ramp_commands(args.speed, args.turn, args.lateral, n)
    try:
        sim = DigitSim(model_path=args.model, seed=args.seed, n_pedestrian_slots=1,
                       params=params)
    except ValueError as exc:
        raise UserError(f"--model {args.model}: {exc}") from exc
    with tqdm(total=n, desc="walking", unit="step", leave=False) as bar:
        result = run_trial(
            commands,
            seed=args.seed,
            sim=sim,
            progress=lambda _k: bar.update(1),
            record_bodies=args.plot is not None,
            heading=args.heading,
        )
    summary = result.summary()
    keys = (
        "fell", "fall_time", "mean_speed", "speed_error", "heading_error", "pelvis_yaw_pp",
        "max_joint_speed_ratio", "real_time_factor",
    )  # fmt: skip
    width = max(len(k) for k in keys)
    for k in keys:
        v = summary[k]
        print(f"{k:<{width}}  {v:.3f}" if isinstance(v, float) else f"{k:<{width}}  {v}")
    if result.fell:
        print(f"{'fall_reason':<{width}}  {result.fall_reason}")
    if args.json is not None:
        args.json.write_text(json.dumps({"summary": summary, "trial": result.__dict__}, indent=1))
        print(f"wrote {args.json}", file=sys.stderr)
    if args.plot is not None:
        from robot.plots import plot_walk

        plot_walk(result, args.plot)
        print(f"wrote {args.plot}", file=sys.stderr)
    return 0
