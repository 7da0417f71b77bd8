"""One sweep end to end: skip finished tasks, run the rest, store rows, write the summary.

Example (an injected episode function; the CLI and the benchmark use the real runner):
    >>> import tempfile
    >>> from crowdsim.sweep.tasks import expand_tasks
    >>> tasks = expand_tasks(["a.yaml"], [0, 1, 2], loader=lambda path, ov: {"f": str(path)})
    >>> fake = lambda spec, seed, backend: {"robots": {"digit_0": {"success": seed > 0}}}
    >>> out = tempfile.mkdtemp()
    >>> result = run_sweep(tasks, out, episode_fn=fake)
    >>> result.ran, result.skipped, result.failed
    (3, 0, 0)
    >>> run_sweep(tasks, out, episode_fn=fake).skipped  # finished episodes are not rerun
    3
"""

from __future__ import annotations

import contextlib
import json
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from crowdsim.errors import UserError
from crowdsim.sweep.execute import (
    EpisodeFn,
    InProcessExecutor,
    make_executor,
    sigint_as_keyboard_interrupt,
    task_meta,
)
from crowdsim.sweep.store import JOURNAL, TABLE, ResultStore, columns_of
from crowdsim.sweep.summary import write_summary
from crowdsim.sweep.tasks import Task

SUMMARY = "summary.md"
MANIFEST = "sweep.json"


@dataclass
class SweepResult:
    """What a finished (or interrupted) sweep left in ``out_dir``."""

    out_dir: Path
    table: Path
    summary: Path
    total: int  # tasks in this sweep
    skipped: int  # already finished before this call
    ran: int  # finished during this call
    failed: int  # this sweep's tasks with a failed row (whenever they ran)
    rows: list[dict[str, Any]] = field(default_factory=list)  # this sweep's rows, task order


def run_sweep(
    tasks: Sequence[Task],
    out_dir: str | Path,
    *,
    workers: int | None = 1,
    executor: str = "auto",
    ray_address: str | None = None,
    runtime_env: Mapping[str, Any] | None = None,
    episode_fn: EpisodeFn | None = None,
    retry_failed: bool = False,
    on_start: Callable[[int, int], None] | None = None,
    on_row: Callable[[dict[str, Any]], None] | None = None,
    manifest: Mapping[str, Any] | None = None,
    flush_every: float = 30.0,
    title: str = "Sweep summary",
) -> SweepResult:
    """Run every task of ``tasks`` that ``out_dir`` has no row for (failed rows too, unless
    ``retry_failed``); write ``episodes.parquet`` (or ``.csv``) and ``summary.md``.

    ``on_start(total, already_done)`` is called once before the first episode and
    ``on_row(row)`` after each; a ``KeyboardInterrupt`` stops the sweep after storing every
    finished row and writing the summary of what is there, then propagates.
    """
    out = Path(out_dir)
    _check_sweep_folder(out)
    run_exec = make_executor(
        workers=workers,
        executor=executor,
        address=ray_address,
        runtime_env=runtime_env,
        episode_fn=episode_fn,
    )
    order = [t.task_id for t in tasks]
    ran = 0
    # in-process, Ctrl-C must not be swallowed by a QP solve (see sigint_as_keyboard_interrupt)
    guard = (
        sigint_as_keyboard_interrupt()
        if isinstance(run_exec, InProcessExecutor)
        else contextlib.nullcontext()
    )
    with guard, ResultStore(out) as store:
        if manifest is not None:
            _write_json(out / MANIFEST, manifest)
        for task in tasks:
            store.relabel(task.task_id, task_meta(task))
        done = store.finished_ids(include_failed=not retry_failed)
        todo = [t for t in tasks if t.task_id not in done]
        if on_start is not None:
            on_start(len(tasks), len(tasks) - len(todo))
        last_flush = time.monotonic()

        def record(row: dict[str, Any]) -> None:
            nonlocal ran, last_flush
            store.append(row)
            ran += 1
            if time.monotonic() - last_flush > flush_every:
                store.flush(order)
                last_flush = time.monotonic()
            if on_row is not None:
                on_row(row)

        try:
            run_exec.run(todo, record)
        finally:
            table = store.flush(order)
            by_id = {str(r["task_id"]): r for r in store.rows()}
            rows = [by_id[t] for t in order if t in by_id]
            cols = columns_of(rows)  # every row with every column, as in the table
            rows = [{c: r.get(c) for c in cols} for r in rows]
            notes = []
            missing = len(tasks) - len(rows)
            if missing:
                notes.append(
                    f"{missing} of {len(tasks)} episodes have not run yet (interrupted); "
                    "rerun the same sweep into this folder to finish them"
                )
            others = len(by_id) - len(rows)
            if others:
                notes.append(
                    f"{table.name} also holds {others} rows of other sweeps into this folder "
                    "(not summarised here)"
                )
            summary = write_summary(out / SUMMARY, rows, title=title, notes=notes)
    return SweepResult(
        out_dir=out,
        table=table,
        summary=summary,
        total=len(tasks),
        skipped=len(tasks) - len(todo),
        ran=ran,
        failed=sum(r.get("status") != "ok" for r in rows),
        rows=rows,
    )


def _check_sweep_folder(out: Path) -> None:
    """A sweep writes only into a new folder or one of its own (never over a user's files)."""
    if not out.is_dir():
        return
    own = (MANIFEST, f"{TABLE}.parquet", f"{TABLE}.csv", JOURNAL)
    if any(out.iterdir()) and not any((out / name).exists() for name in own):
        raise UserError(
            f"{out} exists and is not a sweep folder (no {TABLE}.parquet/.csv or {MANIFEST}); "
            "choose a new --out (nothing was written)"
        )


def _write_json(path: Path, data: Mapping[str, Any]) -> None:
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(json.dumps(data, indent=2, default=str) + "\n", encoding="utf-8")
    os.replace(tmp, path)
