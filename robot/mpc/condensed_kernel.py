"""Compiled linearisation of the condensed QP (states eliminated) at a rollout.

The QP's variables are the end-of-step velocities, heading changes and lateral velocities w
(robot/mpc/condensed.py);
this kernel writes its P, q, A's variable entries and bounds in place.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from robot.mpc.clip import clip_below
from robot.mpc.lateral import DRIFT, drifts, write_lateral_rows
from robot.mpc.linearisation import cbf_geometry, step_terms, write_bounds
from robot.mpc.sagittal_lag import write_lag_rows


@njit(cache=True)
def t_vec(v, tidx, tval):  # pragma: no cover - compiled
    """T^T v for T given column by column by its non-zeros."""
    out = np.empty(tidx.shape[0])
    for a in range(tidx.shape[0]):
        out[a] = v[tidx[a, 0]] * tval[a, 0] + v[tidx[a, 1]] * tval[a, 1]
    return out


@njit(cache=True)
def t_congruence(h, tidx, tval):  # pragma: no cover - compiled
    """T^T H T for T given column by column by its non-zeros."""
    n = tidx.shape[0]
    out = np.empty((n, n))
    for a in range(n):
        for b in range(a, n):
            acc = 0.0
            for k in range(2):
                for m in range(2):
                    acc += tval[a, k] * tval[b, m] * h[tidx[a, k], tidx[b, m]]
            out[a, b] = acc
            out[b, a] = acc
    return out


@njit(cache=True)
def above_floor(m, floor):  # pragma: no cover - compiled
    """Whether every eigenvalue of the symmetric m is >= floor: a Cholesky factorisation of
    m - floor I (a few microseconds, against ~15 for the eigendecomposition it saves)."""
    n = m.shape[0]
    low = np.zeros((n, n))
    for j in range(n):
        acc = m[j, j] - floor
        for p in range(j):
            acc -= low[j, p] * low[j, p]
        if acc <= 0.0:
            return False
        low[j, j] = math.sqrt(acc)
        for i in range(j + 1, n):
            acc = m[i, j]
            for p in range(j):
                acc -= low[i, p] * low[j, p]
            low[i, j] = acc / low[j, j]
    return True


@njit(cache=True)
def load_condensed(  # pragma: no cover - compiled
    s, u, y, use_y, soft, prob_ref, prob_target, prob_uref, w, peds, active, cbf, lat,
    lims, coef4, margin, soft_below, floor, dmat, dxd, tidx, tval, slack_l2, p_pos, a_pos, r_cbf0,
    r_input0, r_lat0, lat_pos, px, ax, qv, lo, hi, h_raw,
):  # fmt: skip
    """The condensed delta QP (variables du (3N), slacks (kN)) at the rollout (s, u).

    The states are functions of the inputs: theta and xdot are linear in u, the positions
    p_q = p_0 + sum_m R(theta_m) (dx_m, dy_m) are not (dy_m = h (v_lat,m-1 + v_lat,m), the
    sideways drift of robot/mpc/lateral.py).  P = the Hessian of the Lagrangian in the inputs
    (Gauss-Newton part of the tracking cost, the positions' second derivatives weighted by the
    residuals and by the CBF duals y, the CBF distances' curvature), made convex by eigenvalue
    clipping (robot/mpc/clip.py); A's CBF rows are the chain-rule gradients; q the gradient.
    Inputs are stage by stage (u_f, u_dth, v_lat): column 3 i + 0, 1, 2.  ``dmat[m, i]`` =
    d dx_m / d u_f,i, ``dxd[m, i]`` = d xdot_m / d u_f,i (constants).

    The QP's variables are not du but dw = (dxdot_(q+1), du_dth,q, dv_lat,q): du = T dw, T given
    column by column as its (at most two) non-zeros ``tidx``, ``tval``.  xdot grows as
    cosh(wT)^q with u_f (the LIP is unstable), so P in the inputs has eigenvalues from 1 to
    1e6 and ADMM crawls; in the end-of-step velocities every row and P are well scaled.

    Returns whether ``h_raw`` (the Hessian before the clip) is known to have every eigenvalue
    above ``floor`` (checked only with duals, where the clip needs it)."""
    n = u.shape[0]
    k = active.shape[0]
    nu = 3 * n
    a, b = coef4[0], coef4[1]
    rad, gam, rho1, rho2 = cbf
    hl = lat[DRIFT]
    cth, sth, dxs = step_terms(s, u, a, b)
    dys = drifts(u, lat)
    # each step's motion in the world (R(theta_m) (dx_m, dy_m)); its theta derivative is
    # (-my, mx)
    mx = np.empty(n)
    my = np.empty(n)
    for m in range(n):
        mx[m] = cth[m] * dxs[m] - sth[m] * dys[m]
        my[m] = sth[m] * dxs[m] + cth[m] * dys[m]
    # Jacobians of the positions (N+1, 2, 3N); theta_q: ones on u_dth,j (j < q);
    # xdot_q: dxd[q] on u_f
    jp = np.zeros((n + 1, 2, nu))
    for q in range(1, n + 1):
        m = q - 1
        for c in range(nu):
            jp[q, 0, c] = jp[m, 0, c]
            jp[q, 1, c] = jp[m, 1, c]
        for i in range(m + 1):
            jp[q, 0, 3 * i] += cth[m] * dmat[m, i]
            jp[q, 1, 3 * i] += sth[m] * dmat[m, i]
        for j in range(m):
            jp[q, 0, 3 * j + 1] -= my[m]
            jp[q, 1, 3 * j + 1] += mx[m]
        for i in range(max(m - 1, 0), m + 1):  # dy_m on v_lat,m-1 and v_lat,m
            jp[q, 0, 3 * i + 2] -= sth[m] * hl
            jp[q, 1, 3 * i + 2] += cth[m] * hl
    # weighted residuals (gradients of the tracking cost in the states) and curvatures
    res = np.empty((n + 1, 4))
    wq = np.empty((n + 1, 4))
    for i in range(4):
        res[0, i] = 0.0
        wq[0, i] = 0.0
    for q in range(1, n + 1):
        for i in range(4):
            res[q, i] = 2.0 * w[i] * (s[q, i] - prob_ref[q - 1, i])
            wq[q, i] = 2.0 * w[i]
    for i in range(4):
        res[n, i] += 2.0 * w[4 + i] * (s[n, i] - prob_target[i])
        wq[n, i] += 2.0 * w[4 + i]

    dist, nx, ny, g, soft_rows, s_bar = cbf_geometry(s, peds, active, rad, gam, soft_below, soft)

    # ---- gradient
    for c in range(nu):
        qv[c] = 2.0 * w[8 + c % 3] * (u[c // 3, c % 3] - prob_uref[c // 3, c % 3])
    for q in range(1, n + 1):
        for c in range(3 * q):
            qv[c] += res[q, 0] * jp[q, 0, c] + res[q, 1] * jp[q, 1, c]
        for i in range(q):
            qv[3 * i] += res[q, 3] * dxd[q, i]
            qv[3 * i + 1] += res[q, 2]
    qw = t_vec(qv[:nu], tidx, tval)
    for c in range(nu):
        qv[c] = qw[c]
    for q in range(n):
        for j in range(k):
            qv[nu + q * k + j] = rho1 + rho2 * s_bar[q, j] if soft_rows[q, j] else 0.0

    # ---- Hessian: Gauss-Newton part
    hm = np.zeros((nu, nu))
    for c in range(nu):
        hm[c, c] = 2.0 * w[8 + c % 3]
    for q in range(1, n + 1):
        for c1 in range(3 * q):
            jx1, jy1 = jp[q, 0, c1], jp[q, 1, c1]
            jt1 = 1.0 if (c1 % 3 == 1) else 0.0
            jv1 = dxd[q, c1 // 3] if (c1 % 3 == 0) else 0.0
            for c2 in range(c1, 3 * q):
                jt2 = 1.0 if (c2 % 3 == 1) else 0.0
                jv2 = dxd[q, c2 // 3] if (c2 % 3 == 0) else 0.0
                hm[c1, c2] += (
                    wq[q, 0] * jx1 * jp[q, 0, c2]
                    + wq[q, 1] * jy1 * jp[q, 1, c2]
                    + wq[q, 2] * jt1 * jt2
                    + wq[q, 3] * jv1 * jv2
                )
    if use_y:
        # weights of the positions p_m (m = 1..N): residuals plus the duals of h(S_m)
        wx = res[:, 0].copy()
        wy = res[:, 1].copy()
        for m in range(1, n + 1):
            for j in range(k):
                cw = y[r_cbf0 + (m - 1) * k + j] * active[j]
                if m < n:
                    cw -= (1.0 - gam) * y[r_cbf0 + m * k + j] * active[j]
                cw /= rad
                wx[m] += cw * nx[m, j]
                wy[m] += cw * ny[m, j]
                # curvature of the distance: (I - n n^T) / d = t t^T / d, t = (-ny, nx)
                cd = cw / dist[m, j]
                if cd != 0.0:
                    for c1 in range(3 * m):
                        v1 = -ny[m, j] * jp[m, 0, c1] + nx[m, j] * jp[m, 1, c1]
                        for c2 in range(c1, 3 * m):
                            v2 = -ny[m, j] * jp[m, 0, c2] + nx[m, j] * jp[m, 1, c2]
                            hm[c1, c2] += cd * v1 * v2
        # second derivatives of the positions: step m' contributes through theta_m' (with
        # dx_m' and dy_m')
        sx, sy = 0.0, 0.0
        for mp in range(n - 1, -1, -1):
            sx += wx[mp + 1]
            sy += wy[mp + 1]
            alpha = -(sx * mx[mp] + sy * my[mp])
            beta = -sx * sth[mp] + sy * cth[mp]
            gamma_l = -(sx * cth[mp] + sy * sth[mp]) * hl
            for j1 in range(mp):  # theta_m' = theta_0 + sum_(j < m') u_dth,j
                for j2 in range(j1, mp):
                    hm[3 * j1 + 1, 3 * j2 + 1] += alpha
                for i in range(mp + 1):  # dx_m' on u_f,i
                    c1, c2 = 3 * j1 + 1, 3 * i
                    if c1 < c2:
                        hm[c1, c2] += beta * dmat[mp, i]
                    else:
                        hm[c2, c1] += beta * dmat[mp, i]
                for i in range(max(mp - 1, 0), mp + 1):  # dy_m' on v_lat,i
                    c1, c2 = 3 * j1 + 1, 3 * i + 2
                    if c1 < c2:
                        hm[c1, c2] += gamma_l
                    else:
                        hm[c2, c1] += gamma_l
    for c1 in range(nu):
        for c2 in range(c1):
            hm[c1, c2] = hm[c2, c1]
    hm = t_congruence(hm, tidx, tval)
    if use_y:
        for c1 in range(nu):
            for c2 in range(c1):
                hm[c1, c2] = hm[c2, c1] = 0.5 * (hm[c1, c2] + hm[c2, c1])
    for c1 in range(nu):  # the Lagrangian's Hessian before the clip (robot/mpc/curvature.py)
        for c2 in range(nu):
            h_raw[c1, c2] = hm[c1, c2]
    convex = False  # h_raw has every eigenvalue above the floor (known only with duals)
    if use_y:
        convex = above_floor(hm, floor)
        if not convex:
            hm = clip_below(hm, floor)  # only the eigenpairs below the floor (clip.py)
    # P in pattern order: upper triangle row by row, then the slack diagonal
    m = 0
    for c1 in range(nu):
        for c2 in range(c1, nu):
            px[p_pos[m]] = hm[c1, c2]
            m += 1
    for _e in range(n * k):
        px[p_pos[m]] = slack_l2
        m += 1

    # ---- A: the CBF rows' gradients in the inputs (columns 0..3q+2 of row (q, j))
    m = 0
    row = np.empty(nu)
    for q in range(n):
        for j in range(k):
            f = active[j] / rad
            for c in range(nu):
                row[c] = f * (
                    nx[q + 1, j] * jp[q + 1, 0, c]
                    + ny[q + 1, j] * jp[q + 1, 1, c]
                    - (1.0 - gam) * (nx[q, j] * jp[q, 0, c] + ny[q, j] * jp[q, 1, c])
                )
            for c in range(3 * q + 3):  # (T^T row)_c, t_vec's arithmetic, no new array
                ax[a_pos[m]] = row[tidx[c, 0]] * tval[c, 0] + row[tidx[c, 1]] * tval[c, 1]
                m += 1
    write_bounds(s, u, g, soft_rows, s_bar, active, lims, coef4, margin, 0, lo, hi)
    write_lateral_rows(s, u, lat, r_input0, r_lat0, lat_pos, ax, lo, hi)
    write_lag_rows(lat, s, u.shape[0], active.shape[0], r_input0, lo, hi)
    return convex


@njit(cache=True)
def gather_slack_free(
    px, ax, q, lo, hi, p_map, a_map, keep, hpx, hax, hq, hlo, hhi
):  # pragma: no cover - compiled
    """The slack-free QP's values from the full condensed QP's (the last entry of each, the
    fixed variable's, is left as it is)."""
    for i in range(p_map.shape[0]):
        hpx[i] = px[p_map[i]]
    for i in range(a_map.shape[0]):
        hax[i] = ax[a_map[i]]
    for i in range(hq.shape[0] - 1):
        hq[i] = q[i]
    for i in range(keep.shape[0]):
        hlo[i] = lo[keep[i]]
        hhi[i] = hi[keep[i]]
