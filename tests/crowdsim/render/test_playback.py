"""playback.html: self-contained, deterministic, within its size bound for a 60 s episode."""

from __future__ import annotations

import base64
import json
import re

import numpy as np
import pytest
import umsgpack

from crowdsim.recording import EpisodeRecord
from crowdsim.render import write_playback
from crowdsim.render.playback import FLOAT32_EXT
from crowdsim.render.scene import ROOT, build_scene


def _commands(html: str) -> list[dict]:
    blob = re.search(
        r'<script type="application/json" id="crowdsim-commands">(.*?)</script>', html, re.S
    ).group(1)
    return [umsgpack.unpackb(base64.b64decode(s)) for s in json.loads(blob)]


def test_self_contained_and_complete(tmp_path, episode):
    rec = episode()
    out = write_playback(rec, tmp_path / "playback.html")
    html = out.read_text()
    # nothing loaded from elsewhere: no external scripts, styles, images or fetches
    assert not re.search(r"<(script|link|img|iframe)[^>]+(src|href)=", html)
    assert "fetch(" not in html.split("<script>", 1)[0]
    assert "MeshCat.Viewer" in html
    cmds = _commands(html)
    paths = [c["path"] for c in cmds if c["type"] == "set_object"]
    assert paths == build_scene(rec).object_paths()
    (anim,) = [c for c in cmds if c["type"] == "set_animation"]
    clips = {a["path"]: a["clip"] for a in anim["animations"]}
    assert all(c["duration"] == pytest.approx(rec.times[-1]) for c in clips.values())
    pos = next(t for t in clips[f"{ROOT}/peds/p12"]["tracks"] if t["name"] == ".position")
    assert pos["times"].type == FLOAT32_EXT
    values = np.frombuffer(pos["values"].data, dtype="<f4").reshape(-1, 3)
    np.testing.assert_allclose(values[:, :2], rec.ped_positions[:, 2], atol=1e-5)


def test_deterministic(tmp_path, episode):
    a = write_playback(episode(), tmp_path / "a.html").read_bytes()
    b = write_playback(episode(), tmp_path / "b.html").read_bytes()
    assert a == b


def _sixty_seconds(mjcf: str, n_peds: int = 80) -> EpisodeRecord:
    """60 s at 0.4 s frames, 80 pedestrians, 1 kHz MuJoCo states of a 30-body robot."""
    rng = np.random.default_rng(1)
    rec = EpisodeRecord.empty(dt=0.4, n_steps=150, ped_ids=range(n_peds), robot_ids=["digit_0"])
    rec.ped_positions[:] = rng.uniform(-10, 10, (1, n_peds, 2)) + rng.normal(
        0, 0.1, (151, n_peds, 2)
    ).cumsum(axis=0)
    track = rec.robots["digit_0"]
    track.com[:] = np.c_[0.5 * rec.times, np.zeros(151)]
    track.heading[:] = 0.0
    track.goal[:] = [31.0, 0.0]
    track.planner_path[:] = track.com[:, None] + np.linspace(0.3, 2.4, 8)[None, :, None]
    track.mpc_footsteps[:] = track.planner_path
    track.footsteps = np.c_[rec.times[1:], track.com[1:]]
    track.qpos_times = np.arange(0, 60.0 + 1e-9, 1e-3)
    import mujoco

    nq = mujoco.MjModel.from_xml_string(mjcf).nq
    track.qpos = np.zeros((len(track.qpos_times), nq))
    track.qpos[:, 0] = 0.5 * track.qpos_times
    track.qpos[:, 2] = 1.0
    track.qpos[:, 3] = 1.0
    track.qpos[:, 7:] = 0.3 * np.sin(track.qpos_times)[:, None]
    rec.model_xml = mjcf
    return rec


def test_sixty_second_episode_within_twenty_megabytes(tmp_path, chain_mjcf):
    rec = _sixty_seconds(chain_mjcf)
    out = write_playback(rec, tmp_path / "playback.html")
    assert out.stat().st_size <= 20_000_000
    # the robot is not frozen by the decimation: it still moves at >= 15 frames per second
    anim = next(c for c in _commands(out.read_text()) if c["type"] == "set_animation")
    clip = next(a["clip"] for a in anim["animations"] if a["path"].endswith("/digit/b20"))
    times = np.frombuffer(clip["tracks"][0]["times"].data, dtype="<f4")
    assert len(times) >= 15 * 60


def test_tighter_budget_decimates_further(tmp_path, chain_mjcf):
    rec = _sixty_seconds(chain_mjcf, n_peds=10)
    full = write_playback(rec, tmp_path / "full.html").stat().st_size
    small = write_playback(rec, tmp_path / "small.html", max_bytes=full // 2).stat().st_size
    assert small <= full // 2
    # below the viewer bundle's own size nothing fits: the coarsest page is written with a note
    notes: list[str] = []
    write_playback(rec, tmp_path / "none.html", max_bytes=100_000, notes=notes)
    assert (tmp_path / "none.html").is_file()
    assert any("over max_bytes=100000" in n for n in notes)


def test_over_budget_after_one_fps_thins_env_frames(tmp_path):
    """A long crowded record: the page keeps 1 frame in k (noted), the record is untouched."""
    from crowdsim.render.playback import decimated_in_time, viewer_js

    n_steps, n_peds = 400, 40
    rec = EpisodeRecord.empty(dt=0.4, n_steps=n_steps, ped_ids=list(range(n_peds)), robot_ids=[])
    rng = np.random.default_rng(0)
    rec.ped_positions[:] = rng.uniform(-5, 5, rec.ped_positions.shape)
    full = write_playback(rec, tmp_path / "full.html").stat().st_size
    budget = len(viewer_js()) + (full - len(viewer_js())) // 3
    notes: list[str] = []
    page = write_playback(rec, tmp_path / "thin.html", max_bytes=budget, notes=notes)
    assert page.stat().st_size <= budget
    assert len(notes) == 1 and "frame in" in notes[0] and "episode.npz" in notes[0]
    assert rec.n_frames == n_steps + 1  # the caller's record is not thinned
    thin = decimated_in_time(rec, 4)
    assert thin.n_frames == len(range(0, n_steps + 1, 4)) + (n_steps % 4 != 0)
    assert thin.times[-1] == rec.times[-1] and thin.dt == pytest.approx(1.6)
    np.testing.assert_array_equal(thin.ped_positions[1], rec.ped_positions[4])


def test_fall_and_run_named_in_the_page(tmp_path, episode):
    rec = episode()
    rec.robots["digit_0"].fell = True
    html = write_playback(rec, tmp_path / "playback.html").read_text()
    assert "digit_0: did not reach its goal, no contact, fell" in html
    assert 'data-kind="fall"' in html  # a timeline mark
    assert "<title>crowdsim: scenario synthetic, planner none, seed 0</title>" in html
