import numpy as np
import pytest

from crowdsim.data import build_windows, leave_one_out, read_tracks
from crowdsim.data.reader import Tracks
from crowdsim.data.windows import heading_from_past


def tiny_scene() -> Tracks:
    """Ego 1 walks +x at 1 m/s for 20 frames; 2 stands 3 m to its left from frame 4;
    3 stands 10 m away (outside 4 m); nobody else."""
    n = 20
    frames = np.arange(n) * 10
    pos = np.full((n, 3, 2), np.nan)
    pos[:, 0] = np.stack([np.arange(n) * 0.4, np.zeros(n)], axis=1)
    pos[4:, 1] = [3.0, 3.0]
    pos[:, 2] = [0.0, 10.0]
    return Tracks("tiny", frames, np.array([1, 2, 3]), pos)


def test_window_count_and_known_answers():
    w = build_windows([tiny_scene()])
    ego = w.ped_id == 1
    # ego valid for t = 7 .. 11 (needs t-7 .. t+8 inside 20 frames): 5 windows;
    # ped 3 is present throughout too (5 windows); ped 2 from frame 4: t = 11 only
    assert ego.sum() == 5 and (w.ped_id == 3).sum() == 5 and (w.ped_id == 2).sum() == 1
    first = w.subset(np.flatnonzero(ego)[:1])
    assert first.frame[0] == 70
    np.testing.assert_allclose(first.ego_past[0, :, 0], np.arange(-7, 1) * 0.4)
    np.testing.assert_allclose(first.future[0, :, 0], np.arange(1, 9) * 0.4)
    np.testing.assert_allclose(first.goal[0], [19 * 0.4 - 7 * 0.4, 0.0])
    assert first.heading[0] == pytest.approx(0.0)
    # neighbour 2 at (3 - 2.8, 3) relative; observed for frames 4..7 only -> 4 of 8 frames
    nb, mask = first.neighbours[0], first.neighbour_mask[0]
    assert mask[0].tolist() == [False] * 4 + [True] * 4
    np.testing.assert_allclose(nb[0, -1], [3.0 - 2.8, 3.0])
    assert (nb[0, :4] == 0).all()
    # ped 3 is 10 m away: never a neighbour
    assert not mask[1:].any()


def test_heading_skips_tiny_steps():
    past = np.zeros((8, 2))
    past[:6, 1] = np.linspace(-1.0, 0.0, 6)  # moving +y, then standing still
    past[6:] = past[5]
    assert heading_from_past(past) == pytest.approx(np.pi / 2)
    assert heading_from_past(np.zeros((8, 2))) == 0.0


def test_leave_one_out_never_tests_on_training_files(data_dir):
    split = leave_one_out("univ", data_dir)
    names = {p.name for p in split.train + split.val}
    assert not any("students" in n for n in names)
    assert [p.name for p in split.test] == ["students001.txt", "students003.txt"]
    assert all(p.exists() for p in split.train + split.val + split.test)


def test_zara1_windows(data_dir):
    w = build_windows([read_tracks(p) for p in leave_one_out("zara1", data_dir).test])
    assert len(w) > 2000
    # futures of the tiny sensing radius obey the radius
    last = w.neighbour_mask[:, :, -1]
    assert (np.linalg.norm(w.neighbours[:, :, -1], axis=-1)[last] < 4.0).all()
