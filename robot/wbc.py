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
    >>> wbc = TaskSpaceController(m, actuated_dofs=np.arange(6, 18), torque_limit=np.full(12, 50.0))
    >>> wbc.nv
    18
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
    ) -> None:
        self.model = model
        self.nv = model.nv
        self.actuated = np.asarray(actuated_dofs, dtype=int)
        self.base = np.arange(6) if base_dofs is None else np.asarray(base_dofs, dtype=int)
        self.torque_limit = np.asarray(torque_limit, dtype=float)
        self.eps_qdd = eps_qdd
        self.eps_force = eps_force
        self.kd_contact = kd_contact
        self.wrench_cost = eps_force * np.array([1.0, 1.0, 1.0, 1e4, 1e4, 1e4])
        self.M = np.zeros((self.nv, self.nv))
        self.last_qdd = np.zeros(self.nv)
        self.last_force = np.zeros(0)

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
    ) -> np.ndarray:
        """Return saturated actuator torques for the current state (after mj_step1/mj_forward).

        ``contact_jacs`` are 6 x nv Jacobians of the stance soles and ``contact_bias`` their
        ``Jdot qd`` terms; ``passive_dofs`` are qvel indices whose torque is fixed to
        ``passive_torque`` (zero by default: the ALIP's passive ankles).
        """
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
        # Contact moments cost far more than forces: a foot can only carry small moments
        # (its half-width is 4 cm), so load shifts between feet go through the forces.
        idx = np.arange(nv, n)
        H[idx, idx] += np.tile(self.wrench_cost, len(contact_jacs))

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
