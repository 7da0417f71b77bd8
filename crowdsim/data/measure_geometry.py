"""Measure a scene's static obstacles from its tracks: the places no track ever enters.

Every recorded track of the scene (all its recordings, ``all_data/``) is drawn as the
straight lines between its consecutive 0.4 s points; the free space is those lines widened by
``margin``. Inside the tracks' bounding box, what is left (the never-entered area, every point
of it at least ``margin`` from every track) loses its parts narrower than ``min_width`` and
its pieces smaller than ``min_area``, is simplified (Douglas-Peucker, ``simplify``, after an
inward shift by the same amount so that the simplified outline stays inside) and is cut into
convex polygons (a constrained Delaunay triangulation whose triangles are merged while their
union stays convex, Hertel-Mehlhorn), because Pymunk, MuJoCo and the MPC take convex
obstacles. Coordinates are rounded to ``digits`` decimals (cm). The result is a measurement of
the data, not a copy of it: a few dozen polygons per scene.

Regenerate the shipped files (crowdsim/data/geometry/*.yaml) from the data::

    CROWDSIM_DATA=/path/to/eth_ucy python -m crowdsim.data.measure_geometry

Example:
    >>> import numpy as np
    >>> lines = [np.array([[0.0, y], [10.0, y]]) for y in (0.0, 6.0)]
    >>> lines += [np.array([[x, 0.0], [x, 6.0]]) for x in (0.0, 10.0)]
    >>> polys = measure_obstacles(lines, MeasureParams())
    >>> round(sum(polygon_area(p) for p in polys))  # about (10 - 1) x (6 - 1), corners rounded
    44
"""

from __future__ import annotations

import argparse
import hashlib
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from crowdsim.data.location import resolve_data_dir
from crowdsim.data.reader import read_tracks
from crowdsim.data.scene_geometry import (
    GEOMETRY_DIR,
    GEOMETRY_SCENES,
    GEOMETRY_VERSION,
    SceneGeometry,
    write_geometry,
)
from crowdsim.data.scenes import SCENES


@dataclass(frozen=True)
class MeasureParams:
    """How the never-entered area becomes obstacles (metres)."""

    margin: float = 0.4  # free space: every track line widened by this
    min_width: float = 0.4  # parts of the empty area narrower than this are dropped
    min_area: float = 0.2  # m^2: smaller pieces are dropped
    simplify: float = 0.1  # Douglas-Peucker tolerance of the outlines
    digits: int = 2  # decimals of the written coordinates


def track_lines(tracks_positions: np.ndarray) -> list[np.ndarray]:
    """The runs of consecutive recorded points of each pedestrian ((F, P, 2), NaN = absent):
    a gap in a track (or in the recording) ends a run, so no line jumps across it."""
    out = []
    present = ~np.isnan(tracks_positions[..., 0])
    for j in range(tracks_positions.shape[1]):
        rows = np.flatnonzero(present[:, j])
        if rows.size == 0:
            continue
        breaks = np.flatnonzero(np.diff(rows) > 1) + 1
        for run in np.split(rows, breaks):
            out.append(tracks_positions[run, j])
    return out


def polygon_area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def measure_obstacles(
    lines: Sequence[np.ndarray], params: MeasureParams, extent: Sequence[float] | None = None
) -> list[np.ndarray]:
    """Convex obstacle polygons (each (v, 2), counter-clockwise) of the area no line enters.

    ``extent`` (xmin, ymin, xmax, ymax) defaults to the lines' bounding box."""
    import shapely  # only the measurement needs it (the optional extra 'geometry')
    from shapely.geometry import LineString, MultiLineString, Point, box

    pts = np.concatenate([np.asarray(line, float).reshape(-1, 2) for line in lines])
    if extent is None:
        extent = (*pts.min(axis=0), *pts.max(axis=0))
    runs = [LineString(line) for line in lines if len(line) >= 2]
    singles = [Point(line[0]) for line in lines if len(line) == 1]
    free = shapely.union_all(
        [MultiLineString(runs).buffer(params.margin)] + [p.buffer(params.margin) for p in singles]
    )
    empty = box(*extent).difference(free)
    half = params.min_width / 2
    opened = empty.buffer(-half).buffer(half).intersection(empty)
    inner = opened.buffer(-params.simplify)
    pieces = []
    for part in getattr(inner, "geoms", [inner]):
        if part.is_empty or part.geom_type != "Polygon":
            continue
        outline = part.simplify(params.simplify, preserve_topology=True)
        if outline.area < params.min_area:
            continue
        pieces += _convex_pieces(outline)
    out = []
    for piece in pieces:
        rounded = np.round(np.asarray(piece.exterior.coords)[:-1], params.digits)
        hull = shapely.convex_hull(shapely.MultiPoint(rounded))  # convex after rounding too
        if hull.geom_type != "Polygon" or hull.area <= 0:
            continue
        ring = np.asarray(shapely.geometry.polygon.orient(hull, 1.0).exterior.coords)[:-1]
        out.append(np.round(ring, params.digits) + 0.0)  # + 0.0: no -0.0 in the file
    # a stable order: by the lowest, then leftmost vertex
    out.sort(key=lambda p: (float(p[:, 1].min()), float(p[:, 0].min())))
    return out


def _convex_pieces(polygon):  # noqa: ANN001, ANN202 (shapely types, imported lazily)
    """Hertel-Mehlhorn: triangulate (constrained Delaunay), then merge neighbours while the
    union is convex. At most four times the minimum number of convex pieces."""
    import shapely

    pieces = list(shapely.constrained_delaunay_triangles(polygon).geoms)
    merged = True
    while merged:
        merged = False
        for i in range(len(pieces)):
            for j in range(i + 1, len(pieces)):
                a, b = pieces[i], pieces[j]
                if a.intersection(b).length <= 1e-9:  # no shared edge
                    continue
                union = shapely.union(a, b)
                if union.geom_type == "Polygon" and _is_convex(union):
                    pieces[i] = shapely.normalize(union.simplify(0.0))
                    del pieces[j]
                    merged = True
                    break
            if merged:
                break
    return pieces


def _is_convex(polygon) -> bool:  # noqa: ANN001
    return polygon.convex_hull.area - polygon.area <= 1e-9 * max(polygon.area, 1.0)


def file_digest(path: Path) -> str:
    """sha256 of a data file: names the exact input a geometry was measured from."""
    return hashlib.sha256(path.read_bytes()).hexdigest()


def measure_scene(name: str, data_dir: Path, params: MeasureParams) -> SceneGeometry:
    """The geometry of one registered scene from all of its recordings (``all_data/``)."""
    scene = SCENES[name]
    lines, sources = [], {}
    for rec in scene.recordings:
        path = data_dir / "all_data" / f"{rec.value}.txt"
        lines += track_lines(read_tracks(path).positions)
        sources[rec.value] = file_digest(path)
    pts = np.concatenate(lines)
    extent = tuple(float(v) for v in np.round([*pts.min(axis=0), *pts.max(axis=0)], 2))
    polygons = measure_obstacles(lines, params, extent)
    return SceneGeometry(
        scene=name,
        version=GEOMETRY_VERSION,
        polygons=tuple(polygons),
        extent=extent,
        # the lines' margin less what rounding can move a vertex (the outline stays inside)
        clearance=round(params.margin - 10.0**-params.digits, 3),
        sources=sources,
        method=asdict(params),
    )


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m crowdsim.data.measure_geometry",
        description="Measure the static obstacles of the ETH/UCY scenes from their tracks.",
    )
    parser.add_argument("scenes", nargs="*", default=list(GEOMETRY_SCENES),
                        help=f"scenes (default: {' '.join(GEOMETRY_SCENES)})")  # fmt: skip
    parser.add_argument("--data", default=None, help="ETH/UCY folder (default: CROWDSIM_DATA)")
    parser.add_argument("--out", type=Path, default=GEOMETRY_DIR, help="folder of the files")
    args = parser.parse_args(argv)
    data_dir = resolve_data_dir(args.data, source="--data")
    for name in args.scenes:
        if name not in GEOMETRY_SCENES:
            parser.error(f"scene {name!r}: allowed: {', '.join(GEOMETRY_SCENES)}")
        geometry = measure_scene(name, data_dir, MeasureParams())
        path = write_geometry(geometry, args.out)
        area = sum(polygon_area(p) for p in geometry.polygons)
        print(f"{path}: {len(geometry.polygons)} polygons, {area:.1f} m^2")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
