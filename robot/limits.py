"""THE one source of Digit's locomotion envelope.

Used by the STL specifications of the social planner (planners/stl.py), the bounds of the
MPC step planner (robot/mpc.py) and the locomotion metrics (crowdsim/metrics.py). The
defaults are the published Digit v3 figures of the seed paper's line of work (see
../shared/digit/FACTS.md, "Locomotion parameters"); `crowdsim envelope` measures the envelope
of the project's own Digit model and the measured values replace ``MEASURED`` below.

Example:
    >>> from robot.limits import DEFAULT_LIMITS
    >>> DEFAULT_LIMITS.v_sag_max
    1.0
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

GRAVITY = 9.81  # m/s^2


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
# project's own Digit model; None until it has been measured.
MEASURED: LocomotionLimits | None = None

DEFAULT_LIMITS: LocomotionLimits = MEASURED if MEASURED is not None else PUBLISHED
