"""A lateral command checked against where people will be when it is walked.

Digit's walker takes a lateral velocity as the drift at the end of the NEXT step
(robot/mpc/lateral.py): a command sent at a step boundary moves Digit sideways only during
the step after the one starting now. The MPC plans with that delay, but along its own
prediction of the step starting now, which in MuJoCo is not what Digit walks (the sagittal
speed also follows a step late: a plan that "stops" walks on at the old speed) and in CBF
slack is already inside someone's disc. Demo seed 2 (docs/scenarios.md, issue 14 fourth
round): a slack plan that stopped and turned right commanded +0.26 m/s to the left, walked a
step later into a person standing at Digit's left.

The check: Digit at the end of the step now starting is put where it goes at its current
speed and drift (``x + T xdot (cos th, sin th)`` plus the drift already commanded), each
person where they go at constant velocity; a lateral command that would move Digit towards
someone whose surface gap is then under :data:`LATERAL_GAP` (faster than
:data:`TOWARDS_SPEED` along the line between them) is withheld (0: no new sideways motion).
Moving away, or past people farther off, is left as planned.

Example:
    >>> import numpy as np
    >>> here, heading = np.zeros(2), 0.0
    >>> left = np.array([[0.3, 0.65, 0.0, 0.0]])  # standing 0.65 m to the left, a bit ahead
    >>> checked_lateral(here, heading, 0.5, 0.0, 0.25, (0.0, 0.0), left, 0.3, 0.25)
    0.0
    >>> checked_lateral(here, heading, 0.5, 0.0, -0.25, (0.0, 0.0), left, 0.3, 0.25)
    -0.25
"""

from __future__ import annotations

import math

import numpy as np

from robot.limits import DEFAULT_LIMITS, LocomotionLimits

# m of surface gap, a step from now, within which no lateral step towards a person is sent:
# the walked path strays about this far from the LIP plan within a step (sway and lag)
LATERAL_GAP = 0.3
# m/s along the line to a person: a slower drift towards them is the walker's sway
# (crowdsim.yield_rule.TOWARDS_SPEED)
TOWARDS_SPEED = 0.05


def checked_lateral(
    position: np.ndarray,
    heading: float,
    speed: float,
    turn: float,
    v_lat: float,
    drift: tuple[float, float],
    pedestrians: np.ndarray,
    radius: float,
    ped_radius: float,
    limits: LocomotionLimits = DEFAULT_LIMITS,
) -> float:
    """The lateral command to send instead of ``v_lat`` (m/s, left positive): ``v_lat`` or 0.

    ``speed``: Digit's sagittal speed now (it walks this step at it); ``turn``: the heading
    change commanded for this step; ``drift``: the lateral drift velocities (e_0, e_1) at
    the start and end of this step (robot/mpc/lateral.py); ``pedestrians`` (n, 4)
    ``[x, y, vx, vy]``."""
    peds = np.asarray(pedestrians, float).reshape(-1, 4)
    if peds.shape[0] == 0 or abs(v_lat) <= TOWARDS_SPEED:
        return float(v_lat)
    w, step_time = limits.omega, limits.step_time
    half = 0.5 * w * step_time
    sideways = math.tanh(half) / w * (drift[0] + drift[1])  # this step's drift (lateral.py)
    fwd = np.array([math.cos(heading), math.sin(heading)])
    left = np.array([-fwd[1], fwd[0]])
    robot = np.asarray(position, float) + step_time * float(speed) * fwd + sideways * left
    offset = peds[:, :2] + step_time * peds[:, 2:4] - robot
    dist = np.maximum(np.hypot(offset[:, 0], offset[:, 1]), 1e-9)
    th = heading + turn  # the heading of the step the command moves
    step_left = np.array([-math.sin(th), math.cos(th)])
    towards = float(v_lat) * (offset @ step_left) / dist
    near = (dist - radius - ped_radius < LATERAL_GAP) & np.isfinite(peds).all(axis=1)
    return 0.0 if bool(np.any(near & (towards > TOWARDS_SPEED))) else float(v_lat)
