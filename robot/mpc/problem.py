"""The step planner's nonlinear program: references, cost and CBF of one walking step.

One module defines the problem that both solvers see: the sequential QP of
:mod:`robot.mpc.sqp` and the CasADi + IPOPT reference of :mod:`robot.mpc.reference`.  Symbols
follow Shamsah & Zhao (Sec. III-A): ``S_q = (x^g_q, y^g_q, theta_q, xdot_q)``,
``u_q = (u^f_q, u^dth_q, v^lat_q)`` (the lateral velocity: :mod:`robot.mpc.lateral`).  The
program, for ``q = 0..N-1`` and pedestrians ``j = 1..k``::

    min  sum_{q=1..N} ||S_q - x_ref,q||^2_W1 + ||S_N - x_G||^2_W2
         + sum_{q=0..N-1} ||u_q - u_ref,q||^2_R + sum_{q,j} (rho_1 s_qj + rho_2/2 s_qj^2)
    s.t. S_(q+1) = Phi(S_q, u_q)     (LIP step map, robot/lip.py, + sideways h (e_q + v^lat_q))
         v_sag_min <= xdot_(q+1) <= v_sag_max
         u_f_min <= u^f_q <= u_f_max,  |u^dth_q| <= dth_max
         |v^lat_q| <= g(kappa xdot_q) (q >= 1),  v^lat_0 = e_1          (already commanded)
         |sinh(wT)/w xdot_q - cosh(wT) u^f_q| <= com_offset_max    (CoM over the stance foot)
         h_j(S_(q+1)) - (1 - gamma) h_j(S_q) + s_qj >= 0,  s_qj >= 0
    h_j(S_q) = ||(x^g_q, y^g_q) - p_j(t_q)|| / r - 1                (the paper's h, radius r)

``p_j(t_q) = p_j + v_j q T`` is pedestrian ``j`` on a constant-velocity prediction; the ``k``
pedestrians are those coming closest to the reference path over the horizon (with
``MpcConfig.cbf_range`` > 0: every pedestrian whose prediction comes within that range of the
reference path, the robot's position at t_0 included, up to ``k`` rows, closest first; the
other rows stay inactive).  All bounds come
from :mod:`robot.limits`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property, lru_cache
from typing import NamedTuple

import numpy as np
from numba import njit

from robot.limits import DEFAULT_LIMITS, LocomotionLimits
from robot.lip import (
    LipState,
    StepCoefficients,
    mean_to_end_velocity,
    steady_state_foot_placement,
    step_coefficients,
)
from robot.mpc.config import MpcConfig
from robot.mpc.kernels import project_rollout
from robot.mpc.lateral import lateral_array
from robot.mpc.layout import NU, NX
from robot.mpc.turn_rows import turn_planes

_FAR = 1.0e3  # m, where padded (inactive) pedestrians are put


class KernelArrays(NamedTuple):
    """One problem's data in the argument order of the compiled kernels (robot.mpc.kernels)."""

    ref: np.ndarray  # (N, 4)
    target: np.ndarray  # (4,)
    u_ref: np.ndarray  # (N, 3)
    weights: np.ndarray  # (w1[4], w2[4], r[2], r_lat)
    peds: np.ndarray  # (N+1, k, 2)
    active: np.ndarray  # (k,)
    cbf: np.ndarray  # (radius, gamma, rho_1, rho_2)
    lateral: np.ndarray  # robot.mpc.lateral.lateral_array (e_0, e_1, v_lat_max, ...)


@dataclass
class MpcProblem:
    """Numeric data of one planning problem (all arrays float64)."""

    s0: np.ndarray  # (4,) current state S_0 (theta unwrapped = state.theta)
    ref: np.ndarray  # (N, 4) x_ref,q for S_1..S_N
    target: np.ndarray  # (4,) x_G
    u_ref: np.ndarray  # (N, 3)
    peds: np.ndarray  # (N+1, k, 2) pedestrian positions at t_0..t_N
    active: np.ndarray  # (k,) 1.0 for a real pedestrian, 0.0 for padding
    w1: np.ndarray
    w2: np.ndarray
    r: np.ndarray
    gamma: float
    radius: float
    rho1: float
    rho2: float
    coef: StepCoefficients
    limits: LocomotionLimits
    ped_index: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    # robot.mpc.lateral.lateral_array: the drift already commanded (e_0, e_1) and g's knots
    lateral: np.ndarray = field(default_factory=lambda: np.zeros(7))
    r_lat: float = 1.0

    @property
    def horizon(self) -> int:
        return self.ref.shape[0]

    @property
    def k(self) -> int:
        return self.active.shape[0]

    @cached_property
    def kernel_arrays(self) -> KernelArrays:
        """The problem's data as the compiled kernels take it (built once per problem;
        ``dataclasses.replace`` gives a new problem and so new arrays)."""
        w = np.concatenate([self.w1, self.w2, self.r, [self.r_lat]]).astype(float)
        cbf = np.array([self.radius, self.gamma, self.rho1, self.rho2])
        return KernelArrays(self.ref, self.target, self.u_ref, w, self.peds, self.active, cbf,
                            self.lateral)  # fmt: skip

    # ------------------------------------------------------------------ evaluation
    def h_values(self, states: np.ndarray) -> np.ndarray:
        """h_j(S_q) for q = 0..N (N+1, k); +inf for padded pedestrians."""
        d = states[:, None, :2] - self.peds
        h = np.sqrt(np.einsum("qkc,qkc->qk", d, d)) / self.radius - 1.0
        return np.where(self.active > 0, h, np.inf)

    def cbf_values(self, states: np.ndarray) -> np.ndarray:
        """g_qj = h_j(S_(q+1)) - (1 - gamma) h_j(S_q) (N, k); +inf for padding."""
        d = states[:, None, :2] - self.peds
        h = np.sqrt(np.einsum("qkc,qkc->qk", d, d)) / self.radius - 1.0
        g = h[1:] - (1.0 - self.gamma) * h[:-1]
        return np.where(self.active > 0, g, np.inf)

    def tracking_cost(self, states: np.ndarray, inputs: np.ndarray) -> float:
        """Running + terminal + input cost (no slack) of S_0..S_N (N+1, 4), u_0..u_(N-1)
        ((N, 3); (N, 2): no lateral input)."""
        e = states[1:] - self.ref
        et = states[-1] - self.target
        u = np.asarray(inputs, float)
        eu = u - self.u_ref[:, : u.shape[1]]
        r = np.r_[self.r, self.r_lat][: u.shape[1]]
        return float(np.sum(e * e * self.w1) + np.sum(et * et * self.w2) + np.sum(eu * eu * r))

    def slack_cost(self, slack: np.ndarray) -> float:
        return float(self.rho1 * np.sum(slack) + 0.5 * self.rho2 * np.sum(slack * slack))

    def objective(self, states: np.ndarray, inputs: np.ndarray) -> float:
        """The program's objective with the least slack that makes the CBF rows hold."""
        slack = np.maximum(0.0, -self.cbf_values(states))
        return self.tracking_cost(states, inputs) + self.slack_cost(slack)


def _fit_path(path: np.ndarray, n: int) -> np.ndarray:
    """Path (M, 2) padded with its last waypoint or truncated to n waypoints."""
    if path.shape[0] >= n:
        return path[:n]
    return np.concatenate([path, np.repeat(path[-1:], n - path.shape[0], axis=0)])


def build_problem(
    state: LipState | np.ndarray,
    path_world: np.ndarray,
    goal_world: np.ndarray,
    pedestrians: np.ndarray,
    config: MpcConfig,
    limits: LocomotionLimits = DEFAULT_LIMITS,
    lateral: tuple[float, float] = (0.0, 0.0),
    turn: float = 0.0,
    sagittal: float | None = None,
) -> MpcProblem:
    """The planning problem of one walking step.

    ``path_world`` (M, 2) are the planner's waypoints at t + qT (q = 1..M; padded or cut to N),
    ``goal_world`` (2,), ``pedestrians`` (n, 4) rows ``[x, y, vx, vy]`` (or (n, 2), at rest);
    rows with non-finite entries are ignored.  ``lateral`` = (e_0, e_1): the lateral drift
    velocities at the start and end of this step, both already commanded (robot.mpc.lateral);
    ``turn``: the heading change commanded last (a region's change rows, rate_rows.py);
    ``sagittal``: the end-of-step speed commanded last (None: nothing sent since a reset);
    with ``config.sagittal_lag`` it is this step's xdot_1 (None: the state's own speed), and
    with ``config.sagittal_step`` the command sent now stays within that of it
    (robot/mpc/sagittal_lag.py).
    """
    n = config.horizon
    coef = _coefficients(limits)
    s0 = state.as_array() if isinstance(state, LipState) else np.asarray(state, dtype=float)
    s0 = s0.astype(float).copy()
    path = np.asarray(path_world, dtype=float).reshape(-1, 2)
    if not np.isfinite(path).all():
        path = path[np.all(np.isfinite(path), axis=1)]
    if path.shape[0] == 0:
        path = s0[None, :2].copy()
    path = np.ascontiguousarray(_fit_path(path, n))
    goal = np.asarray(goal_world, dtype=float).reshape(2)
    if not np.all(np.isfinite(goal)):
        goal = path[-1].copy()
    peds = np.asarray(pedestrians, dtype=float)
    peds = peds.reshape(-1, peds.shape[-1]) if peds.size else np.zeros((0, 4))
    if peds.shape[1] == 2:
        peds = np.concatenate([peds, np.zeros_like(peds)], axis=1)
    peds = peds[:, :4]
    if not np.isfinite(peds).all():
        peds = peds[np.all(np.isfinite(peds), axis=1)]
    peds = np.ascontiguousarray(peds)

    k = config.n_pedestrians
    ref, target, u_ref = np.empty((n, 4)), np.empty(4), np.zeros((n, NU))
    chosen, active = np.empty((n + 1, k, 2)), np.zeros(k)
    order = np.empty(k, dtype=np.int64)
    params = _reference_params(limits, float(config.goal_reach), float(config.cbf_range))
    n_chosen = _reference_kernel(s0, path, goal, peds, params, ref, target, u_ref, chosen,
                                 active, order)  # fmt: skip

    return MpcProblem(
        s0=s0,
        ref=ref,
        target=target,
        u_ref=u_ref,
        peds=chosen,
        active=active,
        w1=np.asarray(config.running_weights, dtype=float),
        w2=np.asarray(config.terminal_weights, dtype=float),
        r=np.asarray(config.input_weights, dtype=float),
        gamma=float(config.gamma),
        radius=config.radius,
        rho1=float(config.slack_l1),
        rho2=float(config.slack_l2),
        coef=coef,
        limits=limits,
        ped_index=order[:n_chosen].astype(int),
        lateral=_lateral(limits, config, lateral, turn, _sagittal(config, sagittal, s0),
                         _command_step(config, limits, sagittal)),
        r_lat=float(config.lateral_weight),
    )


def _lateral(
    limits: LocomotionLimits,
    config: MpcConfig,
    lateral: tuple[float, float],
    turn: float,
    sagittal: float | None = None,
    command_step: tuple[float, float] | None = None,
) -> np.ndarray:
    e0, e1 = (float(v) if math.isfinite(float(v)) else 0.0 for v in lateral)
    turn = float(turn) if math.isfinite(float(turn)) else 0.0
    previous, step = command_step if command_step is not None else (None, None)
    return lateral_array(
        limits, e0, e1, enabled=bool(config.lateral), turn=turn, sagittal=sagittal,
        previous=previous, step=step,
    )  # fmt: skip


def _command_step(
    config: MpcConfig, limits: LocomotionLimits, sagittal: float | None
) -> tuple[float, float] | None:
    """(the command sent last, the largest change of the end-of-step speed commanded now):
    ``config.sagittal_step`` is in mean speed (the walker's), the MPC commands end-of-step
    velocities (mean = kappa xdot); None without a bound or a command before."""
    if config.sagittal_step is None or sagittal is None or not math.isfinite(float(sagittal)):
        return None
    half = 0.5 * limits.omega * limits.step_time
    return float(sagittal), float(config.sagittal_step) * half / math.tanh(half)


def _sagittal(config: MpcConfig, sagittal: float | None, s0: np.ndarray) -> float | None:
    """xdot_1 already commanded with the lag (none sent yet: the state's speed), else None."""
    if not config.sagittal_lag:
        return None
    if sagittal is None or not math.isfinite(float(sagittal)):
        return float(s0[3])
    return float(sagittal)


@lru_cache(maxsize=16)
def _coefficients(limits: LocomotionLimits) -> StepCoefficients:
    return step_coefficients(limits)


@lru_cache(maxsize=16)
def _reference_params(
    limits: LocomotionLimits, goal_reach: float, cbf_range: float = 0.0
) -> np.ndarray:
    """The envelope figures _reference_kernel reads (read-only: shared between calls)."""
    params = np.array(
        [
            limits.step_time,
            limits.v_sag_min,
            limits.v_sag_max,
            float(mean_to_end_velocity(1.0, limits)),
            float(steady_state_foot_placement(1.0, limits)),
            limits.u_f_min,
            limits.u_f_max,
            limits.dth_max,
            goal_reach,
            cbf_range if cbf_range > 0.0 else np.inf,
        ]
    )
    params.flags.writeable = False
    return params


@njit(cache=True)
def _reference_kernel(
    s0, path, goal, peds, params, ref, target, u_ref, chosen, active, order
):  # pragma: no cover - compiled
    """References, terminal target and the k pedestrians of one problem (fills the outputs,
    returns how many pedestrians were chosen).

    Reference q: waypoint q, the heading of the segment walked from it (a standing segment
    keeps the heading before it, the robot's own at first; unwrapped along the path), its
    end-of-step velocity (mean segment speed times the steady-walking factor, clipped to the
    envelope).  Pedestrians: constant-velocity predictions; the k that come closest to the
    reference polyline's points over the horizon (ties: the lower index), among those that
    come within ``reach`` (params[9], inf: all)."""
    n = path.shape[0]
    k = active.shape[0]
    step_time, v_min, v_max, to_end, foot, u_f_min, u_f_max, dth_max, goal_reach, reach = params
    length = np.empty(n)
    heading = np.empty(n)
    speed = np.empty(n)
    last = s0[2]
    prev = s0[2]  # the unwrapped heading before segment q
    unwrapped = s0[2]
    correction = 0.0
    px, py = s0[0], s0[1]
    for q in range(n):
        dx, dy = path[q, 0] - px, path[q, 1] - py
        length[q] = math.hypot(dx, dy)
        if length[q] >= 1e-3:
            last = math.atan2(dy, dx)
        # np.unwrap of (theta_0, raw_0, raw_1, ...): jumps over pi are taken the short way
        d = last - prev
        dd = (d + math.pi) % (2.0 * math.pi) - math.pi
        if dd == -math.pi and d > 0.0:
            dd = math.pi
        if abs(d) >= math.pi:
            correction += dd - d
        prev = last
        unwrapped = last + correction
        heading[q] = unwrapped
        speed[q] = min(max(length[q] / step_time * to_end, v_min), v_max)
        px, py = path[q, 0], path[q, 1]
    for q in range(n):
        nxt = min(q + 1, n - 1)  # the segment walked from waypoint q
        ref[q, 0] = path[q, 0]
        ref[q, 1] = path[q, 1]
        ref[q, 2] = heading[nxt]
        ref[q, 3] = speed[nxt]
    gx, gy = goal[0] - path[n - 1, 0], goal[1] - path[n - 1, 1]
    dist = math.hypot(gx, gy)
    if dist > goal_reach:
        gx, gy = gx * (goal_reach / dist), gy * (goal_reach / dist)
    target[0] = path[n - 1, 0] + gx
    target[1] = path[n - 1, 1] + gy
    target[2] = ref[n - 1, 2]
    target[3] = ref[n - 1, 3]
    for q in range(n):
        u_ref[q, 0] = min(max(foot * speed[q], u_f_min), u_f_max)
        before = s0[2] if q == 0 else ref[q - 1, 2]
        u_ref[q, 1] = min(max(ref[q, 2] - before, -dth_max), dth_max)

    m = peds.shape[0]
    close = np.empty(m)
    for i in range(m):
        best = np.inf
        for t in range(n + 1):
            ox = s0[0] if t == 0 else path[t - 1, 0]
            oy = s0[1] if t == 0 else path[t - 1, 1]
            tt = t * step_time
            best = min(best, math.hypot(peds[i, 0] + tt * peds[i, 2] - ox,
                                        peds[i, 1] + tt * peds[i, 3] - oy))  # fmt: skip
        close[i] = best
    taken = np.zeros(m, dtype=np.bool_)
    within = 0
    for i in range(m):
        if close[i] < reach:
            within += 1
    n_chosen = min(k, within)
    for j in range(n_chosen):
        pick = -1
        for i in range(m):
            if not taken[i] and (pick < 0 or close[i] < close[pick]):
                pick = i
        taken[pick] = True
        order[j] = pick
    for j in range(k):
        active[j] = 1.0 if j < n_chosen else 0.0
        for t in range(n + 1):
            if j < n_chosen:
                i = order[j]
                chosen[t, j, 0] = peds[i, 0] + t * step_time * peds[i, 2]
                chosen[t, j, 1] = peds[i, 1] + t * step_time * peds[i, 3]
            else:
                chosen[t, j, 0] = s0[0] + _FAR
                chosen[t, j, 1] = s0[1] + _FAR
    return n_chosen


def project_inputs(
    xdot0: float,
    inputs: np.ndarray,
    limits: LocomotionLimits,
    coef: StepCoefficients,
    lat: np.ndarray | None = None,
) -> np.ndarray:
    """Inputs (N, 3) clipped step by step so that every linear bound of the program holds
    exactly: u bounds, end-of-step velocity bounds and the CoM offset bound (each is an interval
    in u_f given xdot_q), the lateral bounds of ``lat`` (robot.mpc.lateral; default: none, no
    lateral motion).  Where the intervals do not meet (an initial state outside the envelope),
    the input bounds win, then the velocity bounds.  (N, 2) inputs get a zero third column."""
    u = np.ascontiguousarray(inputs, dtype=float)
    u = u.reshape(-1, u.shape[-1] if u.ndim > 1 else NU)
    if u.shape[1] == 2:
        u = np.column_stack([u, np.zeros(u.shape[0])])
    u_out, s_out = np.empty_like(u), np.empty((u.shape[0] + 1, NX))
    s0 = np.array([0.0, 0.0, 0.0, float(xdot0)])
    lims, coef4 = kernel_limits(limits, coef)
    if lat is None:
        lat = lateral_array(limits, enabled=False)
    project_rollout(s0, u, lims, coef4, lat, u_out, s_out)
    return u_out


def kernel_limits(
    limits: LocomotionLimits, coef: StepCoefficients
) -> tuple[np.ndarray, np.ndarray]:
    """The bounds (u_f_min, u_f_max, dth_max, v_sag_min, v_sag_max, com_offset_max), then a
    region's coupled turn bound as half-planes (m, their m a_i, their m b_i: |u_dth| <= a_i +
    b_i xdot; robot/mpc/turn_rows.py, dth_max is then the top of that bound;
    robot.mpc.kernels.turn_limit), and the step-map coefficients (a, b, c, d) as the compiled
    kernels take them."""
    planes, dth_max = turn_planes(limits)  # a box: no planes, its dth_max
    tail = [] if not len(planes) else [len(planes), *planes[:, 0], *planes[:, 1]]
    lims = np.array(
        [limits.u_f_min, limits.u_f_max, dth_max, limits.v_sag_min, limits.v_sag_max,
         limits.com_offset_max, *tail]
    )  # fmt: skip
    return lims, np.array([coef.a, coef.b, coef.c, coef.d])
