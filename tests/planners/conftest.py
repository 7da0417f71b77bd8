"""Tiny synthetic crowds (no dataset needed) for the planner tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from crowdsim.data import RECORDINGS, build_windows
from crowdsim.data.reader import Tracks


def synthetic_tracks(seed: int, n_peds: int = 6, n_frames: int = 40, name: str = "syn") -> Tracks:
    """Walkers on gently curving paths at 0.6-1.4 m/s, entering at staggered frames."""
    rng = np.random.default_rng(seed)
    frames = np.arange(n_frames) * 10
    pos = np.full((n_frames, n_peds, 2), np.nan)
    for j in range(n_peds):
        start = int(rng.integers(0, 8))
        length = int(rng.integers(min(20, n_frames - start), n_frames - start + 1))
        speed = rng.uniform(0.6, 1.4)
        heading = rng.uniform(-np.pi, np.pi) + np.cumsum(rng.normal(0, 0.05, length))
        steps = speed * 0.4 * np.stack([np.cos(heading), np.sin(heading)], -1)
        origin = rng.uniform(-3, 3, 2)
        pos[start : start + length, j] = origin + np.cumsum(steps, 0)
    return Tracks(name, frames, np.arange(1, n_peds + 1), pos)


def write_tracks(tracks: Tracks, path: Path) -> Path:
    lines = []
    for k, frame in enumerate(tracks.frames):
        for j, pid in enumerate(tracks.ids):
            x, y = tracks.positions[k, j]
            if not np.isnan(x):
                lines.append(f"{frame}\t{float(pid)}\t{x:.4f}\t{y:.4f}")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture(scope="session")
def tiny_windows():
    """(train, val) windows of two small synthetic crowds."""
    train = build_windows([synthetic_tracks(1), synthetic_tracks(2)])
    val = build_windows([synthetic_tracks(3)])
    return train, val


@pytest.fixture(scope="session")
def synthetic_data_dir(tmp_path_factory) -> Path:
    """A folder shaped like ETH/UCY (all_data/, train/, val/) filled with synthetic crowds."""
    root = tmp_path_factory.mktemp("eth_ucy_synthetic")
    for i, rec in enumerate(RECORDINGS):
        write_tracks(synthetic_tracks(10 + i, n_frames=30), root / "all_data" / f"{rec.value}.txt")
        write_tracks(
            synthetic_tracks(30 + i, n_frames=30), root / "train" / f"{rec.value}_train.txt"
        )
        write_tracks(synthetic_tracks(50 + i, n_frames=24), root / "val" / f"{rec.value}_val.txt")
    return root
