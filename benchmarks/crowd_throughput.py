"""Crowd throughput: social-force pedestrians in a 40 x 40 m walled room, this project vs peers.

The scene: N pedestrians (N = 50, 200, 1000) in two bands at the west and east ends of a
40 x 40 m room with walls, each walking to the opposite wall (bidirectional counter-flow
through the whole room), preferred speed 1.34 m/s, radius 0.25 m. The same start positions
and goals go to

* this project: :class:`crowdsim.world.World` with the Helbing-Molnar social force model
  (numba) and Pymunk contacts, substep 0.05 s (the env's default);
* PySocialForce (the extended social force of Moussaid et al.; groups off), at its default
  step (1.0 s) and at the project's step (0.05 s);
* JuPedSim's SocialForceModel, at its default step (0.01 s) and at 0.05 s.

Each is timed over a fixed span of simulated time after a warm-up (numba compilation and
set-up excluded), ``--repeats`` times, interleaved round robin so that load bursts on a shared
machine hit all simulators alike; the medians are reported as simulated seconds per wall-clock
second and per second of this process's CPU time (what one core delivers, not inflated by
other jobs on a shared machine), and agent-steps per second. Everything runs in one thread
(numpy/numba thread pools pinned to one thread).

    python benchmarks/crowd_throughput.py --json OUT [--sizes 50 200 1000] [--repeats 3]

Keys of OUT: ``project``, ``pysocialforce``, ``jupedsim`` (each N -> simulated s per wall s at
the simulator's default step), ``pysocialforce_dt005``, ``jupedsim_dt005`` (the peers at the
project's 0.05 s step), ``cpu`` (the same per CPU second), ``agent_steps_per_s`` (wall, per
simulator and N), ``dt`` (per simulator), ``cpu_ratio_vs_*`` (project / peer on CPU time),
``ratio_vs_jupedsim`` and ``ratio_vs_pysocialforce`` (project / peer, per N); a run that
fails (JuPedSim's social force model leaves the room at dt = 0.05 s in dense crowds) is
``null`` with its message under ``failures``.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import logging  # noqa: E402
import statistics  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from rich.console import Console  # noqa: E402
from rich.table import Table  # noqa: E402
from tqdm import tqdm  # noqa: E402

ROOM = 40.0  # m
RADIUS = 0.25  # m
SPEED = 1.34  # m/s


def scene(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Start positions (n, 2) on a jittered grid in the two end bands, goals at the far wall."""
    rng = np.random.default_rng(seed)
    half = n - n // 2
    pts = []
    for count, (x0, x1) in ((half, (1.0, 12.0)), (n - half, (28.0, 39.0))):
        cols = max(1, int(np.ceil(np.sqrt(count * (x1 - x0) / (ROOM - 2.0)))))
        rows = int(np.ceil(count / cols))
        xs = np.linspace(x0, x1, cols)
        ys = np.linspace(1.0, ROOM - 1.0, rows)
        g = np.stack(np.meshgrid(xs, ys), -1).reshape(-1, 2)[:count]
        pts.append(g + rng.uniform(-0.05, 0.05, g.shape))
    start = np.concatenate(pts)
    goal = start.copy()
    goal[:half, 0] = ROOM - 0.8
    goal[half:, 0] = 0.8
    return start, goal


def time_run(
    step: Callable[[], None], dt: float, sim_seconds: float, min_steps: int = 3
) -> tuple[float, float]:
    """(CPU, wall) seconds per simulated second of ``step`` (advancing dt each call).

    CPU time of this (single-threaded) process is what one core delivers; on a shared machine
    it is not inflated by other jobs the way wall time is.
    """
    steps = max(min_steps, int(round(sim_seconds / dt)))
    c0, t0 = time.process_time(), time.perf_counter()
    for _ in range(steps):
        step()
    span = steps * dt
    return (time.process_time() - c0) / span, (time.perf_counter() - t0) / span


# --- this project --------------------------------------------------------------------------
def project_runner(n: int) -> tuple[Callable[[], None], float]:
    from crowdsim.pedestrians import CrowdState, SocialForce
    from crowdsim.world import Obstacles, World

    start, goal = scene(n)
    world = World(
        CrowdState.create(start, goal, radius=RADIUS, speed=SPEED),
        SocialForce(),
        Obstacles.box(0, 0, ROOM, ROOM),
        n_robots=0,
    )
    world.reset(np.random.default_rng(0))
    none = np.zeros((0, 4))
    return (lambda: world.substep(none)), world.config.substep


# --- PySocialForce -------------------------------------------------------------------------
def pysocialforce_runner(n: int, dt: float | None) -> tuple[Callable[[], None], float]:
    logging.disable(logging.INFO)  # PySocialForce logs at DEBUG on the root logger
    import pysocialforce as psf

    start, goal = scene(n)
    state = np.concatenate([start, np.zeros((n, 2)), goal, np.full((n, 1), 0.5)], axis=1)
    walls = [[0, ROOM, 0, 0], [ROOM, ROOM, 0, ROOM], [0, ROOM, ROOM, ROOM], [0, 0, 0, ROOM]]
    default = Path(psf.__file__).parent / "config" / "default.toml"
    text = default.read_text().replace("enable_group = true", "enable_group = false")
    text = text.replace("agent_radius = 0.35", f"agent_radius = {RADIUS}")
    step_width = 1.0
    if dt is not None:
        text = text.replace("step_width = 1.0", f"step_width = {dt}")
        step_width = dt
    with tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False) as f:
        f.write(text)
        config = f.name
    sim = psf.Simulator(state, groups=None, obstacles=walls, config_file=config)
    os.unlink(config)
    # the preferred speed: PySocialForce takes it from the initial speed, else 1.34 * factor
    return (lambda: sim.step(1)), step_width


# --- JuPedSim ------------------------------------------------------------------------------
def jupedsim_runner(n: int, dt: float) -> tuple[Callable[[], None], float]:
    import jupedsim as jps

    start, goal = scene(n)
    room = [(0.0, 0.0), (ROOM, 0.0), (ROOM, ROOM), (0.0, ROOM)]
    sim = jps.Simulation(model=jps.SocialForceModel(), geometry=room, dt=dt)
    east = sim.add_exit_stage([(ROOM - 1.0, 0.5), (ROOM - 0.5, 0.5), (ROOM - 0.5, ROOM - 0.5),
                               (ROOM - 1.0, ROOM - 0.5)])  # fmt: skip
    west = sim.add_exit_stage([(0.5, 0.5), (1.0, 0.5), (1.0, ROOM - 0.5), (0.5, ROOM - 0.5)])
    j_east = sim.add_journey(jps.JourneyDescription([east]))
    j_west = sim.add_journey(jps.JourneyDescription([west]))
    for p, g in zip(start, goal, strict=True):
        east_bound = g[0] > ROOM / 2
        sim.add_agent(
            jps.SocialForceModelAgentParameters(
                position=(float(p[0]), float(p[1])),
                orientation=(1.0 if east_bound else -1.0, 0.0),
                journey_id=j_east if east_bound else j_west,
                stage_id=east if east_bound else west,
                desired_speed=SPEED,
                radius=RADIUS,
            )
        )
    return sim.iterate, dt


def measure_once(
    make: Callable[[], tuple[Callable[[], None], float]], sim_seconds: float, warmup_steps: int = 5
) -> tuple[float, float, float]:
    """(simulated s per CPU s, per wall s, dt) of one fresh scene after a warm-up."""
    step, dt = make()
    for _ in range(warmup_steps):
        step()
    cpu, wall = time_run(step, dt, sim_seconds)
    return 1.0 / cpu, 1.0 / wall, dt


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--json", type=Path, help="write the results here")
    parser.add_argument("--sizes", type=int, nargs="+", default=[50, 200, 1000])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--seconds", type=float, default=10.0, help="simulated s per timing")
    args = parser.parse_args(argv)
    if args.json is not None and args.json.exists() and args.json.is_dir():
        parser.error(f"--json {args.json} is a folder")

    sims: dict[str, Callable[[int], tuple[Callable[[], None], float]]] = {
        "project": project_runner,
        "pysocialforce": lambda n: pysocialforce_runner(n, None),
        "pysocialforce_dt005": lambda n: pysocialforce_runner(n, 0.05),
        "jupedsim": lambda n: jupedsim_runner(n, 0.01),
        "jupedsim_dt005": lambda n: jupedsim_runner(n, 0.05),
    }
    # the slow peers get a shorter simulated span (their rate is per simulated second anyway)
    span = {"pysocialforce": 10.0, "pysocialforce_dt005": 0.5, "jupedsim_dt005": 10.0}
    keys = list(sims)
    result: dict = {k: {} for k in keys}
    result |= {"cpu": {k: {} for k in keys}, "agent_steps_per_s": {k: {} for k in keys}}
    result |= {"dt": {}, "repeats": args.repeats}
    samples: dict = {(k, n): ([], []) for k in keys for n in args.sizes}
    failed: set = set()
    # repeats are interleaved (round robin over simulators), so a burst of load on the shared
    # machine hits every simulator alike instead of one of them
    jobs = [(r, name, n) for r in range(args.repeats) for n in args.sizes for name in keys]
    for _, name, n in tqdm(jobs, desc="crowd throughput"):
        if (name, n) in failed:
            continue
        seconds = min(args.seconds, span.get(name, args.seconds))
        if name == "pysocialforce_dt005" and n >= 1000:
            seconds = 0.25
        try:
            cpu, wall, dt = measure_once(lambda name=name, n=n: sims[name](n), seconds)
        except RuntimeError as exc:  # JuPedSim stops when its integration leaves the room
            tqdm.write(f"{name} N={n}: failed ({exc}); recorded as null")
            failed.add((name, n))
            result.setdefault("failures", {})[f"{name}/{n}"] = str(exc)
            continue
        samples[(name, n)][0].append(cpu)
        samples[(name, n)][1].append(wall)
        result["dt"][name] = dt
    for (name, n), (cpu, wall) in samples.items():
        ok = (name, n) not in failed and cpu
        result[name][str(n)] = statistics.median(wall) if ok else None
        result["cpu"][name][str(n)] = statistics.median(cpu) if ok else None
        result["agent_steps_per_s"][name][str(n)] = (
            statistics.median(wall) / result["dt"][name] * n if ok else None
        )
    for peer in ("jupedsim", "pysocialforce"):
        cpu = result["cpu"]
        result[f"cpu_ratio_vs_{peer}"] = {
            str(n): None
            if not cpu[peer][str(n)] or not cpu["project"][str(n)]
            else cpu["project"][str(n)] / cpu[peer][str(n)]
            for n in args.sizes
        }
        result[f"ratio_vs_{peer}"] = {
            str(n): None
            if not result[peer][str(n)] or not result["project"][str(n)]
            else result["project"][str(n)] / result[peer][str(n)]
            for n in args.sizes
        }
    table = Table(title="social-force crowd, 40 x 40 m room: simulated s per wall s (per CPU s)")
    table.add_column("simulator (dt)")
    for n in args.sizes:
        table.add_column(f"N={n}", justify="right")
    for name in keys:
        cells = [
            "failed"
            if result[name][str(n)] is None
            else f"{result[name][str(n)]:.2f} ({result['cpu'][name][str(n)]:.2f})"
            for n in args.sizes
        ]
        table.add_row(f"{name} ({result['dt'].get(name, float('nan')):g} s)", *cells)
    console = Console()
    console.print(table)
    for peer in ("jupedsim", "pysocialforce"):
        r = result[f"cpu_ratio_vs_{peer}"]
        ratios = ", ".join(
            f"N={n}: " + ("n/a" if r[str(n)] is None else f"{r[str(n)]:.1f}x") for n in args.sizes
        )
        console.print(f"project / {peer} (default steps, CPU time): {ratios}")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2))
        console.print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
