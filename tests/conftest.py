"""Shared fixtures: the ETH/UCY folder from CROWDSIM_DATA (CI always sets it), signal set-up."""

from __future__ import annotations

import os
import signal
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


@pytest.fixture
def sigint_reaches_children():
    """Let subprocesses started by the test receive SIGINT.

    A shell starts a background job (`pytest ... &`) with SIGINT ignored, and an ignored
    signal stays ignored across exec, so a child `crowdsim` would never see Ctrl-C. A handled
    signal is reset to its default at exec, so the test's children get Python's usual one.
    """
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, before)
