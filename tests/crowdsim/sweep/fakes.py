"""A tiny stand-in episode for the sweep's unit tests (the real runner is tested elsewhere).

Its metrics depend only on the scenario data and the seed (through a seeded generator), and it
fails on purpose for the seeds in ``spec["fail_seeds"]``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np


def fake_loader(path: Path, overrides: tuple[str, ...]) -> dict[str, Any]:
    spec: dict[str, Any] = {"file": Path(path).name, "fail_seeds": [3]}
    for ov in overrides:
        key, value = ov.split("=", 1)
        spec[key] = value
    return spec


def fake_episode(spec: dict[str, Any], seed: int, backend: str | None) -> dict[str, Any]:
    if seed in spec.get("fail_seeds", []):
        raise ValueError(f"planner diverged at seed {seed}")
    rng = np.random.default_rng([seed, len(spec["file"])])
    return {
        "simulated_time": 4.0,
        "wall_time": 0.01,
        "robots": {
            "digit_0": {
                "success": bool(rng.random() < 0.5),
                "min_distance": float(rng.random()),
                "time_to_goal": None if seed % 2 else float(rng.random() * 10),
                "collisions": {"total": int(rng.integers(0, 3)), "events": [{"t": 1.0}]},
            }
        },
    }


def crashing_episode(spec: dict[str, Any], seed: int, backend: str | None) -> dict[str, Any]:
    """Like :func:`fake_episode`, but the worker process dies at seed 4 (a segfault, an OOM
    kill): the executor, not the episode, must record that failure."""
    if seed == 4:
        import os

        os._exit(3)
    return fake_episode(spec, seed, backend)
