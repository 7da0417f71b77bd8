"""Scenario files: a versioned YAML schema (pydantic v2), loading, overrides, one-line errors.

A scenario names the crowd (a dataset replay, reactive flows, or both), the obstacles, and one
or more robots with their planner, MPC and low-level backend. Every key is checked: unknown
keys, wrong types and impossible values end in one :class:`~crowdsim.errors.UserError` line
that names the file, the YAML line, the key path, the bad value and what is allowed.

Example:
    >>> from crowdsim.scenario import builtin_scenario_path, load_scenario
    >>> sc = load_scenario(builtin_scenario_path("demo"), overrides=["duration=4"])
    >>> sc.name, sc.duration, sc.robots[0].backend
    ('demo', 4.0, 'mujoco')
    >>> load_scenario(builtin_scenario_path("demo"), overrides=["robots.0.backend=lip"]).robots[
    ...     0].backend
    'lip'

One module per concern (each imports only those above it):

- ``base``: :class:`StrictModel`, the base of every section (unknown keys are errors)
- ``keys``: key paths of raw data: overrides, YAML lines, error messages
- ``substitutes``: which robots take which dataset pedestrians
- ``crowd``, ``obstacles``, ``robots``: the sections ``crowd``, ``obstacles``, ``robots``
- ``schema``: :class:`Scenario` (the whole file) with ``world`` and ``render``
- ``files``: dataset files and planner checkpoints the scenario names
- ``loading``: :func:`load_scenario`, :func:`validate_scenario`, the geometry checks

The schema is documented key by key in docs/scenarios.md.
"""

from __future__ import annotations

from crowdsim.scenario.base import Point, StrictModel
from crowdsim.scenario.crowd import Crowd, DatasetCrowd, Flow, ReactiveCrowd
from crowdsim.scenario.files import checkpoint_path, dataset_files, resolve_files
from crowdsim.scenario.keys import (
    apply_override,
    duplicate_key,
    format_error,
    format_loc,
    key_place,
    short_repr,
)
from crowdsim.scenario.loading import (
    builtin_scenario_path,
    check_geometry,
    load_scenario,
    validate_scenario,
)
from crowdsim.scenario.obstacles import (
    Box,
    Obstacle,
    Polygon,
    Segment,
    obstacle_polylines,
    point_blocked,
    scene_obstacles,
)
from crowdsim.scenario.robots import (
    BACKENDS,
    DEFAULT_CHECKPOINT,
    LimitOverrides,
    MpcSpec,
    PlannerSpec,
    RobotSpec,
)
from crowdsim.scenario.schema import (
    MAX_DURATION,
    SCHEMA_VERSION,
    RenderSpec,
    Scenario,
    WorldSpec,
)
from crowdsim.scenario.substitutes import RandomSubstitutes, check_substitutes

__all__ = [
    "BACKENDS",
    "DEFAULT_CHECKPOINT",
    "MAX_DURATION",
    "SCHEMA_VERSION",
    "Box",
    "Crowd",
    "DatasetCrowd",
    "Flow",
    "LimitOverrides",
    "MpcSpec",
    "Obstacle",
    "PlannerSpec",
    "Point",
    "Polygon",
    "RandomSubstitutes",
    "ReactiveCrowd",
    "RenderSpec",
    "RobotSpec",
    "Scenario",
    "Segment",
    "StrictModel",
    "WorldSpec",
    "apply_override",
    "builtin_scenario_path",
    "check_geometry",
    "check_substitutes",
    "checkpoint_path",
    "dataset_files",
    "duplicate_key",
    "format_error",
    "format_loc",
    "key_place",
    "load_scenario",
    "obstacle_polylines",
    "point_blocked",
    "resolve_files",
    "scene_obstacles",
    "short_repr",
    "validate_scenario",
]
