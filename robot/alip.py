"""ALIP foot placement (Gong & Grizzle 2022) for one walking step of duration T.

Per horizontal axis the angular-momentum LIP is ``dx/dt = L / (m H)``, ``dL/dt = m g x`` with
``x`` the CoM relative to the stance contact and ``L`` the angular momentum about the contact,
both expressed so that ``L / (m H)`` is a velocity along the axis (for the lateral axis this is
``-L_x``). The foot placement predicts the end-of-step momentum ``L_hat`` from the current
state and places the swing foot so that the momentum at the end of the NEXT step equals the
target (formulas as in shared/digit/FACTS.md):

    L_hat = m H l sinh(l (T - t)) x_c(t) + cosh(l (T - t)) L(t)
    x_c+  = (L_des - cosh(l T) L_hat) / (m H l sinh(l T)),   foot = p_CoM(T) - x_c+

Example:
    >>> import numpy as np
    >>> from robot.alip import AlipParams, predict, next_offset
    >>> p = AlipParams(mass=48.0, height=0.97, step_time=0.4)
    >>> x_T, L_T = predict(p, np.array([0.0, 0.0]), np.array([0.0, 0.0]), 0.4)
    >>> float(next_offset(p, 0.0, 0.0))
    0.0
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robot.limits import DEFAULT_LIMITS

GRAVITY = 9.81


@dataclass(frozen=True)
class AlipParams:
    """Mass (kg), LIP height H (m), step time T (s) and gravity of the ALIP model."""

    mass: float
    height: float
    step_time: float = DEFAULT_LIMITS.step_time
    gravity: float = GRAVITY

    @property
    def omega(self) -> float:
        """l = sqrt(g / H), 1/s."""
        return math.sqrt(self.gravity / self.height)

    @property
    def mean_speed_factor(self) -> float:
        """End-of-step over mean speed of a periodic step: (lT/2) coth(lT/2)."""
        half = 0.5 * self.omega * self.step_time
        return half / math.tanh(half)

    @property
    def periodic_lateral_speed(self) -> float:
        """|lateral CoM velocity| at the step switch of a periodic gait of width 1 m."""
        lt = self.omega * self.step_time
        return 0.5 * self.omega * math.sinh(lt) / (1.0 + math.cosh(lt))


def predict(
    p: AlipParams, x: np.ndarray | float, L: np.ndarray | float, t_remaining: float
) -> tuple[np.ndarray, np.ndarray]:
    """CoM offset and momentum about the contact after ``t_remaining`` seconds."""
    lam = p.omega
    mhl = p.mass * p.height * lam
    c, s = math.cosh(lam * t_remaining), math.sinh(lam * t_remaining)
    x = np.asarray(x, dtype=float)
    L = np.asarray(L, dtype=float)
    return c * x + s / mhl * L, mhl * s * x + c * L


def next_offset(p: AlipParams, L_hat: np.ndarray | float, L_des: np.ndarray | float) -> np.ndarray:
    """CoM offset x_c+ from the next contact at the step switch giving L_des after one step."""
    lam, T = p.omega, p.step_time
    return (np.asarray(L_des) - math.cosh(lam * T) * np.asarray(L_hat)) / (
        p.mass * p.height * lam * math.sinh(lam * T)
    )


def momentum_targets(
    p: AlipParams,
    v_sag: float,
    v_lat: float,
    step_width: float,
    next_stance_is_left: bool,
) -> np.ndarray:
    """Desired (sagittal, lateral) momentum at the end of the next step, in units of m H * v.

    ``v_sag`` is the commanded MEAN sagittal speed over a step (hence the factor
    (lT/2) coth(lT/2)); the lateral target alternates with the stance leg so that the feet
    land ``step_width`` apart, plus the commanded lateral velocity.
    """
    mh = p.mass * p.height
    periodic = p.periodic_lateral_speed * step_width
    # At the end of a left-stance step the CoM moves to the right (toward the next foot).
    lat = (-periodic if next_stance_is_left else periodic) + v_lat
    return np.array([mh * p.mean_speed_factor * v_sag, mh * lat])


def plan_foot(
    p: AlipParams,
    x_c: np.ndarray,
    L: np.ndarray,
    t_remaining: float,
    L_des: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return (foot offset from the stance contact at T, predicted x_c(T), predicted L(T)).

    All vectors are (sagittal, lateral) in the frame of the next step's heading.
    """
    x_T, L_T = predict(p, x_c, L, max(t_remaining, 0.0))
    x_next = next_offset(p, L_T, L_des)
    return x_T - x_next, x_T, L_T
