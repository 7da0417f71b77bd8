"""Independent solve of the step planner's nonlinear program with CasADi + IPOPT.

The peer of the OSQP sequential QP in tests and benchmarks/mpc_solve.py (the authors' own
code uses do-mpc with IPOPT).  The NLP is built once with the problem data as parameters, so
each solve is one IPOPT call on the program of :mod:`robot.mpc.problem` (same cost, same step
map, same bounds from robot/limits.py, same slacked CBF rows).  CasADi is an optional
dependency (extras ``test`` and ``bench``).

Example:
    >>> import numpy as np
    >>> from robot.lip import LipState
    >>> from robot.mpc import MpcConfig, build_problem
    >>> from robot.mpc.reference import IpoptStepPlanner
    >>> cfg = MpcConfig()
    >>> prob = build_problem(LipState(0, 0, 0, 0.5), np.column_stack([0.18 * np.arange(1, 9),
    ...     np.zeros(8)]), np.array([5.0, 0.0]), np.zeros((0, 4)), cfg)
    >>> sol = IpoptStepPlanner(cfg).solve(prob)
    >>> sol.success
    True
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from robot.limits import DEFAULT_LIMITS, LocomotionLimits
from robot.lip import step_coefficients
from robot.mpc.config import MpcConfig
from robot.mpc.layout import NU, NX
from robot.mpc.problem import MpcProblem
from robot.mpc.rate_rows import change_knots, last_turn
from robot.mpc.sagittal_lag import command_speeds, command_stage, fix_first_foot, lagged
from robot.mpc.turn_rows import turn_planes

# m/s over which the reference rounds the kinks of a region's lateral bound g (see
# _lateral_bound)
LATERAL_SMOOTHING = 1.0e-3


@dataclass
class IpoptSolution:
    states: np.ndarray  # (N+1, 4)
    inputs: np.ndarray  # (N, 3)
    slack: np.ndarray  # (N, k)
    cost: float  # the program's objective at the solution
    solve_time: float  # s, wall time of the IPOPT call
    success: bool
    status: str
    iterations: int


class IpoptStepPlanner:
    """CasADi + IPOPT on the step planner's program (parametrised, built once)."""

    def __init__(
        self,
        config: MpcConfig | None = None,
        limits: LocomotionLimits = DEFAULT_LIMITS,
        tol: float = 1e-8,
    ) -> None:
        import casadi as ca

        self.config = config if config is not None else MpcConfig()
        self.limits = limits
        cfg, lim = self.config, limits
        n, k = cfg.horizon, cfg.n_pedestrians
        coef = step_coefficients(lim)
        self._n, self._k = n, k
        planes, dth_max = turn_planes(lim)  # dth_max: the top of a region's turn bound

        S = ca.SX.sym("S", NX, n)  # S_1..S_N
        U = ca.SX.sym("U", NU, n)
        E = ca.SX.sym("E", k, n) if k else ca.SX(0, n)
        s0 = ca.SX.sym("s0", NX)
        ref = ca.SX.sym("ref", NX, n)
        target = ca.SX.sym("target", NX)
        uref = ca.SX.sym("uref", NU, n)
        peds = ca.SX.sym("peds", 2 * k, n + 1)
        active = ca.SX.sym("active", k) if k else ca.SX(0, 1)
        e0 = ca.SX.sym("e0")  # lateral drift velocity at the start of step 0 (robot.mpc.lateral)
        turn = ca.SX.sym("turn")  # the heading change commanded last (robot/mpc/rate_rows.py)
        drift = math.tanh(0.5 * lim.omega * lim.step_time) / lim.omega
        w1 = np.asarray(cfg.running_weights, dtype=float)
        w2 = np.asarray(cfg.terminal_weights, dtype=float)
        r = np.asarray([*cfg.input_weights, cfg.lateral_weight], dtype=float)

        cost = 0
        g, lbg, ubg = [], [], []
        prev = s0
        states = [s0]
        e_prev = e0
        g_lat = _lateral_bound(lim) if cfg.lateral else None
        changes = _change_bounds(lim)
        dth_prev, lat_prev = turn, None
        for q in range(n):
            cur = S[:, q]
            u = U[:, q]
            dx = coef.a * prev[3] + coef.b * u[0]
            dy = drift * (e_prev + u[2])
            e_prev = u[2]
            nxt = ca.vertcat(
                prev[0] + ca.cos(prev[2]) * dx - ca.sin(prev[2]) * dy,
                prev[1] + ca.sin(prev[2]) * dx + ca.cos(prev[2]) * dy,
                prev[2] + u[1],
                coef.c * prev[3] + coef.d * u[0],
            )
            g.append(cur - nxt)
            lbg += [0.0] * NX
            ubg += [0.0] * NX
            g.append(coef.a * prev[3] - coef.c * u[0])  # CoM offset at the end of the step
            lbg.append(-lim.com_offset_max)
            ubg.append(lim.com_offset_max)
            for a_i, b_i in planes:  # a region's coupled speed-turn rows (turn_rows.py)
                g += [u[1] - b_i * cur[3], u[1] + b_i * cur[3]]
                lbg += [-np.inf, -a_i]
                ubg += [a_i, np.inf]
            if g_lat is not None and q >= 1:  # |v_lat,q| <= g(kappa xdot_q), exactly
                bound = g_lat(prev[3])
                g += [u[2] - bound, u[2] + bound]
                lbg += [-np.inf, 0.0]
                ubg += [0.0, np.inf]
            if changes is not None:  # a region's change rows, at both ends of the step
                for xdot in (prev[3], cur[3]):
                    for value, before, r_of in ((u[1], dth_prev, changes[0]),
                                                (u[2], lat_prev, changes[1])):  # fmt: skip
                        if before is None or r_of is None:  # v_lat,0 is fixed
                            continue
                        bound = r_of(xdot)
                        g += [value - before - bound, value - before + bound]
                        lbg += [-np.inf, 0.0]
                        ubg += [0.0, np.inf]
            dth_prev, lat_prev = u[1], u[2]
            e = cur - ref[:, q]
            cost += ca.sum1(w1 * e * e)
            eu = u - uref[:, q]
            cost += ca.sum1(r * eu * eu)
            states.append(cur)
            prev = cur
        et = S[:, n - 1] - target
        cost += ca.sum1(w2 * et * et)
        radius, gamma = cfg.radius, cfg.gamma
        for q in range(n):
            for j in range(k):
                pa, pb = states[q], states[q + 1]
                ha = ca.sqrt((pa[0] - peds[2 * j, q]) ** 2 + (pa[1] - peds[2 * j + 1, q]) ** 2)
                hb = ca.sqrt(
                    (pb[0] - peds[2 * j, q + 1]) ** 2 + (pb[1] - peds[2 * j + 1, q + 1]) ** 2
                )
                hcbf = (hb / radius - 1.0) - (1.0 - gamma) * (ha / radius - 1.0)
                g.append(active[j] * hcbf + E[j, q])
                lbg.append(0.0)
                ubg.append(np.inf)
                cost += cfg.slack_l1 * E[j, q] + 0.5 * cfg.slack_l2 * E[j, q] ** 2
        x = ca.vertcat(ca.vec(S), ca.vec(U), ca.vec(E))
        p = ca.vertcat(s0, ca.vec(ref), target, ca.vec(uref), ca.vec(peds), active, e0, turn)
        nlp = {"x": x, "p": p, "f": cost, "g": ca.vertcat(*g)}
        opts = {
            "print_time": False,
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "ipopt.tol": tol,
            "ipopt.max_iter": 500,
        }
        self._solver = ca.nlpsol("mpc_ipopt", "ipopt", nlp, opts)
        self._lbg, self._ubg = np.array(lbg), np.array(ubg)
        lbx = np.full(x.shape[0], -np.inf)
        ubx = np.full(x.shape[0], np.inf)
        iS = np.arange(NX * n).reshape(n, NX)  # casadi vec is column-major: S[:, q] contiguous
        iU = NX * n + np.arange(NU * n).reshape(n, NU)
        iE = (NX + NU) * n + np.arange(k * n).reshape(n, k)
        lbx[iS[:, 3]], ubx[iS[:, 3]] = lim.v_sag_min, lim.v_sag_max
        lbx[iU[:, 0]], ubx[iU[:, 0]] = lim.u_f_min, lim.u_f_max
        lbx[iU[:, 1]], ubx[iU[:, 1]] = -dth_max, dth_max
        # |v_lat| <= v_lat_max (and a region's g above)
        vl = lim.v_lat_max if cfg.lateral else 0.0
        lbx[iU[:, 2]], ubx[iU[:, 2]] = -vl, vl
        lbx[iE.ravel()] = 0.0
        self._lbx, self._ubx = lbx, ubx
        self._iS, self._iU, self._iE = iS, iU, iE

    def solve(self, prob: MpcProblem, inputs0: np.ndarray | None = None) -> IpoptSolution:
        """Solve ``prob`` from the rollout of ``inputs0`` (default: the reference inputs; (N, 2)
        inputs get no lateral motion).  The first lateral input is fixed at ``prob``'s e_1, and
        with the sagittal lag the first foot placement (robot/mpc/sagittal_lag.py)."""
        from robot.mpc.lateral import lateral_rollout

        n, k = self._n, self._k
        u0 = prob.u_ref if inputs0 is None else np.asarray(inputs0, dtype=float)
        if u0.shape[1] == 2:
            u0 = np.column_stack([u0, np.zeros(n)])
        u0 = fix_first_foot(u0, float(prob.s0[3]), prob.lateral, self.limits)
        u0[0, 2] = prob.lateral[1]
        s_init = lateral_rollout(prob.s0, u0, prob.lateral, self.limits)
        x0 = np.zeros(self._lbx.shape[0])
        x0[self._iS] = s_init[1:]
        x0[self._iU] = u0
        x0[self._iE] = np.maximum(0.0, -np.nan_to_num(prob.cbf_values(s_init), posinf=0.0))
        pvec = np.concatenate(
            [
                prob.s0,
                prob.ref.ravel(),
                prob.target,
                prob.u_ref.ravel(),
                prob.peds.reshape(n + 1, 2 * k).ravel(),
                prob.active,
                prob.lateral[:1],
                [last_turn(prob.lateral)],
            ]
        )
        lbx, ubx = self._lbx.copy(), self._ubx.copy()
        lbx[self._iU[0, 2]] = ubx[self._iU[0, 2]] = prob.lateral[1]
        lbg, ubg = self._lbg, self._ubg
        if lagged(prob.lateral):  # u_f,0 fixed by xdot_1 already commanded (sagittal_lag.py)
            lbx[self._iU[0, 0]] = ubx[self._iU[0, 0]] = u0[0, 0]
            lbx[self._iS[0, 3]], ubx[self._iS[0, 3]] = -np.inf, np.inf
            lbg, ubg = lbg.copy(), ubg.copy()
            lbg[NX], ubg[NX] = -np.inf, np.inf  # step 0's CoM offset: only u_f,0 moves it
        q = command_stage(prob.lateral)  # the commanded speed near the one before (same file)
        if 0 <= q < n:
            lim = self.limits
            lbx[self._iS[q, 3]], ubx[self._iS[q, 3]] = command_speeds(
                prob.lateral, float(lim.v_sag_min), float(lim.v_sag_max)
            )
        t0 = time.perf_counter()
        out = self._solver(x0=x0, p=pvec, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        elapsed = time.perf_counter() - t0
        stats = self._solver.stats()
        x = np.asarray(out["x"]).ravel()
        states = np.vstack([prob.s0, x[self._iS]])
        inputs = x[self._iU]
        slack = x[self._iE]
        cost = prob.objective(states, inputs)
        return IpoptSolution(
            states=states,
            inputs=inputs,
            slack=slack,
            cost=cost,
            solve_time=elapsed,
            success=bool(stats.get("success", False)),
            status=str(stats.get("return_status", "")),
            iterations=int(stats.get("iter_count", 0)),
        )


def _change_bounds(lim: LocomotionLimits, width: float = LATERAL_SMOOTHING):
    """A region's change bounds as the planner takes them (the convex minorants of
    robot/mpc/rate_rows.py's change_knots, in mean speed) as CasADi functions of an
    end-of-step velocity, r at the mean speed kappa xdot, their kinks rounded from outside as
    :func:`_lateral_bound`'s; None for limits without them (a missing one: None in the
    pair)."""
    if lim.dth_change_bound is None and lim.v_lat_change_bound is None:
        return None
    half = 0.5 * lim.omega * lim.step_time
    kappa = math.tanh(half) / half
    v, r_dth, r_lat = change_knots(lim)
    return tuple(None if not np.all(np.isfinite(r)) else _ramps(v, r, kappa, width)
                 for r in (r_dth, r_lat))  # fmt: skip


def _ramps(v: np.ndarray, b: np.ndarray, kappa: float, width: float):
    """The piecewise-linear b through knots v (flat beyond them) of the mean speed kappa
    xdot, as a CasADi expression of xdot: one term per kink, change x max(0, mean - knot),
    with max(0, x) rounded over ``width`` from outside and only near the kink (see
    :func:`_kink`): the rounded b is above b by at most |slope change| x width / 2 within a
    few widths of a kink and equal to it (to width^2 / distance) away from the kinks."""
    slopes = np.r_[0.0, np.diff(b) / np.diff(v), 0.0]  # before, between and after the knots

    def of(xdot):
        mean = kappa * xdot
        out = float(b[0])
        for i, knot in enumerate(v):
            change = float(slopes[i + 1] - slopes[i])
            if abs(change) > 1e-12:
                out = out + change * _kink(mean - float(knot), width, above=change > 0.0)
        return out

    return of


def _kink(x, width: float, above: bool):
    """max(0, x) rounded over ``width``: from above (>= max(0, x), for a kink that bends the
    bound up) or from below (<= max(0, x), for one that bends it down), so that the rounded
    bound is never below the bound; either differs from max(0, x) by at most width / 2 and
    by O(width^2 / |x|) away from the kink.  (The earlier rounding from below,
    smooth-max - width / 2, stayed width / 2 below max(0, x) for every x beyond the kink, so
    each downward kink raised the whole bound beyond it: REGION's change bound, whose steps
    fall 0.17 within 0.01 m/s, came out 0.055 instead of 0.03 rad at its top speeds.)"""
    import casadi as ca

    r = ca.sqrt(x * x + width * width)
    smooth = 0.5 * (x + r)  # >= max(0, x), by width / 2 at x = 0, -> max(0, x) away
    return smooth if above else smooth - 0.5 * width * width / r


def _lateral_bound(lim: LocomotionLimits, width: float = LATERAL_SMOOTHING):
    """A region's lateral bound as a CasADi function of the end-of-step velocity xdot_q:
    g(kappa xdot_q) of robot/mpc/lateral.py (piecewise linear, flat beyond the end knots),
    as ramps over its knots; None for a box.  The SQP's feasible set is g itself (its
    projected rollout clips to g; each QP linearises g on the iterate's segment), so the
    reference takes g, not a linearisation at some point.  g is not concave (flat, falling,
    flat), so the program stays non-convex; its kinks are rounded over ``width`` m/s, from
    outside: the rounded g is above g by at most |slope change| x width / 2 (1.1e-3 m/s for
    REGION at the default width), so IPOPT's feasible set holds the SQP's and the cost gap
    can only err against the SQP.  With the exact kinks (fmax) IPOPT ran into its iteration
    cap on problems that sit at one; at width 1e-4, on 2 of 40 random region problems
    (tests/robot/mpc/test_reference.py's kind), at 1e-3 on none."""
    bound = lim.v_lat_bound
    if bound is None:
        return None
    vmax = float(lim.v_lat_max)
    v = np.asarray(bound.speeds, float)
    b = np.clip(np.asarray(bound.values, float), 0.0, vmax)  # g's cap at v_lat_max, g >= 0
    half = 0.5 * lim.omega * lim.step_time
    return _ramps(v, b, math.tanh(half) / half, width)
