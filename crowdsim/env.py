"""The crowd environment as a PettingZoo ParallelEnv ("crowdsim_v0").

Agents are robots ("digit_0", ...) and optionally k pedestrians ("ped_<id>"). One env step is
0.4 s = one dataset frame = one Digit step: each robot's action is the planner's 8-waypoint
path relative to the robot (world axes, as in the training windows); the robot backend walks
it in lock-step with the Pymunk substeps (:mod:`crowdsim.lockstep`). Pedestrian agents act
with a velocity (2,). ``normalize_actions=True`` puts both in [-1, 1] (:mod:`crowdsim.actions`).

Observation of every agent (:data:`crowdsim.obs_spec.OBSERVATION_SPEC`): the planner's input,
``crowdsim.data.windows.Windows.observation()`` of one window (ego_past (8, 2), neighbours
(32, 8, 2), neighbour_mask (32, 8), goal (2,), heading (1,)), built from the rolling
:class:`~crowdsim.data.history.History` with the same
:func:`~crowdsim.data.windows.gather_neighbours`, plus the agent's own ``velocity`` (2,); or
all of it as one float32 vector (``flatten_observation=True``).

Infos carry the same numeric keys (:data:`crowdsim.env_infos.INFO_KEYS`) for every agent at
reset and at every step; structured details (the backend's report, contact lists) come from
:meth:`details`. Rewards are :func:`crowdsim.rewards.robot_reward` of each robot's
:class:`~crowdsim.rewards.RobotOutcome`. The env pickles and deep-copies: the copy rebuilds
itself from its config and replays the episode so far, so it continues it bitwise.

Example:
    >>> import numpy as np
    >>> from crowdsim.env_infos import INFO_KEYS
    >>> env = parallel_env()
    >>> obs, infos = env.reset(seed=0)
    >>> sorted(obs["digit_0"]), obs["digit_0"]["neighbours"].shape
    (['ego_past', 'goal', 'heading', 'neighbour_mask', 'neighbours', 'velocity'], (32, 8, 2))
    >>> goal = obs["digit_0"]["goal"]
    >>> straight = np.linspace(0.4, 3.2, 8)[:, None] * goal / np.linalg.norm(goal)
    >>> obs, rewards, terms, truncs, infos = env.step({"digit_0": straight.astype(np.float32)})
    >>> infos["digit_0"]["progress"] > 0, sorted(infos["digit_0"]) == sorted(INFO_KEYS)
    (True, True)
"""

from __future__ import annotations

import copy
import functools
import math
from dataclasses import dataclass, field
from typing import Any

import gymnasium
import numpy as np
from pettingzoo import ParallelEnv

from crowdsim import actions as act
from crowdsim.backend import RobotBackend, RobotStates, make_backend
from crowdsim.data.windows import FUTURE_LEN
from crowdsim.env_config import EnvConfig
from crowdsim.env_history import start_history, write_history
from crowdsim.env_infos import full_info, outcome_info
from crowdsim.env_scene import EnvScene, build_scene
from crowdsim.errors import UserError
from crowdsim.flows import make_flow
from crowdsim.lockstep import advance
from crowdsim.obs_spec import OBSERVATION_SPEC
from crowdsim.rewards import RobotOutcome, pedestrian_reward, robot_reward
from crowdsim.scene import Scene
from crowdsim.substitution import Substitution
from crowdsim.world import World
from planners.stl import path_margins
from robot.limits import envelope

ACTION_LIMIT = act.ACTION_LIMIT
PED_SPEED_LIMIT = act.PED_SPEED_LIMIT
ROUTE_MARGIN = 0.25  # m kept beyond the robot disc and the wall when routing round obstacles

PED_STATE = 5  # per pedestrian in state(): x, y, vx, vy, present


def parallel_env(**config: Any) -> CrowdEnv:
    """Create the environment; with no arguments a small synthetic crossing with one robot."""
    return CrowdEnv(EnvConfig.from_kwargs(**config))


@dataclass
class _Tape:
    """What an episode is a function of: the generator at its reset and every action since."""

    rng_state: dict
    options: dict | None
    actions: list[dict[str, np.ndarray]] = field(default_factory=list)


class CrowdEnv(ParallelEnv):
    """Robots (and optionally pedestrians) as agents in a Pymunk crowd world."""

    metadata = {
        "name": "crowdsim_v0",
        "render_modes": ["rgb_array", "human"],
        "render_fps": 2.5,  # one frame per 0.4 s step
        "is_parallelizable": True,
    }

    def __init__(self, config: EnvConfig | None = None, scene: Scene | None = None) -> None:
        """``scene``: a :class:`~crowdsim.scene.Scene` to run instead of ``config``'s own
        (the config still gives backends, observations, rewards; its n_robots must match)."""
        self.config = config or EnvConfig()
        self.config.validate()
        cfg = self.config
        if scene is not None and scene.n_robots != cfg.n_robots:
            raise UserError(f"scene has {scene.n_robots} robot slot(s) but n_robots={cfg.n_robots}")
        self._given_scene = scene  # kept as given: a pickled env rebuilds from it
        self.render_mode = cfg.render_mode
        self.limits = envelope(cfg.envelope)  # robot.limits: None is DEFAULT_LIMITS
        self._rng = np.random.default_rng(cfg.seed)
        self._routed: dict[int, np.ndarray] = {}
        if scene is None:
            self._scene = build_scene(cfg, np.random.default_rng(cfg.seed or 0))
        else:  # the episodes run on a copy (its model's state changes as they go); the
            # backends are the caller's own (a runner reads its stacks)
            memo = {id(s.backend): s.backend for s in scene.robots if s.backend is not None}
            self._scene = EnvScene(copy.deepcopy(scene, memo))
        robots = [f"digit_{i}" for i in range(cfg.n_robots)]
        crowd_ids = self._scene.world.crowd.ids
        peds = [f"ped_{int(crowd_ids[j])}" for j in self._scene.ped_agents]
        self.possible_agents = robots + peds
        self.agents: list[str] = []
        self._robot_names = robots
        self._ped_names = peds
        self._robot_index = {name: r for r, name in enumerate(robots)}
        self._ped_index = {name: p for p, name in enumerate(peds)}
        self._backends: list[RobotBackend] = [
            slot.backend if slot.backend is not None
            else make_backend(cfg.backend, **cfg.backend_params)
            for slot in self._scene.robots
        ]  # fmt: skip
        for backend in self._backends:  # optional: backends whose bodies meet the walls
            if hasattr(backend, "set_obstacles"):
                backend.set_obstacles(self._scene.world.obstacles)
        self._obs_space = OBSERVATION_SPEC.space(cfg.flatten_observation)
        self._robot_action = act.robot_action_space(cfg.normalize_actions, cfg.flatten_action)
        self._ped_action = act.pedestrian_action_space(cfg.normalize_actions)
        n_state = cfg.n_robots * RobotStates.WIDTH + self._scene.world.crowd.n * PED_STATE
        self.state_space = gymnasium.spaces.Box(-np.inf, np.inf, (n_state,), np.float32)
        self._max_progress = act.max_step_progress(self.limits)
        self._tape: _Tape | None = None
        self._details: dict[str, dict[str, Any]] = {}
        self._renderer: Any = None
        self._steps = 0

    # --- spaces ---------------------------------------------------------------------------
    def _check_agent(self, agent: str) -> None:
        if agent not in self._robot_index and agent not in self._ped_index:
            raise UserError(f"unknown agent {agent!r}; agents: {', '.join(self.possible_agents)}")

    @functools.cache  # noqa: B019 - one env, a handful of agents
    def observation_space(self, agent: str) -> gymnasium.spaces.Space:
        self._check_agent(agent)
        return self._obs_space

    @functools.cache  # noqa: B019
    def action_space(self, agent: str) -> gymnasium.spaces.Space:
        self._check_agent(agent)
        return self._robot_action if agent in self._robot_index else self._ped_action

    # --- episode --------------------------------------------------------------------------
    def reset(
        self, seed: int | None = None, options: dict | None = None
    ) -> tuple[dict[str, Any], dict[str, dict]]:
        if seed is not None:
            if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
                raise UserError(f"reset(seed={seed!r}): seed must be an integer >= 0 or None")
            self._rng = np.random.default_rng(seed)
        self._tape = _Tape(copy.deepcopy(self._rng.bit_generator.state), copy.deepcopy(options))
        cfg = self.config
        scene = self._scene
        world = scene.new_world()
        crowd = None
        if scene.redraw is not None:  # a synthetic flow: new people every episode
            crowd = make_flow(*scene.redraw, self._rng, cfg.n_robots).crowd
        world.reset(self._rng, robot_positions=scene.robot_start, crowd=crowd)
        self._robots = RobotStates.zeros(cfg.n_robots)
        for r, backend in enumerate(self._backends):
            start, heading = scene.robot_start[r].copy(), float(scene.robot_heading[r])
            self._robots[r] = backend.reset(start, heading, self._rng)
        world.robot_state = self._robots.proxy()
        self._routed: dict[int, np.ndarray] = {}  # route goals of the robots' current states
        self._goal = scene.robot_goal.copy()
        self._paths_world = np.full((cfg.n_robots, FUTURE_LEN, 2), np.nan)
        self._steps = 0
        self.agents = list(self.possible_agents)
        self._alive = np.ones(cfg.n_robots, bool)
        self._ped_alive = np.ones(len(self._ped_names), bool)
        self._robot_ended = np.zeros(cfg.n_robots, bool)  # terminated (not truncated)
        self._errors: dict[int, list[float]] = {r: [] for r in range(cfg.n_robots)}
        self._history = start_history(scene.scene, world, self._robots.position)
        self._ped_goal = world.crowd.goal[scene.ped_agents].copy()
        obs = {a: self._observe(a) for a in self.agents}
        infos = {a: self._reset_info(a) for a in self.agents}
        self._details = {a: {} for a in self.agents}
        if self._renderer is None and self.render_mode == "human":  # record from frame 0
            from crowdsim.render.env_view import make_renderer

            self._renderer = make_renderer(self.render_mode, self)
        elif self._renderer is not None:
            self._renderer.reset(self)
        return obs, infos

    def _entity(self, agent: str) -> int:
        if agent in self._robot_index:
            return self._scene.world.crowd.n + self._robot_index[agent]
        return int(self._scene.ped_agents[self._ped_index[agent]])

    def _observe(self, agent: str) -> Any:
        world = self._scene.world
        e = self._entity(agent)
        past, neigh, mask = self._history.window(e)
        ego_now = self._history.now(e)
        if agent in self._robot_index:
            r = self._robot_index[agent]
            goal = self._step_goal(r) - ego_now
            heading = self._robots.heading[r]
            velocity = self._robots.velocity[r]
        else:
            goal = world.crowd.goal[e] - ego_now
            velocity = world.crowd.velocity[e]
            heading = math.atan2(velocity[1], velocity[0]) if np.hypot(*velocity) > 1e-3 else 0.0
        obs = {
            "ego_past": past.astype(np.float32),
            "neighbours": neigh.astype(np.float32),
            "neighbour_mask": mask.astype(np.float32),
            "goal": goal.astype(np.float32),
            "heading": np.array([heading], dtype=np.float32),
            "velocity": np.asarray(velocity, dtype=np.float32),
        }
        return OBSERVATION_SPEC.flatten(obs) if self.config.flatten_observation else obs

    def _robot_path(self, r: int, action: np.ndarray) -> np.ndarray:
        if self.config.normalize_actions:
            return act.normalized_path(action, float(self._robots.heading[r]), self.limits)
        return action.reshape(FUTURE_LEN, 2)

    def _stl_violations(self, paths: np.ndarray, live: np.ndarray) -> np.ndarray:
        """(m, 2) ReLU(-rho) of phi_vel, phi_dth of each live robot's commanded path: the
        exact robustness of planners.stl's specifications (its closed form, in NumPy)."""
        out = np.zeros((paths.shape[0], 2))
        if live.any():
            rho = path_margins(paths[live], self._robots.heading[live], self.limits)
            out[live] = np.maximum(-np.stack([rho["velocity"], rho["heading"]], -1), 0.0)
        return out

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        cfg = self.config
        scene = self._scene
        world = scene.world
        if getattr(self, "_alive", None) is None:
            raise UserError("step() before reset(): call env.reset(seed=...) first")
        unknown = set(actions) - set(self.possible_agents)
        if unknown:
            raise UserError(
                f"actions for unknown agent(s) {sorted(unknown)}; agents: {self.agents}"
            )
        flags: dict[str, tuple[bool, bool]] = {}
        taken: dict[str, np.ndarray] = {}
        paths = np.zeros((cfg.n_robots, FUTURE_LEN, 2))
        for r, name in enumerate(self._robot_names):
            if not self._alive[r]:
                continue
            a, nonfinite, clipped = act.clean_action(
                name, actions.get(name, np.zeros(self._robot_action.shape)), self._robot_action,
                hold_on_nonfinite=True,
            )  # fmt: skip
            flags[name] = (nonfinite, clipped)
            taken[name] = a
            if not nonfinite:  # NaN/inf: the robot holds its position (path 0)
                paths[r] = self._robot_path(r, a)
        stl = self._stl_violations(paths, self._alive)
        ped_idx, ped_vel = [], []
        for p, name in enumerate(self._ped_names):
            if not self._ped_alive[p]:
                continue
            a, nonfinite, clipped = act.clean_action(
                name, actions.get(name, np.zeros(2)), self._ped_action, hold_on_nonfinite=False
            )
            flags[name] = (nonfinite, clipped)
            taken[name] = a
            ped_idx.append(scene.ped_agents[p])
            ped_vel.append(a * PED_SPEED_LIMIT if cfg.normalize_actions else a)
        if self._tape is not None:
            self._tape.actions.append(taken)
        self._paths_world = self._robots.position[:, None] + paths
        self._paths_world[~self._alive] = np.nan
        if ped_idx:
            world.command(np.array(ped_idx), np.array(ped_vel))
        else:
            world.command(np.zeros(0, np.int64), np.zeros((0, 2)))

        dist_before = np.linalg.norm(self._goal - self._robots.position, axis=1)
        ped_dist_before = self._ped_distances()
        goals = np.array([self._step_goal(r) for r in range(len(self._goal))]).reshape(-1, 2)
        backend_info = advance(world, self._backends, self._robots, self._alive, paths, goals)
        self._routed = {}  # the robots moved: their routes change
        self._steps += 1
        write_history(self._history, world, self._robots.position, push=True)
        return self._finish_step(
            world, flags, stl, dist_before, ped_dist_before, backend_info
        )

    def _finish_step(
        self, world: World, flags: dict, stl: np.ndarray, dist_before: np.ndarray,
        ped_dist_before: np.ndarray, backend_info: list[dict],
    ) -> tuple[dict, dict, dict, dict, dict]:  # fmt: skip
        cfg = self.config
        scene = self._scene
        contacts = world.contacts
        timeout = self._steps >= scene.max_steps
        dist_after = np.linalg.norm(self._goal - self._robots.position, axis=1)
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
        rew: dict[str, float] = {}
        ended: dict[str, bool] = {}  # this agent's own episode is over (terminated)
        infos: dict[str, dict] = {}
        self._details = {}
        for r, name in enumerate(self._robot_names):
            if not self._alive[r]:
                continue
            hit_peds = sorted(pid for rr, pid in contacts.robot_ped if rr == r)
            hit_wall = r in contacts.robot_wall
            out = RobotOutcome(
                progress=float(dist_before[r] - dist_after[r]),
                distance_to_goal=float(dist_after[r]),
                speed=float(np.hypot(*self._robots.velocity[r])),
                collided=bool(hit_peds) or hit_wall,
                reached_goal=bool(dist_after[r] < cfg.goal_radius),
                fell=bool(self._robots.fell[r]),
                stl_velocity=float(stl[r, 0]),
                stl_heading=float(stl[r, 1]),
                min_clearance=float(contacts.min_clearance[r]),
                pedestrian_contacts=len(hit_peds),
                wall_contact=hit_wall,
            )
            reward, terms = robot_reward(out, cfg.reward, cfg.reward_scale, self._max_progress)
            info = {**shared, **outcome_info(out), **terms}
            info["action_nonfinite"], info["action_clipped"] = flags[name]
            if self.substitutions[r] is not None:
                info.update(self._displacement(r))
            rew[name] = reward
            ended[name] = out.done or (out.collided and cfg.terminate_on_collision)
            infos[name] = info
            self._details[name] = {"backend": backend_info[r], "robot_ped_contacts": hit_peds}
            if ended[name] or timeout:
                self._alive[r] = False
                self._robot_ended[r] = ended[name]
        all_robots_done = not self._alive.any()
        ped_dist_after = self._ped_distances()
        for p, name in enumerate(self._ped_names):
            if not self._ped_alive[p]:
                continue
            j = scene.ped_agents[p]
            pid = int(world.crowd.ids[j])
            hit_by = sorted(rr for rr, q in contacts.robot_ped if q == pid)
            hit = any(pid in pair for pair in ped_pairs) or bool(hit_by)
            reached = bool(ped_dist_after[p] < cfg.goal_radius)
            progress = float(ped_dist_before[p] - ped_dist_after[p])
            rew[name] = pedestrian_reward(progress, hit, reached, cfg.reward, cfg.reward_scale,
                                          self._max_progress)  # fmt: skip
            ended[name] = reached or not bool(world.crowd.active[j])
            info = {**shared, "progress": progress, "collision": hit,
                    "distance_to_goal": float(ped_dist_after[p]), "reached_goal": reached,
                    "speed": float(np.hypot(*world.crowd.velocity[j]))}  # fmt: skip
            info["action_nonfinite"], info["action_clipped"] = flags[name]
            infos[name] = info
            self._details[name] = {"robot_contacts": hit_by}
            if ended[name] or timeout or all_robots_done:
                self._ped_alive[p] = False
        episode_over = timeout or all_robots_done
        return self._emit(rew, ended, infos, episode_over)

    def _emit(
        self, rew: dict, ended: dict, infos: dict, episode_over: bool
    ) -> tuple[dict, dict, dict, dict, dict]:
        """Observations, and the agents' terminations / truncations: at once per agent, or
        (``keep_agents``) every agent at the episode's end, masked until then."""
        keep = self.config.keep_agents
        obs, term, trunc, out_infos, out_rew = {}, {}, {}, {}, {}
        for name in self.agents:
            acted = name in infos
            info = full_info(infos.get(name, {"step": self._steps}), active=acted)
            if keep:
                finished = self._finished(name)
                term[name] = bool(episode_over and finished)
                trunc[name] = bool(episode_over and not finished)
            else:
                term[name] = bool(ended[name])
                trunc[name] = bool(not ended[name] and not self._live(name))
            obs[name] = self._observe(name)
            out_rew[name] = float(rew.get(name, 0.0))
            out_infos[name] = info
        self.agents = [a for a in self.agents if not (term[a] or trunc[a])]
        if self._renderer is not None:
            self._renderer.step(self)
        return obs, out_rew, term, trunc, out_infos

    def _live(self, name: str) -> bool:
        if name in self._robot_index:
            return bool(self._alive[self._robot_index[name]])
        return bool(self._ped_alive[self._ped_index[name]])

    def _finished(self, name: str) -> bool:
        """Terminated by its own outcome (goal, fall, collision; gone for pedestrians)."""
        if name in self._robot_index:
            return bool(self._robot_ended[self._robot_index[name]])
        j = self._scene.ped_agents[self._ped_index[name]]
        crowd = self._scene.world.crowd
        reached = np.linalg.norm(crowd.goal[j] - crowd.position[j]) < self.config.goal_radius
        return bool(reached or not crowd.active[j])

    def _reset_info(self, agent: str) -> dict[str, Any]:
        world = self._scene.world
        if agent in self._robot_index:
            r = self._robot_index[agent]
            dist = float(np.linalg.norm(self._goal[r] - self._robots.position[r]))
        else:
            dist = float(self._ped_distances()[self._ped_index[agent]])
        info = {"distance_to_goal": dist, "pedestrians_present": int(world.crowd.active.sum())}
        r = self._robot_index.get(agent)
        sub = self.substitutions[r] if r is not None else None
        if sub is not None:
            info["substituted_id"] = sub.ped_id
        return full_info(info, active=True)

    def details(self, agent: str) -> dict[str, Any]:
        """The last step's structured report of ``agent``: ``backend`` (the robot backend's
        info: MPC status, commands, footstep) and ``robot_ped_contacts`` (pedestrian ids); for a
        pedestrian agent ``robot_contacts`` (indices of the robots that touched it)."""
        self._check_agent(agent)
        return self._details.get(agent, {})

    def _step_goal(self, r: int) -> np.ndarray:
        """Robot r's goal for this step: its goal, or with ``route_goals`` a goal towards the
        next corner of the shortest route around the obstacles when the goal is out of sight
        (crowdsim.routing.route_goal)."""
        world = self._scene.world
        if not self.config.route_goals or world.obstacles.all_segments().shape[0] == 0:
            return self._goal[r]
        if r in self._routed:  # the observation after a step and the next step share it
            return self._routed[r]
        from crowdsim.routing import route_goal

        clearance = self.config.robot_radius + world.config.wall_radius + ROUTE_MARGIN
        goal = route_goal(self._robots.position[r], self._goal[r], world.obstacles, clearance)
        self._routed[r] = goal
        return goal

    def _ped_distances(self) -> np.ndarray:
        crowd = self._scene.world.crowd
        idx = self._scene.ped_agents
        if len(idx) == 0:  # no pedestrian agents (the norm of nothing, without its calls)
            return np.zeros(0)
        return np.linalg.norm(crowd.goal[idx] - crowd.position[idx], axis=1)

    def _displacement(self, r: int) -> dict[str, Any]:
        sub = self.substitutions[r]
        gt = sub.ground_truth_at(self._steps)
        out: dict[str, Any] = {"substituted_id": sub.ped_id}
        errors = self._errors[r]
        if gt is not None:
            err = float(np.linalg.norm(self._robots.position[r] - gt))
            errors.append(err)
            out["displacement_error"] = err
        if errors:
            out["ade"] = float(np.mean(errors))
            out["fde"] = errors[-1]
        return out

    # --- pickling: rebuild from the config, replay the episode -----------------------------
    def __getstate__(self) -> dict[str, Any]:
        return {
            "config": self.config,
            "scene": self._given_scene,
            "tape": copy.deepcopy(self._tape),
            "rng_state": copy.deepcopy(self._rng.bit_generator.state),
        }

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(state["config"], state.get("scene"))
        tape: _Tape | None = state["tape"]
        if tape is None:
            # Never reset: a seeded env is copied exactly; an unseeded one stays unseeded, so
            # the copies a vector env makes of it draw their own entropy (as separately
            # created envs would) instead of all replaying one stream.
            if self.config.seed is not None:
                self._rng.bit_generator.state = state["rng_state"]
            return
        self._rng.bit_generator.state = tape.rng_state
        self.reset(options=tape.options)
        for taken in tape.actions:
            self.step(taken)
        self._rng.bit_generator.state = state["rng_state"]

    def __deepcopy__(self, memo: dict) -> CrowdEnv:
        clone = CrowdEnv.__new__(CrowdEnv)
        clone.__setstate__(self.__getstate__())
        return clone

    # --- accessors for runners, recorders and tests ----------------------------------------
    @property
    def world(self) -> World:
        return self._scene.world

    @property
    def scene(self) -> EnvScene:
        return self._scene

    @property
    def substitution(self) -> Substitution | None:
        """The first substituting robot's :class:`Substitution` (None: nobody substituted)."""
        return self._scene.substitution

    @property
    def substitutions(self) -> list[Substitution | None]:
        """Per robot: the pedestrian it took over (dataset scenes), or None."""
        subs = self._scene.substitutions
        return list(subs) if subs is not None else [None] * self.config.n_robots

    @property
    def backends(self) -> list[RobotBackend]:
        return self._backends

    @property
    def robots(self) -> RobotStates:
        """Every robot's state now (a copy): ``.position``, ``.heading``, ``.velocity``,
        ``.fell``, or robot r's :class:`~crowdsim.backend.RobotState` as ``robots[r]``."""
        return self._robots.copy()

    @property
    def robot_states(self) -> np.ndarray:
        """(m, 6) [x, y, heading, vx, vy, fell] of every robot (``robots.array``)."""
        return self._robots.array.copy()

    @property
    def robot_goals(self) -> np.ndarray:
        return self._goal.copy()

    @property
    def max_steps(self) -> int:
        return self._scene.max_steps

    @property
    def commanded_paths(self) -> np.ndarray:
        """(m, 8, 2) the path each robot was given at the last step, world frame (NaN: none)."""
        return self._paths_world.copy()

    @property
    def steps(self) -> int:
        """Env steps since the last reset."""
        return self._steps

    def state(self) -> np.ndarray:
        """Global state (``state_space``): robots (m, 6) [x, y, heading, vx, vy, fell], then
        every pedestrian of the scene [x, y, vx, vy, present] (zeros while absent), float32."""
        crowd = self._scene.world.crowd
        a = crowd.active[:, None]
        peds = np.concatenate(
            [np.where(a, crowd.position, 0.0), np.where(a, crowd.velocity, 0.0), a], axis=1
        )
        return np.concatenate([self._robots.array.ravel(), peds.ravel()]).astype(np.float32)

    def render(self) -> np.ndarray | None:
        """"rgb_array": a top view (H, W, 3) uint8 of the scene now; "human": the live Meshcat
        view (its address goes to the log), None; no render_mode: None."""
        if self.render_mode is None:
            return None
        if self._renderer is None:
            from crowdsim.render.env_view import make_renderer

            self._renderer = make_renderer(self.render_mode, self)
        return self._renderer.render(self)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
