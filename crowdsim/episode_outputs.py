"""An episode's files: metrics.json, episode.npz, scenario.yaml, figures and playback.html.

:func:`write_outputs` is what ``crowdsim run --out DIR`` (and ``run_episode(out_dir=...)``)
writes; a file that cannot be written leaves a note instead of stopping the others.
"""

from __future__ import annotations

import ctypes
import gc
import json
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml

if TYPE_CHECKING:
    from crowdsim.runner import EpisodeResult


def write_outputs(result: EpisodeResult, out_dir: Path) -> list[Path]:
    """metrics.json, episode.npz, scenario.yaml, figures and playback.html into ``out_dir``.

    metrics.json and episode.npz come first and must be written (an error there is raised);
    the scenario copy, figures and playback are each written on their own: one that fails
    leaves a note in ``result.notes`` and metrics.json (rewritten last), never deletes the rest.
    """
    from crowdsim.plots import write_episode_plots

    release_memory()
    out_dir.mkdir(parents=True, exist_ok=True)
    metrics_path = out_dir / "metrics.json"
    _write_metrics(result, metrics_path)
    written = [metrics_path]
    path = out_dir / "episode.npz"
    result.record.save(path)
    written.append(path)

    def optional(name: str, write: Callable[[], Any]) -> None:
        try:
            out = write()
        except Exception as exc:  # noqa: BLE001 - one output failing must not lose the others
            result.notes.append(f"{name} not written: {type(exc).__name__}: {exc}")
            return
        finally:
            release_memory()
        written.extend(out if isinstance(out, list) else [out])

    def scenario_copy() -> Path:
        path = out_dir / "scenario.yaml"
        data = result.scenario.model_dump(mode="json", exclude={"base_dir"})
        path.write_text(yaml.safe_dump(data, sort_keys=False))
        return path

    optional("scenario.yaml", scenario_copy)
    optional("figures", lambda: write_episode_plots(result.record, out_dir))
    if result.scenario.render.playback:
        writer = _playback_writer()
        if writer is None:
            result.notes.append("playback.html not written: crowdsim.render is not available")
        else:
            optional(
                "playback.html",
                lambda: writer(result.record, out_dir / "playback.html", notes=result.notes),
            )
    if result.notes != result.metrics.get("notes"):
        _write_metrics(result, metrics_path)
    return written


def release_memory() -> None:
    """Give what the last output freed back to the system before the next one is made.

    Figures hold reference cycles (freed at the next collection, not when closed) and glibc
    keeps freed heap pages: without this each output's peak stacked on what the ones before
    it had held (a 9000 s run's figures and playback: +146 MB over the stepping's RSS; with
    it, +94 MB, measured on that run's record, docs/reliability.md).
    """
    gc.collect()
    try:
        ctypes.CDLL(None).malloc_trim(0)
    except (AttributeError, OSError):  # not glibc: nothing to trim
        pass


def _write_metrics(result: EpisodeResult, path: Path) -> None:
    result.metrics["notes"] = list(result.notes)
    path.write_text(json.dumps(result.metrics, indent=2, default=_json_default) + "\n")


def _playback_writer() -> Callable | None:
    try:
        from crowdsim.render import write_playback
    except ImportError:
        return None
    return write_playback


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return str(value)
