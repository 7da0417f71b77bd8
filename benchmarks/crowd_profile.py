"""Where a crowd substep's time goes: a py-spy profile of the world, summarised by stage.

``run`` drives the throughput benchmark's scene (social force, 40 x 40 m room) for a span of
wall time, or with ``--env`` the default env (12 pedestrians, one Digit on the ``lip``
backend); record it with py-spy's native sampling, then ``summarize`` the raw samples of the
timed loop into stages:

    py-spy record --native --rate 250 --format raw -o prof.txt -- \\
        python -m benchmarks.crowd_profile run --n 1000 --seconds 8
    python -m benchmarks.crowd_profile summarize prof.txt [--n 1000]

Stages (by the innermost frame py-spy names): the Pymunk step (``cpSpaceStep`` and below),
body state in and out (``cpSpaceEachBody``: Pymunk's batch iterators), the contact list
(``cpSpaceEachCachedArbiter``), the world's numba kernel (packing, read-back, wall check,
contact mapping: samples in ``advance_bodies`` outside Chipmunk), the model's numba kernel
(``velocities_ahead``: neighbour grid and forces; ``--n`` splits off the grid by timing
``build_grid`` alone on the same crowd), the fluctuation draws, the geometric robot contacts and
the Python between them; with ``--env`` also the robot backend and the observation.
"""

from __future__ import annotations

import argparse
import collections
import time
from pathlib import Path

import numpy as np

from benchmarks.crowd_throughput import ROOM, project_runner, scene

LOOP_MARK = "crowd_profile.py"  # frames of the timed loop (see _timed_loop)

# (stage, test on the stack's frame names): the first match from the innermost frame wins
STAGES = [
    ("Pymunk step (cpSpaceStep)", ("cpSpaceStep",)),
    ("body state in/out (batch iterators)", ("cpSpaceEachBody",)),
    ("contact list (arbiters)", ("cpSpaceEachCachedArbiter",)),
    ("fluctuation draws (numpy Generator)", ("standard_normal",)),
    ("world kernel (pack, read back, walls, contacts)", ("advance_bodies",)),
    ("model kernel (neighbour grid + forces)", ("velocities_ahead", "velocities (")),
    ("robot contacts, leave at goal", ("_check_robot_contacts", "leave_at_goal")),
    ("observation (env)", ("_observe", "observation", "gather_neighbours", "_push_history")),
    ("robot backend: MPC, LIP (env)", ("robot_backends.py", "robot/")),
    ("world Python glue", ("world.py",)),
    ("env Python glue", ("env.py",)),
]


def _timed_loop(step, seconds: float) -> int:
    t0 = time.perf_counter()
    count = 0
    while time.perf_counter() - t0 < seconds:
        step()
        count += 1
    return count


def run(args: argparse.Namespace) -> None:
    if args.env:
        import crowdsim

        env = crowdsim.parallel_env()
        obs = {}

        def step() -> None:
            nonlocal obs
            if not env.agents:
                obs, _ = env.reset(seed=int(time.perf_counter() * 1e3) % 1000)
            goal = obs["digit_0"]["goal"]
            path = np.linspace(0.4, 3.2, 8)[:, None] * goal / max(np.linalg.norm(goal), 1e-9)
            obs, *_ = env.step({"digit_0": path.astype(np.float32)})

        obs, _ = env.reset(seed=0)
        for _ in range(10):  # warm up (numba, OSQP)
            step()
        count = _timed_loop(step, args.seconds)
        print(f"{count} env steps in {args.seconds} s")
        return
    step, dt = project_runner(args.n, args.model, 0.05, ROOM)
    for _ in range(5):
        step()
    count = _timed_loop(step, args.seconds)
    print(f"N={args.n}: {count} substeps in {args.seconds} s: {args.seconds / count * 1e6:.1f} us")


def grid_share(n: int, substeps: int = 40) -> float:
    """Fraction of the social-force kernel's time spent building the neighbour grid, on the
    benchmark's crowd after ``substeps``."""
    from crowdsim.pedestrians import CrowdState, SocialForce
    from crowdsim.pedestrians._grid import build_grid
    from crowdsim.world import Obstacles, World

    start, goal = scene(n)
    world = World(CrowdState.create(start, goal), SocialForce(), Obstacles.box(0, 0, ROOM, ROOM),
                  n_robots=0)  # fmt: skip
    world.reset(np.random.default_rng(0))
    for _ in range(substeps):
        world.substep(np.zeros((0, 4)))
    crowd = world.crowd
    sources = np.ascontiguousarray(np.concatenate([crowd.position, crowd.velocity], 1))
    out = np.zeros((n, 2))
    agents = np.zeros((0, 5))

    def best(f, reps: int = 7) -> float:
        f()
        k = max(3, 20000 // n)
        return min(_time(f, k) for _ in range(reps))

    t_grid = best(lambda: build_grid(sources, crowd.active, 2.0))
    t_all = best(lambda: world.model.velocities_ahead(crowd, agents, world._segments4, 0.05, out))
    return t_grid / t_all


def _time(f, k: int) -> float:
    t0 = time.perf_counter()
    for _ in range(k):
        f()
    return (time.perf_counter() - t0) / k


def summarize(args: argparse.Namespace) -> None:
    counts: collections.Counter = collections.Counter()
    total = 0
    for line in Path(args.raw).read_text().splitlines():
        stack, _, num = line.rpartition(" ")
        if LOOP_MARK not in stack or "_timed_loop" not in stack:
            continue
        frames = stack.split(";")
        loop = max(i for i, f in enumerate(frames) if "_timed_loop" in f)
        inner = frames[loop + 1 :][::-1]  # innermost first
        stage = next(
            (name for f in inner for name, keys in STAGES if any(k in f for k in keys)),
            "other",
        )
        counts[stage] += int(num)
        total += int(num)
    if args.n:
        share = grid_share(args.n)
        model = "model kernel (neighbour grid + forces)"
        if counts[model]:
            grid = int(round(counts[model] * share))
            counts["model: neighbour grid (build_grid)"] = grid
            counts["model: forces"] = counts.pop(model) - grid
    print(f"{total} samples in the timed loop")
    for stage, c in counts.most_common():
        print(f"| {stage} | {100.0 * c / max(total, 1):.1f} % |")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="the loop to record")
    r.add_argument("--n", type=int, default=1000)
    r.add_argument("--model", default="social_force")
    r.add_argument("--seconds", type=float, default=8.0, help="wall seconds of the timed loop")
    r.add_argument("--env", action="store_true", help="the env's step (lip, 12 pedestrians)")
    s = sub.add_parser("summarize", help="stage shares of a py-spy raw profile")
    s.add_argument("raw", type=Path)
    s.add_argument("--n", type=int, help="split the model's grid share off (time it alone)")
    args = parser.parse_args(argv)
    if args.command == "run":
        run(args)
    else:
        if not args.raw.is_file():
            parser.error(f"{args.raw}: no such file")
        summarize(args)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
