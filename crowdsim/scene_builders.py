"""Build a :class:`~crowdsim.scene.Scene` directly: a crowd, or a recording, and the robots.

:func:`crowd_scene` makes a scene of pedestrians given at t = 0 (a
:class:`~crowdsim.pedestrians.CrowdState`) moved by a reactive model; :func:`replay_scene`
makes one of a recording (a :class:`~crowdsim.data.reader.Tracks`, read from an ETH/UCY file
with :func:`~crowdsim.data.reader.read_tracks` or built from rows in memory with
:func:`~crowdsim.data.reader.tracks_from_rows`), robots taking over some of its pedestrians.
:func:`robot_slots` gives the robots' slots from their starts and goals. Bad scenes fail here
with one line naming the item (:class:`~crowdsim.errors.UserError`). The env's keyword front
(:func:`crowdsim.env_scene.scene_from_config`) and the scenario runner
(:mod:`crowdsim.scenario_scene`) build their scenes with these.

Example (a recording of two people, robot 0 taking over pedestrian 1 after its first frame):
    >>> import numpy as np
    >>> from crowdsim.data.reader import tracks_from_rows
    >>> from crowdsim.env import CrowdEnv
    >>> from crowdsim.env_config import EnvConfig
    >>> rows = [(10 * k, pid, 0.4 * k, 2.0 * pid) for k in range(12) for pid in (1, 2)]
    >>> scene = replay_scene(tracks_from_rows(np.array(rows, float)), substitutes=[1])
    >>> scene.robot_start.tolist(), scene.max_steps, scene.crowd.n
    ([[0.0, 2.0]], 11, 1)
    >>> env = CrowdEnv(EnvConfig(backend="lip_direct"), scene=scene)
    >>> obs, _ = env.reset(seed=0)
    >>> sorted(obs), env.world.crowd.n
    (['digit_0'], 1)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from crowdsim.data.reader import Tracks, read_tracks, tracks_from_rows
from crowdsim.errors import UserError
from crowdsim.pedestrians import CrowdState, PedestrianModel, make_model
from crowdsim.pedestrians.beside import FlowsBesideReplay
from crowdsim.pedestrians.replay import ReplayModel
from crowdsim.scene import RobotSlot, Scene
from crowdsim.substitution import Substitution, choose_pedestrian, substitute_many
from crowdsim.world import Obstacles, WorldConfig

DATASET_MARGIN = 10.0  # m: how far outside a recording's tracks a robot may start or go
BOUNDS_MARGIN = 2.0  # m: the world reaches this far past everything in it


def robot_slots(
    starts: Any,
    goals: Any,
    heading: Any = None,
    substitutions: Sequence[Substitution | None] | None = None,
) -> tuple[RobotSlot, ...]:
    """One :class:`~crowdsim.scene.RobotSlot` per row of ``starts`` / ``goals`` ((m, 2) m),
    each facing its goal unless ``heading`` ((m,) rad) is given.

    >>> [s.heading for s in robot_slots([[0, 0]], [[0, 2]])] == [math.pi / 2]
    True
    """
    starts = np.asarray(starts, float).reshape(-1, 2)
    goals = np.asarray(goals, float).reshape(-1, 2)
    if heading is None:
        d = goals - starts
        heading = np.arctan2(d[:, 1], d[:, 0])
    subs = list(substitutions) if substitutions else [None] * len(starts)
    return tuple(RobotSlot(starts[r].copy(), goals[r].copy(), float(heading[r]), subs[r])
                 for r in range(len(starts)))  # fmt: skip


def crowd_scene(
    crowd: CrowdState,
    robots: Sequence[RobotSlot],
    *,
    model: PedestrianModel | str = "social_force",
    model_params: dict[str, Any] | None = None,
    obstacles: Obstacles | None = None,
    bounds: Sequence[float] | None = None,
    world: WorldConfig | None = None,
    pedestrian_agents: int = 0,
    max_steps: int = 100,
    redraw: tuple[str, int] | None = None,
    name: str = "",
) -> Scene:
    """A scene of the pedestrians ``crowd`` at t = 0, moved by ``model`` (a
    :class:`~crowdsim.pedestrians.PedestrianModel` or a name of
    :data:`~crowdsim.pedestrians.REACTIVE_MODELS` with ``model_params``), and the ``robots``.

    ``bounds`` (xmin, ymin, xmax, ymax; default: everything in the scene and 2 m around it),
    ``world`` (the Pymunk settings), the first ``pedestrian_agents`` pedestrians as env
    agents, ``max_steps`` env steps, ``redraw``: a synthetic flow (name, count) drawn anew at
    every reset, ``name``: what recordings call the scene.

    >>> crowd = CrowdState.create([[4.0, 0.0]], [[0.0, 0.0]])
    >>> scene = crowd_scene(crowd, robot_slots([[0.0, 1.0]], [[4.0, 1.0]]))
    >>> scene.bounds
    (-2.0, -2.0, 6.0, 3.0)
    """
    obstacles = obstacles if obstacles is not None else Obstacles()
    world = world if world is not None else WorldConfig()
    robots = tuple(robots)
    starts = np.array([s.start for s in robots], float).reshape(-1, 2)
    goals = np.array([s.goal for s in robots], float).reshape(-1, 2)
    if bounds is None:
        bounds = _around([starts, goals, crowd.position, crowd.goal,
                          obstacles.all_segments().reshape(-1, 2)])  # fmt: skip
    bounds = tuple(float(b) for b in bounds)
    if len(bounds) != 4 or bounds[2] <= bounds[0] or bounds[3] <= bounds[1]:
        raise UserError("bounds must be [xmin, ymin, xmax, ymax] with min < max")
    check_scene(crowd, obstacles, bounds, starts, goals, world.robot_radius)
    if isinstance(model, str):
        model = make_model(model, **(model_params or {}))
    if pedestrian_agents > crowd.n:
        raise UserError(
            f"pedestrian_agents={pedestrian_agents} but the scene has {crowd.n} pedestrians"
        )
    return Scene(crowd.copy(), model, obstacles, bounds, robots, world,
                 np.arange(pedestrian_agents), max_steps=max_steps, redraw=redraw,
                 name=name)  # fmt: skip


def _around(points: list[np.ndarray]) -> tuple[float, float, float, float]:
    pts = np.concatenate([np.asarray(p, float).reshape(-1, 2) for p in points])
    lo, hi = pts.min(axis=0) - BOUNDS_MARGIN, pts.max(axis=0) + BOUNDS_MARGIN
    return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])


def replay_scene(
    tracks: Tracks | np.ndarray | str | Path,
    substitutes: Sequence[int | str | None] = ("auto",),
    *,
    starts: Sequence[Any] | None = None,
    goals: Sequence[Any] | None = None,
    observed_frames: int = 1,
    model: str = "replay",
    model_params: dict[str, Any] | None = None,
    obstacles: Obstacles | None = None,
    beside: tuple[CrowdState, PedestrianModel] | None = None,
    world: WorldConfig | None = None,
    pedestrian_agents: int = 0,
    max_steps: int | None = None,
    name: str = "",
) -> Scene:
    """A scene replaying ``tracks``, one robot per entry of ``substitutes``.

    ``tracks``: a :class:`~crowdsim.data.reader.Tracks`, rows in memory (an ``(n, 4)`` array
    of frame, id, x, y: :func:`~crowdsim.data.reader.tracks_from_rows`) or the path of an
    ETH/UCY-format file (:func:`~crowdsim.data.reader.read_tracks`).

    Each entry names the pedestrian that robot takes over (an id, ``"auto"``: the track
    :func:`~crowdsim.substitution.choose_pedestrian` picks, or None: nobody); a substituting
    robot starts where its pedestrian is after its first ``observed_frames`` frames (with
    them as its past) and goes where it ends; ``starts`` / ``goals`` (one entry or None per
    robot) override them, and a robot substituting nobody needs both. ``model``: "replay",
    "mixed" (``model_params``: switch_radius, switch_back, reactive) or a reactive model (every
    pedestrian reactive from the first frame). ``beside``: reactive pedestrians (their
    CrowdState and model) walking beside the recorded ones; ``obstacles``: static geometry the
    robots and reactive people meet. ``max_steps`` (default: twice the longest substituted
    track, at most what is left of the recording); ``name``: what recordings call it.
    """
    if isinstance(tracks, str | Path):
        tracks = read_tracks(tracks)
    elif not isinstance(tracks, Tracks):
        tracks = tracks_from_rows(tracks)
    n_robots = len(substitutes)
    obstacles = obstacles if obstacles is not None else Obstacles()
    world = world if world is not None else WorldConfig()
    model_params = dict(model_params or {})
    wanted = [choose_pedestrian(tracks) if p == "auto" else p for p in substitutes]
    ids = [p for p in wanted if p is not None]
    subs = iter(substitute_many(tracks, ids, observed_frames) if ids else [])
    per_robot = [None if p is None else next(subs) for p in wanted]
    first = next((sub for sub in per_robot if sub is not None), None)
    # a robot that substitutes nobody removes nobody; without any, the replay starts at once
    start_row = first.start_row if first is not None else 0
    replay = ReplayModel(first.remaining if first is not None else tracks, start_row=start_row)
    if model in ("replay", "mixed"):
        ped_model = make_model(model, replay=replay, **model_params)
    else:  # a reactive model on a dataset scene: everybody reactive from the first frame
        params = {"reactive": model, "switch_radius": float("inf"),
                  "reactive_params": model_params}  # fmt: skip
        ped_model = make_model("mixed", replay=replay, **params)
    flow = None
    if beside is not None and beside[0].n:  # reactive people beside the recorded ones
        flow = beside[0].copy()
        flow.ids[:] = (int(tracks.ids.max()) + 1 if tracks.ids.size else 0) + np.arange(flow.n)
        ped_model = FlowsBesideReplay(ped_model, beside[1], n_replay=replay.ids.size)
        crowd = ped_model.initial_crowd(flow)
    else:
        crowd = replay.initial_crowd()
    pts = tracks.positions[tracks.present]
    if flow is not None:  # the world holds the flow's people too
        pts = np.concatenate([pts, flow.position, flow.goal])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    r_start, r_goal, heading = _dataset_robots(n_robots, starts, goals, per_robot)
    # a robot may enter the recorded place from up to DATASET_MARGIN outside it
    reach = tuple(map(float, (*(lo - DATASET_MARGIN), *(hi + DATASET_MARGIN))))
    check_scene(None, obstacles, reach, r_start, r_goal, world.robot_radius)
    if flow is not None:
        check_scene(flow, obstacles, reach, r_start, r_goal, world.robot_radius)
    ends = np.concatenate([r_start, r_goal])
    lo = np.minimum(lo - BOUNDS_MARGIN, ends.min(axis=0))
    hi = np.maximum(hi + BOUNDS_MARGIN, ends.max(axis=0))
    bounds = (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))
    remaining = replay.n_rows - 1 - start_row
    longest = max((len(sub.ground_truth) for sub in per_robot if sub is not None), default=0)
    max_steps = max_steps or max(1, min(2 * longest, remaining) if longest else remaining)
    k = pedestrian_agents
    present = replay.first <= start_row
    alive = present & (replay.last > start_row)
    order = np.lexsort((replay.ids, -(replay.last - start_row)))
    chosen = np.array([j for j in order if alive[j]][:k], dtype=np.int64)
    if chosen.size < k:
        raise UserError(f"pedestrian_agents={k} but only {chosen.size} pedestrians are present")
    return Scene(
        crowd.copy(), ped_model, obstacles, bounds,
        robot_slots(r_start, r_goal, heading, per_robot), world, np.sort(chosen), max_steps,
        replay, name=name,
    )  # fmt: skip


def _dataset_robots(
    n_robots: int, starts: Sequence | None, goals: Sequence | None,
    subs: list[Substitution | None],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """Starts, goals and headings of a recording's robots: a substituting robot's from its
    pedestrian (heading along its first recorded step), another's from starts/goals (heading
    towards the goal); starts/goals entries override either."""
    r_start, r_goal, heading = np.zeros((n_robots, 2)), np.zeros((n_robots, 2)), []
    for key, given, out in (("robot_starts", starts, r_start), ("robot_goals", goals, r_goal)):
        if given is not None and len(given) != n_robots:
            raise UserError(f"{key} must list {n_robots} [x, y] pairs (or None), got {given!r}")
        for r, sub in enumerate(subs):
            value = given[r] if given is not None else None
            if value is None:
                if sub is None:
                    raise UserError(
                        f"robot {r} substitutes nobody: give its {key[:-1]} ({key}[{r}])"
                    )
                value = sub.start if key == "robot_starts" else sub.goal
            arr = np.asarray(value, float)
            if arr.shape != (2,) or not np.isfinite(arr).all():
                raise UserError(f"{key}[{r}] must be a finite [x, y] pair, got {value!r}")
            out[r] = arr
    for r, sub in enumerate(subs):
        if sub is not None:
            gt = sub.ground_truth
            d = gt[min(1, len(gt) - 1)] - gt[0]
        else:
            d = r_goal[r] - r_start[r]
        heading.append(math.atan2(d[1], d[0]))
    return r_start, r_goal, np.array(heading)


def check_scene(
    crowd: CrowdState | None,
    obstacles: Obstacles,
    bounds: tuple[float, float, float, float],
    starts: np.ndarray,
    goals: np.ndarray,
    robot_radius: float,
) -> None:
    """Bad scenes fail at construction with one line naming the offending item."""

    def outside(p: np.ndarray) -> np.ndarray:
        return (
            (p[:, 0] < bounds[0])
            | (p[:, 0] > bounds[2])
            | (p[:, 1] < bounds[1])
            | (p[:, 1] > bounds[3])
        )

    for what, pts in (("robot start", starts), ("robot goal", goals)):
        if not np.isfinite(pts).all():
            raise UserError(f"{what} must be finite")
        bad = np.flatnonzero(outside(pts))
        if bad.size:
            raise UserError(
                f"{what} {bad[0]} at {pts[bad[0]].tolist()} is outside the world {list(bounds)}"
            )
        clear = obstacles.clearance(pts) - robot_radius
        bad = np.flatnonzero(clear < 0)
        if bad.size:
            raise UserError(f"{what} {bad[0]} at {pts[bad[0]].tolist()} is inside an obstacle")
    if crowd is None:
        return
    if not (np.isfinite(crowd.position).all() and np.isfinite(crowd.goal).all()):
        raise UserError("pedestrian starts and goals must be finite")
    for what, pts in (("start", crowd.position), ("goal", crowd.goal)):
        bad = np.flatnonzero(outside(pts))
        if bad.size:
            raise UserError(
                f"pedestrian {bad[0]} {what} {pts[bad[0]].tolist()} is outside the world "
                f"{list(bounds)}"
            )
    inside = np.flatnonzero(obstacles.clearance(crowd.position) < crowd.radius)
    if inside.size:
        raise UserError(
            f"pedestrian {inside[0]} spawned inside an obstacle at "
            f"{crowd.position[inside[0]].tolist()}"
        )
    gap = np.linalg.norm(crowd.position[:, None] - crowd.position[None], axis=-1)
    gap += np.eye(crowd.n) * 1e9
    overlap = gap < (crowd.radius[:, None] + crowd.radius[None])
    if overlap.any():
        i, j = np.argwhere(overlap)[0]
        raise UserError(f"pedestrians {i} and {j} overlap at their starts")
