"""Training and evaluation windows at 0.4 s (the seed paper's Sec. IV-A set-up).

For ego pedestrian i at frame t with 8 past frames (t-7..t) and 8 future frames (t+1..t+8):
the neighbours within r = 4 m at t with their past 8 frames (missing frames padded with 0 and
masked), the goal G = the ego's last recorded position, all relative to the ego's position at
t; and the ego's current heading from its last observed displacement (used by the STL signals).

The same layout is the robot observation of the environment, so a planner trained on windows
runs unchanged on the robot (:func:`gather_neighbours` is shared by both).

Example:
    >>> import numpy as np
    >>> from crowdsim.data.reader import Tracks
    >>> frames = np.arange(0, 160, 10)
    >>> walk = np.stack([np.arange(16) * 0.4, np.zeros(16)], axis=1)[:, None, :]
    >>> w = build_windows([Tracks("walk", frames, np.array([7]), walk)])
    >>> len(w), w.future[0, -1].round(2).tolist(), float(w.heading[0])
    (1, [3.2, 0.0], 0.0)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np

from crowdsim.data.reader import Tracks

PAST_LEN = 8  # observed frames t-7..t (3.2 s)
FUTURE_LEN = 8  # predicted frames t+1..t+8 (3.2 s)
NEIGHBOUR_RADIUS = 4.0  # m, Digit's sensing radius in the paper
MAX_NEIGHBOURS = 32  # fixed maximum neighbour count (closest kept), masked padding
MIN_DISPLACEMENT = 1e-3  # m: a step shorter than this carries no heading


@dataclass(frozen=True)
class Windows:
    """A batch of planner windows (arrays share the leading batch dimension B)."""

    ego_past: np.ndarray  # (B, 8, 2) ego positions t-7..t relative to ego at t (last = 0)
    neighbours: np.ndarray  # (B, M, 8, 2) neighbour positions t-7..t relative to ego at t
    neighbour_mask: np.ndarray  # (B, M, 8) bool: frame observed
    goal: np.ndarray  # (B, 2) ego's final position relative to ego at t
    heading: np.ndarray  # (B,) ego heading at t (rad, from its last displacement)
    future: np.ndarray  # (B, 8, 2) ground-truth future t+1..t+8 relative to ego at t
    origin: np.ndarray  # (B, 2) ego world position at t
    frame: np.ndarray  # (B,) dataset frame number of t
    ped_id: np.ndarray  # (B,) ego pedestrian id
    source: np.ndarray  # (B,) index into the list of Tracks the batch came from

    def __len__(self) -> int:
        return int(self.goal.shape[0])

    def subset(self, index: np.ndarray | slice) -> Windows:
        return Windows(**{f.name: getattr(self, f.name)[index] for f in fields(self)})

    @staticmethod
    def concat(parts: Sequence[Windows]) -> Windows:
        return Windows(
            **{f.name: np.concatenate([getattr(p, f.name) for p in parts]) for f in fields(Windows)}
        )

    def observation(self) -> dict[str, np.ndarray]:
        """The planner's input (everything but the ground-truth future), float32."""
        return {
            "ego_past": self.ego_past.astype(np.float32),
            "neighbours": self.neighbours.astype(np.float32),
            "neighbour_mask": self.neighbour_mask,
            "goal": self.goal.astype(np.float32),
            "heading": self.heading.astype(np.float32),
        }


def heading_from_past(past: np.ndarray) -> np.ndarray:
    """Heading (rad) from the last displacement longer than 1 mm; 0 if the ego never moved.

    ``past`` is (..., L, 2); the result has shape (...).
    """
    d = np.diff(past, axis=-2)  # (..., L-1, 2)
    moving = np.linalg.norm(d, axis=-1) >= MIN_DISPLACEMENT
    # index of the last moving displacement (or -1): argmax on the reversed axis
    rev = moving[..., ::-1]
    any_moving = rev.any(axis=-1)
    last = d.shape[-2] - 1 - rev.argmax(axis=-1)
    chosen = np.take_along_axis(d, last[..., None, None].repeat(2, axis=-1), axis=-2)[..., 0, :]
    heading = np.arctan2(chosen[..., 1], chosen[..., 0])
    return np.where(any_moving, heading, 0.0)


def gather_neighbours(
    ego_position: np.ndarray,
    others_past: np.ndarray,
    others_mask: np.ndarray,
    radius: float = NEIGHBOUR_RADIUS,
    max_neighbours: int = MAX_NEIGHBOURS,
) -> tuple[np.ndarray, np.ndarray]:
    """Neighbour block of one observation.

    ``others_past`` (N, 8, 2) world positions t-7..t of every other agent present at t (its
    last frame must be observed), ``others_mask`` (N, 8) observed frames. Returns
    (neighbours (M, 8, 2) relative to ``ego_position``, mask (M, 8)), closest first.
    """
    out = np.zeros((max_neighbours, PAST_LEN, 2))
    mask = np.zeros((max_neighbours, PAST_LEN), dtype=bool)
    if others_past.shape[0] == 0:
        return out, mask
    dist = np.linalg.norm(others_past[:, -1] - ego_position, axis=-1)
    near = np.flatnonzero((dist < radius) & others_mask[:, -1])
    near = near[np.argsort(dist[near], kind="stable")][:max_neighbours]
    rel = others_past[near] - ego_position
    m = others_mask[near]
    out[: near.size] = np.where(m[..., None], rel, 0.0)
    mask[: near.size] = m
    return out, mask


def _windows_of(tracks: Tracks, source: int, radius: float, max_neighbours: int) -> Windows:
    pos = tracks.positions
    present = tracks.present
    n_frames, n_peds = present.shape
    span = PAST_LEN + FUTURE_LEN
    empty = _empty(max_neighbours)
    if n_frames < span:
        return empty
    # ego valid at k when present on all of k-7..k+8: a sliding sum over the time axis
    csum = np.concatenate([np.zeros((1, n_peds), int), np.cumsum(present, axis=0)])
    full = (csum[span:] - csum[:-span]) == span  # (F-span+1, P) windows starting at s
    starts, egos = np.nonzero(full)
    if starts.size == 0:
        return empty
    now = starts + PAST_LEN - 1
    # last recorded position of each pedestrian = its goal
    last_idx = n_frames - 1 - present[::-1].argmax(axis=0)
    goal_world = pos[last_idx, np.arange(n_peds)]

    origin = pos[now, egos]
    offsets = np.arange(-PAST_LEN + 1, FUTURE_LEN + 1)
    seq = pos[now[:, None] + offsets[None, :], egos[:, None]] - origin[:, None, :]
    ego_past, future = seq[:, :PAST_LEN], seq[:, PAST_LEN:]

    neighbours = np.zeros((starts.size, max_neighbours, PAST_LEN, 2))
    nmask = np.zeros((starts.size, max_neighbours, PAST_LEN), dtype=bool)
    past_offsets = np.arange(-PAST_LEN + 1, 1)
    for k in np.unique(now):
        rows = np.flatnonzero(now == k)
        frames_idx = k + past_offsets
        valid_frames = frames_idx >= 0
        block = np.full((PAST_LEN, n_peds, 2), np.nan)
        block[valid_frames] = pos[frames_idx[valid_frames]]
        hist = block.transpose(1, 0, 2)  # (P, 8, 2)
        hmask = ~np.isnan(hist[..., 0])
        at_k = np.flatnonzero(present[k])
        for r in rows:
            others = at_k[at_k != egos[r]]
            neighbours[r], nmask[r] = gather_neighbours(
                origin[r], np.nan_to_num(hist[others]), hmask[others], radius, max_neighbours
            )
    return Windows(
        ego_past=ego_past,
        neighbours=neighbours,
        neighbour_mask=nmask,
        goal=goal_world[egos] - origin,
        heading=heading_from_past(ego_past),
        future=future,
        origin=origin,
        frame=tracks.frames[now],
        ped_id=tracks.ids[egos],
        source=np.full(starts.size, source, dtype=np.int64),
    )


def _empty(max_neighbours: int) -> Windows:
    return Windows(
        ego_past=np.zeros((0, PAST_LEN, 2)),
        neighbours=np.zeros((0, max_neighbours, PAST_LEN, 2)),
        neighbour_mask=np.zeros((0, max_neighbours, PAST_LEN), dtype=bool),
        goal=np.zeros((0, 2)),
        heading=np.zeros(0),
        future=np.zeros((0, FUTURE_LEN, 2)),
        origin=np.zeros((0, 2)),
        frame=np.zeros(0, dtype=np.int64),
        ped_id=np.zeros(0, dtype=np.int64),
        source=np.zeros(0, dtype=np.int64),
    )


def build_windows(
    tracks: Sequence[Tracks],
    radius: float = NEIGHBOUR_RADIUS,
    max_neighbours: int = MAX_NEIGHBOURS,
) -> Windows:
    """All windows of the given recordings, in (source, frame, pedestrian) order."""
    parts = [_windows_of(t, i, radius, max_neighbours) for i, t in enumerate(tracks)]
    return Windows.concat(parts) if parts else _empty(max_neighbours)
