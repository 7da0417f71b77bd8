"""The RL library routes of docs/rl.md run as documented (their CI short forms)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _run(script: str, needs: str) -> str:
    pytest.importorskip(needs)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}  # this tree's crowdsim in the subprocess
    out = subprocess.run(
        [sys.executable, str(ROOT / "examples" / script), "--ci"],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr[-3000:]
    return out.stdout


def test_sb3_ppo_through_supersuit_with_two_subprocess_envs() -> None:
    assert "on 2 processes" in _run("sb3_ppo_supersuit.py", "stable_baselines3")


def test_torchrl_pettingzoo_wrapper_specs_and_rollout() -> None:
    out = _run("torchrl_pettingzoo.py", "torchrl")
    assert "digit: rollout (8, 2, 1)" in out and "ped: rollout" in out


def test_rllib_multi_agent_ppo_one_iteration_on_two_env_runners() -> None:
    pytest.importorskip("tree")
    assert "iteration 1: env steps" in _run("rllib_ppo.py", "ray.rllib")
