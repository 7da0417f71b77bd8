"""The walking controller: ALIP foot placement + swing trajectory + task-space full-body control.

Phases: ``stand`` (double support, CoM over the feet), ``shift`` (double support, the weight
moves over the first stance foot) and ``walk`` (single support steps of exactly T = 0.4 s; the
stance and swing legs switch on time at T, the swing foot arriving at floor height then).

In each walking step, every 1 kHz tick:
1. ALIP (robot/alip.py): CoM and angular momentum about the stance contact (true momentum from
   MuJoCo's mj_subtreeVel) -> predicted end-of-step state -> next foot position such that the
   momentum at the end of the next step meets the target from the command (sagittal mean
   speed, periodic lateral momentum for the 0.4 m step width, lateral velocity), in the frame
   of the next heading.
2. Swing foot: minimum-jerk horizontal path from lift-off to the (re-planned) target, vertical
   apex 0.1 m, yaw turning to the next heading; the target freezes 50 ms before touchdown.
3. Pelvis/torso: height and upright orientation held; yaw turns by the step's heading change
   through the stance hip yaw.
4. Full-body inverse dynamics (robot/wbc.py) with passive stance ankles -> saturated torques.

Example:
    >>> import mujoco
    >>> from robot.sim import default_model_path
    >>> from robot.robot_map import RobotMap
    >>> from robot.walker import WalkingController
    >>> m = mujoco.MjModel.from_xml_path(str(default_model_path()))
    >>> ctrl = WalkingController(m, RobotMap(m))
    >>> ctrl.params.step_time
    0.4
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from robot.alip import AlipParams
from robot.robot_map import RobotMap
from robot.wbc import Task, TaskSpaceController

LEFT, RIGHT = 0, 1


@dataclass(frozen=True)
class WalkerParams:
    """Gait and gain settings of the walking controller (SI units)."""

    step_time: float = 0.4
    step_width: float = 0.4
    swing_apex: float = 0.1
    pelvis_height: float = 1.0
    stand_time: float = 0.4
    shift_time: float = 0.8
    shift_offset: float = 0.03  # m: CoM left of the first (right) stance foot at lift-off
    liftoff_load: float = 0.15  # fraction of the weight on the first swing foot at lift-off
    target_freeze: float = 0.05  # s before touchdown
    # Largest change of the mean speed command from one step to the next (m/s): what the LIP
    # step map allows inside the foot-placement and CoM-offset bounds is 0.05-0.38 m/s per step
    # (robot/lip.py), so a planner's command passes; a larger jump is walked over several steps.
    max_speed_step: float = 0.4
    max_step_sag: tuple[float, float] = (-0.45, 0.65)
    max_step_lat: tuple[float, float] = (0.12, 0.75)  # |lateral foot spacing|
    kp_pelvis_rot: float = 400.0
    kd_pelvis_rot: float = 40.0
    kp_height: float = 400.0
    kd_height: float = 40.0
    kp_swing: float = 1600.0
    kd_swing: float = 80.0
    kp_swing_rot: float = 400.0
    kd_swing_rot: float = 40.0
    kp_com: float = 60.0
    kd_com: float = 15.0
    ki_speed: float = 0.3  # per step, on the measured mean step speed
    ki_width: float = 0.3  # per step, on the measured step width
    # Pelvis yaw task weight while the foot/hip yaw saturates: None = 1.0 with arm joints (they
    # swing against the legs' yaw momentum), 1e-3 with rigid arms (the torso yaws instead).
    yaw_relief_weight: float | None = None
    # m: |foot yaw moment| <= this x normal force. A box foot on four corner contacts holds up
    # to mu x 0.124 m (corner radius) x normal force; 0.08 keeps a third of it in reserve
    # (0.04: pelvis yaw 70 deg peak-to-peak at 1.0 m/s; 0.12: the foot spins at 1.3 m/s).
    foot_yaw_friction: float = 0.08
    kp_arm: float = 25.0  # arm posture (single support): soft, so that the arms can swing
    kd_arm: float = 10.0
    arm_weight: float = 1e-2
    kp_posture: float = 100.0
    kd_posture: float = 20.0
    posture_weight: float = 1e-2


@dataclass
class Command:
    """Per-step command: mean sagittal speed (m/s), heading change (rad), lateral speed (m/s)."""

    v_sag: float = 0.0
    dth: float = 0.0
    v_lat: float = 0.0


@dataclass
class Footstep:
    """A touchdown: time (s), side ('left'/'right'), sole position (x, y) and yaw (rad)."""

    time: float
    side: str
    x: float
    y: float
    yaw: float


@dataclass
class _State:
    phase: str = "stand"
    phase_start: float = 0.0
    t0: float = 0.0  # reset time; walking step k ends at t0 + start_delay + (k + 1) T
    step_end: float = 0.0
    stance: int = RIGHT
    heading: float = 0.0  # commanded heading at the start of this step (unwrapped)
    heading_next: float = 0.0
    command: Command = field(default_factory=Command)
    swing_start: np.ndarray = field(default_factory=lambda: np.zeros(3))
    swing_yaw_start: float = 0.0
    target: np.ndarray = field(default_factory=lambda: np.zeros(2))
    stand_com: np.ndarray = field(default_factory=lambda: np.zeros(2))
    step_index: int = 0
    relatched: bool = False
    step_start_com: np.ndarray = field(default_factory=lambda: np.zeros(2))
    prev_command: Command = field(default_factory=Command)
    yaw_error_lo: float = 0.0  # rad: pelvis yaw - its reference, extremes in this step
    yaw_error_hi: float = 0.0
    speed_bias: float = 0.0  # m/s added to the sagittal target (integral action)
    width_bias: float = 0.0  # m added to the step width target (integral action)


def _min_jerk(phi: float) -> tuple[float, float, float]:
    p = min(max(phi, 0.0), 1.0)
    s = p * p * p * (10.0 - 15.0 * p + 6.0 * p * p)
    sd = 30.0 * p * p * (1.0 - p) ** 2
    sdd = 60.0 * p * (1.0 - p) * (1.0 - 2.0 * p)
    return s, sd, sdd


def _yaw_quat(yaw: float) -> np.ndarray:
    return np.array([math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw)])


def _yaw_of(xmat: np.ndarray) -> float:
    return math.atan2(xmat[3], xmat[0])


class WalkingController:
    """ALIP + task-space full-body walking controller for a :class:`RobotMap` robot.

    Call :meth:`reset` after placing the robot standing, :meth:`set_command` at any time (it
    applies from the next walking step) and :meth:`control` once per physics tick after the
    kinematics of the current state are computed (mj_step1 / mj_forward); it returns the
    actuator controls.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        rmap: RobotMap,
        params: WalkerParams | None = None,
        backend: str = "numba",
    ) -> None:
        self.model = model
        self.map = rmap
        self.params = params or WalkerParams()
        self.wbc = TaskSpaceController(
            model, rmap.actuated_dofs, rmap.torque_limit, backend=backend
        )
        self.nv = model.nv
        self.alip = AlipParams(mass=rmap.mass, height=0.93, step_time=self.params.step_time)
        self._pending = Command()
        self.state = _State()
        self.footsteps: list[Footstep] = []
        self.yaw_error_pp: list[float] = []  # per finished walking step, rad
        self.q_nominal = np.zeros(model.nq)
        # Preallocated Jacobian buffers.
        self._jp = np.zeros((3, self.nv))
        self._jr = np.zeros((3, self.nv))
        self._sole_jac = [np.zeros((6, self.nv)) for _ in range(2)]
        self._sole_jdot = [np.zeros((6, self.nv)) for _ in range(2)]
        self._pelvis_jac = np.zeros((6, self.nv))
        self._com_jac = np.zeros((3, self.nv))
        self._quat_err = np.zeros(3)
        self._posture_jac = np.zeros((len(rmap.actuated_dofs), self.nv))
        self._posture_jac[np.arange(len(rmap.actuated_dofs)), rmap.actuated_dofs] = 1.0
        self._posture_qpos = np.array(
            [rmap.qpos_adr[r] for r in sorted(rmap.qpos_adr, key=lambda r: rmap.dof_adr[r])]
        )
        self.last_tau = np.zeros(model.nu)
        self._arm_dofs = rmap.arm_dofs
        self._arm_qpos = np.array([rmap.qpos_adr[r] for r in rmap.arm_roles], dtype=int)
        self._arm_jac = np.zeros((len(self._arm_dofs), self.nv))
        self._arm_jac[np.arange(len(self._arm_dofs)), self._arm_dofs] = 1.0
        p = self.params
        self._sw_ref = np.zeros(10)
        self._pel_ref = np.zeros(2)
        self._pel_gains = np.array([p.kp_pelvis_rot, p.kd_pelvis_rot, p.kp_height, p.kd_height])
        self._sw_gains = np.array([p.kp_swing, p.kd_swing, p.kp_swing_rot, p.kd_swing_rot])
        self._zero2 = np.zeros(2)
        self._data: mujoco.MjData | None = None
        self._mz_index = np.array([5], dtype=np.int64)  # yaw moment in the stance wrench
        self._hip_yaw_dof = [rmap.dof_adr[f"{side}_hip_yaw"] for side in ("left", "right")]
        act = {int(dof): a for a, dof in enumerate(rmap.actuated_dofs)}
        self._hip_yaw_limit = [float(rmap.torque_limit[act[d]]) for d in self._hip_yaw_dof]
        self._hip_yaw_act = [act[d] for d in self._hip_yaw_dof]
        p = self.params
        self._gait = np.zeros(17)
        self._gait[11:16] = (*p.max_step_sag, *p.max_step_lat, p.swing_apex)

    # ---------------------------------------------------------------- public
    def reset(self, data: mujoco.MjData, heading: float) -> None:
        """Start standing at the current state (kinematics computed), facing ``heading``."""
        m = self.map
        com_h = float(data.subtree_com[m.pelvis][2] - data.xanchor[m.ankle_joint[0]][2])
        self.alip = AlipParams(mass=m.mass, height=com_h, step_time=self.params.step_time)
        lt = self.alip.omega * self.params.step_time
        self._cosh_T, self._sinh_T = math.cosh(lt), math.sinh(lt)
        a = self.alip
        self._alip_vec = np.array([a.mass, a.omega, a.mass * a.height, self._cosh_T, self._sinh_T])
        self._lat_unit = a.periodic_lateral_speed
        self._speed_factor = a.mean_speed_factor
        self.q_nominal = data.qpos.copy()
        mid = 0.5 * (data.site_xpos[m.soles[0]][:2] + data.site_xpos[m.soles[1]][:2])
        self.state = _State(
            phase="stand", phase_start=float(data.time), t0=float(data.time), heading=heading
        )
        self.state.heading_next = heading
        self.state.stand_com = mid.copy()
        self.footsteps = []
        self.yaw_error_pp = []
        self._pending = Command()

    def set_command(self, v_sag: float, dth: float, v_lat: float = 0.0) -> None:
        """Command for the next walking step (mean sagittal speed, heading change, lateral)."""
        self._pending = Command(float(v_sag), float(dth), float(v_lat))

    @property
    def walking(self) -> bool:
        return self.state.phase == "walk"

    @property
    def step_index(self) -> int:
        return self.state.step_index

    @property
    def commanded_heading(self) -> float:
        """Unwrapped commanded heading at the end of the current step."""
        return self.state.heading_next

    @property
    def current_command(self) -> Command:
        return self.state.command

    def control(self, data: mujoco.MjData) -> np.ndarray:
        """Actuator controls for the current tick."""
        self._data = data
        mujoco.mj_subtreeVel(self.model, data)
        st = self.state
        t = float(data.time)
        p = self.params
        if st.phase == "stand" and t - st.phase_start >= p.stand_time - 1e-9:
            st.phase, st.phase_start = "shift", t
        # Lift off when the shift ends or as soon as the first swing foot is nearly unloaded
        # (its load would otherwise turn negative in the ID and the foot would drag).
        if st.phase == "shift" and (
            t - st.phase_start >= p.shift_time - 1e-9
            or (
                t - st.phase_start > 0.5 * p.shift_time
                and self.wbc.last_force.size == 12
                and self.wbc.last_force[2] < p.liftoff_load * self.map.mass * 9.81
            )
        ):
            self._start_walking(data, t)
        elif st.phase == "walk" and t >= st.step_end - 1e-9:
            self._switch(data, t)
        elif st.phase == "walk" and st.step_index == 0 and not st.relatched:
            if t >= self._boundary(0) - 1e-9:
                # After an early lift-off, the first step takes the command given at the
                # nominal start of walking (step k always runs the k-th command).
                st.relatched = True
                st.command = self._accepted(st.prev_command)
                st.heading_next = st.heading + st.command.dth
        if st.phase == "walk":
            tau = self._single_support(data, t - st.phase_start)
        else:
            tau = self._double_support(data, t - st.phase_start)
        self.last_tau = tau
        return self.map.ctrl_for_torque(tau, data.qvel)

    # ---------------------------------------------------------------- phases
    def _start_walking(self, data: mujoco.MjData, t: float) -> None:
        st = self.state
        st.phase, st.phase_start, st.stance = "walk", t, RIGHT
        # Steps stay aligned with t0 + start_delay + k T even after an early lift-off (the
        # first step is then longer).
        st.step_end = self._boundary(1)
        st.step_start_com = data.subtree_com[self.map.pelvis][:2].copy()
        self._begin_step(data, t)

    def _boundary(self, k: int) -> float:
        p = self.params
        return self.state.t0 + p.stand_time + p.shift_time + k * p.step_time

    def _adapt(self, data: mujoco.MjData) -> None:
        """Integral action on the two gait outputs the ALIP model gets wrong on this robot.

        The momentum of a step's end is set by the foot placement of the step before, so the
        mean speed of the step that just ended answers the command of the step before it. The
        centroidal momentum of the legs and torso makes the real robot 10-20 % slower and
        wider-stepping than the ALIP predicts; a slow per-step integral removes the bias.
        Updates are skipped while the command changes (no wind-up on transients).
        """
        st, p = self.state, self.params
        com = data.subtree_com[self.map.pelvis][:2]
        mean_heading = 0.5 * (st.heading + st.heading_next)
        e_s = np.array([math.cos(mean_heading), math.sin(mean_heading)])
        v_meas = float(e_s @ (com - st.step_start_com)) / (st.step_end - st.phase_start)
        steady = (
            abs(st.command.v_sag - st.prev_command.v_sag) < 0.05
            and abs(st.command.dth - st.prev_command.dth) < 0.05
            and abs(st.command.v_lat - st.prev_command.v_lat) < 0.05
        )
        if steady and st.step_index >= 2:
            st.speed_bias = float(
                np.clip(st.speed_bias + p.ki_speed * (st.prev_command.v_sag - v_meas), -0.3, 0.3)
            )
            new = data.site_xpos[self.map.soles[1 - st.stance]][:2]
            old = data.site_xpos[self.map.soles[st.stance]][:2]
            c, sn = math.cos(st.heading_next), math.sin(st.heading_next)
            width = abs(-sn * (new[0] - old[0]) + c * (new[1] - old[1]))
            st.width_bias = float(
                np.clip(st.width_bias + p.ki_width * (p.step_width - width), -0.2, 0.2)
            )
        st.step_start_com = com.copy()

    def _switch(self, data: mujoco.MjData, t: float) -> None:
        st = self.state
        self._adapt(data)
        self.yaw_error_pp.append(st.yaw_error_hi - st.yaw_error_lo)
        st.yaw_error_lo = st.yaw_error_hi = 0.0
        st.stance = 1 - st.stance
        st.phase_start = t
        st.step_end = self._boundary(st.step_index + 2)
        st.heading = st.heading_next
        st.step_index += 1
        sole = data.site_xpos[self.map.soles[st.stance]]
        self.footsteps.append(
            Footstep(
                t,
                "left" if st.stance == LEFT else "right",
                float(sole[0]),
                float(sole[1]),
                _yaw_of(data.site_xmat[self.map.soles[st.stance]]),
            )
        )
        self._begin_step(data, t)

    def _accepted(self, previous: Command) -> Command:
        """The pending command with its speed change from ``previous`` limited."""
        pend, v0, dv = self._pending, previous.v_sag, self.params.max_speed_step
        return Command(min(max(pend.v_sag, v0 - dv), v0 + dv), pend.dth, pend.v_lat)

    def _begin_step(self, data: mujoco.MjData, t: float) -> None:
        st = self.state
        st.prev_command = st.command
        st.command = self._accepted(st.command)
        st.heading_next = st.heading + st.command.dth
        swing_site = self.map.soles[1 - st.stance]
        st.swing_start = data.site_xpos[swing_site].copy()
        # Unwrapped yaw of the swing foot near the commanded heading.
        yaw = _yaw_of(data.site_xmat[swing_site])
        st.swing_yaw_start = st.heading + math.remainder(yaw - st.heading, 2.0 * math.pi)
        st.target = st.swing_start[:2].copy()

    # ---------------------------------------------------------------- tasks
    def _pelvis_tasks(self, data: mujoco.MjData, yaw: float, yaw_rate: float) -> list[Task]:
        m, p = self.map, self.params
        jac = self._pelvis_jac
        mujoco.mj_jacBody(self.model, data, jac[:3], jac[3:], m.pelvis)
        mujoco.mju_subQuat(self._quat_err, _yaw_quat(yaw), data.xquat[m.pelvis])
        R = data.xmat[m.pelvis].reshape(3, 3)
        err = R @ self._quat_err
        omega = jac[3:] @ data.qvel
        a_rot = p.kp_pelvis_rot * err + p.kd_pelvis_rot * (np.array([0, 0, yaw_rate]) - omega)
        z = data.xpos[m.pelvis][2]
        vz = jac[2] @ data.qvel
        a_z = p.kp_height * (p.pelvis_height - z) - p.kd_height * vz
        # Yaw is its own task so that it can yield when the stance hip yaw saturates.
        return [
            Task(jac[3:5], a_rot[:2]),
            Task(jac[5:6], a_rot[2:3]),
            Task(jac[2:3], np.array([a_z])),
        ]

    def _arm_accel(self, data: mujoco.MjData) -> np.ndarray:
        """Soft arm posture: back to the standing pose, leaving the swing to the yaw task."""
        p = self.params
        q = data.qpos[self._arm_qpos]
        return (
            p.kp_arm * (self.q_nominal[self._arm_qpos] - q) - p.kd_arm * data.qvel[self._arm_dofs]
        )

    def _sole_jacobians(self, data: mujoco.MjData, side: int) -> tuple[np.ndarray, np.ndarray]:
        m = self.map
        J = self._sole_jac[side]
        mujoco.mj_jacSite(self.model, data, J[:3], J[3:], m.soles[side])
        Jd = self._sole_jdot[side]
        mujoco.mj_jacDot(
            self.model, data, Jd[:3], Jd[3:], data.site_xpos[m.soles[side]], m.feet[side]
        )
        return J, Jd @ data.qvel

    def _double_support(self, data: mujoco.MjData, tau_phase: float) -> np.ndarray:
        m, p, st = self.map, self.params, self.state
        tasks = self._pelvis_tasks(data, st.heading, 0.0)
        # CoM over the feet (stand) or moving over the right foot (shift).
        com_target, com_vel_d, com_acc_d = st.stand_com.copy(), np.zeros(2), np.zeros(2)
        if st.phase == "shift":
            right = data.site_xpos[m.soles[RIGHT]][:2]
            lateral = np.array([-math.sin(st.heading), math.cos(st.heading)])
            goal = right + p.shift_offset * lateral
            s, sd, sdd = _min_jerk(tau_phase / p.shift_time)
            d = goal - st.stand_com
            com_target = st.stand_com + s * d
            com_vel_d = sd / p.shift_time * d
            com_acc_d = sdd / p.shift_time**2 * d
        mujoco.mj_jacSubtreeCom(self.model, data, self._com_jac, m.pelvis)
        com = data.subtree_com[m.pelvis][:2]
        vcom = data.subtree_linvel[m.pelvis][:2]
        a_com = com_acc_d + p.kp_com * (com_target - com) + p.kd_com * (com_vel_d - vcom)
        a_com = self._cop_feasible(data, com, a_com)
        tasks.append(Task(self._com_jac[:2].copy(), a_com))
        q = data.qpos[self._posture_qpos]
        qd = data.qvel[m.actuated_dofs]
        order = np.argsort(m.actuated_dofs)
        a_post = p.kp_posture * (self.q_nominal[self._posture_qpos] - q) - p.kd_posture * qd[order]
        tasks.append(Task(self._posture_jac[order], a_post, p.posture_weight))
        jacs, biases = [], []
        for side in (LEFT, RIGHT):
            J, b = self._sole_jacobians(data, side)
            jacs.append(J.copy())
            biases.append(b)
        return self.wbc.solve(data, jacs, biases, tasks)

    def _cop_feasible(self, data: mujoco.MjData, com: np.ndarray, a_com: np.ndarray) -> np.ndarray:
        """Clamp a double-support CoM acceleration so that its CoP stays inside the feet.

        LIP: CoP = c - a H / g. The inverse dynamics has no unilateral contact constraints, so
        an infeasible CoM acceleration would ask a foot to pull on the floor (and drag it).
        """
        m, st = self.map, self.state
        c, sn = math.cos(st.heading), math.sin(st.heading)
        soles = [data.site_xpos[m.soles[k]][:2] for k in (LEFT, RIGHT)]
        # Support box in the heading frame, shrunk by a margin (half foot 0.117 x 0.04 m).
        sag = [c * q[0] + sn * q[1] for q in soles]
        lat = [-sn * q[0] + c * q[1] for q in soles]
        lo_s, hi_s = min(sag) - 0.06, max(sag) + 0.06
        lo_l, hi_l = min(lat) + 0.01, max(lat) - 0.01
        cs, cl = c * com[0] + sn * com[1], -sn * com[0] + c * com[1]
        k = 9.81 / self.alip.height
        a_s, a_l = c * a_com[0] + sn * a_com[1], -sn * a_com[0] + c * a_com[1]
        a_s = min(max(a_s, (cs - hi_s) * k), (cs - lo_s) * k)
        a_l = min(max(a_l, (cl - hi_l) * k), (cl - lo_l) * k)
        return np.array([c * a_s - sn * a_l, sn * a_s + c * a_l])

    def _single_support(self, data: mujoco.MjData, tau_phase: float) -> np.ndarray:
        m, p, st = self.map, self.params, self.state
        T = st.step_end - st.phase_start
        stance, swing = st.stance, 1 - st.stance
        phi = tau_phase / T
        s, sd, sdd = _min_jerk(phi)
        dth = st.heading_next - st.heading
        tasks_ref = (st.heading + s * dth, sd / T * dth)  # pelvis yaw and yaw rate
        err = math.remainder(_yaw_of(data.xmat[m.pelvis]) - tasks_ref[0], 2.0 * math.pi)
        st.yaw_error_lo, st.yaw_error_hi = min(st.yaw_error_lo, err), max(st.yaw_error_hi, err)

        if self.wbc.backend == "numba":
            return self._single_support_fast(data, tau_phase, T, phi, s, sd, sdd, tasks_ref)

        # ALIP foot placement in the frame of the next heading.
        if tau_phase <= T - p.target_freeze:
            st.target = self._alip_target(data, T - tau_phase)

        # Swing-foot trajectory (position, velocity, acceleration) to the target.
        p0 = st.swing_start
        delta = st.target - p0[:2]
        pos = np.empty(3)
        vel = np.empty(3)
        acc = np.empty(3)
        pos[:2] = p0[:2] + s * delta
        vel[:2] = sd / T * delta
        acc[:2] = sdd / T**2 * delta
        h, z0 = p.swing_apex, p0[2]
        pc = min(max(phi, 0.0), 1.0)
        pos[2] = 16.0 * h * pc * pc * (1 - pc) ** 2 + z0 * (1.0 - s)
        vel[2] = (16.0 * h * (2 * pc - 6 * pc * pc + 4 * pc**3) - z0 * sd) / T
        acc[2] = (16.0 * h * (2 - 12 * pc + 12 * pc * pc) - z0 * sdd) / T**2
        yaw_d = st.swing_yaw_start + s * (st.heading_next - st.swing_yaw_start)
        yaw_rate = sd / T * (st.heading_next - st.swing_yaw_start)

        Jsw, bsw = self._sole_jacobians(data, swing)
        Jst, bst = self._sole_jacobians(data, stance)
        passive = m.ankle_dofs["left" if stance == LEFT else "right"]
        tasks = self._pelvis_tasks(data, *tasks_ref)
        foot = data.site_xpos[m.soles[swing]]
        vfoot = Jsw[:3] @ data.qvel
        a_pos = acc + p.kp_swing * (pos - foot) + p.kd_swing * (vel - vfoot) - bsw[:3]
        foot_quat = _mat_quat(data.site_xmat[m.soles[swing]])
        mujoco.mju_subQuat(self._quat_err, _yaw_quat(yaw_d), foot_quat)
        err = data.site_xmat[m.soles[swing]].reshape(3, 3) @ self._quat_err
        wfoot = Jsw[3:] @ data.qvel
        a_rot = (
            p.kp_swing_rot * err
            + p.kd_swing_rot * (np.array([0.0, 0.0, yaw_rate]) - wfoot)
            - bsw[3:]
        )
        tasks.append(Task(Jsw[:3], a_pos))
        tasks.append(Task(Jsw[3:], a_rot))
        if len(self._arm_dofs):
            tasks.append(Task(self._arm_jac, self._arm_accel(data), p.arm_weight))

        def solve(weight: float, fixed, tau_fixed, wrench):  # noqa: ANN001, ANN202
            tasks[1] = Task(tasks[1].jac, tasks[1].accel, weight)
            return self.wbc.solve(data, [Jst], [bst], tasks, fixed, tau_fixed, wrench)

        return self._with_yaw_relief(solve, Jst, passive)

    def _raw_torque(self, dof: int, contact_jacs: list[np.ndarray]) -> float:
        """Unsaturated torque of ``dof`` in the last solve."""
        w, d = self.wbc, self._data
        tau = w.M[dof] @ w.last_qdd + d.qfrc_bias[dof] - d.qfrc_passive[dof]
        for i, J in enumerate(contact_jacs):
            tau -= J[:, dof] @ w.last_force[6 * i : 6 * i + 6]
        return float(tau)

    def _single_support_fast(
        self,
        data: mujoco.MjData,
        tau_phase: float,
        T: float,
        phi: float,
        s: float,
        sd: float,
        sdd: float,
        pelvis_ref: tuple[float, float],
    ) -> np.ndarray:
        """Compiled tick: ALIP target and swing reference in one kernel, then tasks + KKT."""
        from robot.wbc_kernel import alip_swing_reference

        m, p, st = self.map, self.params, self.state
        stance, swing = st.stance, 1 - st.stance
        g = self._gait
        g[0], g[1], g[2], g[3] = st.heading_next, T - tau_phase, T, phi
        g[4], g[5], g[6] = s, sd, sdd
        g[7] = self._speed_factor * (st.command.v_sag + st.speed_bias)
        g[8] = self._lat_unit * (p.step_width + st.width_bias)
        g[9], g[10], g[16] = st.command.v_lat, float(stance == RIGHT), st.swing_yaw_start
        alip_swing_reference(
            data.xanchor[m.ankle_joint[stance]], data.subtree_com[m.pelvis],
            data.subtree_linvel[m.pelvis], data.subtree_angmom[m.pelvis],
            data.site_xpos[m.soles[stance]], st.swing_start, st.target, self._alip_vec, g,
            tau_phase <= T - p.target_freeze, self._sw_ref,
        )  # fmt: skip
        ref = self._sw_ref
        yaw_d = st.swing_yaw_start + s * (st.heading_next - st.swing_yaw_start)
        Jsw, bsw = self._sole_jacobians(data, swing)
        Jst, bst = self._sole_jacobians(data, stance)
        passive = m.ankle_dofs["left" if stance == LEFT else "right"]
        return self._single_support_compiled(
            data, pelvis_ref, ref[0:3], ref[3:6], ref[6:9], yaw_d, ref[9], Jsw, bsw, Jst, bst,
            passive,
        )  # fmt: skip

    def _single_support_compiled(
        self,
        data: mujoco.MjData,
        pelvis_ref: tuple[float, float],
        pos: np.ndarray,
        vel: np.ndarray,
        acc: np.ndarray,
        yaw_d: float,
        yaw_rate: float,
        Jsw: np.ndarray,
        bsw: np.ndarray,
        Jst: np.ndarray,
        bst: np.ndarray,
        passive: np.ndarray,
    ) -> np.ndarray:
        """The same tick as the numpy path, with task rows and KKT in numba kernels."""
        from robot.wbc_kernel import single_support_tasks

        m, p, w = self.map, self.params, self.wbc
        jac = self._pelvis_jac
        mujoco.mj_jacBody(self.model, data, jac[:3], jac[3:], m.pelvis)
        swing = 1 - self.state.stance
        ref = self._sw_ref
        if pos.base is not ref:  # called with separate arrays (not the kernel's views)
            ref[0:3], ref[3:6], ref[6:9], ref[9] = pos, vel, acc, yaw_rate
        self._pel_ref[0], self._pel_ref[1] = pelvis_ref[1], p.pelvis_height
        nt = single_support_tasks(
            data.qvel, jac, _yaw_quat(pelvis_ref[0]), data.xquat[m.pelvis],
            float(data.xpos[m.pelvis][2]), self._pel_gains, self._pel_ref,
            Jsw, bsw, data.site_xpos[m.soles[swing]], data.site_xmat[m.soles[swing]],
            _yaw_quat(yaw_d), ref, self._sw_gains, w.task_jac, w.task_accel, w.task_weight,
        )  # fmt: skip
        na = len(self._arm_dofs)
        if na:  # arm posture rows after the 10 of the kernel
            w.task_jac[nt : nt + na] = self._arm_jac
            w.task_accel[nt : nt + na] = self._arm_accel(data)
            w.task_weight[nt : nt + na] = p.arm_weight
            nt += na
        M = w.mass_matrix(data)
        h = data.qfrc_bias - data.qfrc_passive

        def solve(weight: float, fixed, tau_fixed, wrench):  # noqa: ANN001, ANN202
            w.task_weight[2] = weight  # row 2 is the pelvis yaw task
            return w.solve_single_support(M, h, data.qvel, Jst, bst, nt, fixed, tau_fixed, wrench)

        return self._with_yaw_relief(solve, Jst, passive)

    def _with_yaw_relief(self, solve, Jst: np.ndarray, passive: np.ndarray) -> np.ndarray:  # noqa: ANN001
        """Solve; if the stance foot's yaw moment exceeds what friction gives, or the stance
        hip yaw saturates, pin them at their limits and let the pelvis yaw give instead.

        At speed the swinging leg's momentum needs a yaw moment that a box foot cannot hold
        (it spins on the floor); the torso's yaw then takes it, as arms would on a person.
        """
        p, w = self.params, self.wbc
        stance = self.state.stance
        relief = p.yaw_relief_weight
        if relief is None:
            relief = 1.0 if len(self._arm_dofs) else 1e-3
        tau = solve(1.0, passive, self._zero2, None)
        fz = max(float(w.last_force[2]), 0.0)
        cap = p.foot_yaw_friction * fz
        mz = float(w.last_force[5])
        wrench = None
        if abs(mz) > cap:
            wrench = (self._mz_index, np.array([math.copysign(cap, mz)]))
            tau = solve(relief, passive, self._zero2, wrench)
        hy = self._hip_yaw_dof[stance]
        if w.backend == "numba":
            raw = float(w.raw_torque[self._hip_yaw_act[stance]])
        else:
            raw = self._raw_torque(hy, [Jst])
        lim = self._hip_yaw_limit[stance]
        if abs(raw) > lim:
            fixed = np.append(passive, hy)
            tau_fixed = np.array([0.0, 0.0, math.copysign(lim, raw)])
            tau = solve(relief, fixed, tau_fixed, wrench)
        return tau

    def _alip_target(self, data: mujoco.MjData, t_remaining: float) -> np.ndarray:
        """Swing-foot target (world x, y) from the ALIP foot placement (robot/alip.py).

        Scalar arithmetic on purpose: this runs every tick, and it is the same computation as
        ``alip.plan_foot`` with ``alip.momentum_targets`` (tests/robot/test_digit_alip.py).
        """
        m, p, st = self.map, self.params, self.state
        stance = st.stance
        # With a passive ankle the ground reaction passes through the ankle joint: it is the
        # ALIP's pivot (the sole is 6 cm lower), and the foot lands with its ankle there.
        px, py, pz = data.xanchor[m.ankle_joint[stance]]
        cx, cy, cz = data.subtree_com[m.pelvis]
        vx, vy, vz = data.subtree_linvel[m.pelvis]
        lx, ly, _ = data.subtree_angmom[m.pelvis]
        rx, ry, rz = cx - px, cy - py, cz - pz
        mass = m.mass
        # L about the pivot = L about the CoM + r x (m v).
        Lx = lx + mass * (ry * vz - rz * vy)
        Ly = ly + mass * (rz * vx - rx * vz)
        c, sn = math.cos(st.heading_next), math.sin(st.heading_next)
        x_sag, x_lat = c * rx + sn * ry, -sn * rx + c * ry
        L_sag, L_lat = -sn * Lx + c * Ly, -(c * Lx + sn * Ly)
        a = self.alip
        lam, mh = a.omega, a.mass * a.height
        ch, sh = math.cosh(lam * t_remaining), math.sinh(lam * t_remaining)
        # Predicted state at the step switch.
        xs_T = ch * x_sag + sh / (mh * lam) * L_sag
        xl_T = ch * x_lat + sh / (mh * lam) * L_lat
        Ls_T = mh * lam * sh * x_sag + ch * L_sag
        Ll_T = mh * lam * sh * x_lat + ch * L_lat
        cmd = st.command
        lat_speed = a.periodic_lateral_speed * (p.step_width + st.width_bias)
        Ls_des = mh * a.mean_speed_factor * (cmd.v_sag + st.speed_bias)
        # Right stance now -> left stance next, whose end has the CoM moving right.
        Ll_des = mh * ((-lat_speed if stance == RIGHT else lat_speed) + cmd.v_lat)
        cT, sT = self._cosh_T, self._sinh_T
        sag = xs_T - (Ls_des - cT * Ls_T) / (mh * lam * sT)
        lat = xl_T - (Ll_des - cT * Ll_T) / (mh * lam * sT)
        sag = min(max(sag, p.max_step_sag[0]), p.max_step_sag[1])
        lo, hi = p.max_step_lat
        lat = min(max(lat, lo), hi) if stance == RIGHT else min(max(lat, -hi), -lo)
        sole = data.site_xpos[m.soles[stance]]
        return np.array([sole[0] + sag * c - lat * sn, sole[1] + sag * sn + lat * c])


def _mat_quat(xmat: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, xmat)
    return q
