"""What one episode leaves behind: every agent's trajectory, commands, footsteps, plans.

The runner fills an :class:`EpisodeRecord`; ``episode.npz`` stores it; the Meshcat playback
(crowdsim/render) and the plots read it back. Arrays are plain numpy so ``np.load`` with
``allow_pickle=False`` reads every file (nothing executable is ever loaded).

Example:
    >>> import numpy as np, tempfile, pathlib
    >>> rec = EpisodeRecord.empty(dt=0.4, n_steps=3, ped_ids=[4, 9], robot_ids=["digit_0"])
    >>> rec.ped_positions[:] = 1.0
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "episode.npz"
    >>> rec.save(path)
    >>> EpisodeRecord.load(path).ped_positions.shape
    (4, 2, 2)
"""

from __future__ import annotations

import mmap
import zipfile
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from robot.limits import PEDESTRIAN_RADIUS, ROBOT_RADIUS

CHUNK_BYTES = 4 * 2**20  # whole-record passes read at most this much at a time

# Pedestrian kinds (codes in ``ped_kind``): colours in the playback follow them.
PED_REPLAY = 0
PED_REACTIVE = 1
PED_AGENT = 2  # a pedestrian exposed as a learning agent
PED_KIND_NAMES = {PED_REPLAY: "replay", PED_REACTIVE: "reactive", PED_AGENT: "agent"}


def ped_kinds(world: Any, replayed: bool) -> np.ndarray:
    """(n,) int8 kind of each pedestrian of ``world`` now: reactive in a scene without a
    recording; in a replay (``replayed``) replayed, unless the model's ``is_reactive`` (mixed
    models) says it walks reactively now."""
    n = world.crowd.n
    if not replayed:
        return np.full(n, PED_REACTIVE, np.int8)
    kinds = np.full(n, PED_REPLAY, np.int8)
    reactive = getattr(world.model, "is_reactive", None)
    if reactive is not None and np.shape(reactive) == (n,):
        kinds[np.asarray(reactive, bool)] = PED_REACTIVE
    return kinds


@dataclass
class RobotTrack:
    """One robot's record; T = n_steps + 1 env frames (the reset frame included)."""

    com: np.ndarray  # (T, 2) CoM (or pelvis) ground position at env frames
    heading: np.ndarray  # (T,)
    goal: np.ndarray  # (2,)
    planner_path: np.ndarray  # (T, 8, 2) planner path in world frame (NaN where none)
    mpc_footsteps: np.ndarray  # (T, N, 2) MPC-planned CoM/footstep positions (NaN where none)
    commands: np.ndarray  # (T, 2) commanded (v_sag, dth) for the next step
    footsteps: np.ndarray  # (F, 3) executed touchdowns [time, x, y]
    fell: bool = False
    fall_time: float = float("nan")  # s, NaN if it did not fall
    goal_tolerance: float = 0.5  # m: the goal counts as reached within this distance
    radius: float = ROBOT_RADIUS  # m, the footprint disc (clearances are surface to surface)
    contacts: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    # (C, 3) contact onsets [time, ped_id (-1: a wall or obstacle, -2: another robot), robot
    # at fault (1) or not (0)]
    ground_truth: np.ndarray | None = None  # (T, 2) substituted pedestrian's GT (NaN absent)
    # Dense MuJoCo states for smooth playback (MuJoCo backend only)
    qpos_times: np.ndarray | None = None  # (Q,)
    qpos: np.ndarray | None = None  # (Q, nq)


@dataclass
class EpisodeRecord:
    """A whole episode. Frame k is at time ``times[k]``; pedestrians absent are NaN."""

    dt: float
    times: np.ndarray  # (T,)
    ped_ids: np.ndarray  # (P,) int
    ped_kind: np.ndarray  # (T, P) int8 kind per frame (mixed models switch kind)
    ped_positions: np.ndarray  # (T, P, 2) NaN where absent
    ped_radius: np.ndarray  # (P,)
    obstacles: np.ndarray  # (S, 2, 2) wall segments [[x0, y0], [x1, y1]]
    robots: dict[str, RobotTrack] = field(default_factory=dict)
    model_xml: str = ""  # MJCF text of the robot model (for rendering its geoms)
    meta: dict[str, str] = field(default_factory=dict)

    @staticmethod
    def empty(
        dt: float, n_steps: int, ped_ids: Sequence[int], robot_ids: Sequence[str]
    ) -> EpisodeRecord:
        t = n_steps + 1
        p = len(ped_ids)
        nan = np.nan
        robots = {
            rid: RobotTrack(
                com=np.full((t, 2), nan),
                heading=np.full(t, nan),
                goal=np.full(2, nan),
                planner_path=np.full((t, 8, 2), nan),
                mpc_footsteps=np.full((t, 8, 2), nan),
                commands=np.full((t, 2), nan),
                footsteps=np.zeros((0, 3)),
            )
            for rid in robot_ids
        }
        return EpisodeRecord(
            dt=dt,
            times=np.arange(t) * dt,
            ped_ids=np.asarray(ped_ids, dtype=np.int64),
            ped_kind=np.zeros((t, p), dtype=np.int8),
            ped_positions=np.full((t, p, 2), nan),
            ped_radius=np.full(p, PEDESTRIAN_RADIUS),
            obstacles=np.zeros((0, 2, 2)),
            robots=robots,
        )

    @property
    def n_frames(self) -> int:
        return int(self.times.shape[0])

    def save(self, path: str | Path) -> None:
        """Write ``episode.npz`` (compressed, pickle-free)."""
        arrays: dict[str, np.ndarray] = {
            "dt": np.asarray(self.dt),
            "times": self.times,
            "ped_ids": self.ped_ids,
            "ped_kind": self.ped_kind,
            "ped_positions": self.ped_positions,
            "ped_radius": self.ped_radius,
            "obstacles": self.obstacles,
            "model_xml": np.asarray(self.model_xml),
            "meta_keys": np.asarray(list(self.meta.keys()), dtype=str),
            "meta_values": np.asarray(list(self.meta.values()), dtype=str),
            "robot_ids": np.asarray(list(self.robots.keys()), dtype=str),
        }
        for rid, track in self.robots.items():
            for name, value in vars(track).items():
                if value is None:
                    continue
                arrays[f"robot/{rid}/{name}"] = value if isinstance(value, np.ndarray) else (
                    np.asarray(value))
        save_npz(path, arrays)

    @staticmethod
    def load(path: str | Path) -> EpisodeRecord:
        with np.load(path, allow_pickle=False) as data:
            robots = {}
            for rid in data["robot_ids"].tolist():
                prefix = f"robot/{rid}/"
                values = {k[len(prefix) :]: data[k] for k in data.files if k.startswith(prefix)}
                values["fell"] = bool(values.get("fell", False))
                # 0-d arrays; files written before these fields have none
                for name in ("fall_time", "goal_tolerance", "radius"):
                    if name in values:
                        values[name] = float(values[name])
                robots[rid] = RobotTrack(**values)
            return EpisodeRecord(
                dt=float(data["dt"]),
                times=data["times"],
                ped_ids=data["ped_ids"],
                ped_kind=data["ped_kind"],
                ped_positions=data["ped_positions"],
                ped_radius=data["ped_radius"],
                obstacles=data["obstacles"],
                robots=robots,
                model_xml=str(data["model_xml"]),
                meta=dict(
                    zip(data["meta_keys"].tolist(), data["meta_values"].tolist(), strict=True)
                ),
            )


def _is_file_backed(array: np.ndarray) -> bool:
    """A memory map of a whole file region from its start (or a prefix of one): a slice
    that starts later keeps its parent's ``offset``, so the address is checked too."""
    if not (isinstance(array, np.memmap) and array.filename and array._mmap is not None):
        return False
    if not array.flags.c_contiguous:
        return False
    start = np.frombuffer(array._mmap, np.uint8).ctypes.data
    return array.ctypes.data == start + array.offset % mmap.ALLOCATIONGRANULARITY


def frame_chunks(
    array: np.ndarray, max_bytes: int = CHUNK_BYTES
) -> Iterator[tuple[int, np.ndarray]]:
    """(first frame, frames) pieces of a per-frame array, each at most ``max_bytes``.

    A file-backed array (a streamed record's, :mod:`crowdsim.episode_stream`) is read with
    plain file reads, which leave the process's resident memory as it was (mapped pages that
    were touched would stay resident until the mapping goes).
    """
    n = int(array.shape[0])
    row = max(1, int(np.prod(array.shape[1:], dtype=np.int64)) * array.itemsize)
    rows = max(1, max_bytes // row)
    for start in range(0, n, rows):
        yield start, frames(array, start, min(n, start + rows))


def frames(array: np.ndarray, start: int, stop: int) -> np.ndarray:
    """``array[start:stop]`` in memory (file-backed arrays read as :func:`frame_chunks`)."""
    if not _is_file_backed(array):
        return np.asarray(array[start:stop])
    start, stop = max(0, start), min(int(array.shape[0]), stop)
    row = int(np.prod(array.shape[1:], dtype=np.int64))
    offset = array.offset + start * row * array.itemsize
    data = np.fromfile(array.filename, array.dtype, count=(stop - start) * row, offset=offset)
    return data.reshape((stop - start,) + array.shape[1:])


def take_frames(array: np.ndarray, index: np.ndarray) -> np.ndarray:
    """``array[index]`` in memory for sorted frame indices (a long record's thinned frames).

    A file-backed array is read piece by piece with plain file reads: indexing the map would
    fault in whole runs of pages around each frame taken (the kernel maps and reads ahead
    around a fault), which for 1 frame in 20 of a 9000 s record made its whole 180 MB resident.
    """
    index = np.asarray(index, dtype=np.int64)
    if not _is_file_backed(array):
        return np.asarray(array[index])
    out = np.empty((index.shape[0],) + array.shape[1:], array.dtype)
    done = 0
    for start, chunk in frame_chunks(array):
        stop = int(np.searchsorted(index, start + chunk.shape[0]))
        out[done:stop] = chunk[index[done:stop] - start]
        done = stop
    return out


def save_npz(path: str | Path, arrays: dict[str, np.ndarray]) -> None:
    """``np.savez_compressed`` (same file, same arrays), copying file-backed arrays in chunks."""
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED, allowZip64=True) as zf:
        for name, value in arrays.items():
            value = value if isinstance(value, np.ndarray) else np.asarray(value)
            with zf.open(name + ".npy", "w", force_zip64=True) as out:
                if not _is_file_backed(value):
                    np.lib.format.write_array(out, np.asanyarray(value), allow_pickle=False)
                    continue
                header = {"descr": np.lib.format.dtype_to_descr(value.dtype),
                          "fortran_order": False, "shape": value.shape}  # fmt: skip
                np.lib.format.write_array_header_1_0(out, header)
                for _, chunk in frame_chunks(value):
                    out.write(np.ascontiguousarray(chunk).tobytes())
