"""The crowd environment as a PettingZoo ParallelEnv ("crowdsim_v0").

Agents are robots ("digit_0", ...) and optionally k pedestrians ("ped_<id>"). One env step is
0.4 s = one dataset frame = one Digit step: each robot's action is the planner's 8-waypoint
path relative to the robot (world axes, as in the training windows); the robot backend walks
it in lock-step with the Pymunk substeps. Pedestrian agents act with a velocity (2,).

Observation of every agent: exactly the planner's input,
``crowdsim.data.windows.Windows.observation()`` of one window (ego_past (8, 2), neighbours
(32, 8, 2), neighbour_mask (32, 8), goal (2,), heading ()), built with the same
:func:`~crowdsim.data.windows.gather_neighbours`, plus the agent's own ``velocity`` (2,).

Example:
    >>> import numpy as np
    >>> env = parallel_env()
    >>> obs, infos = env.reset(seed=0)
    >>> sorted(obs["digit_0"]), obs["digit_0"]["neighbours"].shape
    (['ego_past', 'goal', 'heading', 'neighbour_mask', 'neighbours', 'velocity'], (32, 8, 2))
    >>> goal = obs["digit_0"]["goal"]
    >>> straight = np.linspace(0.4, 3.2, 8)[:, None] * goal / np.linalg.norm(goal)
    >>> obs, rewards, terms, truncs, infos = env.step({"digit_0": straight.astype(np.float32)})
    >>> infos["digit_0"]["progress"] > 0
    True
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import gymnasium
import numpy as np
from pettingzoo import ParallelEnv

from crowdsim.backend import RobotBackend, make_backend
from crowdsim.data.location import resolve_data_dir
from crowdsim.data.reader import read_tracks
from crowdsim.data.scenes import scene_by_name
from crowdsim.data.windows import (
    FUTURE_LEN,
    MAX_NEIGHBOURS,
    NEIGHBOUR_RADIUS,
    PAST_LEN,
    gather_neighbours,
)
from crowdsim.env_config import EnvConfig
from crowdsim.errors import CrowdsimError, UserError
from crowdsim.flows import make_flow
from crowdsim.pedestrians import CrowdState, make_model
from crowdsim.pedestrians.replay import ReplayModel
from crowdsim.substitution import Substitution, substitute
from crowdsim.world import Obstacles, World, WorldConfig
from robot.limits import DEFAULT_LIMITS, LocomotionLimits

ACTION_LIMIT = 8.0  # m: waypoints farther than this from the robot are clipped
PED_SPEED_LIMIT = 2.5  # m/s: pedestrian-agent velocity actions are clipped to this


def parallel_env(**config: Any) -> CrowdEnv:
    """Create the environment; with no arguments a small synthetic crossing with one robot."""
    return CrowdEnv(EnvConfig.from_kwargs(**config))


def path_stl_violation(
    path: np.ndarray, heading: float, step_time: float, limits: LocomotionLimits = DEFAULT_LIMITS
) -> tuple[float, float]:
    """ReLU(-robustness) of the seed paper's locomotion specs on a relative path (8, 2).

    phi_vel: always v_min <= v_sag <= v_max and |v_lat| <= v_lat_max; phi_dtheta: always
    |heading change| < dth_max, where step k's heading is the direction of waypoint k-1 -> k
    (waypoint 0 = the robot, heading 0 = its current heading) and v_sag / v_lat are the step's
    velocity in the frame of the previous heading.
    """
    pts = np.concatenate([np.zeros((1, 2)), np.asarray(path, float).reshape(-1, 2)])
    d = np.diff(pts, axis=0)
    moving = np.linalg.norm(d, axis=1) > 1e-6
    theta = np.empty(d.shape[0])
    prev = heading
    for k in range(d.shape[0]):  # 8 steps: a loop keeps "heading held while standing" simple
        theta[k] = math.atan2(d[k, 1], d[k, 0]) if moving[k] else prev
        prev = theta[k]
    before = np.concatenate([[heading], theta[:-1]])
    dth = np.arctan2(np.sin(theta - before), np.cos(theta - before))
    c, s = np.cos(before), np.sin(before)
    v = d / step_time
    v_sag = c * v[:, 0] + s * v[:, 1]
    v_lat = -s * v[:, 0] + c * v[:, 1]
    rho_vel = min(
        np.min(limits.v_sag_max - v_sag), np.min(v_sag - limits.v_sag_min),
        np.min(limits.v_lat_max - np.abs(v_lat)),
    )  # fmt: skip
    rho_dth = float(np.min(limits.dth_max - np.abs(dth)))
    return max(0.0, -float(rho_vel)), max(0.0, -rho_dth)


@dataclass
class _Scene:
    world: World
    bounds: tuple[float, float, float, float]
    robot_start: np.ndarray  # (m, 2)
    robot_goal: np.ndarray  # (m, 2)
    robot_heading: np.ndarray  # (m,)
    ped_agents: np.ndarray  # crowd indices of pedestrian agents
    substitution: Substitution | None = None
    replay: ReplayModel | None = None
    max_steps: int = 100


class CrowdEnv(ParallelEnv):
    """Robots (and optionally pedestrians) as agents in a Pymunk crowd world."""

    metadata = {"name": "crowdsim_v0", "render_modes": [], "is_parallelizable": True}

    def __init__(self, config: EnvConfig | None = None) -> None:
        self.config = config or EnvConfig()
        self.config.validate()
        self.render_mode = None
        self.limits = DEFAULT_LIMITS
        self._rng = np.random.default_rng(self.config.seed)
        self._scene = self._build_scene(np.random.default_rng(self.config.seed or 0))
        cfg = self.config
        robots = [f"digit_{i}" for i in range(cfg.n_robots)]
        crowd_ids = self._scene.world.crowd.ids
        peds = [f"ped_{int(crowd_ids[j])}" for j in self._scene.ped_agents]
        self.possible_agents = robots + peds
        self.agents: list[str] = []
        self._robot_names = robots
        self._ped_names = peds
        self._backends: list[RobotBackend] = [
            make_backend(cfg.backend, **cfg.backend_params) for _ in robots
        ]
        for backend in self._backends:  # optional: backends whose bodies meet the walls
            if hasattr(backend, "set_obstacles"):
                backend.set_obstacles(self._scene.world.obstacles)
        self._obs_space = gymnasium.spaces.Dict(
            {
                "ego_past": gymnasium.spaces.Box(-np.inf, np.inf, (PAST_LEN, 2), np.float32),
                "neighbours": gymnasium.spaces.Box(
                    -np.inf, np.inf, (MAX_NEIGHBOURS, PAST_LEN, 2), np.float32
                ),
                "neighbour_mask": gymnasium.spaces.Box(0, 1, (MAX_NEIGHBOURS, PAST_LEN), bool),
                "goal": gymnasium.spaces.Box(-np.inf, np.inf, (2,), np.float32),
                "heading": gymnasium.spaces.Box(-np.pi, np.pi, (), np.float32),
                "velocity": gymnasium.spaces.Box(-np.inf, np.inf, (2,), np.float32),
            }
        )
        self._robot_action = gymnasium.spaces.Box(
            -ACTION_LIMIT, ACTION_LIMIT, (FUTURE_LEN, 2), np.float32
        )
        self._ped_action = gymnasium.spaces.Box(-PED_SPEED_LIMIT, PED_SPEED_LIMIT, (2,), np.float32)

    # --- scene construction -------------------------------------------------------------
    def _world_config(self) -> WorldConfig:
        c = self.config
        return WorldConfig(
            step_time=c.step_time, substep=c.substep, robot_radius=c.robot_radius,
            robots_visible=c.robots_visible, leave_at_goal=self._leave_at_goal(),
        )  # fmt: skip

    def _leave_at_goal(self) -> bool:
        if self.config.leave_at_goal is not None:
            return bool(self.config.leave_at_goal)
        return self.config.scene in ("crossing", "corridor")  # streams exit; a circle stays

    def _build_scene(self, rng: np.random.Generator) -> _Scene:
        cfg = self.config
        model_name = cfg.resolved_model()
        if cfg.is_dataset:
            return self._dataset_scene(model_name)
        if cfg.scene == "custom":
            crowd, obstacles, bounds, starts, goals = _custom_scene(cfg.custom, cfg.n_robots)
        else:
            flow = make_flow(cfg.scene, cfg.n_pedestrians, rng, cfg.n_robots)
            crowd, obstacles, bounds = flow.crowd, flow.obstacles, flow.bounds
            starts, goals = flow.robot_start, flow.robot_goal
        starts, goals = self._override_robots(starts, goals)
        _check_scene(crowd, obstacles, bounds, starts, goals, cfg.robot_radius)
        model = make_model(model_name, **cfg.model_params)
        world = World(crowd, model, obstacles, cfg.n_robots, self._world_config())
        d = goals - starts
        k = min(cfg.pedestrian_agents, crowd.n)
        if cfg.pedestrian_agents > crowd.n:
            raise UserError(
                f"pedestrian_agents={cfg.pedestrian_agents} but the scene has {crowd.n} pedestrians"
            )
        return _Scene(
            world, bounds, starts, goals, np.arctan2(d[:, 1], d[:, 0]), np.arange(k),
            max_steps=cfg.max_steps or 100,
        )  # fmt: skip

    def _override_robots(self, starts: np.ndarray, goals: np.ndarray) -> tuple:
        cfg = self.config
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

    def _dataset_scene(self, model_name: str) -> _Scene:
        cfg = self.config
        scene = scene_by_name(cfg.scene)
        if cfg.recording >= len(scene.recordings):
            raise UserError(
                f"scene {scene.name} has {len(scene.recordings)} recording(s); "
                f"recording must be < {len(scene.recordings)}"
            )
        root = resolve_data_dir(cfg.data_dir)
        tracks = read_tracks(root / "all_data" / f"{scene.recordings[cfg.recording].value}.txt")
        sub = substitute(tracks, cfg.substitute)
        replay = ReplayModel(sub.remaining, start_row=sub.start_row)
        if model_name in ("replay", "mixed"):
            model = make_model(model_name, replay=replay, **cfg.model_params)
        else:  # a reactive model on a dataset scene: everybody reactive from the first frame
            params = {"reactive": model_name, "switch_radius": float("inf"),
                      "reactive_params": cfg.model_params}  # fmt: skip
            model = make_model("mixed", replay=replay, **params)
        crowd = replay.initial_crowd()
        pts = tracks.positions[tracks.present]
        lo, hi = pts.min(axis=0) - 2.0, pts.max(axis=0) + 2.0
        bounds = (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))
        starts, goals = self._override_robots(sub.start[None], sub.goal[None])
        _check_scene(None, Obstacles(), bounds, starts, goals, cfg.robot_radius)
        world = World(crowd, model, Obstacles(), 1, self._world_config())
        gt = sub.ground_truth
        d = gt[min(1, len(gt) - 1)] - gt[0]
        heading = np.array([math.atan2(d[1], d[0])])
        remaining = replay.n_rows - 1 - sub.start_row
        max_steps = cfg.max_steps or max(1, min(2 * len(gt), remaining))
        k = cfg.pedestrian_agents
        present = replay.first <= sub.start_row
        alive = present & (replay.last > sub.start_row)
        order = np.lexsort((replay.ids, -(replay.last - sub.start_row)))
        chosen = np.array([j for j in order if alive[j]][:k], dtype=np.int64)
        if chosen.size < k:
            raise UserError(f"pedestrian_agents={k} but only {chosen.size} pedestrians are present")
        return _Scene(
            world, bounds, starts, goals, heading, np.sort(chosen), sub, replay, max_steps
        )

    # --- spaces ---------------------------------------------------------------------------
    @functools.cache  # noqa: B019 - one env, a handful of agents
    def observation_space(self, agent: str) -> gymnasium.spaces.Space:
        return self._obs_space

    @functools.cache  # noqa: B019
    def action_space(self, agent: str) -> gymnasium.spaces.Space:
        if agent in self._robot_names:
            return self._robot_action
        if agent in self._ped_names:
            return self._ped_action
        raise UserError(f"unknown agent {agent!r}; agents: {', '.join(self.possible_agents)}")

    # --- episode --------------------------------------------------------------------------
    def reset(
        self, seed: int | None = None, options: dict | None = None
    ) -> tuple[dict[str, dict], dict[str, dict]]:
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        cfg = self.config
        scene = self._scene
        world = scene.world
        crowd = None
        if not cfg.is_dataset and cfg.scene != "custom":
            flow = make_flow(cfg.scene, cfg.n_pedestrians, self._rng, cfg.n_robots)
            crowd = flow.crowd
        world.reset(self._rng, robot_positions=scene.robot_start, crowd=crowd)
        self._robot_state = np.zeros((cfg.n_robots, 6))
        for r, backend in enumerate(self._backends):
            s = backend.reset(scene.robot_start[r].copy(), float(scene.robot_heading[r]), self._rng)
            self._robot_state[r] = s.as_array()
        world.robot_state = self._robot_state[:, [0, 1, 3, 4]].copy()
        self._goal = scene.robot_goal.copy()
        self._steps = 0
        self.agents = list(self.possible_agents)
        self._alive = np.ones(cfg.n_robots, bool)
        self._ped_alive = np.ones(len(self._ped_names), bool)
        self._errors: list[float] = []
        n_ent = world.crowd.n + cfg.n_robots
        self._hist = np.zeros((PAST_LEN, n_ent, 2))
        self._hmask = np.zeros((PAST_LEN, n_ent), bool)
        if scene.replay is not None:
            self._prefill_history(scene)
        self._write_current(world)
        # robots have stood still at their start for the last 3.2 s
        m0 = world.crowd.n
        self._hist[:, m0:] = scene.robot_start[None]
        self._hmask[:, m0:] = True
        self._ped_goal = world.crowd.goal[scene.ped_agents].copy()
        obs = {a: self._observe(a) for a in self.agents}
        infos = {a: {"step": 0} for a in self.agents}
        return obs, infos

    def _prefill_history(self, scene: _Scene) -> None:
        rep = scene.replay
        for back in range(PAST_LEN - 1, 0, -1):
            row = rep.start_row - back
            if row < 0:
                continue
            present = (rep.first <= row) & (row <= rep.last)
            slot = PAST_LEN - 1 - back  # slots 0..6 = rows start-7 .. start-1; 7 = now
            n = rep.ids.size
            self._hist[slot, :n] = np.nan_to_num(rep.positions[row])
            self._hmask[slot, :n] = present

    def _push_history(self, world: World) -> None:
        self._hist[:-1] = self._hist[1:]
        self._hmask[:-1] = self._hmask[1:]
        self._write_current(world)

    def _write_current(self, world: World) -> None:
        n = world.crowd.n
        self._hist[-1, :n] = np.where(world.crowd.active[:, None], world.crowd.position, 0.0)
        self._hmask[-1, :n] = world.crowd.active
        self._hist[-1, n:] = self._robot_state[:, :2]
        self._hmask[-1, n:] = True

    def _entity(self, agent: str) -> int:
        if agent in self._robot_names:
            return self._scene.world.crowd.n + self._robot_names.index(agent)
        return int(self._scene.ped_agents[self._ped_names.index(agent)])

    def _observe(self, agent: str) -> dict[str, np.ndarray]:
        world = self._scene.world
        e = self._entity(agent)
        ego_now = self._hist[-1, e]
        present_now = self._hmask[-1].copy()
        present_now[e] = False
        others = np.flatnonzero(present_now)
        neigh, mask = gather_neighbours(
            ego_now, self._hist[:, others].transpose(1, 0, 2), self._hmask[:, others].T,
            NEIGHBOUR_RADIUS, MAX_NEIGHBOURS,
        )  # fmt: skip
        past = np.where(self._hmask[:, e, None], self._hist[:, e], ego_now) - ego_now
        if agent in self._robot_names:
            r = self._robot_names.index(agent)
            goal = self._goal[r] - ego_now
            heading = self._robot_state[r, 2]
            velocity = self._robot_state[r, 3:5]
        else:
            goal = world.crowd.goal[e] - ego_now
            velocity = world.crowd.velocity[e]
            heading = math.atan2(velocity[1], velocity[0]) if np.hypot(*velocity) > 1e-3 else 0.0
        return {
            "ego_past": past.astype(np.float32),
            "neighbours": neigh.astype(np.float32),
            "neighbour_mask": mask,
            "goal": goal.astype(np.float32),
            "heading": np.asarray(heading, dtype=np.float32),
            "velocity": np.asarray(velocity, dtype=np.float32),
        }

    def _clean_action(self, agent: str, action: Any) -> tuple[np.ndarray, bool, bool]:
        space = self.action_space(agent)
        try:
            a = np.asarray(action, dtype=np.float64).reshape(space.shape)
        except (TypeError, ValueError):
            raise UserError(
                f"action for {agent} must have shape {space.shape}, got {np.shape(action)}"
            ) from None
        nonfinite = not np.isfinite(a).all()
        if nonfinite:  # NaN/inf: hold (robots keep their position, pedestrians stop)
            a = np.where(np.isfinite(a), a, 0.0)
            if agent in self._robot_names:
                a = np.zeros(space.shape)
        clipped = np.clip(a, space.low, space.high)
        return clipped, bool(nonfinite), bool((clipped != a).any())

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        cfg = self.config
        scene = self._scene
        world = scene.world
        unknown = set(actions) - set(self.possible_agents)
        if unknown:
            raise UserError(
                f"actions for unknown agent(s) {sorted(unknown)}; agents: {self.agents}"
            )
        flags: dict[str, dict[str, bool]] = {}
        paths = np.zeros((cfg.n_robots, FUTURE_LEN, 2))
        stl = np.zeros((cfg.n_robots, 2))
        for r, name in enumerate(self._robot_names):
            if not self._alive[r]:
                continue
            a, nonfinite, clipped = self._clean_action(name, actions.get(name, np.zeros((8, 2))))
            flags[name] = {"action_nonfinite": nonfinite, "action_clipped": clipped}
            paths[r] = a
            stl[r] = path_stl_violation(a, self._robot_state[r, 2], cfg.step_time, self.limits)
        ped_idx, ped_vel = [], []
        for p, name in enumerate(self._ped_names):
            if not self._ped_alive[p]:
                continue
            a, nonfinite, clipped = self._clean_action(name, actions.get(name, np.zeros(2)))
            flags[name] = {"action_nonfinite": nonfinite, "action_clipped": clipped}
            ped_idx.append(scene.ped_agents[p])
            ped_vel.append(a)
        if ped_idx:
            world.command(np.array(ped_idx), np.array(ped_vel))
        else:
            world.command(np.zeros(0, np.int64), np.zeros((0, 2)))

        dist_before = np.linalg.norm(self._goal - self._robot_state[:, :2], axis=1)
        ped_dist_before = self._ped_distances()
        world.begin_step()
        peds = world.pedestrians()
        for r, backend in enumerate(self._backends):
            if self._alive[r]:
                backend.begin_step(self._robot_state[r, :2] + paths[r], self._goal[r], peds)
        dt = world.clock.dt
        for _ in range(world.clock.substeps):
            nxt = world.robot_state.copy()
            nxt[~self._alive, 2:] = 0.0
            for r, backend in enumerate(self._backends):
                if not self._alive[r]:
                    continue
                s = backend.advance(dt, peds).as_array()
                if not np.isfinite(s).all():
                    raise CrowdsimError(
                        f"robot backend {cfg.backend!r} returned a non-finite state"
                    )
                self._robot_state[r] = s
                nxt[r] = s[[0, 1, 3, 4]]
            world.substep(nxt)
            peds = world.pedestrians()
        backend_info = [
            b.end_step() if self._alive[r] else {} for r, b in enumerate(self._backends)
        ]
        self._steps += 1
        self._push_history(world)
        contacts = world.contacts

        obs, rew, term, trunc, infos = {}, {}, {}, {}, {}
        timeout = self._steps >= scene.max_steps
        dist_after = np.linalg.norm(self._goal - self._robot_state[:, :2], axis=1)
        ped_pairs = contacts.ped_ped
        shared = {
            "step": self._steps,
            "time": self._steps * cfg.step_time,
            "ped_ped_contacts": len(ped_pairs),
            "ped_wall_contacts": len(contacts.ped_wall),
            "wall_corrections": contacts.wall_corrections,
            "pedestrians_present": int(world.crowd.active.sum()),
            "nan_events": world.nan_events,
        }
        w = cfg.reward
        for r, name in enumerate(self._robot_names):
            if not self._alive[r]:
                continue
            hit_peds = sorted(pid for rr, pid in contacts.robot_ped if rr == r)
            hit_wall = r in contacts.robot_wall
            collided = bool(hit_peds) or hit_wall
            reached = bool(dist_after[r] < cfg.goal_radius)
            fell = bool(self._robot_state[r, 5] > 0.5)
            progress = float(dist_before[r] - dist_after[r])
            reward = w.progress * progress - w.stl * float(stl[r].sum())
            reward -= w.collision * collided
            reward += w.goal * reached
            info = {
                **shared,
                "distance_to_goal": float(dist_after[r]),
                "progress": progress,
                "speed": float(np.hypot(*self._robot_state[r, 3:5])),
                "collision": collided,
                "robot_ped_contacts": hit_peds,
                "robot_wall_contact": hit_wall,
                "min_clearance": float(contacts.min_clearance[r]),
                "stl_velocity_violation": float(stl[r, 0]),
                "stl_heading_violation": float(stl[r, 1]),
                "reached_goal": reached,
                "fell": fell,
                "backend": backend_info[r],
                **flags[name],
            }
            if scene.substitution is not None:
                info.update(self._displacement(r))
            done = reached or fell or (collided and cfg.terminate_on_collision)
            obs[name] = self._observe(name)
            rew[name] = float(reward)
            term[name] = bool(done)
            trunc[name] = bool(timeout and not done)
            infos[name] = info
            if done or timeout:
                self._alive[r] = False
        all_robots_done = not self._alive.any()
        ped_dist_after = self._ped_distances()
        for p, name in enumerate(self._ped_names):
            if not self._ped_alive[p]:
                continue
            j = scene.ped_agents[p]
            pid = int(world.crowd.ids[j])
            hit = any(pid in pair for pair in ped_pairs) or any(
                q == pid for _, q in contacts.robot_ped
            )
            reached = bool(ped_dist_after[p] < cfg.goal_radius)
            gone = not bool(world.crowd.active[j])
            progress = float(ped_dist_before[p] - ped_dist_after[p])
            obs[name] = self._observe(name)
            rew[name] = float(w.progress * progress - w.collision * hit + w.goal * reached)
            term[name] = bool(reached or gone)
            trunc[name] = bool((timeout or all_robots_done) and not term[name])
            infos[name] = {**shared, "progress": progress, "collision": bool(hit),
                           "distance_to_goal": float(ped_dist_after[p]), **flags[name]}  # fmt: skip
            if term[name] or trunc[name]:
                self._ped_alive[p] = False
        self.agents = [a for a in self.agents if a in obs and not (term[a] or trunc[a])]
        return obs, rew, term, trunc, infos

    def _ped_distances(self) -> np.ndarray:
        crowd = self._scene.world.crowd
        idx = self._scene.ped_agents
        return np.linalg.norm(crowd.goal[idx] - crowd.position[idx], axis=1)

    def _displacement(self, r: int) -> dict[str, Any]:
        sub = self._scene.substitution
        gt = sub.ground_truth_at(self._steps)
        out: dict[str, Any] = {"substituted_id": sub.ped_id}
        if gt is not None:
            err = float(np.linalg.norm(self._robot_state[r, :2] - gt))
            self._errors.append(err)
            out["displacement_error"] = err
        if self._errors:
            out["ade"] = float(np.mean(self._errors))
            out["fde"] = self._errors[-1]
        return out

    # --- accessors for runners, recorders and tests ----------------------------------------
    @property
    def world(self) -> World:
        return self._scene.world

    @property
    def substitution(self) -> Substitution | None:
        return self._scene.substitution

    @property
    def backends(self) -> list[RobotBackend]:
        return self._backends

    @property
    def robot_states(self) -> np.ndarray:
        """(m, 6) [x, y, heading, vx, vy, fell] of every robot."""
        return self._robot_state.copy()

    @property
    def robot_goals(self) -> np.ndarray:
        return self._goal.copy()

    @property
    def max_steps(self) -> int:
        return self._scene.max_steps

    def state(self) -> np.ndarray:
        """Global state: robots (m, 6) then active pedestrians [x, y, vx, vy], flattened."""
        return np.concatenate([self._robot_state.ravel(), self.world.pedestrians().ravel()])

    def render(self) -> None:
        return None

    def close(self) -> None:
        return None


def _custom_scene(custom: dict[str, Any], n_robots: int) -> tuple:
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
        radius = np.array([p.get("radius", 0.25) for p in peds], float)
        mass = np.array([p.get("mass", 70.0) for p in peds], float)
        speed = np.array([p.get("speed", 1.34) for p in peds], float)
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


def _check_scene(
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
