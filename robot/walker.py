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

import mujoco
import numpy as np

from robot.alip import AlipParams
from robot.gait import (
    LEFT,
    RIGHT,
    Command,
    Footstep,
    GaitState,
    WalkerParams,
    min_jerk,
    yaw_of,
    yaw_quat,
)
from robot.lip import wrap_angle
from robot.robot_map import RobotMap
from robot.single_support import SingleSupportControl
from robot.wbc import Task, TaskSpaceController


class WalkingController(SingleSupportControl):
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
            model,
            rmap.actuated_dofs,
            rmap.torque_limit,
            backend=backend,
            stance_yaw_moment_cost=self.params.stance_yaw_moment_cost,
            speed_limit=rmap.speed_limit,
        )
        if self.params.joint_speed_weight is not None:
            self.wbc.pin_weight = self.params.joint_speed_weight
        self.nv = model.nv
        self.alip = AlipParams(mass=rmap.mass, height=0.93, step_time=self.params.step_time)
        self._pending = Command()
        self.state = GaitState()
        self.footsteps: list[Footstep] = []
        self.yaw_error_pp: list[float] = []  # per finished walking step, rad
        # Single-support ticks, and those whose stance foot yaw moment was pinned at its
        # friction limit (robot/single_support.py: the yaw relief)
        self.single_support_ticks = 0
        self.foot_yaw_limited_ticks = 0
        self.speed_bound_ticks = 0  # single-support ticks the joint-speed bound re-solved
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
        # The joints the joint-speed bound leaves alone, by stance side: the stance leg's and
        # the arms' (robot/single_support.py: _speed_bounded)
        self._speed_free_dofs = [
            np.concatenate([rmap.leg_dofs[side], rmap.arm_dofs]).astype(np.int64)
            for side in ("left", "right")
        ]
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
        self.state = GaitState(
            phase="stand", phase_start=float(data.time), t0=float(data.time), heading=heading
        )
        self.state.heading_next = heading
        self.state.stand_com = mid.copy()
        self.footsteps = []
        self.yaw_error_pp = []
        self.single_support_ticks = self.foot_yaw_limited_ticks = self.speed_bound_ticks = 0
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
                yaw_of(data.site_xmat[self.map.soles[st.stance]]),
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
        yaw = yaw_of(data.site_xmat[swing_site])
        st.swing_yaw_start = st.heading + wrap_angle(yaw - st.heading)
        st.target = st.swing_start[:2].copy()

    # ---------------------------------------------------------------- tasks
    def _pelvis_tasks(self, data: mujoco.MjData, yaw: float, yaw_rate: float) -> list[Task]:
        m, p = self.map, self.params
        jac = self._pelvis_jac
        mujoco.mj_jacBody(self.model, data, jac[:3], jac[3:], m.pelvis)
        mujoco.mju_subQuat(self._quat_err, yaw_quat(yaw), data.xquat[m.pelvis])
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
            s, sd, sdd = min_jerk(tau_phase / p.shift_time)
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
