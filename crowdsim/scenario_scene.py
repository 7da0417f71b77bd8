"""A scenario's :class:`~crowdsim.scene.Scene` and env settings, built directly.

:func:`scenario_scene` turns a :class:`~crowdsim.scenario.Scenario` into the Scene an episode
runs (its flows drawn with the seed, its obstacles, its robots' starts and goals, or its
dataset recording read once into memory, cut at ``start_frame``, with the substituted
pedestrians chosen by :mod:`crowdsim.scenario_tracks`); :func:`scenario_env_config` gives the
env's own settings (robots, episode length, goal radius, envelope). The runner puts its robot
stacks in the Scene's slots (:meth:`~crowdsim.scene.Scene.with_backends`).

Example:
    >>> from crowdsim.env import CrowdEnv
    >>> from crowdsim.scenario import builtin_scenario_path, load_scenario
    >>> sc = load_scenario(builtin_scenario_path("demo"))
    >>> scene = scenario_scene(sc, seed=0, n_steps=5)
    >>> scene.n_robots, scene.crowd.n, scene.max_steps
    (1, 16, 5)
    >>> env = CrowdEnv(scenario_env_config(sc, 0, 5), scene=scene)
    >>> sorted(env.reset(seed=0)[0])
    ['digit_0']
"""

from __future__ import annotations

import numpy as np

from crowdsim.env_config import EnvConfig
from crowdsim.errors import UserError
from crowdsim.flows import make_flow
from crowdsim.pedestrians import CrowdState, make_model
from crowdsim.scenario import Box, Polygon, Scenario, Segment, scene_obstacles
from crowdsim.scenario_tracks import OBSERVED_FRAMES, robot_substitutes, source_tracks
from crowdsim.scene import Scene
from crowdsim.scene_builders import BOUNDS_MARGIN, crowd_scene, replay_scene, robot_slots
from crowdsim.world import Obstacles, WorldConfig


def scenario_env_config(sc: Scenario, seed: int, n_steps: int) -> EnvConfig:
    """The env settings of a scenario's episode of ``n_steps`` steps (its scene comes from
    :func:`scenario_scene`): contacts do not end it, a robot is home within its
    ``goal_tolerance``, the robots' envelope scales the STL terms."""
    return EnvConfig.from_kwargs(
        n_robots=len(sc.robots), max_steps=n_steps, substep=sc.world.substep,
        push_force=sc.crowd.push_force, terminate_on_collision=False,
        goal_radius=min(r.goal_tolerance for r in sc.robots), seed=seed,
        envelope=_common_envelope(sc),
    )  # fmt: skip


def scenario_scene(sc: Scenario, seed: int, n_steps: int) -> Scene:
    """The Scene of ``sc`` for an episode of ``n_steps`` steps; ``seed`` draws its flows (and
    a random substitute)."""
    reactive = sc.crowd.reactive
    synthetic = reactive is not None and sc.crowd.dataset is None
    world = WorldConfig(
        substep=sc.world.substep, max_drive_force=sc.crowd.push_force,
        leave_at_goal=synthetic and reactive.leave_at_goal,
        robots_visible=reactive.see_robots if synthetic else True,
    )  # fmt: skip
    if sc.crowd.dataset is not None:
        return _dataset_scene(sc, seed, n_steps, world)
    return _synthetic_scene(sc, seed, n_steps, world)


def _common_envelope(sc: Scenario) -> str | None:
    """The robots' ``mpc.limits.envelope`` (the env's STL terms take one envelope)."""
    names = {r.mpc.limits.envelope for r in sc.robots}
    if len(names) > 1:
        shown = ", ".join(sorted(str(n) for n in names))
        raise UserError(f"robots.*.mpc.limits.envelope: the robots must share one ({shown})")
    return names.pop()


def _obstacle_geometry(sc: Scenario) -> tuple[np.ndarray, list[np.ndarray]]:
    """Wall segments (k, 2, 2) and polygons of the scenario's obstacles (boxes as polygons)."""
    walls, polygons = [], []
    for ob in scene_obstacles(sc):
        if isinstance(ob, Segment):
            pts = np.asarray(ob.points, float)
            walls += [np.stack([pts[:-1], pts[1:]], axis=1)]
        elif isinstance(ob, Polygon):
            polygons.append(np.asarray(ob.points, float))
        elif isinstance(ob, Box):
            polygons.append(np.asarray(ob.corners(), float))
    return _segments(walls), polygons


def _segments(parts: list[np.ndarray]) -> np.ndarray:
    return np.concatenate([np.zeros((0, 2, 2)), *[p.reshape(-1, 2, 2) for p in parts]])


def _flow_crowd(sc: Scenario, seed: int, n_robots: int = 0) -> tuple:
    """The scenario's reactive flows drawn with ``seed``, each moved by its offset: their
    people (a CrowdState of the scenario's radius and mass), walls, boxes, and the first
    flow's ``n_robots`` robot starts and goals."""
    rng = np.random.default_rng(seed)
    flows = sc.crowd.reactive.flows if sc.crowd.reactive else []
    starts, goals, speeds, walls, boxes = [], [], [], [], []
    robot_ends = (np.zeros((0, 2)), np.zeros((0, 2)))
    for i, fl in enumerate(flows):
        flow = make_flow(fl.kind, fl.count, rng, n_robots=n_robots if i == 0 else 0)
        off = np.asarray(fl.offset, float)
        starts.append(flow.crowd.position + off)
        goals.append(flow.crowd.goal + off)
        speeds.append(flow.crowd.speed)
        if fl.walls:
            walls.append(flow.obstacles.segments + off)
        if i == 0:
            robot_ends = (flow.robot_start + off, flow.robot_goal + off)
        b = flow.bounds
        boxes.append([b[0] + off[0], b[1] + off[1], b[2] + off[0], b[3] + off[1]])
    n = sum(len(s) for s in starts)
    crowd = CrowdState.create(
        np.concatenate([np.zeros((0, 2)), *starts]), np.concatenate([np.zeros((0, 2)), *goals]),
        radius=np.full(n, sc.crowd.radius), mass=np.full(n, sc.crowd.mass),
        speed=np.concatenate([np.zeros(0), *speeds]),
    )  # fmt: skip
    return crowd, _segments(walls), boxes, robot_ends


def _synthetic_scene(sc: Scenario, seed: int, n_steps: int, world: WorldConfig) -> Scene:
    """The scenario's flows (seeded), obstacles and robots: everybody reactive."""
    walls, polygons = _obstacle_geometry(sc)
    n_free = sum(1 for r in sc.robots if r.start is None)
    crowd, flow_walls, boxes, (flow_starts, flow_goals) = _flow_crowd(sc, seed, n_free)
    walls = np.concatenate([walls, flow_walls])
    flows = sc.crowd.reactive.flows if sc.crowd.reactive else []
    walled = [(fl.kind, b) for fl, b in zip(flows, boxes, strict=True) if fl.walls]
    starts, goals, free = [], [], 0
    for i, r in enumerate(sc.robots):
        if r.start is not None:
            _check_inside_walls(i, {"start": r.start, "goal": r.goal}, walled)
            starts.append(r.start)
            goals.append(r.goal)
        else:  # the first flow's robot ends, in order
            starts.append(flow_starts[free])
            goals.append(flow_goals[free])
            free += 1
    starts, goals = np.asarray(starts, float), np.asarray(goals, float)
    pts = np.concatenate([starts, goals, walls.reshape(-1, 2), *polygons, crowd.position,
                          crowd.goal])  # fmt: skip
    lo, hi = pts.min(axis=0) - BOUNDS_MARGIN, pts.max(axis=0) + BOUNDS_MARGIN
    for b in boxes:
        lo = np.minimum(lo, [b[0], b[1]])
        hi = np.maximum(hi, [b[2], b[3]])
    reactive = sc.crowd.reactive
    return crowd_scene(
        crowd, robot_slots(starts, goals),
        model=reactive.model if reactive else "social_force",
        model_params=dict(reactive.params) if reactive else {},
        obstacles=Obstacles(walls, tuple(polygons)),
        bounds=(float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])), world=world,
        max_steps=n_steps, name=sc.name,
    )  # fmt: skip


def _dataset_scene(sc: Scenario, seed: int, n_steps: int, world: WorldConfig) -> Scene:
    """The scenario's recording (in memory, from ``start_frame``), its substitutes, obstacles
    and the reactive flows beside it."""
    ds = sc.crowd.dataset
    assert ds is not None
    tracks = source_tracks(sc)  # a malformed file fails here, naming file:line
    walls, polygons = _obstacle_geometry(sc)
    beside = None
    reactive = sc.crowd.reactive
    if reactive is not None and reactive.flows:  # reactive people beside the replay
        crowd, flow_walls, *_ = _flow_crowd(sc, seed)
        walls = np.concatenate([walls, flow_walls])
        beside = (crowd, make_model(reactive.model, **dict(reactive.params)))
    model, params = "replay", {}
    if ds.switch_radius is not None:  # replayed people turn reactive near a robot
        model = "mixed"
        params = {"switch_radius": ds.switch_radius, "switch_back": ds.switch_back,
                  "reactive": ds.switch_model}  # fmt: skip
    # a robot substituting nobody walks from its start to its goal (removing nobody)
    return replay_scene(
        tracks, robot_substitutes(sc, tracks, seed),
        starts=[None if r.start is None else list(r.start) for r in sc.robots],
        goals=[None if r.goal is None else list(r.goal) for r in sc.robots],
        observed_frames=OBSERVED_FRAMES if ds.observed else 1, model=model,
        model_params=params, obstacles=Obstacles(walls, tuple(polygons)), beside=beside,
        world=world, max_steps=n_steps, name=sc.name,
    )  # fmt: skip


def _check_inside_walls(i: int, points: dict, walled: list) -> None:
    """A robot's start and goal lie inside a walled flow's box (else the goal is unreachable
    and the run ends as a silent failure). No walled flow: no constraint."""
    if not walled:
        return
    for key, point in points.items():
        x, y = float(point[0]), float(point[1])
        if not any(b[0] < x < b[2] and b[1] < y < b[3] for _, b in walled):
            kind, b = walled[0]
            raise UserError(
                f"robots[{i}].{key} [{x:g}, {y:g}]: outside the walls of the {kind} flow "
                f"(x in ({b[0]:g}, {b[2]:g}), y in ({b[1]:g}, {b[3]:g})); the robot could not "
                f"get there (or set walls: false on the flow)"
            )
