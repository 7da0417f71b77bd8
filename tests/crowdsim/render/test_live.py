"""The live viewer: a Meshcat server on localhost receives the episode as it is recorded."""

from __future__ import annotations

import base64
import re

import numpy as np
import pytest
import umsgpack

from crowdsim.recording import EpisodeRecord
from crowdsim.render.live import LiveViewer
from crowdsim.render.scene import ROOT


def _server_tree(viewer: LiveViewer) -> tuple[set[str], dict[str, bool]]:
    """Paths with objects and the last visibility of each path, from the server's scene."""
    html = viewer.server.request(b"get_scene").decode()
    objects, visible = set(), {}
    for blob in re.findall(r'fetch\("data:application/octet-binary;base64,([^"]+)"\)', html):
        cmd = umsgpack.unpackb(base64.b64decode(blob))
        if cmd["type"] == "set_object":
            objects.add(cmd["path"])
        elif cmd["type"] == "set_property" and cmd["property"] == "visible":
            visible[cmd["path"]] = cmd["value"]
    return objects, visible


def _fresh_record(rec: EpisodeRecord) -> EpisodeRecord:
    """The same episode as the runner holds it before step 0: frames not yet filled."""
    live = EpisodeRecord.empty(rec.dt, rec.n_frames - 1, rec.ped_ids.tolist(), list(rec.robots))
    live.obstacles, live.model_xml = rec.obstacles, rec.model_xml
    live.robots["digit_0"].goal[:] = rec.robots["digit_0"].goal
    return live


@pytest.fixture
def streamed(episode, toy_visible_geoms):
    rec = episode(duration=4.0, n_peds=5)
    live = _fresh_record(rec)
    src, dst = rec.robots["digit_0"], live.robots["digit_0"]
    viewer = LiveViewer(live, realtime=False)
    try:
        for k in range(rec.n_frames):
            live.ped_positions[k] = rec.ped_positions[k]
            live.ped_kind[k] = rec.ped_kind[k]
            for name in ("com", "heading", "planner_path", "mpc_footsteps", "commands"):
                getattr(dst, name)[k] = getattr(src, name)[k]
            dst.footsteps = src.footsteps[src.footsteps[:, 0] <= rec.times[k]]
            t0 = rec.times[max(k - 1, 0)]
            sel = (src.qpos_times >= t0) & (src.qpos_times <= rec.times[k])
            viewer.update(k, {"digit_0": (src.qpos_times[sel], src.qpos[sel])})
            if k == 5:
                viewer.flush()
                yield_mid = _server_tree(viewer)
        viewer.flush()
        yield rec, viewer, yield_mid
    finally:
        viewer.close()


def test_live_server_has_the_scene(streamed, toy_visible_geoms):
    rec, viewer, _ = streamed
    assert viewer.url.startswith("http://127.0.0.1:")
    objects, visible = _server_tree(viewer)
    geoms = {p.rsplit("/", 1)[1] for p in objects if "/digit_0/digit/" in p}
    assert geoms == toy_visible_geoms
    assert f"{ROOT}/grid" in objects and f"{ROOT}/robots/digit_0/goal/disc" in objects
    assert sum(p.startswith(f"{ROOT}/robots/digit_0/steps/") for p in objects) == len(
        rec.robots["digit_0"].footsteps
    )


def _shown(objects, visible, pid):
    path = f"{ROOT}/peds/p{pid}"
    if not visible.get(path, True):
        return False
    kids = [p for p in objects if p.startswith(path + "/")]
    return any(visible.get(p, True) for p in kids)


def test_live_pedestrian_count_matches_frame(streamed):
    rec, viewer, (mid_objects, mid_visible) = streamed
    for k, (objects, visible) in (
        (5, (mid_objects, mid_visible)),
        (rec.n_frames - 1, _server_tree(viewer)),
    ):
        expected = int(np.isfinite(rec.ped_positions[k, :, 0]).sum())
        shown = sum(_shown(objects, visible, pid) for pid in rec.ped_ids.tolist())
        assert shown == expected, k
