"""The walking controller's data: gait settings, commands, touchdowns, the gait state, and the
small rotation and timing helpers its ticks share (robot/walker.py, robot/single_support.py).

Example:
    >>> from robot.gait import WalkerParams, min_jerk
    >>> WalkerParams().step_time
    0.4
    >>> min_jerk(0.5)
    (0.5, 1.875, 0.0)
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace

import mujoco
import numpy as np

from robot.limits import DEFAULT_LIMITS

LEFT, RIGHT = 0, 1


@dataclass(frozen=True)
class WalkerParams:
    """Gait and gain settings of the walking controller (SI units)."""

    step_time: float = DEFAULT_LIMITS.step_time  # one walking step = one env step
    step_width: float = DEFAULT_LIMITS.step_width  # lateral foot spacing
    swing_apex: float = 0.1
    pelvis_height: float = 1.0
    stand_time: float = 0.4
    shift_time: float = 0.8
    shift_offset: float = 0.03  # m: CoM left of the first (right) stance foot at lift-off
    liftoff_load: float = 0.15  # fraction of the weight on the first swing foot at lift-off
    target_freeze: float = 0.05  # s before touchdown
    # Largest change of the mean speed command from one step to the next (m/s): what the LIP
    # step map allows inside the foot-placement and CoM-offset bounds is 0.05-0.38 m/s per step
    # (robot/lip.py), so a planner's command passes; a larger jump is walked over several steps.
    max_speed_step: float = 0.4
    max_step_sag: tuple[float, float] = (-0.45, 0.65)
    max_step_lat: tuple[float, float] = (0.12, 0.75)  # |lateral foot spacing|
    kp_pelvis_rot: float = 400.0
    kd_pelvis_rot: float = 40.0
    kp_height: float = 400.0
    kd_height: float = 40.0
    kp_swing: float = 1600.0
    kd_swing: float = 80.0
    kp_swing_rot: float = 400.0
    kd_swing_rot: float = 40.0
    kp_com: float = 60.0
    kd_com: float = 15.0
    ki_speed: float = 0.3  # per step, on the measured mean step speed
    ki_width: float = 0.3  # per step, on the measured step width
    # Pelvis yaw task weight while the foot/hip yaw saturates: None = 1.0 with arm joints (they
    # swing against the legs' yaw momentum), 1e-3 with rigid arms (the torso yaws instead).
    yaw_relief_weight: float | None = None
    # m: |foot yaw moment| <= this x normal force. A box foot on four corner contacts holds up
    # to mu x 0.124 m (corner radius) x normal force; 0.08 keeps a third of it in reserve
    # (0.04: pelvis yaw 70 deg peak-to-peak at 1.0 m/s; 0.12: the foot spins at 1.3 m/s).
    foot_yaw_friction: float = 0.08
    # Cost of the stance foot's yaw moment in the full-body solve (per (N m)^2; None: 1e-3 as
    # the other moments; a weight-1 task costs 1 per (m/s^2)^2). At 1.3 m/s with 1e-3 the swing
    # leg's yaw reaction held the foot at its friction limit a third of the time, and the
    # re-solve with the moment pinned gave up pelvis height and lifted the stance foot off
    # (changing commands fell). At 0.1 the arms and torso carry the yaw reaction before the
    # foot saturates (9% of the ticks) and the envelope reaches 1.45 m/s
    # (docs/digit_envelope_next.json), but the demo sweep got worse with it (docs/digit.md):
    # not the default yet.
    stance_yaw_moment_cost: float | None = None
    # Weight of the pelvis height task in single support (the other tasks weigh 1 per
    # (m/s^2)^2). With the foot's yaw moment costed, a turn at 1.3 m/s that asks the stance
    # foot for more yaw moment than friction gives is paid for in pelvis height at weight 1:
    # the pelvis rose 1.00 -> 1.11 m, the foot unloaded and lifted (the changing validation
    # falls of docs/digit_envelope_next.json, seeds 2003 and 2019); at 3 or 10 the height holds
    # and the pelvis yaw, arms and swing foot give. Cost 0.1 with 3: demo 18/18 and 0 of 20
    # changing validation falls (docs/digit.md); not the default yet (its checks are not run).
    height_weight: float = 1.0
    # The joint-speed bound of the full-body solve (single support): a joint whose speed
    # joint_speed_horizon s on at the solve's acceleration, qdot + qdd horizon, would exceed
    # this fraction of its limit (the motor's no-load speed, robot/robot_map.py) has its
    # acceleration pinned to reach it instead, and the tasks give way (robot/wbc.py:
    # speed_pins). None: no bound. Inside REGION with the other defaults it was never active in
    # the slow test and the demo (the knee reaches 0.74 of its limit at most), but acts in
    # some crowd episodes; at 1.3-1.45 m/s it holds the swing knee of a braking step, which
    # reached 1.07 of its limit without it (docs/digit.md).
    joint_speed_margin: float | None = 0.97
    joint_speed_horizon: float = 0.001  # s: one tick (longer horizons over-constrained the swing)
    joint_speed_weight: float | None = 100.0  # task rows of this weight; None: hard rows (fell)
    kp_arm: float = 25.0  # arm posture (single support): soft, so that the arms can swing
    kd_arm: float = 10.0
    arm_weight: float = 1e-2
    kp_posture: float = 100.0
    kd_posture: float = 20.0
    posture_weight: float = 1e-2


# Settings a user may change (crowdsim walk / envelope --walker, a scenario's robots.N.walker):
# the scalar ones; step_time and step_width stay the MPC's (robot/limits.py).
FIXED_SETTINGS = ("step_time", "step_width")


def walker_settings() -> dict[str, bool]:
    """The settable fields of :class:`WalkerParams`, each with whether it may be None."""
    out = {}
    for f in fields(WalkerParams):
        if f.name not in FIXED_SETTINGS and f.type in ("float", "float | None"):
            out[f.name] = f.type == "float | None"
    return out


def walker_params(settings: Mapping[str, float | None] | None = None) -> WalkerParams:
    """:class:`WalkerParams` with ``settings`` (field name -> value) over the defaults.

    ValueError, naming the allowed fields, for an unknown name; for a value that is not a
    finite number >= 0 (None only where the field's default may be None).

        >>> walker_params({"stance_yaw_moment_cost": 0.1}).stance_yaw_moment_cost
        0.1
    """
    allowed = walker_settings()
    changes: dict[str, float | None] = {}
    for name, value in (settings or {}).items():
        if name not in allowed:
            raise ValueError(f"{name!r} is not a walker setting; allowed: {', '.join(allowed)}")
        if value is None and allowed[name]:
            changes[name] = None
            continue
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ValueError(f"{name}: {value!r} is not a number")
        if not (math.isfinite(value) and value >= 0):
            raise ValueError(f"{name}: {value!r} must be a finite number >= 0")
        changes[name] = float(value)
    return replace(WalkerParams(), **changes)


@dataclass
class Command:
    """Per-step command: mean sagittal speed (m/s), heading change (rad), lateral speed (m/s)."""

    v_sag: float = 0.0
    dth: float = 0.0
    v_lat: float = 0.0


@dataclass
class Footstep:
    """A touchdown: time (s), side ('left'/'right'), sole position (x, y) and yaw (rad)."""

    time: float
    side: str
    x: float
    y: float
    yaw: float


@dataclass
class GaitState:
    """Where the gait is: phase, step timing, stance side, headings, command, swing start and
    the per-step integral biases (mutated tick by tick by the controller)."""

    phase: str = "stand"
    phase_start: float = 0.0
    t0: float = 0.0  # reset time; walking step k ends at t0 + start_delay + (k + 1) T
    step_end: float = 0.0
    stance: int = RIGHT
    heading: float = 0.0  # commanded heading at the start of this step (unwrapped)
    heading_next: float = 0.0
    command: Command = field(default_factory=Command)
    swing_start: np.ndarray = field(default_factory=lambda: np.zeros(3))
    swing_yaw_start: float = 0.0
    target: np.ndarray = field(default_factory=lambda: np.zeros(2))
    stand_com: np.ndarray = field(default_factory=lambda: np.zeros(2))
    step_index: int = 0
    relatched: bool = False
    step_start_com: np.ndarray = field(default_factory=lambda: np.zeros(2))
    prev_command: Command = field(default_factory=Command)
    yaw_error_lo: float = 0.0  # rad: pelvis yaw - its reference, extremes in this step
    yaw_error_hi: float = 0.0
    speed_bias: float = 0.0  # m/s added to the sagittal target (integral action)
    width_bias: float = 0.0  # m added to the step width target (integral action)


def min_jerk(phi: float) -> tuple[float, float, float]:
    """Minimum-jerk progress s(phi) and its first two derivatives in phi, phi clipped to [0, 1]."""
    p = min(max(phi, 0.0), 1.0)
    s = p * p * p * (10.0 - 15.0 * p + 6.0 * p * p)
    sd = 30.0 * p * p * (1.0 - p) ** 2
    sdd = 60.0 * p * (1.0 - p) * (1.0 - 2.0 * p)
    return s, sd, sdd


def yaw_quat(yaw: float) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation by ``yaw`` about z."""
    return np.array([math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw)])


def yaw_of(xmat: np.ndarray) -> float:
    """Yaw (rad) of a row-major 3x3 rotation matrix (MuJoCo's xmat)."""
    return math.atan2(xmat[3], xmat[0])


def mat_quat(xmat: np.ndarray) -> np.ndarray:
    """Unit quaternion of a row-major 3x3 rotation matrix (MuJoCo's xmat)."""
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, xmat)
    return q
