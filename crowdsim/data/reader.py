"""Reader of the ETH/UCY text format: one observation per line, ``frame id x y``.

Tabs or spaces separate the four fields; blank lines are allowed. Frames advance by
:data:`FRAME_STEP` per 0.4 s. A malformed line, a non-finite value or a missing file raises
:class:`~crowdsim.errors.DataFormatError` naming ``file:line``.

Example:
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "tiny.txt"
    >>> _ = p.write_text("0 1 0.0 0.0\\n10 1 0.5 0.0\\n")
    >>> tracks = read_tracks(p)
    >>> tracks.n_frames, tracks.ids.tolist()
    (2, [1])
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from crowdsim.errors import DataFormatError

FRAME_STEP = 10  # dataset frame numbers advance by 10 per 0.4 s (ETH/UCY README)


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


def _parse(path: Path) -> np.ndarray:
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise DataFormatError(str(path), None, "file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise DataFormatError(str(path), None, f"cannot read: {exc}") from None
    rows: list[tuple[float, float, float, float]] = []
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
    if not rows:
        raise DataFormatError(str(path), None, "no observations")
    return np.asarray(rows, dtype=np.float64)


def read_tracks(path: str | Path) -> Tracks:
    """Read one ETH/UCY-format file into a dense :class:`Tracks` grid."""
    path = Path(path)
    data = _parse(path)
    frames_raw = np.rint(data[:, 0]).astype(np.int64)
    ids_raw = np.rint(data[:, 1]).astype(np.int64)
    first, last = frames_raw.min(), frames_raw.max()
    _check_extent(path, frames_raw, ids_raw)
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
        raise DataFormatError(str(path), _line_of_row(path, dup), "duplicate (frame, id)")
    return Tracks(source=str(path), frames=frames, ids=ids, positions=positions)


def _check_extent(path: Path, frames: np.ndarray, ids: np.ndarray) -> None:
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
            str(path), _line_of_row(path, int(order[at + 1])),
            f"frame {int(frames[order[at + 1]])} comes {int(gaps[at])} frames after the previous "
            f"one ({int(frames[order[at]])}); at most {MAX_GAP_FRAMES} frames "
            f"({MAX_GAP_FRAMES // FRAME_STEP * 0.4:g} s) without anyone recorded",
        )  # fmt: skip
    cells = ((int(frames.max()) - int(frames.min())) // FRAME_STEP + 1) * np.unique(ids).size
    if cells > MAX_GRID_CELLS:
        raise DataFormatError(
            str(path), None,
            f"{cells} frame x pedestrian cells; at most {MAX_GRID_CELLS} (split the file)",
        )  # fmt: skip


MAX_GAP_FRAMES = 10 * 60 * 25  # frame numbers: 10 min at 25 frames per second
MAX_GRID_CELLS = 20_000_000  # frames x pedestrians of the dense grid: 320 MB of positions


def _line_of_row(path: Path, data_row: int) -> int:
    seen = -1
    for number, line in enumerate(path.read_text().splitlines(), start=1):
        if line.split():
            seen += 1
            if seen == data_row:
                return number
    return 0
