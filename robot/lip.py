"""Linear inverted pendulum (LIP) step map and ALIP closed forms for Digit.

The step map is the discrete sagittal LIP of Shamsah & Zhao (Sec. III-A, eqs. for
``x_(q+1)`` and the global CoM): one walking step lasts ``T`` (``limits.step_time``), the CoM
height is ``H`` (``limits.com_height``) and ``omega = sqrt(g / H)``::

    x_(q+1)    = sinh(wT)/w * xdot_q + (1 - cosh(wT)) * u_f       (CoM advance over the step)
    xdot_(q+1) = cosh(wT)   * xdot_q - w sinh(wT)     * u_f       (sagittal velocity at its end)
    th_(q+1)   = th_q + u_dth
    p_(q+1)    = p_q + [cos th_q, sin th_q] * x_(q+1)

``u_f`` is the sagittal foot position relative to the CoM at touchdown, so the CoM relative to
the stance foot runs from ``-u_f`` to ``sinh(wT)/w * xdot_q - cosh(wT) * u_f`` during the step
(:func:`com_offset_end`).  All functions broadcast over leading array dimensions.

The ALIP functions are the closed forms of Gong & Grizzle (2022) as listed in
``shared/digit/FACTS.md``; the low-level controller (robot/alip.py) calls them.

Example:
    >>> from robot.lip import LipState, advance, steady_state_foot_placement
    >>> s = LipState(x=0.0, y=0.0, theta=0.0, xdot=0.5)
    >>> u = float(steady_state_foot_placement(0.5))
    >>> s1 = advance(s, u_f=u, u_dth=0.0)
    >>> round(s1.xdot, 6), round(s1.x, 3)
    (0.5, 0.178)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robot.limits import DEFAULT_LIMITS, GRAVITY, LocomotionLimits

ArrayLike = float | np.ndarray


@dataclass(frozen=True)
class StepCoefficients:
    """Sagittal step-map coefficients: ``dx = a xdot + b u_f``, ``xdot' = c xdot + d u_f``."""

    a: float  # sinh(wT)/w, s
    b: float  # 1 - cosh(wT)
    c: float  # cosh(wT)
    d: float  # -w sinh(wT), 1/s
    omega: float
    step_time: float


def step_coefficients(limits: LocomotionLimits = DEFAULT_LIMITS) -> StepCoefficients:
    """The LIP step-map coefficients for ``limits.step_time`` and ``limits.com_height``."""
    w, t = limits.omega, limits.step_time
    return StepCoefficients(
        a=math.sinh(w * t) / w,
        b=1.0 - math.cosh(w * t),
        c=math.cosh(w * t),
        d=-w * math.sinh(w * t),
        omega=w,
        step_time=t,
    )


@dataclass(frozen=True)
class LipState:
    """Planar LIP state at a touchdown: global CoM ``(x, y)``, heading ``theta``, sagittal
    CoM velocity ``xdot`` (m, m, rad in (-pi, pi], m/s)."""

    x: float
    y: float
    theta: float
    xdot: float

    def as_array(self) -> np.ndarray:
        return np.array([self.x, self.y, self.theta, self.xdot], dtype=float)

    @classmethod
    def from_array(cls, s: np.ndarray) -> LipState:
        s = np.asarray(s, dtype=float)
        return cls(float(s[0]), float(s[1]), float(wrap_angle(s[2])), float(s[3]))


def wrap_angle(theta: ArrayLike) -> ArrayLike:
    """Heading wrapped into (-pi, pi] with atan2(sin, cos): the project's one angle wrap.

    A Python float goes through ``math`` (libm), anything else through numpy: numpy's
    vectorised sin/cos differ from libm in the last bit for about 8% of inputs, so each caller
    keeps the arithmetic (and the bits) it had.

    >>> wrap_angle(-math.pi), round(wrap_angle(3 * math.pi / 2), 12)
    (3.141592653589793, -1.570796326795)
    >>> wrap_angle(np.array([-np.pi, 0.5])).tolist()
    [3.141592653589793, 0.5]
    """
    if type(theta) is float:
        w = math.atan2(math.sin(theta), math.cos(theta))
        return math.pi if w == -math.pi else w
    out = np.arctan2(np.sin(theta), np.cos(theta))
    # atan2 gives -pi for the negative zero branch; the convention is (-pi, pi]
    out = np.where(out <= -np.pi, np.pi, out)
    return float(out) if np.ndim(out) == 0 else out


def sagittal_step(
    xdot: ArrayLike, u_f: ArrayLike, limits: LocomotionLimits = DEFAULT_LIMITS
) -> tuple[ArrayLike, ArrayLike]:
    """One sagittal LIP step: returns (CoM advance x_(q+1), end-of-step velocity xdot_(q+1))."""
    k = step_coefficients(limits)
    xdot = np.asarray(xdot, dtype=float)
    u_f = np.asarray(u_f, dtype=float)
    return k.a * xdot + k.b * u_f, k.c * xdot + k.d * u_f


def step_states(
    states: np.ndarray, inputs: np.ndarray, limits: LocomotionLimits = DEFAULT_LIMITS
) -> np.ndarray:
    """Vectorised step map: ``states`` (..., 4) = (x, y, th, xdot), ``inputs`` (..., 2) =
    (u_f, u_dth) -> next states (..., 4).  The heading is not wrapped (continuous)."""
    s = np.asarray(states, dtype=float)
    u = np.asarray(inputs, dtype=float)
    dx, v1 = sagittal_step(s[..., 3], u[..., 0], limits)
    out = np.empty(np.broadcast_shapes(s.shape, u.shape[:-1] + (4,)))
    out[..., 0] = s[..., 0] + np.cos(s[..., 2]) * dx
    out[..., 1] = s[..., 1] + np.sin(s[..., 2]) * dx
    out[..., 2] = s[..., 2] + u[..., 1]
    out[..., 3] = v1
    return out


def rollout(
    state0: np.ndarray, inputs: np.ndarray, limits: LocomotionLimits = DEFAULT_LIMITS
) -> np.ndarray:
    """States S_0..S_N (N+1, 4) from S_0 (4,) under inputs (N, 2), vectorised over the horizon
    (the velocity recursion is linear; headings are cumulative sums; positions are sums)."""
    k = step_coefficients(limits)
    s0 = np.asarray(state0, dtype=float)
    u = np.asarray(inputs, dtype=float)
    n = u.shape[0]
    powers = k.c ** np.arange(n + 1)
    # xdot_(q+1) = c^(q+1) xdot_0 + sum_i c^(q-i) d u_f,i
    lower = np.tril(powers[np.subtract.outer(np.arange(n), np.arange(n)).clip(0)])
    xdot = np.empty(n + 1)
    xdot[0] = s0[3]
    xdot[1:] = powers[1:] * s0[3] + k.d * (lower @ u[:, 0])
    theta = s0[2] + np.concatenate(([0.0], np.cumsum(u[:, 1])))
    dx = k.a * xdot[:-1] + k.b * u[:, 0]
    out = np.empty((n + 1, 4))
    out[0, :2] = s0[:2]
    out[1:, 0] = s0[0] + np.cumsum(np.cos(theta[:-1]) * dx)
    out[1:, 1] = s0[1] + np.cumsum(np.sin(theta[:-1]) * dx)
    out[:, 2] = theta
    out[:, 3] = xdot
    return out


def advance(
    state: LipState, u_f: float, u_dth: float, limits: LocomotionLimits = DEFAULT_LIMITS
) -> LipState:
    """The state at the next touchdown after one step with foot placement ``u_f`` and heading
    change ``u_dth`` (the ``lip`` backend of the environment)."""
    nxt = step_states(state.as_array(), np.array([u_f, u_dth], dtype=float), limits)
    return LipState.from_array(nxt)


def com_offset_end(
    xdot: ArrayLike, u_f: ArrayLike, limits: LocomotionLimits = DEFAULT_LIMITS
) -> ArrayLike:
    """CoM position relative to the stance foot at the end of a step (it is ``-u_f`` at its
    start): ``sinh(wT)/w * xdot - cosh(wT) * u_f``."""
    k = step_coefficients(limits)
    return k.a * np.asarray(xdot, dtype=float) - k.c * np.asarray(u_f, dtype=float)


def steady_state_foot_placement(
    v: ArrayLike, limits: LocomotionLimits = DEFAULT_LIMITS
) -> ArrayLike:
    """Foot placement that keeps the end-of-step velocity at ``v``: u_f = (1 - cosh) v / d."""
    k = step_coefficients(limits)
    return (1.0 - k.c) * np.asarray(v, dtype=float) / k.d


def steady_step_length(v: ArrayLike, limits: LocomotionLimits = DEFAULT_LIMITS) -> ArrayLike:
    """CoM advance per step when walking steadily with end-of-step velocity ``v``."""
    k = step_coefficients(limits)
    v = np.asarray(v, dtype=float)
    return k.a * v + k.b * steady_state_foot_placement(v, limits)


def mean_to_end_velocity(v_mean: ArrayLike, limits: LocomotionLimits = DEFAULT_LIMITS) -> ArrayLike:
    """End-of-step velocity of steady walking whose mean speed over a step is ``v_mean``:
    the factor (wT/2) coth(wT/2) (about 1.12 for H = 1.02 m, T = 0.4 s)."""
    half = 0.5 * limits.omega * limits.step_time
    return np.asarray(v_mean, dtype=float) * half / math.tanh(half)


def continuous_lip(
    p0: ArrayLike, pdot0: ArrayLike, t: ArrayLike, limits: LocomotionLimits = DEFAULT_LIMITS
) -> tuple[ArrayLike, ArrayLike]:
    """Closed-form flow of the continuous LIP ``p'' = w^2 p`` (CoM relative to the stance foot)."""
    w = limits.omega
    t = np.asarray(t, dtype=float)
    ch, sh = np.cosh(w * t), np.sinh(w * t)
    return ch * p0 + sh / w * pdot0, w * sh * p0 + ch * pdot0


# ---------------------------------------------------------------- ALIP (Gong & Grizzle 2022)


def alip_predict_momentum(
    x_c: ArrayLike,
    ang_mom: ArrayLike,
    time_left: ArrayLike,
    mass: float,
    com_height: float = DEFAULT_LIMITS.com_height,
) -> ArrayLike:
    """Predicted angular momentum about the stance contact at the end of the step:
    ``L_hat = m H l sinh(l tau) x_c + cosh(l tau) L``, with ``tau = T - t`` and
    ``l = sqrt(g / H)``."""
    lam = math.sqrt(GRAVITY / com_height)
    tau = np.asarray(time_left, dtype=float)
    return mass * com_height * lam * np.sinh(lam * tau) * np.asarray(x_c) + np.cosh(
        lam * tau
    ) * np.asarray(ang_mom)


def alip_next_com_offset(
    ang_mom_des: ArrayLike,
    ang_mom_pred: ArrayLike,
    mass: float,
    com_height: float = DEFAULT_LIMITS.com_height,
    step_time: float = DEFAULT_LIMITS.step_time,
) -> ArrayLike:
    """CoM position relative to the next stance contact that reaches ``L_des`` one step later:
    ``x_c+ = (L_des - cosh(l T) L_hat) / (m H l sinh(l T))``; the swing foot lands at
    ``p_CoM(T) - x_c+``."""
    lam = math.sqrt(GRAVITY / com_height)
    return (np.asarray(ang_mom_des) - math.cosh(lam * step_time) * np.asarray(ang_mom_pred)) / (
        mass * com_height * lam * math.sinh(lam * step_time)
    )


def alip_sagittal_momentum_target(
    v_des: ArrayLike, mass: float, com_height: float = DEFAULT_LIMITS.com_height
) -> ArrayLike:
    """Sagittal target ``L_y_des = m H v_x_des`` (``v_des`` is the end-of-step velocity; see
    :func:`mean_to_end_velocity` for a commanded mean speed)."""
    return mass * com_height * np.asarray(v_des, dtype=float)


def alip_lateral_momentum_target(
    v_y_des: ArrayLike,
    stance_sign: ArrayLike,
    mass: float,
    com_height: float = DEFAULT_LIMITS.com_height,
    step_width: float = DEFAULT_LIMITS.step_width,
    step_time: float = DEFAULT_LIMITS.step_time,
) -> ArrayLike:
    """Lateral target ``L_x_des = s (1/2) m H W l sinh(l T) / (1 + cosh(l T)) + m H v_y_des``,
    with ``s = +-1`` alternating with the stance leg (the low level chooses the convention)."""
    lam = math.sqrt(GRAVITY / com_height)
    periodic = (
        0.5 * step_width * lam * math.sinh(lam * step_time) / (1.0 + math.cosh(lam * step_time))
    )
    return (
        mass
        * com_height
        * (np.asarray(stance_sign, dtype=float) * periodic + np.asarray(v_y_des, dtype=float))
    )
