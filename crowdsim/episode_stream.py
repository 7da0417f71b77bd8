"""The episode record written as the run goes: append-only, one frame at a time.

:class:`EpisodeWriter` holds the frame being filled (pedestrians; every robot's CoM, heading,
commanded path, MPC plan and commands) and :meth:`EpisodeWriter.commit` appends it to one raw
file per array in a folder (``header.json`` says each file's dtype and frame shape), or to
memory when there is no folder. Nothing is allocated for frames not reached: memory does not
grow with the episode's duration, only the files do. The frames of a stream are the fewest any
of its files holds, so a run stopped at any moment leaves whole frames only;
:meth:`EpisodeWriter.record` gives them as an :class:`~crowdsim.recording.EpisodeRecord` whose
per-frame arrays map the files (read on use, passes over them in
:func:`crowdsim.recording.frame_chunks` pieces), and ``record.save`` copies them into
``episode.npz`` in pieces too.

Series that do not follow the env frames (a MuJoCo robot's playback states, at their own
rate) are appended with :meth:`EpisodeWriter.append` to files of their own, which the frame
count ignores.

Example:
    >>> import tempfile, pathlib
    >>> w = EpisodeWriter(0.4, ped_ids=[7], robot_ids=["digit_0"],
    ...                   folder=pathlib.Path(tempfile.mkdtemp()) / "stream")
    >>> for k in range(3):
    ...     w.frame.ped_positions[0] = (k, 0.0)
    ...     w.robot("digit_0").com[:] = (0.0, k)
    ...     w.commit()
    >>> rec = w.record()
    >>> rec.n_frames, rec.ped_positions[2, 0].tolist(), rec.robots["digit_0"].com[1].tolist()
    (3, [2.0, 0.0], [0.0, 1.0])
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO

import numpy as np

from crowdsim.recording import EpisodeRecord, RobotTrack
from robot.limits import PEDESTRIAN_RADIUS

PLAN_LEN = 8  # planner path / MPC plan points kept per frame (the record's layout)
ROBOT_FIELDS: dict[str, tuple[int, ...]] = {  # per-frame robot arrays (float64)
    "com": (2,),
    "heading": (),
    "planner_path": (PLAN_LEN, 2),
    "mpc_footsteps": (PLAN_LEN, 2),
    "commands": (2,),
}
_BUFFER = 1 << 20  # bytes buffered per file before a write
FLUSH_EVERY = 64  # frames: the files are whole frames this often (a SIGKILL loses fewer)


@dataclass
class RobotFrame:
    """One robot's part of the frame being filled (NaN until set)."""

    com: np.ndarray
    heading: np.ndarray  # 0-d: set with ``heading[()] = value``
    planner_path: np.ndarray
    mpc_footsteps: np.ndarray
    commands: np.ndarray


@dataclass
class Frame:
    """The frame being filled: pedestrians (NaN absent) and each robot's part."""

    ped_positions: np.ndarray  # (P, 2)
    ped_kind: np.ndarray  # (P,) int8
    robots: dict[str, RobotFrame]


class _Sink:
    """Where one array's frames go: an append-only file, or memory."""

    def __init__(self, path: Path | None) -> None:
        self.path = path
        self.file: IO[bytes] | None = open(path, "ab", buffering=_BUFFER) if path else None
        self.memory = bytearray() if path is None else None
        self.size = 0

    def write(self, data: bytes) -> None:
        if self.file is not None:
            self.file.write(data)
        else:
            self.memory.extend(data)
        self.size += len(data)

    def flush(self) -> None:
        if self.file is not None:
            self.file.flush()

    def close(self) -> None:
        if self.file is not None:
            self.file.close()
            self.file = None


class EpisodeWriter:
    """An episode record written frame by frame (see the module docstring).

    ``folder`` (created) gets the stream's files; without one the frames stay in memory.
    ``series`` maps a robot's :class:`~crowdsim.recording.RobotTrack` field written at its own
    rate (``"robot/ID/qpos"``) to its row shape (float64), filled by :meth:`append`.
    """

    def __init__(
        self,
        dt: float,
        ped_ids: Sequence[int],
        robot_ids: Sequence[str],
        folder: Path | None = None,
        series: dict[str, tuple[int, ...]] | None = None,
    ) -> None:
        self.dt = float(dt)
        self.ped_ids = np.asarray(ped_ids, dtype=np.int64)
        self.robot_ids = list(robot_ids)
        self.folder = Path(folder) if folder is not None else None
        p = self.ped_ids.shape[0]
        self.layout: dict[str, tuple[np.dtype, tuple[int, ...]]] = {
            "ped_positions": (np.dtype(np.float64), (p, 2)),
            "ped_kind": (np.dtype(np.int8), (p,)),
        }
        for rid in self.robot_ids:
            for name, shape in ROBOT_FIELDS.items():
                self.layout[f"robot/{rid}/{name}"] = (np.dtype(np.float64), shape)
        self.series: dict[str, tuple[int, ...]] = {k: tuple(v) for k, v in (series or {}).items()}
        if self.folder is not None:
            self.folder.mkdir(parents=True, exist_ok=True)
            files = {
                self._file_name(k): {"dtype": d.str, "frame_shape": list(s)}
                for k, (d, s) in self.layout.items()
            }
            for k, shape in self.series.items():  # rows at their own rate, not frames
                files[self._file_name(k)] = {"dtype": "<f8", "row_shape": list(shape)}
            header = {
                "dt": self.dt,
                "ped_ids": self.ped_ids.tolist(),
                "robot_ids": self.robot_ids,
                "files": files,
            }
            (self.folder / "header.json").write_text(json.dumps(header, indent=1) + "\n")
        self._sinks = {
            key: _Sink(self.folder / self._file_name(key) if self.folder else None)
            for key in [*self.layout, *self.series]
        }
        self.frame = Frame(
            ped_positions=np.full((p, 2), np.nan),
            ped_kind=np.zeros(p, np.int8),
            robots={
                rid: RobotFrame(**{n: np.full(s, np.nan) for n, s in ROBOT_FIELDS.items()})
                for rid in self.robot_ids
            },
        )
        self.committed = 0
        self._closed = False

    @staticmethod
    def _file_name(key: str) -> str:
        return key.replace("/", ".") + ".bin"

    def robot(self, rid: str) -> RobotFrame:
        """Robot ``rid``'s part of the frame being filled."""
        return self.frame.robots[rid]

    def copy_positions_to(self, record: EpisodeRecord | None, row: int) -> None:
        """Copy the frame's positions (pedestrians and their kinds, the robots' CoM and
        heading) into row ``row`` of an in-memory ``record`` (a live view's); nothing when
        there is no record or the row is past its end."""
        if record is None or row >= record.n_frames:
            return
        record.ped_positions[row] = self.frame.ped_positions
        record.ped_kind[row] = self.frame.ped_kind
        for rid, track in record.robots.items():
            part = self.robot(rid)
            track.com[row], track.heading[row] = part.com, part.heading

    def copy_step_to(self, record: EpisodeRecord | None, row: int) -> None:
        """Copy the frame's step (the robots' planner path, MPC plan and commands) into row
        ``row`` of an in-memory ``record``, as :meth:`copy_positions_to`."""
        if record is None or row >= record.n_frames:
            return
        for rid, track in record.robots.items():
            part = self.robot(rid)
            track.planner_path[row] = part.planner_path
            track.mpc_footsteps[row] = part.mpc_footsteps
            track.commands[row] = part.commands

    def _arrays(self) -> dict[str, np.ndarray]:
        out = {"ped_positions": self.frame.ped_positions, "ped_kind": self.frame.ped_kind}
        for rid, part in self.frame.robots.items():
            for name in ROBOT_FIELDS:
                out[f"robot/{rid}/{name}"] = getattr(part, name)
        return out

    def commit(self) -> None:
        """Append the frame being filled and start the next one (all NaN again)."""
        if self._closed:
            raise RuntimeError("EpisodeWriter.commit after record()")
        arrays = self._arrays()
        data = {key: np.ascontiguousarray(a, self.layout[key][0]).tobytes() for key, a in
                arrays.items()}  # fmt: skip
        for key, chunk in data.items():
            self._sinks[key].write(chunk)
        for key, a in arrays.items():
            a[...] = 0 if key == "ped_kind" else np.nan
        self.committed += 1
        if self.committed % FLUSH_EVERY == 0:
            for sink in self._sinks.values():
                sink.flush()

    def append(self, key: str, rows: np.ndarray) -> None:
        """Append rows (each of the shape given in ``series``) to series ``key``."""
        rows = np.ascontiguousarray(rows, np.float64).reshape((-1, *self.series[key]))
        self._sinks[key].write(rows.tobytes())

    def frames(self) -> int:
        """Whole frames written (the fewest any array holds; an array with empty frames, such
        as the positions of a scene without people, holds no bytes and does not count)."""
        counts = []
        for key, (dtype, shape) in self.layout.items():
            row = int(np.prod(shape, dtype=np.int64)) * dtype.itemsize
            if row > 0:
                counts.append(self._sinks[key].size // row)
        return min(counts) if counts else self.committed

    def record(self) -> EpisodeRecord:
        """The frames written, as a record (per-frame arrays map the files); closes the writer.

        Static parts (radii, obstacles, goals, footsteps, contacts, meta...) are for the
        caller to set on the record, as on :meth:`EpisodeRecord.empty`'s.
        """
        for sink in self._sinks.values():
            sink.close()
        self._closed = True
        n = self.frames()
        arrays = {key: self._read(key, n) for key in self.layout}
        robots = {
            rid: RobotTrack(
                goal=np.full(2, np.nan),
                footsteps=np.zeros((0, 3)),
                **{name: arrays[f"robot/{rid}/{name}"] for name in ROBOT_FIELDS},
            )
            for rid in self.robot_ids
        }
        for key, shape in self.series.items():
            _, rid, name = key.split("/")
            row = int(np.prod(shape, dtype=np.int64)) * 8
            rows = self._sinks[key].size // row if row else 0
            setattr(robots[rid], name, self._read(key, rows, (np.dtype(np.float64), shape)))
        p = self.ped_ids.shape[0]
        return EpisodeRecord(
            dt=self.dt,
            times=np.arange(n) * self.dt,  # as EpisodeRecord.empty's
            ped_ids=self.ped_ids.copy(),
            ped_kind=arrays["ped_kind"],
            ped_positions=arrays["ped_positions"],
            ped_radius=np.full(p, PEDESTRIAN_RADIUS),
            obstacles=np.zeros((0, 2, 2)),
            robots=robots,
        )

    def _read(self, key: str, n: int, layout: tuple | None = None) -> np.ndarray:
        dtype, shape = layout or self.layout[key]
        sink = self._sinks[key]
        count = n * int(np.prod(shape, dtype=np.int64))
        if n == 0 or count == 0:
            return np.zeros((n, *shape), dtype)
        if sink.path is None:
            return np.frombuffer(sink.memory, dtype, count=count).reshape((n, *shape))
        return np.memmap(sink.path, dtype, mode="r", shape=(n, *shape))

    def discard(self) -> None:
        """Delete the stream's folder (a record already taken keeps its mapped data)."""
        for sink in self._sinks.values():
            sink.close()
        if self.folder is not None:
            shutil.rmtree(self.folder, ignore_errors=True)
