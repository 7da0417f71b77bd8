"""The shipped scene geometry files: well formed, and no replayed track enters them."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from crowdsim.data.reader import read_tracks
from crowdsim.data.scene_geometry import GEOMETRY_SCENES, load_geometry
from crowdsim.data.scenes import SCENES
from crowdsim.errors import UserError
from crowdsim.world import Obstacles


@pytest.mark.parametrize("scene", GEOMETRY_SCENES)
def test_every_file_loads_with_convex_counter_clockwise_polygons(scene: str) -> None:
    g = load_geometry(scene)
    assert g.scene == scene and g.version == 1 and g.polygons
    assert set(g.sources) == {r.value for r in SCENES[scene].recordings}
    for poly in g.polygons:
        edges = np.roll(poly, -1, axis=0) - poly
        nxt = np.roll(edges, -1, axis=0)
        assert (edges[:, 0] * nxt[:, 1] - edges[:, 1] * nxt[:, 0] > 0).all()
        lo, hi = np.array(g.extent[:2]), np.array(g.extent[2:])
        assert (poly >= lo - 1e-9).all() and (poly <= hi + 1e-9).all()


@pytest.mark.parametrize("scene", GEOMETRY_SCENES)
def test_replayed_tracks_do_not_pass_through_the_obstacles(scene: str, data_dir) -> None:
    """Every recorded point of every recording of the scene keeps the file's clearance
    (0.39 m) from every obstacle: the fraction inside or closer is 0."""
    g = load_geometry(scene)
    obstacles = Obstacles(polygons=g.polygons)
    for rec in SCENES[scene].recordings:
        path = data_dir / "all_data" / f"{rec.value}.txt"
        assert hashlib.sha256(path.read_bytes()).hexdigest() == g.sources[rec.value]
        pts = read_tracks(path).positions.reshape(-1, 2)
        pts = pts[~np.isnan(pts[:, 0])]
        clearance = obstacles.clearance(pts)
        assert (clearance < g.clearance).mean() == 0.0, (rec.value, clearance.min())


def test_a_missing_or_malformed_file_is_one_line(tmp_path) -> None:
    with pytest.raises(UserError, match="no scene geometry for 'nowhere'; allowed: eth"):
        load_geometry("nowhere", tmp_path)
    (tmp_path / "bad.yaml").write_text("version: 1\nscene: bad\nobstacles: [{points: [1]}]\n")
    with pytest.raises(UserError, match="bad.yaml: malformed scene geometry"):
        load_geometry("bad", tmp_path)
    (tmp_path / "old.yaml").write_text("version: 7\n")
    with pytest.raises(UserError, match="version: got 7; allowed: 1"):
        load_geometry("old", tmp_path)
