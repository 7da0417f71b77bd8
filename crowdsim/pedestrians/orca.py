"""ORCA: optimal reciprocal collision avoidance (van den Berg et al. 2011), the project's own.

For each pedestrian i and neighbour j (within ``neighbour_dist``, the ``max_neighbours``
closest) the velocity obstacle of j for time horizon tau is truncated and linearised into a
half-plane {v : (v - q) . n >= 0} of permitted velocities, where q = v_i + share * u and u is
the smallest change of the relative velocity that leaves the obstacle (share = 1/2 between
pedestrians, 1 against robots and kinematic pedestrians, who do not reciprocate). Walls give
hard half-planes at their closest point (the segment lies behind the tangent line, so the
linearisation is conservative). The new velocity is the point of the permitted region closest
to the preferred velocity inside the speed disc (a 2D incremental linear program); when the
pedestrian constraints are infeasible, the velocity that minimises the largest violation of
them while keeping the wall constraints is taken (the paper's Sec. 5.3 fall-back).

Everything runs in one numba loop over pedestrians: no RVO2 build is needed. What people do at
their goal is ``arrival``, as for social force (crowdsim.pedestrians.grid; docs/crowd.md,
"Arrived people").

Reference: J. van den Berg, S. J. Guy, M. Lin, D. Manocha, "Reciprocal n-body collision
avoidance", Robotics Research (ISRR 2009), Springer STAR 70, pp. 3-19, 2011.

Example:
    >>> import numpy as np
    >>> from crowdsim.pedestrians.base import Clock, CrowdState, Surroundings
    >>> crowd = CrowdState.create(np.array([[0.0, 0.0], [2.0, 0.0]]), np.array([[4.0, 0], [-2, 0]]))
    >>> crowd.velocity[:] = [[1.0, 0.0], [-1.0, 0.0]]
    >>> v = Orca().drive(crowd, Surroundings.empty(), Clock(0, 0.05, 8)).velocity
    >>> bool(abs(v[0, 1]) > 0.05)  # head-on: each turns aside
    True
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numba
import numpy as np

from crowdsim.errors import UserError
from crowdsim.pedestrians.base import (
    GOAL_TOLERANCE,
    Clock,
    CrowdState,
    Drive,
    PedestrianModel,
    Surroundings,
)
from crowdsim.pedestrians.grid import (
    ARRIVAL,
    beyond_reach,
    build_grid,
    closest_on_segment,
    make_room_velocity,
    planned_position_and_goal_velocity,
    waiting,
)
from crowdsim.pedestrians.nearest import (
    dense_enough,
    nearest,
    nearest_3x3,
    ranked_fine_grid,
)


@dataclass(frozen=True)
class OrcaParams:
    """Parameters; defaults as in common ORCA crowd set-ups (RVO2's examples)."""

    time_horizon: float = 2.0  # s, tau against other agents
    obstacle_horizon: float = 1.0  # s, tau against walls
    neighbour_dist: float = 4.0  # m
    max_neighbours: int = 10
    vmax_factor: float = 1.3  # speed disc radius = factor * preferred speed
    safety_margin: float = 0.05  # m added to every radius (personal space; keeps dense swaps
    # overlap-free despite the infeasible-LP fall-back)
    perturbation: float = 0.05  # m/s, random jitter of the preferred velocity (breaks the
    # symmetric deadlocks of exact head-on and circle set-ups, as RVO2's examples do)
    arrival: str = "yield"  # what a person does at its goal: "hold", "wait" or "yield"
    # (crowdsim.pedestrians.grid, docs/crowd.md "Arrived people")
    wait_radius: float = 2.0  # m, the zone an arrived person waits in ("wait", "yield")
    personal_space: float = 1.2  # m, the surface gap a waiting person keeps robots at
    # ("yield"; Hall's personal distance)
    yield_look: float = 3.0  # s, how far ahead a waiting person sees a robot's way ("yield";
    # Karamouzas et al.'s tau0)

    @classmethod
    def from_dict(cls, values: dict | None) -> OrcaParams:
        values = dict(values or {})
        allowed = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - allowed)
        if unknown:
            raise UserError(
                f"unknown ORCA parameter {unknown[0]!r}; allowed: {', '.join(sorted(allowed))}"
            )
        arrival = values.pop("arrival", cls.arrival)
        if arrival not in ARRIVAL:
            raise UserError(
                f"ORCA parameter arrival must be one of {', '.join(ARRIVAL)}, got {arrival!r}"
            )
        try:
            values = {k: (int(v) if k == "max_neighbours" else float(v)) for k, v in values.items()}
        except (TypeError, ValueError):
            raise UserError("ORCA parameters are numbers (arrival a name)") from None
        params = cls(arrival=arrival, **values)
        for f in fields(params):
            if f.name == "arrival":
                continue
            value = getattr(params, f.name)
            if (
                not math.isfinite(value)
                or (value < 0)
                or (value == 0 and f.name not in ("safety_margin", "perturbation"))
            ):
                raise UserError(f"ORCA parameter {f.name} must be a positive number")
        return params


@numba.njit(cache=True)
def _lp1(nrm, pts, i, radius, opt, direction_opt):
    """Best point on line i (boundary of half-plane i) within lines 0..i-1 and the disc."""
    qx, qy = pts[i, 0], pts[i, 1]
    dx, dy = -nrm[i, 1], nrm[i, 0]  # along the line
    dot = qx * dx + qy * dy
    disc = dot * dot + radius * radius - (qx * qx + qy * qy)
    if disc < 0.0:
        return False, 0.0, 0.0
    sq = math.sqrt(disc)
    tl = -dot - sq
    tr = -dot + sq
    for j in range(i):
        denom = dx * nrm[j, 0] + dy * nrm[j, 1]
        numer = (pts[j, 0] - qx) * nrm[j, 0] + (pts[j, 1] - qy) * nrm[j, 1]
        if abs(denom) < 1e-12:
            if numer > 1e-12:
                return False, 0.0, 0.0  # parallel and entirely outside j
            continue
        t = numer / denom
        if denom > 0.0:
            tl = max(tl, t)
        else:
            tr = min(tr, t)
        if tl > tr:
            return False, 0.0, 0.0
    if direction_opt:
        t = tr if opt[0] * dx + opt[1] * dy > 0.0 else tl
    else:
        t = (opt[0] - qx) * dx + (opt[1] - qy) * dy
        t = min(tr, max(tl, t))
    return True, qx + t * dx, qy + t * dy


@numba.njit(cache=True)
def _lp2(nrm, pts, m, radius, opt, direction_opt):
    """Incremental 2D LP. Returns (index of the first infeasible line or m, vx, vy)."""
    if direction_opt:
        rx, ry = opt[0] * radius, opt[1] * radius
    else:
        rx, ry = opt[0], opt[1]
        r = math.sqrt(rx * rx + ry * ry)
        if r > radius:
            rx, ry = rx / r * radius, ry / r * radius
    for i in range(m):
        if (rx - pts[i, 0]) * nrm[i, 0] + (ry - pts[i, 1]) * nrm[i, 1] < 0.0:
            ok, nx_, ny_ = _lp1(nrm, pts, i, radius, opt, direction_opt)
            if not ok:
                return i, rx, ry
            rx, ry = nx_, ny_
    return m, rx, ry


@numba.njit(cache=True)
def _lp3(nrm, pts, m, n_hard, start, radius, vx, vy):
    """Minimise the largest violation of the soft lines (>= n_hard) keeping the hard ones."""
    dist = 0.0
    pn = np.empty((m, 2))
    pp = np.empty((m, 2))
    opt = np.empty(2)
    for i in range(start, m):
        viol = -((vx - pts[i, 0]) * nrm[i, 0] + (vy - pts[i, 1]) * nrm[i, 1])
        if viol <= dist:
            continue
        k = 0
        for j in range(n_hard):
            pn[k, 0], pn[k, 1] = nrm[j, 0], nrm[j, 1]
            pp[k, 0], pp[k, 1] = pts[j, 0], pts[j, 1]
            k += 1
        for j in range(n_hard, i):
            # equal-violation line of i and j: v . (n_j - n_i) >= q_j . n_j - q_i . n_i
            mx = nrm[j, 0] - nrm[i, 0]
            my = nrm[j, 1] - nrm[i, 1]
            mm = mx * mx + my * my
            if mm < 1e-18:
                continue
            c = (pts[j, 0] * nrm[j, 0] + pts[j, 1] * nrm[j, 1]) - (
                pts[i, 0] * nrm[i, 0] + pts[i, 1] * nrm[i, 1]
            )
            ml = math.sqrt(mm)
            pn[k, 0], pn[k, 1] = mx / ml, my / ml
            pp[k, 0], pp[k, 1] = c * mx / mm, c * my / mm
            k += 1
        opt[0], opt[1] = nrm[i, 0], nrm[i, 1]
        fail, nx_, ny_ = _lp2(pn, pp, k, radius, opt, True)
        if fail == k:  # otherwise keep the previous result (numerical corner case)
            vx, vy = nx_, ny_
        dist = -((vx - pts[i, 0]) * nrm[i, 0] + (vy - pts[i, 1]) * nrm[i, 1])
    return vx, vy


@numba.njit(cache=True)
def _orca(
    pos, vel, rad, pref, vmax, active, responsive, sources, seg, tau, tau_o, ndist, kmax, dt,
    margin,
):  # fmt: skip
    n = pos.shape[0]
    m = sources.shape[0]
    valid = np.ones(m, np.bool_)
    for j in range(n):
        valid[j] = active[j]
    origin, nx, ny, start, order = build_grid(sources, valid, ndist)
    rings = dense_enough(order, nx, ny)  # else the 3 x 3 scan below: the same neighbours
    rank, f_origin, f_nx, f_ny, f_start, f_order = order, origin, nx, ny, start, order  # unused
    if rings:
        rank, f_origin, f_nx, f_ny, f_start, f_order = ranked_fine_grid(sources, valid, ndist,
                                                                        order)  # fmt: skip
    out = np.zeros((n, 2))
    nseg = seg.shape[0]
    cap = nseg + kmax
    nrm = np.empty((cap, 2))
    pts = np.empty((cap, 2))
    nb_idx = np.empty(kmax, np.int64)
    nb_d2 = np.empty(kmax)
    nb_rank = np.empty(kmax, np.int64)
    opt = np.empty(2)
    stats = np.zeros(2)  # [pedestrians that needed the fall-back, largest remaining violation]
    for i in range(n):
        if not active[i]:
            continue
        px, py = pos[i, 0], pos[i, 1]
        vx, vy = vel[i, 0], vel[i, 1]
        ri = rad[i] + margin
        # hard wall half-planes at the closest point of each nearby segment
        k = 0
        for s in range(nseg):
            if beyond_reach(px, py, px, py, seg[s], ndist):
                continue  # farther than ndist (the exact test below would skip it too)
            cx_, cy_ = closest_on_segment(px, py, seg[s])
            dx = px - cx_
            dy = py - cy_
            d = math.sqrt(dx * dx + dy * dy)
            if d > ndist or d < 1e-9:
                continue
            nx_, ny_ = dx / d, dy / d
            h = tau_o if d > ri else dt
            pts[k, 0] = -(d - ri) / h * nx_
            pts[k, 1] = -(d - ri) / h * ny_
            nrm[k, 0], nrm[k, 1] = nx_, ny_
            k += 1
        n_hard = k
        # the kmax closest neighbours, nearest first: ring by ring in a dense crowd
        # (crowdsim.pedestrians.nearest), else the 3 x 3 cells with insertion into a sorted
        # buffer; the same list either way (tests/crowdsim/test_nearest.py)
        if rings:
            cnt = nearest(i, px, py, sources, rank, f_origin, f_nx, f_ny, f_start, f_order, ndist,
                          kmax, nb_idx, nb_d2, nb_rank)  # fmt: skip
        else:
            cnt = nearest_3x3(i, px, py, sources, origin, nx, ny, start, order, ndist, kmax,
                              nb_idx, nb_d2)  # fmt: skip
        for q in range(cnt):
            j = nb_idx[q]
            rpx = sources[j, 0] - px
            rpy = sources[j, 1] - py
            rvx = vx - sources[j, 2]
            rvy = vy - sources[j, 3]
            rr = ri + sources[j, 4] + margin
            d2 = rpx * rpx + rpy * rpy
            share = 0.5 if (j < n and responsive[j]) else 1.0
            if d2 > rr * rr:
                wx = rvx - rpx / tau
                wy = rvy - rpy / tau
                wl2 = wx * wx + wy * wy
                dotp = wx * rpx + wy * rpy
                if dotp < 0.0 and dotp * dotp > rr * rr * wl2:
                    # closest boundary point is on the truncation circle
                    wl = math.sqrt(wl2)
                    ux = (rr / tau - wl) * wx / wl
                    uy = (rr / tau - wl) * wy / wl
                    nnx, nny = wx / wl, wy / wl
                else:
                    leg = math.sqrt(d2 - rr * rr)
                    if rpx * wy - rpy * wx > 0.0:  # left leg
                        ldx = (rpx * leg - rpy * rr) / d2
                        ldy = (rpx * rr + rpy * leg) / d2
                        nnx, nny = -ldy, ldx
                    else:  # right leg
                        ldx = (rpx * leg + rpy * rr) / d2
                        ldy = (-rpx * rr + rpy * leg) / d2
                        nnx, nny = ldy, -ldx
                    t = rvx * ldx + rvy * ldy
                    ux = t * ldx - rvx
                    uy = t * ldy - rvy
            else:
                # already overlapping: leave within one time step
                wx = rvx - rpx / dt
                wy = rvy - rpy / dt
                wl = math.sqrt(wx * wx + wy * wy)
                if wl < 1e-12:
                    wx, wy, wl = -rpx, -rpy, math.sqrt(d2) + 1e-12
                ux = (rr / dt - wl) * wx / wl
                uy = (rr / dt - wl) * wy / wl
                nnx, nny = wx / wl, wy / wl
            pts[k, 0] = vx + share * ux
            pts[k, 1] = vy + share * uy
            nrm[k, 0], nrm[k, 1] = nnx, nny
            k += 1
        opt[0], opt[1] = pref[i, 0], pref[i, 1]
        fail, rx, ry = _lp2(nrm, pts, k, vmax[i], opt, False)
        if fail < k:
            rx, ry = _lp3(nrm, pts, k, n_hard, fail, vmax[i], rx, ry)
            stats[0] += 1
            for q in range(n_hard, k):
                viol = -((rx - pts[q, 0]) * nrm[q, 0] + (ry - pts[q, 1]) * nrm[q, 1])
                stats[1] = max(stats[1], viol)
        out[i, 0], out[i, 1] = rx, ry
    return out, stats


@numba.njit(cache=True)
def plan_velocities(
    position, velocity, radius, goal, speed, active, responsive, agents, seg, ahead, dt, draws,
    k, out, stats, arrived_at,
):  # fmt: skip
    """ORCA velocities into ``out`` (n, 2) and the fall-back statistics into ``stats`` (2,);
    with ``ahead`` planned from where every present pedestrian is after dt at its current
    velocity (the world's lock-step). ``draws`` (2, n) uniform [0, 1) draws make the jitter of
    the preferred velocity, size * (cos, sin)(angle) with angle = -pi + 2 pi draws[0] and
    size = perturbation * draws[1]: numpy's ``uniform(-pi, pi)`` and ``uniform(0, 1)``
    arithmetic (low + (high - low) u), so one draw of 2n numbers gives those two calls' values
    bit for bit. ``k`` the parameters packed by ``Orca._kernel_params``, ``arrived_at`` (n, 2)
    the arrival state (:func:`~crowdsim.pedestrians.grid.planned_position_and_goal_velocity`,
    updated in place). The same arithmetic, in the same order, as ``preferred_velocity`` and
    the numpy glue did before."""
    vmax_factor, tau, tau_o, ndist = k[0], k[1], k[2], k[3]
    kmax, margin, tolerance, perturbation = int(k[4]), k[5], k[6], k[7]
    wait_radius, personal, look = k[8], k[9], k[10]  # 0: "hold"; 0: no stepping aside
    n = position.shape[0]
    m = agents.shape[0]
    pos = np.empty((n, 2))
    pref = np.empty((n, 2))
    vmax = np.empty(n)
    sources = np.empty((n + m, 5))
    for i in range(n):
        px, py, qx, qy = planned_position_and_goal_velocity(
            i, position, velocity, goal, speed, active, ahead, dt, tolerance, arrived_at,
            wait_radius,
        )  # fmt: skip
        if personal > 0.0 and m > 0 and active[i] and waiting(i, goal, arrived_at):
            yx, yy = make_room_velocity(px, py, radius[i], speed[i], agents, personal, look)
            qx += yx
            qy += yy
        pos[i, 0], pos[i, 1] = px, py
        angle = 0.0
        size = 0.0
        if perturbation > 0:
            angle = -math.pi + (math.pi - -math.pi) * draws[0, i]
            size = perturbation * (0.0 + 1.0 * draws[1, i])
        moving = 1.0 if math.sqrt(qx * qx + qy * qy) > 0 else 0.0
        pref[i, 0] = qx + (size * moving) * math.cos(angle)
        pref[i, 1] = qy + (size * moving) * math.sin(angle)
        vmax[i] = vmax_factor * speed[i]
        sources[i, 0], sources[i, 1] = px, py
        sources[i, 2], sources[i, 3] = velocity[i, 0], velocity[i, 1]
        sources[i, 4] = radius[i]
    for j in range(m):
        for c in range(5):
            sources[n + j, c] = agents[j, c]
    v, st = _orca(
        pos, velocity, radius, pref, vmax, active, responsive, sources, seg, tau, tau_o, ndist,
        kmax, dt, margin,
    )  # fmt: skip
    for i in range(n):
        if not active[i]:
            out[i, 0] = 0.0
            out[i, 1] = 0.0
        else:
            out[i, 0] = v[i, 0]
            out[i, 1] = v[i, 1]
    stats[0] = st[0]
    stats[1] = st[1]


class Orca(PedestrianModel):
    """ORCA pedestrians (see the module docstring)."""

    name = "orca"
    fused_kernel = "orca"  # the world's one-call substep (crowdsim._world_step.FUSED)

    def __init__(self, params: OrcaParams | dict | None = None) -> None:
        self.params = params if isinstance(params, OrcaParams) else OrcaParams.from_dict(params)
        self._rng = np.random.default_rng(0)
        self._draws = np.zeros((2, 0))  # reused buffer of the jitter draws
        self._stats = np.zeros(2)  # [fall-backs, largest violation] of the last call
        self._arrived_at = np.zeros((0, 2))  # goal each person arrived at, NaN: not yet
        self._packed: tuple[OrcaParams, np.ndarray] | None = None

    @property
    def last_fallbacks(self) -> int:
        """Pedestrians that needed the infeasible-LP fall-back in the last call."""
        return int(self._stats[0])

    @property
    def last_violation(self) -> float:
        """m/s, their largest remaining constraint violation."""
        return float(self._stats[1])

    def reset(self, crowd: CrowdState, rng: np.random.Generator) -> None:
        self._rng = rng
        self._arrived_at = np.full((crowd.n, 2), np.nan)

    def velocities(
        self,
        crowd: CrowdState,
        surroundings: Surroundings,
        dt: float,
        responsive: np.ndarray | None = None,
    ) -> np.ndarray:
        """(n, 2) ORCA velocities; ``responsive`` marks pedestrians that share the avoidance."""
        segments4 = np.ascontiguousarray(surroundings.segments.reshape(-1, 4))
        out = np.empty((crowd.n, 2))
        self._velocities(crowd, surroundings.agents, segments4, dt, False, responsive, out)
        return out

    def velocities_ahead(
        self, crowd: CrowdState, agents: np.ndarray, segments4: np.ndarray, dt: float,
        out: np.ndarray,
    ) -> None:  # fmt: skip
        """:meth:`velocities` planned from where every present pedestrian is after dt (the
        world's lock-step), into ``out``: the world's fast path, no CrowdState copy."""
        self._velocities(crowd, agents, segments4, dt, True, None, out)

    def _kernel_params(self) -> np.ndarray:
        """The parameters as one array for the kernel (rebuilt if ``params`` is replaced)."""
        p = self.params
        if self._packed is None or self._packed[0] is not p:
            packed = np.array([
                p.vmax_factor, p.time_horizon, p.obstacle_horizon, p.neighbour_dist,
                int(p.max_neighbours), p.safety_margin, GOAL_TOLERANCE, p.perturbation,
                p.wait_radius if p.arrival != "hold" else 0.0,
                p.personal_space if p.arrival == "yield" else 0.0, p.yield_look,
            ], dtype=np.float64)  # fmt: skip
            self._packed = (p, packed)
        return self._packed[1]

    def kernel_inputs(self, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """This substep's jitter draws (2, n), the packed parameters, the statistics array and
        the arrival state (n, 2): what :func:`plan_velocities` takes besides the crowd (the
        world's fused substep calls it once per substep, as :meth:`velocities` does)."""
        if self._draws.shape[1] != n:
            self._draws = np.zeros((2, n))
        if self._arrived_at.shape[0] != n:  # a crowd of another size: nobody has arrived
            self._arrived_at = np.full((n, 2), np.nan)
        if self.params.perturbation > 0:
            self._rng.random(out=self._draws)  # angles, then sizes (see plan_velocities)
        return self._draws, self._kernel_params(), self._stats, self._arrived_at

    def _velocities(self, crowd, agents, segments4, dt, ahead, responsive, out) -> None:
        responsive = crowd.active if responsive is None else responsive
        draws, k, stats, arrived_at = self.kernel_inputs(crowd.n)
        plan_velocities(
            crowd.position, crowd.velocity, crowd.radius, crowd.goal, crowd.speed, crowd.active,
            responsive, np.ascontiguousarray(agents, dtype=np.float64), segments4, ahead, dt,
            draws, k, out, stats, arrived_at,
        )  # fmt: skip

    def drive(self, crowd: CrowdState, surroundings: Surroundings, clock: Clock) -> Drive:
        return Drive.reactive(crowd, self.velocities(crowd, surroundings, clock.dt))
