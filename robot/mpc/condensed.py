"""The condensed QP form (the default): the states eliminated, a dense QP in the inputs.

The states are functions of the inputs, and the variables are the end-of-step velocities,
heading changes and lateral velocities w = (xdot_(q+1), u_dth,q, v_lat,q), du = T dw (the LIP
is unstable, so a QP in the foot placements would be scaled 1 : 1e6).  Only P, q, the bounds,
the CBF rows and the lateral rows' speed entries change between linearisations; the velocity
and CoM rows are linear in u_f.  A QP whose CBF rows are all hard
goes to a second, slack-free solver (2N variables instead of (2 + k)N, no slack rows: each
ADMM iteration and each refactorisation is cheaper; docs/mpc.md); its answer is given back in
the full QP's variables and rows.

Example:
    >>> import numpy as np
    >>> from robot.lip import LipState, rollout
    >>> from robot.mpc import MpcConfig, build_problem
    >>> cfg = MpcConfig()
    >>> path = np.column_stack([0.2 * np.arange(1, 9), np.zeros(8)])
    >>> peds = np.array([[1.0, 0.5, 0.0, 0.0]])
    >>> prob = build_problem(LipState(0, 0, 0, 0.5), path, path[-1], peds, cfg)
    >>> qp = CondensedQp(cfg)
    >>> u = prob.u_ref  # (8, 3): no lateral motion, and none already commanded
    >>> qp.set_up(prob.kernel_arrays, rollout(prob.s0, u), u)
    >>> qp.load(prob.kernel_arrays, rollout(prob.s0, u), u, None, False)
    >>> qp.solve(None).usable
    True
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from robot.limits import DEFAULT_LIMITS, LocomotionLimits
from robot.lip import step_coefficients
from robot.mpc import qp_daqp
from robot.mpc.condensed_daqp import load_solve_daqp
from robot.mpc.condensed_kernel import gather_slack_free, load_condensed
from robot.mpc.config import MpcConfig
from robot.mpc.layout import NU, CondensedLayout, as_block, csc_positions, with_fixed_variable
from robot.mpc.linearisation import relax_missed_bounds
from robot.mpc.problem import KernelArrays, kernel_limits
from robot.mpc.qp import QP_INF, QpBackend, QpBuffers, QpSolution, QpStatus, make_qp_backend
from robot.mpc.rate_rows import N_RATE_ROWS, has_rate_rows, rate_row_entries, write_rate_bounds
from robot.mpc.turn_rows import turn_planes, turn_row_entries, write_turn_bounds


@dataclass
class SlackFreeQp(QpBuffers):
    """Patterns, index maps and buffers of the slack-free condensed QP.

    One fixed variable d (P = 1, q = 1, row 0 <= d <= 0) is added: its row is always
    active, because OSQP's polishing prints a line to stdout when it finds no active row."""

    nu: int  # input variables (the fixed variable is number nu)
    keep: np.ndarray  # rows of the full QP it keeps (all but the slack bounds)
    P: sp.csc_matrix  # noqa: N815
    p_map: np.ndarray  # P.data[i] = full P.data[p_map[i]] (all but the last)
    A: sp.csc_matrix  # noqa: N815
    a_map: np.ndarray
    p_values: np.ndarray
    a_values: np.ndarray
    q: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    zero_x: np.ndarray  # zero primal warm start
    y: np.ndarray  # dual warm start buffer (the fixed variable's multiplier last)
    slack_block: slice  # the full QP's slack-bound rows and CBF rows (each one block)
    cbf_block: slice
    backend: QpBackend | None = None

    @classmethod
    def of(cls, full: CondensedQp) -> SlackFreeQp:
        lay = full.layout
        nu = NU * lay.horizon
        keep = np.setdiff1d(np.arange(lay.n_rows), lay.slack_rows.ravel())
        p_pat, p_map = with_fixed_variable(full.P, np.arange(nu), np.arange(nu))
        a_pat, a_map = with_fixed_variable(full.A, keep, np.arange(nu))
        y = np.zeros(keep.size + 1)
        y[-1] = -1.0  # the fixed variable's multiplier: -q
        return cls(
            nu=nu, keep=keep, P=p_pat, p_map=p_map, A=a_pat, a_map=a_map,
            p_values=np.ones(p_pat.nnz), a_values=np.ones(a_pat.nnz), q=np.ones(nu + 1),
            lo=np.zeros(keep.size + 1), hi=np.zeros(keep.size + 1), zero_x=np.zeros(nu + 1),
            y=y, slack_block=as_block(lay.slack_rows), cbf_block=as_block(lay.cbf_rows),
        )  # fmt: skip

    def gather(self, full: CondensedQp) -> None:
        """This QP's data from the full condensed QP written last."""
        gather_slack_free(full.p_values, full.a_values, full.q, full.lo, full.hi, self.p_map,
                          self.a_map, self.keep, self.p_values, self.a_values, self.q, self.lo,
                          self.hi)  # fmt: skip


class CondensedQp(QpBuffers):
    """Patterns, value buffers and the solvers of the condensed delta QP."""

    def __init__(self, config: MpcConfig, limits: LocomotionLimits = DEFAULT_LIMITS) -> None:
        self.config = config
        # a region's coupled speed-turn bound: rows of their own (robot/mpc/turn_rows.py)
        self.turn_planes, _top = turn_planes(limits)
        # a region's change bounds: rows of their own (robot/mpc/rate_rows.py)
        self.n_rate = N_RATE_ROWS if has_rate_rows(limits) else 0
        self.layout = lay = CondensedLayout(
            config.horizon, config.n_pedestrians, len(self.turn_planes), self.n_rate
        )
        n, k = lay.horizon, lay.n_pedestrians
        u_var, e_var = lay.input_vars, lay.slack_vars
        coef = step_coefficients(limits)
        self.bounds, self.coef4 = kernel_limits(limits, coef)
        # d xdot_m / d u_f,i = d c^(m-1-i) (i < m); d dx_m / d u_f,i (dx_m = a xdot_m + b u_f,m)
        lag = np.subtract.outer(np.arange(n + 1), np.arange(n))
        self.dxd = np.where(lag >= 1, coef.d * coef.c ** np.clip(lag - 1, 0, None), 0.0)
        self.dmat = coef.a * self.dxd[:n] + coef.b * np.eye(n)
        nu = NU * n
        # du = T dw, w = (xdot_(q+1), u_dth,q): u_f,q = (xdot_(q+1) - c xdot_q) / d
        tm = np.eye(nu)
        for q in range(n):
            tm[NU * q, NU * q] = 1.0 / coef.d
            if q >= 1:
                tm[NU * q, NU * (q - 1)] = -coef.c / coef.d
        self.tmat = tm
        # T column by column: at most two non-zeros (row index, value), for the kernel
        self.t_index = np.zeros((nu, 2), dtype=np.int64)
        self.t_value = np.zeros((nu, 2))
        for col in range(nu):
            nz = np.flatnonzero(tm[:, col])
            self.t_index[col, : nz.size] = nz
            self.t_value[col, : nz.size] = tm[nz, col]
        pr, pc = np.triu_indices(nu)
        pr = np.r_[pr, e_var.ravel()]
        pc = np.r_[pc, e_var.ravel()]
        self.P, self.p_pos = csc_positions(pr, pc, (lay.n_vars, lay.n_vars))
        ar, ac, av = [], [], []
        cd, c2 = coef.c / coef.d, coef.a + coef.c * coef.c / coef.d
        for q in range(n):
            ar += [lay.velocity_rows[q], lay.input_rows[q, 0], lay.input_rows[q, 1],
                   lay.input_rows[q, 2], lay.com_rows[q], lay.lateral_rows[q, 0],
                   lay.lateral_rows[q, 1]]  # fmt: skip
            ac += [u_var[q, 0], u_var[q, 0], u_var[q, 1], u_var[q, 2], u_var[q, 0], u_var[q, 2],
                   u_var[q, 2]]  # fmt: skip
            av += [1.0, 1.0 / coef.d, 1.0, 1.0, -cd, 1.0, -1.0]
            if q >= 1:  # u_f,q and the CoM offset a xdot_q - c u_f,q also depend on xdot_q
                ar += [lay.input_rows[q, 0], lay.com_rows[q]]
                ac += [u_var[q - 1, 0], u_var[q - 1, 0]]
                av += [-cd, c2]
        ar += list(lay.slack_rows.ravel()) + list(lay.cbf_rows.ravel())
        ac += list(e_var.ravel()) + list(e_var.ravel())
        av += [1.0] * (2 * k * n)
        var_r, var_c = [], []
        for q in range(n):
            for j in range(k):
                var_r += [lay.cbf_rows[q, j]] * (NU * q + NU)
                var_c += list(range(NU * q + NU))
        n_cbf = len(var_r)
        # the lateral rows' speed entries (stage q >= 1: xdot_q, the variable of stage q - 1)
        for q in range(1, n):
            var_r += [lay.lateral_rows[q, 0], lay.lateral_rows[q, 1]]
            var_c += [u_var[q - 1, 0], u_var[q - 1, 0]]
        tr, tc, tv = turn_row_entries(self.turn_planes, lay.turn_rows, u_var[:, 0], u_var[:, 1])
        ar, ac, av = ar + tr, ac + tc, av + tv
        rate_r, rate_c, rate_at = [], [], np.zeros((n, 0), dtype=np.int64)
        if self.n_rate:  # constant entries, then the speed entries (written per load)
            rr, rc, rv, rate_r, rate_c, rate_at = rate_row_entries(
                lay.rate_rows, u_var[:, 1], u_var[:, 2], np.r_[-1, u_var[:, 0]]
            )
            ar, ac, av = ar + rr, ac + rc, av + rv
        rows = np.array(ar + var_r + rate_r, dtype=int)
        cols = np.array(ac + var_c + rate_c, dtype=int)
        self.A, pos = csc_positions(rows, cols, (lay.n_rows, lay.n_vars))
        self.a_var_pos = pos[len(ar) : len(ar) + n_cbf]
        self.a_lat_pos = pos[len(ar) + n_cbf : len(ar) + len(var_r)]
        rate_pos = pos[len(ar) + len(var_r) :]
        self.a_rate_pos = np.where(rate_at >= 0, rate_pos[np.maximum(rate_at, 0)], -1)
        self.a_values = np.zeros(self.A.nnz)
        self.a_values[pos[: len(ar)]] = av
        self.p_values = np.zeros(self.P.nnz)
        self.q = np.zeros(lay.n_vars)
        self.lo = np.zeros(lay.n_rows)
        self.hi = np.zeros(lay.n_rows)
        self.hi[lay.cbf_rows.ravel()] = QP_INF
        self._zero_x = np.zeros(lay.n_vars)
        self._zero_y = np.zeros(lay.n_rows)
        self.shifted_rows = lay.shifted_rows()
        self.slack_free = SlackFreeQp.of(self) if k else None
        self.backend: QpBackend | None = None
        self._linear_rows = np.r_[lay.velocity_rows, lay.input_rows.ravel(), lay.com_rows,
                                  lay.lateral_rows.ravel()]  # fmt: skip
        self._turn_rows = np.ascontiguousarray(lay.turn_rows)
        self._rate_rows = np.ascontiguousarray(lay.rate_rows)
        self._relax = False  # relax_missed_bounds, for an exact back end
        self._no_rows = np.zeros(0, dtype=np.int64)
        # the Lagrangian's Hessian in w before the clip, of the QP loaded last, and whether
        # it is known to have every eigenvalue above condensed_floor (no clip was needed)
        self.h_raw = np.zeros((nu, nu))
        self.convex = False

    def load(
        self, arrays: KernelArrays, s: np.ndarray, u: np.ndarray, y: np.ndarray | None,
        soft: bool,
    ) -> None:  # fmt: skip
        """The condensed QP at the rollout (s, u), written in place (see SparseQp.load); for
        an exact back end the linear bounds the rollout misses are relaxed to it
        (linearisation.relax_missed_bounds)."""
        lay, cfg = self.layout, self.config
        use_y = y is not None
        self.convex = load_condensed(
            np.ascontiguousarray(s), np.ascontiguousarray(u),
            y if use_y else self._zero_y, use_y, soft, *arrays,
            self.bounds, self.coef4, cfg.cbf_margin, cfg.cbf_soft_below,
            cfg.condensed_floor, self.dmat, self.dxd, self.t_index, self.t_value,
            float(cfg.slack_l2),
            self.p_pos, self.a_var_pos,
            int(lay.cbf_rows[0, 0]) if lay.n_pedestrians else lay.n_rows,
            int(lay.input_rows[0, 0]), int(lay.lateral_rows[0, 0]), self.a_lat_pos,
            self.p_values, self.a_values, self.q, self.lo, self.hi, self.h_raw,
        )  # fmt: skip
        if self.turn_planes.size:
            write_turn_bounds(s, u, self.turn_planes, self._turn_rows, self.lo, self.hi)
        if self.n_rate:
            write_rate_bounds(s, u, arrays.lateral, self._rate_rows, self.a_rate_pos,
                              self.a_values, self.lo, self.hi)  # fmt: skip
        if self._relax:
            relax_missed_bounds(self.lo, self.hi, self._linear_rows)

    def set_up(self, arrays: KernelArrays, s: np.ndarray, u: np.ndarray) -> None:
        """Load the QP at (s, u) with hard CBF rows and set both solvers up on it."""
        self.load(arrays, s, u, None, False)
        name = self.config.qp_solver
        self.backend = make_qp_backend(name, *self.matrices(), self.config)
        self._relax = bool(getattr(self.backend, "exact", False))
        if self.slack_free is not None and not getattr(self.backend, "drops_fixed_variables",
                                                       False):  # fmt: skip
            h = self.slack_free
            h.gather(self)
            h.backend = make_qp_backend(name, *h.matrices(), self.config)

    def solve(self, y: np.ndarray | None) -> QpSolution:
        """Solve the QP written last, warm-started with the duals ``y`` (zero primal: the QP
        is in delta form).  With every CBF row hard, the slack-free solver answers; its
        solution comes back in the full QP's variables and rows (slacks zero, their
        multipliers those of their CBF rows, negated)."""
        h = self.slack_free
        if h is not None and h.backend is not None and not self.hi[h.slack_block].any():
            h.gather(self)
            if y is not None:
                np.take(y, h.keep, out=h.y[:-1])
            else:
                h.y[:-1] = 0.0
            h.write_to(h.backend)
            h.backend.warm_start(h.zero_x, h.y)
            sol = h.backend.solve()
            dz = np.zeros(self.layout.n_vars)
            dz[: h.nu] = sol.x[: h.nu]
            y_full = np.zeros(self.layout.n_rows)
            y_full[h.keep] = sol.y[:-1]
            y_full[h.slack_block] = -y_full[h.cbf_block]
            return QpSolution(sol.status, sol.iterations, dz, y_full)
        self.write_to(self.backend)
        self.backend.warm_start(self._zero_x, y if y is not None else self._zero_y)
        return self.backend.solve()

    def load_solve(
        self, arrays: KernelArrays, s: np.ndarray, u: np.ndarray, y: np.ndarray | None,
        soft: bool,
    ) -> QpSolution:  # fmt: skip
        """:meth:`load` then :meth:`solve` (warm-started with ``y``): in one compiled call with
        the DAQP back end where its C entry point is usable (robot/mpc/condensed_daqp.py,
        bitwise the same answers)."""
        fused = self.fused_call()
        if fused is None:
            self.load(arrays, s, u, y, soft)
            return self.solve(y)
        head, address, settings, tail = fused
        y_in = y if y is not None else self._zero_y
        self.convex, ok, iters, dz, y_out, model = load_solve_daqp(
            np.ascontiguousarray(s), np.ascontiguousarray(u), y_in, y is not None, soft,
            *arrays, *head, address, settings, *tail,
        )  # fmt: skip
        if not ok:
            return QpSolution(QpStatus.FAILED, int(iters), dz, y_out)
        return QpSolution(QpStatus.SOLVED, int(iters), dz, y_out, model)

    @property
    def zero_duals(self) -> np.ndarray:
        """Zero duals (read-only use): what the fused call takes for "no duals"."""
        return self._zero_y

    def fused_call(self) -> tuple[tuple, int, np.ndarray, tuple] | None:
        """load_solve_daqp's arguments after the problem's kernel arrays (head, DAQP's C entry
        point and settings, tail), or None where the two calls remain (another back end, or
        DAQP's C entry point not usable here)."""
        # (looked up through the module: a test may switch the C path off there)
        if not isinstance(self.backend, qp_daqp.DaqpBackend):
            return None
        c = qp_daqp.c_solver(qp_daqp.ITER_LIMIT)
        if c is None:
            return None
        fused = getattr(self, "_fused", None)
        if fused is None or fused[0] is not self.backend:
            fused = self._fused = (self.backend, *self._fused_arguments())
        return fused[1], c.address, c.settings, fused[2]

    def _fused_arguments(self) -> tuple[tuple, tuple]:
        """load_solve_daqp's arguments that stay the same between calls (this QP's buffers,
        the settings, the back end's buffers), before and after DAQP's C entry point, built
        once per back end."""
        lay, cfg = self.layout, self.config
        head = (
            self.bounds, self.coef4, cfg.cbf_margin, cfg.cbf_soft_below, cfg.condensed_floor,
            self.dmat, self.dxd, self.t_index, self.t_value, float(cfg.slack_l2), self.p_pos,
            self.a_var_pos, int(lay.cbf_rows[0, 0]) if lay.n_pedestrians else lay.n_rows,
            int(lay.input_rows[0, 0]), int(lay.lateral_rows[0, 0]), self.a_lat_pos,
            self.p_values, self.a_values, self.q, self.lo, self.hi, self.h_raw,
            self.turn_planes, self._turn_rows, self._rate_rows, self.a_rate_pos,
            self._linear_rows if self._relax else self._no_rows, *self.backend.dense_buffers(),
        )  # fmt: skip
        return head, tuple(self.backend.answer_buffers())

    def input_step(self, dz: np.ndarray) -> np.ndarray:
        """The inputs' step (N, 3) in a QP answer: du = T dw."""
        return (self.tmat @ dz[: self.tmat.shape[0]]).reshape(-1, NU)

    def set_precise(self, precise: bool) -> None:
        for backend in (self.backend, self.slack_free and self.slack_free.backend):
            if backend is not None:
                backend.set_precise(precise)

    def reset_step_size(self) -> None:
        """(the full QP's solver only: the slack-free one keeps its own)"""
        self.backend.reset_step_size()
