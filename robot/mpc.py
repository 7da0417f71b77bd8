"""Reduced-order MPC step planner for Digit: LIP step map, discrete CBF, OSQP sequential QP.

The middle layer of Shamsah & Zhao (Sec. III-A).  Every walking step (0.4 s) the planner takes
the robot's LIP state, the social planner's waypoints, the goal and the pedestrians, and plans
``N`` steps of foot placement ``u_f`` and heading change ``u_dth`` (the program is written out
in :mod:`robot.mpc_problem` and docs/mpc.md).  The low level walks the first step with the
commanded end-of-step sagittal velocity ``v_sag_cmd`` and heading change ``dth_cmd``.

Solver: a sequential QP in OSQP.  The sparse QP is set up once; every iteration writes the
values of P, q, A, l, u in place and warm-starts primal (zero step) and dual (the last QP's
multipliers; shifted by one stage between calls).  P is the Hessian of the Lagrangian built
from the QP duals, made convex per stage by eigenvalue clipping; each step is accepted by a
backtracking line search on the true objective (rollout of the nonlinear step map, exact
penalty on CBF violation), so iterates are dynamically feasible and the linear bounds hold
exactly.  CBF rows are hard except those the current iterate misses, which get slacks with
the exact penalty (every row does once the hard rows are infeasible).  The CBF is non-convex:
when a pedestrian starts to bind, the SQP also starts from turning right and left and keeps
the best.  If OSQP fails the result is a safe-stop plan (decelerate within bounds, no heading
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
from dataclasses import dataclass, field

import numpy as np
import osqp
import scipy.sparse as sp

from robot.limits import DEFAULT_LIMITS, LocomotionLimits
from robot.lip import LipState, rollout, wrap_angle
from robot.mpc_problem import NU, NX, MpcConfig, MpcProblem, build_problem, project_inputs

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

    def solve(self) -> tuple[int, int, np.ndarray, np.ndarray]:
        """(status value, ADMM iterations, primal copy, dual copy)."""
        if self._raw is not None:
            self._raw.solve()
            info, sol = self._raw.info, self._raw.solution
            return int(info.status_val), int(info.iter), np.array(sol.x), np.array(sol.y)
        out = self._pub.solve(raise_error=False)
        return int(out.info.status_val), int(out.info.iter), np.array(out.x), np.array(out.y)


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
        r = 0
        self.r_dyn = np.arange(r, r + NX * n).reshape(n, NX)
        r += NX * n
        self.r_v = np.arange(r, r + n)
        r += n
        self.r_u = np.arange(r, r + NU * n).reshape(n, NU)
        r += NU * n
        self.r_e = np.arange(r, r + k * n).reshape(n, k)
        r += k * n
        self.r_com = np.arange(r, r + n)
        r += n
        self.r_cbf = np.arange(r, r + k * n).reshape(n, k)
        r += k * n
        self.nrow = r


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
        self._true_g = np.ones((n, k), dtype=bool)
        self._zeros_z = np.zeros(lay.nvar)
        self._zeros_y = np.zeros(lay.nrow)
        # xdot_(q+1) = c^(q+1) xdot_0 + sum_i c^(q-i) d u_f,i
        self._cpow = coef.c ** np.arange(1, n + 1)
        lag = np.subtract.outer(np.arange(n), np.arange(n))
        self._Lv = np.where(lag >= 0, coef.d * coef.c ** np.clip(lag, 0, None), 0.0)
        self._traj_buf = np.zeros((n + 1, NX))
        self._off_cache: dict[bytes, np.ndarray] = {}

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
        self._load_qp(prob, rollout(prob.s0, u, lim), u, None)
        P = self._P.copy()
        P.data[:] = self._Px
        A = self._A.copy()
        A.data[:] = self._Ax
        self._rho0 = 0.1  # OSQP's default initial step size
        self._solver = osqp.OSQP()
        self._solver.setup(
            P,
            self._q,
            A,
            self._l,
            self._u,
            verbose=False,
            polishing=c.osqp_polish,
            eps_abs=c.osqp_eps,
            eps_rel=c.osqp_eps,
            max_iter=c.osqp_max_iter,
            check_termination=c.osqp_check_termination,
            warm_starting=True,
            rho=self._rho0,
        )
        self._qp = _Qp(self._solver)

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
        return frozenset(int(i) for i in prob.ped_index[rows[: len(prob.ped_index)]])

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
        wants = (res.status == "slack" and (fresh or not self._slack_before)) or (
            mode == "active" and (bool(new) or jump)
        )
        if wants:
            res = self._restart_to_escape(prob, res)
            binding = self._binding(prob, res)
        self._bound_before = binding
        self._slack_before = res.status == "slack"
        self._cost_before = res.cost
        return res

    def _restart_to_escape(self, prob: MpcProblem, first: MpcResult) -> MpcResult:
        """The CBF is non-convex: head-on, its linearisation sees no gain in turning and the
        SQP can stall on the line with slack.  Restart from turning right, then left, and keep
        the plan with the lowest objective."""
        best, best_warm = first, (self._u_warm, self._y_warm)
        n, dth = self._lay.n, self.limits.dth_max
        extra = 0
        for sign in (-1.0, 1.0):
            u0 = prob.u_ref.copy()
            u0[: max(1, n // 2), 1] = sign * dth
            u0[max(1, n // 2) :, 1] = 0.0
            # a few iterations tell the sides apart; only the winner is refined
            res = self._sqp(prob, (u0, None), max_iter=self.config.restart_iter)
            extra += res.iterations
            if res.cost < best.cost - 1e-9:
                best, best_warm = res, (self._u_warm, self._y_warm)
        if best is not first:
            best = self._sqp(prob, best_warm)
            extra += best.iterations
            best_warm = (self._u_warm, self._y_warm)
        best.iterations = first.iterations + extra
        self._u_warm, self._y_warm = best_warm
        return best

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
        best, best_m = cands[0], np.inf
        for u0 in cands:
            u0, s0 = self._feasible_rollout(prob.s0, u0)
            m, _ = self._evaluate(prob, s0, u0)
            if m < best_m - 1e-12:
                best, best_m = u0, m
        return best, y

    def _shift_duals(self, y: np.ndarray) -> np.ndarray:
        lay = self._lay
        out = y.copy()
        for rows in (lay.r_dyn, lay.r_v, lay.r_u, lay.r_e, lay.r_com, lay.r_cbf):
            r = rows.reshape(lay.n, -1)
            out[r[:-1].ravel()] = y[r[1:].ravel()]
        return out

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
        z_warm = self._zeros_z
        soft = False  # hard rows, slacks only where the nominal point misses
        for _ in range(max_iter):
            for _attempt in range(2):
                self._load_qp(prob, s_bar, u_bar, y, soft)
                self._qp.warm_start(z_warm, y if y is not None else self._zeros_y)
                status, n_it, dz, y_qp = self._qp.solve()
                qp_iters += n_it
                finite = bool(np.isfinite(dz).all())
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
            du = dz[lay.iU]
            slope = float(self._q @ dz)
            violated = bool(g_bar.min(initial=np.inf) < -cfg.slack_tol)
            if slope >= -cfg.tol_cost * (1.0 + abs(merit)):
                if violated and not soft:
                    soft, y = True, None  # stuck with violated rows: slacks on every row
                    continue
                converged = True  # (almost) no descent left: a KKT point of the program
                break
            alpha, accepted = 1.0, False
            for _ls in range(cfg.line_search_steps):
                u_try, s_try = self._feasible_rollout(prob.s0, u_bar + alpha * du)
                m_try, g_try = self._evaluate(prob, s_try, u_try)
                if m_try <= merit + cfg.armijo * alpha * slope:
                    accepted = True
                    break
                alpha *= 0.5
            if not accepted:
                if violated and not soft:
                    soft, y = True, None
                    continue
                converged = True
                break
            step = float(np.max(np.abs(u_try - u_bar)))
            u_bar, s_bar, merit, g_bar = u_try, s_try, m_try, g_try
            if step < cfg.tol:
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
    def _feasible_rollout(self, s0: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(inputs holding every linear bound, their rollout): the velocity recursion is
        computed once for the bound check and the rollout; ``project_inputs`` runs only when a
        bound is missed."""
        lim, coef = self.limits, self._coef
        uf = u[:, 0]
        xdot = self._cpow * s0[3] + self._Lv @ uf
        com = coef.a * np.concatenate(([s0[3]], xdot[:-1])) - coef.c * uf
        tol = 1e-9
        if not (
            uf.min() >= lim.u_f_min - tol
            and uf.max() <= lim.u_f_max + tol
            and np.abs(u[:, 1]).max() <= lim.dth_max + tol
            and xdot.min() >= lim.v_sag_min - tol
            and xdot.max() <= lim.v_sag_max + tol
            and np.abs(com).max() <= lim.com_offset_max + tol
        ):
            u = project_inputs(s0[3], u, lim, coef)
            uf = u[:, 0]
            xdot = self._cpow * s0[3] + self._Lv @ uf
        out = self._traj_buf.copy()
        out[0] = s0
        out[1:, 3] = xdot
        out[1:, 2] = s0[2] + np.cumsum(u[:, 1])
        th = out[:-1, 2]
        dx = coef.a * out[:-1, 3] + coef.b * uf
        out[1:, 0] = s0[0] + np.cumsum(np.cos(th) * dx)
        out[1:, 1] = s0[1] + np.cumsum(np.sin(th) * dx)
        return u, out

    def _rollout(self, s0: np.ndarray, u: np.ndarray) -> np.ndarray:
        """robot.lip.rollout with the velocity recursion's matrix precomputed."""
        n, coef = self._lay.n, self._coef
        out = self._traj_buf.copy()
        out[0] = s0
        xdot = out[:, 3]
        xdot[1:] = self._cpow * s0[3] + self._Lv @ u[:, 0]
        out[1:, 2] = s0[2] + np.cumsum(u[:, 1])
        th = out[:-1, 2]
        dx = coef.a * xdot[:-1] + coef.b * u[:, 0]
        out[1:, 0] = s0[0] + np.cumsum(np.cos(th) * dx)
        out[1:, 1] = s0[1] + np.cumsum(np.sin(th) * dx)
        del n
        return out

    def _evaluate(self, prob: MpcProblem, s: np.ndarray, u: np.ndarray) -> tuple[float, np.ndarray]:
        """(objective with the least slack, CBF values g (N, k); +inf for padding)."""
        e = s[1:] - prob.ref
        et = s[-1] - prob.target
        eu = u - prob.u_ref
        cost = float(np.sum(e * e * prob.w1) + np.dot(et * et, prob.w2) + np.sum(eu * eu * prob.r))
        if self._lay.k == 0:
            return cost, self._zeros_g
        dx = s[:, 0:1] - prob.peds[:, :, 0]
        dy = s[:, 1:2] - prob.peds[:, :, 1]
        h = np.hypot(dx, dy) / prob.radius
        g = h[1:] - (1.0 - prob.gamma) * h[:-1] - prob.gamma  # the "-1" of h folded in
        if not prob.active.all():
            g = np.where(prob.active > 0, g, np.inf)
        viol = np.maximum(0.0, -g)
        if viol.any():
            v = viol.ravel()
            cost += float(prob.rho1 * v.sum() + 0.5 * prob.rho2 * np.dot(v, v))
        return cost, g

    def _project(self, xdot0: float, u: np.ndarray) -> np.ndarray:
        """``project_inputs`` only when a linear bound is missed (checked vectorised)."""
        lim, coef = self.limits, self._coef
        uf = u[:, 0]
        xdot = self._cpow * xdot0 + self._Lv @ uf
        prev = np.concatenate(([xdot0], xdot[:-1]))
        com = coef.a * prev - coef.c * uf
        tol = 1e-9
        ok = (
            uf.min() >= lim.u_f_min - tol
            and uf.max() <= lim.u_f_max + tol
            and np.abs(u[:, 1]).max() <= lim.dth_max + tol
            and xdot.min() >= lim.v_sag_min - tol
            and xdot.max() <= lim.v_sag_max + tol
            and np.abs(com).max() <= lim.com_offset_max + tol
        )
        return u if ok else project_inputs(xdot0, u, lim, coef)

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
        cfg, lay, lim, coef = self.config, self._lay, self.limits, self._coef
        n, k = lay.n, lay.k
        a, b, gam, rad = coef.a, coef.b, prob.gamma, prob.radius
        th = s[:-1, 2]  # headings of the steps q = 0..N-1
        cth, sth = np.cos(th), np.sin(th)
        xs = a * s[:-1, 3] + b * u[:, 0]  # CoM advance of each step

        # ---- CBF values and gradients (components kept apart: fewer, cheaper numpy calls)
        dx = s[:, 0:1] - prob.peds[:, :, 0]  # (N+1, k)
        dy = s[:, 1:2] - prob.peds[:, :, 1]
        dist = np.maximum(np.hypot(dx, dy), 1e-9)
        nx, ny = dx / dist, dy / dist
        act = prob.active
        h = dist / rad - 1.0
        g = (h[1:] - (1.0 - gam) * h[:-1]) * act
        # slacks on the rows the nominal point misses (all rows once that QP was infeasible):
        # a slack at its bound carries the penalty's multiplier rho_1, and many such large
        # multipliers are what slows ADMM down, so satisfied rows stay hard
        soft_rows = (g < cfg.cbf_margin) if not soft else self._true_g
        s_bar = np.maximum(0.0, -g)

        # ---- A values (order as in _build_patterns)
        av = self._A_var
        m = 4 * (n - 1)
        dyn = av[:m].reshape(n - 1, 4)
        dyn[:, 0] = sth[1:] * xs[1:]
        dyn[:, 1] = -a * cth[1:]
        dyn[:, 2] = -cth[1:] * xs[1:]
        dyn[:, 3] = -a * sth[1:]
        du = av[m : m + 2 * n].reshape(n, 2)
        du[:, 0] = -b * cth
        du[:, 1] = -b * sth
        m += 2 * n
        gx, gy = nx * (act / rad), ny * (act / rad)
        nxt = av[m : m + 2 * n * k].reshape(n, k, 2)
        nxt[..., 0] = gx[1:]
        nxt[..., 1] = gy[1:]
        m += 2 * n * k
        cur = av[m:].reshape(n - 1, k, 2)
        cur[..., 0] = -(1.0 - gam) * gx[1:-1]
        cur[..., 1] = -(1.0 - gam) * gy[1:-1]
        self._Ax[self._A_var_pos] = av

        # ---- Hessian of the Lagrangian, per stage, convexified
        pv = self._P_stage  # constant cost parts preset; Lagrangian parts added here
        if y is not None:
            yd = y[: 4 * n].reshape(n, 4)
            yx, yy = yd[1:, 0], yd[1:, 1]
            h3 = self._h3_cost.copy()
            h3[:, 0, 0] += (yx * cth[1:] + yy * sth[1:]) * xs[1:]
            h3[:, 0, 1] = h3[:, 1, 0] = a * (yx * sth[1:] - yy * cth[1:])
            h3[:, 0, 2] = h3[:, 2, 0] = b * (yx * sth[1:] - yy * cth[1:])
            yc = y[lay.r_cbf[0, 0] :].reshape(n, k) * act
            # weight of h at S_m: y[m-1] (as S_(q+1)) - (1-gamma) y[m] (as S_q)
            wgt = yc.copy()
            wgt[:-1] -= (1.0 - gam) * yc[1:]
            wgt /= rad * dist[1:]
            # Hessian of ||p - p_j|| / r: (I - n n^T) / (r d)
            hp = self._hp_cost.copy()
            nx1, ny1 = nx[1:], ny[1:]
            hp[:, 0, 0] += np.sum(wgt * (1.0 - nx1 * nx1), axis=1)
            hp[:, 1, 1] += np.sum(wgt * (1.0 - ny1 * ny1), axis=1)
            off = -np.sum(wgt * nx1 * ny1, axis=1)
            hp[:, 0, 1] = hp[:, 1, 0] = off
            hp = _clip_psd(hp, cfg.hessian_floor)
            h3 = _clip_psd(h3, cfg.hessian_floor)
            pv[self._pp_xx] = hp[:, 0, 0]
            pv[self._pp_xy] = hp[:, 0, 1]
            pv[self._pp_yy] = hp[:, 1, 1]
            pv[self._pp_h3] = h3[:, self._iu3[0], self._iu3[1]].ravel()
        else:
            pv[:] = self._P_stage_cost
        self._Px[self._P_pos] = pv

        # ---- gradient of the objective at the nominal point
        qv = self._q
        gs = qv[: 4 * n].reshape(n, 4)
        np.multiply(prob.w1 * 2.0, s[1:] - prob.ref, out=gs)
        gs[-1] += 2.0 * prob.w2 * (s[-1] - prob.target)
        gu = qv[4 * n : 6 * n].reshape(n, 2)
        np.multiply(prob.r * 2.0, u - prob.u_ref, out=gu)
        # exact penalty rho_1 s + rho_2/2 s^2 at s = s_bar + ds; none on hard rows
        qv[6 * n :] = np.where(soft_rows, prob.rho1 + prob.rho2 * s_bar, 0.0).ravel()

        # ---- bounds of the delta QP (row blocks are contiguous: see _Layout)
        lo, hi, sl = self._l, self._u, self._slices
        lo[sl["v"]] = lim.v_sag_min - s[1:, 3]
        hi[sl["v"]] = lim.v_sag_max - s[1:, 3]
        ul, uh = lo[sl["u"]].reshape(n, 2), hi[sl["u"]].reshape(n, 2)
        ul[:, 0] = lim.u_f_min - u[:, 0]
        uh[:, 0] = lim.u_f_max - u[:, 0]
        ul[:, 1] = -lim.dth_max - u[:, 1]
        uh[:, 1] = lim.dth_max - u[:, 1]
        # s = s_bar + ds >= 0; hard rows fix it at zero
        lo[sl["e"]] = np.where(soft_rows, -s_bar, 0.0).ravel()
        hi[sl["e"]] = np.where(soft_rows, _INF, 0.0).ravel()
        com = a * s[:-1, 3] - coef.c * u[:, 0]
        lo[sl["com"]] = -lim.com_offset_max - com
        hi[sl["com"]] = lim.com_offset_max - com
        cl = (cfg.cbf_margin - g - np.where(soft_rows, s_bar, 0.0)).ravel()
        cl[self._cbf_off_rows(act)] = -_INF
        lo[sl["cbf"]] = cl
        # guard against round-off making l > u on rows that are exactly satisfied
        np.minimum(lo, hi, out=lo)
        if self._qp is not None:
            self._qp.update(qv, lo, hi, self._Px, self._Ax)

    def _cbf_off_rows(self, act: np.ndarray) -> np.ndarray:
        """Flat CBF row mask (N*k,) of padded pedestrians (their rows are never active)."""
        key = act.tobytes()
        cached = self._off_cache.get(key)
        if cached is None:
            cached = np.tile(act <= 0, self._lay.n)
            self._off_cache[key] = cached
        return cached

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
        h = prob.h_values(s)[1:]
        min_h = float(np.min(h)) if h.size else math.inf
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


def _clip_psd(blocks: np.ndarray, floor: float) -> np.ndarray:
    """Per-block eigenvalue clipping (batched symmetric eigendecomposition) of the blocks
    that are not already positive definite (Sylvester's criterion, checked vectorised)."""
    if blocks.shape[-1] == 2:
        return _clip_psd_2x2(blocks, floor)
    m1 = blocks[:, 0, 0]
    m2 = m1 * blocks[:, 1, 1] - blocks[:, 0, 1] ** 2
    bad = (m1 < floor) | (m2 < floor * floor) | (np.linalg.det(blocks) < floor**3)
    if not bad.any():
        return blocks
    out = blocks.copy()
    lam, vec = np.linalg.eigh(blocks[bad])
    lam = np.maximum(lam, floor)
    out[bad] = np.einsum("...ij,...j,...kj->...ik", vec, lam, vec)
    return out


def _clip_psd_2x2(blocks: np.ndarray, floor: float) -> np.ndarray:
    """Closed-form eigenvalue clipping of symmetric 2x2 blocks."""
    a, b, c = blocks[:, 0, 0], blocks[:, 0, 1], blocks[:, 1, 1]
    mid, rad = 0.5 * (a + c), np.hypot(0.5 * (a - c), b)
    lo, hi = mid - rad, mid + rad
    if np.all(lo >= floor):
        return blocks
    # eigenvector of the larger eigenvalue: angle phi with tan(2 phi) = 2b / (a - c)
    phi = 0.5 * np.arctan2(2.0 * b, a - c)
    cs, sn = np.cos(phi), np.sin(phi)
    l1, l2 = np.maximum(hi, floor), np.maximum(lo, floor)
    out = np.empty_like(blocks)
    out[:, 0, 0] = l1 * cs * cs + l2 * sn * sn
    out[:, 1, 1] = l1 * sn * sn + l2 * cs * cs
    out[:, 0, 1] = out[:, 1, 0] = (l1 - l2) * cs * sn
    return out
