"""THE one source of Digit's locomotion envelope.

Used by the STL specifications of the social planner (planners/stl.py), the bounds of the
MPC step planner (robot/mpc/) and the locomotion metrics (crowdsim/metrics.py).
``PUBLISHED`` holds the figures of the seed paper's line of work (../shared/digit/FACTS.md,
"Locomotion parameters"); ``MEASURED`` is the envelope of the project's own Digit model,
written by ``crowdsim envelope --from-json docs/digit_envelope.json --write`` (robot/envelope.py:
the largest safe box of the measured grid, x0.9, capped at the published bounds), and is
``DEFAULT_LIMITS``. The measured speeds are mean speeds over a step; the MPC bounds the
end-of-step velocity with them, which at steady walking is 1.125 x the mean (so it commands at
most 0.6 m/s mean: conservative).

Example:
    >>> from robot.limits import DEFAULT_LIMITS, PUBLISHED
    >>> DEFAULT_LIMITS.v_sag_max, PUBLISHED.v_sag_max
    (0.675, 1.0)
    >>> DEFAULT_LIMITS.source.startswith("measured")
    True
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

GRAVITY = 9.81  # m/s^2
# m: Digit's footprint disc (step width 0.4 m plus the feet; FACTS: CBF radius 0.3 m), the one
# radius of the robot in the 2D world, the metrics, the scenario checks and the planners
ROBOT_RADIUS = 0.3


@dataclass(frozen=True)
class LocomotionLimits:
    """Digit's safe locomotion envelope and step-timing constants (SI units)."""

    step_time: float = 0.4  # T, s: one walking step = one ETH/UCY frame
    com_height: float = 1.02  # H, m: LIP height used by the MPC
    step_width: float = 0.4  # m, lateral foot spacing at the low level
    v_sag_min: float = -0.1  # m/s, sagittal CoM velocity (end of step)
    v_sag_max: float = 1.0  # m/s
    v_lat_max: float = 0.35  # m/s, |lateral velocity| of the planned path
    dth_max: float = 0.2617  # rad, |heading change| per step (15 deg)
    u_f_min: float = -0.1  # m, sagittal foot placement relative to the CoM
    u_f_max: float = 0.4  # m
    com_offset_max: float = 0.2  # m, |CoM position relative to stance foot|
    source: str = "published Digit v3 figures (shared/digit/FACTS.md)"

    @property
    def omega(self) -> float:
        """LIP natural frequency sqrt(g/H), 1/s."""
        return math.sqrt(GRAVITY / self.com_height)

    def as_dict(self) -> dict[str, float | str]:
        return asdict(self)

    def with_updates(self, **changes: float) -> LocomotionLimits:
        return replace(self, **changes)


PUBLISHED = LocomotionLimits()

# Written by `crowdsim envelope --write` (robot/envelope.py) from the measured envelope of the
# project's own Digit model (docs/digit_envelope.json); None until it has been measured.
MEASURED: LocomotionLimits | None = LocomotionLimits(
    v_sag_max=0.675,
    v_lat_max=0.27,
    source=(
        "measured: crowdsim envelope, robot/model/digit.xml, 11x4x3 commands held+stepped for "
        "10 s, 2 seeds each; safe box x 0.9: v_sag -0.36..0.675 m/s, |dth| 0.27 rad, |v_lat| "
        "0.27 m/s; capped at the published bounds"
    ),
)

DEFAULT_LIMITS: LocomotionLimits = MEASURED if MEASURED is not None else PUBLISHED
