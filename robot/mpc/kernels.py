"""Compiled evaluation of the step planner's program: rollout, objective, line search.

The SQP evaluates the program dozens of times per walking step (line search, start
variants); as numpy expressions each evaluation was ~30 small array calls (~0.2 ms on the
development machine), compiled it is a few microseconds.  The kernels take the problem as
plain arrays (:attr:`robot.mpc.problem.MpcProblem.kernel_arrays`): ``lims`` = (u_f_min,
u_f_max, dth_max, v_sag_min, v_sag_max, com_offset_max) followed, for a speed-dependent region,
by its coupled turn bound's half-planes (m, a m, b m): |u_dth,q| <= a_i + b_i xdot_(q+1)
(:func:`turn_limit`, robot/mpc/turn_rows.py), ``coef4`` = the step map's (a, b, c, d)
(:func:`robot.mpc.problem.kernel_limits`), ``lat`` = the problem's lateral data
(:func:`robot.mpc.lateral.lateral_array`).  Inputs are (N, 3): u_f, u_dth, v_lat.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from robot.mpc.lateral import DRIFT, E0, project_lateral
from robot.mpc.rate_rows import change_limits, last_turn
from robot.mpc.sagittal_lag import command_speeds, command_stage, fixed_foot, lagged


@njit(cache=True)
def turn_limit(lims, xdot):  # pragma: no cover - compiled
    """The largest |heading change| of a step ending at velocity ``xdot``: dth_max and, after
    the six bounds of ``lims``, a region's half-planes a_i + b_i xdot (robot/mpc/turn_rows.py:
    a concave bound under the region's f, of the end-of-step velocity, the QPs' turn rows)."""
    lim = lims[2]
    if lims.shape[0] > 6:
        m = int(lims[6])
        for i in range(m):
            lim = min(lim, lims[7 + i] + lims[7 + m + i] * xdot)
    return max(lim, 0.0)


@njit(cache=True)
def project_rollout(s0, u_in, lims, coef4, lat, u_out, s_out):  # pragma: no cover - compiled
    """``project_inputs`` followed by the LIP rollout with the lateral drift, in one pass
    (writes u_out, s_out)."""
    u_f_min, u_f_max, v_min, v_max, com_max = lims[0], lims[1], lims[3], lims[4], lims[5]
    a, b, c, d = coef4
    n = u_in.shape[0]
    xdot = s0[3]
    th = s0[2]
    x = s0[0]
    y = s0[1]
    e_prev = lat[E0]
    h = lat[DRIFT]
    th_prev = last_turn(lat)  # a region's change bounds (rate_rows.py)
    q_cmd = command_stage(lat)  # the commanded speed's change per step (sagittal_lag.py)
    for i in range(4):
        s_out[0, i] = s0[i]
    for q in range(n):
        lo, hi = u_f_min, u_f_max
        v_lo, v_hi = v_min, v_max
        if q == q_cmd:  # the walker's change per step from the command before (sagittal_lag.py)
            v_lo, v_hi = command_speeds(lat, v_min, v_max)
        vlo, vhi = (v_hi - c * xdot) / d, (v_lo - c * xdot) / d
        if max(lo, vlo) <= min(hi, vhi):
            lo, hi = max(lo, vlo), min(hi, vhi)
        clo, chi = (a * xdot - com_max) / c, (a * xdot + com_max) / c
        if max(lo, clo) <= min(hi, chi):
            lo, hi = max(lo, clo), min(hi, chi)
        uf = min(max(u_in[q, 0], lo), hi)
        if q == 0 and lagged(lat):  # xdot_1 is already commanded (sagittal_lag.py)
            uf = fixed_foot(lat, xdot, lims, coef4)
        dth_max = turn_limit(lims, c * xdot + d * uf)
        r_dth, r_lat = change_limits(lat, xdot, c * xdot + d * uf)
        # the change bound first, the region's turn bound last (it wins where they clash)
        dth = min(max(u_in[q, 1], th_prev - r_dth), th_prev + r_dth)
        dth = min(max(dth, -dth_max), dth_max)
        th_prev = dth
        vl = u_in[q, 2]
        if q >= 1:
            vl = min(max(vl, e_prev - r_lat), e_prev + r_lat)
        vl = project_lateral(lat, q, xdot, vl)
        u_out[q, 0] = uf
        u_out[q, 1] = dth
        u_out[q, 2] = vl
        dx = a * xdot + b * uf
        dy = h * (e_prev + vl)
        e_prev = vl
        cs, sn = math.cos(th), math.sin(th)
        x += cs * dx - sn * dy
        y += sn * dx + cs * dy
        th += dth
        xdot = c * xdot + d * uf
        s_out[q + 1, 0] = x
        s_out[q + 1, 1] = y
        s_out[q + 1, 2] = th
        s_out[q + 1, 3] = xdot


@njit(cache=True)
def objective(s, u, ref, target, u_ref, w, peds, active, cbf, lat, g_out):  # pragma: no cover
    """Objective with the least slack and the CBF values g (N, k), +inf for padding.

    ``w`` = (w1[4], w2[4], r[2], r_lat); ``cbf`` = (radius, gamma, rho_1, rho_2); ``lat`` is
    not read (the states hold the drift)."""
    n = u.shape[0]
    k = active.shape[0]
    cost = 0.0
    for q in range(n):
        for i in range(4):
            e = s[q + 1, i] - ref[q, i]
            cost += w[i] * e * e
        for i in range(3):
            e = u[q, i] - u_ref[q, i]
            cost += w[8 + i] * e * e
    for i in range(4):
        e = s[n, i] - target[i]
        cost += w[4 + i] * e * e
    rad, gam, rho1, rho2 = cbf
    for j in range(k):
        if active[j] <= 0.0:
            for q in range(n):
                g_out[q, j] = np.inf
            continue
        hp = math.hypot(s[0, 0] - peds[0, j, 0], s[0, 1] - peds[0, j, 1]) / rad
        for q in range(n):
            hn = math.hypot(s[q + 1, 0] - peds[q + 1, j, 0], s[q + 1, 1] - peds[q + 1, j, 1]) / rad
            g = hn - (1.0 - gam) * hp - gam  # the "-1" of h folded in
            g_out[q, j] = g
            if g < 0.0:
                cost += rho1 * (-g) + 0.5 * rho2 * g * g
            hp = hn
    return cost


@njit(cache=True)
def line_search(
    s0, u_bar, du, merit, slope, armijo, steps, lims, coef4,
    ref, target, u_ref, w, peds, active, cbf, lat, u_out, s_out, g_out,
):  # pragma: no cover - compiled  # fmt: skip
    """Backtracking (Armijo) on the true objective along u_bar + alpha du, alpha = 1, 1/2, ...:
    the first alpha that decreases the objective enough and its objective (u_out, s_out,
    g_out hold that point); alpha = 0 when none of ``steps`` does."""
    alpha = 1.0
    u_in = np.empty_like(u_bar)
    for _ in range(steps):
        for q in range(u_bar.shape[0]):
            u_in[q, 0] = u_bar[q, 0] + alpha * du[q, 0]
            u_in[q, 1] = u_bar[q, 1] + alpha * du[q, 1]
            u_in[q, 2] = u_bar[q, 2] + alpha * du[q, 2]
        project_rollout(s0, u_in, lims, coef4, lat, u_out, s_out)
        m = objective(s_out, u_out, ref, target, u_ref, w, peds, active, cbf, lat, g_out)
        if m <= merit + armijo * alpha * slope:
            return alpha, m
        alpha *= 0.5
    return 0.0, merit


@njit(cache=True)
def start_point(
    s0, u_warm, warm, dth_turn, lims, coef4, ref, target, u_ref, w, peds, active, cbf, lat,
    u_best, s_best, g_best,
):  # pragma: no cover - compiled  # fmt: skip
    """The SQP's start (robot.mpc.sqp.SequentialQp.initial_inputs): of the candidates below,
    projected onto the linear bounds, the one with the lowest objective (the first of
    equals) into u_best, its rollout into s_best and its CBF values into g_best; returns its
    objective.  ``warm``: the candidates are ``u_warm`` shifted by one step with the new last
    input repeated, the reference's or the reference's without turning; else the reference
    inputs, and those turning by -``dth_turn``, then +``dth_turn``, over the first half of
    the horizon and then straight on."""
    n = u_ref.shape[0]
    half = max(1, n // 2)
    cand = np.empty((n, 3))
    u_out = np.empty((n, 3))
    s_out = np.empty((n + 1, 4))
    g = np.empty((n, active.shape[0]))
    best_m = np.inf
    for c in range(3):
        if warm:
            for q in range(n - 1):
                for i in range(3):
                    cand[q, i] = u_warm[q + 1, i]
            for i in range(3):
                cand[n - 1, i] = u_warm[n - 1, i]
            if c == 1:
                for i in range(3):
                    cand[n - 1, i] = u_ref[n - 1, i]
            elif c == 2:
                cand[n - 1, 0] = u_ref[n - 1, 0]
                cand[n - 1, 1] = 0.0
                cand[n - 1, 2] = 0.0
        else:
            for q in range(n):
                for i in range(3):
                    cand[q, i] = u_ref[q, i]
            if c > 0:
                sign = -1.0 if c == 1 else 1.0
                for q in range(n):
                    cand[q, 1] = sign * dth_turn if q < half else 0.0
        project_rollout(s0, cand, lims, coef4, lat, u_out, s_out)
        m = objective(s_out, u_out, ref, target, u_ref, w, peds, active, cbf, lat, g)
        if m < best_m - 1e-12:
            best_m = m
            u_best[:, :] = u_out
            s_best[:, :] = s_out
            g_best[:, :] = g
    return best_m


@njit(cache=True)
def min_h(s, peds, active, rad):  # pragma: no cover - compiled
    """min over q = 1..N and the real pedestrians of h_j(S_q); +inf without any."""
    best = np.inf
    for q in range(1, s.shape[0]):
        for j in range(active.shape[0]):
            if active[j] > 0.0:
                h = math.hypot(s[q, 0] - peds[q, j, 0], s[q, 1] - peds[q, j, 1]) / rad - 1.0
                best = min(best, h)
    return best
