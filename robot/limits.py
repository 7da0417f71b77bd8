"""THE one source of Digit's locomotion envelope.

Used by the STL specifications of the social planner (planners/stl.py), the bounds of the
MPC step planner (robot/mpc/) and the locomotion metrics (crowdsim/metrics.py).
``PUBLISHED`` holds the figures of the seed paper's line of work (../shared/digit/FACTS.md,
"Locomotion parameters"); ``MEASURED`` is the safe box of the project's own Digit model
(``crowdsim envelope --from-json docs/digit_envelope_box.json --write``: the largest safe box
of the earlier product grid, x0.9, capped at the published bounds), available by name;
``REGION``, ``DEFAULT_LIMITS``, is the speed-dependent safe region, |dth| <= f(v_sag) and
|v_lat| <= g(v_sag) (:class:`SpeedBound`, piecewise linear), with bounds by speed on how much
the heading change and the lateral speed may change from one step's command to the next
(commands that change every step, as a re-planning MPC's do, fell where the same commands
held did not), written by ``crowdsim envelope --from-json docs/digit_envelope.json --write``
(robot/envelope.py: safe_region; robot/envelope_changes.py: with_change_bounds; f at the slow
speeds scaled by trials that speed up out of a turn, robot/envelope_ramps.py); the MPC keeps
its turn bound as linear rows in (v, dth) (robot/mpc/turn_rows.py) and the change bounds as
rows of their own with speed terms (robot/mpc/rate_rows.py: their convex minorant).  The
measured speeds are mean speeds over a step; the MPC bounds the end-of-step velocity with
them, which at steady walking is 1.125 x the mean (conservative).

Example:
    >>> from robot.limits import DEFAULT_LIMITS, MEASURED, PUBLISHED, REGION
    >>> DEFAULT_LIMITS is REGION, MEASURED.v_sag_max, PUBLISHED.v_sag_max, REGION.v_sag_max
    (True, 0.675, 1.0, 1.15)
    >>> float(REGION.dth_limit(1.0)), float(REGION.v_lat_limit(0.6))
    (0.2617, 0.3)
    >>> REGION.contains(1.15, 0.0, 0.0), REGION.contains(1.15, 0.2617, 0.0)
    (True, False)
    >>> float(REGION.dth_change_limit(0.3)), float(REGION.dth_change_limit(1.0))
    (0.3, 0.03)
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

import numpy as np

GRAVITY = 9.81  # m/s^2
# m: Digit's footprint disc (step width 0.4 m plus the feet; FACTS: CBF radius 0.3 m), the one
# radius of the robot in the 2D world, the metrics, the scenario checks and the planners
ROBOT_RADIUS = 0.3
# m: a pedestrian's disc by default, the other body of every contact and CBF (the crowd's
# default, the MPC's CBF beside ROBOT_RADIUS; 0.55 m together)
PEDESTRIAN_RADIUS = 0.25


@dataclass(frozen=True)
class SpeedBound:
    """A piecewise-linear bound b(v) >= 0 of the mean sagittal speed v, through knots.

    Linear between the knots, the end values beyond them. The MPC takes it at each stage's
    end-of-step velocity of the current iterate (a bound on that stage's input, so its QPs
    stay linear), its projected rollout at the rolled-out velocity (robot/mpc/kernels.py).

        >>> b = SpeedBound(speeds=(0.0, 1.0, 1.3), values=(0.4, 0.26, 0.0))
        >>> round(float(b(0.5)), 3), float(b(2.0))
        (0.33, 0.0)
    """

    speeds: tuple[float, ...]
    values: tuple[float, ...]

    def __post_init__(self) -> None:
        v, b = np.asarray(self.speeds, float), np.asarray(self.values, float)
        if v.ndim != 1 or len(v) < 1 or v.shape != b.shape:
            raise ValueError("SpeedBound needs as many values as speeds (at least one)")
        if np.any(np.diff(v) <= 0) or np.any(b < 0):
            raise ValueError("SpeedBound speeds must increase and its values be >= 0")

    def __call__(self, v: float | np.ndarray) -> float | np.ndarray:
        return np.interp(v, self.speeds, self.values)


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
    # The safe region: |dth| <= dth_bound(v_sag) and |v_lat| <= v_lat_bound(v_sag) (both also
    # capped by dth_max / v_lat_max); None = the box of the scalar bounds.
    dth_bound: SpeedBound | None = None
    v_lat_bound: SpeedBound | None = None
    # A region's bound on the change from one step's command to the next of the heading change
    # (rad) and of the lateral speed (m/s), by the mean sagittal speed (the MPC's change rows,
    # robot/mpc/rate_rows.py); None: no bound.
    dth_change_bound: SpeedBound | None = None
    v_lat_change_bound: SpeedBound | None = None

    @property
    def omega(self) -> float:
        """LIP natural frequency sqrt(g/H), 1/s."""
        return math.sqrt(GRAVITY / self.com_height)

    @property
    def is_region(self) -> bool:
        return self.dth_bound is not None or self.v_lat_bound is not None

    def dth_limit(self, v_sag: float | np.ndarray) -> float | np.ndarray:
        """Largest |heading change| per step at mean sagittal speed ``v_sag``, rad."""
        if self.dth_bound is None:
            return np.full_like(np.asarray(v_sag, float), self.dth_max)[()]
        return np.minimum(self.dth_bound(v_sag), self.dth_max)

    def v_lat_limit(self, v_sag: float | np.ndarray) -> float | np.ndarray:
        """Largest |lateral speed| at mean sagittal speed ``v_sag``, m/s."""
        if self.v_lat_bound is None:
            return np.full_like(np.asarray(v_sag, float), self.v_lat_max)[()]
        return np.minimum(self.v_lat_bound(v_sag), self.v_lat_max)

    def dth_change_limit(self, v_sag: float | np.ndarray) -> float | np.ndarray:
        """Largest |change of the heading change| from one step to the next at mean speed
        ``v_sag``, rad (inf: no bound)."""
        if self.dth_change_bound is None:
            return np.full_like(np.asarray(v_sag, float), np.inf)[()]
        return self.dth_change_bound(v_sag)

    def v_lat_change_limit(self, v_sag: float | np.ndarray) -> float | np.ndarray:
        """Largest |change of the lateral speed| from one step to the next, m/s (inf: none)."""
        if self.v_lat_change_bound is None:
            return np.full_like(np.asarray(v_sag, float), np.inf)[()]
        return self.v_lat_change_bound(v_sag)

    def contains(self, v_sag: float, dth: float, v_lat: float) -> bool:
        """Whether the command (mean speed, heading change, lateral speed) is in the region."""
        return bool(
            self.v_sag_min <= v_sag <= self.v_sag_max
            and abs(dth) <= self.dth_limit(v_sag) + 1e-12
            and abs(v_lat) <= self.v_lat_limit(v_sag) + 1e-12
        )

    def as_dict(self) -> dict[str, float | str]:
        return asdict(self)

    @classmethod
    def from_dict(cls, values: dict) -> LocomotionLimits:
        """The limits of :meth:`as_dict` (e.g. an envelope --json file's ``limits``).

            >>> LocomotionLimits.from_dict(REGION.as_dict()) == REGION
            True
        """
        bounds = ("dth_bound", "v_lat_bound", "dth_change_bound", "v_lat_change_bound")
        out = dict(values)
        for k in bounds:
            if out.get(k) is not None:
                out[k] = SpeedBound(tuple(out[k]["speeds"]), tuple(out[k]["values"]))
        return cls(**out)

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

# The speed-dependent safe region, written by `crowdsim envelope --write` from
# docs/digit_envelope.json (robot/envelope.py: safe_region); the STL specifications, the MPC and
# the metrics take it when given it (LocomotionSpecs(REGION), StepPlanner(cfg, REGION), ...).
REGION: LocomotionLimits | None = LocomotionLimits(
    v_sag_max=1.15,
    v_lat_max=0.3,
    dth_max=0.4,
    com_offset_max=0.28,
    source=(
        "measured: crowdsim envelope, robot/model/digit.xml, 9 speeds x 9 (dth, v_lat) "
        "corners, held+stepped for 8 s; edges at the last safe grid value (x 1); v_sag "
        "-0.15..1.3 m/s, backward capped at -0.1; change per step by speed from "
        "flipped+random trials at each speed's corner, candidates 0.3, 0.2, 0.13, 0.065, "
        "0.03; top speed 1.15 m/s (above it a changing trial fell at every candidate rate); "
        "turn bound scaled by speeding-up trials (from a slow speed's corner, 90 trials): 0.7 "
        "at -0.15, 0.9 at 0, 0.8 at 0.3, 0.8 at 0.6, 1 at 0.8, 1 at 1 m/s"
    ),
    dth_bound=SpeedBound(
        speeds=(-0.15, 0.0, 0.3, 0.6, 0.8, 1.0, 1.15, 1.3),
        values=(0.28, 0.36, 0.32, 0.32, 0.2617, 0.2617, 0.065, 0.065),
    ),
    v_lat_bound=SpeedBound(
        speeds=(-0.15, 0.0, 0.3, 0.6, 0.8, 1.0, 1.15, 1.3),
        values=(0.3, 0.3, 0.3, 0.3, 0.3, 0.075, 0.075, 0.075),
    ),
    dth_change_bound=SpeedBound(
        speeds=(-0.15, 0.0, 0.3, 0.31, 0.6, 0.61, 0.8, 0.81, 1.0, 1.14, 1.15, 1.16, 1.3),
        values=(0.3, 0.3, 0.3, 0.13, 0.13, 0.065, 0.065, 0.03, 0.03, 0.03, 0.13, 0.0, 0.0),
    ),
    v_lat_change_bound=SpeedBound(
        speeds=(-0.15, 0.0, 0.3, 0.31, 0.6, 0.61, 0.8, 0.81, 1.0, 1.14, 1.15, 1.16, 1.3),
        values=(0.3, 0.3, 0.3, 0.13, 0.13, 0.065, 0.065, 0.03, 0.03, 0.03, 0.13, 0.0, 0.0),
    ),
)


def envelopes() -> dict[str, LocomotionLimits]:
    """The envelopes a scenario or a command may name (``mpc.limits.envelope``, ``--envelope``):
    published, measured (the box) and region, those written so far."""
    named = {"published": PUBLISHED, "measured": MEASURED, "region": REGION}
    return {k: v for k, v in named.items() if v is not None}


ENVELOPE_NAMES = ("published", "measured", "region")


def envelope(name: str | None) -> LocomotionLimits:
    """The envelope called ``name`` (None: ``DEFAULT_LIMITS``); ValueError naming the allowed
    ones otherwise.

        >>> envelope("region") is REGION, envelope(None) is DEFAULT_LIMITS
        (True, True)
    """
    if name is None:
        return DEFAULT_LIMITS
    known = envelopes()
    if name not in known:
        raise ValueError(f"envelope {name!r}: must be one of {', '.join(known)}")
    return known[name]


def envelope_name(limits: LocomotionLimits) -> str | None:
    """The name of ``limits`` if it is one of the named envelopes (else None)."""
    return next((k for k, v in envelopes().items() if v == limits), None)


# The region since the MPC's change rows took speed terms (robot/mpc/rate_rows.py: the change
# bound's convex minorant, linearised at the iterate); the box stays available as "measured".
DEFAULT_LIMITS: LocomotionLimits = REGION if REGION is not None else (
    MEASURED if MEASURED is not None else PUBLISHED
)
