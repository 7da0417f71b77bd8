"""The streamed episode record: frames counted from what was written, in memory and on disk."""

import numpy as np
import pytest

from crowdsim.episode_stream import EpisodeWriter
from crowdsim.recording import take_frames


@pytest.mark.parametrize("on_disk", [False, True])
@pytest.mark.parametrize("n_peds", [0, 2])
def test_every_committed_frame_is_in_the_record(tmp_path, on_disk: bool, n_peds: int) -> None:
    """A scene without people streams empty pedestrian frames: they must not hide the robot's."""
    folder = tmp_path / "stream" if on_disk else None
    w = EpisodeWriter(0.4, ped_ids=list(range(n_peds)), robot_ids=["digit_0"], folder=folder)
    for k in range(5):
        w.frame.ped_positions[:] = k
        w.robot("digit_0").com[:] = (k, -k)
        w.commit()
    rec = w.record()
    assert rec.n_frames == 5
    assert rec.ped_positions.shape == (5, n_peds, 2)
    np.testing.assert_array_equal(rec.robots["digit_0"].com[:, 0], np.arange(5.0))
    np.testing.assert_array_equal(rec.times, np.arange(5) * 0.4)


@pytest.mark.parametrize("on_disk", [False, True])
def test_series_at_their_own_rate_do_not_count_as_frames(tmp_path, on_disk: bool) -> None:
    """A MuJoCo robot's playback states come 20 a step: they are rows of their own."""
    folder = tmp_path / "stream" if on_disk else None
    series = {"robot/digit_0/qpos_times": (), "robot/digit_0/qpos": (3,)}
    w = EpisodeWriter(0.4, ped_ids=[1], robot_ids=["digit_0"], folder=folder, series=series)
    w.append("robot/digit_0/qpos_times", [0.0])
    w.append("robot/digit_0/qpos", np.zeros((1, 3)))
    for k in range(4):
        w.robot("digit_0").com[:] = (k, 0.0)
        w.commit()
        t = 0.4 * k + 0.02 * np.arange(1, 21)
        w.append("robot/digit_0/qpos_times", t)
        w.append("robot/digit_0/qpos", np.stack([t, 2 * t, 3 * t], axis=1))
    rec = w.record()
    track = rec.robots["digit_0"]
    assert rec.n_frames == 4
    assert track.qpos_times.shape == (81,) and track.qpos.shape == (81, 3)
    np.testing.assert_array_equal(track.qpos[:, 2], 3 * track.qpos_times)


def test_take_frames_reads_a_streamed_array_as_indexing_would(tmp_path) -> None:
    w = EpisodeWriter(0.4, ped_ids=list(range(300)), robot_ids=[], folder=tmp_path / "s")
    rng = np.random.default_rng(0)
    for _ in range(1000):
        w.frame.ped_positions[:] = rng.normal(size=(300, 2))
        w.commit()
    rec = w.record()
    keep = np.r_[np.arange(0, 1000, 7), 999]
    expected = np.asarray(rec.ped_positions)[keep]
    got = take_frames(rec.ped_positions, keep)  # 4 MB pieces: 873 frames each
    assert not isinstance(got, np.memmap)
    np.testing.assert_array_equal(got, expected)
    np.testing.assert_array_equal(take_frames(expected, [0, 3]), expected[[0, 3]])


def test_a_live_record_mirrors_the_streamed_frames_and_stops_at_its_end(tmp_path) -> None:
    """copy_positions_to / copy_step_to: the live view's in-memory record (the runner's and
    the env recorder's) holds what the stream holds, row by row, and ignores rows past it."""
    from crowdsim.recording import EpisodeRecord

    w = EpisodeWriter(0.4, ped_ids=[3, 4], robot_ids=["digit_0"], folder=tmp_path / "s")
    live = EpisodeRecord.empty(0.4, 2, [3, 4], ["digit_0"])  # 3 frames
    for k in range(4):
        w.frame.ped_positions[:] = [[k, 0.0], [0.0, k]]
        part = w.robot("digit_0")
        part.com[:], part.heading[()] = (k, 1.0), 0.1 * k
        part.planner_path[:] = k
        part.commands[:] = (0.5, -0.1 * k)
        w.copy_positions_to(live, k)
        w.copy_step_to(live, k)
        w.commit()
    rec = w.record()
    assert rec.n_frames == 4 and live.n_frames == 3
    for key in ("com", "heading", "planner_path", "commands", "mpc_footsteps"):
        streamed = getattr(rec.robots["digit_0"], key)[:3]
        assert np.array_equal(getattr(live.robots["digit_0"], key), streamed, equal_nan=True)
    assert np.array_equal(live.ped_positions, rec.ped_positions[:3])
    w.copy_positions_to(None, 0)  # no live view: nothing to do
