"""Robot stacks behind the environment's backends: planner path -> MPC -> low level.

Each 0.4 s environment step is one walking step. At its start the robot's MPC
(:class:`robot.mpc.StepPlanner`) plans N steps from the robot's measured LIP state along the
social planner's path (the env action, 8 waypoints relative to the robot) towards the goal,
with a CBF against the nearby pedestrians; the low level then walks the first step while the
Pymunk world substeps in lock-step:

- ``lip``: the discrete LIP step map of robot/lip.py with the MPC's first foot placement and
  heading change (the seed paper's Fig. 5b) and the lateral drift it commanded,
  :class:`crowdsim.low_levels.LipLowLevel`.
- ``mujoco``: :class:`robot.sim.DigitSim`, the Digit-like robot under ALIP foot placement and
  full-body control at 1 kHz, commanded with the MPC's mean sagittal speed, heading change and
  lateral velocity, :class:`crowdsim.low_levels.MujocoLowLevel`; the pedestrians are bodies of
  its scene (robot/crowd_bodies.py), and the pelvis drives the robot's Pymunk proxy.

Contacts are detected on both sides every substep (Pymunk: the robot proxy's disc touching a
pedestrian's; MuJoCo: a capsule touching a robot geom) and each onset is attributed by
:func:`crowdsim.metrics.attribute_contact` (robot hit person / person hit robot).

Both register in the env's backend registry (:mod:`crowdsim.backend`) when this module is
imported: ``lip`` and ``mujoco`` (the env's MPC-free LIP tracker stays as ``lip_direct``).

Example:
    >>> import numpy as np
    >>> from crowdsim.backend import make_backend
    >>> import crowdsim.robot_backends  # registers lip and mujoco
    >>> robot = make_backend("lip")
    >>> state = robot.reset(np.zeros(2), 0.0)
    >>> path = np.column_stack([0.3 * np.arange(1, 9), np.zeros(8)])
    >>> robot.begin_step(path, np.array([4.0, 0.0]), np.zeros((0, 4)))
    >>> for _ in range(8):
    ...     state = robot.advance(0.05, np.zeros((0, 4)))
    >>> info = robot.end_step()
    >>> bool(state.x > 0.0), info["mpc_status"] in ("solved", "max_iter"), info["fell"]
    (True, True, False)
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from crowdsim.backend import RobotState, register_backend
from crowdsim.dwell import DwellVelocities
from crowdsim.errors import interrupt_behind
from crowdsim.final_approach import approach_path, goalward_path
from crowdsim.low_levels import LipLowLevel, MujocoLowLevel
from crowdsim.metrics import (
    PUSH_WINDOW,
    ROBOT_CONTACT_ID,
    ContactEvent,
    attribute_contact,
    attribute_obstacle_contact,
)
from crowdsim.obstacle_gap import BOUND_SLACK, ObstacleGap
from crowdsim.prediction_models import PREDICTION_MODELS
from crowdsim.tracked_velocity import StepVelocities
from crowdsim.wall_motion import along_walls
from crowdsim.wall_rows import N_WALLS as WALL_SIDES
from crowdsim.wall_rows import RANGE as WALL_RANGE
from crowdsim.wall_rows import wall_points
from crowdsim.world import WorldConfig
from robot.limits import DEFAULT_LIMITS, PEDESTRIAN_RADIUS, ROBOT_RADIUS, LocomotionLimits
from robot.lip import LipState, wrap_angle
from robot.mpc import MpcConfig

SENSING_RADIUS = 4.0  # m, pedestrians the MPC considers (the paper's r)
CONTACT_SLACK = 0.02  # m: discs this close count as touching in the 2D world
CONTACT_GAP = 0.25  # s without touching (in either simulator) before a new contact counts
WALL_RADIUS = WorldConfig.wall_radius  # m, half thickness of wall segments
# m kept between the bodies' discs by the MPC's CBF beyond touching: the CBF holds only at
# the step boundaries (every 0.4 s) and a contact counts within CONTACT_SLACK. Demo, LIP, 18
# seeds: clearance 0 -> 10/18 success, 10 contacts (6 robot at fault); 0.15 -> 16/18, 1 (0);
# 0.25 -> 15/18, 4 (1), later arrivals
CBF_CLEARANCE = 0.15
# the MPC's CBF covers every pedestrian whose constant-velocity prediction comes within
# CBF_RANGE of its reference path over the horizon (its own position now included), at most
# CBF_ROWS of them (closest first): k = 3 closest left people closing from behind or the side
# out (issue 14); these are the robot stack's defaults (MpcConfig's own stay k = 3, no range)
CBF_RANGE = 3.0  # m
CBF_ROWS = 12
# m between two robots' discs the barrier aims for: Digit in MuJoCo strays from the LIP plan
# the barrier holds at the step boundaries, and two robots stray together. Head-on in the
# corridor (MuJoCo, STL stack, starts 0.1 m apart sideways), with the pedestrians' disc and
# the proxies' velocity: 1 contact each, CoMs 0.44 m apart at the closest; with 0.4 and that
# velocity: none, 0.66 m, neither reached its goal in 30 s; with 0.4 and the velocity over
# the last step (_robot_points): none, 1.19 m, goals at 18.4 and 27.6 s
ROBOT_CLEARANCE = 0.4
OBSTACLE_WALLS = WALL_SIDES  # walls (one per side) that get CBF rows, three each
OBSTACLE_ROWS = 3 * OBSTACLE_WALLS
OBSTACLE_RANGE = WALL_RANGE  # m: walls farther than this from the CoM get no CBF row
WALL_POINTS_MOVE = True  # the wall points move along their wall with Digit


@dataclass
class StepReport:
    """What one robot's stack decided at the start of an env step."""

    v_sag_cmd: float  # end-of-step sagittal velocity commanded (m/s, the MPC's xdot_1)
    dth_cmd: float  # heading change commanded (rad)
    v_lat_cmd: float  # lateral velocity commanded (m/s, the MPC's u_lat[1]; left positive)
    mpc_states: np.ndarray  # (N+1, 4) predicted S_0..S_N
    mpc_footsteps: np.ndarray  # (N, 2) planned stance feet
    status: str
    mpc_ms: float
    min_h: float


class RobotStack:
    """One robot: MPC over the planner's path, then its low level (a ``RobotBackend``).

    Implements :class:`crowdsim.backend.RobotBackend` (reset / begin_step / advance /
    end_step). ``ids_provider`` (set by the runner) returns the ids of the pedestrians in the
    order the env passes them, so contacts name the pedestrian; without it they carry the
    row index.
    """

    name = "stack"

    def __init__(
        self,
        low_level: LipLowLevel | MujocoLowLevel,
        mpc_config: MpcConfig | None = None,
        limits: LocomotionLimits = DEFAULT_LIMITS,
        radius: float = ROBOT_RADIUS,
        ped_radius: float = PEDESTRIAN_RADIUS,
        robot_id: str = "digit_0",
        yielding: bool = False,
        prediction: str = "constant_velocity",
        lateral_check: bool = False,
    ) -> None:
        from robot.mpc import StepPlanner

        self.id = robot_id
        self.low = low_level
        self.limits = limits
        cfg = mpc_config or MpcConfig()
        if cfg.cbf_radius is None:  # the CBF's disc: both bodies plus a clearance
            from dataclasses import replace

            cfg = replace(cfg, cbf_radius=float(radius) + float(ped_radius) + CBF_CLEARANCE)
        self.mpc = StepPlanner(cfg, limits)
        self.radius = float(radius)
        self.ped_radius = float(ped_radius)
        self.yielding = bool(yielding)  # crowdsim.yield_rule after each plan (default off)
        self.lateral_check = bool(lateral_check)  # crowdsim.lateral_check after each plan
        self.predictor = None  # crowdsim.prediction: None = constant velocity
        if prediction not in PREDICTION_MODELS:
            raise ValueError(f"prediction {prediction!r}: one of {', '.join(PREDICTION_MODELS)}")
        if prediction != "constant_velocity":
            from crowdsim.prediction import SocialForcePredictor

            self.predictor = SocialForcePredictor(
                limits.step_time, cfg.horizon, robot_radius=radius, ped_radius=ped_radius,
                robot_repels=prediction == "social_force_avoiding",
            )
        self.ids_provider: Callable[[], np.ndarray] | None = None
        self.tracks = StepVelocities(limits.step_time)  # what the barrier takes as velocities
        self.dwell = DwellVelocities(limits.step_time)  # ... and for people jostling in place
        self.contacts: list[ContactEvent] = []
        self._last_touch: dict[int, float] = {}
        self._open: dict[int, ContactEvent] = {}
        self.last: StepReport | None = None
        self.errors: list[str] = []  # MPC exceptions (each made a safe stop)
        self.goal = np.zeros(2)
        self.obstacles: Any = None
        self._segments = np.zeros((0, 2, 2))
        self._gaps = ObstacleGap(self._segments)
        self._wall_radius = WALL_RADIUS
        self._wall_touch = -math.inf
        self._robots = np.zeros((0, 5))  # the other robots now: [x, y, vx, vy, radius]
        self._robot_ids: list[str] = []
        self._robot_touch: dict[str, float] = {}
        self._robot_before: dict[str, np.ndarray] = {}  # each one's position a step ago

    # --- RobotBackend -----------------------------------------------------------------
    def reset(
        self, position: np.ndarray, heading: float, rng: np.random.Generator | None = None
    ) -> RobotState:
        self.mpc.reset()
        self.low.reset(np.asarray(position, float), float(heading))
        self.tracks.reset()
        self.dwell.reset()
        self.contacts = []
        self._last_touch: dict[int, float] = {}
        self._open: dict[int, ContactEvent] = {}
        self.last = None
        self.errors = []
        self._wall_touch = -math.inf
        self._robots = np.zeros((0, 5))
        self._robot_ids = []
        self._robot_touch = {}
        self._robot_before = {}
        return self.state()

    def see_robots(self, robots: np.ndarray, ids: list[str]) -> None:
        """The other robots now, (k, 5) [x, y, vx, vy, radius] named ``ids`` (the env's
        lock-step calls this before :meth:`begin_step` and every :meth:`advance`): the MPC's
        barrier keeps off them as off a pedestrian, and touching one is a contact."""
        self._robots = np.asarray(robots, float).reshape(-1, 5)
        self._robot_ids = list(ids)

    def set_obstacles(self, obstacles: Any) -> None:
        """The scene's static geometry (a :class:`crowdsim.world.Obstacles`): the body cannot
        pass it (MuJoCo: static geoms; LIP: the CoM disc is stopped at its surface), touching
        it is a collision."""
        self.obstacles = obstacles
        self._segments = np.asarray(obstacles.all_segments(), float).reshape(-1, 2, 2)
        self._gaps = ObstacleGap(self._segments, obstacles)
        self._walls_far = (0.0, 0.0, -math.inf)  # x, y, the nearest wall's distance there
        self._wall_radius = float(getattr(obstacles, "wall_radius", WALL_RADIUS))
        if isinstance(self.low, MujocoLowLevel):
            self.low.set_obstacles(obstacles.segments, tuple(obstacles.polygons))
        if self._segments.shape[0]:  # CBF rows for the nearest walls, beside the people's
            from dataclasses import replace

            from robot.mpc import StepPlanner

            cfg = self.mpc.config
            self.mpc = StepPlanner(
                replace(cfg, n_pedestrians=cfg.n_pedestrians + OBSTACLE_ROWS), self.limits
            )

    def _robot_points(self, here: np.ndarray) -> np.ndarray:
        """(k, 4) the other robots as CBF points: each moved towards this robot by what its
        disc keeps beyond the pedestrians' (the MPC has one CBF radius), so that the barrier
        holds the centres ``radius + other's radius + ROBOT_CLEARANCE`` apart along the line
        between them (the shift is at most half the distance)."""
        others = self._robots.copy()
        # velocity over the last step, not the proxy's now: a walking Digit's pelvis sways
        # sideways by about 0.1 m/s each step, which a constant-velocity prediction over the
        # horizon would turn into metres
        for j, rid in enumerate(self._robot_ids):
            before = self._robot_before.get(rid)
            if before is not None:
                others[j, 2:4] = (others[j, :2] - before) / self.limits.step_time
            self._robot_before[rid] = others[j, :2].copy()
        rel = here - others[:, :2]
        d = np.maximum(np.linalg.norm(rel, axis=1), 1e-9)
        extra = self.radius + others[:, 4] + ROBOT_CLEARANCE - float(self.mpc.config.radius)
        shift = np.clip(extra, 0.0, 0.5 * d)
        return np.column_stack([others[:, :2] + (shift / d)[:, None] * rel, others[:, 2:4]])

    def _obstacle_points(self, here: np.ndarray) -> np.ndarray:
        """(k, 4) barrier points of the nearest walls / polygon edges within
        ``OBSTACLE_RANGE``, at rest, one set per side and with margins that fit a passage
        (crowdsim.wall_rows): the MPC's CBF keeps Digit out of them as out of a standing
        person (its radius, 0.7 m), or centred in a passage narrower than that disc."""
        x, y, far = self._walls_far  # no wall in range: the distance moves no faster than here
        if far - math.hypot(here[0] - x, here[1] - y) > OBSTACLE_RANGE + BOUND_SLACK:
            return np.zeros((0, 4))
        pts, nearest = wall_points(here, self._segments, float(self.mpc.config.radius),
                                   self.radius + self._wall_radius, OBSTACLE_WALLS)  # fmt: skip
        self._walls_far = (float(here[0]), float(here[1]), nearest)
        return pts

    def begin_step(
        self, path_world: np.ndarray, goal_world: np.ndarray, pedestrians: np.ndarray
    ) -> None:
        """Plan with the MPC from the measured state; command the low level's next step."""
        self.goal = np.asarray(goal_world, float).reshape(2)
        state = self.low.lip_state()
        here = np.array([state.x, state.y])
        # The planner's waypoints are anchored at the robot's position (Digit's pelvis, which
        # drives the Pymunk proxy); the MPC tracks them with the CoM, which walks about 3 cm
        # ahead of the pelvis: the path moves with it, or every plan would start by holding
        # the CoM back.  Measured on a straight path at 0.48 m/s (steady, last 10 s): the
        # MuJoCo robot walked 0.451 m/s against the LIP backend's 0.516 with neither
        # correction, 0.524 with this one, 0.516 with this and the LIP-equivalent velocity.
        anchor = self.low.position_velocity()[0]
        path = np.asarray(path_world, float).reshape(-1, 2) + (here - anchor)
        st = self.limits.step_time  # straight to the goal near it, or where the path leads away
        path = approach_path(here, goalward_path(here, path, self.goal, st), self.goal, st)
        seen = _as_peds(pedestrians)
        peds = self.tracks.seen(seen, self.ids_provider, here, self.goal)
        ids = self.ids_provider() if self.ids_provider is not None else None
        peds = self.dwell.near_goal(seen, ids, peds, here, self.goal)  # crowdsim.dwell
        if peds.shape[0]:
            peds = peds[np.linalg.norm(peds[:, :2] - here, axis=1) < SENSING_RADIUS]
        if self.predictor is not None and peds.shape[0]:
            ref = path[np.minimum(np.arange(self.mpc.config.horizon), len(path) - 1)]
            peds = self.predictor.fitted(peds, here, ref, self._segments)
        if self._robots.shape[0]:  # other robots enter the barrier as pedestrians do
            others = self._robot_points(here)
            others = others[np.linalg.norm(others[:, :2] - here, axis=1) < SENSING_RADIUS]
            peds = np.concatenate([peds, others])
        people, drift = peds, self.mpc.lateral  # (e_0, e_1) walked in this step
        if self._segments.shape[0]:
            walls = self._obstacle_points(here)
            if WALL_POINTS_MOVE:  # along their walls with Digit (crowdsim.wall_motion)
                v = state.xdot * np.array([math.cos(state.theta), math.sin(state.theta)])
                walls = along_walls(walls, self._segments, v, st * self.mpc.config.horizon)
            peds = np.concatenate([peds, walls]) if walls.shape[0] else peds
        t0 = time.perf_counter()
        try:
            res = self.mpc.solve(state, path, self.goal, peds)
        except Exception as exc:  # noqa: BLE001 - the MPC promises never to raise; if it
            # does, the robot stops safely (as on a solver failure) and the episode goes on
            if (interrupt := interrupt_behind(exc)) is not None:
                raise interrupt from None  # a signal that arrived inside a numba kernel
            res = self._safe_stop(state)
            res.status = "error"
            first_line = (str(exc).strip().splitlines() or [""])[0][:200]
            self.errors.append(f"{type(exc).__name__}: {first_line}")
        if self.yielding and res.status != "error" and self._yields(state, res, peds):
            res = self._safe_stop(state)
            res.status = "yield"
        blind = self.mpc.config.n_pedestrians <= (OBSTACLE_ROWS if self._segments.shape[0] else 0)
        if self.lateral_check and not blind and res.status not in ("error", "yield", "safe_stop"):
            self._check_lateral(state, res, drift, people)  # sees whom the barrier sees
        ms = (time.perf_counter() - t0) * 1e3
        if self.low.fell:  # a fallen robot gets no more commands
            self.low.command(0.0, 0.0, 0.0, 0.0, 0.0)
        else:
            self.low.command(res.u_f[0], res.u_dth[0], res.v_sag_cmd, res.dth_cmd,
                             res.v_lat_cmd)  # fmt: skip
        self.last = StepReport(
            v_sag_cmd=float(res.v_sag_cmd),
            dth_cmd=float(res.dth_cmd),
            v_lat_cmd=float(res.v_lat_cmd),
            mpc_states=res.states,
            mpc_footsteps=res.footsteps,
            status=res.status,
            mpc_ms=ms,
            min_h=float(res.min_h),
        )

    def _yields(self, state: LipState, res: Any, peds: np.ndarray) -> bool:
        """crowdsim.yield_rule on the plan's first step (wall points at rest never close in)."""
        from crowdsim.yield_rule import must_yield

        here = np.array([state.x, state.y])
        step = (np.asarray(res.states[1, :2]) - here) / self.limits.step_time
        return must_yield(here, state.theta, step, peds, self.radius, self.ped_radius)

    def _check_lateral(self, state: LipState, res: Any, drift: tuple, people: np.ndarray) -> None:
        """crowdsim.lateral_check: a lateral step towards someone near Digit when it is walked
        is withheld (the planner takes the command sent as walked)."""
        from crowdsim.lateral_check import checked_lateral

        v_lat = checked_lateral(np.array([state.x, state.y]), state.theta, state.xdot,
                                res.dth_cmd, res.v_lat_cmd, drift, people, self.radius,
                                self.ped_radius, self.limits)  # fmt: skip
        if v_lat != res.v_lat_cmd:
            res.v_lat_cmd = v_lat
            self.mpc.lateral = (self.mpc.lateral[0], v_lat)

    def _safe_stop(self, state: LipState):  # noqa: ANN202 - MpcResult
        """Decelerate within the bounds, no heading change, no new lateral motion
        (robot.mpc.safe_stop_inputs); the planner takes its lateral inputs as walked."""
        from robot.mpc import MpcResult, safe_stop_inputs
        from robot.mpc.lateral import lateral_array, lateral_rollout
        from robot.mpc.sagittal_lag import lagged_safe_stop, sagittal_command

        n = self.mpc.config.horizon
        e0, e1 = self.mpc.lateral
        u = safe_stop_inputs(state.xdot, n, self.limits, lateral=e1)
        lag = None
        if self.mpc.config.sagittal_lag:  # xdot_1 is already commanded (none yet: the speed)
            lag = state.xdot if self.mpc.sagittal is None else self.mpc.sagittal
        lat = lateral_array(self.limits, e0, e1, sagittal=lag)
        u = lagged_safe_stop(u, state.xdot, lat, self.limits)
        states = lateral_rollout(state.as_array(), u, lat, self.limits)
        res = MpcResult(
            u_f=u[:, 0], u_dth=u[:, 1], u_lat=u[:, 2], states=states,
            v_sag_cmd=sagittal_command(states, lat), dth_cmd=0.0, v_lat_cmd=0.0, status="safe_stop",
            iterations=0, qp_iterations=0, solve_time=0.0, min_h=float("inf"),
            cost=float("nan"), max_slack=0.0, lateral_start=e0,
        )  # fmt: skip
        self.mpc.remember(res)
        return res

    def advance(self, dt: float, pedestrians: np.ndarray) -> RobotState:
        """One substep of the low level with the pedestrians (n, 4) at their current state."""
        peds = _as_peds(pedestrians)
        ids = self.ids_provider() if self.ids_provider is not None else None
        if ids is None or len(ids) != peds.shape[0]:
            ids = np.arange(peds.shape[0])
        ids = np.asarray(ids, np.int64)
        if isinstance(self.low, MujocoLowLevel):
            self.low.set_pedestrians(peds, ids, self.ped_radius)
        self.low.advance(dt)
        pos, vel, heading = self.low.position_velocity()
        free = (pos, vel)
        if self._segments.shape[0]:
            pos, vel = self._obstacle_step(pos, vel)
        walk = self.low.walking_velocity() if pos is free[0] else vel  # attribution: no sway
        self._detect_contacts(pos, walk, peds, ids)
        if self._robots.shape[0]:
            self._detect_robot_contacts(pos, walk)
        if pos is not free[0]:  # stopped at an obstacle: the low level's state moved
            return self.state()
        return RobotState(  # = self.state(), without computing the pose a second time
            float(pos[0]), float(pos[1]), wrap_angle(float(heading)), float(vel[0]), float(vel[1]),
            self.fell,
        )

    def _obstacle_step(self, pos: np.ndarray, vel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Walls and polygons: the LIP CoM disc is stopped at their surface; in MuJoCo the
        geoms stop the body. A touch (after ``CONTACT_GAP`` s without) is one event."""
        reach = self.radius + self._wall_radius
        lip = not isinstance(self.low, MujocoLowLevel)
        if lip and self._gaps.beyond(pos, reach + CONTACT_SLACK):
            return pos, vel  # certainly not touching (what the sweep below would find)
        gap, normal = self._gaps.gap(pos)
        speed = float(-np.dot(vel, normal))  # towards the obstacle, before any stop
        touching = gap < reach + CONTACT_SLACK
        if not lip:
            touching = touching or self.low.obstacle_contact()
        elif gap < reach:
            pos = pos + (reach - gap) * normal
            self.low.block(pos)
            vel = np.zeros(2)
        if touching:
            now = float(self.low.time)
            if now - self._wall_touch > CONTACT_GAP + 1e-9:
                planned = float(-np.dot(self._planned_velocity(), normal))
                who = attribute_obstacle_contact(planned, self._pushed(now))
                self.contacts.append(
                    ContactEvent(now, self.id, -1, who, speed, 0.0,
                                 "mujoco" if isinstance(self.low, MujocoLowLevel) else "lip")
                )  # fmt: skip
            self._wall_touch = now
        return pos, vel

    def _planned_velocity(self) -> np.ndarray:
        """The CoM velocity the MPC planned for this step (its first step's displacement over
        the step time; zero before the first plan): what Digit itself meant to do."""
        if self.last is None:
            return np.zeros(2)
        s = np.asarray(self.last.mpc_states, float)
        return (s[1, :2] - s[0, :2]) / self.limits.step_time

    def _pushed(self, now: float) -> bool:
        """Someone touched Digit within ``PUSH_WINDOW`` s without Digit walking into them."""
        return any(
            now - t <= PUSH_WINDOW + 1e-9
            and (pid not in self._open or self._open[pid].attribution != "robot_hit_person")
            for pid, t in self._last_touch.items()
        )

    def end_step(self) -> dict[str, Any]:
        self.low.end_step()
        r = self.last
        info: dict[str, Any] = {"fell": self.fell}
        if r is not None:
            # no wall-clock solve time here: infos must be identical for equal seeds
            # (PettingZoo's seed test); the runner reads it from `self.last`
            info.update(v_sag_cmd=r.v_sag_cmd, dth_cmd=r.dth_cmd, v_lat_cmd=r.v_lat_cmd,
                        v_sag_end=r.v_sag_cmd, dtheta=r.dth_cmd, mpc_status=r.status,
                        min_h=r.min_h)  # fmt: skip
        return info

    # --- accessors --------------------------------------------------------------------
    def state(self) -> RobotState:
        pos, vel, heading = self.low.position_velocity()
        return RobotState(
            float(pos[0]), float(pos[1]), wrap_angle(float(heading)), float(vel[0]), float(vel[1]),
            self.fell,
        )

    @property
    def position(self) -> np.ndarray:
        return self.low.position_velocity()[0]

    @property
    def fell(self) -> bool:
        return bool(self.low.fell)

    def com(self) -> np.ndarray:
        """CoM ground position (the recorded trajectory; the proxy follows the pelvis)."""
        return self.low.com()

    def _detect_contacts(
        self, pos: np.ndarray, vel: np.ndarray, peds: np.ndarray, ids: np.ndarray
    ) -> None:
        """Contact onsets: a pedestrian touching in Pymunk (discs) or MuJoCo (geoms) after
        ``CONTACT_GAP`` s without touching in either starts one event."""
        now = float(self.low.time)
        touching: dict[int, str] = {}
        if peds.shape[0]:
            rel = peds[:, :2] - pos
            d = np.sqrt(np.add.reduce(rel * rel, axis=1))  # np.linalg.norm's, without its checks
            for j in np.flatnonzero(d <= self.radius + self.ped_radius + CONTACT_SLACK):
                touching[int(ids[j])] = "pymunk"
        if isinstance(self.low, MujocoLowLevel):
            for pid in self.low.contact_ids():
                touching[pid] = "mujoco" if pid not in touching else "both"
        if not touching:
            return
        index = {int(i): k for k, i in enumerate(ids)}
        for pid, source in touching.items():
            last = self._last_touch.get(pid)
            self._last_touch[pid] = now
            if last is not None and now - last <= CONTACT_GAP + 1e-9:
                event = self._open.get(pid)
                if event is not None and event.source != source and event.source != "both":
                    event.source = "both"  # the other simulator confirms the same contact
                continue
            if pid not in index:
                continue
            p = peds[index[pid]]
            who, rs, ps = attribute_contact(pos, vel, p[:2], p[2:4])
            event = ContactEvent(now, self.id, pid, who, rs, ps, source)
            self.contacts.append(event)
            self._open[pid] = event

    def _detect_robot_contacts(self, pos: np.ndarray, vel: np.ndarray) -> None:
        """Another robot's disc touching this one's (after ``CONTACT_GAP`` s without) is one
        event, attributed as a person contact is: ``robot_hit_robot`` when this robot moved
        into the other, else ``robot_hit_by_robot``."""
        now = float(self.low.time)
        others = self._robots
        d = np.linalg.norm(others[:, :2] - pos, axis=1)
        for j in np.flatnonzero(d <= self.radius + others[:, 4] + CONTACT_SLACK):
            other = self._robot_ids[j]
            last = self._robot_touch.get(other)
            self._robot_touch[other] = now
            if last is not None and now - last <= CONTACT_GAP + 1e-9:
                continue
            who, rs, os_ = attribute_contact(pos, vel, others[j, :2], others[j, 2:4])
            who = "robot_hit_robot" if who == "robot_hit_person" else "robot_hit_by_robot"
            self.contacts.append(ContactEvent(now, self.id, ROBOT_CONTACT_ID, who, rs, os_,
                                              "pymunk", other))  # fmt: skip


def _as_peds(pedestrians: np.ndarray) -> np.ndarray:
    peds = np.asarray(pedestrians, float)
    if peds.size == 0:
        return np.zeros((0, 4))
    peds = peds.reshape(-1, peds.shape[-1])
    if peds.shape[1] == 2:
        peds = np.concatenate([peds, np.zeros_like(peds)], axis=1)
    return peds[:, :4]


def _limits_and_config(
    limits: LocomotionLimits | None, mpc: MpcConfig | dict | None
) -> tuple[LocomotionLimits, MpcConfig]:
    lim = limits or DEFAULT_LIMITS
    if isinstance(mpc, dict):
        mpc = MpcConfig(**mpc)
    return lim, mpc or stack_mpc_config()


def stack_mpc_config(**settings: Any) -> MpcConfig:
    """The robot stack's MPC settings: MpcConfig's with the CBF over everyone within
    ``CBF_RANGE`` (at most ``CBF_ROWS``); ``settings`` override any field."""
    return MpcConfig.from_settings(
        {"n_pedestrians": CBF_ROWS, "cbf_range": CBF_RANGE, **settings}
    )


def mpc_lip_backend(
    limits: LocomotionLimits | None = None,
    mpc: MpcConfig | dict | None = None,
    robot_id: str = "digit_0",
    ped_radius: float = PEDESTRIAN_RADIUS,
    yielding: bool = False,
    prediction: str = "constant_velocity",
    lateral_check: bool = False,
    **_: Any,
) -> RobotStack:
    """``lip``: planner path -> MPC -> LIP step map (the seed paper's Fig. 5b)."""
    lim, cfg = _limits_and_config(limits, mpc)
    return RobotStack(LipLowLevel(lim), cfg, lim, robot_id=robot_id, ped_radius=ped_radius,
                      yielding=yielding, prediction=prediction, lateral_check=lateral_check)


def mujoco_backend(
    limits: LocomotionLimits | None = None,
    mpc: MpcConfig | dict | None = None,
    robot_id: str = "digit_0",
    ped_radius: float = PEDESTRIAN_RADIUS,
    seed: int = 0,
    qpos_rate: float = 50.0,
    n_slots: int = 16,
    yielding: bool = False,
    prediction: str = "constant_velocity",
    lateral_check: bool = False,
    walker: dict[str, float | None] | None = None,
    **_: Any,
) -> RobotStack:
    """``mujoco``: planner path -> MPC -> Digit in MuJoCo (ALIP + full-body control: walker)."""
    lim, cfg = _limits_and_config(limits, mpc)
    low = MujocoLowLevel(lim, seed=seed, n_slots=n_slots, qpos_rate=qpos_rate, walker=walker)
    return RobotStack(low, cfg, lim, robot_id=robot_id, ped_radius=ped_radius,
                      yielding=yielding, prediction=prediction, lateral_check=lateral_check)


# The env's registry (this module is its plugin): `lip` is the planner -> MPC -> LIP
# step map (the env's MPC-free tracker stays `lip_direct`), `mujoco` the full stack.
register_backend("lip", mpc_lip_backend)
register_backend("mujoco", mujoco_backend)
