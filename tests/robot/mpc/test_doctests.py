"""The runnable examples in robot/mpc's docstrings stay true."""

from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = [
    "robot.mpc.condensed",
    "robot.mpc.config",
    "robot.mpc.layout",
    "robot.mpc.planner",
    "robot.mpc.qp",
    "robot.mpc.reference",
    "robot.mpc.restarts",
    "robot.mpc.result",
    "robot.mpc.sparse",
    "robot.mpc.sqp",
]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name: str) -> None:
    if name == "robot.mpc.reference":
        pytest.importorskip("casadi")
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0
