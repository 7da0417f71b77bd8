"""Where a crowd substep's time goes: a py-spy profile of the world, summarised by stage.

``run`` drives the throughput benchmark's scene (social force, 40 x 40 m room) for a span of
wall time, or with ``--env`` the default env (12 pedestrians, one Digit on the ``lip``
backend); record it with py-spy's native sampling, then ``summarize`` the raw samples of the
timed loop into stages:

    py-spy record --native --rate 250 --format raw -o prof.txt -- \\
        python -m benchmarks.crowd_profile run --n 1000 --seconds 8
    python -m benchmarks.crowd_profile summarize prof.txt [--n 1000]

and, for the split inside the compiled code (self time by shared object and symbol; py-spy
cannot unwind numba's frames, perf needs no unwinding):

    perf record -F 999 -D 8000 -o perf.data -- \
        python -m benchmarks.crowd_profile run --n 1000 --seconds 12
    perf report -i perf.data --sort dso,sym --stdio > perf.txt
    python -m benchmarks.crowd_profile summarize perf.txt --perf

Stages (the first of the list below that any frame of a sample names): the world's numba kernel
(``advance_bodies``: bodies in and out through Pymunk's batch iterators, ``cpSpaceStep``, wall
check, contact list), the model's numba kernel (``velocities_ahead``: neighbour grid and
forces), the fluctuation draws, the geometric robot contacts and the Python between them; with
``--env`` also the robot backend and the observation. ``--n`` splits the kernels by timing
their parts alone on the same crowd: ``build_grid`` (the neighbour search) and the Pymunk step
(``Space.step`` on a copy of the world's space).
"""

from __future__ import annotations

import argparse
import collections
import time
from pathlib import Path

import numpy as np

from benchmarks.crowd_throughput import ROOM, project_runner, scene

LOOP_MARK = "crowd_profile.py"  # frames of the timed loop (see _timed_loop)

# (stage, test on the stack's frame names): the first stage any frame of a sample matches
# (py-spy cannot unwind numba's frames reliably, so Chipmunk's functions called from the world
# kernel are not told apart by their frames: ``--n`` times the Pymunk step alone instead)
STAGES = [
    ("fluctuation draws (numpy Generator)", ("standard_normal", "kernel_inputs")),
    # the fused substep (social force, ORCA): model, Pymunk step and contacts in one call
    ("world kernel (Pymunk step, bodies in/out, walls, contacts)",
     ("advance_bodies", "substep_social_force", "substep_orca")),
    ("model kernel (neighbour grid + forces)", ("velocities_ahead", "velocities (")),
    ("robot contacts, leave at goal", ("_check_robot_contacts", "leave_at_goal")),
    ("observation (env)", ("_observe", "observation", "gather_neighbours", "_push_history")),
    ("robot backend: MPC, LIP (env)", ("robot_backends.py", "low_levels.py", "robot/")),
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


def shares(n: int, substeps: int = 40) -> tuple[float, float]:
    """(neighbour grid / social-force kernel, Pymunk step / world kernel) times on the
    benchmark's crowd after ``substeps``."""
    import copy

    from crowdsim import _world_step
    from crowdsim.pedestrians import CrowdState, SocialForce
    from crowdsim.pedestrians.social_force import build_grid  # the grid it uses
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
    kernel, step = [], []
    fused = world._fused  # the fused substep (model included) or None
    advance = _world_step.advance_bodies
    for _ in range(7):
        twin = copy.deepcopy(world.space)  # the same bodies and contacts, stepped alone
        twin.step(0.05)  # warm (a fresh copy's first step runs on cold caches)
        t0 = time.perf_counter()
        twin.step(0.05)
        step.append(time.perf_counter() - t0)
        if fused is not None:
            world._fused = _timed(fused, kernel)
        else:
            _world_step.advance_bodies = _timed(advance, kernel)
        world.substep(np.zeros((0, 4)))
        world._fused = fused
        _world_step.advance_bodies = advance
    if fused is not None:  # the kernel holds the model too: the Pymunk share of all of it
        return t_grid / t_all * (t_all / min(kernel)), min(step) / min(kernel)
    return t_grid / t_all, min(step) / min(kernel)


def _timed(f, out: list):
    def call(*args):
        t0 = time.perf_counter()
        result = f(*args)
        out.append(time.perf_counter() - t0)
        return result

    return call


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
        inner = frames[loop + 1 :]
        stage = next(
            (name for name, keys in STAGES if any(k in f for f in inner for k in keys)),
            "other",
        )
        counts[stage] += int(num)
        total += int(num)
    if args.n:
        grid, pymunk = shares(args.n)
        for stage, part, rest, share in (
            ("model kernel (neighbour grid + forces)", "model: neighbour grid (build_grid)",
             "model: forces", grid),
            ("world kernel (Pymunk step, bodies in/out, walls, contacts)",
             "world: Pymunk step (Space.step)", "world: bodies in/out, walls, contacts", pymunk),
        ):  # fmt: skip
            if counts[stage]:
                k = int(round(counts[stage] * min(share, 1.0)))
                counts[part] = k
                counts[rest] = counts.pop(stage) - k
    print(f"{total} samples in the timed loop")
    for stage, c in counts.most_common():
        print(f"| {stage} | {100.0 * c / max(total, 1):.1f} % |")


# perf's self time by shared object and symbol (``perf report --sort dso,sym``)
_BODIES = (
    "pmSpaceBody",
    "pmFloatArray",
    "cpBodySetPosition",
    "cpBodySetVelocity",
    "cpBodySetForce",
    "cpBodyGetPosition",
    "cpBodyGetVelocity",
    "cpSpaceEachBody",
)
_CONTACTS = ("pmSpaceArbiter", "pmIntArray", "cpArbiterGetBodies", "cpSpaceEachCachedArbiter")


def perf_stage(dso: str, sym: str) -> str:
    """The stage of one line of ``perf report --sort dso,sym``."""
    if "_chipmunk" in dso:
        if any(k in sym for k in _BODIES):
            return "Pymunk: bodies in/out (batch iterators)"
        if any(k in sym for k in _CONTACTS):
            return "Pymunk: contact list (arbiters)"
        return "Pymunk: step (cpSpaceStep)"
    if "[JIT]" in dso or "libm." in dso or "_helperlib" in dso:
        return "numba kernels (model forces + grid, world packing, walls, contacts)"
    if "_nrt_python" in dso:
        return "numba runtime (arrays allocated in kernels, results boxed)"
    if "_generator" in dso or "_pcg64" in dso:
        return "fluctuation draws (numpy Generator)"
    if "libpython" in dso or "_multiarray" in dso or "_dispatcher" in dso or "libc." in dso:
        return "Python, numpy and numba call glue"
    if "osqp" in dso or "daqp" in dso:
        return "QP solver (env's MPC)"
    if "kernel" in dso:
        return "operating system"
    return "other"


def summarize_perf(args: argparse.Namespace) -> None:
    counts: collections.Counter = collections.Counter()
    for line in Path(args.raw).read_text().splitlines():
        parts = line.split()
        if len(parts) < 4 or not parts[0].endswith("%") or line.lstrip().startswith("#"):
            continue
        share = float(parts[0].rstrip("%"))
        dso = parts[1] if parts[1] != "[JIT]" else "[JIT]"
        sym = parts[-1]
        counts[perf_stage(dso, sym)] += share
    for stage, c in counts.most_common():
        print(f"| {stage} | {c:.1f} % |")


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
    s.add_argument("--perf", action="store_true", help="raw is `perf report --stdio` text")
    args = parser.parse_args(argv)
    if args.command == "run":
        run(args)
    elif args.perf:
        summarize_perf(args)
    else:
        if not args.raw.is_file():
            parser.error(f"{args.raw}: no such file")
        summarize(args)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
