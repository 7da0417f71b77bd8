"""Robot dynamics behind one small interface, coupled in lock-step with the Pymunk substeps.

The environment drives every robot through a :class:`RobotBackend`:

1. ``reset(position, heading, rng)`` at the start of an episode;
2. ``begin_step(path_world, goal_world, pedestrians)`` once per 0.4 s env step: the planner's
   8-waypoint path (world frame), the goal and the pedestrians [x, y, vx, vy] now;
3. ``advance(dt, pedestrians)`` once per Pymunk substep: the backend integrates its own
   dynamics for dt (a MuJoCo backend runs its 1 kHz steps here) and returns the robot's pose
   at the end of the substep, which drives the robot's kinematic proxy in Pymunk;
4. ``end_step()`` returns the step's info (commands, footsteps, solver statistics, fell).

A backend may also have ``set_obstacles(obstacles)``: the env calls it once after building
the scene with its :class:`crowdsim.world.Obstacles`, so that the robot's body meets the walls
(the MPC stacks of :mod:`crowdsim.robot_backends` stop at them on the LIP and add them to the
MuJoCo scene as static geoms).

Backends register by name (:func:`register_backend`); :func:`make_backend` builds one by
name or by ``"package.module:Factory"``. This module provides ``lip_direct``: the robot walks
the path with the discrete linear inverted pendulum (LIP) step map under
:data:`robot.limits.DEFAULT_LIMITS`, no MPC. It is also ``lip`` unless the plugin module
``crowdsim.robot_backends`` (MPC + LIP step map, MuJoCo) registers its own ``lip``.

Example:
    >>> import numpy as np
    >>> backend = make_backend("lip_direct")
    >>> state = backend.reset(np.zeros(2), 0.0, np.random.default_rng(0))
    >>> path = np.stack([np.arange(1, 9) * 0.4, np.zeros(8)], axis=1)  # 1 m/s straight ahead
    >>> backend.begin_step(path, np.array([5.0, 0.0]), np.zeros((0, 4)))
    >>> for _ in range(8):
    ...     state = backend.advance(0.05, np.zeros((0, 4)))
    >>> info = backend.end_step()
    >>> round(info["v_sag_end"], 3) <= 1.0, info["fell"]
    (True, False)
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from crowdsim.registry import Registry
from robot.limits import DEFAULT_LIMITS, LocomotionLimits
from robot.lip import continuous_lip, sagittal_step, step_coefficients, wrap_angle


@dataclass(frozen=True)
class RobotState:
    """Planar pose of a robot's CoM: position, heading (rad), velocity, and whether it fell."""

    x: float
    y: float
    heading: float
    vx: float
    vy: float
    fell: bool = False

    @property
    def position(self) -> np.ndarray:
        return np.array([self.x, self.y])

    @property
    def velocity(self) -> np.ndarray:
        return np.array([self.vx, self.vy])

    def as_array(self) -> np.ndarray:
        """[x, y, heading, vx, vy, fell] as float64."""
        return np.array([self.x, self.y, self.heading, self.vx, self.vy, float(self.fell)])


class RobotStates:
    """The states of m robots as one (m, 6) float64 array, rows :meth:`RobotState.as_array`
    ``[x, y, heading, vx, vy, fell]``, read and written through named views (no column
    numbers outside this class). The views share the array: writing one writes the state.

    Example:
        >>> states = RobotStates.zeros(2)
        >>> states[1] = RobotState(1.0, 2.0, 0.5, 0.3, 0.4, fell=True)
        >>> states.position[1], states.heading[1], states.fell
        (array([1., 2.]), np.float64(0.5), array([False,  True]))
        >>> float(states.speed[1]), states[1] == RobotState(1.0, 2.0, 0.5, 0.3, 0.4, True)
        (0.5, True)
        >>> states.proxy()[1]  # the Pymunk proxy's [x, y, vx, vy]
        array([1. , 2. , 0.3, 0.4])
    """

    WIDTH = 6

    def __init__(self, array: np.ndarray) -> None:
        if array.ndim != 2 or array.shape[1] != self.WIDTH:
            raise ValueError(f"robot states must be (m, {self.WIDTH}), got {array.shape}")
        self.array = array

    @classmethod
    def zeros(cls, m: int) -> RobotStates:
        return cls(np.zeros((m, cls.WIDTH)))

    def __len__(self) -> int:
        return self.array.shape[0]

    def __getitem__(self, r: int) -> RobotState:
        x, y, heading, vx, vy, fell = (float(v) for v in self.array[r])
        return RobotState(x, y, heading, vx, vy, fell > 0.5)

    def __setitem__(self, r: int, state: RobotState) -> None:
        self.array[r] = state.as_array()

    def copy(self) -> RobotStates:
        return RobotStates(self.array.copy())

    @property
    def position(self) -> np.ndarray:
        """(m, 2) x, y (a view)."""
        return self.array[:, :2]

    @property
    def heading(self) -> np.ndarray:
        """(m,) heading, rad (a view)."""
        return self.array[:, 2]

    @property
    def velocity(self) -> np.ndarray:
        """(m, 2) vx, vy (a view)."""
        return self.array[:, 3:5]

    @property
    def speed(self) -> np.ndarray:
        """(m,) |velocity|."""
        return np.hypot(self.array[:, 3], self.array[:, 4])

    @property
    def fell(self) -> np.ndarray:
        """(m,) bool: the robot fell."""
        return self.array[:, 5] > 0.5

    def proxy(self) -> np.ndarray:
        """(m, 4) [x, y, vx, vy], the state of each robot's kinematic proxy in the world
        (:attr:`crowdsim.world.World.robot_state`), a C-contiguous copy (fancy indexing alone
        gives a transposed layout, for which the world's numba kernels compile another
        specialization whose last bits differ)."""
        return self.array[:, [0, 1, 3, 4]].copy()


@runtime_checkable
class RobotBackend(Protocol):
    """What the environment needs from a robot (see the module docstring)."""

    def reset(
        self, position: np.ndarray, heading: float, rng: np.random.Generator
    ) -> RobotState: ...

    def begin_step(
        self, path_world: np.ndarray, goal_world: np.ndarray, pedestrians: np.ndarray
    ) -> None: ...

    def advance(self, dt: float, pedestrians: np.ndarray) -> RobotState: ...

    def end_step(self) -> dict[str, Any]: ...


# the robot backends by name; crowdsim.robot_backends registers "lip" and "mujoco" at import
BACKENDS = Registry(
    "robot backend", group="crowdsim.backends", plugins=("crowdsim.robot_backends",)
)


def register_backend(name: str, factory: Callable[..., RobotBackend] | None = None):  # noqa: ANN201
    """Register ``factory`` under ``name`` (usable as a decorator)."""
    return BACKENDS.register(name, factory) if factory is not None else BACKENDS.register(name)


def backend_names() -> tuple[str, ...]:
    return tuple(sorted(BACKENDS.names()))


def make_backend(name: str, **kwargs: Any) -> RobotBackend:
    """A backend by registered name or ``"package.module:Factory"``."""
    return BACKENDS.make(name, **kwargs)


@register_backend("lip_direct")
class LipBackend:
    """Digit as a linear inverted pendulum stepping every T = limits.step_time.

    At each step start (touchdown) the heading turns toward the path's first waypoint by at
    most ``dth_max``; in the new heading frame the sagittal CoM obeys the LIP
    x(t) = x0 cosh(wt) + v0/w sinh(wt) about the new stance foot (x0 = -u_f). The end-of-step
    velocity v_T that puts the CoM on the waypoint, v_T = d w / tanh(wT/2) - v0, is clipped to
    [v_sag_min, v_sag_max] and the foot placement u_f = (v0 cosh(wT) - v_T)/(w sinh(wT)) to
    [u_f_min, u_f_max] (v_T is recomputed from the clipped u_f, so the motion stays a LIP).
    The lateral velocity is held at the path's lateral rate clipped to +-v_lat_max. The LIP
    never falls; ``fell`` is always False (the MuJoCo backend detects falls). The step map
    and the flow are robot/lip.py's (:func:`robot.lip.step_coefficients`,
    :func:`robot.lip.continuous_lip`), the one LIP stepper of the package.
    """

    def __init__(self, limits: LocomotionLimits | None = None) -> None:
        self.limits = limits or DEFAULT_LIMITS
        self._coef = step_coefficients(self.limits)
        self._reset_state(np.zeros(2), 0.0)

    def _reset_state(self, position: np.ndarray, heading: float) -> None:
        self._foot = np.asarray(position, float).copy()  # sagittal origin of the step
        self._lat0 = np.asarray(position, float).copy()
        self._heading0 = heading
        self._heading = heading
        self._v_sag = 0.0
        self._v_lat = 0.0
        self._x0 = 0.0
        self._v0 = 0.0
        self._t = 0.0
        self._state = RobotState(float(position[0]), float(position[1]), heading, 0.0, 0.0)
        self._info: dict[str, Any] = {}

    def reset(self, position: np.ndarray, heading: float, rng: np.random.Generator) -> RobotState:
        self._reset_state(np.asarray(position, float), wrap_angle(float(heading)))
        return self._state

    def begin_step(
        self, path_world: np.ndarray, goal_world: np.ndarray, pedestrians: np.ndarray
    ) -> None:
        lim, k = self.limits, self._coef
        w, T = k.omega, k.step_time
        pos = self._state.position
        target = np.asarray(path_world, float).reshape(-1, 2)[0]
        if not np.isfinite(target).all():
            target = pos
        d = target - pos
        heading0 = self._state.heading
        if np.hypot(*d) > 1e-3:
            want = wrap_angle(math.atan2(d[1], d[0]) - heading0)
        else:
            want = 0.0
        dth = float(np.clip(want, -lim.dth_max, lim.dth_max))
        heading1 = wrap_angle(heading0 + dth)
        e = np.array([math.cos(heading1), math.sin(heading1)])
        n = np.array([-e[1], e[0]])
        # the previous step's velocity, seen in the new heading frame
        v_prev = self._state.velocity
        v0 = float(v_prev @ e)
        d_sag, d_lat = float(d @ e), float(d @ n)
        v_track = d_sag * w / math.tanh(w * T / 2.0) - v0
        v_T = float(np.clip(v_track, lim.v_sag_min, lim.v_sag_max))
        u_f = (v_T - k.c * v0) / k.d  # the step map's end velocity, inverted
        u_f_c = float(np.clip(u_f, lim.u_f_min, lim.u_f_max))
        v_T = float(sagittal_step(v0, u_f_c, lim)[1])
        v_lat = float(np.clip(d_lat / T, -lim.v_lat_max, lim.v_lat_max))
        self._foot = pos + u_f_c * e
        self._lat0 = pos
        self._x0, self._v0 = -u_f_c, v0
        self._e, self._n = e, n
        self._heading0, self._heading = heading0, heading1
        self._v_lat = v_lat
        self._t = 0.0
        self._info = {
            "u_f": u_f_c,
            "dtheta": dth,
            "v_sag_end": v_T,
            "v_lat": v_lat,
            "footstep": self._foot.tolist(),
            "clipped": bool(
                abs(want - dth) > 1e-12
                or abs(v_track - v_T) > 1e-9
                or u_f != u_f_c
                or abs(d_lat / T - v_lat) > 1e-12
            ),
            "fell": False,
        }

    def advance(self, dt: float, pedestrians: np.ndarray) -> RobotState:
        if not self._info:  # advance without begin_step: stand still
            return self._state
        T = self.limits.step_time
        self._t += dt
        t = self._t
        x, xd = (float(v) for v in continuous_lip(self._x0, self._v0, t, self.limits))
        p = self._foot + x * self._e + self._v_lat * t * self._n
        v = xd * self._e + self._v_lat * self._n
        frac = min(t / T, 1.0)
        heading = wrap_angle(self._heading0 + frac * wrap_angle(self._heading - self._heading0))
        self._state = RobotState(float(p[0]), float(p[1]), heading, float(v[0]), float(v[1]))
        return self._state

    def end_step(self) -> dict[str, Any]:
        info = dict(self._info)
        self._info = {}
        return info

    def state(self) -> RobotState:
        """The current pose (as last returned by reset/advance)."""
        return self._state


# "lip" is this MPC-free tracker unless a plugin (crowdsim.robot_backends: planner path ->
# MPC -> LIP step map) registers its own "lip"; "lip_direct" always names this one.
register_backend("lip", LipBackend)
