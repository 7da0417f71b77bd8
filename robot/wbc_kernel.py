"""Compiled (numba) kernel of the full-body controller's per-tick KKT solve.

Same problem as :meth:`robot.wbc.TaskSpaceController.solve` in plain numpy (which stays as the
reference and the benchmark's peer): assemble the equality-constrained least-squares KKT
system from preallocated arrays and solve it, without Python-level temporaries.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def kkt_torques(
    M: np.ndarray,
    h: np.ndarray,
    qd: np.ndarray,
    Jc: np.ndarray,
    cb: np.ndarray,
    Jt: np.ndarray,
    at: np.ndarray,
    wt: np.ndarray,
    base: np.ndarray,
    passive: np.ndarray,
    tau_passive: np.ndarray,
    wrench_cost: np.ndarray,
    eps_qdd: float,
    kd_contact: float,
    actuated: np.ndarray,
    tau_limit: np.ndarray,
    sol_out: np.ndarray,
) -> np.ndarray:
    """Torques (saturated) and, in ``sol_out[:nv + nc]``, the accelerations and wrenches."""
    nv = M.shape[0]
    nc = Jc.shape[0]
    nt = Jt.shape[0]
    n = nv + nc
    nb = base.shape[0]
    npas = passive.shape[0]
    m = nb + nc + npas
    size = n + m
    K = np.zeros((size, size))
    r = np.zeros(size)
    # Cost: sum_k w_k (Jt_k qdd - a_k)^2 + eps |qdd|^2 + wrench costs.
    for i in range(nv):
        for j in range(i, nv):
            s = 0.0
            for k in range(nt):
                s += wt[k] * Jt[k, i] * Jt[k, j]
            K[i, j] = s
            K[j, i] = s
        K[i, i] += eps_qdd
        g = 0.0
        for k in range(nt):
            g += wt[k] * Jt[k, i] * at[k]
        r[i] = g
    for c in range(nc):
        K[nv + c, nv + c] = wrench_cost[c % 6]
    # Constraint rows.
    row = n
    for b in range(nb):
        q = base[b]
        for j in range(nv):
            K[row, j] = M[q, j]
            K[j, row] = M[q, j]
        for c in range(nc):
            K[row, nv + c] = -Jc[c, q]
            K[nv + c, row] = -Jc[c, q]
        r[row] = -h[q]
        row += 1
    for c in range(nc):
        v = 0.0
        for j in range(nv):
            K[row, j] = Jc[c, j]
            K[j, row] = Jc[c, j]
            v += Jc[c, j] * qd[j]
        r[row] = -cb[c] - kd_contact * v
        row += 1
    for p in range(npas):
        q = passive[p]
        for j in range(nv):
            K[row, j] = M[q, j]
            K[j, row] = M[q, j]
        for c in range(nc):
            K[row, nv + c] = -Jc[c, q]
            K[nv + c, row] = -Jc[c, q]
        r[row] = tau_passive[p] - h[q]
        row += 1
    sol = np.linalg.solve(K, r)
    for i in range(n):
        sol_out[i] = sol[i]
    nu = actuated.shape[0]
    tau = np.empty(nu)
    for a in range(nu):
        q = actuated[a]
        s = h[q]
        for j in range(nv):
            s += M[q, j] * sol[j]
        for c in range(nc):
            s -= Jc[c, q] * sol[nv + c]
        lim = tau_limit[a]
        tau[a] = min(max(s, -lim), lim)
    return tau


@njit(cache=True)
def _quat_error_world(qd: np.ndarray, q: np.ndarray, out: np.ndarray, o: int) -> None:
    """out[o:o+3] = axis * angle of qd * conj(q) (world frame), the shortest way round."""
    w1, x1, y1, z1 = qd[0], qd[1], qd[2], qd[3]
    w2, x2, y2, z2 = q[0], -q[1], -q[2], -q[3]
    w = w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2
    x = w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2
    y = w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2
    z = w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    n = np.sqrt(x * x + y * y + z * z)
    if n < 1e-12:
        out[o], out[o + 1], out[o + 2] = 2.0 * x, 2.0 * y, 2.0 * z
        return
    ang = 2.0 * np.arctan2(n, w)
    out[o], out[o + 1], out[o + 2] = x / n * ang, y / n * ang, z / n * ang


@njit(cache=True)
def _mat_quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a row-major 3 x 3 rotation matrix (9,)."""
    q = np.empty(4)
    tr = R[0] + R[4] + R[8]
    if tr > 0.0:
        s = np.sqrt(tr + 1.0) * 2.0
        q[0], q[1] = 0.25 * s, (R[7] - R[5]) / s
        q[2], q[3] = (R[2] - R[6]) / s, (R[3] - R[1]) / s
    elif R[0] > R[4] and R[0] > R[8]:
        s = np.sqrt(1.0 + R[0] - R[4] - R[8]) * 2.0
        q[0], q[1] = (R[7] - R[5]) / s, 0.25 * s
        q[2], q[3] = (R[1] + R[3]) / s, (R[2] + R[6]) / s
    elif R[4] > R[8]:
        s = np.sqrt(1.0 + R[4] - R[0] - R[8]) * 2.0
        q[0], q[1] = (R[2] - R[6]) / s, (R[1] + R[3]) / s
        q[2], q[3] = 0.25 * s, (R[5] + R[7]) / s
    else:
        s = np.sqrt(1.0 + R[8] - R[0] - R[4]) * 2.0
        q[0], q[1] = (R[3] - R[1]) / s, (R[2] + R[6]) / s
        q[2], q[3] = (R[5] + R[7]) / s, 0.25 * s
    return q


@njit(cache=True)
def single_support_tasks(
    qvel: np.ndarray,
    pel_jac: np.ndarray,
    pel_quat_d: np.ndarray,
    pel_quat: np.ndarray,
    pel_z: float,
    pel_gains: np.ndarray,
    pel_ref: np.ndarray,
    sw_jac: np.ndarray,
    sw_bias: np.ndarray,
    sw_pos: np.ndarray,
    sw_xmat: np.ndarray,
    sw_quat_d: np.ndarray,
    sw_ref: np.ndarray,
    sw_gains: np.ndarray,
    Jt: np.ndarray,
    at: np.ndarray,
    wt: np.ndarray,
) -> int:
    """Fill the 10 task rows of a single-support tick; returns their number.

    pel_gains = (kp_rot, kd_rot, kp_h, kd_h); pel_ref = (yaw rate, height);
    sw_ref = (pos 3, vel 3, acc 3, yaw rate); sw_gains = (kp, kd, kp_rot, kd_rot).
    """
    nv = qvel.shape[0]
    err = np.empty(3)
    # Pelvis orientation (rows 0-2) and height (row 3).
    _quat_error_world(pel_quat_d, pel_quat, err, 0)
    for i in range(3):
        w = 0.0
        for j in range(nv):
            Jt[i, j] = pel_jac[3 + i, j]
            w += pel_jac[3 + i, j] * qvel[j]
        rate = pel_ref[0] if i == 2 else 0.0
        at[i] = pel_gains[0] * err[i] + pel_gains[1] * (rate - w)
    vz = 0.0
    for j in range(nv):
        Jt[3, j] = pel_jac[2, j]
        vz += pel_jac[2, j] * qvel[j]
    at[3] = pel_gains[2] * (pel_ref[1] - pel_z) - pel_gains[3] * vz
    # Swing foot position (rows 4-6) and orientation (rows 7-9).
    _quat_error_world(sw_quat_d, _mat_quat(sw_xmat), err, 0)
    for i in range(3):
        v = 0.0
        w = 0.0
        for j in range(nv):
            Jt[4 + i, j] = sw_jac[i, j]
            Jt[7 + i, j] = sw_jac[3 + i, j]
            v += sw_jac[i, j] * qvel[j]
            w += sw_jac[3 + i, j] * qvel[j]
        at[4 + i] = (
            sw_ref[6 + i]
            + sw_gains[0] * (sw_ref[i] - sw_pos[i])
            + sw_gains[1] * (sw_ref[3 + i] - v)
            - sw_bias[i]
        )
        rate = sw_ref[9] if i == 2 else 0.0
        at[7 + i] = sw_gains[2] * err[i] + sw_gains[3] * (rate - w) - sw_bias[3 + i]
    for k in range(10):
        wt[k] = 1.0
    return 10
