"""The low levels a robot stack walks with: each executes the MPC's first step of every 0.4 s
env step while the Pymunk world substeps (:class:`crowdsim.robot_backends.RobotStack`).

- :class:`LipLowLevel` (backend ``lip``): the discrete LIP step map of robot/lip.py with the
  MPC's first foot placement and heading change (the seed paper's Fig. 5b), and the sideways
  drift of the lateral velocities commanded one and two steps before (robot/mpc/lateral.py:
  a command sets the drift one step later, as on the walker); between touchdowns the CoM
  follows the continuous LIP flow, so the Pymunk proxy moves smoothly.
- :class:`MujocoLowLevel` (backend ``mujoco``): :class:`robot.sim.DigitSim`, the Digit-like
  robot under ALIP foot placement and full-body control at 1 kHz, commanded with the MPC's
  mean sagittal speed, heading change and lateral velocity for the step; the pedestrians
  near the robot are MuJoCo mocap capsules (contacts are physical).

Example:
    >>> import numpy as np
    >>> from crowdsim.low_levels import LipLowLevel
    >>> low = LipLowLevel()
    >>> low.reset(np.zeros(2), 0.0)
    >>> low.command(-0.1, 0.0, 0.0, 0.0)  # stance foot 0.1 m behind the CoM, no turn
    >>> low.advance(0.4)
    >>> low.end_step()
    >>> s = low.lip_state()
    >>> round(s.x, 3), round(s.xdot, 3), low.footsteps  # the CoM falls forward over it
    (0.087, 0.491, [(0.0, -0.1, 0.0)])
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from robot.limits import DEFAULT_LIMITS, LocomotionLimits
from robot.lip import (
    LipState,
    mean_to_end_velocity,
    step_coefficients,
    wrap_angle,
)

CAPSULE_RADIUS = 3.0  # m, pedestrians placed as MuJoCo capsules around the robot
# Walking steps over which the MuJoCo robot's sideways velocity is averaged: the CoM sways
# left and right in alternate steps (stepping in place, its lateral velocity is 0.16 m/s
# median, up to 0.39 m/s; averaged over two steps below 0.01 m/s), so two steps cancel it
GAIT_STEPS = 2


class LipLowLevel:
    """The LIP step map as the low level: the MPC's first step is executed exactly."""

    name = "lip"

    def __init__(self, limits: LocomotionLimits = DEFAULT_LIMITS) -> None:
        self.limits = limits
        self.coef = step_coefficients(limits)
        self.fell = False
        self.fall_time: float | None = None
        self.fall_reason: str | None = None
        self.time = 0.0
        self._now: tuple[np.ndarray, np.ndarray, float] | None = None
        self._flow: dict[float, tuple[float, float, float]] = {}
        self._flow_limits: LocomotionLimits | None = None

    def reset(self, position: np.ndarray, heading: float) -> None:
        self._now = None
        heading = wrap_angle(float(heading))
        self.state = LipState(float(position[0]), float(position[1]), heading, 0.0)
        self._next = self.state
        self._u_f, self._u_dth, self._tau = 0.0, 0.0, 0.0
        self.time = 0.0
        self.footsteps: list[tuple[float, float, float]] = []
        # lateral drift velocities commanded two and one steps ago, and the drift (start, end
        # velocity) of the step being walked
        self._lat_cmds = (0.0, 0.0)
        self._lat = (0.0, 0.0)

    def lip_state(self) -> LipState:
        return self.state

    def command(
        self, u_f: float, u_dth: float, v_sag: float, dth: float, v_lat: float = 0.0
    ) -> None:
        from robot.lip import advance
        from robot.mpc.result import lateral_drift

        self._now = None
        self._u_f, self._u_dth, self._tau = float(u_f), float(u_dth), 0.0
        nxt = advance(self.state, u_f, u_dth, self.limits)
        th = self.state.theta
        # this step drifts sideways as commanded before; ``v_lat`` sets the next step's end
        self._lat = self._lat_cmds
        self._lat_cmds = (self._lat_cmds[1], float(v_lat))
        dy = lateral_drift(*self._lat, self.limits)
        self._next = LipState(nxt.x - math.sin(th) * dy, nxt.y + math.cos(th) * dy, nxt.theta,
                              nxt.xdot)  # fmt: skip
        foot = np.array([self.state.x, self.state.y]) + u_f * np.array([math.cos(th), math.sin(th)])
        self.footsteps.append((self.time, float(foot[0]), float(foot[1])))

    def advance(self, dt: float) -> None:
        self._now = None
        self._tau = min(self._tau + dt, self.limits.step_time)
        self.time += dt

    def end_step(self) -> None:
        nxt = self._next
        self.state = LipState(nxt.x, nxt.y, wrap_angle(float(nxt.theta)), nxt.xdot)
        self._tau = 0.0
        self._now = None

    def block(self, position: np.ndarray) -> None:
        """An obstacle stopped the CoM at ``position``: the rest of the step is a stop there
        (a perfectly inelastic impact; the LIP has no velocity across its heading to keep)."""
        _, _, th = self.position_velocity()
        self._now = None
        self.state = LipState(float(position[0]), float(position[1]), wrap_angle(float(th)), 0.0)
        self._next = self.state
        self._u_f, self._u_dth, self._tau = 0.0, 0.0, 0.0
        self._lat = (0.0, 0.0)

    def com(self) -> np.ndarray:
        return self.position_velocity()[0]

    def walking_velocity(self) -> np.ndarray:
        """The velocity contacts are attributed with: the LIP's own (it has no sway)."""
        return self.position_velocity()[1]

    def position_velocity(self) -> tuple[np.ndarray, np.ndarray, float]:
        """CoM ground position, velocity and heading now (continuous LIP flow in the step)."""
        if self._now is None:  # once per state: a substep asks for it two or three times
            self._now = self._flow_now()
        pos, vel, th = self._now
        return pos.copy(), vel.copy(), th

    def _flow_now(self) -> tuple[np.ndarray, np.ndarray, float]:
        s = self.state
        th = s.theta
        c, sn = math.cos(th), math.sin(th)
        if self._tau <= 0.0:
            return np.array([s.x, s.y]), np.array([s.xdot * c, s.xdot * sn]), th
        # robot.lip.continuous_lip's closed form, its cosh and sinh taken once per time into
        # the step (the same numpy calls on the same values; the rest in the same order)
        ch, sh, w = self._flow_coefficients(self._tau)  # (self._step_cosh_sinh: set too)
        p0, pdot0 = -self._u_f, s.xdot
        along = ch * p0 + sh / w * pdot0 + self._u_f
        v = w * sh * p0 + ch * pdot0
        px, py, vx, vy = s.x + along * c, s.y + along * sn, v * c, v * sn
        e_start, e_end = self._lat
        if e_start or e_end:  # the lateral drift on the LIP flow from e_start to e_end
            cosh_step, sinh_step = self._step_cosh_sinh
            y0 = (e_end - cosh_step * e_start) / (w * sinh_step)
            off = ch * y0 + sh / w * e_start - y0
            v_off = w * sh * y0 + ch * e_start
            px, py = px + off * -sn, py + off * c
            vx, vy = vx + v_off * -sn, vy + v_off * c
        # the heading turns at touchdown; blend it over the step for a smooth proxy
        frac = self._tau / self.limits.step_time
        return np.array([px, py]), np.array([vx, vy]), wrap_angle(float(th + frac * self._u_dth))

    def _flow_coefficients(self, tau: float) -> tuple[float, float, float]:
        """(cosh(w tau), sinh(w tau), w) as robot.lip.continuous_lip computes them."""
        if self._flow_limits is not self.limits:
            self._flow.clear()
            self._flow_limits = lim = self.limits
            w, t_step = lim.omega, lim.step_time
            self._step_cosh_sinh = (math.cosh(w * t_step), math.sinh(w * t_step))
        got = self._flow.get(tau)
        if got is None:
            w = self.limits.omega
            t = np.asarray(tau, dtype=float)
            got = (float(np.cosh(w * t)), float(np.sinh(w * t)), w)
            if len(self._flow) > 256:  # the times in a step repeat: a few dozen at most
                self._flow.clear()
            self._flow[tau] = got
        return got


class MujocoLowLevel:
    """Digit in MuJoCo (:class:`robot.sim.DigitSim`) as the low level.

    ``qpos_rate`` (Hz) sets how often the full MuJoCo state is recorded for playback;
    ``walker`` holds walking-controller settings over their defaults (robot.gait.walker_params).
    """

    name = "mujoco"

    def __init__(
        self,
        limits: LocomotionLimits = DEFAULT_LIMITS,
        seed: int = 0,
        n_slots: int = 16,
        qpos_rate: float = 50.0,
        walker: Mapping[str, float | None] | None = None,
    ) -> None:
        from robot.gait import walker_params
        from robot.sim import DigitSim

        self.limits = limits
        self.seed = seed
        self.params = walker_params(walker)
        self.sim = DigitSim(seed=seed, n_pedestrian_slots=n_slots, params=self.params)
        self.n_slots = n_slots
        self.qpos_every = max(1, int(round(1.0 / (qpos_rate * self.sim.model.opt.timestep))))
        self.fell = False
        self.fall_time: float | None = None
        self.fall_reason: str | None = None
        self.time = 0.0
        self.slot_ids = np.full(n_slots, -1, dtype=np.int64)

    def set_obstacles(self, segments: np.ndarray, polygons: tuple[np.ndarray, ...]) -> None:
        """Rebuild the MuJoCo scene with the walls and polygons as static geoms."""
        from robot.sim import DigitSim

        segs = np.asarray(segments, float).reshape(-1, 2, 2)
        if segs.shape[0] == 0 and not polygons:
            return
        self.sim = DigitSim(
            seed=self.seed, n_pedestrian_slots=self.n_slots, params=self.params,
            obstacle_segments=segs, obstacle_polygons=tuple(polygons),
        )  # fmt: skip

    def reset(self, position: np.ndarray, heading: float) -> None:
        sim = self.sim
        sim.reset(x=float(position[0]), y=float(position[1]), heading=float(heading))
        # Pre-roll: the robot stands and shifts its weight before the first walking step; the
        # episode clock starts when walking starts, so env steps align with walking steps.
        self._t0 = sim.time + sim.start_delay
        sim.advance(sim.start_delay)
        self.time = 0.0
        self.fell, self.fall_time, self.fall_reason = False, None, None
        self.qpos_times: list[float] = [0.0]
        self.qpos: list[np.ndarray] = [sim.qpos]
        self._last_slot_contacts: set[int] = set()
        self._step_start = (sim.time, sim.com_position()[:2].copy())
        self._step_mean_speed: float | None = None
        self._trail = [(0.0, sim.com_position()[:2].copy())]  # (time, CoM) at each advance

    def take_qpos(self) -> tuple[np.ndarray, np.ndarray]:
        """(times (n,), states (n, nq)) recorded since the last call, and forgets them: a
        caller that streams them to disk keeps this memory from growing with the episode
        (``qpos_times``/``qpos`` then hold only what was recorded since)."""
        times = np.asarray(self.qpos_times, float)
        if self.qpos:
            states = np.asarray(self.qpos, float)
        else:
            states = np.zeros((0, np.shape(self.sim.qpos)[0]))
        self.qpos_times, self.qpos = [], []
        return times, states

    def lip_state(self) -> LipState:
        """The MPC's LIP state at this step boundary.  Its velocity is the LIP end-of-step
        velocity of the step just walked, from that step's mean sagittal speed (the same
        conversion as :meth:`command`, the other way): the full body's CoM velocity at the
        boundary is about 8% below the LIP's (its profile over a step is flatter), and an
        MPC fed the instantaneous velocity plans every step from a robot slower than the
        one it commanded.  Before the first walking step: the instantaneous velocity."""
        sim = self.sim
        com = sim.com_position()
        th = sim.heading()
        if self._step_mean_speed is None:
            vel = sim.com_velocity()
            xdot = float(vel[0] * math.cos(th) + vel[1] * math.sin(th))
        else:
            xdot = float(mean_to_end_velocity(self._step_mean_speed, self.limits))
        return LipState(float(com[0]), float(com[1]), th, xdot)

    def command(
        self, u_f: float, u_dth: float, v_sag: float, dth: float, v_lat: float = 0.0
    ) -> None:
        # DigitSim takes the mean sagittal speed of the step; the MPC gives its end velocity.
        # Its lateral velocity is the end-of-step drift of the next step, as the MPC's u_lat[1].
        half = 0.5 * self.limits.omega * self.limits.step_time
        v_mean = float(v_sag) * math.tanh(half) / half
        self.sim.set_command(v_sag=v_mean, dth=float(dth), v_lat=float(v_lat))

    def set_pedestrians(self, peds: np.ndarray, ids: np.ndarray, radius: float) -> None:
        """Drive up to ``n_slots`` pedestrians within ``CAPSULE_RADIUS`` (closest first) as
        MuJoCo bodies.  A pedestrian keeps its slot while it stays near (its body is driven
        on, never teleported); one new to the scene is placed in a free slot."""
        here = self.sim.com_position()[:2]
        if peds.shape[0]:
            d = np.linalg.norm(peds[:, :2] - here, axis=1)
            near = np.flatnonzero(d < CAPSULE_RADIUS)
            near = near[np.argsort(d[near], kind="stable")][: self.n_slots]
        else:
            near = np.zeros(0, dtype=int)
        near_ids = ids[near]
        keep = np.isin(self.slot_ids, near_ids)
        self.slot_ids[~keep] = -1
        slot_of = {int(pid): k for k, pid in enumerate(self.slot_ids) if pid >= 0}
        free = iter(np.flatnonzero(self.slot_ids < 0).tolist())
        slots = np.zeros(near.size, dtype=int)
        placed = np.zeros(near.size, dtype=bool)
        for j, pid in enumerate(near_ids.tolist()):
            if pid in slot_of:
                slots[j] = slot_of[pid]
            else:
                slots[j] = next(free)
                self.slot_ids[slots[j]] = pid
                placed[j] = True
        self.sim.set_pedestrians(
            peds[near, :2], peds[near, 2:4], radius=radius, placed=placed, slots=slots
        )

    def advance(self, dt: float) -> None:
        sim = self.sim
        timestep = sim.model.opt.timestep
        n = int(round(dt / timestep))
        chunk = self.qpos_every
        done = 0
        while done < n:
            k = min(chunk - (int(round((sim.time - self._t0) / timestep)) % chunk), n - done)
            sim.advance(k * timestep)
            done += k
            if int(round((sim.time - self._t0) / timestep)) % chunk == 0:
                self.qpos_times.append(sim.time - self._t0)
                self.qpos.append(sim.qpos)
        self.time = sim.time - self._t0
        window = GAIT_STEPS * self.limits.step_time + 1e-9
        self._trail.append((self.time, sim.com_position()[:2].copy()))
        while len(self._trail) > 2 and self.time - self._trail[1][0] >= window:
            self._trail.pop(0)  # the oldest kept is the last at least a window back
        if sim.fell and not self.fell:
            self.fell, self.fall_reason = True, sim.fall_reason
            self.fall_time = float(sim.fall_time - self._t0) if sim.fall_time is not None else None

    def contact_ids(self) -> set[int]:
        """Ids of the pedestrians whose capsules touch a robot geom now."""
        out = set()
        for c in self.sim.pedestrian_contacts():
            pid = int(self.slot_ids[c.slot])
            if pid >= 0:
                out.add(pid)
        return out

    def obstacle_contact(self) -> bool:
        return self.sim.obstacle_contact() is not None

    def end_step(self) -> None:
        sim = self.sim
        t0, c0 = self._step_start
        com, th = sim.com_position()[:2].copy(), sim.heading()
        if sim.time - t0 > 1e-9:
            d = com - c0
            self._step_mean_speed = float(d[0] * math.cos(th) + d[1] * math.sin(th)) / (
                sim.time - t0
            )
        self._step_start = (sim.time, com)

    def com(self) -> np.ndarray:
        return self.sim.com_position()[:2]

    def position_velocity(self) -> tuple[np.ndarray, np.ndarray, float]:
        """Pelvis ground position (drives the Pymunk proxy), CoM velocity, heading.

        The velocity is the body's, its gait's sway included: the proxy's velocity stays the
        rate of the position it is given (the pelvis sways too), and it is what pedestrians
        perceive and the planner observes. Contacts are attributed with
        :meth:`walking_velocity` instead.
        """
        sim = self.sim
        return sim.pelvis_position()[:2], sim.com_velocity()[:2], sim.heading()

    def walking_velocity(self) -> np.ndarray:
        """The robot's motion without its gait's sway, as a pedestrian's disc velocity is (and
        as the LIP low level's, which has no sway): along the heading the CoM velocity now (it
        varies by about 0.03 m/s over a step), across it the CoM's mean velocity over the last
        ``GAIT_STEPS`` steps (:meth:`walking_lateral`). Contacts are attributed with it."""
        sim = self.sim
        th = sim.heading()
        e = np.array([math.cos(th), math.sin(th)])
        side = np.array([-e[1], e[0]])
        v_sag = float(sim.com_velocity()[:2] @ e)
        return v_sag * e + self.walking_lateral(th) * side

    def walking_lateral(self, heading: float) -> float:
        """The CoM's mean velocity across ``heading`` over the last ``GAIT_STEPS`` steps (over
        what there is of them after a reset), left positive: the sway cancels in it."""
        t0, c0 = self._trail[0]
        span = self.time - t0
        side = np.array([-math.sin(heading), math.cos(heading)])
        if span <= 1e-9:
            return float(self.sim.com_velocity()[:2] @ side)
        return float((self.sim.com_position()[:2] - c0) @ side) / span

    @property
    def footsteps(self) -> list[tuple[float, float, float]]:
        return [(f.time - self._t0, f.x, f.y) for f in self.sim.footsteps]
