"""Reader of the ETH/UCY text format: one observation per line, ``frame id x y``.

Tabs or spaces separate the four fields; blank lines are allowed. Frames advance by
:data:`FRAME_STEP` per 0.4 s. A malformed line, a non-finite value or a missing file raises
:class:`~crowdsim.errors.DataFormatError` naming ``file:line``. :func:`tracks_from_rows` builds
the same :class:`Tracks` from rows in memory (an ``(n, 4)`` array of the file's columns), and
:meth:`Tracks.since` cuts a recording at a frame as if the earlier lines were not in the file.

Example:
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "tiny.txt"
    >>> _ = p.write_text("0 1 0.0 0.0\\n10 1 0.5 0.0\\n")
    >>> tracks = read_tracks(p)
    >>> tracks.n_frames, tracks.ids.tolist()
    (2, [1])
    >>> same = tracks_from_rows(np.array([[0, 1, 0.0, 0.0], [10, 1, 0.5, 0.0]]))
    >>> bool(np.array_equal(same.positions, tracks.positions)), same.since(10).n_frames
    (True, 1)
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from crowdsim.errors import DataFormatError

FRAME_STEP = 10  # dataset frame numbers advance by 10 per 0.4 s (ETH/UCY README)
FRAME_DT = 0.4  # s between dataset frames = Digit's step time


@dataclass(frozen=True)
class Tracks:
    """All pedestrians of one recording on a dense frame grid.

    ``positions[k, j]`` is pedestrian ``ids[j]`` at frame ``frames[k]`` (NaN where absent).
    Frames are the dataset's own numbers; consecutive grid rows are one 0.4 s step apart
    (gaps in a recording become rows where nobody is present).
    """

    source: str
    frames: np.ndarray  # (F,) int64 dataset frame numbers, step FRAME_STEP
    ids: np.ndarray  # (P,) int64 pedestrian ids
    positions: np.ndarray  # (F, P, 2) float64, NaN where absent

    @property
    def n_frames(self) -> int:
        return int(self.frames.shape[0])

    @property
    def present(self) -> np.ndarray:
        """(F, P) bool: pedestrian recorded at that frame."""
        return ~np.isnan(self.positions[..., 0])

    def track(self, ped_id: int) -> tuple[np.ndarray, np.ndarray]:
        """(frames, positions) of one pedestrian's recorded points."""
        j = int(np.flatnonzero(self.ids == ped_id)[0])
        keep = self.present[:, j]
        return self.frames[keep], self.positions[keep, j]

    def since(self, frame: float) -> Tracks:
        """The recording from ``frame`` on, as read from a file without the earlier lines: the
        grid starts at the first frame >= ``frame`` with anyone recorded and keeps only the
        pedestrians recorded there or later (the same floats). Raises ValueError when nobody
        is recorded from ``frame`` on."""
        present = self.present
        rows = np.flatnonzero((self.frames >= frame) & present.any(axis=1))
        if rows.size == 0:
            raise ValueError(f"no observation at or after frame {frame:g}")
        cut = present[rows[0] :]
        cols = np.flatnonzero(cut.any(axis=0))
        positions = self.positions[rows[0] :][:, cols].copy()
        return Tracks(self.source, self.frames[rows[0] :].copy(), self.ids[cols].copy(), positions)


def _parse(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """The file's rows (frame, id, x, y) and the line number of each."""
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise DataFormatError(str(path), None, "file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise DataFormatError(str(path), None, f"cannot read: {exc}") from None
    rows: list[tuple[float, float, float, float]] = []
    numbers: list[int] = []
    for number, line in enumerate(text.splitlines(), start=1):
        fields = line.split()
        if not fields:
            continue
        if len(fields) != 4:
            raise DataFormatError(
                str(path), number, f"expected 4 fields 'frame id x y', found {len(fields)}"
            )
        try:
            values = tuple(float(f) for f in fields)
        except ValueError:
            raise DataFormatError(str(path), number, f"not a number in {line.strip()!r}") from None
        if not all(math.isfinite(v) for v in values):
            raise DataFormatError(str(path), number, f"non-finite value in {line.strip()!r}")
        frame, ped = values[0], values[1]
        if frame != round(frame) or ped != round(ped):
            raise DataFormatError(str(path), number, "frame and id must be whole numbers")
        if round(frame) % FRAME_STEP:
            raise DataFormatError(
                str(path), number, f"frame {frame:g} is not a multiple of {FRAME_STEP}"
            )
        rows.append(values)  # type: ignore[arg-type]
        numbers.append(number)
    if not rows:
        raise DataFormatError(str(path), None, "no observations")
    return np.asarray(rows, dtype=np.float64), np.asarray(numbers, dtype=np.int64)


def read_tracks(path: str | Path) -> Tracks:
    """Read one ETH/UCY-format file into a dense :class:`Tracks` grid."""
    path = Path(path)
    data, numbers = _parse(path)
    return _grid(data, str(path), lambda row: int(numbers[row]))


def tracks_from_rows(rows: np.ndarray, source: str = "tracks") -> Tracks:
    """A :class:`Tracks` grid from rows in memory: ``rows`` is ``(n, 4)``, one observation a
    row, the columns of an ETH/UCY file (frame number, pedestrian id, x, y in metres; frames
    whole multiples of :data:`FRAME_STEP`). The same rows as a file's lines give the same
    grid. A bad row raises :class:`~crowdsim.errors.DataFormatError` naming ``source:row``
    (rows counted from 1)."""
    data = np.asarray(rows, dtype=np.float64)
    if data.ndim != 2 or data.shape[1] != 4 or data.shape[0] == 0:
        raise DataFormatError(source, None, f"expected (n, 4) rows 'frame id x y', got shape "
                                            f"{data.shape}")  # fmt: skip
    checks = (
        (~np.isfinite(data).all(axis=1), "non-finite value"),
        ((data[:, 0] != np.round(data[:, 0])) | (data[:, 1] != np.round(data[:, 1])),
         "frame and id must be whole numbers"),
        (np.round(data[:, 0]) % FRAME_STEP != 0, f"frame is not a multiple of {FRAME_STEP}"),
    )  # fmt: skip
    for bad, problem in checks:
        if bad.any():
            raise DataFormatError(source, int(np.argmax(bad)) + 1, problem)
    return _grid(data, source, lambda row: row + 1)


def _grid(data: np.ndarray, source: str, line_of: Callable[[int], int]) -> Tracks:
    """The dense grid of checked rows; ``line_of(row)`` names a row in errors."""
    frames_raw = np.rint(data[:, 0]).astype(np.int64)
    ids_raw = np.rint(data[:, 1]).astype(np.int64)
    first, last = frames_raw.min(), frames_raw.max()
    _check_extent(source, frames_raw, ids_raw, line_of)
    frames = np.arange(first, last + 1, FRAME_STEP, dtype=np.int64)
    ids, col = np.unique(ids_raw, return_inverse=True)
    row = (frames_raw - first) // FRAME_STEP
    positions = np.full((frames.size, ids.size, 2), np.nan)
    positions[row, col] = data[:, 2:4]
    # Duplicate (frame, id) rows would silently overwrite: reject them.
    if np.unique(row * ids.size + col).size != row.size:
        key = row * ids.size + col
        _, first_idx, counts = np.unique(key, return_index=True, return_counts=True)
        dup = np.sort(np.flatnonzero(np.isin(key, key[first_idx[counts > 1]])))[1]
        raise DataFormatError(source, line_of(int(dup)), "duplicate (frame, id)")
    return Tracks(source=source, frames=frames, ids=ids, positions=positions)


def _check_extent(
    source: str, frames: np.ndarray, ids: np.ndarray, line_of: Callable[[int], int]
) -> None:
    """Refuse a file whose dense grid would be absurd before allocating it.

    The grid has one row per FRAME_STEP between the first and last frame: two lines with
    frames 0 and 1e10 would ask for 1e9 rows (GiBs). ETH/UCY's recordings are at most
    ~15 min with gaps of seconds; a gap over MAX_GAP_FRAMES or a grid over MAX_GRID_CELLS
    is not a recording.
    """
    order = np.argsort(frames, kind="stable")
    gaps = np.diff(frames[order])
    if gaps.size and gaps.max() > MAX_GAP_FRAMES:
        at = int(np.argmax(gaps))
        raise DataFormatError(
            source, line_of(int(order[at + 1])),
            f"frame {int(frames[order[at + 1]])} comes {int(gaps[at])} frames after the previous "
            f"one ({int(frames[order[at]])}); at most {MAX_GAP_FRAMES} frames "
            f"({MAX_GAP_FRAMES // FRAME_STEP * FRAME_DT:g} s) without anyone recorded",
        )  # fmt: skip
    cells = ((int(frames.max()) - int(frames.min())) // FRAME_STEP + 1) * np.unique(ids).size
    if cells > MAX_GRID_CELLS:
        raise DataFormatError(
            source, None,
            f"{cells} frame x pedestrian cells; at most {MAX_GRID_CELLS} (split the file)",
        )  # fmt: skip


MAX_GAP_FRAMES = 10 * 60 * 25  # frame numbers: 10 min at 25 frames per second
MAX_GRID_CELLS = 20_000_000  # frames x pedestrians of the dense grid: 320 MB of positions
