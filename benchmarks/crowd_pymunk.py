"""Pymunk's part of the crowd world's substep: how bodies go in, and its broad phase.

* ``writes``: CPU per substep of the throughput benchmark's scene
  (``benchmarks/crowd_throughput.py``) with the bodies' state written into their ``cpBody``
  fields (the world's way) and through Pymunk's setters (``NativeSpace.create(direct=False)``),
  interleaved; the trajectories are bitwise the same (tests/crowdsim/test_chipmunk_native.py).

The world uses Pymunk's default broad phase, the bounding-box tree. Its spatial hash
(``Space.use_spatial_hash``) finds the same contacts faster among many equal discs, but in
another order, and Pymunk's Gauss-Seidel contact solver depends on that order. The next two
measure both sides, switching the world's space to the hash after construction (the world has
no such setting):

* ``hash``: CPU per substep of the benchmark's scene, tree and hash interleaved, and how far
  the hash's positions after ``--seconds`` are from the tree's, beside the same distance for
  the tree run from one start moved by 1e-12 m (the crowd's own sensitivity to a rounding
  error);
* ``jam``: the 150-pedestrian wall push of ``tests/crowdsim/test_world.py`` (8 x 8 m room,
  everyone pushing east for 10 s) from ``--starts`` starts (the test's, then moved by up to
  1e-6 m), the closest pair during the push and at its end, per broad phase.

    python -m benchmarks.crowd_pymunk writes --sizes 100 1000 4000 --seconds 10 --repeats 3
    python -m benchmarks.crowd_pymunk hash --sizes 100 1000 4000 --seconds 10 --repeats 3
    python -m benchmarks.crowd_pymunk jam --starts 6
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from benchmarks import crowd_throughput as ct
from crowdsim import world as world_module
from crowdsim._chipmunk_native import NativeSpace
from crowdsim.pedestrians import CrowdState, make_model
from crowdsim.pedestrians.base import Clock, Drive, PedestrianModel, Surroundings
from crowdsim.world import Obstacles, World

HASH_CELL = 1.0  # m: two disc diameters (0.5 to 2 m ran within 10 % of each other)
HASH_CELLS_PER_SHAPE = 5  # table size (2 to 10 ran as fast)


def use_hash(world: World) -> None:
    """Switch the world's space to Pymunk's spatial hash (before its first substep)."""
    world.space.use_spatial_hash(HASH_CELL, HASH_CELLS_PER_SHAPE * len(world.space.shapes))


def benchmark_world(n: int, model: str, broadphase: str, nudge: float = 0.0) -> World:
    side = ct.room_side(n)
    start, goal = ct.scene(n, side=side)
    start[0, 0] += nudge
    world = World(
        CrowdState.create(start, goal, radius=ct.RADIUS, speed=ct.SPEED),
        make_model(model),
        Obstacles.box(0, 0, side, side),
        n_robots=0,
    )
    if broadphase == "hash":
        use_hash(world)
    world.reset(np.random.default_rng(0))
    return world


def run_span(world: World, seconds: float) -> float:
    """CPU s per substep over ``seconds`` (after 5 warm-up substeps, as the benchmark)."""
    none = np.zeros((0, 4))
    for _ in range(5):
        world.substep(none)
    steps = int(round(seconds / world.config.substep))
    c0 = time.process_time()
    for k in range(steps):
        world.substep(none)
        if k % world.config.substeps == world.config.substeps - 1:
            world.begin_step()  # as the env: the contact record is per env step
    return (time.process_time() - c0) / steps


def _gap(end: dict, name: str) -> str:
    """Max, median and share above 1 cm of the distance of ``name``'s end positions to the
    tree's."""
    d = np.linalg.norm(end[name][0] - end["tree"][0], axis=1)
    return f"{d.max():.2g} m, {np.median(d):.2g} m, {np.mean(d > 0.01):.0%}"


def writes(args: argparse.Namespace) -> None:
    create = NativeSpace.create
    print("| N | setters, CPU us / substep | direct writes | setters / direct |")
    print("|---|---|---|---|")
    try:
        for n in args.sizes:
            cpu = {False: [], True: []}
            for _ in range(args.repeats):
                for direct in (False, True):
                    world_module.NativeSpace.create = staticmethod(  # type: ignore[method-assign]
                        lambda space, k, d=direct: create(space, k, direct=d)
                    )
                    world = benchmark_world(n, args.model, "tree")
                    cpu[direct].append(run_span(world, args.seconds))
                    assert world._native.direct is direct
            setters, direct = np.median(cpu[False]) * 1e6, np.median(cpu[True]) * 1e6
            print(f"| {n} | {setters:.1f} | {direct:.1f} | {setters / direct:.3f}x |", flush=True)
    finally:
        world_module.NativeSpace.create = create  # type: ignore[method-assign]


def speed(args: argparse.Namespace) -> None:
    print("| N | tree CPU us/substep | hash | tree / hash | hash vs tree: max, median, share"
          " > 1 cm | tree nudged 1e-12 m vs tree | mean speed tree, hash, nudged (m/s) |")
    print("|---|---|---|---|---|---|---|")
    for n in args.sizes:
        cpu = {"tree": [], "hash": []}
        end = {}
        for _ in range(args.repeats):
            for bp in ("tree", "hash"):
                world = benchmark_world(n, args.model, bp)
                cpu[bp].append(run_span(world, args.seconds))
                end[bp] = world.crowd.position.copy(), world.crowd.velocity.copy()
        world = benchmark_world(n, args.model, "tree", nudge=1e-12)
        run_span(world, args.seconds)
        end["nudged"] = world.crowd.position.copy(), world.crowd.velocity.copy()

        tree, hashed = np.median(cpu["tree"]) * 1e6, np.median(cpu["hash"]) * 1e6
        speeds = ", ".join(f"{np.linalg.norm(end[k][1], axis=1).mean():.3f}"
                           for k in ("tree", "hash", "nudged"))  # fmt: skip
        print(f"| {n} | {tree:.1f} | {hashed:.1f} | {tree / hashed:.2f}x | {_gap(end, 'hash')} | "
              f"{_gap(end, 'nudged')} | {speeds} |", flush=True)  # fmt: skip


class Push(PedestrianModel):
    """Straight at the goal at 1.5 m/s whatever is in the way (tests/crowdsim/test_world.py's
    pushing crowd)."""

    def drive(self, crowd: CrowdState, surroundings: Surroundings, clock: Clock) -> Drive:
        d = crowd.goal - crowd.position
        n = np.linalg.norm(d, axis=1, keepdims=True)
        return Drive.reactive(crowd, 1.5 * d / np.maximum(n, 1e-9))


def closest(p: np.ndarray) -> float:
    d = np.linalg.norm(p[:, None] - p[None], axis=-1) + np.eye(len(p)) * 9.0
    return float(d.min())


def jam(args: argparse.Namespace) -> None:
    side = int(np.ceil(np.sqrt(150)))
    g = np.stack(np.meshgrid(np.arange(side), np.arange(side)), -1).reshape(-1, 2)[:150]
    start0 = g * 0.6 + 0.6  # the test's grid
    print("| broad phase | closest pair during the push (m), per start | at the end | mean "
          "during, end |")
    print("|---|---|---|---|")
    for bp in ("tree", "hash"):
        during, ends = [], []
        for s in range(args.starts):
            start = start0 + np.random.default_rng(s).uniform(-1e-6, 1e-6, (150, 2)) * (s > 0)
            crowd = CrowdState.create(start, np.tile([28.0, 4.0], (150, 1)))
            world = World(crowd, Push(), Obstacles.box(0, 0, 8, 8), n_robots=0)
            if bp == "hash":
                use_hash(world)
            world.reset(np.random.default_rng(0))
            low = np.inf
            for _ in range(25 * world.config.substeps):
                world.substep(np.zeros((0, 4)))
                low = min(low, closest(world.crowd.position))
            p = world.crowd.position
            assert (p > 0.0).all() and (p < 8.0).all()  # nobody crossed a wall
            during.append(low)
            ends.append(closest(p))
        means = f"{np.mean(during):.3f}, {np.mean(ends):.3f}"
        print(f"| {bp} | {' '.join(f'{x:.3f}' for x in during)} | "
              f"{' '.join(f'{x:.3f}' for x in ends)} | {means} |", flush=True)  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="what", required=True)
    for name in ("writes", "hash"):
        s = sub.add_parser(name)
        s.add_argument("--sizes", type=int, nargs="+", default=[100, 1000, 4000])
        s.add_argument("--model", default="social_force", choices=("social_force", "orca"))
        s.add_argument("--seconds", type=float, default=10.0, help="simulated s per run")
        s.add_argument("--repeats", type=int, default=1, help="interleaved timings")
    j = sub.add_parser("jam")
    j.add_argument("--starts", type=int, default=6)
    args = parser.parse_args(argv)
    {"writes": writes, "hash": speed, "jam": jam}[args.what](args)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
