"""Leave-one-out splits by the Social-GAN convention.

For held-out scene S: train on ``train/`` of every recording not in S, select models on
``val/`` of those recordings, test on ``all_data/`` of S. The test set is never used for model
selection (ETH/UCY README in the shared data).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from crowdsim.data.scenes import RECORDINGS, scene_by_name


@dataclass(frozen=True)
class Split:
    holdout: str
    train: tuple[Path, ...]
    val: tuple[Path, ...]
    test: tuple[Path, ...]


def leave_one_out(holdout: str, data_dir: str | Path) -> Split:
    """Files of the leave-one-out split that holds out ``holdout`` (eth, hotel, univ, ...)."""
    root = Path(data_dir)
    scene = scene_by_name(holdout)
    others = [r for r in RECORDINGS if r not in scene.recordings]
    return Split(
        holdout=scene.name,
        train=tuple(root / "train" / f"{r.value}_train.txt" for r in others),
        val=tuple(root / "val" / f"{r.value}_val.txt" for r in others),
        test=tuple(root / "all_data" / f"{r.value}.txt" for r in scene.recordings),
    )
