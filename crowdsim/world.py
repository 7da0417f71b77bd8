"""The Pymunk crowd world: pedestrians, static obstacles and kinematic robot proxies.

Pedestrians are discs (dynamic bodies of infinite moment; replayed ones kinematic). Each
substep (0.05 s by default, 8 per 0.4 s env step) the pedestrian model returns velocities
(social force and ORCA from the crowd arrays, ``velocities_ahead``; other models through
``drive``), then one numba kernel (``crowdsim._world_step``) writes every body's position,
velocity and force through Pymunk's batch iterators, steps the space, reads everything back
and maps the contact list, calling Pymunk's C functions directly
(``crowdsim._chipmunk_native``). Contacts are resolved by the physics, so
no pedestrian passes through a wall or another pedestrian; they are counted and reported,
robot-pedestrian contacts with the robot and the pedestrian id.

Robots: the robot backend's pose drives a kinematic control body every substep; a dynamic
disc of Digit's mass is pulled onto it by a pivot joint limited to ``ROBOT_PUSH_FORCE`` (the
friction its feet can carry), so pedestrians are pushed by the robot with a finite force
(and, through the model, avoid it), while the robot's own motion is the backend's. A
pedestrian touching a robot's disc pushes it with at most ``PEDESTRIAN_PUSH_FORCE`` (a human
push), so a person insisting on its path slides round a standing robot. Robot
contacts are checked geometrically on the backend's pose (replayed pedestrians and walls
included).

Example:
    >>> import numpy as np
    >>> from crowdsim.pedestrians import CrowdState, SocialForce
    >>> crowd = CrowdState.create([[0.0, 0.0], [4.0, 0.0]], [[4.0, 0.0], [0.0, 0.0]])
    >>> world = World(crowd, SocialForce(), Obstacles.box(-2, -2, 6, 2), n_robots=1)
    >>> world.reset(np.random.default_rng(0), robot_positions=np.array([[2.0, 1.5]]))
    >>> for _ in range(8):
    ...     world.substep(np.array([[2.0, 1.5, 0.0, 0.0]]))
    >>> world.clock.tick, world.pedestrians().shape
    (8, (2, 4))
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pymunk
import pymunk.batch as pb

from crowdsim import _world_step
from crowdsim._chipmunk_native import NativeSpace
from crowdsim.errors import UserError
from crowdsim.obstacles import Obstacles
from crowdsim.pedestrians.base import (
    GOAL_TOLERANCE,
    BoundCrowd,
    Clock,
    CrowdState,
    PedestrianModel,
    Surroundings,
)
from crowdsim.world_contacts import StepContacts
from robot.checks import check_int, check_number
from robot.limits import DEFAULT_LIMITS, ROBOT_RADIUS

ROBOT_MASS = 47.9  # kg, Digit (shared/digit/FACTS.md)
# N: the most horizontal force Digit's feet can pass to the ground, mu m g with mu = 0.8
# (rubber on a dry floor): it cannot push people harder than that
ROBOT_PUSH_FORCE = 0.8 * ROBOT_MASS * 9.81
# N: the most a reactive pedestrian's drive pushes a robot with (while touching its disc;
# elsewhere the models' own kinematics hold): the initial push force acceptable
# to 75% of men, about 225 N (Snook & Ciriello 1991, confirmed by Garg et al. 2014, Int J Ind
# Ergon 44:281), close to the social force model's own drive m v0 / tau = 70 x 1.34 / 0.5 =
# 188 N (Helbing & Molnar 1995).  Uncapped, the force m (v_cmd - v) / dt that reaches the
# command in one 0.05 s substep is about 1.8 kN for a person blocked at 1.3 m/s: it shoved
# Digit's disc (held by 376 N) aside
PEDESTRIAN_PUSH_FORCE = 225.0
ROBOT_CATCH_UP = 2.0  # m/s: the fastest the robot's disc closes a gap to the robot's pose
_WALL_CATEGORY, _PED_CATEGORY, _ROBOT_CATEGORY = 0b100, 0b001, 0b010
# m: the robot's radius in the models' agents (ORCA keeps people this far plus their own radius
# off a robot; Helbing & Molnar's social force has no body radius): the reach of Digit's legs,
# thighs and shins 0.3-0.45 m from the pelvis while walking, where people who walk into it push
# (MuJoCo, docs/scenarios.md), wider than the 0.3 m disc contacts are resolved and counted with
ROBOT_SEEN_RADIUS = 0.45
_PARK = 1.0e5  # m: inactive pedestrians wait here, 1 m apart, far from everything


@dataclass(frozen=True)
class WorldConfig:
    """Time stepping and physics settings."""

    step_time: float = DEFAULT_LIMITS.step_time  # s, one env step (= one Digit step)
    substep: float = 0.05  # s, Pymunk substep
    iterations: int = 10  # Pymunk solver iterations
    collision_slop: float = 0.005  # m of overlap Pymunk tolerates before correcting
    wall_radius: float = 0.05  # m, half thickness of wall segments
    robot_radius: float = ROBOT_RADIUS
    robot_seen_radius: float = ROBOT_SEEN_RADIUS  # m, the robots' radius in the models' agents
    robots_visible: bool = True  # pedestrians see and avoid robots (models' "agents")
    leave_at_goal: bool = False  # reactive pedestrians leave the world when they arrive
    # N, cap of a reactive pedestrian's drive force while it touches a robot (inf: none)
    max_drive_force: float = PEDESTRIAN_PUSH_FORCE

    @property
    def substeps(self) -> int:
        return int(round(self.step_time / self.substep))

    def validate(self) -> WorldConfig:
        n = self.step_time / self.substep
        if self.substep <= 0 or self.step_time <= 0 or abs(n - round(n)) > 1e-9:
            raise UserError(
                f"world: step_time {self.step_time} must be a positive multiple of substep "
                f"{self.substep}"
            )
        check_int("world: iterations", self.iterations, low=1, error=UserError)
        check_number("world: robot_radius", self.robot_radius, 0.0, low_open=True, error=UserError)
        check_number("world: robot_seen_radius", self.robot_seen_radius, 0.0, error=UserError)
        check_number("world: wall_radius", self.wall_radius, 0.0, error=UserError)
        if not self.max_drive_force > 0:
            raise UserError(f"world: max_drive_force {self.max_drive_force} must be > 0 N")
        return self


class World:
    """Pymunk space of one scene (see the module docstring).

    ``crowd`` gives every pedestrian the world will ever hold (inactive ones are parked);
    ``model`` drives them; ``obstacles`` are static; ``n_robots`` kinematic proxies.
    """

    def __init__(
        self,
        crowd: CrowdState,
        model: PedestrianModel,
        obstacles: Obstacles | None = None,
        n_robots: int = 1,
        config: WorldConfig | None = None,
    ) -> None:
        self.config = (config or WorldConfig()).validate()
        self.obstacles = obstacles or Obstacles()
        self.model = model
        self.n_robots = int(n_robots)
        self._initial = crowd.copy()
        self._segments = self.obstacles.all_segments()
        self._segments4 = np.ascontiguousarray(self._segments.reshape(-1, 4))
        self.crowd = BoundCrowd.copy_of(crowd)
        self.robot_state = np.zeros((self.n_robots, 4))  # x, y, vx, vy
        self._tick = 0  # substeps elapsed (``clock``)
        self.controlled = np.zeros(crowd.n, bool)  # pedestrians driven by external actions
        self._commanded = np.zeros((crowd.n, 2))
        self._any_controlled = False
        self.contacts = StepContacts()
        self.nan_events = 0
        self._build_space()

    # --- construction -------------------------------------------------------------------
    def _build_space(self) -> None:
        cfg = self.config
        space = pymunk.Space()
        space.iterations = cfg.iterations
        space.collision_slop = cfg.collision_slop
        space.damping = 1.0
        static = space.static_body
        walls = pymunk.ShapeFilter(categories=_WALL_CATEGORY)
        for a, b in self.obstacles.segments.reshape(-1, 2, 2):
            seg = pymunk.Segment(static, tuple(a), tuple(b), cfg.wall_radius)
            seg.friction = 0.0
            seg.filter = walls
            space.add(seg)
        for poly in self.obstacles.polygons:
            shape = pymunk.Poly(static, [tuple(p) for p in poly])
            shape.friction = 0.0
            shape.filter = walls
            space.add(shape)
        self._ped_bodies: list[pymunk.Body] = []
        self._ped_shapes: list[pymunk.Circle] = []
        for i in range(self.crowd.n):
            body = pymunk.Body(float(self.crowd.mass[i]), float("inf"))
            body.position = (_PARK + i, _PARK)
            shape = pymunk.Circle(body, float(self.crowd.radius[i]))
            shape.friction = 0.0
            shape.elasticity = 0.0
            space.add(body, shape)
            self._ped_bodies.append(body)
            self._ped_shapes.append(shape)
        # Each robot: a kinematic control body at the backend's pose (no shape) and a
        # dynamic disc (Digit's mass) pulled onto it by a pivot joint whose force is limited
        # to ROBOT_PUSH_FORCE. Pedestrians collide with the disc: the robot pushes them with
        # a finite force, and a push back can hold the disc behind the robot's true pose
        # (the robot's own dynamics, and its contacts, live in the backend). The disc meets
        # pedestrians only (walls are the backend's business).
        self._robot_bodies: list[pymunk.Body] = []
        self._robot_discs: list[pymunk.Body] = []
        robots = pymunk.ShapeFilter(categories=_ROBOT_CATEGORY, mask=_PED_CATEGORY)
        for r in range(self.n_robots):
            body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
            body.position = (_PARK + r, -_PARK)
            disc = pymunk.Body(ROBOT_MASS, float("inf"))
            disc.position = body.position
            shape = pymunk.Circle(disc, cfg.robot_radius)
            shape.friction = 0.0
            shape.filter = robots
            pull = pymunk.PivotJoint(body, disc, (0.0, 0.0), (0.0, 0.0))
            pull.max_force = ROBOT_PUSH_FORCE
            pull.max_bias = ROBOT_CATCH_UP
            space.add(body, disc, shape, pull)
            self._robot_bodies.append(body)
            self._robot_discs.append(disc)
        self.space = space
        self._kinematic = np.zeros(self.crowd.n, bool)
        self._update_path()
        self._id_to_ped = {b.id: i for i, b in enumerate(self._ped_bodies)}
        self._id_to_robot = {b.id: r for r, b in enumerate(self._robot_bodies)}
        self._id_to_disc = {b.id: r for r, b in enumerate(self._robot_discs)}
        self._disc_state = np.zeros((self.n_robots, 4))  # x, y, vx, vy of each robot's disc
        self._static_id = static.id
        lookup = [(b.id, i) for i, b in enumerate(self._ped_bodies)]
        lookup += [(b.id, -1) for b in self._robot_bodies + self._robot_discs]
        lookup += [(static.id, -2)]
        lookup.sort()
        self._lookup_ids = np.array([k for k, _ in lookup], dtype=np.uintp)
        self._lookup_code = np.array([c for _, c in lookup], dtype=np.int64)
        self._get = pb.Buffer()
        self._order_dirty = True
        self._native: NativeSpace | None = None  # addresses: rebuilt, never pickled
        n = self.crowd.n
        self._velocity = np.zeros((n, 2))  # the model's command of a substep (fast path)
        self._no_kinematic = np.zeros(n, bool)
        self._before = np.zeros((n, 2))
        self._pairs = np.zeros((4 * n + 16, 2), np.int64)  # contact lists of one substep
        self._walls = np.zeros(2 * n + 16, np.int64)
        self._hits = np.zeros((max(self.n_robots * n, 1), 2), np.int64)
        self._agents = np.zeros((self.n_robots, 5))
        self._agents[:, 4] = cfg.robot_seen_radius
        self._wall_gap = np.zeros(self.n_robots)  # robots' wall clearance less their radius
        self._counts = np.zeros(len(_world_step.COUNTS), np.int64)
        settings = {
            "dt": cfg.substep, "wall_radius": cfg.wall_radius, "max_force": cfg.max_drive_force,
            "robot_radius": cfg.robot_radius, "goal_tolerance": GOAL_TOLERANCE,
            "robots_visible": cfg.robots_visible, "leave_at_goal": cfg.leave_at_goal,
            "any_controlled": False, "robot_wall_check": not self.obstacles.polygons,
        }  # fmt: skip
        self._scalars = np.array([float(settings[k]) for k in _world_step.SCALARS])
        self._table: _world_step.KernelTable | None = None  # rebuilt when an array is replaced
        self._polygon_walls = bool(self.n_robots and self.obstacles.polygons)  # numpy check

    def _refresh_order(self) -> None:
        """Rows of the batch buffers in Pymunk's body iteration order."""
        self._get.clear()
        pb.get_space_bodies(self.space, pb.BodyFields.BODY_ID, self._get)
        ids = np.frombuffer(self._get.int_buf(), dtype=np.uintp).astype(np.int64)
        kind = np.zeros(ids.size, np.int8)  # 0 other, 1 pedestrian, 2 robot, 3 robot disc
        index = np.zeros(ids.size, np.int64)
        for row, body_id in enumerate(ids.tolist()):
            if body_id in self._id_to_ped:
                kind[row], index[row] = 1, self._id_to_ped[body_id]
            elif body_id in self._id_to_robot:
                kind[row], index[row] = 2, self._id_to_robot[body_id]
            elif body_id in self._id_to_disc:
                kind[row], index[row] = 3, self._id_to_disc[body_id]
        disc_rows = np.flatnonzero(kind == 3)
        self._rows_disc = disc_rows[np.argsort(index[disc_rows], kind="stable")]
        self._rows_ped = np.flatnonzero(kind == 1)
        self._rows_ped_index = index[self._rows_ped]
        self._rows_robot = np.flatnonzero(kind == 2)
        self._rows_robot_index = index[self._rows_robot]
        self._n_rows = ids.size
        self._park = np.stack([_PARK + np.arange(self.crowd.n), np.full(self.crowd.n, _PARK)], 1)
        if self._native is None or not np.array_equal(self._native.body_ids, ids):
            self._native = NativeSpace.create(self.space, ids.size)  # the rows' cpBody addresses
        self._got = np.zeros((ids.size, 4))
        self._order_dirty = False
        self._table = None

    def _sync_body_properties(self) -> None:
        """Per-pedestrian radius and mass of a new episode's crowd (a loop at reset only)."""
        for i, (body, shape) in enumerate(zip(self._ped_bodies, self._ped_shapes, strict=True)):
            if shape.radius != self.crowd.radius[i]:
                shape.unsafe_set_radius(float(self.crowd.radius[i]))
            if body.body_type == pymunk.Body.DYNAMIC and body.mass != self.crowd.mass[i]:
                body.mass = float(self.crowd.mass[i])

    def _set_kinematic(self, kinematic: np.ndarray) -> None:
        for i in np.flatnonzero(kinematic != self._kinematic):
            body = self._ped_bodies[i]
            if kinematic[i]:
                body.body_type = pymunk.Body.KINEMATIC
            else:
                body.body_type = pymunk.Body.DYNAMIC
                body.mass = float(self.crowd.mass[i])
                body.moment = float("inf")
            self._order_dirty = True
        self._kinematic = kinematic.copy()
        self._update_path()

    def _update_path(self) -> None:
        """A model that plans from arrays alone and never holds pedestrians kinematic (social
        force, ORCA) takes the fast path: the same results without a CrowdState copy; with a
        fused kernel (``fused_kernel``) the whole substep is one compiled call."""
        self._reactive = (
            hasattr(self.model, "velocities_ahead")
            and type(self.model).sync is PedestrianModel.sync
            and not self._kinematic.any()
        )
        kernel = getattr(self.model, "fused_kernel", None)
        self._fused = _world_step.FUSED.get(kernel) if self._reactive else None

    def _bind(self) -> bool:
        """Build the table of the world's arrays the fused kernels read (see KernelTable);
        False if the crowd's arrays cannot go in it."""
        crowd = self.crowd
        if type(crowd) is not BoundCrowd or any(
            getattr(crowd, name).dtype != dtype or not getattr(crowd, name).flags.c_contiguous
            for name, dtype, _ in _world_step.TABLE_SLOTS[-8:]
        ):
            return False
        self._table = _world_step.KernelTable({
            **{name: getattr(crowd, name) for name, _, _ in _world_step.TABLE_SLOTS[-8:]},
            "addresses": self._native.addresses, "set_values": self._native.set_values,
            "got": self._got, "before": self._before, "rows_ped": self._rows_ped,
            "ped_index": self._rows_ped_index, "rows_robot": self._rows_robot,
            "robot_index": self._rows_robot_index, "park": self._park,
            "segments4": self._segments4, "lookup_ids": self._lookup_ids,
            "lookup_code": self._lookup_code, "pairs": self._pairs, "walls": self._walls,
            "rows_disc": self._rows_disc, "disc_state": self._disc_state,
            "command": self._velocity, "no_kinematic": self._no_kinematic,
            "agents": self._agents, "hits": self._hits, "controlled": self.controlled,
            "commanded": self._commanded, "wall_gap": self._wall_gap, "counts": self._counts,
            "scalars": self._scalars,
        })  # fmt: skip
        return True

    # --- public API ---------------------------------------------------------------------
    @property
    def clock(self) -> Clock:
        """Integer time of the world (substeps elapsed, their length, substeps per step)."""
        return Clock(self._tick, self.config.substep, self.config.substeps)

    @property
    def surroundings(self) -> Surroundings:
        """What the models see besides pedestrians: walls and (visible) robots."""
        return self._surroundings_at(self.robot_state)

    def _surroundings_at(self, robots: np.ndarray) -> Surroundings:
        if self.config.robots_visible and self.n_robots:
            agents = np.concatenate(
                [robots, np.full((self.n_robots, 1), self.config.robot_seen_radius)], 1
            )
        else:
            agents = np.zeros((0, 5))
        return Surroundings(self._segments, agents)

    def reset(
        self,
        rng: np.random.Generator,
        robot_positions: np.ndarray | None = None,
        crowd: CrowdState | None = None,
    ) -> None:
        """Start an episode: pedestrians from ``crowd`` (default: the construction crowd)."""
        self.crowd = BoundCrowd.copy_of(crowd if crowd is not None else self._initial)
        if self.crowd.n != len(self._ped_bodies):
            raise UserError(
                f"world: reset with {self.crowd.n} pedestrians, built for {len(self._ped_bodies)}"
            )
        self._sync_body_properties()
        self._tick = 0
        self.robot_state = np.zeros((self.n_robots, 4))
        if robot_positions is not None:
            self.robot_state[:, :2] = np.asarray(robot_positions, float).reshape(-1, 2)
        self._disc_state = np.zeros((self.n_robots, 4))
        self._disc_state[:, :2] = self.robot_state[:, :2]
        self.controlled = np.zeros(self.crowd.n, bool)
        self._commanded = np.zeros((self.crowd.n, 2))
        self._any_controlled = False
        self._scalars[_world_step.SCALARS.index("any_controlled")] = 0.0
        self._table = None
        self.nan_events = 0
        self.model.reset(self.crowd, rng)
        self.model.sync(self.crowd, self.clock)
        self._set_kinematic(np.zeros(self.crowd.n, bool))
        self.begin_step()

    def command(self, index: np.ndarray, velocity: np.ndarray) -> None:
        """Drive pedestrians ``index`` by external velocities (pedestrian agents)."""
        index = np.asarray(index, np.int64)
        self.controlled[:] = False
        self.controlled[index] = True
        self._commanded[index] = velocity
        self._any_controlled = bool(index.size)
        self._scalars[_world_step.SCALARS.index("any_controlled")] = float(self._any_controlled)

    def begin_step(self) -> None:
        """Clear the per-step contact record (the env calls this before each step)."""
        self.contacts = StepContacts(min_clearance=np.full(self.n_robots, np.inf))

    def substep(self, robot_next: np.ndarray) -> None:
        """Advance one substep; ``robot_next`` (m, 4) is each robot's [x, y, vx, vy] at its end.

        The proxy moves from its current position to the new one during the substep (its
        Pymunk velocity is the displacement over dt), so pedestrians feel it in lock-step.
        """
        robot_next = np.ascontiguousarray(robot_next, float).reshape(self.n_robots, 4)
        if self._fused is not None and self._fused_substep(robot_next):
            return
        # A reactive pedestrian's command takes effect one substep from now (see below), when
        # every body will be where its current velocity takes it: the model plans from there.
        if self._reactive:
            general = False
            velocity, kinematic, target = self._velocity, self._no_kinematic, self.crowd.position
            agents = self._agents_at(robot_next)
            self.model.velocities_ahead(self.crowd, agents, self._segments4, self.config.substep,
                                        velocity)  # fmt: skip
            if self._any_controlled:
                velocity[self.controlled] = self._commanded[self.controlled]
            active = self.crowd.active  # reactive models keep presence as it is
        else:
            general = True
            velocity, kinematic, target, active = self._general_drive(robot_next)
        if self._order_dirty:
            self._refresh_order()
        self._advance_bodies(velocity, kinematic, active, target, robot_next)
        self.robot_state = robot_next.copy()
        self._tick += 1
        crowd = self.crowd
        if general:
            keep_pos = crowd.position[self.controlled].copy()
            keep_active = crowd.active[self.controlled].copy()
            self.model.sync(crowd, self.clock)
            crowd.position[self.controlled] = keep_pos
            crowd.active[self.controlled] = keep_active
        if self.config.leave_at_goal:
            _world_step.leave_at_goal(crowd.position, crowd.goal, crowd.active, kinematic,
                                      GOAL_TOLERANCE)  # fmt: skip
        self._check_robot_contacts()

    def _fused_substep(self, robot_next: np.ndarray) -> bool:
        """:meth:`substep`'s fast path as one compiled call (``_world_step.FUSED``): the
        model's velocities, external commands, the Pymunk step, leaving at the goal and the
        robot contacts, in the order the Python path runs them (bitwise the same, tested).
        False (nothing done) when the crowd cannot be bound (not the world's BoundCrowd, or
        arrays of other dtypes): the caller takes the kernel-by-kernel path."""
        if self._order_dirty or self._table is None or self._table.arrays[-8] is not (
            self.crowd.position
        ):  # fmt: skip
            if self._order_dirty:
                self._refresh_order()
            if not self._bind():
                return False
        if self._fused(
            self._table.table, self.robot_state, robot_next, self.contacts.min_clearance,
            *self.model.kernel_inputs(self.crowd.n),
        ):  # fmt: skip
            self._record_counts(robot_next)
        self.robot_state = robot_next.copy()
        self._tick += 1
        if self._polygon_walls:
            self._robot_wall_contacts(self.obstacles.clearance(self.robot_state[:, :2]))
        return True

    def _record_counts(self, robot_next: np.ndarray) -> None:
        """What a fused substep counted: NaN commands, wall corrections, contact lists."""
        nan, fixes, n_pairs, n_walls, n_hits, n_robot_walls = self._counts.tolist()
        self.nan_events += nan
        self.contacts.wall_corrections += fixes
        self._keep_contacts(n_pairs, n_walls)
        for r, j in self._hits[:n_hits].tolist():
            self.contacts.robot_ped.add((r, int(self.crowd.ids[j])))
        if n_robot_walls:
            for r in np.flatnonzero(self._wall_gap < 0.0):
                self.contacts.robot_wall.add(int(r))

    def _keep_contacts(self, n_pairs: int, n_walls: int) -> None:
        """Store a substep's contact lists (listed again into larger buffers if they did not
        fit: the arbiters stay until the next step)."""
        crowd = self.crowd
        if n_pairs > self._pairs.shape[0] or n_walls > self._walls.size:
            self._pairs = np.zeros((2 * n_pairs, 2), np.int64)
            self._walls = np.zeros(2 * n_walls, np.int64)
            self._table = None
            _world_step.list_contacts(self._native.addresses, crowd.ids, crowd.active,
                                      self._lookup_ids, self._lookup_code, self._pairs,
                                      self._walls)  # fmt: skip
        if n_pairs:
            self.contacts._pair_chunks.append(self._pairs[:n_pairs].copy())
        if n_walls:
            self.contacts._wall_chunks.append(self._walls[:n_walls].copy())

    def _agents_at(self, robots: np.ndarray) -> np.ndarray:
        """(m, 5) [x, y, vx, vy, radius] of the robots the models see (none if invisible)."""
        if not (self.config.robots_visible and self.n_robots):
            return self._agents[:0]
        self._agents[:, :4] = robots
        return self._agents

    def _general_drive(self, robot_next: np.ndarray):
        """Any model through ``drive`` on a planning view of the crowd; external commands and
        body-type switches applied. Returns (velocity, kinematic, target, active)."""
        dt = self.config.substep
        crowd = self.crowd
        view = crowd.copy()
        view.position[crowd.active] += dt * crowd.velocity[crowd.active]
        drive = self.model.drive(view, self._surroundings_at(robot_next), self.clock)
        velocity = drive.velocity.copy()
        kinematic = drive.kinematic.copy()
        active = drive.active.copy()
        if self._any_controlled:
            velocity[self.controlled] = self._commanded[self.controlled]
            kinematic[self.controlled] = False
            active[self.controlled] = crowd.active[self.controlled]
        self._set_kinematic(kinematic)
        return velocity, kinematic, drive.target, active

    def _advance_bodies(self, velocity, kinematic, active, target, robot_next) -> None:
        """Pymunk integrates positions with the velocities at the start of a step and then
        solves contacts on the velocities. Reactive pedestrians therefore get their command as
        a force that reaches it in one substep, and keep the contact-corrected velocity they
        left the last substep with: overwriting it would erase the contact response and let
        dense crowds press through each other and through walls. Kinematic bodies (replayed
        pedestrians, robot proxies) get their velocity directly (``_world_step``)."""
        crowd = self.crowd
        nan, fixes, n_pairs, n_walls = _world_step.advance_bodies(
            self._native.addresses, self._native.set_values, self._got, self._before,
            self._rows_ped, self._rows_ped_index, self._rows_robot, self._rows_robot_index,
            self._park, crowd.position, crowd.velocity, crowd.mass, crowd.radius, crowd.ids,
            crowd.active, velocity, kinematic, active, target, self.robot_state, robot_next,
            self._segments4, self.config.wall_radius, self.config.substep,
            self.config.max_drive_force, self.config.robot_radius, self._lookup_ids,
            self._lookup_code, self._pairs, self._walls, self._rows_disc, self._disc_state,
        )  # fmt: skip
        self.nan_events += nan
        self.contacts.wall_corrections += fixes
        self._keep_contacts(n_pairs, n_walls)

    def _check_robot_contacts(self) -> None:
        """Geometric robot contacts (kinematic bodies do not collide in Pymunk)."""
        if self.n_robots == 0:
            return
        crowd = self.crowd
        rr = self.config.robot_radius
        n_hits = _world_step.robot_contacts(self.robot_state, rr, crowd.position, crowd.radius,
                                            crowd.active, self.contacts.min_clearance,
                                            self._hits)  # fmt: skip
        for r, j in self._hits[:n_hits].tolist():
            self.contacts.robot_ped.add((r, int(crowd.ids[j])))
        if self.obstacles.polygons:
            clearance = self.obstacles.clearance(self.robot_state[:, :2])
        else:
            clearance = _world_step.segment_clearance(self.robot_state, self._segments4)
        self._robot_wall_contacts(clearance)

    def _robot_wall_contacts(self, clearance: np.ndarray) -> None:
        wall = clearance - self.config.robot_radius - self.config.wall_radius
        for r in np.flatnonzero(wall < 0.0):
            self.contacts.robot_wall.add(int(r))

    def pedestrians(self) -> np.ndarray:
        """(n_active, 4) [x, y, vx, vy] of the pedestrians present now (ids: ``active_ids``)."""
        crowd = self.crowd
        a = crowd.active
        if a.all():  # the same rows, without two boolean gathers
            return np.concatenate([crowd.position, crowd.velocity], axis=1)
        return np.concatenate([crowd.position[a], crowd.velocity[a]], axis=1)

    @property
    def active_ids(self) -> np.ndarray:
        return self.crowd.ids[self.crowd.active]

    def step(self, robot_trajectory: np.ndarray | None = None) -> StepContacts:
        """One env step of substeps with robots at fixed or given per-substep states.

        ``robot_trajectory`` (substeps, m, 4); None keeps the robots where they are. For
        lock-step coupling with a robot backend, call :meth:`substep` yourself instead.
        """
        self.begin_step()
        for k in range(self.config.substeps):
            nxt = (
                self.robot_state * [1, 1, 0, 0] if robot_trajectory is None else robot_trajectory[k]
            )
            self.substep(nxt)
        return self.contacts
