"""`crowdsim view DIR`: opens or serves a run's playback; one-line error without one."""

from __future__ import annotations

import threading
import urllib.request

import numpy as np

from crowdsim.cli import main
from crowdsim.commands.view import make_server


def test_missing_playback_is_a_user_error(tmp_path, capsys):
    assert main(["view", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "playback.html" in err[0] and str(tmp_path) in err[0]


def test_not_a_folder(tmp_path, capsys):
    assert main(["view", str(tmp_path / "nope")]) == 2
    assert "no such run folder" in capsys.readouterr().err


def test_episode_only_gets_a_playback(tmp_path, capsys, episode):
    episode(duration=1.2).save(tmp_path / "episode.npz")
    assert main(["view", str(tmp_path), "--no-open"]) == 0
    out = capsys.readouterr().out
    assert (tmp_path / "playback.html").is_file()
    assert (tmp_path / "playback.html").resolve().as_uri() in out
    assert f"wrote {tmp_path / 'playback.html'} (from {tmp_path / 'episode.npz'})" in out


def test_existing_playback_untouched(tmp_path, capsys):
    (tmp_path / "playback.html").write_text("<html>mine</html>")
    assert main(["view", str(tmp_path), "--no-open"]) == 0
    assert (tmp_path / "playback.html").read_text() == "<html>mine</html>"


def test_serves_the_folder_on_localhost(tmp_path):
    (tmp_path / "playback.html").write_text("<html>run</html>")
    server = make_server(tmp_path)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        host, port = server.server_address[:2]
        assert host == "127.0.0.1"
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/playback.html", timeout=5) as r:
            assert r.read() == b"<html>run</html>"
    finally:
        server.shutdown()
        server.server_close()


def test_new_fields_survive_the_episode_file(tmp_path, episode):
    from crowdsim.recording import EpisodeRecord

    rec = episode()
    track = rec.robots["digit_0"]
    track.contacts = np.array([[1.2, 11, 1.0]])
    track.fell, track.fall_time, track.goal_tolerance, track.radius = True, 2.0, 0.4, 0.35
    rec.save(tmp_path / "episode.npz")
    back = EpisodeRecord.load(tmp_path / "episode.npz").robots["digit_0"]
    np.testing.assert_array_equal(back.contacts, track.contacts)
    assert (back.fall_time, back.goal_tolerance, back.radius) == (2.0, 0.4, 0.35)
    assert isinstance(back.fall_time, float)
