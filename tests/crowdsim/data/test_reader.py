from pathlib import Path

import numpy as np
import pytest

from crowdsim.data import read_tracks
from crowdsim.errors import DataFormatError


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "scene.txt"
    path.write_text(text)
    return path


def test_reads_tabs_spaces_and_blank_lines(tmp_path):
    path = write(tmp_path, "0\t1.0\t1.5\t2.0\n\n10 1.0 2.0 2.0\n  \n10\t2.0\t-1\t0\n")
    tracks = read_tracks(path)
    assert tracks.frames.tolist() == [0, 10]
    assert tracks.ids.tolist() == [1, 2]
    assert np.allclose(tracks.positions[1, 0], [2.0, 2.0])
    assert np.isnan(tracks.positions[0, 1]).all()


def test_gap_becomes_empty_rows(tmp_path):
    tracks = read_tracks(write(tmp_path, "0 1 0 0\n30 1 1 0\n"))
    assert tracks.frames.tolist() == [0, 10, 20, 30]
    assert tracks.present[:, 0].tolist() == [True, False, False, True]


@pytest.mark.parametrize(
    ("text", "line", "needle"),
    [
        ("0 1 0 0\n10 1 0\n", 2, "expected 4 fields"),
        ("0 1 0 0\n\n10 1 x 0\n", 3, "not a number"),
        ("0 1 nan 0\n", 1, "non-finite"),
        ("0 1 inf 0\n", 1, "non-finite"),
        ("5 1 0 0\n", 1, "multiple of 10"),
        ("0 1 0 0\n0 1 1 1\n", 2, "duplicate"),
    ],
)
def test_malformed_lines_name_file_and_line(tmp_path, text, line, needle):
    path = write(tmp_path, text)
    with pytest.raises(DataFormatError) as info:
        read_tracks(path)
    assert info.value.line == line
    assert str(info.value).startswith(f"{path}:{line}:")
    assert needle in str(info.value)


def test_missing_and_empty_file(tmp_path):
    with pytest.raises(DataFormatError, match="file not found"):
        read_tracks(tmp_path / "nope.txt")
    with pytest.raises(DataFormatError, match="no observations"):
        read_tracks(write(tmp_path, "\n\n"))


def test_reads_every_registered_recording(data_dir):
    for path in sorted((data_dir / "all_data").glob("*.txt")):
        tracks = read_tracks(path)
        assert tracks.present.sum() > 1000


def test_frame_gaps_and_grid_sizes_are_bounded_before_allocating(tmp_path):
    from crowdsim.data.reader import MAX_GAP_FRAMES, MAX_GRID_CELLS

    gap = tmp_path / "gap.txt"
    gap.write_text("0 1 0 0\n10 2 0 0\n10000000000 1 1 0\n")
    with pytest.raises(DataFormatError, match=r"gap.txt:3: frame 10000000000 comes"):
        read_tracks(gap)
    ok = tmp_path / "ok.txt"
    ok.write_text(f"0 1 0 0\n{MAX_GAP_FRAMES} 1 1 0\n")
    assert read_tracks(ok).n_frames == MAX_GAP_FRAMES // 10 + 1
    wide = tmp_path / "wide.txt"  # many pedestrians x a long recording, gaps all allowed
    n_ids = MAX_GRID_CELLS // 1000 + 1
    rows = [f"{10 * (k % 1000)} {k} 0 0" for k in range(n_ids)] + [f"9990 {n_ids} 0 0"]
    wide.write_text("\n".join(rows) + "\n")
    with pytest.raises(DataFormatError, match="frame x pedestrian cells"):
        read_tracks(wide)


ROWS = "0 1 0.0 0.0\n0 2 1.0 1.0\n10 1 0.4 0.0\n10 2 1.4 1.0\n20 2 1.8 1.0\n40 3 5.0 5.0\n"


def _same(a, b) -> bool:
    return (np.array_equal(a.frames, b.frames) and np.array_equal(a.ids, b.ids)
            and np.array_equal(a.positions, b.positions, equal_nan=True))  # fmt: skip


def test_rows_in_memory_give_the_grid_of_the_same_lines_in_a_file(tmp_path):
    from crowdsim.data.reader import tracks_from_rows

    rows = np.array([[float(v) for v in ln.split()] for ln in ROWS.splitlines()])
    assert _same(tracks_from_rows(rows), read_tracks(write(tmp_path, ROWS)))
    assert tracks_from_rows(rows, source="mine").source == "mine"


@pytest.mark.parametrize(
    ("rows", "message"),
    [
        ([[0, 1, 0.0, np.nan]], "tracks:1: non-finite value"),
        ([[0, 1, 0, 0], [5, 1, 0, 0]], "tracks:2: frame is not a multiple of 10"),
        ([[0, 1.5, 0, 0]], "tracks:1: frame and id must be whole numbers"),
        ([[0, 1, 0, 0], [10, 1, 0, 0], [0, 1, 1, 1]], "tracks:3: duplicate (frame, id)"),
        ([[0, 1, 0]], "tracks: expected (n, 4) rows 'frame id x y', got shape (1, 3)"),
    ],
)
def test_bad_rows_in_memory_name_the_row(rows, message):
    from crowdsim.data.reader import tracks_from_rows

    with pytest.raises(DataFormatError) as err:
        tracks_from_rows(np.array(rows, float))
    assert str(err.value) == message


def test_since_cuts_as_if_the_earlier_lines_were_not_in_the_file(tmp_path):
    tracks = read_tracks(write(tmp_path, ROWS))
    for frame, kept in ((10, 4), (15, 2), (21, 1), (40, 1)):
        later = "".join(ln + "\n" for ln in ROWS.splitlines() if float(ln.split()[0]) >= frame)
        assert len(later.splitlines()) == kept
        (tmp_path / "later.txt").write_text(later)
        assert _same(tracks.since(frame), read_tracks(tmp_path / "later.txt"))
    with pytest.raises(ValueError, match="no observation at or after frame 50"):
        tracks.since(50)
