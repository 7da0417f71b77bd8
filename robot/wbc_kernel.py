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
    fix_idx: np.ndarray,
    fix_val: np.ndarray,
    pin_dofs: np.ndarray,
    pin_qdd: np.ndarray,
    pin_weight: float,
    wrench_cost: np.ndarray,
    eps_qdd: float,
    kd_contact: float,
    actuated: np.ndarray,
    tau_limit: np.ndarray,
    sol_out: np.ndarray,
    raw_out: np.ndarray,
) -> np.ndarray:
    """Torques (saturated); ``sol_out[:nv + nc]`` gets the accelerations and wrenches and
    ``raw_out`` the torques before saturation. ``pin_dofs`` get the accelerations ``pin_qdd``
    (the joint-speed bound's active joints): hard rows, or with ``pin_weight`` > 0 task rows
    of that weight."""
    nv = M.shape[0]
    nc = Jc.shape[0]
    nt = Jt.shape[0]
    n = nv + nc
    nb = base.shape[0]
    npas = passive.shape[0]
    nfix = fix_idx.shape[0]
    npin = pin_dofs.shape[0]
    nhard = npin if pin_weight <= 0.0 else 0
    m = nb + nc + npas + nfix + nhard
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
    if nhard == 0:
        for f in range(npin):
            K[pin_dofs[f], pin_dofs[f]] += pin_weight
            r[pin_dofs[f]] += pin_weight * pin_qdd[f]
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
    for f in range(nfix):
        K[row, nv + fix_idx[f]] = 1.0
        K[nv + fix_idx[f], row] = 1.0
        r[row] = fix_val[f]
        row += 1
    for f in range(nhard):
        K[row, pin_dofs[f]] = 1.0
        K[pin_dofs[f], row] = 1.0
        r[row] = pin_qdd[f]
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
        raw_out[a] = s
        tau[a] = min(max(s, -lim), lim)
    return tau


@njit(cache=True)
def any_too_fast(
    qvel: np.ndarray,
    qdd: np.ndarray,
    actuated: np.ndarray,
    limit: np.ndarray,
    margin: float,
    horizon: float,
) -> bool:
    """Whether any actuated joint's ``qvel + qdd horizon`` exceeds ``margin`` x its limit (the
    joint-speed bound's every-tick check, robot/wbc.py speed_pins, without numpy temporaries)."""
    for a in range(actuated.shape[0]):
        q = actuated[a]
        if abs(qvel[q] + qdd[q] * horizon) > margin * limit[a] + 1e-9:
            return True
    return False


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


@njit(cache=True)
def alip_swing_reference(
    pivot: np.ndarray,
    com: np.ndarray,
    vcom: np.ndarray,
    angmom: np.ndarray,
    sole: np.ndarray,
    swing_start: np.ndarray,
    target: np.ndarray,
    alip: np.ndarray,
    gait: np.ndarray,
    update_target: bool,
    ref: np.ndarray,
) -> None:
    """ALIP foot target (in/out ``target``) and swing reference ``ref`` (pos, vel, acc, yaw rate).

    alip = (mass, l, mH, cosh(lT), sinh(lT)); gait = (heading_next, t_remaining, T, phi, s, sd,
    sdd, L_sag_des / mH, lateral speed of the periodic gait, v_lat, stance is right (1/0),
    sag min, sag max, lat min, lat max, apex, yaw start). Same arithmetic as
    ``WalkingController._alip_target`` and the numpy swing trajectory.
    """
    mass, lam, mh, cT, sT = alip[0], alip[1], alip[2], alip[3], alip[4]
    heading, t_rem, T, phi, s, sd, sdd = (
        gait[0],
        gait[1],
        gait[2],
        gait[3],
        gait[4],
        gait[5],
        gait[6],
    )
    c, sn = np.cos(heading), np.sin(heading)
    if update_target:
        rx, ry, rz = com[0] - pivot[0], com[1] - pivot[1], com[2] - pivot[2]
        Lx = angmom[0] + mass * (ry * vcom[2] - rz * vcom[1])
        Ly = angmom[1] + mass * (rz * vcom[0] - rx * vcom[2])
        x_sag, x_lat = c * rx + sn * ry, -sn * rx + c * ry
        L_sag, L_lat = -sn * Lx + c * Ly, -(c * Lx + sn * Ly)
        ch, sh = np.cosh(lam * t_rem), np.sinh(lam * t_rem)
        xs_T = ch * x_sag + sh / (mh * lam) * L_sag
        xl_T = ch * x_lat + sh / (mh * lam) * L_lat
        Ls_T = mh * lam * sh * x_sag + ch * L_sag
        Ll_T = mh * lam * sh * x_lat + ch * L_lat
        right = gait[10] > 0.5
        Ls_des = mh * gait[7]
        Ll_des = mh * ((-gait[8] if right else gait[8]) + gait[9])
        sag = xs_T - (Ls_des - cT * Ls_T) / (mh * lam * sT)
        lat = xl_T - (Ll_des - cT * Ll_T) / (mh * lam * sT)
        sag = min(max(sag, gait[11]), gait[12])
        lo, hi = gait[13], gait[14]
        lat = min(max(lat, lo), hi) if right else min(max(lat, -hi), -lo)
        target[0] = sole[0] + sag * c - lat * sn
        target[1] = sole[1] + sag * sn + lat * c
    for i in range(2):
        d = target[i] - swing_start[i]
        ref[i] = swing_start[i] + s * d
        ref[3 + i] = sd / T * d
        ref[6 + i] = sdd / (T * T) * d
    h, z0 = gait[15], swing_start[2]
    pc = min(max(phi, 0.0), 1.0)
    ref[2] = 16.0 * h * pc * pc * (1 - pc) ** 2 + z0 * (1.0 - s)
    ref[5] = (16.0 * h * (2 * pc - 6 * pc * pc + 4 * pc**3) - z0 * sd) / T
    ref[8] = (16.0 * h * (2 - 12 * pc + 12 * pc * pc) - z0 * sdd) / (T * T)
    ref[9] = sd / T * (heading - gait[16])
