"""Crowd throughput: pedestrians in a 40 x 40 m walled room, this project vs JuPedSim (and
PySocialForce), at the same time step.

The scene: N pedestrians (default N = 10, 100, 1000, 4000) in two bands at the west and east
ends of a walled room (40 x 40 m; ``--room matched`` scales its side as 40 sqrt(N / 1000) m so
every N has the density of N = 1000), each walking to the opposite wall (bidirectional
counter-flow through the whole room), preferred speed 1.34 m/s, radius 0.25 m. The bands are
11 m deep and widen (up to the middle of the room) where a jittered grid at 0.6 m spacing would
not fit, so discs never overlap at the start (at N = 4000 in the 40 m room: 2.8 per m^2). The
same start positions and goals go to

* ``project_sf`` / ``project_orca``: :class:`crowdsim.world.World` with the Helbing-Molnar
  social force model or ORCA (numba) and Pymunk contacts, at the env's substep 0.05 s, and
  ``*_dt001`` at 0.01 s (JuPedSim's default step);
* ``jupedsim_sf`` (its SocialForceModel) and ``jupedsim_csm`` (its collision-free speed model,
  the collision-free peer of ORCA), at their default step 0.01 s and ``*_dt005`` at 0.05 s;
* ``pysocialforce`` (the extended social force of Moussaid et al., groups off) at its default
  step (1.0 s); ``--slow-peers`` adds it at 0.05 s (hundreds of times slower than real time).

Each is timed over a fixed span of simulated time after a warm-up (numba compilation and
set-up excluded), ``--repeats`` times, interleaved round robin so that load bursts on a shared
machine hit all simulators alike; the medians are reported as simulated seconds per wall-clock
second and per second of this process's CPU time, and agent-steps per second. Everything runs
in one thread (numpy/numba thread pools pinned to one thread).

    python -m benchmarks.crowd_throughput --json OUT [--sizes 10 100 1000 4000] [--repeats 3]
    python -m benchmarks.crowd_throughput --env --json OUT   # the env's step, lip backend

Keys of OUT: ``rate`` and ``cpu`` (simulator -> N -> simulated s per wall / CPU s),
``agent_steps_per_s``, ``dt``, ``same_step`` (project / JuPedSim at one step, wall clock: sf at
0.05 and 0.01 s, orca vs csm at 0.05 and 0.01 s), ``default_step`` (project at 0.05 s / each
peer at its default step), ``cost_per_ped_us`` (wall microseconds per pedestrian per simulated
second, project_sf) and ``per_ped_growth`` (that cost at the largest N over N = 1000); a run
that fails (JuPedSim stops when an agent leaves the room) is ``null`` with its message under
``failures``. ``--env``: ``env`` (ms per env step and in the world's substeps, medians).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import functools  # noqa: E402
import json  # noqa: E402
import logging  # noqa: E402
import math  # noqa: E402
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
SPACING = 0.6  # m, the densest start grid (discs 0.5 m across, jitter 0.05 m)

Runner = Callable[[], tuple[Callable[[], None], float]]


def room_side(n: int, room: str = "fixed") -> float:
    """The room's side: 40 m, or 40 sqrt(N / 1000) m at the density of N = 1000."""
    return ROOM if room == "fixed" else ROOM * math.sqrt(n / 1000.0)


def scene(n: int, seed: int = 0, side: float = ROOM) -> tuple[np.ndarray, np.ndarray]:
    """Start positions (n, 2) on a jittered grid in the two end bands, goals at the far wall."""
    rng = np.random.default_rng(seed)
    half = n - n // 2
    pts = []
    for count, west in ((half, True), (n - half, False)):
        depth = 11.0 * side / ROOM
        depth = min(max(depth, SPACING**2 * count / (side - 2.0)), side / 2 - 1.35)
        x0, x1 = (1.0, 1.0 + depth) if west else (side - 1.0 - depth, side - 1.0)
        cols = max(1, int(np.ceil(np.sqrt(count * (x1 - x0) / (side - 2.0)))))
        rows = int(np.ceil(count / cols))
        xs = np.linspace(x0, x1, cols)
        ys = np.linspace(1.0, side - 1.0, rows)
        g = np.stack(np.meshgrid(xs, ys), -1).reshape(-1, 2)[:count]
        pts.append(g + rng.uniform(-0.05, 0.05, g.shape))
    start = np.concatenate(pts)
    goal = start.copy()
    goal[:half, 0] = side - 0.8
    goal[half:, 0] = 0.8
    return start, goal


def time_run(
    step: Callable[[], None], dt: float, sim_seconds: float, min_steps: int = 3
) -> tuple[float, float]:
    """(CPU, wall) seconds per simulated second of ``step`` (advancing dt each call)."""
    steps = max(min_steps, int(round(sim_seconds / dt)))
    c0, t0 = time.process_time(), time.perf_counter()
    for _ in range(steps):
        step()
    span = steps * dt
    return (time.process_time() - c0) / span, (time.perf_counter() - t0) / span


# --- this project --------------------------------------------------------------------------
def project_runner(n: int, model: str, dt: float, side: float) -> tuple[Callable[[], None], float]:
    from crowdsim.pedestrians import CrowdState, make_model
    from crowdsim.world import Obstacles, World, WorldConfig

    start, goal = scene(n, side=side)
    world = World(
        CrowdState.create(start, goal, radius=RADIUS, speed=SPEED),
        make_model(model),
        Obstacles.box(0, 0, side, side),
        n_robots=0,
        config=WorldConfig(substep=dt),
    )
    world.reset(np.random.default_rng(0))
    # a C-level partial, as JuPedSim's bound ``iterate`` (a lambda adds a Python frame)
    return functools.partial(world.substep, np.zeros((0, 4))), world.config.substep


# --- PySocialForce -------------------------------------------------------------------------
def pysocialforce_runner(n: int, dt: float | None, side: float) -> tuple[Callable[[], None], float]:
    logging.disable(logging.INFO)  # PySocialForce logs at DEBUG on the root logger
    import pysocialforce as psf

    start, goal = scene(n, side=side)
    state = np.concatenate([start, np.zeros((n, 2)), goal, np.full((n, 1), 0.5)], axis=1)
    walls = [[0, side, 0, 0], [side, side, 0, side], [0, side, side, side], [0, 0, 0, side]]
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
    return (lambda: sim.step(1)), step_width


# --- JuPedSim ------------------------------------------------------------------------------
def jupedsim_runner(n: int, model: str, dt: float, side: float) -> tuple[Callable[[], None], float]:
    import jupedsim as jps

    start, goal = scene(n, side=side)
    room = [(0.0, 0.0), (side, 0.0), (side, side), (0.0, side)]
    peer = jps.SocialForceModel() if model == "sf" else jps.CollisionFreeSpeedModel()
    sim = jps.Simulation(model=peer, geometry=room, dt=dt)
    east = sim.add_exit_stage([(side - 1.0, 0.5), (side - 0.5, 0.5), (side - 0.5, side - 0.5),
                               (side - 1.0, side - 0.5)])  # fmt: skip
    west = sim.add_exit_stage([(0.5, 0.5), (1.0, 0.5), (1.0, side - 0.5), (0.5, side - 0.5)])
    j_east = sim.add_journey(jps.JourneyDescription([east]))
    j_west = sim.add_journey(jps.JourneyDescription([west]))
    for p, g in zip(start, goal, strict=True):
        east_bound = g[0] > side / 2
        where = {
            "position": (float(p[0]), float(p[1])),
            "journey_id": j_east if east_bound else j_west,
            "stage_id": east if east_bound else west,
            "desired_speed": SPEED,
            "radius": RADIUS,
        }
        if model == "sf":
            params = jps.SocialForceModelAgentParameters(
                orientation=(1.0 if east_bound else -1.0, 0.0), **where
            )
        else:
            params = jps.CollisionFreeSpeedModelAgentParameters(**where)
        sim.add_agent(params)
    return sim.iterate, dt


def simulators(side_of: Callable[[int], float], slow: bool) -> dict[str, Callable[[int], Runner]]:
    """Name -> (N -> runner factory) of every simulator in the comparison."""
    sims: dict[str, Callable[[int], Runner]] = {}
    for model in ("sf", "orca"):
        name = "social_force" if model == "sf" else "orca"
        for suffix, dt in (("", 0.05), ("_dt001", 0.01)):
            sims[f"project_{model}{suffix}"] = lambda n, m=name, dt=dt: (
                lambda: project_runner(n, m, dt, side_of(n))
            )
    for model in ("sf", "csm"):
        for suffix, dt in (("", 0.01), ("_dt005", 0.05)):
            sims[f"jupedsim_{model}{suffix}"] = lambda n, m=model, dt=dt: (
                lambda: jupedsim_runner(n, m, dt, side_of(n))
            )
    sims["pysocialforce"] = lambda n: lambda: pysocialforce_runner(n, None, side_of(n))
    if slow:
        sims["pysocialforce_dt005"] = lambda n: lambda: pysocialforce_runner(n, 0.05, side_of(n))
    return sims


def span_of(name: str, n: int, seconds: float) -> float:
    """Simulated seconds per timing: shorter for the slow peers (rates are per second)."""
    if name == "pysocialforce_dt005":
        return min(seconds, 0.5 if n < 1000 else 0.15)
    if name == "pysocialforce":  # 1 s steps, all pairs: about 10 wall s a step at N = 4000
        return min(seconds, 10.0 if n < 4000 else 1.0)
    return seconds


def measure_once(make: Runner, sim_seconds: float, warmup_steps: int = 5) -> tuple[float, ...]:
    """(simulated s per CPU s, per wall s, dt) of one fresh scene after a warm-up (a step
    of dt >= 1 s warms up once and is timed over at least one step)."""
    step, dt = make()
    for _ in range(warmup_steps if dt < 1.0 else 1):
        step()
    cpu, wall = time_run(step, dt, sim_seconds, min_steps=3 if dt < 1.0 else 1)
    return 1.0 / cpu, 1.0 / wall, dt


SAME_STEP = {
    "sf_dt0.05": ("project_sf", "jupedsim_sf_dt005"),
    "sf_dt0.01": ("project_sf_dt001", "jupedsim_sf"),
    "orca_vs_csm_dt0.05": ("project_orca", "jupedsim_csm_dt005"),
    "orca_vs_csm_dt0.01": ("project_orca_dt001", "jupedsim_csm"),
}
DEFAULT_STEP = {
    "vs_jupedsim_sf": ("project_sf", "jupedsim_sf"),
    "vs_pysocialforce": ("project_sf", "pysocialforce"),
}


def _ratios(rate: dict, pairs: dict, sizes: list[int]) -> dict:
    out = {}
    for key, (ours, peer) in pairs.items():
        if ours not in rate or peer not in rate:
            continue
        out[key] = {
            str(n): None
            if not rate[ours].get(str(n)) or not rate[peer].get(str(n))
            else rate[ours][str(n)] / rate[peer][str(n)]
            for n in sizes
        }
    return out


def run_throughput(args: argparse.Namespace, console: Console) -> dict:
    sims = simulators(lambda n: room_side(n, args.room), args.slow_peers)
    if args.only:
        sims = {k: v for k, v in sims.items() if k in args.only}
    keys = list(sims)
    result: dict = {"rate": {k: {} for k in keys}, "cpu": {k: {} for k in keys}}
    result |= {"agent_steps_per_s": {k: {} for k in keys}, "dt": {}, "repeats": args.repeats}
    result |= {"room": {str(n): room_side(n, args.room) for n in args.sizes}}
    samples: dict = {(k, n): ([], []) for k in keys for n in args.sizes}
    failed: set = set()
    # repeats interleaved (round robin over simulators), so a burst of load on the shared
    # machine hits every simulator alike instead of one of them
    jobs = [(r, name, n) for r in range(args.repeats) for n in args.sizes for name in keys]
    for _, name, n in tqdm(jobs, desc="crowd throughput"):
        if (name, n) in failed:
            continue
        try:
            cpu, wall, dt = measure_once(sims[name](n), span_of(name, n, args.seconds))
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
        result["rate"][name][str(n)] = statistics.median(wall) if ok else None
        result["cpu"][name][str(n)] = statistics.median(cpu) if ok else None
        result["agent_steps_per_s"][name][str(n)] = (
            statistics.median(wall) / result["dt"][name] * n if ok else None
        )
    result["same_step"] = _ratios(result["rate"], SAME_STEP, args.sizes)
    result["default_step"] = _ratios(result["rate"], DEFAULT_STEP, args.sizes)
    if "project_sf" in result["rate"]:
        rate = result["rate"]["project_sf"]
        cost = {str(n): 1e6 / (rate[str(n)] * n) for n in args.sizes if rate.get(str(n))}
        result["cost_per_ped_us"] = cost
        if "1000" in cost and max(args.sizes) > 1000 and str(max(args.sizes)) in cost:
            result["per_ped_growth"] = cost[str(max(args.sizes))] / cost["1000"]

    table = Table(title=f"crowd in a walled room ({args.room}): simulated s per wall s (per CPU s)")
    table.add_column("simulator (dt)")
    for n in args.sizes:
        table.add_column(f"N={n}", justify="right")
    for name in keys:
        cells = [
            "failed"
            if result["rate"][name][str(n)] is None
            else f"{result['rate'][name][str(n)]:.2f} ({result['cpu'][name][str(n)]:.2f})"
            for n in args.sizes
        ]
        table.add_row(f"{name} ({result['dt'].get(name, float('nan')):g} s)", *cells)
    console.print(table)
    for title in ("same_step", "default_step"):
        ratios = result[title]
        for key, r in ratios.items():
            cells = ", ".join(
                f"N={n}: " + ("n/a" if r[str(n)] is None else f"{r[str(n)]:.2f}x")
                for n in args.sizes
            )
            console.print(f"project / peer, {title.replace('_', ' ')}, {key} (wall): {cells}")
    if "per_ped_growth" in result:
        console.print(
            f"project_sf cost per pedestrian, N={max(args.sizes)} over N=1000: "
            f"{result['per_ped_growth']:.2f}x"
        )
    return result


# --- the env's step ------------------------------------------------------------------------
def run_env(args: argparse.Namespace, console: Console) -> dict:
    """ms per ``CrowdEnv.step`` (default env: crossing, 12 social-force pedestrians, one Digit
    on the ``lip`` backend) and the part spent in the world's substeps, medians over steps."""
    import crowdsim
    from crowdsim.world import World

    env = crowdsim.parallel_env()
    world_time = [0.0]
    original = World.substep

    def timed_substep(self, robot_next):  # the world's share of the step
        t0 = time.perf_counter()
        original(self, robot_next)
        world_time[0] += time.perf_counter() - t0

    World.substep = timed_substep
    steps, world = [], []
    try:
        for episode in range(args.episodes + 1):  # the first episode warms up (numba, OSQP)
            obs, _ = env.reset(seed=episode)
            for _ in range(40):
                goal = obs["digit_0"]["goal"]
                path = np.linspace(0.4, 3.2, 8)[:, None] * goal / max(np.linalg.norm(goal), 1e-9)
                world_time[0] = 0.0
                t0 = time.perf_counter()
                obs, *_ = env.step({"digit_0": path.astype(np.float32)})
                if episode:
                    steps.append(time.perf_counter() - t0)
                    world.append(world_time[0])
                if not env.agents:
                    break
    finally:
        World.substep = original
    result = {
        "env": {
            "ms_per_step": 1e3 * statistics.median(steps),
            "world_ms_per_step": 1e3 * statistics.median(world),
            "steps": len(steps),
            "crowdsim": str(Path(crowdsim.__file__).parent),
        }
    }
    e = result["env"]
    console.print(
        f"env step (lip, 12 pedestrians): {e['ms_per_step']:.2f} ms, world substeps "
        f"{e['world_ms_per_step']:.2f} ms (median of {e['steps']} steps; {e['crowdsim']})"
    )
    return result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--json", type=Path, help="write the results here")
    parser.add_argument("--sizes", type=int, nargs="+", default=[10, 100, 1000, 4000])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--seconds", type=float, default=5.0, help="simulated s per timing")
    parser.add_argument("--room", choices=("fixed", "matched"), default="fixed")
    parser.add_argument("--only", nargs="+", help="run only these simulators")
    parser.add_argument("--slow-peers", action="store_true", help="PySocialForce at 0.05 s too")
    parser.add_argument("--env", action="store_true", help="time the env's step instead")
    parser.add_argument("--episodes", type=int, default=5, help="--env: timed episodes")
    args = parser.parse_args(argv)
    if args.json is not None and args.json.exists() and args.json.is_dir():
        parser.error(f"--json {args.json} is a folder")
    if any(n < 2 for n in args.sizes):
        parser.error("--sizes: at least 2 pedestrians (one per band)")
    console = Console()
    result = run_env(args, console) if args.env else run_throughput(args, console)
    result["uptime"] = os.getloadavg()
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2))
        console.print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
