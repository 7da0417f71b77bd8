"""Shared fixtures: the ETH/UCY folder from CROWDSIM_DATA (CI always sets it)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def data_dir() -> Path:
    value = os.environ.get("CROWDSIM_DATA")
    if not value or not (Path(value) / "all_data").is_dir():
        if os.environ.get("CI"):
            pytest.fail("CROWDSIM_DATA must point at the ETH/UCY folder in CI")
        pytest.skip("CROWDSIM_DATA not set")
    return Path(value)
