"""MuJoCo simulation of the Digit-like robot walking on its own, with pedestrian proxies.

Nothing holds the robot up: no weld, no equality constraint, no mocap body and no applied
force act on it (tests/robot/test_digit_model.py checks the compiled model). It stands on its
box feet or falls. Pedestrians are a fixed number of capsule bodies (``n_pedestrian_slots``)
on x / y / z slide joints, driven horizontally every tick towards their given motion by
servos bounded by friction on their floor load, standing on the floor under gravity, parked
far away when unused, that collide with the robot's geoms (and not with each other);
walls and obstacles are static geoms (robot/crowd_bodies.py). The controller runs on a
robot-only copy of the model (the pedestrians' degrees of freedom stay out of its inverse
dynamics).

Public API (stable; used by the coupled runner):

    >>> from robot.sim import DigitSim
    >>> sim = DigitSim(model_path=None, seed=0, n_pedestrian_slots=16)
    >>> sim.reset(x=0.0, y=0.0, heading=0.0)   # standing; walking starts after a weight shift
    >>> sim.set_command(v_sag=0.5, dth=0.0, v_lat=0.0)  # applies from the next walking step
    >>> sim.advance(0.05)                      # dt: a multiple of the 1 ms timestep
    >>> sim.set_pedestrians([[3.0, 0.0]], [[-1.0, 0.0]])  # radius: PEDESTRIAN_RADIUS
    >>> bool(sim.fell), round(sim.time, 3)
    (False, 0.05)

Accessors: ``pelvis_position()``, ``com_position()``, ``com_velocity()``, ``heading()``,
``fell``, ``fall_reason``, ``time``, ``footsteps`` (touchdowns), ``pedestrian_contacts()``,
``obstacle_contact()``,
``qpos``, ``model``, ``data``, ``walking``, ``step_index``. Walking steps last exactly
``step_time`` = 0.4 s; the first starts ``start_delay`` (0.7 s) after reset, so a caller
aligned with 0.4 s env steps can call ``advance(start_delay)`` once after ``reset``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import mujoco
import numpy as np

from robot.crowd_bodies import (
    PED_HEIGHT,
    PedestrianBodies,
    add_obstacles,
    add_pedestrian_slots,
    obstacle_geoms,
)
from robot.gait import Footstep, WalkerParams
from robot.limits import PEDESTRIAN_RADIUS
from robot.lip import wrap_angle
from robot.robot_map import SIDES, JointNames, RobotMap
from robot.walker import WalkingController

PELVIS_MIN = 0.55  # m: fall when the pelvis is lower
TILT_MAX = math.radians(45.0)  # fall when the torso tilts more


def default_model_path() -> Path:
    """Path of the project's Digit-like MJCF (robot/model/digit.xml)."""
    return Path(str(resources.files("robot") / "model" / "digit.xml"))


@dataclass(frozen=True)
class PedestrianContact:
    """A contact between a pedestrian capsule and a robot geom, force in N (world frame)."""

    slot: int
    robot_geom: str
    position: tuple[float, float, float]
    force: tuple[float, float, float]

    @property
    def normal_force(self) -> float:
        return float(np.linalg.norm(self.force))


def _build_model(
    path: Path,
    n_slots: int,
    segments: np.ndarray | None,
    polygons: tuple[np.ndarray, ...],
    floor: str,
) -> mujoco.MjModel:
    spec = mujoco.MjSpec.from_file(str(path))
    add_pedestrian_slots(spec, n_slots, floor=floor)
    if segments is not None or polygons:
        add_obstacles(spec, np.zeros((0, 2, 2)) if segments is None else segments, polygons)
    return spec.compile()


def _robot_nv(path: Path) -> int:
    return int(mujoco.MjModel.from_xml_path(str(path)).nv)


class _RobotMirror:
    """A robot-only model whose state copies the robot's part of the scene's state.

    The robot's bodies come first in the scene (pedestrians and obstacles are appended), so its
    qpos / qvel are the scene's leading entries; :meth:`sync` copies them and recomputes the
    position- and velocity-dependent quantities the controller reads (kinematics, CoM, mass
    matrix, passive and bias forces), the same numbers ``mj_step1`` gives the scene.
    """

    def __init__(self, path: Path, scene: mujoco.MjModel) -> None:
        self.model = mujoco.MjModel.from_xml_path(str(path))
        self.data = mujoco.MjData(self.model)
        self.nq, self.nv = self.model.nq, self.model.nv
        for b in range(1, self.model.nbody):  # the robot's bodies lead the scene's
            name = mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_BODY, b)
            if mujoco.mj_name2id(scene, mujoco.mjtObj.mjOBJ_BODY, name) != b:
                raise ValueError(f"body {name!r} is not at the same index in the scene")

    def sync(self, scene_data: mujoco.MjData) -> mujoco.MjData:
        m, d = self.model, self.data
        d.time = scene_data.time
        d.qpos[:] = scene_data.qpos[: self.nq]
        d.qvel[:] = scene_data.qvel[: self.nv]
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_crb(m, d)
        mujoco.mj_comVel(m, d)
        mujoco.mj_passive(m, d)
        mujoco.mj_rne(m, d, 0, d.qfrc_bias)
        return d


def _stand_pose(
    m: mujoco.MjModel,
    d: mujoco.MjData,
    rm: RobotMap,
    x: float,
    y: float,
    heading: float,
    h: float,
    root_xy: np.ndarray | None = None,
) -> None:
    """Set the root and leg joints for standing with feet flat, 0.21 m apart at (x, y)."""
    rx, ry = (x, y) if root_xy is None else (float(root_xy[0]), float(root_xy[1]))
    d.qpos[rm.root_qpos : rm.root_qpos + 3] = (rx, ry, h)
    d.qpos[rm.root_qpos + 3 : rm.root_qpos + 7] = (
        math.cos(0.5 * heading),
        0.0,
        0.0,
        math.sin(0.5 * heading),
    )
    c, s = math.cos(heading), math.sin(heading)
    jacp = np.zeros((3, m.nv))
    jacr = np.zeros((3, m.nv))
    for k, side in enumerate(SIDES):
        lat = 0.105 if side == "left" else -0.105
        goal = np.array([x - s * lat, y + c * lat, 0.0])
        qa, da = rm.leg_qpos[side], rm.leg_dofs[side]
        # Seed with a bent knee so the solver stays on the right branch.
        d.qpos[qa] = 0.0
        d.qpos[rm.qpos_adr[f"{side}_knee"]] = 0.6
        d.qpos[rm.qpos_adr[f"{side}_hip_pitch"]] = 0.3
        d.qpos[rm.qpos_adr[f"{side}_ankle_pitch"]] = 0.3
        for _ in range(60):
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            site = rm.soles[k]
            err_p = goal - d.site_xpos[site]
            q_site = np.zeros(4)
            mujoco.mju_mat2Quat(q_site, d.site_xmat[site])
            err_r = np.zeros(3)
            mujoco.mju_subQuat(
                err_r, d.xquat[rm.pelvis], q_site
            )  # foot orientation -> pelvis's (upright, heading)
            err_r = d.site_xmat[site].reshape(3, 3) @ err_r
            err = np.concatenate([err_p, err_r])
            if np.linalg.norm(err) < 1e-10:
                break
            mujoco.mj_jacSite(m, d, jacp, jacr, site)
            J = np.vstack([jacp, jacr])[:, da]
            dq = np.linalg.lstsq(J, err, rcond=None)[0]
            d.qpos[qa] += dq
    d.qvel[:] = 0.0


def stand(
    m: mujoco.MjModel,
    d: mujoco.MjData,
    rm: RobotMap,
    x: float = 0.0,
    y: float = 0.0,
    heading: float = 0.0,
    pelvis_height: float = 1.0,
) -> None:
    """Put the robot standing in ``d``: pelvis at ``pelvis_height``, feet flat 0.21 m apart
    at (x, y), legs by inverse kinematics, the CoM over the feet's midpoint, at rest."""
    _stand_pose(m, d, rm, x, y, heading, pelvis_height)
    mujoco.mj_forward(m, d)
    # Shift the pelvis (and re-solve the legs) so that the CoM is over the feet's midpoint.
    for _ in range(3):
        off = d.subtree_com[rm.pelvis][:2] - (x, y)
        _stand_pose(m, d, rm, x, y, heading, pelvis_height, root_xy=d.qpos[:2] - off)
        mujoco.mj_forward(m, d)


class DigitSim:
    """The Digit-like robot in MuJoCo with its walking controller at 1 kHz.

    Args:
        model_path: an MJCF of the robot with a floor (default: robot/model/digit.xml).
        seed: seeds the generator used for small initial perturbations (none by default:
            same seed and commands give bitwise the same run).
        n_pedestrian_slots: number of pedestrian bodies (robot/crowd_bodies.py).
        names: joint-name mapping for an external MJCF (robot/robot_map.py).
        params: gait and gain settings.
        backend: "numba" (compiled per-tick kernels) or "numpy" (plain numpy, same results to
            rounding): see robot/wbc.py.
    """

    def __init__(
        self,
        model_path: str | Path | None = None,
        seed: int = 0,
        n_pedestrian_slots: int = 16,
        names: JointNames | None = None,
        params: WalkerParams | None = None,
        backend: str = "numba",
        obstacle_segments: np.ndarray | None = None,
        obstacle_polygons: tuple[np.ndarray, ...] = (),
    ) -> None:
        path = Path(model_path) if model_path is not None else default_model_path()
        floor = (names or JointNames()).floor_geom
        self.model = _build_model(
            path, n_pedestrian_slots, obstacle_segments, obstacle_polygons, floor
        )
        self.data = mujoco.MjData(self.model)
        self.map = RobotMap(self.model, names)
        # The controller knows the robot alone (as a real one would): it runs on a robot-only
        # copy of the model whose state mirrors the robot's part of the scene every tick, so
        # the pedestrian bodies' degrees of freedom never enter its inverse dynamics.
        self._mirror = _RobotMirror(path, self.model) if self.model.nv != _robot_nv(path) else None
        ctrl_model = self._mirror.model if self._mirror is not None else self.model
        ctrl_map = RobotMap(ctrl_model, names) if self._mirror is not None else self.map
        self.controller = WalkingController(ctrl_model, ctrl_map, params, backend=backend)
        self.rng = np.random.default_rng(seed)
        self.n_slots = n_pedestrian_slots
        self.ped_bodies = [
            mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, f"pedestrian_{i}")
            for i in range(n_pedestrian_slots)
        ]
        self.peds = PedestrianBodies(self.model, n_pedestrian_slots, floor)
        self.obstacle_geoms = obstacle_geoms(self.model)
        self._obstacle_geom_set = {int(g) for g in self.obstacle_geoms}
        self.ped_geoms = np.array(
            [
                mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, f"pedestrian_{i}_geom")
                for i in range(n_pedestrian_slots)
            ],
            int,
        )
        self._slot_of_geom = {int(g): i for i, g in enumerate(self.ped_geoms)}
        self.ped_velocities = np.zeros((n_pedestrian_slots, 2))
        self._robot_geom_set = {int(g) for g in self.map.robot_geoms}
        self._foot_geom_set = {int(g) for g in self.map.foot_geoms}
        # Index g + 1 (so that -1, "no geom", maps to False).
        self._non_foot_mask = np.zeros(self.model.ngeom + 1, dtype=bool)
        self._non_foot_mask[np.array(sorted(self._robot_geom_set - self._foot_geom_set)) + 1] = True
        self._tick = 0  # physics steps since construction; floor contacts are checked every 5
        self.fell = False
        self.fall_reason: str | None = None
        self.fall_time: float | None = None
        self._push_force = np.zeros(3)
        self._push_until = -1.0
        self._joint_speed_peak = np.zeros(len(self.map.actuated_dofs))
        self._force = np.zeros(3)
        self._torque = np.zeros(3)
        self.reset()

    # ---------------------------------------------------------------- episode
    def reset(self, x: float = 0.0, y: float = 0.0, heading: float = 0.0) -> None:
        """Stand the robot at (x, y) facing ``heading``; walking starts after a weight shift."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        self.park_pedestrians()
        stand(m, d, self.map, x, y, heading, self.controller.params.pelvis_height)
        self.controller.reset(self._controller_data(), heading)
        self.fell, self.fall_reason, self.fall_time = False, None, None
        self._push_until = -1.0
        self._joint_speed_peak[:] = 0.0
        self._heading_unwrapped = heading
        self._last_yaw = heading

    # ---------------------------------------------------------------- control
    def set_command(self, v_sag: float, dth: float, v_lat: float = 0.0) -> None:
        """Per-step command: mean sagittal speed (m/s), heading change (rad), lateral speed."""
        self.controller.set_command(v_sag, dth, v_lat)

    def push(self, force: tuple[float, float, float], duration: float) -> None:
        """Apply an external force (N, world frame) at the pelvis for ``duration`` seconds.

        For disturbance tests only; by default no force is ever applied to the robot.
        """
        self._push_force = np.asarray(force, dtype=float)
        self._push_until = self.data.time + duration

    def advance(self, dt: float) -> None:
        """Integrate ``dt`` seconds with the controller at every 1 ms physics step."""
        m, d = self.model, self.data
        n = int(round(dt / m.opt.timestep))
        if abs(n * m.opt.timestep - dt) > 1e-9:
            raise ValueError(f"dt={dt} is not a multiple of the timestep {m.opt.timestep}")
        pelvis, peds = self.map.pelvis, self.peds
        dofs, peak = self.map.actuated_dofs, self._joint_speed_peak
        for _ in range(n):
            mujoco.mj_step1(m, d)
            if peds.n:
                peds.apply(d)
            d.ctrl[:] = self.compute_control()
            if d.time < self._push_until - 1e-12:
                d.xfrc_applied[pelvis, :3] = self._push_force
            else:
                d.xfrc_applied[pelvis, :3] = 0.0
            mujoco.mj_step2(m, d)
            if peds.n:
                peds.read_floor_load(d)
            np.maximum(peak, np.abs(d.qvel[dofs]), out=peak)
            self._tick += 1
            if not self.fell:
                self._check_fall()
        self._track_heading()

    def compute_control(self) -> np.ndarray:
        """The controller's actuator inputs for the current state (after ``mj_step1``)."""
        return self.controller.control(self._controller_data())

    def _controller_data(self) -> mujoco.MjData:
        if self._mirror is None:
            return self.data
        return self._mirror.sync(self.data)

    def _check_fall(self) -> None:
        d, rm = self.data, self.map
        reason = None
        if d.xpos[rm.pelvis][2] < PELVIS_MIN:
            reason = "pelvis below 0.55 m"
        elif d.xmat[rm.pelvis][8] < math.cos(TILT_MAX):
            reason = "torso tilt over 45 deg"
        elif d.ncon and self._tick % 5 == 0:
            # Any robot geom other than a foot touching the floor (vectorised over contacts).
            g1 = d.contact.geom1[: d.ncon]
            g2 = d.contact.geom2[: d.ncon]
            other = np.where(g1 == rm.floor, g2, np.where(g2 == rm.floor, g1, -1))
            bad = other[self._non_foot_mask[other + 1]]
            if bad.size:
                name = mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_GEOM, int(bad[0]))
                reason = f"{name} touched the floor"
        if reason is not None:
            self.fell, self.fall_reason, self.fall_time = True, reason, float(d.time)

    def _track_heading(self) -> None:
        yaw = self._yaw()
        self._heading_unwrapped += wrap_angle(yaw - self._last_yaw)
        self._last_yaw = yaw

    # ---------------------------------------------------------------- pedestrians
    def park_pedestrians(self) -> None:
        peds = self.peds
        slots = np.arange(peds.n)
        peds.place(self.data, slots, peds.park, np.zeros((peds.n, 2)))
        peds.set_targets(self.data.time, peds.park, np.zeros((peds.n, 2)))
        peds.floor_load[:] = peds.weight  # standing (reset: before any contact is solved)
        self.ped_velocities[:] = 0.0

    def set_pedestrians(
        self,
        positions: np.ndarray,
        velocities: np.ndarray | None = None,
        radius: float = PEDESTRIAN_RADIUS,
        placed: np.ndarray | None = None,
        slots: np.ndarray | None = None,
    ) -> None:
        """Drive slots ``slots`` (default the first n) along ``positions`` (n, 2) +
        ``velocities`` (n, 2) x time from now; the other slots are parked. ``placed`` (n,)
        bool: which are put there at once (a pedestrian new to its slot; default all); the
        others are driven there by their servos (the same pedestrian, one substep later)."""
        pos = np.asarray(positions, dtype=float).reshape(-1, 2)
        n = len(pos)
        if n > self.n_slots:
            raise ValueError(f"{n} pedestrians but only {self.n_slots} slots")
        vel = np.zeros_like(pos) if velocities is None else np.asarray(velocities).reshape(-1, 2)
        idx = np.arange(n) if slots is None else np.asarray(slots, int).reshape(n)
        peds = self.peds
        half = max(0.5 * PED_HEIGHT - radius, 0.0)
        g = self.ped_geoms
        self.model.geom_size[g, 0] = radius
        self.model.geom_size[g, 1] = half
        self.model.geom_rbound[g] = radius + half
        ref_pos, ref_vel = peds.park.copy(), np.zeros((peds.n, 2))
        ref_pos[idx], ref_vel[idx] = pos, vel
        fresh = np.ones(n, bool) if placed is None else np.asarray(placed, bool).reshape(n)
        parked = np.ones(peds.n, bool)
        parked[idx] = False
        teleport = np.concatenate([idx[fresh], np.flatnonzero(parked)])
        peds.place(self.data, teleport, ref_pos[teleport], ref_vel[teleport])
        peds.set_targets(self.data.time, ref_pos, ref_vel)
        self.ped_velocities[:] = ref_vel

    def obstacle_contact(self) -> str | None:
        """Name of an obstacle geom a robot geom touches now, or None."""
        d = self.data
        if not self._obstacle_geom_set or not d.ncon:
            return None
        for i in range(d.ncon):
            c = d.contact[i]
            g1, g2 = int(c.geom1), int(c.geom2)
            if g1 in self._obstacle_geom_set and g2 in self._robot_geom_set:
                return mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_GEOM, g1)
            if g2 in self._obstacle_geom_set and g1 in self._robot_geom_set:
                return mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_GEOM, g2)
        return None

    def pedestrian_contacts(self) -> list[PedestrianContact]:
        """Contacts between pedestrian capsules and robot geoms at the current state."""
        m, d = self.model, self.data
        out = []
        f6 = np.zeros(6)
        for i in range(d.ncon):
            c = d.contact[i]
            g1, g2 = int(c.geom1), int(c.geom2)
            slot, robot = (
                (self._slot_of_geom[g1], g2)
                if g1 in self._slot_of_geom
                else (self._slot_of_geom.get(g2), g1)
            )
            if slot is None or robot not in self._robot_geom_set:
                continue
            mujoco.mj_contactForce(m, d, i, f6)
            frame = np.asarray(c.frame).reshape(3, 3)
            force = frame.T @ f6[:3]
            out.append(
                PedestrianContact(
                    slot,
                    mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, robot),
                    tuple(float(v) for v in c.pos),
                    tuple(float(v) for v in force),
                )
            )
        return out

    # ---------------------------------------------------------------- accessors
    @property
    def time(self) -> float:
        return float(self.data.time)

    @property
    def qpos(self) -> np.ndarray:
        """The robot's configuration (its own model's layout: pedestrians left out)."""
        nq = self._mirror.nq if self._mirror is not None else self.model.nq
        return self.data.qpos[:nq].copy()

    @property
    def footsteps(self) -> list[Footstep]:
        return list(self.controller.footsteps)

    @property
    def walking(self) -> bool:
        return self.controller.walking

    @property
    def step_index(self) -> int:
        return self.controller.step_index

    @property
    def start_delay(self) -> float:
        p = self.controller.params
        return p.stand_time + p.shift_time

    def reset_joint_speed_peak(self) -> None:
        """Start the joint speed peaks of :meth:`joint_speed_ratios` again from now."""
        self._joint_speed_peak[:] = 0.0

    def joint_speed_ratios(self) -> dict[str, float]:
        """Largest |joint speed| / its limit since reset, per actuated joint (role name)."""
        ratio = self._joint_speed_peak / self.map.speed_limit
        return {r: float(v) for r, v in zip(self.map.actuated_roles, ratio, strict=True)}

    def pelvis_position(self) -> np.ndarray:
        return self.data.xpos[self.map.pelvis].copy()

    def com_position(self) -> np.ndarray:
        return self.data.subtree_com[self.map.pelvis].copy()

    def com_velocity(self) -> np.ndarray:
        mujoco.mj_subtreeVel(self.model, self.data)
        return self.data.subtree_linvel[self.map.pelvis].copy()

    def _yaw(self) -> float:
        R = self.data.xmat[self.map.pelvis]
        return math.atan2(R[3], R[0])

    def heading(self) -> float:
        """Pelvis yaw in (-pi, pi]."""
        return self._yaw()

    def heading_unwrapped(self) -> float:
        """Pelvis yaw accumulated since reset (no wrap-around)."""
        return self._heading_unwrapped
