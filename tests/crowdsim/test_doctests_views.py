"""The runnable examples of the playback, figure and CLI-helper modules stay true."""

from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = [
    "crowdsim.outcome",
    "crowdsim.plots",
    "crowdsim.render.scene",
    "crowdsim.render.story",
    "crowdsim.render.playback",
    "crowdsim.commands._envelope",
]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name: str) -> None:
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0
