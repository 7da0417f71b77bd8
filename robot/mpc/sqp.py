"""The sequential QP: linearise, solve the QP, line search on the true objective, repeat.

Each iteration linearises the program at the current rollout, solves the delta QP (the form
of ``MpcConfig.qp_form``: :mod:`robot.mpc.condensed` or :mod:`robot.mpc.sparse`), warm-started
with the last QP's duals, and accepts the step by a backtracking line search on the true
objective (rollout of the nonlinear step map, exact penalty on CBF violation), so iterates are
dynamically feasible and the linear bounds hold exactly.  CBF rows are hard except those the
current iterate misses, which get slacks with the exact penalty (every row does once the hard
rows are infeasible).  A failed first QP gives a safe-stop plan (decelerate within bounds, no
heading change); no call holds NaN.

Example:
    >>> import numpy as np
    >>> from robot.lip import LipState
    >>> from robot.mpc import MpcConfig, build_problem
    >>> cfg = MpcConfig()
    >>> path = np.column_stack([0.2 * np.arange(1, 9), np.zeros(8)])
    >>> prob = build_problem(LipState(0, 0, 0, 0.5), path, path[-1], np.zeros((0, 4)), cfg)
    >>> sqp = SequentialQp(cfg)
    >>> sqp.reset()
    >>> sqp.solve(prob).status
    'solved'
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from robot.limits import DEFAULT_LIMITS, LocomotionLimits
from robot.lip import LipState, rollout, steady_step_length, step_coefficients, wrap_angle
from robot.mpc.condensed import CondensedQp
from robot.mpc.config import MpcConfig
from robot.mpc.curvature import negative_curvature, row_entries
from robot.mpc.kernels import line_search, min_h, objective, project_rollout, start_point
from robot.mpc.lateral import lateral_array, lateral_rollout
from robot.mpc.layout import NU, NX, as_block
from robot.mpc.problem import MpcProblem, build_problem, kernel_limits
from robot.mpc.rate_rows import same_pieces
from robot.mpc.result import MpcResult, safe_stop_inputs
from robot.mpc.sagittal_lag import lagged_safe_stop
from robot.mpc.sparse import SparseQp
from robot.mpc.sqp_kernel import FIRST_QP_FAILED, sqp_iterations

# (inputs (N, 3), the QP duals that go with them or None): where an SQP starts from
Start = tuple[np.ndarray, np.ndarray | None]


class SequentialQp:
    """The SQP of one planner: its QP form and solver, and the warm start between calls.

    Args:
        config: weights and solver settings.
        limits: Digit's envelope.
        on_failure: called when a QP fails and the plan is a safe stop (the planner drops
            everything it learnt: warm start, restart memory, the solver's state); default:
            :meth:`reset`.
    """

    def __init__(
        self,
        config: MpcConfig,
        limits: LocomotionLimits = DEFAULT_LIMITS,
        on_failure: Callable[[], None] | None = None,
    ) -> None:
        self.config = config
        self.limits = limits
        self.horizon, self.n_pedestrians = config.horizon, config.n_pedestrians
        self.coef = step_coefficients(limits)
        self.bounds, self.coef4 = kernel_limits(limits, self.coef)
        form = CondensedQp if config.qp_form == "condensed" else SparseQp
        self.qp: CondensedQp | SparseQp = form(config, limits)
        self.on_failure = on_failure if on_failure is not None else self.reset
        self.warm: Start = (None, None)  # the last plan's inputs and duals
        # A's entries by (row, column), for the check at a stopping point (curvature.py)
        a = self.qp.A
        cols = np.repeat(np.arange(a.shape[1]), np.diff(a.indptr))
        self._a_by_row = row_entries(a.indices, cols, a.shape[0])
        self._cbf_rows = as_block(self.qp.layout.cbf_rows)  # (one block of rows: a slice)

    def reset(self) -> None:
        """Drop the warm start and set the QP solver up afresh, on a representative
        linearisation: OSQP equilibrates the data at set-up and keeps that scaling for every
        later in-place update, so dummy values here would leave every solve badly scaled."""
        self.warm = (None, None)
        c, lim = self.config, self.limits
        n, k = self.horizon, self.n_pedestrians
        v = 0.5 * lim.v_sag_max
        step = float(steady_step_length(v, lim))
        path = np.column_stack([step * np.arange(1, n + 1), np.zeros(n)])
        ang = np.linspace(-0.6, 0.6, max(k, 1))[:k]
        peds = np.column_stack(
            [2.0 + np.cos(ang), 1.2 * np.sin(ang), -0.5 * np.ones(k), np.zeros(k)]
        )
        prob = build_problem(LipState(0.0, 0.0, 0.0, v), path, path[-1], peds, c, lim)
        u = prob.u_ref.copy()
        self.qp.set_up(prob.kernel_arrays, rollout(prob.s0, u[:, :2], lim), u)

    @property
    def cold(self) -> bool:
        """Whether there is no previous plan to start from."""
        return self.warm[0] is None

    # ------------------------------------------------------------------ starts
    def initial_inputs(self, prob: MpcProblem) -> Start:
        """The previous plan shifted by one step and its shifted duals; the reference inputs
        on a cold start.  A few cheap variants (the new last input: repeated, the reference,
        the reference without turning; on a cold start: turning right or left first) are
        rolled out and the one with the lowest objective is kept: a start that already
        respects the CBF saves QPs, and in RTI mode it is most of the accuracy."""
        u, _, _, _, y = self.start_point(prob)
        return u, y

    def start_point(
        self, prob: MpcProblem
    ) -> tuple[np.ndarray, np.ndarray, float, np.ndarray, np.ndarray | None]:
        """:meth:`initial_inputs` with the start's rollout, objective and CBF values: (u, s,
        objective, g, y), in one compiled call (kernels.start_point)."""
        n, k = self.horizon, self.n_pedestrians
        u_warm, y_warm = self.warm
        warm = u_warm is not None
        u, s, g = np.empty((n, NU)), np.empty((n + 1, NX)), np.empty((n, k))
        merit = start_point(prob.s0, u_warm if warm else prob.u_ref, warm, self.limits.dth_max,
                            self.bounds, self.coef4, *prob.kernel_arrays, u, s, g)  # fmt: skip
        # duals shifted by one stage (each block's last stage keeps its own)
        y = None if (not warm or y_warm is None) else y_warm[self.qp.shifted_rows]
        return u, s, float(merit), g, y

    # ------------------------------------------------------------------ evaluation
    def feasible_rollout(
        self, s0: np.ndarray, u: np.ndarray, lat: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(inputs holding every linear bound, their rollout with the lateral drift of ``lat``),
        in one compiled pass."""
        u_out = np.empty((self.horizon, NU))
        s_out = np.empty((self.horizon + 1, NX))
        project_rollout(s0, np.ascontiguousarray(u, dtype=float), self.bounds, self.coef4,
                        lat, u_out, s_out)  # fmt: skip
        return u_out, s_out

    def rollout(self, prob: MpcProblem, u: np.ndarray) -> np.ndarray:
        """The rollout from ``prob``'s start of inputs that hold the bounds."""
        return self.feasible_rollout(prob.s0, u, prob.lateral)[1]

    def evaluate(self, prob: MpcProblem, s: np.ndarray, u: np.ndarray) -> tuple[float, np.ndarray]:
        """(objective with the least slack, CBF values g (N, k); +inf for padding)."""
        g = np.empty((self.horizon, self.n_pedestrians))
        cost = objective(s, u, *prob.kernel_arrays, g)
        return float(cost), g

    # ------------------------------------------------------------------ the loop
    def solve(
        self, prob: MpcProblem, start: Start | None = None, max_iter: int | None = None,
        candidate: bool = False,
    ) -> MpcResult:  # fmt: skip
        """SQP iterations from ``start`` (default: :meth:`initial_inputs`); leaves the plan
        (and its duals) as the next warm start.

        ``candidate``: a trial beside a plan the caller already has (a restart, a penalty
        retry).  If its first QP fails, the result is a safe stop that the caller discards:
        ``on_failure`` is not called and the warm start is left as it was (a failure there
        used to reset the planner in the middle of a restart, which then refined from the
        reset's empty warm start and raised)."""
        cfg, qp = self.config, self.qp
        if start is None:
            u_bar, s_bar, merit, g_bar, y = self.start_point(prob)
        else:
            (u_bar, y), merit = start, math.nan
        if not math.isfinite(merit):  # a given start (or no finite candidate): projected here
            u_bar, s_bar = self.feasible_rollout(prob.s0, u_bar, prob.lateral)
            merit, g_bar = self.evaluate(prob, s_bar, u_bar)
        g_min = g_bar.min(initial=np.inf)  # (updated with g_bar)
        if max_iter is None:
            max_iter = 1 if cfg.rti else max(1, cfg.max_iter)
        iters = qp_iters = 0
        converged = False
        arrays = prob.kernel_arrays
        soft = False  # hard rows, slacks only where the nominal point misses
        # a QP solved to the tight tolerance after a failed line search; an exact back end's
        # answers are precise already
        exact = bool(getattr(qp.backend, "exact", False))
        precise = exact
        escapes = 0  # steps along negative curvature taken (leave_saddle)
        # DAQP on the condensed form: the iterations in one compiled call (sqp_kernel.py,
        # bitwise this loop's); None: the loop below
        compiled = self._compiled_iterations() if exact else None
        while True:
            if compiled is not None:
                fixed, zero_y = compiled
                (outcome, u_bar, s_bar, merit, g_bar, y_out, have_y, soft, iters, qp_iters,
                 converged, qp.convex) = sqp_iterations(
                    prob.s0, np.ascontiguousarray(u_bar), np.ascontiguousarray(s_bar),
                    float(merit), np.ascontiguousarray(g_bar), zero_y if y is None else y,
                    y is not None, soft, iters, qp_iters, max_iter, *fixed[:4], tuple(arrays),
                    zero_y, *fixed[4:],
                )  # fmt: skip
                y = y_out if have_y else None
                if outcome == FIRST_QP_FAILED:
                    return self.safe_stop(LipState.from_array(prob.s0), prob, iters, qp_iters,
                                          notify=not candidate)  # fmt: skip
            for _ in range(0 if compiled is not None else max_iter - iters):
                for _attempt in range(2):
                    if exact:  # (one compiled call with DAQP: condensed_daqp.py)
                        sol = qp.load_solve(arrays, s_bar, u_bar, y, soft)
                    else:
                        qp.load(arrays, s_bar, u_bar, y, soft)
                        if precise:
                            qp.set_precise(True)
                        sol = qp.solve(y)
                        if precise:
                            qp.set_precise(False)
                    qp_iters += sol.iterations
                    dz = sol.x
                    finite = math.isfinite(float(np.add.reduce(dz)))  # NaN / inf propagate
                    if soft or (sol.usable and finite):
                        break
                    # the hard rows are infeasible: every CBF row gets a slack
                    soft, y = True, None
                iters += 1
                if not sol.usable or not finite:
                    if iters == 1:
                        return self.safe_stop(LipState.from_array(prob.s0), prob, iters, qp_iters,
                                              notify=not candidate)  # fmt: skip
                    break
                y = sol.y
                du = qp.input_step(dz)
                slope = float(qp.q @ dz)
                violated = bool(g_min < -cfg.slack_tol)
                if slope >= -cfg.tol_cost * (1.0 + abs(merit)):
                    if violated and not soft:
                        soft, y = True, None  # stuck with violated rows: slacks on every row
                        continue
                    converged = True  # (almost) no descent left: a KKT point of the program
                    break
                u_try, s_try = np.empty_like(u_bar), np.empty_like(s_bar)
                g_try = np.empty_like(g_bar)
                alpha, m_try = line_search(
                    prob.s0, u_bar, np.ascontiguousarray(du), merit, slope, cfg.armijo,
                    cfg.line_search_steps, self.bounds, self.coef4, *arrays,
                    u_try, s_try, g_try,
                )  # fmt: skip
                accepted = alpha > 0.0
                if not accepted:
                    if violated and not soft:
                        soft, y = True, None
                        continue
                    if not precise:
                        # no descent along a direction that predicted some: the QP's answer was
                        # too coarse; the same point's QP is solved once more, precisely
                        precise = True
                        continue
                    converged = True
                    break
                step = float(np.max(np.abs(u_try - u_bar)))
                gain = merit - m_try
                s_before = s_bar
                u_bar, s_bar, merit, g_bar = u_try, s_try, m_try, g_try
                g_min = g_bar.min(initial=np.inf)
                if step < cfg.tol:
                    converged = True
                    break
                scale = 1.0 + abs(merit)
                if exact and alpha == 1.0 and cfg.tol_taken > 0.0 and (
                    soft or g_min >= -cfg.slack_tol
                ):
                    # an exact QP's objective is the model's predicted change: a full step that
                    # predicted little and gained what it predicted ends near a KKT point (the
                    # confirming QP would predict less still), so that QP is skipped
                    predicted = -sol.objective
                    if predicted < cfg.tol_taken * scale and (
                        abs(gain - predicted) <= cfg.taken_match * predicted
                    ):
                        converged = True
                        break
                    if abs(gain - predicted) < cfg.tol_model * scale and same_pieces(
                        prob.lateral, s_before, s_bar
                    ):
                        converged = True
                        break
                # a full step that gained (almost) nothing: after it the next QP's predicted
                # decrease would be smaller still, so that QP is skipped
                if alpha == 1.0 and gain < cfg.tol_gain * scale:
                    if g_min >= -cfg.slack_tol or soft:
                        converged = True
                        break
            # a stopping point of an exact back end: a KKT point, or a saddle whose negative
            # curvature along the active rows the clipped QPs do not see (curvature.py)
            if not (converged and exact and escapes < cfg.curvature_escapes and iters < max_iter
                    and y is not None):  # fmt: skip
                break
            found = self.leave_saddle(prob, s_bar, u_bar, merit, y, soft)
            if found is None:
                break
            u_bar, s_bar, merit, g_bar = found
            g_min = g_bar.min(initial=np.inf)
            escapes += 1
            converged = False
        self.warm = (u_bar, y)
        max_slack = float(np.max(np.maximum(0.0, -g_bar))) if self.n_pedestrians else 0.0
        if max_slack > cfg.slack_tol:
            status = "slack"
        else:
            status = "solved" if converged or cfg.rti else "max_iter"
        res = self.result(prob, s_bar, u_bar, status, iters, qp_iters, merit, max_slack)
        res.cbf_values = g_bar
        return res

    def _compiled_iterations(self) -> tuple[tuple, np.ndarray] | None:
        """sqp_iterations' arguments that stay the same between its calls (the stopping
        rules, the line search's, the fused QP call's), and the QP's zero duals; None where
        the QP is not linearised and solved in one compiled call (another back end or form)."""
        qp = self.qp
        if not isinstance(qp, CondensedQp):
            return None
        fused = qp.fused_call()
        if fused is None:
            return None
        c = self.config
        rules = (c.tol_cost, c.slack_tol, c.armijo, c.tol, c.tol_taken, c.taken_match,
                 c.tol_model, c.tol_gain)  # fmt: skip
        rules = tuple(float(v) for v in rules)
        fixed = (rules, int(c.line_search_steps), self.bounds, self.coef4, *fused, qp.tmat, qp.q)
        return fixed, qp.zero_duals

    def leave_saddle(
        self, prob: MpcProblem, s_bar: np.ndarray, u_bar: np.ndarray, merit: float,
        y: np.ndarray, soft: bool,
    ) -> tuple[np.ndarray, np.ndarray, float, np.ndarray] | None:  # fmt: skip
        """At a stopping point (s_bar, u_bar) with the last QP's duals ``y``: a point of lower
        merit along the most negative curvature of the Lagrangian there on the rows active in
        that QP (robot/mpc/curvature.py), both ways, by the line search; None when there is
        no such curvature (a local minimum) or it gains less than ``tol_gain``."""
        cfg, qp = self.config, self.qp
        h = getattr(qp, "h_raw", None)
        if h is None:  # (the sparse form keeps no Hessian before its clip)
            return None
        if qp.convex:  # the last QP's Hessian needed no clip: no curvature below the floor
            return None
        if not np.any(y[self._cbf_rows]):
            return None  # no CBF row binds: the saddles come from the CBF's curvature
        d = np.zeros(h.shape[0])
        # first on the last QP's Hessian (at the point before the last step: a few us), then,
        # where that curves down, on the Hessian here with these duals
        for reload in (False, True):
            if reload:
                qp.load(prob.kernel_arrays, s_bar, u_bar, y, soft)
            lam = negative_curvature(h, qp.a_values, *self._a_by_row, y, cfg.condensed_floor,
                                     d)  # fmt: skip
            if lam == 0.0:
                return None
        d *= cfg.curvature_step / max(float(np.max(np.abs(d))), 1e-12)
        du = qp.input_step(d)
        best = None
        for sign in (1.0, -1.0):
            u_try, s_try = np.empty_like(u_bar), np.empty((self.horizon + 1, NX))
            g_try = np.empty((self.horizon, self.n_pedestrians))
            alpha, m_try = line_search(
                prob.s0, u_bar, np.ascontiguousarray(sign * du), merit, 0.5 * lam * float(d @ d),
                cfg.armijo, cfg.line_search_steps, self.bounds, self.coef4, *prob.kernel_arrays,
                u_try, s_try, g_try,
            )  # fmt: skip
            if alpha > 0.0 and (best is None or m_try < best[2]):
                best = (u_try, s_try, m_try, g_try)
        if best is None or merit - best[2] < cfg.tol_gain * (1.0 + abs(merit)):
            return None
        return best

    # ------------------------------------------------------------------ results
    def result(
        self,
        prob: MpcProblem | None,
        s: np.ndarray,
        u: np.ndarray,
        status: str,
        iters: int,
        qp_iters: int,
        cost: float,
        max_slack: float,
    ) -> MpcResult:
        """The plan (s, u) as an MpcResult (heading wrapped; min h over ``prob``'s
        pedestrians, inf without a problem)."""
        states = s.copy()
        states[:, 2] = wrap_angle(states[:, 2])
        if prob is None:
            h, peds = math.inf, np.zeros(0, dtype=int)
        else:
            h, peds = float(min_h(s, prob.peds, prob.active, prob.radius)), prob.ped_index.copy()
        return MpcResult(
            u_f=u[:, 0].copy(),
            u_dth=u[:, 1].copy(),
            u_lat=u[:, 2].copy(),
            states=states,
            # with the sagittal lag (sagittal_lag.py) the low level is sent xdot_2
            v_sag_cmd=float(s[2 if self.config.sagittal_lag else 1, 3]),
            dth_cmd=float(u[0, 1]),
            v_lat_cmd=float(u[1, 2]),
            status=status,
            iterations=iters,
            qp_iterations=qp_iters,
            solve_time=0.0,
            min_h=h,
            cost=float(cost),
            max_slack=max_slack,
            pedestrians=peds,
            lateral_start=0.0 if prob is None else float(prob.lateral[0]),
        )

    def safe_stop(
        self, state: LipState, prob: MpcProblem | None, iters: int = 0, qp_iters: int = 0,
        notify: bool = True, lateral: tuple[float, float] = (0.0, 0.0),
        sagittal: float | None = None,
    ) -> MpcResult:  # fmt: skip
        """Decelerate within bounds, no heading change, no lateral motion beyond what is
        already commanded (``prob``'s, else ``lateral``); never NaN.  Calls ``on_failure``
        (unless ``notify`` is False)."""
        s0 = state.as_array() if isinstance(state, LipState) else np.asarray(state, dtype=float)
        s0 = np.where(np.isfinite(s0), s0, 0.0)
        if prob is not None:
            lat = prob.lateral
        else:
            lag = sagittal if self.config.sagittal_lag else None
            if self.config.sagittal_lag and lag is None:
                lag = float(s0[3])
            lat = lateral_array(
                self.limits, *lateral, enabled=self.config.lateral, sagittal=lag
            )
        u = safe_stop_inputs(s0[3], self.horizon, self.limits, lateral=float(lat[1]))
        u = lagged_safe_stop(u, float(s0[3]), lat, self.limits)  # a lagging xdot_1
        s = lateral_rollout(s0, u, lat, self.limits)
        if notify:
            self.on_failure()
        cost, max_slack = math.inf, 0.0
        if prob is not None:
            cost = prob.objective(s, u)
            g = prob.cbf_values(s)
            max_slack = float(np.max(np.maximum(0.0, -g))) if g.size else 0.0
        res = self.result(prob, s, u, "safe_stop", iters, qp_iters, cost, max_slack)
        res.lateral_start = float(lat[0])
        return res
