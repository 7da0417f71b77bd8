"""Reduced-order MPC step planner for Digit: LIP step map, discrete CBF, OSQP sequential QP.

The middle layer of Shamsah & Zhao (Sec. III-A).  Every walking step (0.4 s) the planner takes
the robot's LIP state, the social planner's waypoints, the goal and the pedestrians, and plans
``N`` steps of foot placement ``u_f`` and heading change ``u_dth`` (the program is written out
in :mod:`robot.mpc.problem` and docs/mpc.md).  The low level walks the first step with the
commanded end-of-step sagittal velocity ``v_sag_cmd`` and heading change ``dth_cmd``.

Solver: a sequential QP in OSQP.  By default the QP is condensed: the states are functions of
the inputs, and the variables are the end-of-step velocities and heading changes (the LIP is
unstable, so a QP in the foot placements would be scaled 1 : 1e6).  The QP is set up once;
every iteration writes the values of P, q, A, l, u in place (compiled with numba) and
warm-starts primal (zero step) and dual (the last QP's multipliers; shifted by one stage
between calls).  P is the Hessian of the Lagrangian in the inputs (tracking residuals and CBF
duals weighting the positions' second derivatives), made convex by eigenvalue clipping; each
step is accepted by a backtracking line search on the true objective (rollout of the nonlinear
step map, exact penalty on CBF violation), so iterates are dynamically feasible and the linear
bounds hold exactly.  CBF rows are hard except those the current iterate misses, which get
slacks with the exact penalty (every row does once the hard rows are infeasible); a QP whose
rows are all hard goes to a second, slack-free OSQP solver (fewer variables and rows).  The
CBF is non-convex: when a pedestrian starts to bind nearly head-on, when the plan's cost
jumps or when it needs slack, the SQP also starts from turning right and/or left and keeps
the best (a plan that meets the CBF beats a cheaper one with slack).
``MpcConfig(qp_form="sparse")`` keeps states and inputs as variables (per-stage Hessian
blocks).  If OSQP fails the result is a safe-stop plan (decelerate within bounds, no heading
change) with ``status = "safe_stop"``.  No call raises for numerical reasons and no result
holds NaN.  ``MpcConfig(rti=True)``: one QP per call (real-time iteration).

Example:
    >>> import numpy as np
    >>> from robot.lip import LipState, advance
    >>> from robot.mpc import StepPlanner, apply_first_step
    >>> planner = StepPlanner()
    >>> state = LipState(x=0.0, y=0.0, theta=0.0, xdot=0.5)
    >>> path = np.column_stack([0.18 * np.arange(1, 9), np.zeros(8)])
    >>> peds = np.array([[2.5, 0.5, -0.5, 0.0]])          # x, y, vx, vy (world)
    >>> res = planner.solve(state, path, goal_world=np.array([5.0, 0.0]), pedestrians=peds)
    >>> res.status in ("solved", "max_iter")
    True
    >>> bool(res.min_h >= 0.0)
    True
    >>> nxt = apply_first_step(state, res)  # the `lip` backend's step (robot.lip.advance)
    >>> nxt == advance(state, res.u_f[0], res.u_dth[0])
    True
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np
import osqp
import scipy.sparse as sp
from numba import njit

from robot.limits import DEFAULT_LIMITS, LocomotionLimits
from robot.lip import LipState, rollout, wrap_angle
from robot.mpc.problem import (
    NU,
    NX,
    MpcConfig,
    MpcProblem,
    _objective,
    _project_rollout,
    build_problem,
    kernel_limits,
    problem_kernel_args,
    project_inputs,
)

__all__ = ["MpcConfig", "MpcResult", "StepPlanner", "apply_first_step", "safe_stop_inputs"]

_OSQP_SOLVED = (osqp.SolverStatus.OSQP_SOLVED, osqp.SolverStatus.OSQP_SOLVED_INACCURATE)
# statuses whose primal iterate is used as a search direction (the line search on the true
# objective decides whether it helps); anything else is a failed QP
_OSQP_USABLE = (
    osqp.SolverStatus.OSQP_SOLVED,
    osqp.SolverStatus.OSQP_SOLVED_INACCURATE,
    osqp.SolverStatus.OSQP_MAX_ITER_REACHED,
)


@dataclass
class MpcResult:
    """One plan.  ``states`` (N+1, 4) are S_0..S_N (heading wrapped), ``u_f``/``u_dth`` (N,)."""

    u_f: np.ndarray
    u_dth: np.ndarray
    states: np.ndarray
    v_sag_cmd: float  # commanded sagittal velocity at the end of the next step, m/s
    dth_cmd: float  # commanded heading change for the next step, rad
    status: str  # "solved" | "max_iter" | "slack" | "safe_stop"
    iterations: int  # SQP iterations (QPs solved)
    qp_iterations: int  # OSQP iterations, all QPs together
    solve_time: float  # s, wall time of the call
    min_h: float  # min over q = 1..N and the k pedestrians of h(S_q); inf without pedestrians
    cost: float  # objective of the program (tracking + slack penalty)
    max_slack: float  # largest CBF violation of the plan (0 when the CBF holds)
    pedestrians: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    _g: np.ndarray | None = field(default=None, repr=False, compare=False)  # CBF rows (N, k)

    @property
    def footsteps(self) -> np.ndarray:
        """World positions of the N planned stance feet (N, 2): p_q + [cos, sin](th_q) u_f,q."""
        th = self.states[:-1, 2]
        return self.states[:-1, :2] + self.u_f[:, None] * np.column_stack([np.cos(th), np.sin(th)])


def apply_first_step(
    state: LipState, result: MpcResult, limits: LocomotionLimits = DEFAULT_LIMITS
) -> LipState:
    """The ``lip`` backend's walking step: ``state`` advanced by the plan's first input with
    the LIP step map (robot.lip.advance)."""
    from robot.lip import advance

    return advance(state, float(result.u_f[0]), float(result.u_dth[0]), limits)


def safe_stop_inputs(
    xdot0: float, horizon: int, limits: LocomotionLimits = DEFAULT_LIMITS
) -> np.ndarray:
    """Inputs (N, 2) that bring the sagittal velocity towards zero as fast as the bounds allow,
    with no heading change."""
    from robot.lip import step_coefficients

    coef = step_coefficients(limits)
    u = np.zeros((horizon, NU))
    xdot = float(xdot0)
    for q in range(horizon):
        u[q, 0] = -coef.c * xdot / coef.d  # foot placement that stops the CoM in one step
        u[q:] = project_inputs(xdot, u[q:], limits, coef)
        xdot = coef.c * xdot + coef.d * u[q, 0]
    return u


_INF = 1.0e30  # OSQP's infinity


_OSQP_SIGINT = int(osqp.constant("OSQP_SIGINT"))


class _Qp:
    """Thin access to one set-up OSQP solver: in-place data updates, warm start, solve.

    Goes straight to the compiled solver object when the Python wrapper exposes it (the
    wrapper adds about 10 us of bookkeeping per call), else through the public methods."""

    def __init__(self, solver: osqp.OSQP) -> None:
        self._pub = solver
        raw = getattr(solver, "_solver", None)
        needed = ("update_data_vec", "update_data_mat", "warm_start", "solve", "solution", "info")
        self._raw = raw if raw is not None and all(hasattr(raw, a) for a in needed) else None

    def update(self, q, l, u, px, ax) -> None:  # noqa: E741
        if self._raw is not None:
            self._raw.update_data_vec(q=q, l=l, u=u)
            self._raw.update_data_mat(P_x=px, P_i=None, A_x=ax, A_i=None)
        else:
            self._pub.update(q=q, l=l, u=u, Px=px, Ax=ax)

    def warm_start(self, x: np.ndarray, y: np.ndarray) -> None:
        (self._raw or self._pub).warm_start(x, y)

    def settings(self, **settings: float) -> None:
        self._pub.update_settings(**settings)

    def solve(self) -> tuple[int, int, np.ndarray, np.ndarray]:
        """(status value, ADMM iterations, primal copy, dual copy)."""
        if self._raw is not None:
            self._raw.solve()
            info, sol = self._raw.info, self._raw.solution
            status, iters, x, y = int(info.status_val), int(info.iter), sol.x, sol.y
        else:
            out = self._pub.solve(raise_error=False)
            status, iters, x, y = int(out.info.status_val), int(out.info.iter), out.x, out.y
        # OSQP catches Ctrl-C inside its solve and returns a status instead; give it back to
        # Python, or an interrupted run would record a safe-stop plan as its result.
        if status == _OSQP_SIGINT:
            raise KeyboardInterrupt
        return status, iters, np.array(x), np.array(y)


def _assign_bound_rows(layout: object, n: int, k: int, start: int) -> None:
    """Rows both QP forms share, from ``start``: xdot bounds (N), input bounds (2N), slack
    bounds (kN), CoM offset (N), CBF (kN); sets ``nrow``."""
    r = start
    layout.r_v = np.arange(r, r + n)
    r += n
    layout.r_u = np.arange(r, r + NU * n).reshape(n, NU)
    r += NU * n
    layout.r_e = np.arange(r, r + k * n).reshape(n, k)
    r += k * n
    layout.r_com = np.arange(r, r + n)
    r += n
    layout.r_cbf = np.arange(r, r + k * n).reshape(n, k)
    layout.nrow = r + k * n


class _Layout:
    """Variable and constraint indices of the QP in delta form.

    Variables: dS_1..dS_N (4N), du_0..du_(N-1) (2N), slacks (kN).
    Rows: dynamics (4N), xdot bounds (N), input bounds (2N), slack bounds (kN),
    CoM offset (N), CBF (kN).
    """

    def __init__(self, n: int, k: int):
        self.n, self.k = n, k
        self.iS = np.arange(NX * n).reshape(n, NX)  # row q-1 <-> S_q
        self.iU = NX * n + np.arange(NU * n).reshape(n, NU)
        self.iE = (NX + NU) * n + np.arange(k * n).reshape(n, k)
        self.nvar = (NX + NU + k) * n
        self.r_dyn = np.arange(NX * n).reshape(n, NX)
        _assign_bound_rows(self, n, k, start=NX * n)


class _CondensedLayout:
    """Variable and constraint indices of the condensed QP (the states eliminated).

    Variables: du_0..du_(N-1) (2N), slacks (kN).
    Rows: xdot bounds (N), input bounds (2N), slack bounds (kN), CoM offset (N), CBF (kN).
    """

    def __init__(self, n: int, k: int):
        self.n, self.k = n, k
        self.iU = np.arange(NU * n).reshape(n, NU)
        self.iE = NU * n + np.arange(k * n).reshape(n, k)
        self.nvar = (NU + k) * n
        self.r_dyn = np.zeros((n, 0), dtype=int)
        _assign_bound_rows(self, n, k, start=0)


@dataclass
class _HardLayout:
    """Patterns, index maps and buffers of the slack-free condensed QP (see _build_hard)."""

    nu: int  # input variables (the fixed variable is number nu)
    keep: np.ndarray  # rows of the full QP it keeps (all but the slack bounds)
    e_rows: np.ndarray  # the full QP's slack-bound rows
    cbf_rows: np.ndarray  # the full QP's CBF rows
    P: sp.csc_matrix  # noqa: N815
    p_map: np.ndarray  # P.data[i] = full P.data[p_map[i]] (all but the last)
    A: sp.csc_matrix  # noqa: N815
    a_map: np.ndarray
    px: np.ndarray
    ax: np.ndarray
    q: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    z0: np.ndarray  # zero primal warm start
    y: np.ndarray  # dual warm start buffer (the fixed variable's multiplier last)
    e_block: slice  # e_rows and cbf_rows as slices (each is one block of rows)
    cbf_block: slice


def _with_fixed_variable(m: sp.csc_matrix, rows: np.ndarray, cols: np.ndarray):
    """The CSC pattern of [[m[rows][:, cols], 0], [0, 1]] (values zero) and, for each of its
    entries but the last (the 1), the index of that entry in m.data."""
    ids = m.copy()
    ids.data = np.arange(1, m.nnz + 1, dtype=float)
    block = sp.block_diag([ids[rows][:, cols], sp.csc_matrix([[-1.0]])], format="csc")
    block.sort_indices()
    if block.data[-1] != -1.0:
        raise AssertionError("the fixed variable's entry must end the CSC data")
    where = block.data[:-1].astype(np.int64) - 1
    block.data[:] = 0.0
    return block, where


def _as_block(rows: np.ndarray) -> slice:
    """Consecutive row indices as a slice (views instead of fancy-index copies)."""
    flat = rows.ravel()
    if flat.size and not np.array_equal(flat, np.arange(flat[0], flat[0] + flat.size)):
        raise AssertionError("the rows must be consecutive")
    return slice(int(flat[0]), int(flat[0]) + flat.size) if flat.size else slice(0)


def _csc_positions(rows: np.ndarray, cols: np.ndarray, shape: tuple[int, int]):
    """A CSC pattern and, for each (row, col) entry in the given order, its index in .data."""
    ids = np.arange(1, rows.size + 1, dtype=float)
    m = sp.csc_matrix((ids, (rows, cols)), shape=shape)
    m.sort_indices()
    if m.nnz != rows.size:
        raise AssertionError("duplicate entries in the QP pattern")
    pos = np.empty(rows.size, dtype=np.int64)
    pos[m.data.astype(np.int64) - 1] = np.arange(m.nnz)
    return m, pos


class StepPlanner:
    """OSQP sequential-QP step planner (see the module docstring for an example).

    Args:
        config: weights and solver settings (:class:`MpcConfig`); ``config.rti`` selects the
            real-time-iteration mode (one QP per call).
        limits: Digit's envelope; every bound of the program comes from it.
    """

    def __init__(
        self, config: MpcConfig | None = None, limits: LocomotionLimits = DEFAULT_LIMITS
    ) -> None:
        self.config = config if config is not None else MpcConfig()
        self.limits = limits
        n, k = self.config.horizon, self.config.n_pedestrians
        if n < 2 or k < 0:
            raise ValueError(
                f"MpcConfig: horizon must be >= 2 and n_pedestrians >= 0 (got {n}, {k})"
            )
        self._lay = _Layout(n, k)
        self._build_patterns()
        lay = self._clay if self.config.qp_form == "condensed" else self._lay
        shift = np.arange(lay.nrow)
        for rows in (lay.r_dyn, lay.r_v, lay.r_u, lay.r_e, lay.r_com, lay.r_cbf):
            r = rows.reshape(lay.n, -1)
            shift[r[:-1].ravel()] = r[1:].ravel()
        self._dual_shift = shift
        self.reset()

    # ------------------------------------------------------------------ set-up (once)
    def _build_patterns(self) -> None:
        lay, n, k = self._lay, self._lay.n, self._lay.k
        iS, iU, iE = lay.iS, lay.iU, lay.iE
        from robot.lip import step_coefficients

        coef = step_coefficients(self.limits)
        self._coef = coef

        # P (upper triangle): per stage q = 1..N the (x, y) block, the (th, xdot, u_f,q) block
        # (Lagrangian of the step map), u_dth diagonal; u_f,0 diagonal; slack diagonal.
        pr, pc = [], []
        for q in range(1, n + 1):
            x, y, th, v = iS[q - 1]
            pr += [x, x, y]
            pc += [x, y, y]
            if q < n:
                blk = [th, v, iU[q, 0]]
                for i in range(3):
                    for j in range(i, 3):
                        pr.append(blk[i])
                        pc.append(blk[j])
            else:
                pr += [th, v]
                pc += [th, v]
        pr += [iU[0, 0]]
        pc += [iU[0, 0]]
        pr += list(iU[:, 1])
        pc += list(iU[:, 1])
        pr += list(iE.ravel())
        pc += list(iE.ravel())
        self._P, self._P_pos = _csc_positions(np.array(pr), np.array(pc), (lay.nvar, lay.nvar))

        # A: constant entries, then the variable ones in a fixed order
        ar, ac, av = [], [], []
        var_r, var_c = [], []
        for q in range(n):
            rx, ry, rt, rv = lay.r_dyn[q]
            nxt = iS[q]
            for i, row in enumerate((rx, ry, rt, rv)):
                ar.append(row)
                ac.append(nxt[i])
                av.append(1.0)
            if q >= 1:
                cur = iS[q - 1]
                ar += [rx, ry, rt, rv]
                ac += [cur[0], cur[1], cur[2], cur[3]]
                av += [-1.0, -1.0, -1.0, -coef.c]
            ar += [rt, rv]
            ac += [iU[q, 1], iU[q, 0]]
            av += [-1.0, -coef.d]
        ar += list(lay.r_v)
        ac += list(iS[:, 3])
        av += [1.0] * n
        ar += list(lay.r_u.ravel())
        ac += list(iU.ravel())
        av += [1.0] * (NU * n)
        ar += list(lay.r_e.ravel())
        ac += list(iE.ravel())
        av += [1.0] * (k * n)
        for q in range(n):
            ar.append(lay.r_com[q])
            ac.append(iU[q, 0])
            av.append(-coef.c)
            if q >= 1:
                ar.append(lay.r_com[q])
                ac.append(iS[q - 1, 3])
                av.append(coef.a)
        for q in range(n):
            for j in range(k):
                ar.append(lay.r_cbf[q, j])
                ac.append(iE[q, j])
                av.append(1.0)
        # variable entries: dynamics of x_g, y_g (q >= 1: th, xdot, u_f; q = 0: u_f)
        for q in range(n):
            rx, ry = lay.r_dyn[q, 0], lay.r_dyn[q, 1]
            if q >= 1:
                th, v = iS[q - 1, 2], iS[q - 1, 3]
                var_r += [rx, rx, ry, ry]
                var_c += [th, v, th, v]
        for q in range(n):
            rx, ry = lay.r_dyn[q, 0], lay.r_dyn[q, 1]
            var_r += [rx, ry]
            var_c += [iU[q, 0], iU[q, 0]]
        # CBF: gradient of h at S_(q+1) (x, y), and of -(1-gamma) h at S_q for q >= 1
        for q in range(n):
            for j in range(k):
                var_r += [lay.r_cbf[q, j]] * 2
                var_c += [iS[q, 0], iS[q, 1]]
        for q in range(1, n):
            for j in range(k):
                var_r += [lay.r_cbf[q, j]] * 2
                var_c += [iS[q - 1, 0], iS[q - 1, 1]]
        rows = np.array(ar + var_r)
        cols = np.array(ac + var_c)
        self._A, pos = _csc_positions(rows, cols, (lay.nrow, lay.nvar))
        self._A_const_pos = pos[: len(ar)]
        self._A_const_val = np.array(av)
        self._A_var_pos = pos[len(ar) :]
        self._Ax = np.zeros(self._A.nnz)
        self._Ax[self._A_const_pos] = self._A_const_val
        self._A_var = np.zeros(len(var_r))
        self._Px = np.zeros(self._P.nnz)

        # P values in pattern order: per stage q < N (xx, xy, yy, 6 of the (th, xdot, u_f)
        # block), stage N (xx, xy, yy, th, xdot), u_f,0, u_dth, slacks.  Cost parts are fixed.
        cfg = self.config
        w1 = 2.0 * np.asarray(cfg.running_weights, dtype=float)
        w2 = 2.0 * np.asarray(cfg.terminal_weights, dtype=float)
        r = 2.0 * np.asarray(cfg.input_weights, dtype=float)
        base = 9 * np.arange(n - 1)
        self._pp_xx = np.r_[base, 9 * (n - 1)]
        self._pp_xy = self._pp_xx + 1
        self._pp_yy = self._pp_xx + 2
        self._pp_h3 = (base[:, None] + 3 + np.arange(6)).ravel()
        self._iu3 = np.triu_indices(3)
        self._hp_cost = np.zeros((n, 2, 2))
        self._hp_cost[:, 0, 0], self._hp_cost[:, 1, 1] = w1[0], w1[1]
        self._hp_cost[-1, 0, 0] += w2[0]
        self._hp_cost[-1, 1, 1] += w2[1]
        self._h3_cost = np.zeros((n - 1, 3, 3))
        self._h3_cost[:, 0, 0], self._h3_cost[:, 1, 1], self._h3_cost[:, 2, 2] = w1[2], w1[3], r[0]
        cost = np.zeros(len(self._P_pos))
        cost[self._pp_xx] = self._hp_cost[:, 0, 0]
        cost[self._pp_yy] = self._hp_cost[:, 1, 1]
        cost[self._pp_h3] = self._h3_cost[:, self._iu3[0], self._iu3[1]].ravel()
        tail = 9 * (n - 1) + 3
        cost[tail : tail + 2] = [w1[2] + w2[2], w1[3] + w2[3]]
        cost[tail + 2] = r[0]  # u_f,0
        cost[tail + 3 : tail + 3 + n] = r[1]  # u_dth
        cost[tail + 3 + n :] = cfg.slack_l2
        self._pp_slack = np.arange(tail + 3 + n, len(cost))
        self._P_stage_cost = cost
        self._P_stage = cost.copy()

        # bounds, rewritten in place at every linearisation (dynamics rows stay 0 = 0)
        self._l = np.zeros(lay.nrow)
        self._u = np.zeros(lay.nrow)
        self._slices = {
            name: slice(int(rows.min()), int(rows.max()) + 1) if rows.size else slice(0, 0)
            for name, rows in (
                ("v", lay.r_v),
                ("u", lay.r_u),
                ("e", lay.r_e),
                ("com", lay.r_com),
                ("cbf", lay.r_cbf),
            )
        }
        self._u[self._slices["cbf"]] = _INF
        self._q = np.zeros(lay.nvar)
        self._zeros_g = np.zeros((n, k))
        self._zeros_z = np.zeros(lay.nvar)
        self._zeros_y = np.zeros(lay.nrow)
        # xdot_(q+1) = c^(q+1) xdot_0 + sum_i c^(q-i) d u_f,i
        self._cpow = coef.c ** np.arange(1, n + 1)
        lag = np.subtract.outer(np.arange(n), np.arange(n))
        self._Lv = np.where(lag >= 0, coef.d * coef.c ** np.clip(lag, 0, None), 0.0)
        self._lims, self._coef4 = kernel_limits(self.limits, coef)
        self._kargs_for: MpcProblem | None = None
        self._kargs_val: tuple = ()
        self._build_condensed()

    def _build_condensed(self) -> None:
        """Patterns and constant values of the condensed QP (states eliminated): the velocity
        and CoM rows are linear in u_f, so only P, q, the bounds and the CBF rows change."""
        lay = _CondensedLayout(self._lay.n, self._lay.k)
        self._clay = lay
        n, k, coef = lay.n, lay.k, self._coef
        iU, iE = lay.iU, lay.iE
        # d xdot_m / d u_f,i = d c^(m-1-i) (i < m); d dx_m / d u_f,i (dx_m = a xdot_m + b u_f,m)
        lag = np.subtract.outer(np.arange(n + 1), np.arange(n))
        dxd = np.where(lag >= 1, coef.d * coef.c ** np.clip(lag - 1, 0, None), 0.0)
        dmat = coef.a * dxd[:n] + coef.b * np.eye(n)
        self._c_dxd, self._c_dmat = dxd, dmat
        nu = NU * n
        # du = T dw, w = (xdot_(q+1), u_dth,q): u_f,q = (xdot_(q+1) - c xdot_q) / d
        tm = np.eye(nu)
        for q in range(n):
            tm[2 * q, 2 * q] = 1.0 / coef.d
            if q >= 1:
                tm[2 * q, 2 * q - 2] = -coef.c / coef.d
        self._c_tmat = tm
        # T column by column: at most two non-zeros (row index, value), for the kernel
        self._c_tidx = np.zeros((nu, 2), dtype=np.int64)
        self._c_tval = np.zeros((nu, 2))
        for col in range(nu):
            nz = np.flatnonzero(tm[:, col])
            self._c_tidx[col, : nz.size] = nz
            self._c_tval[col, : nz.size] = tm[nz, col]
        pr, pc = np.triu_indices(nu)
        pr = np.r_[pr, iE.ravel()]
        pc = np.r_[pc, iE.ravel()]
        self._cP, self._cP_pos = _csc_positions(pr, pc, (lay.nvar, lay.nvar))
        ar, ac, av = [], [], []
        cd, c2 = coef.c / coef.d, coef.a + coef.c * coef.c / coef.d
        for q in range(n):
            ar += [lay.r_v[q], lay.r_u[q, 0], lay.r_u[q, 1], lay.r_com[q]]
            ac += [iU[q, 0], iU[q, 0], iU[q, 1], iU[q, 0]]
            av += [1.0, 1.0 / coef.d, 1.0, -cd]
            if q >= 1:  # u_f,q and the CoM offset a xdot_q - c u_f,q also depend on xdot_q
                ar += [lay.r_u[q, 0], lay.r_com[q]]
                ac += [iU[q - 1, 0], iU[q - 1, 0]]
                av += [-cd, c2]
        ar += list(lay.r_e.ravel()) + list(lay.r_cbf.ravel())
        ac += list(iE.ravel()) + list(iE.ravel())
        av += [1.0] * (2 * k * n)
        var_r, var_c = [], []
        for q in range(n):
            for j in range(k):
                var_r += [lay.r_cbf[q, j]] * (2 * q + 2)
                var_c += list(range(2 * q + 2))
        self._cA, pos = _csc_positions(
            np.array(ar + var_r, dtype=int), np.array(ac + var_c, dtype=int), (lay.nrow, lay.nvar)
        )
        self._cA_var_pos = pos[len(ar) :]
        self._cAx = np.zeros(self._cA.nnz)
        self._cAx[pos[: len(ar)]] = av
        self._cPx = np.zeros(self._cP.nnz)
        self._cq = np.zeros(lay.nvar)
        self._cl = np.zeros(lay.nrow)
        self._cu = np.zeros(lay.nrow)
        self._cu[lay.r_cbf.ravel()] = _INF
        self._c_zeros_z = np.zeros(lay.nvar)
        self._c_zeros_y = np.zeros(lay.nrow)
        if k:
            self._build_hard()

    def _setup_osqp(self) -> None:
        """Set OSQP up once, on a representative linearisation: OSQP equilibrates the data at
        set-up and keeps that scaling for every later in-place update, so dummy values here
        would leave every solve badly scaled."""
        c, lay, lim = self.config, self._lay, self.limits
        n, k = lay.n, lay.k
        from robot.lip import steady_step_length

        v = 0.5 * lim.v_sag_max
        step = float(steady_step_length(v, lim))
        path = np.column_stack([step * np.arange(1, n + 1), np.zeros(n)])
        ang = np.linspace(-0.6, 0.6, max(k, 1))[:k]
        peds = np.column_stack(
            [2.0 + np.cos(ang), 1.2 * np.sin(ang), -0.5 * np.ones(k), np.zeros(k)]
        )
        prob = build_problem(LipState(0.0, 0.0, 0.0, v), path, path[-1], peds, c, lim)
        u = prob.u_ref.copy()
        self._qp = None
        if c.qp_form == "condensed":
            self._load_cqp(prob, rollout(prob.s0, u, lim), u, None, False)
            P, A = self._cP.copy(), self._cA.copy()
            P.data[:], A.data[:] = self._cPx, self._cAx
            q, lo, hi = self._cq, self._cl, self._cu
        else:
            self._load_qp(prob, rollout(prob.s0, u, lim), u, None)
            P, A = self._P.copy(), self._A.copy()
            P.data[:], A.data[:] = self._Px, self._Ax
            q, lo, hi = self._q, self._l, self._u
        self._rho0 = c.osqp_rho
        self._solver = self._new_solver(P, q, A, lo, hi)
        self._qp = _Qp(self._solver)
        self._hard_qp = None
        if c.qp_form == "condensed" and k:
            h = self._hard
            self._fill_hard()
            P, A = h.P.copy(), h.A.copy()
            P.data[:], A.data[:] = h.px, h.ax
            self._hard_qp = _Qp(self._new_solver(P, h.q, A, h.lo, h.hi))

    def _new_solver(self, P, q, A, lo, hi) -> osqp.OSQP:  # noqa: N803
        c = self.config
        solver = osqp.OSQP()
        solver.setup(
            P,
            q,
            A,
            lo,
            hi,
            verbose=False,
            polishing=c.osqp_polish,
            eps_abs=c.osqp_eps,
            eps_rel=c.osqp_eps,
            max_iter=c.osqp_max_iter,
            check_termination=c.osqp_check_termination,
            scaling=c.osqp_scaling,
            adaptive_rho_interval=c.osqp_adaptive_rho_interval,
            warm_starting=True,
            rho=self._rho0,
        )
        return solver

    def _build_hard(self) -> None:
        """The condensed QP without slack variables, for the (most) QPs whose CBF rows are all
        hard: 2N variables instead of (2 + k)N, and no slack rows, so each ADMM iteration and
        each refactorisation is cheaper (docs/mpc.md).  Its data are gathered from the full
        QP's.

        One fixed variable d (P = 1, q = 1, row 0 <= d <= 0) is added: its row is always
        active, because OSQP's polishing prints a line to stdout when it finds no active row."""
        lay = self._clay
        nu = NU * lay.n
        keep = np.setdiff1d(np.arange(lay.nrow), lay.r_e.ravel())
        p_pat, p_map = _with_fixed_variable(self._cP, np.arange(nu), np.arange(nu))
        a_pat, a_map = _with_fixed_variable(self._cA, keep, np.arange(nu))
        y = np.zeros(keep.size + 1)
        y[-1] = -1.0  # the fixed variable's multiplier: -q
        self._hard = _HardLayout(
            nu=nu, keep=keep, e_rows=lay.r_e.ravel(), cbf_rows=lay.r_cbf.ravel(),
            P=p_pat, p_map=p_map, A=a_pat, a_map=a_map,
            px=np.ones(p_pat.nnz), ax=np.ones(a_pat.nnz), q=np.ones(nu + 1),
            lo=np.zeros(keep.size + 1), hi=np.zeros(keep.size + 1), z0=np.zeros(nu + 1), y=y,
            e_block=_as_block(lay.r_e), cbf_block=_as_block(lay.r_cbf),
        )  # fmt: skip

    def _fill_hard(self) -> None:
        """The slack-free QP's data from the full condensed QP written last."""
        h = self._hard
        _gather_hard(self._cPx, self._cAx, self._cq, self._cl, self._cu,
                     h.p_map, h.a_map, h.keep, h.px, h.ax, h.q, h.lo, h.hi)  # fmt: skip

    def _set_precision(self, tight: bool) -> None:
        """OSQP's tolerances: the configured ones, or tight (1e-5, 5x the iterations)."""
        c = self.config
        eps = 1.0e-5 if tight else c.osqp_eps
        cap = 5 * c.osqp_max_iter if tight else c.osqp_max_iter
        for qp in (self._qp, self._hard_qp):
            if qp is not None:
                qp.settings(eps_abs=eps, eps_rel=eps, max_iter=cap)

    def _solve_loaded(self, y: np.ndarray | None) -> tuple[int, int, np.ndarray, np.ndarray]:
        """Hand the QP written last to OSQP, warm-started with the duals ``y`` (zero primal:
        the QP is in delta form), and solve it: (status, ADMM iterations, dz, duals).  A
        condensed QP whose CBF rows are all hard goes to the slack-free solver; its answer is
        given back in the full QP's variables and rows (slacks zero, their multipliers those
        of their CBF rows, negated)."""
        if self.config.qp_form == "sparse":
            self._qp.update(self._q, self._l, self._u, self._Px, self._Ax)
            self._qp.warm_start(self._zeros_z, y if y is not None else self._zeros_y)
            return self._qp.solve()
        h = self._hard_qp and self._hard
        if h is not None and not self._cu[h.e_block].any():
            self._fill_hard()
            if y is not None:
                np.take(y, h.keep, out=h.y[:-1])
            else:
                h.y[:-1] = 0.0
            self._hard_qp.update(h.q, h.lo, h.hi, h.px, h.ax)
            self._hard_qp.warm_start(h.z0, h.y)
            status, n_it, x, yh = self._hard_qp.solve()
            dz = np.zeros(self._clay.nvar)
            dz[: h.nu] = x[: h.nu]
            y_full = np.zeros(self._clay.nrow)
            y_full[h.keep] = yh[:-1]
            y_full[h.e_block] = -y_full[h.cbf_block]
            return status, n_it, dz, y_full
        self._qp.update(self._cq, self._cl, self._cu, self._cPx, self._cAx)
        self._qp.warm_start(self._c_zeros_z, y if y is not None else self._c_zeros_y)
        return self._qp.solve()

    # ------------------------------------------------------------------ public API
    def reset(self) -> None:
        """Drop the warm start (a new episode); so
        the same inputs after a reset give bitwise the same plan (OSQP is set up afresh, once
        per episode)."""
        self._u_warm: np.ndarray | None = None
        self._y_warm: np.ndarray | None = None
        self._bound_before: frozenset[int] = frozenset()
        self._steps_bound = 0
        self._cost_before = math.inf
        self._slack_before = False
        self._setup_osqp()

    def solve(
        self,
        state: LipState,
        path_world: np.ndarray,
        goal_world: np.ndarray,
        pedestrians: np.ndarray,
    ) -> MpcResult:
        """Plan N steps from ``state`` along ``path_world`` (M, 2) towards ``goal_world`` (2,)
        among ``pedestrians`` (n, 4) = [x, y, vx, vy] in the world frame."""
        t0 = time.perf_counter()
        try:
            prob = build_problem(
                state, path_world, goal_world, pedestrians, self.config, self.limits
            )
            if not np.all(np.isfinite(prob.s0)):
                raise FloatingPointError("non-finite robot state")
            cold = self._u_warm is None
            fresh = cold or self.config.restarts == "binding"
            # a cold start (first step of an episode) gets twice the iterations: it has no
            # previous plan to start near
            budget = None if (self.config.rti or not cold) else 2 * self.config.max_iter
            res = self._maybe_restart(prob, self._sqp(prob, max_iter=budget), fresh=fresh)
        except (FloatingPointError, ValueError, np.linalg.LinAlgError, ArithmeticError):
            res = self._safe_stop(state, None)
        res.solve_time = time.perf_counter() - t0
        return res

    def plan_problem(self, prob: MpcProblem, inputs0: np.ndarray | None = None) -> MpcResult:
        """Solve a prepared :class:`MpcProblem` (benchmarks and tests); ``inputs0`` (N, 2)
        replaces the warm start as the initial guess (its duals are dropped)."""
        t0 = time.perf_counter()
        if inputs0 is not None:
            u0 = np.asarray(inputs0, dtype=float)
            self._solver.update_settings(rho=self._rho0)  # and OSQP's initial step size
            res = self._sqp(prob, (u0, None))
        else:
            res = self._sqp(prob)
        res = self._maybe_restart(prob, res, fresh=True)
        res.solve_time = time.perf_counter() - t0
        return res

    def _binding(self, prob: MpcProblem, res: MpcResult) -> frozenset[int]:
        """Input indices of the pedestrians whose CBF rows bind (or need slack) in ``res``."""
        if res.status == "safe_stop" or not np.any(prob.active):
            return frozenset()
        g = res._g
        if g is None:
            u = np.column_stack([res.u_f, res.u_dth])
            _, g = self._evaluate(prob, self._rollout(prob.s0, u), u)
        rows = np.min(g, axis=0) < 10.0 * self.config.cbf_margin + 1e-2
        return frozenset(prob.ped_index[rows[: len(prob.ped_index)]].tolist())

    def _nearly_head_on(self, prob: MpcProblem, res: MpcResult, peds: frozenset[int]) -> bool:
        """Whether one of ``peds`` (input indices) lies within the restart bearing of the
        plan's heading where it comes closest: |sin(bearing)| < ``restart_bearing``."""
        g = res._g
        if g is None:
            return True
        states = res.states
        for j, i in enumerate(prob.ped_index):
            if int(i) not in peds:
                continue
            q = int(np.argmin(g[:, j]))
            d = prob.peds[q + 1, j] - states[q + 1, :2]
            dist = float(np.hypot(d[0], d[1]))
            th = states[q + 1, 2]
            lateral = abs(-math.sin(th) * d[0] + math.cos(th) * d[1])
            if lateral < self.config.restart_bearing * max(dist, 1e-9):
                return True
        return False

    def _maybe_restart(self, prob: MpcProblem, res: MpcResult, fresh: bool) -> MpcResult:
        """Restart from turning right / left when a pedestrian starts to bind (a new
        encounter: which side to pass is decided then, later steps keep it by warm start) or
        when the plan needs slack; ``fresh`` treats every binding pedestrian as new."""
        mode = self.config.restarts
        if self.config.rti or mode == "never" or res.status == "safe_stop":
            return res
        mode = "active" if mode == "binding" else mode
        binding = self._binding(prob, res)
        self._steps_bound = self._steps_bound + 1 if binding else 0
        every = self.config.restart_every
        recheck = every > 0 and self._steps_bound > 0 and self._steps_bound % every == 0
        new = binding if (fresh or recheck) else binding - self._bound_before
        # a plan much dearer than the last one: the side chosen earlier may have gone bad
        jump = bool(binding) and res.cost > self.config.restart_jump * self._cost_before
        encounter = bool(new)
        if encounter and self.config.restart_bearing > 0.0:
            # a new pedestrian passed well to one side is passed on that side: the restarts
            # are for the encounters the linearised CBF cannot decide (head-on, or nearly)
            encounter = self._nearly_head_on(prob, res, new)
        encounter = encounter or jump
        wants = (res.status == "slack" and (fresh or not self._slack_before)) or (
            mode == "active" and encounter
        )
        if wants:
            res = self._restart_to_escape(prob, res)
            binding = self._binding(prob, res)
        # (not again right after a step whose plan kept its slack: a pedestrian walking into
        # the robot makes whole runs of steps infeasible, and there every retry fails)
        if (
            res.status == "slack"
            and self.config.slack_retry_penalty > 1.0
            and (fresh or not self._slack_before)
        ):
            res = self._raise_penalty(prob, res)
            binding = self._binding(prob, res)
        self._bound_before = binding
        self._slack_before = res.status == "slack"
        self._cost_before = res.cost
        return res

    def _restart_to_escape(self, prob: MpcProblem, first: MpcResult) -> MpcResult:
        """The CBF is non-convex: head-on, its linearisation sees no gain in turning and the
        SQP can stall on the line with slack.  Restart from turning right, then left, and keep
        the plan with the lowest objective."""
        first_warm = (self._u_warm, self._y_warm)
        n, dth = self._lay.n, self.limits.dth_max
        extra = 0
        side, side_warm = None, None
        half = max(1, n // 2)
        # a first plan that already turns one way over the first half is on that side: only
        # the other side is worth a start (both when it walks (almost) straight on)
        turn = float(np.sum(first.u_dth[:half])) if first.u_dth.size else 0.0
        signs = (-1.0, 1.0)
        if abs(turn) > self.config.restart_side_turn * half * dth:
            signs = (-math.copysign(1.0, turn),)
        for sign in signs:
            u0 = prob.u_ref.copy()
            u0[:half, 1] = sign * dth
            u0[half:, 1] = 0.0
            # a few iterations tell the sides apart; only the cheaper is refined.  Cheaper by
            # the objective (exact penalty included), not feasibility first: after a few
            # iterations the better side can still cut into a disc that refining removes
            res = self._sqp(prob, (u0, None), max_iter=self.config.restart_iter)
            extra += res.iterations
            if side is None or res.cost < side.cost - 1e-9:
                side, side_warm = res, (self._u_warm, self._y_warm)
        best, best_warm = first, first_warm
        if side.cost < first.cost - 1e-9 or self._better(side, first):
            side = self._sqp(prob, side_warm)
            extra += side.iterations
            if self._better(side, first):
                best, best_warm = side, (self._u_warm, self._y_warm)
        best.iterations = first.iterations + extra
        self._u_warm, self._y_warm = best_warm
        return best

    def _raise_penalty(self, prob: MpcProblem, first: MpcResult) -> MpcResult:
        """A plan with slack can sit at a local minimum of the exact-penalty objective that a
        larger rho_1 leaves (the classic penalty update of S-l1-QP methods): re-solve from it
        with rho_1 x ``slack_retry_penalty`` and keep the answer, judged on the original
        objective, when it is better (see _better).  Measured: a squeezed robot whose SQP
        ended 0.045 inside a disc at cost 316.4 (IPOPT: feasible, 309.5) reached a feasible
        plan at 309.65 in 5 iterations (docs/mpc.md)."""
        first_warm = (self._u_warm, self._y_warm)
        strict = replace(prob, rho1=prob.rho1 * self.config.slack_retry_penalty)
        u0 = np.column_stack([first.u_f, first.u_dth])
        cand = self._sqp(strict, (u0, None))
        if cand.status == "safe_stop":
            self._u_warm, self._y_warm = first_warm
            return first
        u = np.column_stack([cand.u_f, cand.u_dth])
        s = self._rollout(prob.s0, u)
        cost, g = self._evaluate(prob, s, u)
        max_slack = float(np.max(np.maximum(0.0, -g))) if self._lay.k else 0.0
        status = "slack" if max_slack > self.config.slack_tol else cand.status
        res = self._result(prob, s, u, status, first.iterations + cand.iterations,
                           first.qp_iterations + cand.qp_iterations, cost, max_slack)  # fmt: skip
        res._g = g
        if self._better(res, first):
            return res
        self._u_warm, self._y_warm = first_warm
        first.iterations = res.iterations
        return first

    def _better(self, res: MpcResult, than: MpcResult) -> bool:
        """A plan that meets the CBF beats one with slack, whatever their costs (the penalty
        rho_1 is finite: a slack plan can be cheaper than the detour); else the cheaper."""
        tol = self.config.slack_tol
        if (res.max_slack > tol) != (than.max_slack > tol):
            return than.max_slack > tol
        return res.cost < than.cost - 1e-9

    def peek_initial_inputs(self, prob: MpcProblem) -> np.ndarray:
        """The initial input guess (N, 2) the next call would start from (benchmarks)."""
        u, _ = self._initial_inputs(prob)
        return project_inputs(prob.s0[3], u, self.limits, self._coef)

    # ------------------------------------------------------------------ SQP
    def _initial_inputs(self, prob: MpcProblem) -> tuple[np.ndarray, np.ndarray | None]:
        """The previous plan shifted by one step and its shifted duals; the reference inputs
        on a cold start.  A few cheap variants (the new last input: repeated, the reference,
        the reference without turning; on a cold start: turning right or left first) are
        rolled out and the one with the lowest objective is kept: a start that already
        respects the CBF saves QPs, and in RTI mode it is most of the accuracy."""
        n = self._lay.n
        if self._u_warm is None:
            cands = [prob.u_ref.copy()]
            half = max(1, n // 2)
            for sign in (-1.0, 1.0):
                u0 = prob.u_ref.copy()
                u0[:half, 1] = sign * self.limits.dth_max
                u0[half:, 1] = 0.0
                cands.append(u0)
            y = None
        else:
            base = np.concatenate([self._u_warm[1:], self._u_warm[-1:]])
            cands = [base]
            for tail in (prob.u_ref[-1], (prob.u_ref[-1, 0], 0.0)):
                u0 = base.copy()
                u0[-1] = tail
                cands.append(u0)
            y = None if self._y_warm is None else self._shift_duals(self._y_warm)
        best = np.empty((n, NU))
        _best_start(prob.s0, np.stack(cands), self._lims, self._coef4, *self._kargs(prob), best)
        return best, y

    def _shift_duals(self, y: np.ndarray) -> np.ndarray:
        """Duals shifted by one stage (each block's last stage keeps its own)."""
        return y[self._dual_shift]

    def _sqp(
        self,
        prob: MpcProblem,
        start: tuple[np.ndarray, np.ndarray | None] | None = None,
        max_iter: int | None = None,
    ) -> MpcResult:
        cfg, lay = self.config, self._lay
        k = lay.k
        u_bar, y = self._initial_inputs(prob) if start is None else start
        u_bar, s_bar = self._feasible_rollout(prob.s0, u_bar)
        merit, g_bar = self._evaluate(prob, s_bar, u_bar)
        if max_iter is None:
            max_iter = 1 if cfg.rti else max(1, cfg.max_iter)
        iters = qp_iters = 0
        converged = False
        if cfg.qp_form == "condensed":
            load, qvec, iU, tmat = self._load_cqp, self._cq, self._clay.iU, self._c_tmat
        else:
            load, qvec, iU, tmat = self._load_qp, self._q, lay.iU, None
        soft = False  # hard rows, slacks only where the nominal point misses
        precise = False  # a QP solved to OSQP's tight tolerance after a failed line search
        for _ in range(max_iter):
            for _attempt in range(2):
                load(prob, s_bar, u_bar, y, soft)
                if precise:
                    self._set_precision(tight=True)
                status, n_it, dz, y_qp = self._solve_loaded(y)
                if precise:
                    self._set_precision(tight=False)
                qp_iters += n_it
                finite = math.isfinite(float(np.add.reduce(dz)))  # NaN / inf propagate
                if soft or (status in _OSQP_USABLE and finite):
                    break
                # the hard rows are infeasible: every CBF row gets a slack
                soft, y = True, None
            iters += 1
            if status not in _OSQP_USABLE or not finite:
                if iters == 1:
                    return self._safe_stop(LipState.from_array(prob.s0), prob, iters, qp_iters)
                break
            y = y_qp
            du = dz[iU] if tmat is None else (tmat @ dz[: tmat.shape[0]]).reshape(-1, NU)
            slope = float(qvec @ dz)
            violated = bool(g_bar.min(initial=np.inf) < -cfg.slack_tol)
            if slope >= -cfg.tol_cost * (1.0 + abs(merit)):
                if violated and not soft:
                    soft, y = True, None  # stuck with violated rows: slacks on every row
                    continue
                converged = True  # (almost) no descent left: a KKT point of the program
                break
            u_try, s_try, g_try = np.empty_like(u_bar), np.empty_like(s_bar), np.empty_like(g_bar)
            alpha, m_try = _line_search(
                prob.s0, u_bar, np.ascontiguousarray(du), merit, slope, cfg.armijo,
                cfg.line_search_steps, self._lims, self._coef4, *self._kargs(prob),
                u_try, s_try, g_try,
            )  # fmt: skip
            accepted = alpha > 0.0
            if not accepted:
                if violated and not soft:
                    soft, y = True, None
                    continue
                if not precise:
                    # no descent along a direction that predicted some: ADMM's answer was
                    # too coarse; the same point's QP is solved once more, precisely
                    precise = True
                    continue
                converged = True
                break
            step = float(np.max(np.abs(u_try - u_bar)))
            gain = merit - m_try
            u_bar, s_bar, merit, g_bar = u_try, s_try, m_try, g_try
            if step < cfg.tol:
                converged = True
                break
            # a full step that gained (almost) nothing: after it the next QP's predicted
            # decrease would be smaller still, so that QP is skipped
            if alpha == 1.0 and gain < cfg.tol_gain * (1.0 + abs(merit)):
                if g_bar.min(initial=np.inf) >= -cfg.slack_tol or soft:
                    converged = True
                    break
        self._u_warm, self._y_warm = u_bar, y
        max_slack = float(np.max(np.maximum(0.0, -g_bar))) if k else 0.0
        if max_slack > cfg.slack_tol:
            status_s = "slack"
        else:
            status_s = "solved" if converged or cfg.rti else "max_iter"
        res = self._result(prob, s_bar, u_bar, status_s, iters, qp_iters, merit, max_slack)
        res._g = g_bar
        return res

    # ------------------------------------------------------------------ fast evaluation
    def _kargs(self, prob: MpcProblem) -> tuple:
        """The problem's arrays as the compiled kernels take them (cached per problem)."""
        if self._kargs_for is not prob:
            self._kargs_for, self._kargs_val = prob, problem_kernel_args(prob)
        return self._kargs_val

    def _feasible_rollout(self, s0: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(inputs holding every linear bound, their rollout), in one compiled pass."""
        u_out = np.empty((self._lay.n, NU))
        s_out = np.empty((self._lay.n + 1, NX))
        _project_rollout(s0, np.ascontiguousarray(u, dtype=float), self._lims, self._coef4,
                         u_out, s_out)  # fmt: skip
        return u_out, s_out

    def _rollout(self, s0: np.ndarray, u: np.ndarray) -> np.ndarray:
        """robot.lip.rollout of inputs that hold the bounds."""
        return self._feasible_rollout(s0, u)[1]

    def _evaluate(self, prob: MpcProblem, s: np.ndarray, u: np.ndarray) -> tuple[float, np.ndarray]:
        """(objective with the least slack, CBF values g (N, k); +inf for padding)."""
        g = np.empty((self._lay.n, self._lay.k))
        ref, target, u_ref, w, peds, active, cbf = self._kargs(prob)
        cost = _objective(s, u, ref, target, u_ref, w, peds, active, cbf, g)
        return float(cost), g

    def _load_qp(
        self,
        prob: MpcProblem,
        s: np.ndarray,
        u: np.ndarray,
        y: np.ndarray | None,
        soft: bool = True,
    ) -> None:
        """Linearise at the rollout (s, u) and write P, q, A, l, u of the delta QP in place.

        ``soft=False`` fixes the CBF slacks at zero (hard CBF rows, no penalty term): the
        penalty's multipliers (rho_1 on every slack bound) slow ADMM down, so the slacks are
        only switched on when the hard rows are infeasible."""
        ref, target, u_ref, w, peds, active, cbf = self._kargs(prob)
        use_y = y is not None
        _load_kernel(
            np.ascontiguousarray(s), np.ascontiguousarray(u),
            y if use_y else self._zeros_y, use_y, soft,
            ref, target, u_ref, w, peds, active, cbf,
            self._lims, self._coef4, self.config.cbf_margin, self.config.hessian_floor,
            self._P_stage_cost, self._P_pos, self._A_var_pos, int(self._lay.r_cbf[0, 0])
            if self._lay.k else self._lay.nrow,
            self._Px, self._Ax, self._q, self._l, self._u,
        )  # fmt: skip

    def _load_cqp(
        self, prob: MpcProblem, s: np.ndarray, u: np.ndarray, y: np.ndarray | None, soft: bool
    ) -> None:
        """The condensed QP at the rollout (s, u), written in place (see _load_qp)."""
        ref, target, u_ref, w, peds, active, cbf = self._kargs(prob)
        use_y = y is not None
        lay = self._clay
        _condensed_kernel(
            np.ascontiguousarray(s), np.ascontiguousarray(u),
            y if use_y else self._c_zeros_y, use_y, soft,
            ref, target, u_ref, w, peds, active, cbf,
            self._lims, self._coef4, self.config.cbf_margin, self.config.cbf_soft_below,
            self.config.condensed_floor, self._c_dmat, self._c_dxd, self._c_tidx, self._c_tval,
            float(self.config.slack_l2),
            self._cP_pos, self._cA_var_pos, int(lay.r_cbf[0, 0]) if lay.k else lay.nrow,
            self._cPx, self._cAx, self._cq, self._cl, self._cu,
        )  # fmt: skip

    # ------------------------------------------------------------------ results
    def _result(
        self,
        prob: MpcProblem,
        s: np.ndarray,
        u: np.ndarray,
        status: str,
        iters: int,
        qp_iters: int,
        cost: float,
        max_slack: float,
    ) -> MpcResult:
        min_h = float(_min_h(s, prob.peds, prob.active, prob.radius))
        states = s.copy()
        states[:, 2] = wrap_angle(states[:, 2])
        return MpcResult(
            u_f=u[:, 0].copy(),
            u_dth=u[:, 1].copy(),
            states=states,
            v_sag_cmd=float(s[1, 3]),
            dth_cmd=float(u[0, 1]),
            status=status,
            iterations=iters,
            qp_iterations=qp_iters,
            solve_time=0.0,
            min_h=min_h,
            cost=float(cost),
            max_slack=max_slack,
            pedestrians=prob.ped_index.copy(),
        )

    def _safe_stop(
        self, state: LipState, prob: MpcProblem | None, iters: int = 0, qp_iters: int = 0
    ) -> MpcResult:
        """Decelerate within bounds, no heading change; never NaN."""
        n = self._lay.n
        s0 = state.as_array() if isinstance(state, LipState) else np.asarray(state, dtype=float)
        s0 = np.where(np.isfinite(s0), s0, 0.0)
        u = safe_stop_inputs(s0[3], n, self.limits)
        s = rollout(s0, u, self.limits)
        self.reset()
        if prob is not None:
            cost = prob.objective(s, u)
            g = prob.cbf_values(s)
            max_slack = float(np.max(np.maximum(0.0, -g))) if g.size else 0.0
            res = self._result(prob, s, u, "safe_stop", iters, qp_iters, cost, max_slack)
        else:
            states = s.copy()
            states[:, 2] = wrap_angle(states[:, 2])
            res = MpcResult(
                u_f=u[:, 0].copy(),
                u_dth=u[:, 1].copy(),
                states=states,
                v_sag_cmd=float(s[1, 3]),
                dth_cmd=0.0,
                status="safe_stop",
                iterations=iters,
                qp_iterations=qp_iters,
                solve_time=0.0,
                min_h=math.inf,
                cost=math.inf,
                max_slack=0.0,
            )
        return res


@njit(cache=True)
def _line_search(
    s0, u_bar, du, merit, slope, armijo, steps, lims, coef4,
    ref, target, u_ref, w, peds, active, cbf, u_out, s_out, g_out,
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
        _project_rollout(s0, u_in, lims, coef4, u_out, s_out)
        m = _objective(s_out, u_out, ref, target, u_ref, w, peds, active, cbf, g_out)
        if m <= merit + armijo * alpha * slope:
            return alpha, m
        alpha *= 0.5
    return 0.0, merit


@njit(cache=True)
def _gather_hard(px, ax, q, lo, hi, p_map, a_map, keep, hpx, hax, hq, hlo, hhi):  # pragma: no cover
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


@njit(cache=True)
def _best_start(
    s0, cands, lims, coef4, ref, target, u_ref, w, peds, active, cbf, u_best
):  # pragma: no cover - compiled
    """The candidate input sequence (projected onto the linear bounds) with the lowest
    objective, into u_best (the first of equals)."""
    n = cands.shape[1]
    u_out = np.empty((n, 2))
    s_out = np.empty((n + 1, 4))
    g = np.empty((n, active.shape[0]))
    best_m = np.inf
    for c in range(cands.shape[0]):
        _project_rollout(s0, cands[c], lims, coef4, u_out, s_out)
        m = _objective(s_out, u_out, ref, target, u_ref, w, peds, active, cbf, g)
        if m < best_m - 1e-12:
            best_m = m
            u_best[:, :] = u_out


@njit(cache=True)
def _min_h(s, peds, active, rad):  # pragma: no cover - compiled
    """min over q = 1..N and the real pedestrians of h_j(S_q); +inf without any."""
    best = np.inf
    for q in range(1, s.shape[0]):
        for j in range(active.shape[0]):
            if active[j] > 0.0:
                h = math.hypot(s[q, 0] - peds[q, j, 0], s[q, 1] - peds[q, j, 1]) / rad - 1.0
                best = min(best, h)
    return best


@njit(cache=True)
def _bounds(s, u, g, soft_rows, s_bar, active, lims, coef4, margin, r0, lo, hi):  # pragma: no cover
    """Bounds of the delta QP's rows from row r0 on (blocks: v N, u 2N, slack kN, CoM N,
    CBF kN); hard CBF rows fix their slack at zero."""
    n, k = u.shape[0], active.shape[0]
    a, c = coef4[0], coef4[2]
    u_f_min, u_f_max, dth_max, v_min, v_max, com_max = lims
    big = 1.0e30
    r = r0
    for q in range(n):
        lo[r + q] = v_min - s[q + 1, 3]
        hi[r + q] = v_max - s[q + 1, 3]
    r += n
    for q in range(n):
        lo[r + 2 * q] = u_f_min - u[q, 0]
        hi[r + 2 * q] = u_f_max - u[q, 0]
        lo[r + 2 * q + 1] = -dth_max - u[q, 1]
        hi[r + 2 * q + 1] = dth_max - u[q, 1]
    r += 2 * n
    for q in range(n):
        for j in range(k):
            lo[r + q * k + j] = -s_bar[q, j] if soft_rows[q, j] else 0.0
            hi[r + q * k + j] = big if soft_rows[q, j] else 0.0
    r += k * n
    for q in range(n):
        com = a * s[q, 3] - c * u[q, 0]
        lo[r + q] = -com_max - com
        hi[r + q] = com_max - com
    r += n
    for q in range(n):
        for j in range(k):
            if active[j] <= 0.0:
                lo[r + q * k + j] = -big
            else:
                sl = s_bar[q, j] if soft_rows[q, j] else 0.0
                lo[r + q * k + j] = margin - g[q, j] - sl
    for i in range(lo.shape[0]):
        if lo[i] > hi[i]:
            lo[i] = hi[i]


# ---------------------------------------------------------------------- compiled linearisation
@njit(cache=True)
def _clip3(m, floor):  # pragma: no cover - compiled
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
def _load_kernel(  # pragma: no cover - compiled
    s, u, y, use_y, soft, prob_ref, prob_target, prob_uref, w, peds, active, cbf,
    lims, coef4, margin, floor, p_cost, p_pos, a_pos, r_cbf0,
    px, ax, qv, lo, hi,
):  # fmt: skip
    """The delta QP at the rollout (s, u): A's variable entries, P (Lagrangian Hessian from
    the duals y, convexified per stage), q, l, u, written in place (see StepPlanner._load_qp
    for the layout)."""
    n = u.shape[0]
    k = active.shape[0]
    a, b = coef4[0], coef4[1]
    rad, gam, rho1, rho2 = cbf
    cth, sth, xs = _step_terms(s, u, a, b)
    dist, nx, ny, g, soft_rows, s_bar = _cbf_geometry(s, peds, active, rad, gam, margin, soft)

    # ---- A: variable entries in the order of _build_patterns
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
            _clip3(blk, floor)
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
        for i in range(2):
            qv[4 * n + 2 * q + i] = 2.0 * w[8 + i] * (u[q, i] - prob_uref[q, i])
    for i in range(4):
        qv[4 * (n - 1) + i] += 2.0 * w[4 + i] * (s[n, i] - prob_target[i])
    for q in range(n):
        for j in range(k):
            qv[6 * n + q * k + j] = rho1 + rho2 * s_bar[q, j] if soft_rows[q, j] else 0.0

    _bounds(s, u, g, soft_rows, s_bar, active, lims, coef4, margin, 4 * n, lo, hi)


@njit(cache=True)
def _t_vec(v, tidx, tval):  # pragma: no cover - compiled
    """T^T v for T given column by column by its non-zeros."""
    out = np.empty(tidx.shape[0])
    for a in range(tidx.shape[0]):
        out[a] = v[tidx[a, 0]] * tval[a, 0] + v[tidx[a, 1]] * tval[a, 1]
    return out


@njit(cache=True)
def _t_congruence(h, tidx, tval):  # pragma: no cover - compiled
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
def _above_floor(m, floor):  # pragma: no cover - compiled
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
def _step_terms(s, u, a, b):  # pragma: no cover - compiled
    """cos and sin of each step's heading and its CoM advance dx_q = a xdot_q + b u_f,q."""
    n = u.shape[0]
    cth = np.empty(n)
    sth = np.empty(n)
    dx = np.empty(n)
    for q in range(n):
        cth[q] = math.cos(s[q, 2])
        sth[q] = math.sin(s[q, 2])
        dx[q] = a * s[q, 3] + b * u[q, 0]
    return cth, sth, dx


@njit(cache=True)
def _cbf_geometry(s, peds, active, rad, gam, soft_below, soft):  # pragma: no cover - compiled
    """Distances and unit normals to the pedestrians (N+1, k), CBF values g (N, k), which rows
    carry a slack and the least slack s_bar."""
    n, k = s.shape[0] - 1, active.shape[0]
    dist = np.empty((n + 1, k))
    nx = np.empty((n + 1, k))
    ny = np.empty((n + 1, k))
    for q in range(n + 1):
        for j in range(k):
            dx = s[q, 0] - peds[q, j, 0]
            dy = s[q, 1] - peds[q, j, 1]
            dd = max(math.hypot(dx, dy), 1e-9)
            dist[q, j] = dd
            nx[q, j] = dx / dd
            ny[q, j] = dy / dd
    g = np.empty((n, k))
    soft_rows = np.empty((n, k), dtype=np.bool_)
    s_bar = np.empty((n, k))
    for q in range(n):
        for j in range(k):
            gg = ((dist[q + 1, j] / rad - 1.0) - (1.0 - gam) * (dist[q, j] / rad - 1.0)) * active[j]
            g[q, j] = gg
            soft_rows[q, j] = soft or gg < soft_below
            s_bar[q, j] = max(0.0, -gg)
    return dist, nx, ny, g, soft_rows, s_bar


@njit(cache=True)
def _condensed_kernel(  # pragma: no cover - compiled
    s, u, y, use_y, soft, prob_ref, prob_target, prob_uref, w, peds, active, cbf,
    lims, coef4, margin, soft_below, floor, dmat, dxd, tidx, tval, slack_l2, p_pos, a_pos, r_cbf0,
    px, ax, qv, lo, hi,
):  # fmt: skip
    """The condensed delta QP (variables du (2N), slacks (kN)) at the rollout (s, u).

    The states are functions of the inputs: theta and xdot are linear in u, the positions
    p_q = p_0 + sum_m [cos, sin](theta_m) dx_m are not.  P = the Hessian of the Lagrangian in
    the inputs (Gauss-Newton part of the tracking cost, the positions' second derivatives
    weighted by the residuals and by the CBF duals y, the CBF distances' curvature), made
    convex by eigenvalue clipping; A's CBF rows are the chain-rule gradients; q the gradient.
    ``dmat[m, i]`` = d dx_m / d u_f,i, ``dxd[m, i]`` = d xdot_m / d u_f,i (constants).

    The QP's variables are not du but dw = (dxdot_(q+1), du_dth,q): du = T dw, T given column by
    column as its (at most two) non-zeros ``tidx``, ``tval``.  xdot grows
    as cosh(wT)^q with u_f (the LIP is unstable), so P in the inputs has eigenvalues from 1 to
    1e6 and ADMM crawls; in the end-of-step velocities every row and P are well scaled."""
    n = u.shape[0]
    k = active.shape[0]
    nu = 2 * n
    a, b = coef4[0], coef4[1]
    rad, gam, rho1, rho2 = cbf
    cth, sth, dxs = _step_terms(s, u, a, b)
    # Jacobians of the positions (N+1, 2, 2N); theta_q: ones on u_dth,j (j < q);
    # xdot_q: dxd[q] on u_f
    jp = np.zeros((n + 1, 2, nu))
    for q in range(1, n + 1):
        m = q - 1
        for c in range(nu):
            jp[q, 0, c] = jp[m, 0, c]
            jp[q, 1, c] = jp[m, 1, c]
        for i in range(m + 1):
            jp[q, 0, 2 * i] += cth[m] * dmat[m, i]
            jp[q, 1, 2 * i] += sth[m] * dmat[m, i]
        for j in range(m):
            jp[q, 0, 2 * j + 1] -= sth[m] * dxs[m]
            jp[q, 1, 2 * j + 1] += cth[m] * dxs[m]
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

    dist, nx, ny, g, soft_rows, s_bar = _cbf_geometry(s, peds, active, rad, gam, soft_below, soft)

    # ---- gradient
    for c in range(nu):
        qv[c] = 2.0 * w[8 + c % 2] * (u[c // 2, c % 2] - prob_uref[c // 2, c % 2])
    for q in range(1, n + 1):
        for i in range(q):
            qv[2 * i] += res[q, 0] * jp[q, 0, 2 * i] + res[q, 1] * jp[q, 1, 2 * i]
            qv[2 * i] += res[q, 3] * dxd[q, i]
        for j in range(q):
            qv[2 * j + 1] += res[q, 0] * jp[q, 0, 2 * j + 1] + res[q, 1] * jp[q, 1, 2 * j + 1]
            qv[2 * j + 1] += res[q, 2]
    qw = _t_vec(qv[:nu], tidx, tval)
    for c in range(nu):
        qv[c] = qw[c]
    for q in range(n):
        for j in range(k):
            qv[nu + q * k + j] = rho1 + rho2 * s_bar[q, j] if soft_rows[q, j] else 0.0

    # ---- Hessian: Gauss-Newton part
    hm = np.zeros((nu, nu))
    for c in range(nu):
        hm[c, c] = 2.0 * w[8 + c % 2]
    for q in range(1, n + 1):
        for c1 in range(2 * q):
            jx1, jy1 = jp[q, 0, c1], jp[q, 1, c1]
            jt1 = 1.0 if (c1 % 2 == 1) else 0.0
            jv1 = dxd[q, c1 // 2] if (c1 % 2 == 0) else 0.0
            for c2 in range(c1, 2 * q):
                jt2 = 1.0 if (c2 % 2 == 1) else 0.0
                jv2 = dxd[q, c2 // 2] if (c2 % 2 == 0) else 0.0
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
                    for c1 in range(2 * m):
                        v1 = -ny[m, j] * jp[m, 0, c1] + nx[m, j] * jp[m, 1, c1]
                        for c2 in range(c1, 2 * m):
                            v2 = -ny[m, j] * jp[m, 0, c2] + nx[m, j] * jp[m, 1, c2]
                            hm[c1, c2] += cd * v1 * v2
        # second derivatives of the positions: step m' contributes through theta_m' and dx_m'
        sx, sy = 0.0, 0.0
        for mp in range(n - 1, -1, -1):
            sx += wx[mp + 1]
            sy += wy[mp + 1]
            alpha = -dxs[mp] * (sx * cth[mp] + sy * sth[mp])
            beta = -sx * sth[mp] + sy * cth[mp]
            for j1 in range(mp):  # theta_m' = theta_0 + sum_(j < m') u_dth,j
                for j2 in range(j1, mp):
                    hm[2 * j1 + 1, 2 * j2 + 1] += alpha
                for i in range(mp + 1):  # dx_m' on u_f,i
                    c1, c2 = 2 * j1 + 1, 2 * i
                    if c1 < c2:
                        hm[c1, c2] += beta * dmat[mp, i]
                    else:
                        hm[c2, c1] += beta * dmat[mp, i]
    for c1 in range(nu):
        for c2 in range(c1):
            hm[c1, c2] = hm[c2, c1]
    hm = _t_congruence(hm, tidx, tval)
    if use_y:
        for c1 in range(nu):
            for c2 in range(c1):
                hm[c1, c2] = hm[c2, c1] = 0.5 * (hm[c1, c2] + hm[c2, c1])
        if not _above_floor(hm, floor):
            lam, vec = np.linalg.eigh(hm)
            for e in range(nu):
                lam[e] = max(lam[e], floor)
            hm = (vec * lam) @ vec.T
    # P in pattern order: upper triangle row by row, then the slack diagonal
    m = 0
    for c1 in range(nu):
        for c2 in range(c1, nu):
            px[p_pos[m]] = hm[c1, c2]
            m += 1
    for _e in range(n * k):
        px[p_pos[m]] = slack_l2
        m += 1

    # ---- A: the CBF rows' gradients in the inputs (columns 0..2q+1 of row (q, j))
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
            roww = _t_vec(row, tidx, tval)
            for c in range(2 * q + 2):
                ax[a_pos[m]] = roww[c]
                m += 1
    _bounds(s, u, g, soft_rows, s_bar, active, lims, coef4, margin, 0, lo, hi)
