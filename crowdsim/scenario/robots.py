"""The ``robots`` section of a scenario: start, goal or substitution, planner, MPC, backend.

Example:
    >>> r = RobotSpec(start=(0, 0), goal=(5, 0), planner={"name": "straight"})
    >>> r.backend, r.planner.name, r.mpc.horizon
    ('lip', 'straight', 8)
"""

from __future__ import annotations

import math
import re
from typing import Annotated, Literal

from pydantic import Field, field_validator, model_validator

from crowdsim.prediction_models import PREDICTION_MODELS
from crowdsim.scenario.base import Point, StrictModel
from planners import PLANNERS
from robot.gait import walker_params
from robot.limits import ENVELOPE_NAMES

BACKENDS = ("mujoco", "lip")  # the robot stacks crowdsim.runner builds
DEFAULT_CHECKPOINT = "zara1_stl"  # the shipped STL planner a robot uses unless told otherwise


def _finite(value: float, what: str = "value") -> float:
    if not math.isfinite(value):
        raise ValueError(f"{what} must be finite")
    return value


class PlannerSpec(StrictModel):
    name: str = "cvae"  # a planner of planners.PLANNERS, or "package.module:Class"
    checkpoint: str | None = None  # shipped name (e.g. zara1_stl) or a file path
    samples: int = Field(default=1, ge=1, le=100)  # K; 1 = the deterministic z = 0 plan
    select: Literal["first", "best_of_k"] = "first"
    params: dict[str, float] = Field(default_factory=dict)  # planner-specific settings

    @field_validator("name")
    @classmethod
    def _known_planner(cls, value: str) -> str:
        return PLANNERS.check(value)

    @model_validator(mode="after")
    def _needs_checkpoint(self) -> PlannerSpec:
        if self.name == "cvae" and self.checkpoint is None:
            raise ValueError("planner 'cvae' needs 'checkpoint' (e.g. zara1_stl)")
        if self.name != "cvae" and self.checkpoint is not None:
            raise ValueError(f"planner {self.name!r} takes no 'checkpoint'")
        return self


class LimitOverrides(StrictModel):
    """Per-robot envelope of the MPC, the planner's STL ranking and the robot's STL metrics:
    the named one of robot/limits.py (default: ``DEFAULT_LIMITS``), then any of the bounds
    below over it."""

    # published: the seed paper's box; measured: the project's measured box; region: the
    # measured speed-dependent region (robot.limits.envelope)
    envelope: str | None = None  # one of robot.limits.ENVELOPE_NAMES
    v_sag_min: float | None = None
    v_sag_max: float | None = Field(default=None, gt=0)
    dth_max: float | None = Field(default=None, gt=0)
    u_f_min: float | None = None
    u_f_max: float | None = Field(default=None, gt=0)
    # the bounds on the change of the turn and lateral commands from one step to the next of
    # the envelope named here (region: measured with commands flipping every step at the
    # region's corners, robot/envelope_changes.py) over this one; the MPC keeps them as rows
    # (robot/mpc/rate_rows.py), always or, with mpc.params.change_rows: slack, only in CBF slack
    change_bounds: Literal["region"] | None = None

    @field_validator("envelope")
    @classmethod
    def _known_envelope(cls, value: str | None) -> str | None:
        if value is not None and value not in ENVELOPE_NAMES:
            raise ValueError(f"not an envelope; allowed: {', '.join(ENVELOPE_NAMES)}")
        return value


class MpcSpec(StrictModel):
    # "sqp": the OSQP sequential QP to convergence; "rti": real-time iteration (one QP a step)
    name: Literal["sqp", "rti"] = "sqp"
    horizon: int = Field(default=8, ge=2, le=20)
    gamma: float = Field(default=0.3, gt=0, le=1)
    # the CBF covers every pedestrian predicted within cbf_range (m) of the reference path,
    # at most `neighbours` of them, closest first (cbf_range 0: the `neighbours` closest);
    # None: the robot stack's (crowdsim.robot_backends.CBF_ROWS / CBF_RANGE: 12, 3 m)
    neighbours: int | None = Field(default=None, ge=0, le=20)
    cbf_range: float | None = Field(default=None, ge=0)
    yield_rule: bool = False  # crowdsim/yield_rule.py (off: no gain measured, docs/scenarios.md)
    # crowdsim/lateral_check.py: no lateral step towards someone near when it is walked
    lateral_check: bool = False  # off: no gain on the REGION default (docs/scenarios.md)
    # the pedestrians' lines in the CBF: their measured velocity, or the line fitted to a
    # social-force rollout in which people avoid each other and the walls (social_force) and
    # also Digit (social_force_avoiding); crowdsim/prediction.py
    prediction: str = PREDICTION_MODELS[0]  # one of crowdsim.prediction_models.PREDICTION_MODELS
    limits: LimitOverrides = Field(default_factory=LimitOverrides)
    # MpcConfig's fields (robot/mpc/config.py): numbers, flags, names, weight lists and null
    # (e.g. slack_speed: null, no slowed re-plan in CBF slack)
    params: dict[str, bool | int | float | str | list[float] | None] = Field(default_factory=dict)

    @field_validator("prediction")
    @classmethod
    def _known_prediction(cls, value: str) -> str:
        if value not in PREDICTION_MODELS:
            raise ValueError(f"not a prediction; allowed: {', '.join(PREDICTION_MODELS)}")
        return value


class RobotSpec(StrictModel):
    id: str | None = None  # default digit_<index>
    start: Point | None = None
    goal: Point | None = None
    # take start, start frame and goal from a substituted pedestrian (true: the next one of
    # crowd.dataset.substitute; an id: that one of its list)
    substitute: bool | Annotated[int, Field(ge=0)] = False
    backend: str = "lip"  # one of BACKENDS
    planner: PlannerSpec = Field(
        default_factory=lambda: PlannerSpec(name="cvae", checkpoint=DEFAULT_CHECKPOINT)
    )
    mpc: MpcSpec = Field(default_factory=MpcSpec)
    # the MuJoCo walking controller's settings over their defaults (robot.gait.WalkerParams'
    # scalar fields, e.g. stance_yaw_moment_cost: 0.1; null where the default may be None);
    # the mujoco backend walks with them, the lip backend has no walker
    walker: dict[str, float | None] = Field(default_factory=dict)
    goal_tolerance: float = Field(default=0.5, gt=0)  # m

    @field_validator("backend")
    @classmethod
    def _known_backend(cls, value: str) -> str:
        if value not in BACKENDS:
            raise ValueError(f"not a robot backend; allowed: {', '.join(BACKENDS)}")
        return value

    @field_validator("walker")
    @classmethod
    def _known_walker_settings(cls, value: dict[str, float | None]) -> dict[str, float | None]:
        walker_params(value)  # ValueError naming the allowed settings
        return value

    @field_validator("id")
    @classmethod
    def _id_chars(cls, value: str | None) -> str | None:
        if value is not None and not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", value):
            raise ValueError("robot id must be letters, digits and '_', starting with a letter")
        return value

    @model_validator(mode="after")
    def _start_goal(self) -> RobotSpec:
        if self.substitute is not False:
            if self.start is not None or self.goal is not None:
                raise ValueError(
                    "a substituting robot takes no 'start'/'goal' (the data gives them)"
                )
        elif (self.start is None) != (self.goal is None):
            raise ValueError("give both 'start' and 'goal' (or neither, to take a flow's)")
        for p in (self.start, self.goal):
            if p is not None:
                _finite(p[0]), _finite(p[1])
        return self
