"""The environment's scene: the crowd world, robot starts and goals, and the episode length.

:func:`scene_from_config` turns an :class:`~crowdsim.env_config.EnvConfig` into a
:class:`~crowdsim.scene.Scene`: a synthetic flow, a ``custom`` scene, or a dataset recording
with pedestrians substituted by robots; :func:`build_scene` wraps it in an :class:`EnvScene`
with its first world. Bad scenes fail here with one line naming the item.
:meth:`EnvScene.new_world` gives each episode a freshly built Pymunk space, so an episode
depends on its reset seed only, never on the episodes before it (and a restored env can
rebuild it exactly).

Example:
    >>> import numpy as np
    >>> from crowdsim.env_config import EnvConfig
    >>> scene = build_scene(EnvConfig(n_pedestrians=4), np.random.default_rng(0))
    >>> scene.world.crowd.n, scene.robot_start.shape, scene.max_steps
    (4, (1, 2), 100)
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from crowdsim.data.location import resolve_data_dir
from crowdsim.data.reader import read_tracks
from crowdsim.data.scenes import scene_by_name
from crowdsim.env_config import EnvConfig
from crowdsim.errors import UserError
from crowdsim.flows import make_flow
from crowdsim.pedestrians import REACTIVE_MODELS, CrowdState, make_model
from crowdsim.pedestrians.base import PED_MASS, PED_SPEED
from crowdsim.pedestrians.beside import FlowsBesideReplay
from crowdsim.pedestrians.replay import ReplayModel
from crowdsim.scene import RobotSlot, Scene
from crowdsim.substitution import Substitution, choose_pedestrian, substitute_many
from crowdsim.world import Obstacles, World, WorldConfig
from robot.limits import PEDESTRIAN_RADIUS

DATASET_MARGIN = 10.0  # m: how far outside a recording's tracks a robot may start or go


class EnvScene:
    """A :class:`~crowdsim.scene.Scene` and the world of the current episode: the scene's
    fields are read through (``scene.robot_start``, ``.replay``, ...)."""

    def __init__(self, scene: Scene, world: World | None = None) -> None:
        self.scene = scene
        self.world = world if world is not None else scene.new_world()

    def __getattr__(self, name: str) -> Any:
        if name == "scene" or name.startswith("__"):  # unpickling, copying: no recursion
            raise AttributeError(name)
        return getattr(self.scene, name)

    def new_world(self) -> World:
        """A world as built at construction (fresh Pymunk space, same model object)."""
        self.world = self.scene.new_world()
        return self.world


def world_config(cfg: EnvConfig) -> WorldConfig:
    leave = cfg.leave_at_goal
    if leave is None:  # streams exit; a circle stays
        leave = cfg.scene in ("crossing", "corridor")
    return WorldConfig(
        step_time=cfg.step_time, substep=cfg.substep, robot_radius=cfg.robot_radius,
        robots_visible=cfg.robots_visible, leave_at_goal=bool(leave),
        max_drive_force=cfg.push_force,
    )  # fmt: skip


def build_scene(cfg: EnvConfig, rng: np.random.Generator) -> EnvScene:
    """The scene of ``cfg`` with its first world; synthetic flows draw their layout from
    ``rng``."""
    return EnvScene(scene_from_config(cfg, rng))


def scene_from_config(cfg: EnvConfig, rng: np.random.Generator) -> Scene:
    """The :class:`~crowdsim.scene.Scene` of ``cfg``: a synthetic flow (its layout drawn from
    ``rng``), a ``custom`` scene, or a dataset recording."""
    model_name = cfg.resolved_model()
    if cfg.is_dataset:
        return _dataset_scene(cfg, model_name)
    if cfg.scene == "custom":
        crowd, obstacles, bounds, starts, goals = custom_scene(cfg.custom, cfg.n_robots)
    else:
        flow = make_flow(cfg.scene, cfg.n_pedestrians, rng, cfg.n_robots)
        crowd, obstacles, bounds = flow.crowd, flow.obstacles, flow.bounds
        starts, goals = flow.robot_start, flow.robot_goal
    starts, goals = _override_robots(cfg, starts, goals)
    check_scene(crowd, obstacles, bounds, starts, goals, cfg.robot_radius)
    model = make_model(model_name, **cfg.model_params)
    wcfg = world_config(cfg)
    d = goals - starts
    k = min(cfg.pedestrian_agents, crowd.n)
    if cfg.pedestrian_agents > crowd.n:
        raise UserError(
            f"pedestrian_agents={cfg.pedestrian_agents} but the scene has {crowd.n} pedestrians"
        )
    return Scene(
        crowd.copy(), model, obstacles, bounds, _slots(starts, goals, np.arctan2(d[:, 1], d[:, 0])),
        wcfg, np.arange(k), max_steps=cfg.step_limit or 100,
        redraw=None if cfg.scene == "custom" else (cfg.scene, cfg.n_pedestrians),
    )  # fmt: skip


def _slots(starts: np.ndarray, goals: np.ndarray, heading: np.ndarray,
           subs: list[Substitution | None] | None = None) -> tuple[RobotSlot, ...]:  # fmt: skip
    subs = subs or [None] * len(starts)
    return tuple(RobotSlot(starts[r].copy(), goals[r].copy(), float(heading[r]), subs[r])
                 for r in range(len(starts)))  # fmt: skip


def _override_robots(cfg: EnvConfig, starts: np.ndarray, goals: np.ndarray) -> tuple:
    out = []
    for key, default in (("robot_starts", starts), ("robot_goals", goals)):
        value = getattr(cfg, key)
        if value is None:
            out.append(np.asarray(default, float))
            continue
        arr = np.asarray(value, float)
        if arr.shape != (cfg.n_robots, 2) or not np.isfinite(arr).all():
            raise UserError(f"{key} must be {cfg.n_robots} finite [x, y] pairs, got {value!r}")
        out.append(arr)
    return out[0], out[1]


def _dataset_scene(cfg: EnvConfig, model_name: str) -> Scene:
    scene = scene_by_name(cfg.scene)
    if cfg.recording >= len(scene.recordings):
        raise UserError(
            f"scene {scene.name} has {len(scene.recordings)} recording(s); "
            f"recording must be < {len(scene.recordings)}"
        )
    root = resolve_data_dir(cfg.data_dir)
    tracks = read_tracks(root / "all_data" / f"{scene.recordings[cfg.recording].value}.txt")
    wanted = [
        choose_pedestrian(tracks) if p == "auto" else p for p in cfg.robot_substitutes()
    ]
    ids = [p for p in wanted if p is not None]
    subs = iter(substitute_many(tracks, ids, cfg.observed_frames) if ids else [])
    per_robot = [None if p is None else next(subs) for p in wanted]
    first = next((sub for sub in per_robot if sub is not None), None)
    # a robot that substitutes nobody removes nobody; without any, the replay starts at once
    start_row = first.start_row if first is not None else 0
    replay = ReplayModel(first.remaining if first is not None else tracks, start_row=start_row)
    if model_name in ("replay", "mixed"):
        model = make_model(model_name, replay=replay, **cfg.model_params)
    else:  # a reactive model on a dataset scene: everybody reactive from the first frame
        params = {"reactive": model_name, "switch_radius": float("inf"),
                  "reactive_params": cfg.model_params}  # fmt: skip
        model = make_model("mixed", replay=replay, **params)
    flow = _beside_replay(cfg.beside_replay, tracks)
    if flow is not None:  # reactive people beside the recorded ones
        flow_crowd, reactive = flow
        model = FlowsBesideReplay(model, reactive, n_replay=replay.ids.size)
        crowd = model.initial_crowd(flow_crowd)
    else:
        crowd = replay.initial_crowd()
    pts = tracks.positions[tracks.present]
    if flow is not None:  # the world holds the flow's people too
        pts = np.concatenate([pts, flow[0].position, flow[0].goal])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    starts, goals, heading = _dataset_robots(cfg, per_robot)
    obstacles = _dataset_obstacles(cfg.obstacles)
    # a robot may enter the recorded place from up to DATASET_MARGIN outside it
    reach = (*(lo - DATASET_MARGIN), *(hi + DATASET_MARGIN))
    check_scene(None, obstacles, tuple(map(float, reach)), starts, goals, cfg.robot_radius)
    if flow is not None:
        check_scene(flow[0], obstacles, tuple(map(float, reach)), starts, goals,
                    cfg.robot_radius)  # fmt: skip
    ends = np.concatenate([starts, goals])
    lo, hi = np.minimum(lo - 2.0, ends.min(axis=0)), np.maximum(hi + 2.0, ends.max(axis=0))
    bounds = (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))
    wcfg = world_config(cfg)
    remaining = replay.n_rows - 1 - start_row
    longest = max((len(sub.ground_truth) for sub in per_robot if sub is not None), default=0)
    max_steps = cfg.step_limit or max(1, min(2 * longest, remaining) if longest else remaining)
    k = cfg.pedestrian_agents
    present = replay.first <= start_row
    alive = present & (replay.last > start_row)
    order = np.lexsort((replay.ids, -(replay.last - start_row)))
    chosen = np.array([j for j in order if alive[j]][:k], dtype=np.int64)
    if chosen.size < k:
        raise UserError(f"pedestrian_agents={k} but only {chosen.size} pedestrians are present")
    return Scene(
        crowd.copy(), model, obstacles, bounds, _slots(starts, goals, heading, per_robot), wcfg,
        np.sort(chosen), max_steps, replay,
    )  # fmt: skip


def _beside_replay(spec: dict[str, Any] | None, tracks: Any) -> tuple | None:
    """(their CrowdState, the reactive model) of ``beside_replay={pedestrians, model,
    params}``; ids follow the recording's largest."""
    if not spec or not spec.get("pedestrians"):
        return None
    unknown = sorted(set(spec) - {"pedestrians", "model", "params"})
    if unknown:
        raise UserError(
            f"beside_replay: unknown key {unknown[0]!r}; allowed: model, params, pedestrians"
        )
    custom = {"pedestrians": spec["pedestrians"], "bounds": [-1e9, -1e9, 1e9, 1e9]}
    crowd, *_ = custom_scene(custom, 0)
    first = int(tracks.ids.max()) + 1 if tracks.ids.size else 0
    crowd.ids[:] = first + np.arange(crowd.n)
    name = spec.get("model", "social_force")
    if name not in REACTIVE_MODELS:
        raise UserError(f"beside_replay: model {name!r}; allowed: {REACTIVE_MODELS.allowed()}")
    return crowd, make_model(name, **dict(spec.get("params", {})))


def _dataset_obstacles(spec: dict[str, Any] | None) -> Obstacles:
    """The static obstacles beside a replay (``obstacles={walls, polygons}``)."""
    if not spec:
        return Obstacles()
    unknown = sorted(set(spec) - {"walls", "polygons"})
    if unknown:
        raise UserError(f"obstacles: unknown key {unknown[0]!r}; allowed: polygons, walls")
    try:
        walls = np.array(spec.get("walls", []), float).reshape(-1, 2, 2)
        polygons = tuple(np.array(p, float).reshape(-1, 2) for p in spec.get("polygons", []))
    except (TypeError, ValueError) as exc:
        raise UserError(f"obstacles: malformed entry ({exc!s})") from None
    if not (np.isfinite(walls).all() and all(np.isfinite(p).all() for p in polygons)):
        raise UserError("obstacles: every coordinate must be finite")
    return Obstacles(walls, polygons)


def _dataset_robots(cfg: EnvConfig, subs: list[Substitution | None]) -> tuple:
    """Starts, goals and headings of a dataset scene's robots: a substituting robot's from its
    pedestrian (heading along its first recorded step), another's from robot_starts/goals
    (heading towards the goal); robot_starts/goals entries override either."""
    starts, goals, heading = np.zeros((cfg.n_robots, 2)), np.zeros((cfg.n_robots, 2)), []
    for key, out in (("robot_starts", starts), ("robot_goals", goals)):
        given = getattr(cfg, key)
        if given is not None and len(given) != cfg.n_robots:
            raise UserError(f"{key} must list {cfg.n_robots} [x, y] pairs (or None), got {given!r}")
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
            d = goals[r] - starts[r]
        heading.append(math.atan2(d[1], d[0]))
    return starts, goals, np.array(heading)


def custom_scene(custom: dict[str, Any], n_robots: int) -> tuple:
    """Parse ``custom={pedestrians, walls, polygons, bounds, robots}`` with one-line errors."""
    allowed = {"pedestrians", "walls", "polygons", "bounds", "robots"}
    unknown = sorted(set(custom) - allowed)
    if unknown:
        raise UserError(
            f"custom scene: unknown key {unknown[0]!r}; allowed: {', '.join(sorted(allowed))}"
        )
    try:
        peds = list(custom.get("pedestrians", []))
        start = np.array([p["start"] for p in peds], float).reshape(-1, 2)
        goal = np.array([p["goal"] for p in peds], float).reshape(-1, 2)
        radius = np.array([p.get("radius", PEDESTRIAN_RADIUS) for p in peds], float)
        mass = np.array([p.get("mass", PED_MASS) for p in peds], float)
        speed = np.array([p.get("speed", PED_SPEED) for p in peds], float)
        walls = np.array(custom.get("walls", []), float).reshape(-1, 2, 2)
        polygons = tuple(np.array(p, float).reshape(-1, 2) for p in custom.get("polygons", []))
        bounds = tuple(float(b) for b in custom["bounds"])
        robots = list(custom.get("robots", []))
        r_start = np.array([r["start"] for r in robots], float).reshape(-1, 2)
        r_goal = np.array([r["goal"] for r in robots], float).reshape(-1, 2)
    except (KeyError, TypeError, ValueError) as exc:
        raise UserError(f"custom scene: malformed entry ({exc!s})") from None
    if len(bounds) != 4 or bounds[2] <= bounds[0] or bounds[3] <= bounds[1]:
        raise UserError("custom scene: bounds must be [xmin, ymin, xmax, ymax] with min < max")
    if r_start.shape[0] != n_robots:
        raise UserError(f"custom scene: {r_start.shape[0]} robots given, n_robots={n_robots}")
    for name, arr in (("radius", radius), ("mass", mass), ("speed", speed)):
        if (arr <= 0).any() or not np.isfinite(arr).all():
            raise UserError(f"custom scene: every pedestrian {name} must be a positive number")
    crowd = CrowdState.create(start, goal, radius=radius, mass=mass, speed=speed)
    return crowd, Obstacles(walls, polygons), bounds, r_start, r_goal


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
