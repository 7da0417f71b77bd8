"""Pedestrian bodies, walls and obstacles that share the MuJoCo scene with the robot.

Pedestrians are dynamic bodies that carry their weight (:class:`PedestrianBodies`). Each sits
on three slide joints: x and y, driven every 1 ms physics tick towards its Pymunk motion by a
force-limited velocity servo, and z, free under gravity, the body standing on the floor
through a frictionless contact of its own (an explicit pair). Their velocity is a degree of
freedom of the model, so MuJoCo's contact solver sees the real relative velocity of a person
walking into the robot (a mocap capsule teleported along the same path has none). Within one
Pymunk substep the reference is ``p0 + v0 (t - t0)``: Chipmunk integrates positions with the
velocities at the start of its step, so this is exactly the path Pymunk's disc takes between
two substeps.

Why a vertical joint: a capsule held at a fixed height has an infinitely strong leg. When its
lower hemisphere rode onto Digit's stance foot it pressed the foot down at a median 746 N and
up to 2.4 kN, more than the person's weight (687 N; benchmarks/person_contact.py on ZARA1,
docs/scenarios.md). Standing on the floor, a person lifted by a foot leaves the floor, and
over any interval the vertical impulse it gives the robot is at most ``m g T`` plus its own
change of vertical momentum: it cannot bear down harder than its weight except while it
lands. The floor contact carries no friction because the servo is the feet's traction.

Person model (figures cited where they come from):

- mass: the crowd's (70 kg by default, ``crowd.mass``);
- compliance: the contact's time constant is set so that a person pressed against the
  robot's torso has an effective stiffness of about 25 N/mm, the chest and pelvis figure of
  ISO/TS 15066:2016 (Annex A, Table A.3, body model for transient contact);
- the servo force is limited to ``mu N`` with mu = 0.8 (rubber sole on a dry floor) and N the
  person's load on the floor in the tick before (``m g`` standing): a person's feet cannot
  push or resist harder than friction allows, so the robot can move a MuJoCo person off its
  Pymunk path when it pushes harder than that, and a person whose weight rests on the robot
  (lifted off the floor) has no traction to push with.

Walls (segments) are static boxes ``2 * wall_radius`` thick and :data:`OBSTACLE_HEIGHT` high,
convex polygons static prisms (a mesh, collided as its convex hull). Neither collides with
the floor or the pedestrians; both collide with every robot geom.

Example:
    >>> import mujoco
    >>> spec = mujoco.MjSpec()
    >>> _ = spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 1])
    >>> add_pedestrian_slots(spec, 2)
    >>> add_obstacles(spec, [[[0.0, 2.0], [4.0, 2.0]]], [])
    >>> model = spec.compile()
    >>> bodies = PedestrianBodies(model, 2)
    >>> model.nv, bodies.dofs.shape
    (6, (2, 2))
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np

from robot.limits import PEDESTRIAN_RADIUS

PARK_DISTANCE = 1000.0  # m: unused pedestrian slots stand here, 2 m apart
PED_HEIGHT = 1.7  # m
PERSON_MASS = 70.0  # kg, the crowd's default disc mass
FOOT_FRICTION = 0.8  # rubber sole on a dry floor: bounds the servo force to mu m g
# Contact time constant (s) of a pedestrian capsule: with MuJoCo's default impedance it gives
# the ISO/TS 15066 chest / pelvis stiffness of about 25 N/mm against the robot's torso
# (measured: tests/robot/test_crowd_bodies.py; MuJoCo's default 0.02 s gives about 55 N/mm).
PERSON_TIMECONST = 0.18
VELOCITY_TIMECONST = 0.01  # s: the servo's velocity error decays this fast (unsaturated)
POSITION_TIMECONST = 0.05  # s: drift from the Pymunk path is fed back this fast
OBSTACLE_HEIGHT = 1.5  # m
PED_CONTYPE, PED_CONAFFINITY = 4, 2  # with the robot (contype 2); the floor through a pair
OBSTACLE_CONTYPE, OBSTACLE_CONAFFINITY = 8, 2


def add_pedestrian_slots(
    spec: mujoco.MjSpec,
    n_slots: int,
    mass: float = PERSON_MASS,
    radius: float = PEDESTRIAN_RADIUS,
    floor: str = "floor",
) -> None:
    """Add ``n_slots`` pedestrian bodies ``pedestrian_<i>`` (capsule geom ``..._geom``), each
    on slide joints ``..._x`` / ``..._y`` / ``..._z`` whose zero is its parking place, standing
    on the geom ``floor`` through a frictionless contact pair (condim 1)."""
    for i in range(n_slots):
        body = spec.worldbody.add_body(
            name=f"pedestrian_{i}",
            pos=[PARK_DISTANCE + 2.0 * i, PARK_DISTANCE, 0.0],
            mass=mass,
            inertia=[0.1 * mass, 0.1 * mass, 0.05 * mass],
            explicitinertial=True,
        )
        for axis, name in (([1.0, 0.0, 0.0], "x"), ([0.0, 1.0, 0.0], "y"), ([0.0, 0.0, 1.0], "z")):
            body.add_joint(
                name=f"pedestrian_{i}_{name}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=axis
            )
        body.add_geom(
            name=f"pedestrian_{i}_geom",
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            size=[radius, 0.5 * PED_HEIGHT - radius, 0.0],
            pos=[0.0, 0.0, 0.5 * PED_HEIGHT],
            contype=PED_CONTYPE,
            conaffinity=PED_CONAFFINITY,
            solref=[PERSON_TIMECONST, 1.0],
            density=0.0,
            rgba=[0.9, 0.5, 0.2, 0.8],
        )
        # The floor carries the person's weight; traction is the servo's (no friction here).
        spec.add_pair(geomname1=f"pedestrian_{i}_geom", geomname2=floor, condim=1)


def add_obstacles(
    spec: mujoco.MjSpec,
    segments: np.ndarray | Sequence,
    polygons: Sequence[np.ndarray],
    wall_radius: float = 0.05,
    height: float = OBSTACLE_HEIGHT,
) -> None:
    """Static geoms: each segment (2, 2) a box ``2 * wall_radius`` thick, each convex
    polygon (v, 2) a prism (mesh), all ``height`` high, colliding with the robot only."""
    segs = np.asarray(segments, float).reshape(-1, 2, 2)
    for k, (a, b) in enumerate(segs):
        mid, d = 0.5 * (a + b), b - a
        half_len = 0.5 * float(np.hypot(*d)) + wall_radius
        yaw = math.atan2(d[1], d[0])
        spec.worldbody.add_geom(
            name=f"obstacle_wall_{k}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[half_len, wall_radius, 0.5 * height],
            pos=[mid[0], mid[1], 0.5 * height],
            quat=[math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw)],
            contype=OBSTACLE_CONTYPE,
            conaffinity=OBSTACLE_CONAFFINITY,
            rgba=[0.55, 0.55, 0.6, 1.0],
        )
    for k, poly in enumerate(polygons):
        pts = np.asarray(poly, float).reshape(-1, 2)
        verts = np.concatenate(
            [
                np.column_stack([pts, np.zeros(len(pts))]),
                np.column_stack([pts, np.full(len(pts), height)]),
            ]
        )
        spec.add_mesh(name=f"obstacle_polygon_{k}_mesh", uservert=verts.ravel().tolist())
        spec.worldbody.add_geom(
            name=f"obstacle_polygon_{k}",
            type=mujoco.mjtGeom.mjGEOM_MESH,
            meshname=f"obstacle_polygon_{k}_mesh",
            contype=OBSTACLE_CONTYPE,
            conaffinity=OBSTACLE_CONAFFINITY,
            rgba=[0.55, 0.55, 0.6, 1.0],
        )


def obstacle_geoms(model: mujoco.MjModel) -> np.ndarray:
    """Ids of the obstacle geoms (walls and polygons) in a compiled model."""
    return np.array(
        [
            g
            for g in range(model.ngeom)
            if (mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or "").startswith("obstacle_")
        ],
        dtype=int,
    )


class PedestrianBodies:
    """Drives the pedestrian slot bodies of a compiled model along given planar motions.

    :meth:`set_targets` gives each slot a reference ``p + v (t - t0)``; :meth:`apply` (called
    every physics tick between ``mj_step1`` and ``mj_step2``) writes the servo force on the
    slots' horizontal slide joints into ``qfrc_applied``:
    ``F = clip(m (v_ref + (p_ref - q) / T_p - qdot) / T_v, +-mu N)``, with N the floor load
    that :meth:`read_floor_load` took after the previous ``mj_step2``. Vertically only gravity
    and contacts act.
    """

    def __init__(self, model: mujoco.MjModel, n_slots: int, floor: str = "floor") -> None:
        self.n = n_slots
        jid = [
            [
                mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"pedestrian_{i}_{a}")
                for a in "xyz"
            ]
            for i in range(n_slots)
        ]
        dofs = np.array([[model.jnt_dofadr[j] for j in row] for row in jid], int).reshape(-1, 3)
        qadr = np.array([[model.jnt_qposadr[j] for j in row] for row in jid], int).reshape(-1, 3)
        self.dofs, self.qpos_adr = dofs[:, :2].copy(), qadr[:, :2].copy()
        self.z_dofs, self.z_qpos_adr = dofs[:, 2].copy(), qadr[:, 2].copy()
        self.park = np.column_stack(
            [PARK_DISTANCE + 2.0 * np.arange(n_slots), np.full(n_slots, PARK_DISTANCE)]
        )
        bodies = [
            mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"pedestrian_{i}")
            for i in range(n_slots)
        ]
        self.mass = np.array([model.body_mass[b] for b in bodies], float)
        self.weight = self.mass * float(-model.opt.gravity[2])
        # Standing before the first tick's contacts exist: the floor carries the weight.
        self.floor_load = self.weight.copy()
        self.ref_pos = self.park.copy()
        self.ref_vel = np.zeros((n_slots, 2))
        self.ref_time = 0.0
        self._dof_flat = self.dofs.ravel()
        self._qpos_flat = self.qpos_adr.ravel()
        self._floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, floor)
        # slot of each geom id (+1 so that the lookup of any id is an index; -1: not a person)
        self._slot_of = np.full(model.ngeom + 1, -1, int)
        for i in range(n_slots):
            g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"pedestrian_{i}_geom")
            self._slot_of[g + 1] = i

    @property
    def force_limit(self) -> np.ndarray:
        """(n,) the servo's bound now: friction on the floor load, ``mu N``."""
        return FOOT_FRICTION * self.floor_load

    def positions(self, data: mujoco.MjData) -> np.ndarray:
        """(n, 2) world positions of the slots now."""
        return data.qpos[self._qpos_flat].reshape(self.n, 2) + self.park

    def velocities(self, data: mujoco.MjData) -> np.ndarray:
        return data.qvel[self._dof_flat].reshape(self.n, 2).copy()

    def heights(self, data: mujoco.MjData) -> np.ndarray:
        """(n,) each body's height above its standing height (its z joint)."""
        return data.qpos[self.z_qpos_adr].copy()

    def place(
        self, data: mujoco.MjData, slots: np.ndarray, pos: np.ndarray, vel: np.ndarray
    ) -> None:
        """Put ``slots`` at ``pos`` with velocity ``vel`` (a teleport: slots entering the
        scene or parked; call before the next ``mj_step``). Their height stays (standing on
        the floor), their vertical velocity is zeroed."""
        slots = np.asarray(slots, int)
        if slots.size == 0:
            return
        data.qpos[self.qpos_adr[slots].ravel()] = (
            np.asarray(pos, float) - self.park[slots]
        ).ravel()
        data.qvel[self.dofs[slots].ravel()] = np.asarray(vel, float).ravel()
        data.qvel[self.z_dofs[slots]] = 0.0

    def set_targets(self, time: float, pos: np.ndarray, vel: np.ndarray) -> None:
        """Every slot's reference from ``time`` on: ``pos + vel (t - time)``, (n, 2) each."""
        self.ref_time = float(time)
        self.ref_pos = np.asarray(pos, float).reshape(self.n, 2).copy()
        self.ref_vel = np.asarray(vel, float).reshape(self.n, 2).copy()

    def apply(self, data: mujoco.MjData) -> None:
        """Write this tick's servo forces (the only forces applied, and only to pedestrians)."""
        tau = float(data.time) - self.ref_time
        p_ref = self.ref_pos + tau * self.ref_vel
        q = data.qpos[self._qpos_flat].reshape(self.n, 2) + self.park
        qd = data.qvel[self._dof_flat].reshape(self.n, 2)
        v_cmd = self.ref_vel + (p_ref - q) / POSITION_TIMECONST
        f = self.mass[:, None] * (v_cmd - qd) / VELOCITY_TIMECONST
        norm = np.hypot(f[:, 0], f[:, 1])
        scale = np.minimum(1.0, self.force_limit / np.maximum(norm, 1e-12))
        data.qfrc_applied[self._dof_flat] = (f * scale[:, None]).ravel()

    def read_floor_load(self, data: mujoco.MjData) -> None:
        """Take each slot's floor contact force from the step just solved (after
        ``mj_step2``): the next tick's traction bound. A person off the floor has none."""
        self.floor_load[:] = 0.0
        ncon = data.ncon
        if not ncon:
            return
        g1, g2 = data.contact.geom1[:ncon], data.contact.geom2[:ncon]
        person = np.where(g1 == self._floor, g2, np.where(g2 == self._floor, g1, -1))
        slot = self._slot_of[person + 1]
        addr = data.contact.efc_address[:ncon]
        on = np.flatnonzero((slot >= 0) & (addr >= 0))
        if on.size:  # condim 1: the normal force is the contact's one constraint row
            np.add.at(self.floor_load, slot[on], data.efc_force[addr[on]])
