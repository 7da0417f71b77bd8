"""Task-space full-body controller (floating-base inverse dynamics) for a torque-driven biped.

Each 1 kHz tick solves, for joint accelerations ``qdd`` and the stance-foot contact wrenches
``lam``, the equality-constrained least-squares problem

    min  sum_i w_i |J_i qdd + Jdot_i qd - a_i|^2 + eps_q |qdd|^2 + eps_f |lam|^2
    s.t. M[base] qdd + h[base] = Jc[:, base]^T lam           (unactuated floating base)
         Jc qdd + Jcdot qd = -kd_contact Jc qd                 (stance feet do not move)
         M[a] qdd + h[a] - Jc[:, a]^T lam = tau_a              (passive stance ankles, ALIP)

with ``M`` the joint-space mass matrix (mj_fullM), ``h`` = qfrc_bias - qfrc_passive (gravity,
Coriolis and passive forces from MuJoCo) and ``Jc`` the 6-row Jacobians of the stance soles.
The joint torques ``tau = (M qdd + h - Jc^T lam)[actuated]`` are saturated at the actuator
limits. The tasks (pelvis height, torso orientation, swing-foot pose, ...) are built by the
walking controller (robot/walker.py) from MuJoCo Jacobians (mj_jacBody, mj_jacSite).

Example:
    >>> import mujoco, numpy as np
    >>> from robot.sim import default_model_path
    >>> from robot.wbc import TaskSpaceController
    >>> m = mujoco.MjModel.from_xml_path(str(default_model_path()))
    >>> wbc = TaskSpaceController(m, actuated_dofs=np.arange(6, 20), torque_limit=np.full(14, 50.0))
    >>> wbc.nv
    20
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np


@dataclass
class Task:
    """One acceleration task: rows ``jac`` (k x nv), desired ``accel`` (k,), ``weight``."""

    jac: np.ndarray
    accel: np.ndarray
    weight: float = 1.0


class TaskSpaceController:
    """Floating-base inverse dynamics with contact and passive-ankle constraints.

    Args:
        model: the compiled MuJoCo model.
        actuated_dofs: qvel indices of the actuated joints, in actuator order.
        torque_limit: |tau| limits per actuated joint (same order).
        base_dofs: qvel indices of the floating base (default 0..5).
        backend: "numba" (compiled KKT assembly and solve, robot/wbc_kernel.py) or "numpy"
            (the same in plain numpy: the reference and the benchmark's peer).
        speed_limit: |joint speed| limits per actuated joint (same order), for the joint-speed
            bound (:meth:`speed_pins`); default none.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        actuated_dofs: np.ndarray,
        torque_limit: np.ndarray,
        base_dofs: np.ndarray | None = None,
        eps_qdd: float = 1e-6,
        eps_force: float = 1e-7,
        kd_contact: float = 30.0,
        backend: str = "numba",
        stance_yaw_moment_cost: float | None = None,
        speed_limit: np.ndarray | None = None,
    ) -> None:
        self.model = model
        self.nv = model.nv
        self.actuated = np.asarray(actuated_dofs, dtype=int)
        self.base = np.arange(6) if base_dofs is None else np.asarray(base_dofs, dtype=int)
        self.torque_limit = np.asarray(torque_limit, dtype=float)
        # |qdot| limits per actuated joint (same order; inf: none), for :meth:`speed_pins`
        self.speed_limit = (
            np.full(len(self.actuated), np.inf)
            if speed_limit is None
            else np.asarray(speed_limit, dtype=float)
        )
        self.eps_qdd = eps_qdd
        self.pin_weight = 0.0  # > 0: the joint-speed bound's pins are task rows of this weight
        self.eps_force = eps_force
        self.kd_contact = kd_contact
        self.wrench_cost = eps_force * np.array([1.0, 1.0, 1.0, 1e4, 1e4, 1e4])
        # One stance foot: its yaw moment may cost more (the arms and torso then carry the
        # swing leg's yaw reaction before the foot reaches its friction limit).
        self.stance_wrench_cost = self.wrench_cost.copy()
        if stance_yaw_moment_cost is not None:
            self.stance_wrench_cost[5] = stance_yaw_moment_cost
        if backend not in ("numba", "numpy"):
            raise ValueError(f"backend must be 'numba' or 'numpy', not {backend!r}")
        self.backend = backend
        self.M = np.zeros((self.nv, self.nv))
        # Preallocated buffers of the compiled path.
        self._jc = np.zeros((12, self.nv))
        self._cb = np.zeros(12)
        # Task rows of the compiled path: a caller fills rows 0..n-1 (e.g. with
        # robot.wbc_kernel.single_support_tasks) and passes n to solve_single_support.
        self.task_jac = np.zeros((64, self.nv))
        self.task_accel = np.zeros(64)
        self.task_weight = np.zeros(64)
        self._sol = np.zeros(self.nv + 12)
        self._no_dofs = np.zeros(0, dtype=np.int64)
        self._no_vals = np.zeros(0)
        self.raw_torque = np.zeros(len(self.actuated))  # unsaturated torques of the last solve
        self._base64 = self.base.astype(np.int64)
        self._act64 = self.actuated.astype(np.int64)
        self.last_qdd = np.zeros(self.nv)
        self.last_force = np.zeros(0)

    def _wrench_cost(self, n_contacts: int) -> np.ndarray:
        return self.stance_wrench_cost if n_contacts == 1 else self.wrench_cost

    def mass_matrix(self, data: mujoco.MjData) -> np.ndarray:
        mujoco.mj_fullM(self.model, data, self.M)
        return self.M

    def solve(
        self,
        data: mujoco.MjData,
        contact_jacs: list[np.ndarray],
        contact_bias: list[np.ndarray],
        tasks: list[Task],
        passive_dofs: np.ndarray | None = None,
        passive_torque: np.ndarray | None = None,
        fixed_wrench: tuple[np.ndarray, np.ndarray] | None = None,
        pinned_qdd: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> np.ndarray:
        """Return saturated actuator torques for the current state (after mj_step1/mj_forward).

        ``contact_jacs`` are 6 x nv Jacobians of the stance soles and ``contact_bias`` their
        ``Jdot qd`` terms; ``passive_dofs`` are qvel indices whose torque is fixed to
        ``passive_torque`` (zero by default: the ALIP's passive ankles); ``fixed_wrench`` =
        (indices into the stacked contact wrenches, values) pins those components (a foot's
        yaw moment at its friction limit); ``pinned_qdd`` = (qvel indices, accelerations) pins
        those joints' accelerations (the joint-speed bound, :meth:`speed_pins`).
        """
        if self.backend == "numba":
            return self._solve_compiled(
                data,
                contact_jacs,
                contact_bias,
                tasks,
                passive_dofs,
                passive_torque,
                fixed_wrench,
                pinned_qdd,
            )
        nv = self.nv
        M = self.mass_matrix(data)
        h = data.qfrc_bias - data.qfrc_passive
        qd = data.qvel
        nc = 6 * len(contact_jacs)
        n = nv + nc
        Jc = np.vstack(contact_jacs) if contact_jacs else np.zeros((0, nv))
        cb = np.concatenate(contact_bias) if contact_bias else np.zeros(0)

        # Hard constraints C x = d.
        rows_c, rhs_c = [], []
        base = self.base
        rows_c.append(np.hstack([M[base], -Jc[:, base].T]))
        rhs_c.append(-h[base])
        if nc:
            rows_c.append(np.hstack([Jc, np.zeros((nc, nc))]))
            rhs_c.append(-cb - self.kd_contact * (Jc @ qd))
        if passive_dofs is not None and len(passive_dofs):
            pd = np.asarray(passive_dofs, dtype=int)
            tau_p = np.zeros(len(pd)) if passive_torque is None else passive_torque
            rows_c.append(np.hstack([M[pd], -Jc[:, pd].T]))
            rhs_c.append(tau_p - h[pd])
        if fixed_wrench is not None and len(fixed_wrench[0]):
            idx_w, val_w = fixed_wrench
            rows = np.zeros((len(idx_w), n))
            rows[np.arange(len(idx_w)), nv + np.asarray(idx_w)] = 1.0
            rows_c.append(rows)
            rhs_c.append(np.asarray(val_w, dtype=float))
        if pinned_qdd is not None and len(pinned_qdd[0]) and self.pin_weight <= 0:
            idx_q, val_q = pinned_qdd
            rows = np.zeros((len(idx_q), n))
            rows[np.arange(len(idx_q)), np.asarray(idx_q)] = 1.0
            rows_c.append(rows)
            rhs_c.append(np.asarray(val_q, dtype=float))
        C = np.vstack(rows_c)
        d = np.concatenate(rhs_c)

        # Least-squares cost 0.5 x^T H x - g^T x.
        H = np.zeros((n, n))
        g = np.zeros(n)
        for task in tasks:
            w = task.weight
            H[:nv, :nv] += w * (task.jac.T @ task.jac)
            g[:nv] += w * (task.jac.T @ task.accel)
        H[np.arange(nv), np.arange(nv)] += self.eps_qdd
        if pinned_qdd is not None and len(pinned_qdd[0]) and self.pin_weight > 0:
            idx_q = np.asarray(pinned_qdd[0])
            H[idx_q, idx_q] += self.pin_weight
            g[idx_q] += self.pin_weight * np.asarray(pinned_qdd[1], dtype=float)
        # Contact moments cost far more than forces: a foot can only carry small moments
        # (its half-width is 4 cm), so load shifts between feet go through the forces.
        idx = np.arange(nv, n)
        H[idx, idx] += np.tile(self._wrench_cost(len(contact_jacs)), len(contact_jacs))

        m = C.shape[0]
        K = np.zeros((n + m, n + m))
        K[:n, :n] = H
        K[:n, n:] = C.T
        K[n:, :n] = C
        rhs = np.concatenate([g, d])
        sol = np.linalg.solve(K, rhs)
        qdd, lam = sol[:nv], sol[nv:n]
        self.last_qdd = qdd
        self.last_force = lam
        tau_full = M @ qdd + h - Jc.T @ lam
        tau = tau_full[self.actuated]
        return np.clip(tau, -self.torque_limit, self.torque_limit)

    def _solve_compiled(
        self,
        data: mujoco.MjData,
        contact_jacs: list[np.ndarray],
        contact_bias: list[np.ndarray],
        tasks: list[Task],
        passive_dofs: np.ndarray | None,
        passive_torque: np.ndarray | None,
        fixed_wrench: tuple[np.ndarray, np.ndarray] | None = None,
        pinned_qdd: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> np.ndarray:
        from robot.wbc_kernel import kkt_torques

        M = self.mass_matrix(data)
        h = data.qfrc_bias - data.qfrc_passive
        nc = 6 * len(contact_jacs)
        Jc = self._jc[:nc]
        cb = self._cb[:nc]
        for i, (J, b) in enumerate(zip(contact_jacs, contact_bias, strict=True)):
            Jc[6 * i : 6 * i + 6] = J
            cb[6 * i : 6 * i + 6] = b
        nt = 0
        for task in tasks:
            k = task.accel.shape[0]
            self.task_jac[nt : nt + k] = task.jac
            self.task_accel[nt : nt + k] = task.accel
            self.task_weight[nt : nt + k] = task.weight
            nt += k
        passive = self._no_dofs if passive_dofs is None else np.asarray(passive_dofs, np.int64)
        tau_p = np.zeros(len(passive)) if passive_torque is None else passive_torque
        fix_i, fix_v = (self._no_dofs, self._no_vals) if fixed_wrench is None else fixed_wrench
        pin_i, pin_v = (self._no_dofs, self._no_vals) if pinned_qdd is None else pinned_qdd
        sol = self._sol
        tau = kkt_torques(
            M, h, data.qvel, Jc, cb, self.task_jac[:nt], self.task_accel[:nt],
            self.task_weight[:nt],
            self._base64, passive, tau_p, np.asarray(fix_i, np.int64), np.asarray(fix_v, float),
            np.asarray(pin_i, np.int64), np.asarray(pin_v, float),
            self.pin_weight, self._wrench_cost(len(contact_jacs)), self.eps_qdd, self.kd_contact,
            self._act64, self.torque_limit, sol, self.raw_torque,
        )  # fmt: skip
        self.last_qdd = sol[: self.nv].copy()
        self.last_force = sol[self.nv : self.nv + nc].copy()
        return tau

    def solve_single_support(
        self,
        M: np.ndarray,
        h: np.ndarray,
        qvel: np.ndarray,
        contact_jac: np.ndarray,
        contact_bias: np.ndarray,
        n_rows: int,
        passive_dofs: np.ndarray,
        passive_torque: np.ndarray,
        fixed_wrench: tuple[np.ndarray, np.ndarray] | None = None,
        pinned_qdd: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> np.ndarray:
        """Compiled solve of one stance foot with the first ``n_rows`` rows of ``task_jac``,
        ``task_accel`` and ``task_weight`` (filled by the caller) and a precomputed mass matrix
        ``M`` and ``h`` = qfrc_bias - qfrc_passive, so that a tick re-solved with other weights
        or pinned quantities reuses them. Returns saturated torques; sets ``last_qdd``,
        ``last_force`` (the stance wrench, views of one buffer) and ``raw_torque``.
        """
        from robot.wbc_kernel import kkt_torques

        fix_i, fix_v = (self._no_dofs, self._no_vals) if fixed_wrench is None else fixed_wrench
        pin_i, pin_v = (self._no_dofs, self._no_vals) if pinned_qdd is None else pinned_qdd
        tau = kkt_torques(
            M, h, qvel, contact_jac, contact_bias, self.task_jac[:n_rows],
            self.task_accel[:n_rows], self.task_weight[:n_rows], self._base64, passive_dofs,
            passive_torque, fix_i, fix_v, pin_i, pin_v, self.pin_weight, self.stance_wrench_cost,
            self.eps_qdd, self.kd_contact, self._act64, self.torque_limit, self._sol,
            self.raw_torque,
        )  # fmt: skip
        self.last_qdd = self._sol[: self.nv]
        self.last_force = self._sol[self.nv : self.nv + 6]
        return tau

    def speed_pins(
        self,
        qvel: np.ndarray,
        margin: float,
        horizon: float,
        exclude: np.ndarray,
        pinned: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """The joint-speed bound's active set after the last solve: the actuated joints (qvel
        indices not in ``exclude``, e.g. those whose torque is pinned) whose speed ``horizon``
        s on at the last solve's acceleration, ``qdot + qdd horizon``, would exceed ``margin`` x
        their limit, with the acceleration that puts them on it, added to ``pinned`` (the pins
        of an earlier round); None when none is new. Solving again with them (``pinned_qdd``)
        is one active-set step of the bound ``|qdot + qdd horizon| <= margin x limit`` (a
        velocity damper: with a horizon of a few ticks a joint brakes before it reaches its
        limit instead of at it, and the bound does not chatter); the tasks give way, the
        physics does not.
        """
        from robot.wbc_kernel import any_too_fast

        # the common tick: nothing near the bound (one compiled loop, no temporaries)
        if not any_too_fast(qvel, self.last_qdd, self._act64, self.speed_limit, margin, horizon):
            return None
        bound = margin * self.speed_limit
        qd = qvel[self.actuated]
        ahead = qd + self.last_qdd[self.actuated] * horizon
        over = np.abs(ahead) > bound + 1e-9
        if pinned is not None:
            over[np.isin(self.actuated, pinned[0])] = False
        over[np.isin(self.actuated, exclude)] = False
        if not over.any():
            return None
        dofs = self.actuated[over].astype(np.int64)
        qdd = (np.copysign(bound[over], ahead[over]) - qd[over]) / horizon
        if pinned is not None:
            dofs, qdd = np.concatenate([pinned[0], dofs]), np.concatenate([pinned[1], qdd])
        return dofs, qdd
