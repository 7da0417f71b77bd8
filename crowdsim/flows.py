"""Synthetic crowds: spawn regions, goals and flows (crossing, corridor, circle swap), seeded.

Each flow is a :class:`Flow`: the pedestrians (start, goal, preferred speed drawn from
N(1.34, 0.26) m/s clipped to [0.6, 2.0], as measured by Helbing & Molnar), walls, the world
bounds and one start/goal per robot. Starts are drawn without overlap inside the spawn regions
and away from the robots' starts; the same seed gives the same crowd.

* ``crossing``: two perpendicular streams (west -> east, south -> north) in a walled square;
  the robot crosses diagonally through both. Pedestrians leave at their goal (in the env).
* ``corridor``: bidirectional flow along a walled corridor; the robot walks its length.
  Pedestrians leave at their goal (in the env).
* ``circle``: pedestrians on a circle swap to the antipodes; the robot crosses the circle.

Pictures of each flow (docs/images/flow_*.png) come from
``python -m crowdsim.flows --plot docs/images``.

Example:
    >>> import numpy as np
    >>> flow = make_flow("corridor", 10, np.random.default_rng(0))
    >>> flow.crowd.n, flow.robot_start.shape, flow.bounds
    (10, (1, 2), (0.0, 0.0, 20.0, 4.0))
"""

from __future__ import annotations

import argparse
import copy
from dataclasses import dataclass

import numpy as np

from crowdsim.errors import UserError
from crowdsim.pedestrians.base import CrowdState
from crowdsim.registry import Registry
from crowdsim.world import Obstacles
from robot.limits import PEDESTRIAN_RADIUS

# the flows by name (filled below, beside their builders: f(n, rng, n_robots) -> Flow); a new
# flow is a builder and its FLOWS.register line
FLOWS = Registry("flow")
SPEED_MEAN, SPEED_STD, SPEED_MIN, SPEED_MAX = 1.34, 0.26, 0.6, 2.0


@dataclass(frozen=True)
class Region:
    """Axis-aligned spawn or goal rectangle."""

    xmin: float
    ymin: float
    xmax: float
    ymax: float

    @property
    def area(self) -> float:
        return (self.xmax - self.xmin) * (self.ymax - self.ymin)


@dataclass(frozen=True)
class Flow:
    """A synthetic scene: the crowd, its walls and bounds, and the robots' start and goal."""

    name: str
    crowd: CrowdState
    obstacles: Obstacles
    bounds: tuple[float, float, float, float]
    robot_start: np.ndarray  # (m, 2)
    robot_goal: np.ndarray  # (m, 2)
    spawn_regions: tuple[Region, ...]
    group: np.ndarray  # (n,) stream index of each pedestrian (for plots)


def sample_in_regions(
    regions: tuple[Region, ...],
    counts: list[int],
    rng: np.random.Generator,
    radius: float = PEDESTRIAN_RADIUS,
    avoid: np.ndarray | None = None,
    avoid_radius: float = 1.0,
) -> np.ndarray:
    """Non-overlapping disc centres, ``counts[i]`` in ``regions[i]`` (margin ``radius``)."""
    placed: list[np.ndarray] = []
    avoid = np.zeros((0, 2)) if avoid is None else np.asarray(avoid, float).reshape(-1, 2)
    gap = 2 * radius + 0.1
    for region, count in zip(regions, counts, strict=False):
        lo = np.array([region.xmin + radius, region.ymin + radius])
        hi = np.array([region.xmax - radius, region.ymax - radius])
        if (hi <= lo).any():
            raise UserError(f"spawn region {region} is thinner than a pedestrian")
        if count > _packing_bound(hi - lo, gap):  # more discs than fit even packed densely
            raise FlowCapacityError(count, region)
        got = 0
        for _ in range(200):
            cand = rng.uniform(lo, hi, size=(max(64, 4 * count), 2))
            before = got
            for c in cand:
                if got == count:
                    break
                pts = np.array(placed) if placed else np.zeros((0, 2))
                if pts.size and (np.linalg.norm(pts - c, axis=1) < gap).any():
                    continue
                if avoid.size and (np.linalg.norm(avoid - c, axis=1) < avoid_radius).any():
                    continue
                placed.append(c)
                got += 1
            if got == count or got == before:  # done, or a whole round found no room
                break
        if got < count:
            raise FlowCapacityError(count, region)
    return np.array(placed).reshape(-1, 2)


class FlowCapacityError(UserError):
    """A spawn region that cannot hold the pedestrians asked of it without overlap."""

    def __init__(self, count: int, region: Region) -> None:
        self.count = count
        super().__init__(
            f"cannot place {count} pedestrians without overlap in {region}; "
            f"use fewer pedestrians or a larger scene"
        )


def _packing_bound(size: np.ndarray, gap: float) -> int:
    """Most centres ``gap`` apart in a ``size`` box (hexagonal rows: an upper bound)."""
    per_row = int(size[0] // gap) + 1
    rows = int(size[1] // (gap * np.sqrt(3) / 2)) + 1
    return per_row * rows


def _speeds(n: int, rng: np.random.Generator) -> np.ndarray:
    return np.clip(rng.normal(SPEED_MEAN, SPEED_STD, n), SPEED_MIN, SPEED_MAX)


def _split(n: int) -> list[int]:
    return [n - n // 2, n // 2]


def make_flow(name: str, n: int, rng: np.random.Generator, n_robots: int = 1) -> Flow:
    """A seeded synthetic flow of ``n`` pedestrians and ``n_robots`` robots."""
    builder = FLOWS.get(name)
    if n < 0 or n_robots < 0:
        raise UserError("flow: the numbers of pedestrians and robots must be >= 0")
    state = copy.deepcopy(rng.bit_generator.state)
    try:
        return builder(n, rng, n_robots)
    except FlowCapacityError:
        fits = largest_count(name, n, state, n_robots)
        raise UserError(
            f"flow {name}: {n} pedestrians cannot be placed without overlap with this seed; "
            f"{fits} can (the largest count found that fits)"
        ) from None


def largest_count(name: str, n: int, state: dict, n_robots: int = 1) -> int:
    """The largest count below ``n`` that flow ``name`` places from rng ``state`` (bisection:
    placement is random, so a count that fits is nearly but not strictly monotone)."""
    builder = FLOWS.get(name)
    low, high = 0, n  # low fits, high does not
    while high - low > 1:
        mid = (low + high) // 2
        rng = np.random.default_rng()
        rng.bit_generator.state = copy.deepcopy(state)
        try:
            builder(mid, rng, n_robots)
            low = mid
        except FlowCapacityError:
            high = mid
    return low


def _robots_line(a: np.ndarray, b: np.ndarray, m: int, spread: np.ndarray) -> tuple:
    offs = (np.arange(m) - (m - 1) / 2.0)[:, None] * spread[None]
    return a[None] + offs, b[None] + offs


def _crossing(n: int, rng: np.random.Generator, m: int) -> Flow:
    size = max(12.0, float(np.ceil(np.sqrt(n * 1.5))) + 6.0)
    west = Region(0.3, 3.0, 3.0, size - 3.0)
    south = Region(3.0, 0.3, size - 3.0, 3.0)
    r_start, r_goal = _robots_line(np.array([1.5, 1.5]), np.array([size - 1.5] * 2), m,
                                   np.array([0.8, -0.8]))  # fmt: skip
    counts = _split(n)
    pos = sample_in_regions((west, south), counts, rng, avoid=r_start)
    group = np.repeat([0, 1], counts)
    goal = pos.copy()
    east_x = rng.uniform(size - 2.5, size - 0.7, counts[0])
    north_y = rng.uniform(size - 2.5, size - 0.7, counts[1])
    goal[group == 0, 0] = east_x
    goal[group == 1, 1] = north_y
    return Flow("crossing", CrowdState.create(pos, goal, speed=_speeds(n, rng)),
                Obstacles.box(0, 0, size, size), (0.0, 0.0, size, size), r_start, r_goal,
                (west, south), group)  # fmt: skip


def _corridor(n: int, rng: np.random.Generator, m: int) -> Flow:
    width = 4.0
    length = max(20.0, float(np.ceil(n * 0.5 / width)) * 2 + 12.0)
    left = Region(0.3, 0.3, 5.0, width - 0.3)
    right = Region(length - 5.0, 0.3, length - 0.3, width - 0.3)
    r_start, r_goal = _robots_line(np.array([0.6, width / 2]), np.array([length - 0.6, width / 2]),
                                   m, np.array([0.0, 0.8]))  # fmt: skip
    counts = _split(n)
    pos = sample_in_regions((left, right), counts, rng, avoid=np.concatenate([r_start, r_goal]))
    group = np.repeat([0, 1], counts)
    goal = pos.copy()
    goal[group == 0, 0] = rng.uniform(length - 1.5, length - 0.5, counts[0])
    goal[group == 1, 0] = rng.uniform(0.5, 1.5, counts[1])
    return Flow("corridor", CrowdState.create(pos, goal, speed=_speeds(n, rng)),
                Obstacles.box(0, 0, length, width), (0.0, 0.0, length, width), r_start, r_goal,
                (left, right), group)  # fmt: skip


def _circle(n: int, rng: np.random.Generator, m: int) -> Flow:
    radius = max(4.0, n * 0.9 / (2 * np.pi))
    angle = np.linspace(0, 2 * np.pi, n, endpoint=False) + rng.uniform(-0.05, 0.05, n)
    ring = radius * np.stack([np.cos(angle), np.sin(angle)], axis=1)
    half = radius + 2.0
    r_start, r_goal = _robots_line(np.array([0.0, -radius - 1.0]), np.array([0.0, radius + 1.0]),
                                   m, np.array([0.8, 0.0]))  # fmt: skip
    pos, goal = ring + half, -ring + half
    region = Region(0.0, 0.0, 2 * half, 2 * half)
    return Flow("circle", CrowdState.create(pos, goal, speed=_speeds(n, rng)),
                Obstacles.box(0, 0, 2 * half, 2 * half), (0.0, 0.0, 2 * half, 2 * half),
                r_start + half, r_goal + half, (region,), np.zeros(n, np.int64))  # fmt: skip


FLOWS.register("crossing", _crossing)
FLOWS.register("corridor", _corridor)
FLOWS.register("circle", _circle)
# the flows whose people leave at their goal by default (streams exit; a circle stays)
STREAMS = frozenset({"crossing", "corridor"})
FLOW_NAMES: tuple[str, ...] = FLOWS.names()


def plot_flows(
    out_dir: str,
    n: int = 40,
    seed: int = 0,
    seconds: float = 20.0,
    names: tuple[str, ...] = FLOW_NAMES,
) -> list[str]:
    """Draw each flow with social-force trajectories; returns the written PNG paths."""
    from pathlib import Path

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from crowdsim.pedestrians import SocialForce
    from crowdsim.world import World, WorldConfig

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name in names:
        rng = np.random.default_rng(seed)
        flow = make_flow(name, n, rng)
        config = WorldConfig(leave_at_goal=name in STREAMS)  # as in the env
        world = World(flow.crowd, SocialForce(), flow.obstacles, n_robots=1, config=config)
        world.reset(rng, robot_positions=flow.robot_start)
        still = np.concatenate([flow.robot_start, np.zeros((1, 2))], axis=1)
        trace = [world.crowd.position.copy()]
        for _ in range(int(seconds / world.config.step_time)):
            world.step(np.repeat(still[None], world.config.substeps, axis=0))
            trace.append(np.where(world.crowd.active[:, None], world.crowd.position, np.nan))
        trace = np.array(trace)
        xmin, ymin, xmax, ymax = flow.bounds
        fig, ax = plt.subplots(figsize=(6, 6 * max(0.3, (ymax - ymin) / (xmax - xmin))))
        for s in flow.obstacles.all_segments():
            ax.plot(s[:, 0], s[:, 1], "k-", lw=2)
        for reg in flow.spawn_regions:
            w, h = reg.xmax - reg.xmin, reg.ymax - reg.ymin
            ax.add_patch(plt.Rectangle((reg.xmin, reg.ymin), w, h, alpha=0.08, color="tab:blue"))
        colours = ["tab:blue", "tab:orange"]
        for i in range(flow.crowd.n):
            c = colours[int(flow.group[i]) % 2]
            ax.plot(trace[:, i, 0], trace[:, i, 1], "-", color=c, lw=0.7, alpha=0.8)
            ax.plot(*trace[0, i], "o", color=c, ms=3)
            ax.plot(*flow.crowd.goal[i], "x", color=c, ms=3, alpha=0.5)
        ax.plot(*flow.robot_start[0], "s", color="tab:red", ms=8, label="robot start")
        ax.plot(*flow.robot_goal[0], "*", color="tab:red", ms=12, label="robot goal")
        ax.set_aspect("equal")
        ax.set_title(f"{name}: {n} social-force pedestrians, {seconds:g} s, seed {seed}")
        ax.legend(loc="upper right", fontsize=7)
        path = out / f"flow_{name}.png"
        fig.savefig(path, dpi=110, bbox_inches="tight")
        plt.close(fig)
        written.append(str(path))
    return written


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Draw the synthetic flows.")
    parser.add_argument("--plot", metavar="DIR", required=True, help="output folder for PNGs")
    parser.add_argument("-n", type=int, default=40, help="pedestrians per flow")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    from tqdm import tqdm

    written = []
    for name in tqdm(FLOW_NAMES, desc="flows"):
        written += plot_flows(args.plot, args.n, args.seed, names=(name,))
    print(f"wrote {', '.join(written)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
