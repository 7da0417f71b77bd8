"""Loading a scenario: YAML (safe_load), ``key.path=value`` overrides, validation, one-line errors.

Example:
    >>> sc = load_scenario(builtin_scenario_path("demo"), overrides=["duration=4"])
    >>> sc.name, sc.duration
    ('demo', 4.0)
"""

from __future__ import annotations

from collections.abc import Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from crowdsim.errors import UserError
from crowdsim.scenario.files import resolve_files
from crowdsim.scenario.keys import (
    apply_override,
    duplicate_key,
    format_error,
    format_loc,
    key_place,
    short_repr,
)
from crowdsim.scenario.obstacles import point_blocked, scene_obstacles
from crowdsim.scenario.schema import SCHEMA_VERSION, Scenario
from robot.limits import ROBOT_RADIUS


def check_geometry(sc: Scenario) -> None:
    """Starts and goals outside obstacles (a ``ValueError`` naming the key path)."""
    obstacles = scene_obstacles(sc)
    for i, robot in enumerate(sc.robots):
        for key in ("start", "goal"):
            p = getattr(robot, key)
            if p is None:
                continue
            hit = point_blocked(p, obstacles, ROBOT_RADIUS)
            if hit >= 0:
                which = f"obstacles[{hit}]"
                if hit >= len(sc.obstacles):  # one of the scene's measured polygons
                    scene = sc.crowd.dataset.scene
                    which = (f"polygon {hit - len(sc.obstacles)} of the {scene} scene geometry "
                             "(crowd.dataset.geometry)")  # fmt: skip
                raise _GeometryError(
                    ("robots", i, key),
                    list(p),
                    f"inside or within {ROBOT_RADIUS} m of {which}; allowed: a point in free space",
                )


class _GeometryError(Exception):
    def __init__(self, loc: tuple, value: Any, problem: str) -> None:
        super().__init__(problem)
        self.loc, self.value, self.problem = loc, value, problem


def builtin_scenario_path(name: str = "demo") -> Path:
    """Path of a scenario embedded in the package (``crowdsim/scenarios/<name>.yaml``)."""
    path = Path(str(resources.files("crowdsim") / "scenarios" / f"{name}.yaml"))
    if not path.is_file():
        raise UserError(f"no built-in scenario {name!r}")
    return path


def validate_scenario(
    data: Any,
    *,
    where: str = "<scenario>",
    root: yaml.Node | None = None,
    overrides: Sequence[str] = (),
) -> Scenario:
    """Validate raw scenario data (a dict) into a :class:`Scenario`, or raise UserError."""
    if not isinstance(data, dict):
        raise UserError(f"{where}: a scenario must be a YAML mapping, got {type(data).__name__}")
    if "version" not in data:
        raise UserError(f"{where}: version: missing required key; allowed: {SCHEMA_VERSION}")
    if data.get("version") != SCHEMA_VERSION:
        raise UserError(
            f"{key_place(where, root, ['version'], overrides)}: version: got "
            f"{short_repr(data.get('version'))}; allowed: {SCHEMA_VERSION}"
        )
    try:
        sc = Scenario.model_validate(data)
    except ValidationError as exc:
        errors = exc.errors(include_url=False)
        # Show the most specific error first (longest key path), one line.
        # One line: an unknown key first (often the cause of a "missing" one), else the most
        # specific error (longest key path).
        first = max(errors, key=lambda e: (e["type"] == "extra_forbidden", len(e["loc"])))
        extra = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
        raise UserError(format_error(Scenario, where, root, first, overrides) + extra) from None
    try:
        check_geometry(sc)
    except _GeometryError as exc:
        place = key_place(where, root, exc.loc, overrides)
        raise UserError(
            f"{place}: {format_loc(exc.loc)}: got {short_repr(exc.value)}; {exc.problem}"
        ) from None
    return sc


def load_scenario(path: str | Path, overrides: Sequence[str] = ()) -> Scenario:
    """Load, override (``"key.path=value"``, YAML values) and validate a scenario file.

    Raises :class:`~crowdsim.errors.UserError` with one line on any problem: missing file,
    invalid YAML, unknown key, wrong type or value, a start or goal inside an obstacle, a
    dataset file or planner checkpoint that does not exist.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise UserError(f"{path}: scenario file not found") from None
    except IsADirectoryError:
        raise UserError(f"{path}: is a folder; expected a scenario .yaml file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise UserError(f"{path}: cannot read ({exc})") from None
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = f":{mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise UserError(f"{path}{line}: invalid YAML: {problem}") from None
    duplicate = duplicate_key(root)
    if duplicate is not None:
        key, line = duplicate
        raise UserError(f"{path}:{line}: duplicate key {key!r} (each key may appear once)")
    if overrides:
        if not isinstance(data, dict):
            data = {}
        for ov in overrides:
            apply_override(data, ov)
    sc = validate_scenario(data, where=str(path), root=root, overrides=overrides)
    sc = sc.model_copy(update={"base_dir": path.resolve().parent})
    resolve_files(sc, where=str(path), root=root, overrides=overrides)
    return sc
