"""Measuring obstacles from tracks: tiny synthetic scenes, then the shipped files' command."""

from __future__ import annotations

import numpy as np
import pytest

from crowdsim.data.measure_geometry import (
    MeasureParams,
    main,
    measure_obstacles,
    measure_scene,
    polygon_area,
    track_lines,
)
from crowdsim.data.scene_geometry import GEOMETRY_DIR, geometry_text
from crowdsim.world import Obstacles

pytest.importorskip("shapely")


def _convex_ccw(poly: np.ndarray) -> bool:
    edges = np.roll(poly, -1, axis=0) - poly
    nxt = np.roll(edges, -1, axis=0)
    return bool((edges[:, 0] * nxt[:, 1] - edges[:, 1] * nxt[:, 0] > 0).all())


def _dense(lines: list[np.ndarray], step: float = 0.05) -> np.ndarray:
    out = []
    for line in lines:
        for a, b in zip(line[:-1], line[1:], strict=True):
            n = max(int(np.ceil(np.linalg.norm(b - a) / step)), 1)
            out.append(a + np.linspace(0, 1, n + 1)[:, None] * (b - a))
    return np.concatenate(out)


def test_a_block_walked_round_becomes_one_convex_obstacle_kept_clear() -> None:
    ring = np.array([[0.0, 0.0], [8.0, 0.0], [8.0, 5.0], [0.0, 5.0], [0.0, 0.0]])
    params = MeasureParams()
    polys = measure_obstacles([ring], params)
    assert polys and all(_convex_ccw(p) for p in polys)
    obstacles = Obstacles(polygons=tuple(polys))
    # the block's middle is inside; the walked lines keep the margin (less rounding)
    assert obstacles.clearance(np.array([[4.0, 2.5]]))[0] < 0
    assert obstacles.clearance(_dense([ring])).min() >= params.margin - 0.01
    # the outline sits margin + simplify inside the lines, its corners rounded by min_width
    inset = 2 * (params.margin + params.simplify)
    area = sum(polygon_area(p) for p in polys)
    assert (8 - inset) * (5 - inset) * 0.95 < area < (8 - inset) * (5 - inset)


def test_a_pillar_nobody_walks_through_is_found_and_open_floor_is_not() -> None:
    rng = np.random.default_rng(0)
    lines = [np.array([[x, -5.0], [x, 5.0]]) for x in np.arange(-5.0, 5.01, 0.5)]
    lines += [np.array([[-5.0, y], [5.0, y]]) for y in np.arange(-5.0, 5.01, 0.5)]
    # cut every line where it would enter a 1 m pillar at the origin
    cut = []
    for line in lines:
        pts = _dense([line], 0.1)
        pts = pts + rng.normal(0.0, 0.01, pts.shape)
        keep = np.linalg.norm(pts, axis=1) > 1.0
        for run in np.split(np.arange(len(pts)), np.flatnonzero(np.diff(keep.astype(int))) + 1):
            if keep[run[0]] and len(run) > 1:
                cut.append(pts[run])
    polys = measure_obstacles(cut, MeasureParams())
    obstacles = Obstacles(polygons=tuple(polys))
    assert obstacles.clearance(np.zeros((1, 2)))[0] < 0  # the pillar
    assert len(polys) >= 1
    assert all(np.linalg.norm(p, axis=1).max() < 1.0 for p in polys)  # nothing on open floor


def test_a_gap_in_a_track_ends_its_line() -> None:
    pos = np.full((5, 1, 2), np.nan)
    pos[[0, 1, 3, 4], 0] = [[0.0, 0.0], [1.0, 0.0], [1.0, 5.0], [0.0, 5.0]]
    lines = track_lines(pos)
    assert [len(line) for line in lines] == [2, 2]


def test_the_shipped_file_is_what_the_command_measures(data_dir, tmp_path) -> None:
    """zara1.yaml regenerates byte for byte from CROWDSIM_DATA (the others take longer: the
    same command, python -m crowdsim.data.measure_geometry)."""
    geometry = measure_scene("zara1", data_dir, MeasureParams())
    assert geometry_text(geometry) == (GEOMETRY_DIR / "zara1.yaml").read_text()
    assert main(["zara1", "--data", str(data_dir), "--out", str(tmp_path)]) == 0
    assert (tmp_path / "zara1.yaml").read_text() == (GEOMETRY_DIR / "zara1.yaml").read_text()
