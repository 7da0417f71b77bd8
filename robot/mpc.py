"""Reduced-order MPC step planner for Digit: LIP step map, discrete CBF, OSQP sequential QP.

The middle layer of Shamsah & Zhao (Sec. III-A).  Every walking step (0.4 s) the planner takes
the robot's LIP state, the social planner's waypoints, the goal and the pedestrians, and plans
``N`` steps of foot placement ``u_f`` and heading change ``u_dth`` (the program is written out
in :mod:`robot.mpc_problem` and docs/mpc.md).  The low level walks the first step with the
commanded end-of-step sagittal velocity ``v_sag_cmd`` and heading change ``dth_cmd``.

Solver: a sequential QP in OSQP.  The sparse QP is set up once; every iteration updates the
values of P, q, A, l, u in place and warm-starts primal (zero step) and dual (the last QP's
multipliers; shifted by one stage between calls).  P is the Hessian of the Lagrangian built
from the QP duals, made convex per stage by eigenvalue clipping; each step is accepted by a
backtracking line search on the true objective (rollout of the nonlinear step map, exact L1
penalty on CBF violation).  A slack with a heavy penalty keeps every QP feasible; if OSQP still
fails the result is a safe-stop plan (decelerate within bounds, no heading change) with
``status = "safe_stop"``.  No call raises for numerical reasons and no result holds NaN.

Example:
    >>> import numpy as np
    >>> from robot.lip import LipState, advance
    >>> from robot.mpc import StepPlanner
    >>> planner = StepPlanner()
    >>> state = LipState(x=0.0, y=0.0, theta=0.0, xdot=0.5)
    >>> path = np.column_stack([0.18 * np.arange(1, 9), np.zeros(8)])
    >>> peds = np.array([[2.5, 0.5, -0.5, 0.0]])          # x, y, vx, vy (world)
    >>> res = planner.solve(state, path, goal_world=np.array([5.0, 0.0]), pedestrians=peds)
    >>> res.status in ("solved", "max_iter")
    True
    >>> bool(res.min_h >= 0.0)
    True
    >>> nxt = advance(state, res.u_f[0], res.u_dth[0])  # the `lip` backend's step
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

__all__ = ["MpcConfig", "MpcResult", "StepPlanner", "safe_stop_inputs"]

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

    @property
    def footsteps(self) -> np.ndarray:
        """World positions of the N planned stance feet (N, 2): p_q + [cos, sin](th_q) u_f,q."""
        th = self.states[:-1, 2]
        return self.states[:-1, :2] + self.u_f[:, None] * np.column_stack([np.cos(th), np.sin(th)])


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
        self._Px = np.zeros(self._P.nnz)

        # bounds, rewritten in place at every linearisation
        self._l = np.full(lay.nrow, -np.inf)
        self._u = np.full(lay.nrow, np.inf)
        self._inf_rows = np.zeros(lay.nrow, dtype=bool)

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
        self._solver = None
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
            warm_starting=True,
            rho=self._rho0,
        )

    # ------------------------------------------------------------------ public API
    def reset(self) -> None:
        """Drop the warm start (a new episode); so
        the same inputs after a reset give bitwise the same plan (OSQP is set up afresh, once
        per episode)."""
        self._u_warm: np.ndarray | None = None
        self._y_warm: np.ndarray | None = None
        self._soft_next = False
        self._bound_before: frozenset[int] = frozenset()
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
            res = self._maybe_restart(prob, self._sqp(prob), fresh=False)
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
        g = prob.cbf_values(rollout(prob.s0, np.column_stack([res.u_f, res.u_dth]), self.limits))
        rows = np.min(g, axis=0) < 10.0 * self.config.cbf_margin + 1e-2
        return frozenset(int(i) for i in prob.ped_index[rows[: len(prob.ped_index)]])

    def _maybe_restart(self, prob: MpcProblem, res: MpcResult, fresh: bool) -> MpcResult:
        """Restart from turning right / left when a pedestrian starts to bind (a new
        encounter: which side to pass is decided then, later steps keep it by warm start) or
        when the plan needs slack; ``fresh`` treats every binding pedestrian as new."""
        mode = self.config.restarts
        if self.config.rti or mode == "never" or res.status == "safe_stop":
            return res
        binding = self._binding(prob, res)
        new = binding if fresh else binding - self._bound_before
        wants = (res.status == "slack" and (fresh or not self._slack_before)) or (
            mode == "active" and bool(new)
        )
        if wants:
            res = self._restart_to_escape(prob, res)
            binding = self._binding(prob, res)
        self._bound_before = binding
        self._slack_before = res.status == "slack"
        return res

    def _restart_to_escape(self, prob: MpcProblem, first: MpcResult) -> MpcResult:
        """The CBF is non-convex: head-on, its linearisation sees no gain in turning and the
        SQP can stall on the line with slack.  Restart from turning right, then left, and keep
        the plan with the lowest objective."""
        best, best_warm = first, (self._u_warm, self._y_warm)
        n, dth = self._lay.n, self.limits.dth_max
        for sign in (-1.0, 1.0):
            u0 = prob.u_ref.copy()
            u0[: max(1, n // 2), 1] = sign * dth
            u0[max(1, n // 2) :, 1] = 0.0
            res = self._sqp(prob, (u0, None))
            if res.cost < best.cost - 1e-9:
                best, best_warm = res, (self._u_warm, self._y_warm)
        best.iterations = first.iterations + (best.iterations if best is not first else 0)
        self._u_warm, self._y_warm = best_warm
        self._soft_next = best.max_slack > self.config.slack_tol
        return best

    def peek_initial_inputs(self, prob: MpcProblem) -> np.ndarray:
        """The initial input guess (N, 2) the next call would start from (benchmarks)."""
        u, _ = self._initial_inputs(prob)
        return project_inputs(prob.s0[3], u, self.limits, self._coef)

    # ------------------------------------------------------------------ SQP
    def _initial_inputs(self, prob: MpcProblem) -> tuple[np.ndarray, np.ndarray | None]:
        """The previous plan shifted by one step (last input repeated) and its shifted duals;
        the reference inputs on a cold start."""
        if self._u_warm is None:
            return prob.u_ref.copy(), None
        u = np.concatenate([self._u_warm[1:], self._u_warm[-1:]])
        y = None if self._y_warm is None else self._shift_duals(self._y_warm)
        return u, y

    def _shift_duals(self, y: np.ndarray) -> np.ndarray:
        lay = self._lay
        out = y.copy()
        for rows in (lay.r_dyn, lay.r_v, lay.r_u, lay.r_e, lay.r_com, lay.r_cbf):
            r = rows.reshape(lay.n, -1)
            out[r[:-1].ravel()] = y[r[1:].ravel()]
        return out

    def _sqp(
        self, prob: MpcProblem, start: tuple[np.ndarray, np.ndarray | None] | None = None
    ) -> MpcResult:
        cfg, lay, lim, coef = self.config, self._lay, self.limits, self._coef
        k = lay.k
        u_bar, y = self._initial_inputs(prob) if start is None else start
        u_bar = project_inputs(prob.s0[3], u_bar, lim, coef)
        s_bar = rollout(prob.s0, u_bar, lim)
        merit = prob.objective(s_bar, u_bar)
        max_iter = 1 if cfg.rti else max(1, cfg.max_iter)
        iters = qp_iters = 0
        converged = False
        z_warm = np.zeros(lay.nvar)
        soft = self._soft_next
        for _ in range(max_iter):
            for _attempt in range(2):
                self._load_qp(prob, s_bar, u_bar, y, soft)
                self._solver.warm_start(x=z_warm, y=y if y is not None else np.zeros(lay.nrow))
                out = self._solver.solve(raise_error=False)
                qp_iters += int(out.info.iter)
                solved = out.info.status_val in _OSQP_SOLVED and np.all(np.isfinite(out.x))
                if soft or solved:
                    break
                # the hard CBF rows are infeasible (or OSQP could not tell): slack them
                soft, y = True, None
            iters += 1
            if out.info.status_val not in _OSQP_USABLE or not np.all(np.isfinite(out.x)):
                if iters == 1:
                    return self._safe_stop(LipState.from_array(prob.s0), prob, iters, qp_iters)
                break
            dz, y = out.x, out.y.copy()
            du = dz[lay.iU]
            slope = float(self._q @ dz)
            if slope >= -cfg.tol_cost * (1.0 + abs(merit)):
                converged = True  # (almost) no descent left: a KKT point of the program
                break
            alpha, accepted = 1.0, False
            for _ls in range(cfg.line_search_steps):
                u_try = project_inputs(prob.s0[3], u_bar + alpha * du, lim, coef)
                s_try = rollout(prob.s0, u_try, lim)
                m_try = prob.objective(s_try, u_try)
                if m_try <= merit + cfg.armijo * alpha * slope:
                    accepted = True
                    break
                alpha *= 0.5
            if not accepted:
                converged = True
                break
            step = float(np.max(np.abs(u_try - u_bar)))
            u_bar, s_bar, merit = u_try, s_try, m_try
            if step < cfg.tol:
                converged = True
                break
        self._u_warm, self._y_warm = u_bar.copy(), y
        g = prob.cbf_values(s_bar)
        max_slack = float(np.max(np.maximum(0.0, -g))) if k and np.any(prob.active) else 0.0
        self._soft_next = max_slack > cfg.slack_tol  # still infeasible next step, most likely
        if max_slack > cfg.slack_tol:
            status = "slack"
        else:
            status = "solved" if converged or cfg.rti else "max_iter"
        return self._result(prob, s_bar, u_bar, status, iters, qp_iters, merit, max_slack)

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
        penalty's multipliers (rho_1 on every slack bound) are what makes ADMM slow, so the
        slacks are only switched on when the hard rows are infeasible."""
        cfg, lay, lim, coef = self.config, self._lay, self.limits, self._coef
        n, k = lay.n, lay.k
        a, b = coef.a, coef.b
        th = s[:-1, 2]  # headings of the steps q = 0..N-1
        cth, sth = np.cos(th), np.sin(th)
        xs = a * s[:-1, 3] + b * u[:, 0]  # CoM advance of each step

        # ---- CBF values and gradients
        d = s[:, None, :2] - prob.peds  # (N+1, k, 2)
        dist = np.sqrt(np.einsum("qkc,qkc->qk", d, d))
        dist = np.maximum(dist, 1e-9)
        h = dist / prob.radius - 1.0
        nrm = d / dist[..., None]  # unit vectors
        grad = nrm / prob.radius
        act = prob.active
        g = (h[1:] - (1.0 - prob.gamma) * h[:-1]) * act
        s_bar = np.maximum(0.0, -g) if soft else np.zeros_like(g)

        # ---- A values (order as in _build_patterns)
        dyn_state = np.column_stack(
            [sth[1:] * xs[1:], -cth[1:] * a, -cth[1:] * xs[1:], -sth[1:] * a]
        )
        dyn_u = np.column_stack([-cth * b, -sth * b])
        cbf_next = grad[1:] * act[None, :, None]
        cbf_cur = -(1.0 - prob.gamma) * grad[1:-1] * act[None, :, None]
        self._Ax[self._A_var_pos] = np.concatenate(
            [dyn_state.ravel(), dyn_u.ravel(), cbf_next.ravel(), cbf_cur.ravel()]
        )

        # ---- Hessian of the Lagrangian, per stage, convexified
        w1, w2, r = prob.w1, prob.w2, prob.r
        hp = np.zeros((n, 2, 2))
        hp[:, 0, 0] = 2 * w1[0]
        hp[:, 1, 1] = 2 * w1[1]
        hp[-1, 0, 0] += 2 * w2[0]
        hp[-1, 1, 1] += 2 * w2[1]
        h3 = np.zeros((n - 1, 3, 3))
        h3[:, 0, 0] = 2 * w1[2]
        h3[:, 1, 1] = 2 * w1[3]
        h3[:, 2, 2] = 2 * r[0]
        if y is not None:
            yd = y[lay.r_dyn]  # (N, 4)
            yx, yy = yd[1:, 0], yd[1:, 1]
            h3[:, 0, 0] += yx * cth[1:] * xs[1:] + yy * sth[1:] * xs[1:]
            h3[:, 0, 1] = yx * sth[1:] * a - yy * cth[1:] * a
            h3[:, 0, 2] = yx * sth[1:] * b - yy * cth[1:] * b
            h3[:, 1, 0] = h3[:, 0, 1]
            h3[:, 2, 0] = h3[:, 0, 2]
            yc = y[lay.r_cbf] * act  # (N, k)
            # weight of h at S_m: y[m-1] (as S_(q+1)) - (1-gamma) y[m] (as S_q)
            wgt = yc.copy()
            wgt[:-1] -= (1.0 - prob.gamma) * yc[1:]
            outer = np.einsum("qki,qkj->qkij", nrm[1:], nrm[1:])
            hh = (np.eye(2) - outer) / (prob.radius * dist[1:, :, None, None])
            hp += np.einsum("qk,qkij->qij", wgt, hh)
            hp = _clip_psd(hp, cfg.hessian_floor)
            h3 = _clip_psd(h3, cfg.hessian_floor)
        th_last = np.array([2 * (w1[2] + w2[2]), 2 * (w1[3] + w2[3])])
        iu = np.triu_indices(3)
        self._Px[self._P_pos] = np.concatenate(
            [
                _stage_values(hp, h3, iu, th_last),
                [2 * r[0]],
                np.full(n, 2 * r[1]),
                np.full(n * k, prob.rho2),
            ]
        )

        # ---- gradient of the objective at the nominal point
        e = s[1:] - prob.ref
        gs = 2 * w1 * e
        gs[-1] += 2 * w2 * (s[-1] - prob.target)
        gu = 2 * r * (u - prob.u_ref)
        ge = prob.rho1 + prob.rho2 * s_bar if soft else np.zeros_like(g)
        self._q = np.concatenate([gs.ravel(), gu.ravel(), ge.ravel()])

        # ---- bounds of the delta QP
        lo, hi = self._l, self._u
        lo[lay.r_dyn.ravel()] = 0.0
        hi[lay.r_dyn.ravel()] = 0.0
        lo[lay.r_v] = lim.v_sag_min - s[1:, 3]
        hi[lay.r_v] = lim.v_sag_max - s[1:, 3]
        lo[lay.r_u[:, 0]] = lim.u_f_min - u[:, 0]
        hi[lay.r_u[:, 0]] = lim.u_f_max - u[:, 0]
        lo[lay.r_u[:, 1]] = -lim.dth_max - u[:, 1]
        hi[lay.r_u[:, 1]] = lim.dth_max - u[:, 1]
        lo[lay.r_e.ravel()] = -s_bar.ravel()
        hi[lay.r_e.ravel()] = np.inf if soft else 0.0
        com = a * s[:-1, 3] - coef.c * u[:, 0]
        lo[lay.r_com] = -lim.com_offset_max - com
        hi[lay.r_com] = lim.com_offset_max - com
        cl = cfg.cbf_margin - g - s_bar
        cl = np.where(act[None, :] > 0, cl, -np.inf)
        lo[lay.r_cbf.ravel()] = cl.ravel()
        # guard against round-off making l > u on rows that are exactly satisfied
        np.minimum(lo, hi, out=lo)
        if self._solver is not None:
            self._solver.update(q=self._q, l=lo, u=hi, Px=self._Px, Ax=self._Ax)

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
    """Per-block eigenvalue clipping (batched symmetric eigendecomposition)."""
    lam, vec = np.linalg.eigh(blocks)
    if np.all(lam >= floor):
        return blocks
    lam = np.maximum(lam, floor)
    return np.einsum("...ij,...j,...kj->...ik", vec, lam, vec)


def _stage_values(
    hp: np.ndarray, h3: np.ndarray, iu: tuple[np.ndarray, np.ndarray], th_last: np.ndarray
) -> np.ndarray:
    """P values of the stage blocks in pattern order (per stage: xx, xy, yy, then the
    (th, xdot, u_f) upper triangle, or the terminal (th, xdot) diagonal)."""
    n = hp.shape[0]
    pos = np.column_stack([hp[:, 0, 0], hp[:, 0, 1], hp[:, 1, 1]])
    tri = h3[:, iu[0], iu[1]]  # (N-1, 6)
    body = np.concatenate([pos[:-1], tri], axis=1).ravel()
    last = np.concatenate([pos[-1], th_last])
    del n
    return np.concatenate([body, last])
