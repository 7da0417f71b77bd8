"""The ``crowd`` section of a scenario: a dataset replay, reactive flows, or both.

Example:
    >>> Crowd(reactive={"flows": [{"kind": "corridor", "count": 4}]}).reactive.count
    4
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, field_validator, model_validator

from crowdsim.flows import FLOWS
from crowdsim.pedestrians import REACTIVE_MODELS
from crowdsim.pedestrians.base import PED_MASS
from crowdsim.scenario.base import Point, StrictModel
from crowdsim.scenario.substitutes import RandomSubstitutes
from crowdsim.world import PEDESTRIAN_PUSH_FORCE
from robot.limits import PEDESTRIAN_RADIUS


class DatasetCrowd(StrictModel):
    """Pedestrians replayed from ETH/UCY-format files (or a registered scene)."""

    scene: str | None = None  # a registered scene (crowdsim.data.SCENES)
    recording: str | None = None  # which recording of a multi-recording scene (default first)
    split: Literal["all_data", "train", "val"] = "all_data"
    files: list[str] | None = None  # ETH/UCY-format files, relative to the scenario file
    start_frame: int | None = Field(default=None, ge=0)  # dataset frame number; None = first
    # pedestrians handed to robots (crowdsim/scenario/substitutes.py; docs/scenarios.md): an
    # id, "auto", "random", a list of ids, {random: N} or "all" (one episode each: a sweep)
    substitute: (
        Literal["auto", "random", "all"]
        | Annotated[int, Field(ge=0)]
        | Annotated[list[Annotated[int, Field(ge=0)]], Field(min_length=1, max_length=16)]
        | RandomSubstitutes
        | None
    ) = None
    # the robot takes over the substituted pedestrian after its first 8 frames (3.2 s), with
    # them as its observed past (the planner's training windows); false: from its first frame
    observed: bool = True
    switch_radius: float | None = Field(default=None, gt=0)  # mixed: replay -> reactive
    switch_model: str = "social_force"  # a reactive model (crowdsim.pedestrians)
    switch_back: bool = False
    # the scene's measured static obstacles (crowdsim/data/scene_geometry.py: eth, hotel,
    # univ, zara1, zara2) become obstacles of the scenario; false: none
    geometry: bool = True

    @field_validator("switch_model")
    @classmethod
    def _reactive_model(cls, value: str) -> str:
        return REACTIVE_MODELS.check(value)

    @model_validator(mode="after")
    def _one_source(self) -> DatasetCrowd:
        if (self.scene is None) == (self.files is None):
            raise ValueError("give exactly one of 'scene' or 'files'")
        if self.files is not None and not self.files:
            raise ValueError("'files' must list at least one file")
        if self.scene is not None:
            from crowdsim.data.scenes import SCENES

            if self.scene.lower() not in SCENES:
                raise ValueError(f"unknown scene {self.scene!r}; allowed: {', '.join(SCENES)}")
            scene = SCENES[self.scene.lower()]
            names = [r.value for r in scene.recordings]
            if self.recording is not None and self.recording not in names:
                raise ValueError(
                    f"recording {self.recording!r} is not in scene {scene.name}; "
                    f"allowed: {', '.join(names)}"
                )
        elif self.recording is not None:
            raise ValueError("'recording' needs 'scene'")
        if "geometry" in self.model_fields_set and self.geometry and not self.has_geometry:
            from crowdsim.data.scene_geometry import GEOMETRY_SCENES

            what = f"scene {self.scene!r}" if self.scene is not None else "'files'"
            raise ValueError(
                f"'geometry: true' needs a scene with a measured geometry, not {what}; "
                f"allowed: {', '.join(GEOMETRY_SCENES)}, or 'geometry: false'"
            )
        return self

    @property
    def has_geometry(self) -> bool:
        """Whether the replayed scene ships a measured geometry (files never do)."""
        from crowdsim.data.scene_geometry import has_geometry

        return self.scene is not None and has_geometry(self.scene)

    @property
    def uses_geometry(self) -> bool:
        """Whether the scene's measured obstacles join the scenario's own."""
        return self.geometry and self.has_geometry


class Flow(StrictModel):
    """A synthetic pedestrian flow of crowdsim/flows.py, seeded from the scenario seed.

    - ``crossing``: two perpendicular streams (west -> east, south -> north) in a walled
      square sized for ``count``; its robot start/goal cross it diagonally.
    - ``corridor``: bidirectional flow along a walled 4 m corridor; the robot walks its length.
    - ``circle``: ``count`` people on a circle swap to their antipodes; the robot crosses it.

    ``offset`` translates the flow (pedestrians, walls, robot start/goal); ``walls: false``
    drops its walls. A robot without ``start``/``goal`` takes the first flow's.
    """

    kind: str  # a flow of crowdsim.flows.FLOWS
    count: int = Field(ge=0, le=5000)
    offset: Point = (0.0, 0.0)
    walls: bool = True

    @field_validator("kind")
    @classmethod
    def _known_flow(cls, value: str) -> str:
        return FLOWS.check(value)


class ReactiveCrowd(StrictModel):
    model: str = "social_force"  # a reactive model (crowdsim.pedestrians.REACTIVE_MODELS)
    flows: list[Flow] = Field(default_factory=list)
    see_robots: bool = True  # pedestrians avoid the robots (default on)
    # pedestrians leave the world on reaching their goal (the env's stream flows do); off,
    # they stand there for the rest of the episode
    leave_at_goal: bool = False
    # model parameters (see docs): numbers, and names such as social force's robot_avoidance
    params: dict[str, float | str] = Field(default_factory=dict)

    @field_validator("model")
    @classmethod
    def _reactive_model(cls, value: str) -> str:
        return REACTIVE_MODELS.check(value)

    @property
    def count(self) -> int:
        return sum(f.count for f in self.flows)


class Crowd(StrictModel):
    dataset: DatasetCrowd | None = None
    reactive: ReactiveCrowd | None = None
    radius: float = Field(default=PEDESTRIAN_RADIUS, gt=0, le=1.0)  # pedestrian radius, m
    mass: float = Field(default=PED_MASS, gt=0)  # kg
    # N: a reactive pedestrian's drive force is capped here (crowdsim.world.PEDESTRIAN_PUSH_FORCE)
    push_force: float = Field(default=PEDESTRIAN_PUSH_FORCE, gt=0)
