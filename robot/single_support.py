"""The single-support tick of the walking controller: ALIP foot placement, the swing-foot
reference and the full-body solve with yaw relief.

Two paths compute the same tick: a numpy one (``TaskSpaceController(backend="numpy")``, the
reference) and a compiled one (robot/wbc_kernel.py: the ALIP target, swing reference, task
rows and KKT in numba kernels, the default).  :class:`SingleSupportControl` is a mixin of
:class:`robot.walker.WalkingController`, whose constructor and ``reset`` set every attribute
it reads (``map``, ``params``, ``state``, ``wbc``, the Jacobian buffers, ``alip``).

Example:
    >>> from robot.single_support import SingleSupportControl
    >>> from robot.walker import WalkingController
    >>> issubclass(WalkingController, SingleSupportControl)
    True
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from robot.gait import LEFT, RIGHT, mat_quat, min_jerk, yaw_of, yaw_quat
from robot.lip import wrap_angle
from robot.wbc import Task
from robot.wbc_kernel import any_too_fast


class SingleSupportControl:
    """The walking step's tick (one stance foot, the other swinging): see the module docstring."""

    def _single_support(self, data: mujoco.MjData, tau_phase: float) -> np.ndarray:
        m, p, st = self.map, self.params, self.state
        T = st.step_end - st.phase_start
        stance, swing = st.stance, 1 - st.stance
        phi = tau_phase / T
        s, sd, sdd = min_jerk(phi)
        dth = st.heading_next - st.heading
        tasks_ref = (st.heading + s * dth, sd / T * dth)  # pelvis yaw and yaw rate
        err = wrap_angle(yaw_of(data.xmat[m.pelvis]) - tasks_ref[0])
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
        tasks[2] = Task(tasks[2].jac, tasks[2].accel, p.height_weight)
        foot = data.site_xpos[m.soles[swing]]
        vfoot = Jsw[:3] @ data.qvel
        a_pos = acc + p.kp_swing * (pos - foot) + p.kd_swing * (vel - vfoot) - bsw[:3]
        foot_quat = mat_quat(data.site_xmat[m.soles[swing]])
        mujoco.mju_subQuat(self._quat_err, yaw_quat(yaw_d), foot_quat)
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

        def solve(weight: float, fixed, tau_fixed, wrench, pins=None):  # noqa: ANN001, ANN202
            tasks[1] = Task(tasks[1].jac, tasks[1].accel, weight)
            return self.wbc.solve(data, [Jst], [bst], tasks, fixed, tau_fixed, wrench, pins)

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
            data.qvel, jac, yaw_quat(pelvis_ref[0]), data.xquat[m.pelvis],
            float(data.xpos[m.pelvis][2]), self._pel_gains, self._pel_ref,
            Jsw, bsw, data.site_xpos[m.soles[swing]], data.site_xmat[m.soles[swing]],
            yaw_quat(yaw_d), ref, self._sw_gains, w.task_jac, w.task_accel, w.task_weight,
        )  # fmt: skip
        w.task_weight[3] = p.height_weight  # row 3 is the pelvis height task
        na = len(self._arm_dofs)
        if na:  # arm posture rows after the 10 of the kernel
            w.task_jac[nt : nt + na] = self._arm_jac
            w.task_accel[nt : nt + na] = self._arm_accel(data)
            w.task_weight[nt : nt + na] = p.arm_weight
            nt += na
        M = w.mass_matrix(data)
        h = data.qfrc_bias - data.qfrc_passive

        def solve(weight: float, fixed, tau_fixed, wrench, pins=None):  # noqa: ANN001, ANN202
            w.task_weight[2] = weight  # row 2 is the pelvis yaw task
            return w.solve_single_support(
                M, h, data.qvel, Jst, bst, nt, fixed, tau_fixed, wrench, pins
            )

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
        weight, fixed, tau_fixed = 1.0, passive, self._zero2
        self.single_support_ticks += 1
        if abs(mz) > cap:
            self.foot_yaw_limited_ticks += 1
            wrench = (self._mz_index, np.array([math.copysign(cap, mz)]))
            weight = relief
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
            weight = relief
            tau = solve(relief, fixed, tau_fixed, wrench)
        margin = p.joint_speed_margin
        if margin is not None and any_too_fast(
            self._data.qvel, w.last_qdd, w._act64, w.speed_limit, margin, p.joint_speed_horizon
        ):
            tau = self._speed_bounded(solve, tau, weight, fixed, tau_fixed, wrench)
        return tau

    def _speed_bounded(self, solve, tau, weight, fixed, tau_fixed, wrench):  # noqa: ANN001, ANN202
        """Active-set rounds of the joint-speed bound (WalkerParams.joint_speed_margin): the
        swing leg's joints that would run faster than the bound get their accelerations pinned
        on it (task rows of joint_speed_weight) and the tick is solved again. The stance leg is
        left alone: its joints follow the pelvis over the planted foot, and pinning them fought
        the pelvis tasks and the unactuated base (hard rows made the solve singular). So are
        the arms: their motors' curves hold them at their no-load speed, and bounding them
        took the yaw reaction from them (docs/digit.md, "Joint speeds")."""
        w, p, pins = self.wbc, self.params, None
        exclude = self._speed_free_dofs[self.state.stance]
        for _ in range(3):
            new = w.speed_pins(self._data.qvel, p.joint_speed_margin, p.joint_speed_horizon,
                               exclude, pins)  # fmt: skip
            if new is None:
                break
            pins = new
            tau = solve(weight, fixed, tau_fixed, wrench, pins)
        if pins is not None:
            self.speed_bound_ticks += 1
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
