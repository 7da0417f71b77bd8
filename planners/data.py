"""Windows of a leave-one-out split as torch tensors for training and evaluation."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from crowdsim.data import Windows, build_windows, leave_one_out, read_tracks


@dataclass(frozen=True)
class SplitWindows:
    holdout: str
    train: Windows
    val: Windows
    test: Windows


def load_split(holdout: str, data_dir: str | Path) -> SplitWindows:
    """Train/val/test windows of the leave-one-out split that holds out ``holdout``."""
    split = leave_one_out(holdout, data_dir)
    return SplitWindows(
        holdout=split.holdout,
        train=windows_of_files(split.train),
        val=windows_of_files(split.val),
        test=windows_of_files(split.test),
    )


def windows_of_files(files: Sequence[str | Path]) -> Windows:
    """All windows of the given files (any file in the ETH/UCY text format)."""
    return build_windows([read_tracks(f) for f in files])


def window_tensors(w: Windows) -> dict[str, torch.Tensor]:
    """Observation + future as float32 tensors, neighbour slots trimmed to those ever used."""
    present = w.neighbour_mask.any(axis=(0, 2))
    used = max(int(np.flatnonzero(present)[-1]) + 1 if present.any() else 1, 1)
    obs = w.observation()
    out = {
        "ego_past": obs["ego_past"],
        "neighbours": obs["neighbours"][:, :used],
        "neighbour_mask": obs["neighbour_mask"][:, :used],
        "goal": obs["goal"],
        "heading": obs["heading"],
        "future": w.future.astype(np.float32),
    }
    return {k: torch.from_numpy(np.ascontiguousarray(v)) for k, v in out.items()}


def take(batch: dict[str, torch.Tensor], index: torch.Tensor | slice) -> dict[str, torch.Tensor]:
    return {k: v[index] for k, v in batch.items()}


def rotate(batch: dict[str, torch.Tensor], angle: torch.Tensor) -> dict[str, torch.Tensor]:
    """Rotate every position of a batch about the ego by ``angle`` (B,) (augmentation)."""
    c, s = torch.cos(angle), torch.sin(angle)
    rot = torch.stack([torch.stack([c, -s], -1), torch.stack([s, c], -1)], -2)  # (B, 2, 2)

    def apply(x: torch.Tensor) -> torch.Tensor:
        flat = x.reshape(x.shape[0], -1, 2)
        return (flat @ rot.transpose(1, 2)).reshape(x.shape)

    out = dict(batch)
    for key in ("ego_past", "neighbours", "goal", "future"):
        out[key] = apply(batch[key])
    h = batch["heading"] + angle
    out["heading"] = torch.atan2(torch.sin(h), torch.cos(h))
    return out
