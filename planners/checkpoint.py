"""Checkpoint files of the CVAE planner: plain dicts, lists and numbers plus a state_dict.

They load with ``torch.load(weights_only=True)`` (no pickled classes). A file of another
format version, of a network shape that does not match its stored config, or not a crowdsim
checkpoint at all raises :class:`~crowdsim.errors.CheckpointError` with one line.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import torch

from crowdsim.errors import CheckpointError
from planners.cvae import CVAE, CVAEConfig

FORMAT = "crowdsim.planners.cvae"
VERSION = 1


@dataclass
class Checkpoint:
    """A trained network with the configuration and metrics that produced it."""

    model: CVAE
    train_config: dict = field(default_factory=dict)
    metrics: dict = field(default_factory=dict)
    path: Path | None = None

    @property
    def config(self) -> CVAEConfig:
        return self.model.config


def save_checkpoint(
    path: str | Path, model: CVAE, train_config: dict, metrics: dict, force: bool = False
) -> Path:
    """Write ``path``; an existing file is only replaced with ``force``."""
    from crowdsim.errors import UserError

    path = Path(path)
    if path.exists() and not force:
        raise UserError(f"{path} exists; pass --force to overwrite it")
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {
        "format": FORMAT,
        "version": VERSION,
        "model_config": model.config.to_dict(),
        "train_config": train_config,
        "metrics": metrics,
        "state_dict": {k: v.detach().clone() for k, v in model.state_dict().items()},
    }
    tmp = path.with_name(path.name + ".tmp")
    torch.save(payload, tmp)
    tmp.replace(path)  # atomic: a crash never leaves a half-written checkpoint
    return path


def load_checkpoint(path: str | Path) -> Checkpoint:
    """Read a checkpoint written by :func:`save_checkpoint`."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: no such checkpoint file")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - any unreadable file is the user's input
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise CheckpointError(f"{path}: not a readable checkpoint ({first[:200]})") from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not a crowdsim CVAE planner checkpoint")
    if payload.get("version") != VERSION:
        raise CheckpointError(
            f"{path}: checkpoint format version {payload.get('version')!r}; "
            f"this crowdsim reads version {VERSION} (retrain with 'crowdsim train')"
        )
    try:
        config = CVAEConfig.from_dict(dict(payload["model_config"]))
        model = CVAE(config)
    except CheckpointError as exc:
        raise CheckpointError(f"{path}: {exc}") from None
    except (KeyError, TypeError, ValueError) as exc:
        raise CheckpointError(f"{path}: invalid model config ({exc})") from None
    try:
        model.load_state_dict(payload["state_dict"], strict=True)
    except (KeyError, RuntimeError) as exc:
        lines = str(exc).strip().splitlines()
        detail = next((ln.strip() for ln in lines[1:] if ln.strip()), lines[0] if lines else "")
        raise CheckpointError(
            f"{path}: weights do not match the stored network shape ({detail[:200]})"
        ) from None
    for name, tensor in model.state_dict().items():
        if tensor.is_floating_point() and not bool(torch.isfinite(tensor).all()):
            raise CheckpointError(f"{path}: weights {name} contain NaN or infinite values")
    model.eval()
    return Checkpoint(
        model=model,
        train_config=dict(payload.get("train_config", {})),
        metrics=dict(payload.get("metrics", {})),
        path=path,
    )
