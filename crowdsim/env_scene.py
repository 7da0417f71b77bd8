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

from typing import Any

import numpy as np

from crowdsim.data.location import resolve_data_dir
from crowdsim.data.reader import read_tracks
from crowdsim.data.scenes import scene_by_name
from crowdsim.env_config import EnvConfig
from crowdsim.errors import UserError
from crowdsim.flows import STREAMS, make_flow
from crowdsim.pedestrians import REACTIVE_MODELS, CrowdState, make_model
from crowdsim.pedestrians.base import PED_MASS, PED_SPEED
from crowdsim.scene import Scene
from crowdsim.scene_builders import crowd_scene, replay_scene, robot_slots
from crowdsim.world import Obstacles, World, WorldConfig
from robot.limits import PEDESTRIAN_RADIUS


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
    if leave is None:
        leave = cfg.scene in STREAMS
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
    ``rng``), a ``custom`` scene, or a dataset recording (built with
    :mod:`crowdsim.scene_builders`)."""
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
    return crowd_scene(
        crowd, robot_slots(starts, goals), model=model_name, model_params=cfg.model_params,
        obstacles=obstacles, bounds=bounds, world=world_config(cfg),
        pedestrian_agents=cfg.pedestrian_agents, max_steps=cfg.step_limit or 100,
        redraw=None if cfg.scene == "custom" else (cfg.scene, cfg.n_pedestrians),
        name=cfg.scene,
    )  # fmt: skip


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
    return replay_scene(
        tracks, cfg.robot_substitutes(), starts=cfg.robot_starts, goals=cfg.robot_goals,
        observed_frames=cfg.observed_frames, model=model_name, model_params=cfg.model_params,
        obstacles=_dataset_obstacles(cfg.obstacles), beside=_beside_replay(cfg.beside_replay),
        world=world_config(cfg), pedestrian_agents=cfg.pedestrian_agents,
        max_steps=cfg.step_limit, name=cfg.scene,
    )  # fmt: skip


def _beside_replay(spec: dict[str, Any] | None) -> tuple | None:
    """(their CrowdState, the reactive model) of ``beside_replay={pedestrians, model,
    params}`` (:func:`~crowdsim.scene_builders.replay_scene` numbers them after the
    recording's ids)."""
    if not spec or not spec.get("pedestrians"):
        return None
    unknown = sorted(set(spec) - {"pedestrians", "model", "params"})
    if unknown:
        raise UserError(
            f"beside_replay: unknown key {unknown[0]!r}; allowed: model, params, pedestrians"
        )
    custom = {"pedestrians": spec["pedestrians"], "bounds": [-1e9, -1e9, 1e9, 1e9]}
    crowd, *_ = custom_scene(custom, 0)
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
