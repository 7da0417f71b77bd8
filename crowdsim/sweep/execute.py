"""Executors: run sweep tasks in this process, or as Ray tasks (a local runtime or a cluster).

Both call :func:`run_task` on each :class:`~crowdsim.sweep.tasks.Task` and hand every row to a
callback as soon as it is finished (the store writes it, the CLI moves its progress bar).
:func:`run_task` never raises for a failing episode: it returns a row with ``status:
"failed"`` and the error, so a failure is recorded, never dropped. A Ray-level failure (a
worker that died) becomes the same kind of row on the driver.

Ray is optional (the ``ray`` extra). :class:`RayExecutor` starts a short-lived local runtime
(``num_cpus = workers``, no dashboard, worker logs not forwarded, usage statistics off) and
shuts it down when the sweep ends; with ``address`` it connects to an existing cluster
instead and leaves it running.

Example (in-process, an injected episode function instead of the simulator):
    >>> from crowdsim.sweep.tasks import Task
    >>> fake = lambda spec, seed, backend: {"robots": {"digit_0": {"success": seed % 2 == 0}}}
    >>> rows = []
    >>> InProcessExecutor(episode_fn=fake).run([Task("t0", "demo", "/x.yaml", 4, (), None)],
    ...                                        rows.append)
    >>> rows[0]["status"], rows[0]["digit_0.success"]
    ('ok', True)
"""

from __future__ import annotations

import _thread
import contextlib
import logging
import os
import signal
import threading
import time
import traceback
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

from crowdsim.errors import UserError
from crowdsim.sweep.store import OVERRIDE_PREFIX
from crowdsim.sweep.tasks import Task

EpisodeFn = Callable[[Any, int, "str | None"], Mapping[str, Any]]
OnRow = Callable[[dict[str, Any]], None]


def real_episode(spec: Any, seed: int, backend: str | None) -> Mapping[str, Any]:
    """One episode through the runner (no output folder, no progress bar): its metrics.

    torch runs on one thread, as in ``crowdsim run`` and in Ray's workers (which start with
    OMP_NUM_THREADS=1): the planner's sums round by the thread count, and the closed loop
    makes one ulp a different episode (corridor_sf seed 15, MuJoCo: a contact on Ray, none
    in-process on two threads), so ``--workers 1`` and ``--workers 2`` give the same rows."""
    import torch

    from crowdsim.runner import run_episode

    torch.set_num_threads(1)
    return run_episode(spec, seed=seed, backend=backend, progress=False).metrics


def task_meta(task: Task) -> dict[str, Any]:
    """The columns a row has before its metrics: the task and one column per --set key."""
    row: dict[str, Any] = {
        "task_id": task.task_id,
        "scenario": task.scenario,
        "scenario_file": task.scenario_file,
        "seed": task.seed,
        "backend": task.backend,
        "overrides": "; ".join(task.overrides) or None,
        "status": "ok",
        "error": None,
        "episode_wall_s": None,
        "episode_cpu_s": None,
    }
    for ov in task.overrides:
        key, value = ov.split("=", 1)
        row[OVERRIDE_PREFIX + key.strip()] = value
    return row


def one_line_error(exc: BaseException) -> str:
    """``Type: first line of the message (at file:line)`` of the innermost frame."""
    text = str(exc).strip().splitlines()
    msg = f"{type(exc).__name__}: {text[0] if text else ''}".rstrip(": ")
    tb = traceback.extract_tb(exc.__traceback__)
    if tb:
        frame = tb[-1]
        msg += f" (at {Path(frame.filename).name}:{frame.lineno})"
    return msg


def failed_row(
    task: Task, error: str, wall: float | None = None, cpu: float | None = None
) -> dict[str, Any]:
    row = task_meta(task)
    row.update(status="failed", error=error, episode_wall_s=wall, episode_cpu_s=cpu)
    return row


def run_task(task: Task, episode_fn: EpisodeFn | None = None) -> dict[str, Any]:
    """Run one task; return its row (meta columns + flattened metrics), never raise for a
    failing episode (``KeyboardInterrupt`` and ``SystemExit`` still propagate)."""
    from crowdsim.metrics import flatten_metrics

    fn = episode_fn or real_episode
    t0, c0 = time.perf_counter(), time.process_time()  # wall and CPU time of this process
    try:
        metrics = fn(task.spec, task.seed, task.backend)
        flat = flatten_metrics(metrics)
    except Exception as exc:  # noqa: BLE001 - recorded in the row, by design
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        return failed_row(task, one_line_error(exc), wall, cpu)
    row = task_meta(task)
    row["episode_wall_s"] = time.perf_counter() - t0
    row["episode_cpu_s"] = time.process_time() - c0
    for key, value in flat.items():
        value = value.item() if hasattr(value, "item") else value
        if key in row:  # a metric named like a meta column (the runner's "seed") never
            if row[key] == value:  # overwrites it: equal, it adds nothing; else it is kept
                continue  # under another name
            key = f"metric.{key}"
        row[key] = value
    return row


@contextlib.contextmanager
def sigint_as_keyboard_interrupt() -> Iterator[None]:
    """Make Ctrl-C stop an in-process sweep even in the middle of a QP solve.

    OSQP (the MPC's solver) replaces the SIGINT handler during every solve and swallows the
    signal: the solve returns "interrupted", the MPC falls back, the episode goes on and would
    be stored as finished, with a result no rerun reproduces. Here SIGINT is blocked for the
    threads of this sweep and a watcher thread takes it (``sigwait``) and raises
    ``KeyboardInterrupt`` in the main thread at its next Python instruction, so OSQP never sees
    the signal and the interrupted episode leaves no row. Only in the main thread on POSIX,
    and only while Python's default SIGINT handler is installed; elsewhere a no-op.
    """
    usable = (
        hasattr(signal, "pthread_sigmask")
        and hasattr(signal, "sigwait")
        and threading.current_thread() is threading.main_thread()
        and signal.getsignal(signal.SIGINT) is signal.default_int_handler
    )
    if not usable:
        yield
        return
    stop = threading.Event()

    def watch() -> None:
        while True:
            signal.sigwait({signal.SIGINT})
            if stop.is_set():
                return
            _thread.interrupt_main()

    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    watcher = threading.Thread(target=watch, name="crowdsim-sweep-sigint", daemon=True)
    watcher.start()
    try:
        yield
    finally:
        stop.set()
        signal.pthread_kill(watcher.ident, signal.SIGINT)
        watcher.join(timeout=2.0)
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


class InProcessExecutor:
    """Runs tasks one after another in this process (``--workers 1``; needs no Ray)."""

    def __init__(self, episode_fn: EpisodeFn | None = None) -> None:
        self.episode_fn = episode_fn

    def run(self, tasks: Iterable[Task], on_row: OnRow) -> None:
        for task in tasks:
            on_row(run_task(task, self.episode_fn))


def import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise UserError(
            "Ray is not installed: install the 'ray' extra (pip install 'crowdsim[ray]') or "
            "run in-process with --workers 1"
        ) from None
    return ray


class RayExecutor:
    """Runs each task as a Ray task (one CPU each), ``workers`` at a time.

    Without ``address``: a fresh local runtime with ``num_cpus=workers``, shut down at the
    end. With ``address`` (``ray://host:10001`` or ``host:6379``): an existing cluster; then
    ``workers`` bounds the episodes in flight (default: the cluster's CPUs). The workers must
    import the same crowdsim (installed on every node, or shipped with ``runtime_env``).
    """

    def __init__(
        self,
        workers: int | None = None,
        *,
        address: str | None = None,
        runtime_env: Mapping[str, Any] | None = None,
        episode_fn: EpisodeFn | None = None,
        object_store_memory: int = 100 * 1024**2,
    ) -> None:
        if workers is not None and workers < 1:
            raise UserError(f"--workers {workers}: allowed: a positive integer")
        if address is None and workers is None:
            workers = 1
        self.workers = workers
        self.address = address
        self.runtime_env = dict(runtime_env) if runtime_env else None
        self.episode_fn = episode_fn
        self.object_store_memory = object_store_memory

    def _init(self, ray: Any) -> bool:
        """Start or join Ray; True when this call started the runtime (so it shuts it down)."""
        if ray.is_initialized():
            return False
        kwargs: dict[str, Any] = dict(
            log_to_driver=False, logging_level=logging.WARNING, runtime_env=self.runtime_env
        )
        if self.address is None:
            # never report usage statistics (and so never touch the network)
            os.environ["RAY_USAGE_STATS_ENABLED"] = "0"
            kwargs.update(
                address="local",  # always a fresh runtime, never a cluster found by chance
                num_cpus=self.workers,
                include_dashboard=False,
                object_store_memory=self.object_store_memory,
            )
        else:
            kwargs.update(address=self.address)
        try:
            ray.init(**kwargs)
        except (ConnectionError, ValueError, RuntimeError) as exc:
            where = self.address or "a local runtime"
            raise UserError(f"cannot start Ray on {where}: {one_line_error(exc)}") from None
        return True

    def run(self, tasks: Sequence[Task], on_row: OnRow) -> None:
        if not tasks:
            return
        ray = import_ray()
        started = self._init(ray)
        pending: dict[Any, Task] = {}
        try:
            parallel = self.workers or max(1, int(ray.cluster_resources().get("CPU", 1)))
            in_flight = parallel + max(1, parallel // 2)  # keep every worker fed
            remote = ray.remote(num_cpus=1, max_retries=0)(run_task)
            fn_ref = ray.put(self.episode_fn) if self.episode_fn is not None else None
            queue = iter(tasks)

            def submit() -> None:
                task = next(queue, None)
                if task is not None:
                    pending[remote.remote(task, fn_ref)] = task

            for _ in range(in_flight):
                submit()
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1)
                for ref in done:
                    task = pending.pop(ref)
                    try:
                        row = ray.get(ref)
                    except ray.exceptions.RayError as exc:
                        row = failed_row(task, _ray_error(exc))
                    on_row(row)
                    submit()
        except BaseException:
            for ref in pending:
                try:
                    ray.cancel(ref, force=True)
                except Exception:  # noqa: BLE001 - best effort while stopping
                    pass
            raise
        finally:
            if started:
                ray.shutdown()


def _ray_error(exc: BaseException) -> str:
    lines = [ln.strip() for ln in str(exc).strip().splitlines() if ln.strip()]
    first = lines[0] if lines else ""
    return f"{type(exc).__name__}: {first}"[:500]


def make_executor(
    *,
    workers: int | None = 1,
    executor: str = "auto",
    address: str | None = None,
    runtime_env: Mapping[str, Any] | None = None,
    episode_fn: EpisodeFn | None = None,
) -> InProcessExecutor | RayExecutor:
    """``auto``: in-process for one worker and no cluster address, else Ray."""
    if executor not in ("auto", "ray", "inprocess"):
        raise UserError(f"--executor {executor!r}: allowed: auto, ray, inprocess")
    if workers is not None and workers < 1:
        raise UserError(f"--workers {workers}: allowed: a positive integer")
    if executor == "inprocess":
        if address is not None:
            raise UserError("--ray-address needs the Ray executor (drop --executor inprocess)")
        if workers not in (None, 1):
            raise UserError(
                f"--executor inprocess runs one episode at a time; got --workers {workers}"
            )
        return InProcessExecutor(episode_fn)
    if executor == "auto" and address is None and workers in (None, 1):
        return InProcessExecutor(episode_fn)
    return RayExecutor(workers, address=address, runtime_env=runtime_env, episode_fn=episode_fn)
