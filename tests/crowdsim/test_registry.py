"""Registries (crowdsim/registry.py): one list of names, which the scenario schema checks."""

from __future__ import annotations

from importlib.metadata import EntryPoint

import numpy as np
import pytest

import planners
from crowdsim import registry as registry_module
from crowdsim.errors import UserError
from crowdsim.registry import Registry
from crowdsim.runner import run_episode
from crowdsim.scenario import validate_scenario

SCENARIO = {
    "version": 1,
    "name": "tiny",
    "duration": 0.8,
    "robots": [{"start": [0.0, 0.0], "goal": [4.0, 0.0], "planner": {"name": "straight"}}],
}


def _with_planner(name: str) -> dict:
    robot = {**SCENARIO["robots"][0], "planner": {"name": name}}
    return {**SCENARIO, "robots": [robot]}


def test_names_keep_their_order_and_unknown_names_list_them() -> None:
    reg = Registry("thing")
    reg.register("b", dict)
    reg.register("a", "collections:OrderedDict")
    assert reg.names() == ("b", "a") and "a" in reg and "c" not in reg
    assert reg.make("a", x=1) == {"x": 1}
    with pytest.raises(UserError, match="unknown thing 'c'; allowed: b, a"):
        reg.get("c")
    with pytest.raises(UserError, match="cannot be imported"):
        reg.get("no_such_module_x:Y")
    reg.register("point", complex)
    with pytest.raises(UserError, match="thing 'point': bad parameters"):
        reg.make("point", depth=1.0)


def test_entry_points_of_the_group_are_names(monkeypatch) -> None:
    ep = EntryPoint("shipped_elsewhere", "collections:Counter", "crowdsim.test_group")
    monkeypatch.setattr(registry_module, "entry_points", lambda group: [ep])
    reg = Registry("thing", group="crowdsim.test_group")
    assert reg.names() == ("shipped_elsewhere",)
    assert reg.make("shipped_elsewhere")["x"] == 0


def test_the_scenario_schema_takes_its_planner_names_from_the_registry(monkeypatch) -> None:
    with pytest.raises(UserError, match="not a planner; allowed: cvae, straight"):
        validate_scenario(_with_planner("teleport"))
    monkeypatch.setitem(planners.PLANNERS._entries, "teleport", planners.PLANNERS.get("straight"))
    assert validate_scenario(_with_planner("teleport")).robots[0].planner.name == "teleport"


def test_an_outside_planner_runs_by_its_import_path() -> None:
    """``name: package.module:Class``: no registration needed."""
    sc = validate_scenario(_with_planner("planners.baselines:StraightToGoal"))
    outside = run_episode(sc, backend="lip")
    builtin = run_episode(validate_scenario(SCENARIO), backend="lip")
    np.testing.assert_array_equal(outside.record.robots["digit_0"].com,
                                  builtin.record.robots["digit_0"].com)  # fmt: skip
