"""The sparse QP form: states and inputs as variables, per-stage Hessian blocks.

``MpcConfig(qp_form="sparse")``.  The delta QP at a rollout (s, u): A holds the linearised
step map (dynamics rows) and the shared rows of robot/mpc/layout.py; P is the Hessian of the
Lagrangian (tracking cost, the step map's and the CBF rows' curvature weighted by the last
QP's duals), made convex by eigenvalue clipping per stage block.  Every pattern is fixed at
construction; :meth:`SparseQp.load` writes the values in place (one compiled kernel).

Example:
    >>> import numpy as np
    >>> from robot.lip import LipState, rollout
    >>> from robot.mpc import MpcConfig, build_problem
    >>> cfg = MpcConfig(qp_form="sparse", lateral=False)
    >>> path = np.column_stack([0.2 * np.arange(1, 9), np.zeros(8)])
    >>> prob = build_problem(LipState(0, 0, 0, 0.5), path, path[-1], np.zeros((0, 4)), cfg)
    >>> qp = SparseQp(cfg)
    >>> qp.load(prob.kernel_arrays, rollout(prob.s0, prob.u_ref), prob.u_ref, None, True)
    >>> P, q, A, lo, hi = qp.matrices()
    >>> A.shape == (qp.layout.n_rows, qp.layout.n_vars)
    True
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from robot.limits import DEFAULT_LIMITS, LocomotionLimits
from robot.lip import step_coefficients
from robot.mpc.config import MpcConfig
from robot.mpc.lateral import write_lateral_rows
from robot.mpc.layout import NU, SparseLayout, csc_positions
from robot.mpc.linearisation import cbf_geometry, relax_missed_bounds, step_terms, write_bounds
from robot.mpc.problem import KernelArrays, kernel_limits
from robot.mpc.qp import QP_INF, QpBackend, QpBuffers, QpSolution, make_qp_backend
from robot.mpc.rate_rows import N_RATE_ROWS, has_rate_rows, rate_row_entries, write_rate_bounds
from robot.mpc.sagittal_lag import write_lag_rows
from robot.mpc.turn_rows import turn_planes, turn_row_entries, write_turn_bounds


class SparseQp(QpBuffers):
    """Patterns, value buffers and the solver of the sparse delta QP."""

    def __init__(self, config: MpcConfig, limits: LocomotionLimits = DEFAULT_LIMITS) -> None:
        self.config = config
        # a region's coupled speed-turn bound: rows of their own (robot/mpc/turn_rows.py)
        self.turn_planes, _top = turn_planes(limits)
        # a region's change bounds: rows of their own (robot/mpc/rate_rows.py)
        self.n_rate = N_RATE_ROWS if has_rate_rows(limits) else 0
        self.layout = lay = SparseLayout(
            config.horizon, config.n_pedestrians, len(self.turn_planes), self.n_rate
        )
        n, k = lay.horizon, lay.n_pedestrians
        s_var, u_var, e_var = lay.state_vars, lay.input_vars, lay.slack_vars
        coef = step_coefficients(limits)
        self.bounds, self.coef4 = kernel_limits(limits, coef)

        # P (upper triangle): per stage q = 1..N the (x, y) block, the (th, xdot, u_f,q) block
        # (Lagrangian of the step map), u_dth diagonal; u_f,0 diagonal; slack diagonal.
        pr, pc = [], []
        for q in range(1, n + 1):
            x, y, th, v = s_var[q - 1]
            pr += [x, x, y]
            pc += [x, y, y]
            if q < n:
                blk = [th, v, u_var[q, 0]]
                for i in range(3):
                    for j in range(i, 3):
                        pr.append(blk[i])
                        pc.append(blk[j])
            else:
                pr += [th, v]
                pc += [th, v]
        pr += [u_var[0, 0]]
        pc += [u_var[0, 0]]
        pr += list(u_var[:, 1])
        pc += list(u_var[:, 1])
        pr += list(u_var[:, 2])
        pc += list(u_var[:, 2])
        pr += list(e_var.ravel())
        pc += list(e_var.ravel())
        self.P, self.p_pos = csc_positions(np.array(pr), np.array(pc), (lay.n_vars, lay.n_vars))

        # A: constant entries, then the variable ones in a fixed order
        ar, ac, av = [], [], []
        var_r, var_c = [], []
        for q in range(n):
            rx, ry, rt, rv = lay.dynamics_rows[q]
            nxt = s_var[q]
            for i, row in enumerate((rx, ry, rt, rv)):
                ar.append(row)
                ac.append(nxt[i])
                av.append(1.0)
            if q >= 1:
                cur = s_var[q - 1]
                ar += [rx, ry, rt, rv]
                ac += [cur[0], cur[1], cur[2], cur[3]]
                av += [-1.0, -1.0, -1.0, -coef.c]
            ar += [rt, rv]
            ac += [u_var[q, 1], u_var[q, 0]]
            av += [-1.0, -coef.d]
        ar += list(lay.velocity_rows)
        ac += list(s_var[:, 3])
        av += [1.0] * n
        ar += list(lay.input_rows.ravel())
        ac += list(u_var.ravel())
        av += [1.0] * (NU * n)
        ar += list(lay.slack_rows.ravel())
        ac += list(e_var.ravel())
        av += [1.0] * (k * n)
        for q in range(n):
            ar.append(lay.com_rows[q])
            ac.append(u_var[q, 0])
            av.append(-coef.c)
            if q >= 1:
                ar.append(lay.com_rows[q])
                ac.append(s_var[q - 1, 3])
                av.append(coef.a)
        for q in range(n):
            for j in range(k):
                ar.append(lay.cbf_rows[q, j])
                ac.append(e_var[q, j])
                av.append(1.0)
        for q in range(n):  # lateral rows: +-v_lat,q (their speed entries are variable)
            ar += [lay.lateral_rows[q, 0], lay.lateral_rows[q, 1]]
            ac += [u_var[q, 2], u_var[q, 2]]
            av += [1.0, -1.0]
        # variable entries: dynamics of x_g, y_g (q >= 1: th, xdot, u_f; q = 0: u_f)
        for q in range(n):
            rx, ry = lay.dynamics_rows[q, 0], lay.dynamics_rows[q, 1]
            if q >= 1:
                th, v = s_var[q - 1, 2], s_var[q - 1, 3]
                var_r += [rx, rx, ry, ry]
                var_c += [th, v, th, v]
        for q in range(n):
            rx, ry = lay.dynamics_rows[q, 0], lay.dynamics_rows[q, 1]
            var_r += [rx, ry]
            var_c += [u_var[q, 0], u_var[q, 0]]
        # CBF: gradient of h at S_(q+1) (x, y), and of -(1-gamma) h at S_q for q >= 1
        for q in range(n):
            for j in range(k):
                var_r += [lay.cbf_rows[q, j]] * 2
                var_c += [s_var[q, 0], s_var[q, 1]]
        for q in range(1, n):
            for j in range(k):
                var_r += [lay.cbf_rows[q, j]] * 2
                var_c += [s_var[q - 1, 0], s_var[q - 1, 1]]
        n_var = len(var_r)
        for q in range(1, n):
            var_r += [lay.lateral_rows[q, 0], lay.lateral_rows[q, 1]]
            var_c += [s_var[q - 1, 3], s_var[q - 1, 3]]
        tr, tc, tv = turn_row_entries(self.turn_planes, lay.turn_rows, s_var[:, 3], u_var[:, 1])
        ar, ac, av = ar + tr, ac + tc, av + tv
        rate_r, rate_c, rate_at = [], [], np.zeros((n, 0), dtype=np.int64)
        if self.n_rate:  # constant entries, then the speed entries (written per load)
            rr, rc, rv, rate_r, rate_c, rate_at = rate_row_entries(
                lay.rate_rows, u_var[:, 1], u_var[:, 2], np.r_[-1, s_var[:, 3]]
            )
            ar, ac, av = ar + rr, ac + rc, av + rv
        rows = np.array(ar + var_r + rate_r, dtype=int)
        cols = np.array(ac + var_c + rate_c, dtype=int)
        self.A, pos = csc_positions(rows, cols, (lay.n_rows, lay.n_vars))
        self.a_var_pos = pos[len(ar) : len(ar) + n_var]
        self.a_lat_pos = pos[len(ar) + n_var : len(ar) + len(var_r)]
        rate_pos = pos[len(ar) + len(var_r) :]
        self.a_rate_pos = np.where(rate_at >= 0, rate_pos[np.maximum(rate_at, 0)], -1)
        self.a_values = np.zeros(self.A.nnz)
        self.a_values[pos[: len(ar)]] = np.array(av)
        self.p_values = np.zeros(self.P.nnz)
        self.p_cost = self._cost_values()

        # bounds, rewritten in place at every linearisation (dynamics rows stay 0 = 0)
        self.lo = np.zeros(lay.n_rows)
        self.hi = np.zeros(lay.n_rows)
        if k:
            self.hi[int(lay.cbf_rows.min()) : int(lay.cbf_rows.max()) + 1] = QP_INF
        self.q = np.zeros(lay.n_vars)
        self._zero_x = np.zeros(lay.n_vars)
        self._zero_y = np.zeros(lay.n_rows)
        self.shifted_rows = lay.shifted_rows()
        self.backend: QpBackend | None = None
        self._linear_rows = np.r_[lay.velocity_rows, lay.input_rows.ravel(), lay.com_rows,
                                  lay.lateral_rows.ravel()]  # fmt: skip
        self._turn_rows = np.ascontiguousarray(lay.turn_rows)
        self._rate_rows = np.ascontiguousarray(lay.rate_rows)
        self._relax = False

    def _cost_values(self) -> np.ndarray:
        """P's values from the cost alone, in pattern order: per stage q < N (xx, xy, yy, 6 of
        the (th, xdot, u_f) block), stage N (xx, xy, yy, th, xdot), u_f,0, u_dth, v_lat,
        slacks."""
        cfg, n = self.config, self.layout.horizon
        w1 = 2.0 * np.asarray(cfg.running_weights, dtype=float)
        w2 = 2.0 * np.asarray(cfg.terminal_weights, dtype=float)
        r = 2.0 * np.asarray(cfg.input_weights, dtype=float)
        base = 9 * np.arange(n - 1)
        pp_xx = np.r_[base, 9 * (n - 1)]
        pp_yy = pp_xx + 2
        pp_h3 = (base[:, None] + 3 + np.arange(6)).ravel()
        iu3 = np.triu_indices(3)
        hp_cost = np.zeros((n, 2, 2))
        hp_cost[:, 0, 0], hp_cost[:, 1, 1] = w1[0], w1[1]
        hp_cost[-1, 0, 0] += w2[0]
        hp_cost[-1, 1, 1] += w2[1]
        h3_cost = np.zeros((n - 1, 3, 3))
        h3_cost[:, 0, 0], h3_cost[:, 1, 1], h3_cost[:, 2, 2] = w1[2], w1[3], r[0]
        cost = np.zeros(len(self.p_pos))
        cost[pp_xx] = hp_cost[:, 0, 0]
        cost[pp_yy] = hp_cost[:, 1, 1]
        cost[pp_h3] = h3_cost[:, iu3[0], iu3[1]].ravel()
        tail = 9 * (n - 1) + 3
        cost[tail : tail + 2] = [w1[2] + w2[2], w1[3] + w2[3]]
        cost[tail + 2] = r[0]  # u_f,0
        cost[tail + 3 : tail + 3 + n] = r[1]  # u_dth
        cost[tail + 3 + n : tail + 3 + 2 * n] = 2.0 * cfg.lateral_weight  # v_lat
        cost[tail + 3 + 2 * n :] = cfg.slack_l2
        return cost

    def load(
        self, arrays: KernelArrays, s: np.ndarray, u: np.ndarray, y: np.ndarray | None,
        soft: bool = True,
    ) -> None:  # fmt: skip
        """Linearise at the rollout (s, u) and write P, q, A, l, u of the delta QP in place.

        ``soft=False`` fixes the CBF slacks at zero (hard CBF rows, no penalty term): the
        penalty's multipliers (rho_1 on every slack bound) slow ADMM down, so the slacks are
        only switched on when the hard rows are infeasible."""
        lay = self.layout
        use_y = y is not None
        load_sparse(
            np.ascontiguousarray(s), np.ascontiguousarray(u),
            y if use_y else self._zero_y, use_y, soft, *arrays,
            self.bounds, self.coef4, self.config.cbf_margin, self.config.hessian_floor,
            self.p_cost, self.p_pos, self.a_var_pos,
            int(lay.cbf_rows[0, 0]) if lay.n_pedestrians else lay.n_rows,
            int(lay.input_rows[0, 0]), int(lay.lateral_rows[0, 0]), self.a_lat_pos,
            self.p_values, self.a_values, self.q, self.lo, self.hi,
        )  # fmt: skip
        if self.turn_planes.size:
            write_turn_bounds(s, u, self.turn_planes, self._turn_rows, self.lo, self.hi)
        if self.n_rate:
            write_rate_bounds(s, u, arrays.lateral, self._rate_rows, self.a_rate_pos,
                              self.a_values, self.lo, self.hi)  # fmt: skip
        if self._relax:  # an exact back end: see linearisation.relax_missed_bounds
            relax_missed_bounds(self.lo, self.hi, self._linear_rows)

    def set_up(self, arrays: KernelArrays, s: np.ndarray, u: np.ndarray) -> None:
        """Load the QP at (s, u) and set the solver up on it (see SequentialQp.reset)."""
        self.load(arrays, s, u, None)
        self.backend = make_qp_backend(self.config.qp_solver, *self.matrices(), self.config)
        self._relax = bool(getattr(self.backend, "exact", False))

    def solve(self, y: np.ndarray | None) -> QpSolution:
        """Solve the QP written last, warm-started with the duals ``y`` (zero primal)."""
        self.write_to(self.backend)
        self.backend.warm_start(self._zero_x, y if y is not None else self._zero_y)
        return self.backend.solve()

    def load_solve(
        self, arrays: KernelArrays, s: np.ndarray, u: np.ndarray, y: np.ndarray | None,
        soft: bool,
    ) -> QpSolution:  # fmt: skip
        """:meth:`load` then :meth:`solve` (CondensedQp fuses them for DAQP)."""
        self.load(arrays, s, u, y, soft)
        return self.solve(y)

    def input_step(self, dz: np.ndarray) -> np.ndarray:
        """The inputs' step (N, 3) in a QP answer."""
        return dz[self.layout.input_vars]

    def set_precise(self, precise: bool) -> None:
        self.backend.set_precise(precise)

    def reset_step_size(self) -> None:
        self.backend.reset_step_size()


@njit(cache=True)
def clip3(m, floor):  # pragma: no cover - compiled
    """Eigenvalue clipping of one symmetric 3x3 block (in place) unless it is already
    positive definite (Sylvester's criterion)."""
    m1 = m[0, 0]
    m2 = m1 * m[1, 1] - m[0, 1] * m[0, 1]
    det = (
        m[0, 0] * (m[1, 1] * m[2, 2] - m[1, 2] * m[2, 1])
        - m[0, 1] * (m[1, 0] * m[2, 2] - m[1, 2] * m[2, 0])
        + m[0, 2] * (m[1, 0] * m[2, 1] - m[1, 1] * m[2, 0])
    )
    if m1 >= floor and m2 >= floor * floor and det >= floor**3:
        return
    lam, vec = np.linalg.eigh(m)
    for i in range(3):
        for j in range(3):
            acc = 0.0
            for e in range(3):
                acc += vec[i, e] * max(lam[e], floor) * vec[j, e]
            m[i, j] = acc


@njit(cache=True)
def load_sparse(  # pragma: no cover - compiled
    s, u, y, use_y, soft, prob_ref, prob_target, prob_uref, w, peds, active, cbf, lat,
    lims, coef4, margin, floor, p_cost, p_pos, a_pos, r_cbf0, r_input0, r_lat0, lat_pos,
    px, ax, qv, lo, hi,
):  # fmt: skip
    """The delta QP at the rollout (s, u): A's variable entries, P (Lagrangian Hessian from
    the duals y, convexified per stage), q, l, u, written in place (see SparseQp for the
    layout).  The step map has no lateral drift here (MpcConfig refuses the sparse form with
    lateral motion; its v_lat inputs are held at zero by their rows)."""
    n = u.shape[0]
    k = active.shape[0]
    a, b = coef4[0], coef4[1]
    rad, gam, rho1, rho2 = cbf
    cth, sth, xs = step_terms(s, u, a, b)
    dist, nx, ny, g, soft_rows, s_bar = cbf_geometry(s, peds, active, rad, gam, margin, soft)

    # ---- A: variable entries in the order of SparseQp's pattern
    m = 0
    av = np.empty(a_pos.shape[0])
    for q in range(1, n):
        av[m] = sth[q] * xs[q]
        av[m + 1] = -a * cth[q]
        av[m + 2] = -cth[q] * xs[q]
        av[m + 3] = -a * sth[q]
        m += 4
    for q in range(n):
        av[m] = -b * cth[q]
        av[m + 1] = -b * sth[q]
        m += 2
    for q in range(n):
        for j in range(k):
            av[m] = nx[q + 1, j] * active[j] / rad
            av[m + 1] = ny[q + 1, j] * active[j] / rad
            m += 2
    for q in range(1, n):
        for j in range(k):
            av[m] = -(1.0 - gam) * nx[q, j] * active[j] / rad
            av[m + 1] = -(1.0 - gam) * ny[q, j] * active[j] / rad
            m += 2
    for i in range(av.shape[0]):
        ax[a_pos[i]] = av[i]

    # ---- P: cost parts, plus the Lagrangian's curvature from the duals, per stage clipped
    pv = p_cost.copy()
    if use_y:
        blk = np.empty((3, 3))
        for q in range(1, n):  # (theta_q, xdot_q, u_f,q) block of stage q
            yx, yy = y[4 * q], y[4 * q + 1]
            base = 9 * (q - 1)
            blk[0, 0] = p_cost[base + 3] + (yx * cth[q] + yy * sth[q]) * xs[q]
            blk[0, 1] = a * (yx * sth[q] - yy * cth[q])
            blk[0, 2] = b * (yx * sth[q] - yy * cth[q])
            blk[1, 1] = p_cost[base + 6]
            blk[1, 2] = 0.0
            blk[2, 2] = p_cost[base + 8]
            blk[1, 0], blk[2, 0], blk[2, 1] = blk[0, 1], blk[0, 2], blk[1, 2]
            clip3(blk, floor)
            pv[base + 3] = blk[0, 0]
            pv[base + 4] = blk[0, 1]
            pv[base + 5] = blk[0, 2]
            pv[base + 6] = blk[1, 1]
            pv[base + 7] = blk[1, 2]
            pv[base + 8] = blk[2, 2]
        for q in range(n):  # (x, y) block of S_(q+1)
            hxx, hxy, hyy = 0.0, 0.0, 0.0
            for j in range(k):
                wgt = y[r_cbf0 + q * k + j] * active[j]
                if q + 1 < n:
                    wgt -= (1.0 - gam) * y[r_cbf0 + (q + 1) * k + j] * active[j]
                wgt /= rad * dist[q + 1, j]
                ex, ey = nx[q + 1, j], ny[q + 1, j]
                hxx += wgt * (1.0 - ex * ex)
                hyy += wgt * (1.0 - ey * ey)
                hxy -= wgt * ex * ey
            base = 9 * q
            p00 = p_cost[base] + hxx
            p11 = p_cost[base + 2] + hyy
            mid = 0.5 * (p00 + p11)
            rr = math.hypot(0.5 * (p00 - p11), hxy)
            if mid - rr < floor:
                phi = 0.5 * math.atan2(2.0 * hxy, p00 - p11)
                cs, sn = math.cos(phi), math.sin(phi)
                l1, l2 = max(mid + rr, floor), max(mid - rr, floor)
                p00 = l1 * cs * cs + l2 * sn * sn
                p11 = l1 * sn * sn + l2 * cs * cs
                hxy = (l1 - l2) * cs * sn
            pv[base] = p00
            pv[base + 1] = hxy
            pv[base + 2] = p11
    for i in range(pv.shape[0]):
        px[p_pos[i]] = pv[i]

    # ---- q: objective gradient at the nominal point; exact penalty on soft rows
    for q in range(n):
        for i in range(4):
            qv[4 * q + i] = 2.0 * w[i] * (s[q + 1, i] - prob_ref[q, i])
        for i in range(3):
            qv[4 * n + 3 * q + i] = 2.0 * w[8 + i] * (u[q, i] - prob_uref[q, i])
    for i in range(4):
        qv[4 * (n - 1) + i] += 2.0 * w[4 + i] * (s[n, i] - prob_target[i])
    for q in range(n):
        for j in range(k):
            qv[7 * n + q * k + j] = rho1 + rho2 * s_bar[q, j] if soft_rows[q, j] else 0.0

    write_bounds(s, u, g, soft_rows, s_bar, active, lims, coef4, margin, 4 * n, lo, hi)
    write_lateral_rows(s, u, lat, r_input0, r_lat0, lat_pos, ax, lo, hi)
    write_lag_rows(lat, s, u.shape[0], active.shape[0], r_input0, lo, hi)
