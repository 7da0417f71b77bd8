"""The runnable examples in the crowd modules' docstrings stay true."""

from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = [
    "crowdsim.world",
    "crowdsim.flows",
    "crowdsim.substitution",
    "crowdsim.backend",
    "crowdsim.env",
    "crowdsim.env_config",
    "crowdsim.env_scene",
    "crowdsim.obs_spec",
    "crowdsim.actions",
    "crowdsim.rewards",
    "crowdsim.lockstep",
    "crowdsim.data.history",
    "crowdsim.crowdsim_v0",
    "crowdsim.gymnasium_env",
    "crowdsim.recorder",
    "crowdsim.render.env_view",
    "crowdsim.pedestrians",
    "crowdsim.pedestrians.base",
    "crowdsim.pedestrians.replay",
    "crowdsim.pedestrians.social_force",
    "crowdsim.pedestrians.orca",
    "crowdsim.pedestrians.mixed",
]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name: str) -> None:
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0
