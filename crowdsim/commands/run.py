"""`crowdsim run [SCENARIO]`: one episode end to end, into a fresh output folder.

With no scenario it runs the built-in demo (crowdsim/scenarios/demo.yaml: a synthetic crowd
crossing Digit's path, the shipped STL planner, the MuJoCo backend; no dataset needed). The
output folder gets ``metrics.json``, ``episode.npz``, ``scenario.yaml`` (the resolved
scenario), the figures (``trajectory.png``, ``commands.png``, the one-page ``summary.png``)
and ``playback.html``. The table says whether each robot reached its goal and, if the episode
is not a success, why (the fall time, the first contact and who walked into whom); the lines
under it say where every file is and how to open the playback (``crowdsim view DIR``).
An existing folder is never overwritten without ``--force``; the folder is written beside the
target under a temporary name and renamed at the end. A run stopped part way (Ctrl-C, SIGTERM,
``--time-limit``, an error while stepping) keeps the steps it reached: its folder has every
file, metrics.json says ``complete: false`` and why (``incomplete_reason``); bad input leaves
no folder behind.
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import sys
import time
from pathlib import Path

from crowdsim.errors import UserError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "scenario", nargs="?", default=None, help="scenario YAML (default: the built-in demo)"
    )
    parser.add_argument("--out", default=None, help="output folder (default: runs/NAME-TIME)")
    parser.add_argument("--seed", type=int, default=None, help="seed (default: the scenario's)")
    parser.add_argument(
        "--backend", metavar="NAME", default=None,
        help="robot stack for every robot (the names of crowdsim.scenario.BACKENDS: "
        "crowdsim list backends; default: the scenario's)",
    )  # fmt: skip
    parser.add_argument("--duration", type=float, default=None, help="simulated seconds")
    parser.add_argument("--force", action="store_true", help="replace an existing --out folder")
    parser.add_argument(
        "--render", choices=["none", "live"], default=None, help="live Meshcat view while running"
    )
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario key, e.g. --set robots.0.planner.checkpoint=zara1_nostl",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument(
        "--time-limit",
        type=float,
        default=None,
        metavar="SECONDS",
        help="stop after this much wall-clock time, keeping the steps reached "
        "(metrics.json: complete false)",
    )


def default_out_dir(name: str) -> Path:
    return Path("runs") / f"{name}-{time.strftime('%Y%m%d-%H%M%S')}"


def prepare_out_dir(out: Path, force: bool) -> Path:
    """Check the target and return a fresh temporary folder beside it."""
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {out}: exists and is not a folder")
    if out.exists() and not force:
        raise UserError(f"{out} exists; pass --force to replace it (nothing was written)")
    above = next((a for a in out.parents if a.exists()), None)
    if above is not None and not above.is_dir():
        raise UserError(f"--out {out}: {above} is a file, not a folder")
    tmp = out.parent / f".{out.name}.partial-{os.getpid()}"
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        remove_stale_partials(out)
        if tmp.exists():
            shutil.rmtree(tmp)
        tmp.mkdir()
        (tmp / ".write-check").write_bytes(b"")  # a file system that refuses files fails here
        (tmp / ".write-check").unlink()
    except OSError as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        reason = exc.strerror or type(exc).__name__
        raise UserError(f"--out {out}: cannot create the folder there ({reason})") from None
    return tmp


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's live process
        return True
    return True


def remove_stale_partials(out: Path) -> list[Path]:
    """Delete ``.NAME.partial-PID`` / ``.NAME.old-PID`` folders left by dead processes.

    A run killed by SIGKILL (or a power cut) cannot clean up; the next run of the same
    ``--out`` does. Folders of live processes (a parallel run) are left alone.
    """
    removed = []
    for pattern in (f".{out.name}.partial-*", f".{out.name}.old-*"):
        for path in out.parent.glob(pattern):
            pid = path.name.rsplit("-", 1)[-1]
            if pid.isdigit() and int(pid) != os.getpid() and not _pid_alive(int(pid)):
                shutil.rmtree(path, ignore_errors=True)
                removed.append(path)
    return removed


def commit_out_dir(tmp: Path, out: Path) -> None:
    """Replace ``out`` by ``tmp`` (the old folder moves aside first, then goes)."""
    old = None
    if out.exists():
        old = out.parent / f".{out.name}.old-{os.getpid()}"
        out.rename(old)
    tmp.rename(out)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def _fmt(value: object) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else f"{value:.3g}"
    return str(value)


def _zone_time(r: dict, zone: str) -> float:
    """Seconds the robot's disc spent within a proxemic zone of someone's (crowdsim.proximity)."""
    return r["personal_space_intrusions"][zone]["time"]


def _contact_text(event: dict) -> str:
    who = {
        "robot_hit_person": f"{event['robot']} walked into person {event['ped_id']}",
        "person_hit_robot": f"person {event['ped_id']} walked into {event['robot']}",
        "robot_hit_obstacle": f"{event['robot']} touched a wall or obstacle",
        "pushed_into_obstacle": f"people pushed {event['robot']} into a wall or obstacle",
    }.get(event["attribution"], f"{event['robot']} touched {event['ped_id']}")
    return f"{who} at {event['time']:.1f} s"


def _obstacle_cell(collisions: dict) -> str:
    """Obstacle contacts: Digit's own, plus those people pushed it into (when any)."""
    pushed = collisions.get("pushed_into_obstacle", 0)
    own = collisions["robot_hit_obstacle"]
    return f"{own} + {pushed} pushed" if pushed else str(own)


def failure_reasons(r: dict) -> list[str]:
    """Why a robot's episode is not a success (metrics.py: goal, no fall, no contact)."""
    reasons = []
    if not r.get("reached_goal", r["time_to_goal"] is not None):
        reasons.append("goal not reached")
    if r["falls"]:
        t = r.get("fall_time")
        reasons.append(f"fell at {t:.1f} s" if t is not None else "fell")
    events = r["collisions"].get("events", [])
    if events:
        first = _contact_text(events[0])
        more = f" (+{len(events) - 1} more)" if len(events) > 1 else ""
        reasons.append(f"contact: {first}{more}")
    return reasons


def _success_cell(r: dict) -> str:
    if r["success"]:
        return "yes"
    reasons = failure_reasons(r)
    return "no: " + reasons[0].split(":")[0] if reasons else "no"


def _reached_cell(r: dict) -> str:
    reached = r.get("reached_goal", r["time_to_goal"] is not None)
    if not reached:
        return "no"
    t = r["time_to_goal"]
    return f"yes, at {t:.1f} s" if t is not None else "yes"


def summary_table(metrics: dict, title: str):  # noqa: ANN201 - rich Table
    from rich.table import Table

    table = Table(title=title)
    table.add_column("metric")
    rows = [
        ("reached goal", _reached_cell),
        ("success (goal, no fall, no contact)", _success_cell),
        ("path length (m)", lambda r: r["path_length"]),
        ("falls", lambda r: r["falls"]),
        ("robot at fault", lambda r: r["collisions"]["at_fault"]),
        (
            "collisions (robot/person hit, obstacle)",
            lambda r: (
                f"{r['collisions']['total']} ({r['collisions']['robot_hit_person']}/"
                f"{r['collisions']['person_hit_robot']}, {_obstacle_cell(r['collisions'])})"
            ),
        ),
        ("min distance, centres (m)", lambda r: r["min_distance"]),
        # the zones are on the gap between the discs, the min distance centre to centre
        ("intimate, gap < 0.45 m (s)", lambda r: _zone_time(r, "intimate")),
        ("personal, gap < 1.2 m (s)", lambda r: _zone_time(r, "personal")),
        ("STL rho velocity", lambda r: r["stl_robustness_velocity"]),
        ("STL rho heading", lambda r: r["stl_robustness_heading"]),
        ("ADE / FDE (m)", lambda r: f"{_fmt(r['ade'])} / {_fmt(r['fde'])}"),
        ("jerk (m/s^3)", lambda r: r["jerk"]),
        (
            "planner / MPC median (ms)",
            lambda r: f"{_fmt(r['planner_ms'])} / {_fmt(r['mpc_ms'])}",
        ),
    ]
    robots = metrics["robots"]
    for rid in robots:
        table.add_column(rid, justify="right")
    for label, get in rows:
        table.add_row(label, *(_fmt(get(robots[rid])) for rid in robots))
    return table


def summary_lines(metrics: dict, out: Path) -> list[str]:
    """The lines under the table: why not a success, timing, where everything is."""
    lines = []
    for rid, r in metrics["robots"].items():
        if not r["success"]:
            lines.append(f"{rid}: not a success: {'; '.join(failure_reasons(r)) or 'see metrics'}")
    lines.append(
        f"{metrics['simulated_time']:.1f} s simulated in {metrics['wall_time']:.1f} s "
        f"(real-time factor {_fmt(metrics['real_time_factor'])}), "
        f"{metrics['pedestrians']} pedestrians; compute times: medians without the first call"
    )
    names = sorted(p.name for p in out.iterdir() if p.is_file()) if out.is_dir() else []
    lines.append(f"wrote {out}/: {', '.join(names)}")
    if (out / "summary.png").is_file():
        lines.append(f"summary figure: {out / 'summary.png'}")
    if (out / "playback.html").is_file():
        lines.append(f"playback: {out / 'playback.html'}  (open it: crowdsim view {out})")
    return lines


def one_thread() -> None:
    """One small network per step: torch's thread pool only adds overhead (and contention)."""
    import torch

    torch.set_num_threads(1)


def _keep_partial(tmp: Path, out: Path) -> None:
    """A run stopped part way keeps what it wrote (metrics.json says whether it is whole)."""
    import json

    commit_out_dir(tmp, out)
    try:
        complete = json.loads((out / "metrics.json").read_text()).get("complete")
    except (OSError, ValueError):
        complete = None
    if complete is False:
        print(f"crowdsim run: partial result (complete: false) in {out}", file=sys.stderr)
    else:  # stopped while writing the outputs of a whole run
        print(f"crowdsim run: stopped while writing the outputs; {out} has what was written",
              file=sys.stderr)  # fmt: skip


def run(args: argparse.Namespace) -> int:
    from rich.console import Console

    from crowdsim.runner import run_episode
    from crowdsim.scenario import MAX_DURATION, builtin_scenario_path, load_scenario
    from robot.checks import check_int, check_number

    if args.duration is not None:
        check_number("--duration", args.duration, 0.0, MAX_DURATION, low_open=True, unit="s",
                     error=UserError)  # fmt: skip
    if args.seed is not None:
        check_int("--seed", args.seed, low=0, error=UserError)
    if args.time_limit is not None:
        check_number("--time-limit", args.time_limit, 0.0, 7 * 86400.0, low_open=True, unit="s",
                     error=UserError)  # fmt: skip
    path = Path(args.scenario) if args.scenario else builtin_scenario_path("demo")
    overrides = list(args.overrides)
    if args.render is not None:
        overrides.append(f"render.mode={args.render}")
    scenario = load_scenario(path, overrides)
    out = Path(args.out) if args.out else default_out_dir(scenario.name)
    created = [a for a in out.parents if not a.exists()]  # made here: go again on failure
    tmp = prepare_out_dir(out, args.force)
    try:
        one_thread()
        result = run_episode(
            scenario,
            seed=args.seed,
            backend=args.backend,
            duration=args.duration,
            out_dir=tmp,
            progress=not args.quiet,
            time_limit=args.time_limit,
        )
        commit_out_dir(tmp, out)
    except BaseException as exc:
        if not isinstance(exc, UserError) and (tmp / "metrics.json").is_file():
            _keep_partial(tmp, out)
            raise
        shutil.rmtree(tmp, ignore_errors=True)
        for folder in created:  # innermost first
            try:
                folder.rmdir()
            except OSError:
                break  # not empty (or not ours any more)
        raise
    console = Console(stderr=True)
    console.print(summary_table(result.metrics, f"{scenario.name} (seed {result.seed})"))
    for note in result.notes:
        console.print(f"note: {note}", highlight=False)
    for line in summary_lines(result.metrics, out):
        print(line, file=sys.stderr)
    return 0
