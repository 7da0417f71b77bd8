"""Social force model (Helbing & Molnar 1995) with obstacle repulsion, numba-vectorised.

Acceleration of pedestrian a (unit mass, as in the paper):

    dv_a/dt = (v0_a e_a - v_a) / tau  +  sum_b w_ab f_ab  +  sum_B f_aB

* f_ab = -grad V(b_ab), V(b) = V0 exp(-b / sigma), with the elliptic distance
  2 b = sqrt((|r| + |r - s e_b|)^2 - s^2), r = r_a - r_b, s = |v_b| dt_step (the "step" of b);
  its gradient is analytic: grad_r b = (|r| + |r - y|) / (4 b) (r/|r| + (r - y)/|r - y|).
* w_ab = 1 when b is within +-phi of a's desired direction, else c (field of view).
* f_aB = (U0 / R) exp(-d / R) n, d and n the distance and unit normal from the closest point
  of wall segment B.
* The speed is capped at v_max = vmax_factor * v0_a (Helbing & Molnar use 1.3).
* A small Gaussian fluctuation force (HM95's "fluctuations" term, seeded) breaks exact
  symmetries such as perfectly head-on pairs.
* Robots (``robot_avoidance``): with ``"hm95"`` a robot is one more HM95 source, seen like a
  pedestrian. With ``"power_law"`` (the default) a person also anticipates it, as people do a
  large machine walking at them: Karamouzas, Skinner & Guy's time-to-collision energy
  E(tau) = k tau^-2 exp(-tau / tau0) (k = 1.5 m^2/s^2, tau0 = 3 s, their fit to outdoor
  crowds), tau the time until the discs (the person's radius plus the robot's seen radius)
  touch at the current velocities; its force -grad_x E = k (2/tau + 1/tau0) exp(-tau/tau0) /
  (tau^2 d) (x + v tau), x and v the relative position and velocity, d = sqrt(b^2 - a c) of the
  quadratic |x + v t| = R, points along the normal at the predicted contact and is truncated at
  ``ttc_max_force``. Why: HM95's potential of a standing source, 7 exp(-r / 0.3) m/s^2, balances
  a person's drive at r = 0.29 m, inside the 0.55 m at which a person touches Digit's disc, so an
  HM95 person walks into a robot it is heading at; the power law makes it slow and step aside
  seconds before (docs/scenarios.md, session 11).
* People at their goal (``arrival``, shared with ORCA: crowdsim.pedestrians.grid): ``"yield"``
  (the default) lets an arrived person wait in a zone of ``wait_radius`` round its goal, with
  no drive inside it, and step out of a robot's way; ``"hold"`` (before session 12) pulls a
  displaced person back to its goal point (docs/crowd.md, "Arrived people").

Neighbours are found on a uniform grid with cell = cutoff; robots are sources of repulsion
like pedestrians (they are visible by default). The returned velocity v_a + dt dv_a/dt is
the pedestrian's desired velocity for the substep; Pymunk resolves actual contacts.

References: D. Helbing and P. Molnar, "Social force model for pedestrian dynamics",
Phys. Rev. E 51(5), 4282 (1995); I. Karamouzas, B. Skinner and S. J. Guy, "Universal power law
governing pedestrian interactions", Phys. Rev. Lett. 113, 238701 (2014).

Example:
    >>> import numpy as np
    >>> from crowdsim.pedestrians.base import Clock, CrowdState, Surroundings
    >>> crowd = CrowdState.create(np.array([[0.0, 0.0]]), np.array([[5.0, 0.0]]))
    >>> model = SocialForce({"fluctuation": 0.0})
    >>> v = model.drive(crowd, Surroundings.empty(), Clock(0, 0.05, 8)).velocity
    >>> v.round(3).tolist()  # accelerating toward the goal at v0 / tau
    [[0.134, 0.0]]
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
    build_grid,
    cell_of,
    closest_on_segment,
    make_room_velocity,
    planned_position_and_goal_velocity,
    waiting,
)


@dataclass(frozen=True)
class SocialForceParams:
    """Parameters (defaults from Helbing & Molnar 1995 unless noted)."""

    tau: float = 0.5  # s, relaxation time
    v0: float = 2.1  # m^2/s^2, pedestrian potential strength V0
    sigma: float = 0.3  # m, pedestrian potential range
    step_time: float = 2.0  # s, delta t of the elliptic step s = |v_b| delta t
    u0: float = 10.0  # m^2/s^2, wall potential strength U0
    r_wall: float = 0.2  # m, wall potential range R
    phi_deg: float = 100.0  # deg, half field of view
    c_behind: float = 0.5  # weight of influences outside the field of view
    vmax_factor: float = 1.3  # v_max = factor * preferred speed
    cutoff: float = 2.0  # m, farther pedestrians are ignored (V0/sigma e^(-b/sigma) < 0.01 m/s^2)
    wall_cutoff: float = 2.0  # m, walls farther than this exert no force (project choice)
    fluctuation: float = 0.1  # m/s^2, std of the random force (HM95's fluctuation term; it
    # breaks the exact symmetries, e.g. perfectly head-on pairs, that a deterministic model
    # cannot resolve)
    robot_avoidance: str = "power_law"  # how people see robots: "hm95" or "power_law" (above)
    ttc_k: float = 1.5  # m^2/s^2, k of the power law (Karamouzas et al. 2014)
    ttc_tau0: float = 3.0  # s, its interaction time horizon tau0 (Karamouzas et al. 2014)
    ttc_max_force: float = 10.0  # m/s^2, its force is truncated here (project choice: a
    # person's hard braking or side step; the energy diverges as tau -> 0)
    arrival: str = "yield"  # what a person does at its goal: "hold", "wait" or "yield"
    # (crowdsim.pedestrians.grid, docs/crowd.md "Arrived people")
    wait_radius: float = 2.0  # m, the zone an arrived person waits in ("wait", "yield")
    personal_space: float = 1.2  # m, the surface gap a waiting person keeps robots at
    # ("yield"; Hall's personal distance)
    yield_look: float = 3.0  # s, how far ahead a waiting person sees a robot's way ("yield";
    # Karamouzas et al.'s tau0)

    @classmethod
    def from_dict(cls, values: dict | None) -> SocialForceParams:
        values = dict(values or {})
        allowed = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - allowed)
        if unknown:
            raise UserError(
                f"unknown social-force parameter {unknown[0]!r}; "
                f"allowed: {', '.join(sorted(allowed))}"
            )
        avoidance = values.pop("robot_avoidance", cls.robot_avoidance)
        if avoidance not in ROBOT_AVOIDANCE:
            raise UserError(
                f"social-force parameter robot_avoidance must be one of "
                f"{', '.join(ROBOT_AVOIDANCE)}, got {avoidance!r}"
            )
        arrival = values.pop("arrival", cls.arrival)
        if arrival not in ARRIVAL:
            raise UserError(
                f"social-force parameter arrival must be one of {', '.join(ARRIVAL)}, "
                f"got {arrival!r}"
            )
        try:
            numbers = {k: float(v) for k, v in values.items()}
        except (TypeError, ValueError):
            raise UserError(
                "social-force parameters are numbers (robot_avoidance and arrival names)"
            ) from None
        params = cls(robot_avoidance=avoidance, arrival=arrival, **numbers)
        for f in fields(params):
            if f.name in ("robot_avoidance", "arrival"):
                continue
            value = getattr(params, f.name)
            may_be_zero = f.name in ("c_behind", "fluctuation")
            if not math.isfinite(value) or value < 0 or (value == 0 and not may_be_zero):
                raise UserError(f"social-force parameter {f.name} must be a positive number")
        return params


ROBOT_AVOIDANCE = ("hm95", "power_law")  # SocialForceParams.robot_avoidance, by kernel code


# Only the fast-math flags that change no finite result: with contract, reassoc, arcp or afn
# the kernel's bits depended on what LLVM inlined and vectorised, which varied with the numba
# cache's contents (an ORCA world compiled first gave other social-force trajectories);
# tests/crowdsim/test_compile_order.py. It cost about 7% of the N = 1000 substep.
KERNEL_FASTMATH = {"nnan", "ninf", "nsz"}


@numba.njit(cache=True, fastmath=KERNEL_FASTMATH, error_model="numpy")
def _accelerations(
    pos, vel, pref, active, sources, seg, tau, v0, sigma, step_time, u0, r_wall, cos_phi, c_behind,
    cutoff, wall_cutoff,
):  # fmt: skip
    n = pos.shape[0]
    m = sources.shape[0]
    valid = np.ones(m, np.bool_)
    for j in range(n):
        valid[j] = active[j]
    origin, nx, ny, start, order = build_grid(sources, valid, cutoff)
    # Sources copied in cell order, with each one's elliptic step y = v dt_s and |y| computed
    # once (not once per pair); a's neighbour cells gy-1..gy+1 of one column are contiguous.
    k_all = order.size
    sx = np.empty(k_all)
    sy = np.empty(k_all)
    syx = np.empty(k_all)
    syy = np.empty(k_all)
    ss = np.empty(k_all)
    for idx in range(k_all):
        b = order[idx]
        sx[idx] = sources[b, 0]
        sy[idx] = sources[b, 1]
        yx = sources[b, 2] * step_time
        yy = sources[b, 3] * step_time
        syx[idx] = yx
        syy[idx] = yy
        ss[idx] = math.sqrt(yx * yx + yy * yy)
    acc = np.zeros((n, 2))
    cut2 = cutoff * cutoff
    near = np.empty(k_all + 1, np.int64)  # a's sources within the cutoff, in cell order
    for a in range(n):
        if not active[a]:
            continue
        px = pos[a, 0]
        py = pos[a, 1]
        ax = (pref[a, 0] - vel[a, 0]) / tau
        ay = (pref[a, 1] - vel[a, 1]) / tau
        pn = math.sqrt(pref[a, 0] ** 2 + pref[a, 1] ** 2)
        ex = pref[a, 0] / pn if pn > 1e-9 else 0.0
        ey = pref[a, 1] / pn if pn > 1e-9 else 0.0
        cx, cy = cell_of(px, py, origin, nx, ny)
        gy0 = max(cy - 1, 0)
        gy1 = min(cy + 1, ny - 1)
        # Two passes: a branch-free scan lists the sources within the cutoff (about a third
        # of the 3 x 3 cells' at every density measured), then the forces are summed over
        # that list in cell order, as the one-pass loop did (its unpredictable branch per
        # candidate cost more than the scan). The list ends at a sentinel: with a
        # data-dependent exit LLVM cannot vectorise, i.e. reorder, the sum,
        # so the result is bitwise the one-pass loop's (tests/crowdsim/test_social_force.py).
        count = 0
        for gx in range(max(cx - 1, 0), min(cx + 2, nx)):
            for idx in range(start[gx * ny + gy0], start[gx * ny + gy1 + 1]):
                rx = px - sx[idx]
                ry = py - sy[idx]
                r2 = rx * rx + ry * ry
                near[count] = idx
                count += (r2 <= cut2) & (r2 >= 1e-18) & (order[idx] != a)
        near[count] = -1
        h = 0
        while True:
            idx = near[h]
            h += 1
            if idx < 0:
                break
            rx = px - sx[idx]
            ry = py - sy[idx]
            r1 = math.sqrt(rx * rx + ry * ry)
            yx = syx[idx]
            yy = syy[idx]
            s = ss[idx]
            qx = rx - yx
            qy = ry - yy
            r2n = math.sqrt(qx * qx + qy * qy)
            sumr = r1 + r2n
            bb2 = sumr * sumr - s * s
            if bb2 < 1e-12:
                bb2 = 1e-12
            bsemi = 0.5 * math.sqrt(bb2)
            if r2n < 1e-9:
                r2n = 1e-9
            mag = (v0 / sigma) * math.exp(-bsemi / sigma) * sumr / (4.0 * bsemi)
            fx = mag * (rx / r1 + qx / r2n)
            fy = mag * (ry / r1 + qy / r2n)
            # b seen within the field of view of a's desired direction: full weight
            w = 1.0
            if -(ex * rx + ey * ry) < r1 * cos_phi:
                w = c_behind
            ax += w * fx
            ay += w * fy
        for k in range(seg.shape[0]):
            qx, qy = closest_on_segment(px, py, seg[k])
            dx = px - qx
            dy = py - qy
            d = math.sqrt(dx * dx + dy * dy)
            if d > wall_cutoff or d < 1e-9:
                continue
            mag = (u0 / r_wall) * math.exp(-d / r_wall)
            ax += mag * dx / d
            ay += mag * dy / d
        acc[a, 0] = ax
        acc[a, 1] = ay
    return acc


def sources_of(crowd: CrowdState, surroundings: Surroundings) -> np.ndarray:
    """(n + m, 4) [x, y, vx, vy] of pedestrians followed by the other agents."""
    peds = np.concatenate([crowd.position, crowd.velocity], axis=1)
    return np.ascontiguousarray(np.concatenate([peds, surroundings.agents[:, :4]], axis=0))


@numba.njit(cache=True, fastmath=KERNEL_FASTMATH, error_model="numpy")
def _ttc_force(xx, xy, vx, vy, r_sum, k, tau0, max_force):
    """Karamouzas et al. (2014)'s anticipatory force -grad_x E(tau) on a person at x (relative
    to the other disc) moving at v relative to it, the discs' radii summing to ``r_sum``; zero
    unless they touch in the future at these velocities (already touching: zero, the HM95 term
    and the contact act)."""
    a = vx * vx + vy * vy
    b = xx * vx + xy * vy  # < 0: closing
    c = xx * xx + xy * xy - r_sum * r_sum  # > 0: apart now
    if c <= 0.0 or b >= 0.0:
        return 0.0, 0.0
    disc = b * b - a * c
    if disc <= 0.0:  # the relative path misses the disc
        return 0.0, 0.0
    d = math.sqrt(disc)
    tau = c / (d - b)  # the smaller root of a t^2 + 2 b t + c, stable for small a
    # grad_x tau = (x + v tau) / d, of length r_sum / d; E'(tau) = -k (2/tau + 1/tau0) e^... / tau^2
    scale = k * (2.0 / tau + 1.0 / tau0) * math.exp(-tau / tau0) / (tau * tau * d)
    if scale * r_sum > max_force:
        scale = max_force / r_sum
    return scale * (xx + vx * tau), scale * (xy + vy * tau)


@numba.njit(cache=True)
def plan_velocities(
    position, velocity, radius, goal, speed, active, agents, seg, ahead, dt, noise, k, out,
    arrived_at,
):  # fmt: skip
    """Velocities after one explicit step of dt into ``out`` (n, 2), zero when absent.

    With ``ahead`` the model plans from where every present pedestrian is after dt at its
    current velocity (the world's lock-step, see World.substep). ``noise`` (n, 2) standard
    normal draws, ``k`` the parameters packed by ``SocialForce._pack`` (fewer arguments: a
    small crowd's substep is dominated by the call itself), ``arrived_at`` (n, 2) the arrival
    state (:func:`~crowdsim.pedestrians.grid.planned_position_and_goal_velocity`, updated in
    place). The same arithmetic, in the same order, as ``preferred_velocity``, the speed cap
    and the numpy glue did before.
    """
    tau, v0, sigma, step_time, u0, r_wall = k[0], k[1], k[2], k[3], k[4], k[5]
    cos_phi, c_behind, cutoff, wall_cutoff = k[6], k[7], k[8], k[9]
    fluctuation, vmax_factor, tolerance = k[10], k[11], k[12]
    power_law, ttc_k, ttc_tau0, ttc_max = k[13] != 0.0, k[14], k[15], k[16]
    wait_radius, personal, look = k[17], k[18], k[19]  # 0: "hold"; 0: no stepping aside
    n = position.shape[0]
    m = agents.shape[0]
    pos = np.empty((n, 2))
    pref = np.empty((n, 2))
    sources = np.empty((n + m, 4))
    for i in range(n):
        px, py, pref[i, 0], pref[i, 1] = planned_position_and_goal_velocity(
            i, position, velocity, goal, speed, active, ahead, dt, tolerance, arrived_at,
            wait_radius,
        )  # fmt: skip
        if personal > 0.0 and m > 0 and active[i] and waiting(i, goal, arrived_at):
            yx, yy = make_room_velocity(px, py, radius[i], speed[i], agents, personal, look)
            pref[i, 0] += yx
            pref[i, 1] += yy
        pos[i, 0], pos[i, 1] = px, py
        sources[i, 0], sources[i, 1] = px, py
        sources[i, 2], sources[i, 3] = velocity[i, 0], velocity[i, 1]
    for j in range(m):
        for c in range(4):
            sources[n + j, c] = agents[j, c]
    acc = _accelerations(
        pos, velocity, pref, active, sources, seg, tau, v0, sigma, step_time, u0, r_wall,
        cos_phi, c_behind, cutoff, wall_cutoff,
    )  # fmt: skip
    if power_law:
        for i in range(n):
            if active[i]:
                for j in range(m):
                    fx, fy = _ttc_force(
                        pos[i, 0] - agents[j, 0], pos[i, 1] - agents[j, 1],
                        velocity[i, 0] - agents[j, 2], velocity[i, 1] - agents[j, 3],
                        radius[i] + agents[j, 4], ttc_k, ttc_tau0, ttc_max,
                    )  # fmt: skip
                    acc[i, 0] += fx
                    acc[i, 1] += fy
    for i in range(n):
        if not active[i]:
            out[i, 0] = 0.0
            out[i, 1] = 0.0
            continue
        ax = acc[i, 0] + fluctuation * noise[i, 0] if fluctuation > 0 else acc[i, 0]
        ay = acc[i, 1] + fluctuation * noise[i, 1] if fluctuation > 0 else acc[i, 1]
        vx = velocity[i, 0] + dt * ax
        vy = velocity[i, 1] + dt * ay
        s = math.sqrt(vx * vx + vy * vy)
        f = min(1.0, vmax_factor * speed[i] / max(s, 1e-12))
        out[i, 0] = vx * f
        out[i, 1] = vy * f


class SocialForce(PedestrianModel):
    """Helbing & Molnar social force with obstacle repulsion (see the module docstring)."""

    name = "social_force"
    fused_kernel = "social_force"  # the world's one-call substep (crowdsim._world_step.FUSED)

    def __init__(self, params: SocialForceParams | dict | None = None) -> None:
        self.params = (
            params if isinstance(params, SocialForceParams) else SocialForceParams.from_dict(params)
        )
        self._rng = np.random.default_rng(0)
        self._noise = np.zeros((0, 2))  # reused buffer of the fluctuation draws
        self._arrived_at = np.zeros((0, 2))  # goal each person arrived at, NaN: not yet
        self._packed: tuple[SocialForceParams, np.ndarray] | None = None

    def reset(self, crowd: CrowdState, rng: np.random.Generator) -> None:
        self._rng = rng
        self._arrived_at = np.full((crowd.n, 2), np.nan)

    def velocities(self, crowd: CrowdState, surroundings: Surroundings, dt: float) -> np.ndarray:
        """(n, 2) velocity after one explicit step of dt (zero for inactive pedestrians)."""
        out = np.empty((crowd.n, 2))
        segments4 = np.ascontiguousarray(surroundings.segments.reshape(-1, 4))
        self._velocities(crowd, surroundings.agents, segments4, dt, False, out)
        return out

    def velocities_ahead(
        self, crowd: CrowdState, agents: np.ndarray, segments4: np.ndarray, dt: float,
        out: np.ndarray,
    ) -> None:  # fmt: skip
        """:meth:`velocities` planned from where every present pedestrian is after dt (the
        world's lock-step), into ``out``: the world's fast path, no CrowdState copy."""
        self._velocities(crowd, agents, segments4, dt, True, out)

    def _kernel_params(self) -> np.ndarray:
        """The parameters as one array for the kernel (rebuilt if ``params`` is replaced)."""
        p = self.params
        if self._packed is None or self._packed[0] is not p:
            packed = np.array([
                p.tau, p.v0, p.sigma, p.step_time, p.u0, p.r_wall,
                math.cos(math.radians(p.phi_deg)), p.c_behind, p.cutoff, p.wall_cutoff,
                p.fluctuation, p.vmax_factor, GOAL_TOLERANCE,
                float(p.robot_avoidance == "power_law"), p.ttc_k, p.ttc_tau0, p.ttc_max_force,
                p.wait_radius if p.arrival != "hold" else 0.0,
                p.personal_space if p.arrival == "yield" else 0.0, p.yield_look,
            ])  # fmt: skip
            self._packed = (p, packed)
        return self._packed[1]

    def kernel_inputs(self, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """This substep's fluctuation draws (n, 2), the packed parameters and the arrival
        state (n, 2): what :func:`plan_velocities` takes besides the crowd (the world's fused
        substep calls it once per substep, as :meth:`velocities` does)."""
        if self._noise.shape[0] != n:
            self._noise = np.zeros((n, 2))
        if self._arrived_at.shape[0] != n:  # a crowd of another size: nobody has arrived
            self._arrived_at = np.full((n, 2), np.nan)
        if self.params.fluctuation > 0:
            self._rng.standard_normal(out=self._noise)
        return self._noise, self._kernel_params(), self._arrived_at

    def _velocities(self, crowd, agents, segments4, dt, ahead, out) -> None:
        noise, k, arrived_at = self.kernel_inputs(crowd.n)
        plan_velocities(
            crowd.position, crowd.velocity, crowd.radius, crowd.goal, crowd.speed, crowd.active,
            agents, segments4, ahead, dt, noise, k, out, arrived_at,
        )  # fmt: skip

    def drive(self, crowd: CrowdState, surroundings: Surroundings, clock: Clock) -> Drive:
        return Drive.reactive(crowd, self.velocities(crowd, surroundings, clock.dt))
