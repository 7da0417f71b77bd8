"""The result store of a sweep: one row per episode in ``DIR/episodes.parquet``.

Parquet files cannot be appended to, so every finished row first goes to an append-only
journal (``DIR/episodes.journal.jsonl``, one JSON object per line, flushed and fsynced per
row); :meth:`ResultStore.flush` rewrites ``episodes.parquet`` from all rows atomically (a
temporary file, then ``os.replace``) and empties the journal. A sweep killed at any moment
therefore loses at most the episodes that were running: on reopening, rows are read from the
table plus the journal (a torn last journal line is ignored), deduplicated by ``task_id``.
Without pyarrow the table is ``DIR/episodes.csv`` (floats written with ``repr``, so they read
back bitwise). A lock file keeps two sweeps from writing one folder at the same time.

Example:
    >>> import tempfile
    >>> d = tempfile.mkdtemp()
    >>> with ResultStore(d) as store:
    ...     store.append({"task_id": "a1", "status": "ok", "digit_0.success": True})
    >>> [row["task_id"] for row in read_rows(d)]
    ['a1']
"""

from __future__ import annotations

import csv
import json
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, Literal

from crowdsim.errors import UserError

TABLE = "episodes"
JOURNAL = "episodes.journal.jsonl"
LOCK = ".sweep.lock"
# Columns every row has, first in the table; metric columns follow, then nothing else.
META_COLUMNS = (
    "task_id",
    "scenario",
    "scenario_file",
    "seed",
    "backend",
    "overrides",
    "status",
    "error",
    "episode_wall_s",
    "episode_cpu_s",
)
LABEL_COLUMNS = frozenset({"scenario", "scenario_file", "overrides"})
OVERRIDE_PREFIX = "set."  # one column per --set key, holding the value text
STRING_COLUMNS = frozenset(
    {"task_id", "scenario", "scenario_file", "backend", "overrides", "status", "error"}
)

# Metrics that measure the machine, not the episode: they differ between two runs of the same
# task (compare rows without them; the summary still reports them).
TIMING_METRICS = (
    "wall_time",
    "real_time_factor",
    "planner_ms",
    "mpc_ms",
    "episode_wall_s",
    "episode_cpu_s",
)

Format = Literal["parquet", "csv"]


def is_timing(column: str) -> bool:
    """True for a wall-clock column (``episode_wall_s``, ``digit_0.mpc_ms``, ...)."""
    return column.rsplit(".", 1)[-1] in TIMING_METRICS


def have_pyarrow() -> bool:
    try:
        import pyarrow  # noqa: F401
        import pyarrow.parquet  # noqa: F401
    except ImportError:
        return False
    return True


def metric_columns(columns: Iterable[str]) -> list[str]:
    """The metric columns among ``columns`` (not meta, not an override column)."""
    return [c for c in columns if c not in META_COLUMNS and not c.startswith(OVERRIDE_PREFIX)]


def _plain(value: Any) -> Any:
    """numpy scalars -> Python scalars (rows hold only None, bool, int, float, str)."""
    if hasattr(value, "item") and not isinstance(value, (str, bytes)):
        return value.item()
    return value


class ResultStore:
    """Rows of finished episodes in ``out_dir`` (see the module docstring).

    ``fmt`` is chosen once per folder: an existing table decides; else parquet when pyarrow
    is importable, else CSV. Use as a context manager (or call :meth:`close`): it holds the
    folder's lock and flushes the table on exit.
    """

    def __init__(
        self, out_dir: str | Path, fmt: Format | None = None, *, write: bool = True
    ) -> None:
        self.dir = Path(out_dir)
        if self.dir.exists() and not self.dir.is_dir():
            raise UserError(f"{self.dir} exists and is not a folder")
        self.writable = write
        if write:
            self.dir.mkdir(parents=True, exist_ok=True)
        self.fmt: Format = self._choose_format(fmt)
        self.path = self.dir / f"{TABLE}.{self.fmt}"
        self.journal_path = self.dir / JOURNAL
        self._lock_path = self.dir / LOCK
        self._journal = None
        if write:
            self._acquire_lock()
        try:
            self._rows: dict[str, dict[str, Any]] = {}
            for row in self._read_table():
                self._rows[str(row["task_id"])] = row
            self._dirty = False
            for row in self._read_journal():
                self._rows[str(row["task_id"])] = row
                self._dirty = True
        except BaseException:
            self._release_lock()
            raise

    # -- format and lock --------------------------------------------------------------------

    def _choose_format(self, fmt: Format | None) -> Format:
        existing = [f for f in ("parquet", "csv") if (self.dir / f"{TABLE}.{f}").is_file()]
        if fmt is None:
            fmt = existing[0] if existing else ("parquet" if have_pyarrow() else "csv")
        if fmt not in ("parquet", "csv"):
            raise ValueError(f"unknown format {fmt!r}")
        if fmt == "parquet" and not have_pyarrow():
            raise UserError(
                f"{self.dir / 'episodes.parquet'} needs pyarrow, which is not installed "
                "(pip install pyarrow)"
            )
        return fmt

    def _acquire_lock(self) -> None:
        for _ in range(2):
            try:
                fd = os.open(self._lock_path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                try:
                    pid = int(self._lock_path.read_text().strip() or "0")
                except (OSError, ValueError):
                    pid = 0
                if pid and pid != os.getpid() and _alive(pid):
                    raise UserError(
                        f"{self.dir} is in use by another sweep (pid {pid}); wait for it or "
                        f"remove {self._lock_path} if that process is gone"
                    ) from None
                self._lock_path.unlink(missing_ok=True)  # stale: its process is gone
                continue
            with os.fdopen(fd, "w") as f:
                f.write(str(os.getpid()))
            return
        raise UserError(f"cannot lock {self.dir} ({self._lock_path})")

    def _release_lock(self) -> None:
        if self.writable:
            self._lock_path.unlink(missing_ok=True)

    # -- reading -----------------------------------------------------------------------------

    def _read_table(self) -> list[dict[str, Any]]:
        if not self.path.is_file():
            return []
        try:
            if self.fmt == "parquet":
                import pyarrow.parquet as pq

                return pq.read_table(self.path).to_pylist()
            return _read_csv(self.path)
        except UserError:
            raise
        except Exception as exc:  # noqa: BLE001 - any reader failure is a bad user file
            raise UserError(f"{self.path}: cannot read the sweep table ({exc})") from None

    def _read_journal(self) -> list[dict[str, Any]]:
        if not self.journal_path.is_file():
            return []
        rows = []
        lines = self.journal_path.read_text().splitlines()
        for i, line in enumerate(lines):
            if not line.strip():
                continue
            try:
                row = json.loads(line)
            except json.JSONDecodeError:
                # A kill in the middle of a write leaves a torn row (a prefix of one: that
                # episode reruns); append() ends it with a newline before the next row, so it
                # may be any line. Journals written before that may have the next row glued
                # onto the torn one: that row is the line's longest JSON object suffix.
                row = _glued_row(line)
                torn = line.lstrip().startswith("{")
                if row is None and not torn and i != len(lines) - 1:
                    raise UserError(f"{self.journal_path}:{i + 1}: not a JSON row") from None
            if isinstance(row, dict) and "task_id" in row:
                rows.append(row)
        return rows

    def rows(self) -> list[dict[str, Any]]:
        """Every stored row (table and journal), one per task id."""
        return list(self._rows.values())

    def finished_ids(self, include_failed: bool = True) -> set[str]:
        """Task ids with a row; ``include_failed=False`` leaves out failed episodes."""
        return {tid for tid, r in self._rows.items() if include_failed or r.get("status") == "ok"}

    # -- writing -----------------------------------------------------------------------------

    def append(self, row: Mapping[str, Any]) -> None:
        """Record one finished episode durably (journal line, fsynced)."""
        if not self.writable:
            raise ValueError("this store was opened read-only")
        row = {k: _plain(v) for k, v in row.items()}
        if "task_id" not in row:
            raise ValueError("a row needs a task_id")
        line = json.dumps(row, allow_nan=True) + "\n"
        # memory first: a KeyboardInterrupt anywhere below still leaves the row in the table
        # that close() writes, so a journaled row is never lost
        self._rows[str(row["task_id"])] = row
        self._dirty = True
        if self._journal is None:
            self._journal = open(self.journal_path, "a", encoding="utf-8")  # noqa: SIM115
            if _ends_torn(self.journal_path):
                line = "\n" + line  # end the torn row first: never glue a new one onto it
        self._journal.write(line)
        self._journal.flush()
        os.fsync(self._journal.fileno())

    def relabel(self, task_id: str, meta: Mapping[str, Any]) -> None:
        """Give a stored row the labels of the task that now names it (scenario, overrides,
        ``set.*`` columns): two spellings of one episode share its id, and the summary groups
        by the current sweep's words. Results and status are kept."""
        row = self._rows.get(task_id)
        if row is None:
            return
        new = {k: v for k, v in row.items() if not k.startswith(OVERRIDE_PREFIX)}
        new.update(
            {k: v for k, v in meta.items() if k in LABEL_COLUMNS or k.startswith(OVERRIDE_PREFIX)}
        )
        if new != row:
            self._rows[task_id] = new
            self._dirty = True

    def flush(self, order: Sequence[str] | None = None) -> Path:
        """Rewrite the table from all rows (atomically), then empty the journal.

        ``order``: task ids in the sweep's order; their rows come first in that order, rows of
        other tasks (earlier sweeps into the same folder) follow, never dropped.
        """
        if not self.writable or (not self._dirty and self.path.is_file()):
            return self.path
        rows = self._ordered(order)
        tmp = self.dir / f".{self.path.name}.tmp-{os.getpid()}"
        try:
            if self.fmt == "parquet":
                _write_parquet(tmp, rows)
            else:
                _write_csv(tmp, rows)
            os.replace(tmp, self.path)
        finally:
            tmp.unlink(missing_ok=True)
        if self._journal is not None:
            self._journal.close()
            self._journal = None
        # The table now holds every journal row; a crash before this line only duplicates.
        self.journal_path.unlink(missing_ok=True)
        self._dirty = False
        return self.path

    def _ordered(self, order: Sequence[str] | None) -> list[dict[str, Any]]:
        if not order:
            return list(self._rows.values())
        first = [self._rows[t] for t in order if t in self._rows]
        placed = {t for t in order if t in self._rows}
        return first + [r for t, r in self._rows.items() if t not in placed]

    def close(self, order: Sequence[str] | None = None) -> None:
        try:
            if self._rows or self._dirty:
                self.flush(order)
        finally:
            if self._journal is not None:
                self._journal.close()
                self._journal = None
            self._release_lock()

    def __enter__(self) -> ResultStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _ends_torn(path: Path) -> bool:
    """Whether the file's last line lacks its newline (a write cut off by a crash)."""
    with open(path, "rb") as f:
        f.seek(0, os.SEEK_END)
        if f.tell() == 0:
            return False
        f.seek(-1, os.SEEK_END)
        return f.read(1) != b"\n"


def _glued_row(line: str) -> dict[str, Any] | None:
    """The complete row at the end of ``torn-prefix + row`` (None if there is none)."""
    start = line.find("{", 1)
    while start != -1:
        try:
            row = json.loads(line[start:])
        except json.JSONDecodeError:
            start = line.find("{", start + 1)
            continue
        return row if isinstance(row, dict) and "task_id" in row else None
    return None


def read_rows(out_dir: str | Path) -> list[dict[str, Any]]:
    """Every row of a sweep folder (table and journal), without locking it: safe while a
    sweep is writing there, and it writes nothing."""
    if not Path(out_dir).is_dir():
        raise UserError(f"{out_dir}: no such sweep folder")
    return ResultStore(out_dir, write=False).rows()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def columns_of(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """Column order: meta columns, override columns, metrics (first-seen order)."""
    seen: dict[str, None] = {}
    for row in rows:
        for key in row:
            seen.setdefault(key, None)
    meta = [c for c in META_COLUMNS if c in seen or c in ("task_id", "status", "error")]
    sets = [c for c in seen if c.startswith(OVERRIDE_PREFIX)]
    return meta + sets + metric_columns(c for c in seen if c not in meta)


def _write_parquet(path: Path, rows: Sequence[Mapping[str, Any]]) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    arrays, names = [], []
    for col in columns_of(rows):
        values = [r.get(col) for r in rows]
        if col in STRING_COLUMNS or col.startswith(OVERRIDE_PREFIX):
            array = pa.array([None if v is None else str(v) for v in values], pa.string())
        else:
            try:
                array = pa.array(values)
            except (pa.ArrowInvalid, pa.ArrowTypeError, TypeError, OverflowError):
                # mixed types across scenarios: keep every value, as text
                array = pa.array([None if v is None else str(v) for v in values], pa.string())
        arrays.append(array)
        names.append(col)
    pq.write_table(pa.Table.from_arrays(arrays, names=names), path)


def _csv_cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)  # shortest repr reads back to the same double
    return str(value)


def _write_csv(path: Path, rows: Sequence[Mapping[str, Any]]) -> None:
    cols = columns_of(rows)
    with open(path, "w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow(cols)
        for r in rows:
            writer.writerow([_csv_cell(r.get(c)) for c in cols])


def _parse_cell(col: str, text: str) -> Any:
    if text == "":
        return None
    if col in STRING_COLUMNS or col.startswith(OVERRIDE_PREFIX):
        return text
    if text in ("True", "False"):
        return text == "True"
    try:
        return int(text)
    except ValueError:
        pass
    try:
        value = float(text)
    except ValueError:
        return text
    return value if math.isfinite(value) or text.lower() in ("nan", "inf", "-inf") else text


def _read_csv(path: Path) -> list[dict[str, Any]]:
    with open(path, newline="", encoding="utf-8") as f:
        reader = csv.reader(f)
        try:
            header = next(reader)
        except StopIteration:
            return []
        if "task_id" not in header:
            raise UserError(f"{path}: not a sweep table (no task_id column)")
        rows = []
        for line_no, cells in enumerate(reader, start=2):
            if len(cells) != len(header):
                raise UserError(f"{path}:{line_no}: expected {len(header)} cells")
            rows.append({c: _parse_cell(c, t) for c, t in zip(header, cells, strict=True)})
    return rows
