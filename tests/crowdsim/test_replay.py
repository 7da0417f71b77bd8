"""Replay: exact at frame times, interpolated between, appear/disappear at track ends."""

from __future__ import annotations

import numpy as np

from crowdsim.data.reader import Tracks, read_tracks
from crowdsim.pedestrians import ReplayModel
from crowdsim.pedestrians.base import Clock
from crowdsim.world import World


def toy_tracks() -> Tracks:
    pos = np.full((5, 2, 2), np.nan)
    pos[:, 0] = [[0.0, 0.0], [0.4, 0.0], [0.8, 0.1], [1.2, 0.1], [1.6, 0.3]]
    pos[2:4, 1] = [[5.0, 5.0], [5.0, 4.6]]  # id 9 appears at row 2, leaves after row 3
    return Tracks("toy", np.arange(5) * 10, np.array([3, 9]), pos)


def test_interpolation_and_presence() -> None:
    replay = ReplayModel(toy_tracks())
    crowd = replay.initial_crowd()
    assert crowd.active.tolist() == [True, False]
    replay.sync(crowd, Clock(4, 0.05, 8))  # half-way between rows 0 and 1
    np.testing.assert_allclose(crowd.position[0], [0.2, 0.0])
    replay.sync(crowd, Clock(16, 0.05, 8))  # row 2: id 9 appears
    assert crowd.active.tolist() == [True, True]
    assert crowd.position[1].tolist() == [5.0, 5.0]
    replay.sync(crowd, Clock(24, 0.05, 8))  # row 3: id 9's last frame, still present
    assert crowd.active.tolist() == [True, True]
    replay.sync(crowd, Clock(25, 0.05, 8))  # past it: gone
    assert crowd.active.tolist() == [True, False]


def test_gaps_inside_a_track_are_bridged() -> None:
    pos = np.full((3, 1, 2), np.nan)
    pos[0, 0], pos[2, 0] = [0.0, 0.0], [2.0, 0.0]
    replay = ReplayModel(Tracks("gap", np.array([0, 10, 20]), np.array([1]), pos))
    crowd = replay.initial_crowd()
    replay.sync(crowd, Clock(8, 0.05, 8))
    assert crowd.active[0] and crowd.position[0].tolist() == [1.0, 0.0]


def _world_matches_data(tracks: Tracks, start_row: int, steps: int) -> int:
    replay = ReplayModel(tracks, start_row=start_row)
    world = World(replay.initial_crowd(), replay, n_robots=0)
    world.reset(np.random.default_rng(0))
    checked = 0
    for k in range(steps + 1):
        row = start_row + k
        present = tracks.present[row]
        active = world.crowd.active
        # presence follows the track ends (rows inside gaps are bridged, so present implies active)
        assert (active[present]).all()
        np.testing.assert_array_equal(world.crowd.position[present], tracks.positions[row, present])
        checked += int(present.sum())
        if k < steps:
            world.step()
    return checked


def test_world_positions_equal_the_toy_data_at_frame_times() -> None:
    assert _world_matches_data(toy_tracks(), 0, 4) == 7


def test_world_positions_equal_zara1_at_frame_times(data_dir) -> None:
    tracks = read_tracks(data_dir / "all_data" / "crowds_zara01.txt")
    checked = _world_matches_data(tracks, 100, 25)
    assert checked > 100  # many pedestrian-frames compared, bit for bit
