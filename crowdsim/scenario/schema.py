"""The whole scenario file (``version: 1``): its sections and the checks across them.

Example:
    >>> sc = Scenario(version=1, name="x", robots=[{"start": (0, 0), "goal": (4, 0)}])
    >>> sc.robot_ids, sc.world.substep, sc.render.playback
    (['digit_0'], 0.05, True)
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field, field_validator, model_validator

from crowdsim.scenario.base import StrictModel
from crowdsim.scenario.crowd import Crowd
from crowdsim.scenario.obstacles import Obstacle
from crowdsim.scenario.robots import RobotSpec
from crowdsim.scenario.substitutes import check_substitutes
from robot.limits import DEFAULT_LIMITS

SCHEMA_VERSION = 1


class RenderSpec(StrictModel):
    mode: Literal["none", "live"] = "none"
    playback: bool = True  # write playback.html
    qpos_rate: float = Field(default=50.0, gt=0, le=1000)  # Hz of recorded MuJoCo states


class WorldSpec(StrictModel):
    # Pymunk substep, s (divides the step time, 0.4 s)
    substep: float = Field(default=0.05, gt=0, le=DEFAULT_LIMITS.step_time)

    @field_validator("substep")
    @classmethod
    def _divides_step(cls, value: float) -> float:
        step = DEFAULT_LIMITS.step_time
        n = step / value
        if abs(n - round(n)) > 1e-9:
            raise ValueError(f"substep must divide the {step} s step (0.05, 0.1, 0.2, {step}, ...)")
        return value


MAX_DURATION = 86400.0  # s: the longest episode (the schema's cap, also for CLI --duration)


class Scenario(StrictModel):
    """A whole scenario file (``version: 1``)."""

    version: Literal[1]
    name: str = Field(min_length=1, pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
    description: str = ""
    seed: int = Field(default=0, ge=0)
    duration: float = Field(default=30.0, gt=0, le=MAX_DURATION)  # s of simulated time
    world: WorldSpec = Field(default_factory=WorldSpec)
    crowd: Crowd = Field(default_factory=Crowd)
    obstacles: list[Obstacle] = Field(default_factory=list)
    robots: list[RobotSpec] = Field(min_length=1, max_length=16)
    render: RenderSpec = Field(default_factory=RenderSpec)
    # set by the loader: the folder relative paths resolve against (not a YAML key)
    base_dir: Path | None = Field(default=None, exclude=True)

    @model_validator(mode="after")
    def _cross_checks(self) -> Scenario:
        ids = [r.id or f"digit_{i}" for i, r in enumerate(self.robots)]
        if len(set(ids)) != len(ids):
            raise ValueError(f"robot ids must be unique, got {ids}")
        subs = [i for i, r in enumerate(self.robots) if r.substitute is not False]
        ds = self.crowd.dataset
        flows = self.crowd.reactive.flows if self.crowd.reactive else []
        if subs and (ds is None or ds.substitute is None):
            raise ValueError(
                "a robot has 'substitute: true' but crowd.dataset.substitute is not set"
            )
        if ds is not None:
            check_substitutes(ds, self.robots, subs)
            for i, r in enumerate(self.robots):
                if r.substitute is False and r.start is None:
                    raise ValueError(
                        f"robots[{i}] in a crowd.dataset scene needs 'start'/'goal' or 'substitute'"
                    )
        for i, r in enumerate(self.robots):
            if r.substitute is False and r.start is None and not flows:
                raise ValueError(
                    f"robots[{i}] has no 'start'/'goal' and there is no crowd.reactive flow to "
                    "take them from; give start and goal"
                )
        return self

    @property
    def robot_ids(self) -> list[str]:
        return [r.id or f"digit_{i}" for i, r in enumerate(self.robots)]
