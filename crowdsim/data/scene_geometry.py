"""The static obstacles of the ETH/UCY scenes: one small versioned file per scene.

``crowdsim/data/geometry/<scene>.yaml`` holds convex polygons in the scene's world metres,
measured from the scene's own tracks (the places no track ever enters;
crowdsim/data/measure_geometry.py, which regenerates the files from ``CROWDSIM_DATA``). Each
file also names the data it was measured from (sha256 per recording), the measurement's
parameters, the tracks' extent, and the clearance every recorded track keeps from every
polygon. A dataset scenario loads its scene's file unless ``crowd.dataset.geometry: false``.

Example:
    >>> g = load_geometry("zara1")
    >>> g.scene, g.version, len(g.polygons) > 0, g.clearance
    ('zara1', 1, True, 0.39)
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from crowdsim.errors import UserError

GEOMETRY_VERSION = 1
GEOMETRY_DIR = Path(__file__).resolve().parent / "geometry"
GEOMETRY_SCENES: tuple[str, ...] = ("eth", "hotel", "univ", "zara1", "zara2")


@dataclass(frozen=True)
class SceneGeometry:
    """One scene's measured obstacles (convex polygons, counter-clockwise, metres)."""

    scene: str
    version: int
    polygons: tuple[np.ndarray, ...]
    extent: tuple[float, float, float, float]  # xmin, ymin, xmax, ymax of the tracks
    clearance: float  # m every recorded track point and step keeps from every polygon
    sources: Mapping[str, str] = field(default_factory=dict)  # recording -> sha256
    method: Mapping[str, Any] = field(default_factory=dict)  # measurement parameters


def geometry_path(scene: str, folder: Path = GEOMETRY_DIR) -> Path:
    return Path(folder) / f"{scene}.yaml"


def has_geometry(scene: str) -> bool:
    """Whether a geometry file ships for ``scene`` (the five held-out scenes)."""
    return scene.lower() in GEOMETRY_SCENES


def load_geometry(scene: str, folder: Path = GEOMETRY_DIR) -> SceneGeometry:
    """Read ``<folder>/<scene>.yaml`` (one-line UserError when missing or malformed)."""
    path = geometry_path(scene.lower(), folder)
    try:
        data = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise UserError(
            f"{path}: no scene geometry for {scene!r}; allowed: {', '.join(GEOMETRY_SCENES)}"
        ) from None
    except yaml.YAMLError as exc:
        raise UserError(f"{path}: invalid YAML ({str(exc).splitlines()[0]})") from None
    if not isinstance(data, dict) or data.get("version") != GEOMETRY_VERSION:
        got = data.get("version") if isinstance(data, dict) else type(data).__name__
        raise UserError(f"{path}: version: got {got!r}; allowed: {GEOMETRY_VERSION}")
    try:
        polygons = tuple(np.array(ob["points"], float).reshape(-1, 2) for ob in data["obstacles"])
        extent = tuple(float(v) for v in data["extent"])
        geometry = SceneGeometry(
            scene=str(data["scene"]),
            version=GEOMETRY_VERSION,
            polygons=polygons,
            extent=extent,  # type: ignore[arg-type]
            clearance=float(data["clearance"]),
            sources=dict(data.get("sources", {})),
            method=dict(data.get("method", {})),
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise UserError(f"{path}: malformed scene geometry ({exc!s})") from None
    if len(extent) != 4 or any(p.shape[0] < 3 or not np.isfinite(p).all() for p in polygons):
        raise UserError(f"{path}: malformed scene geometry (extent of 4, polygons of >= 3)")
    return geometry


def _number(v: float) -> str:
    return repr(float(v))


def geometry_text(geometry: SceneGeometry) -> str:
    """The file's text: a header comment, then one line per polygon (stable, diff-friendly)."""
    lines = [
        f"# Static obstacles of the ETH/UCY scene {geometry.scene}: convex polygons in world",
        "# metres where no recorded track ever enters (a measurement of the tracks, not a copy).",
        "# Regenerate: CROWDSIM_DATA=DIR python -m crowdsim.data.measure_geometry "
        f"{geometry.scene}",
        f"version: {geometry.version}",
        f"scene: {geometry.scene}",
        "sources:  # sha256 of the all_data/ recordings measured",
        *[f"  {rec}: {digest}" for rec, digest in geometry.sources.items()],
        "method: {" + ", ".join(f"{k}: {v}" for k, v in geometry.method.items()) + "}",
        "extent: [" + ", ".join(_number(v) for v in geometry.extent) + "]  # of the tracks",
        f"clearance: {geometry.clearance}  # m every track keeps from every polygon",
        "obstacles:",
    ]
    for poly in geometry.polygons:
        pts = ", ".join(f"[{_number(x)}, {_number(y)}]" for x, y in poly)
        lines.append(f"  - {{kind: polygon, points: [{pts}]}}")
    return "\n".join(lines) + "\n"


def write_geometry(geometry: SceneGeometry, folder: Path = GEOMETRY_DIR) -> Path:
    path = geometry_path(geometry.scene, folder)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(geometry_text(geometry))
    return path
