"""Sweep tasks: the cross product of scenarios x override grid x seeds, with stable ids.

A sweep is a list of :class:`Task`; each task is one independent episode. Its id is a hash of
what decides the episode's outcome (the scenario label, the fully resolved scenario after its
overrides, the seed and the backend), so the same episode gets the same id in every run of
the sweep, whatever the worker count or order, and a finished task is recognised on resume.

Overrides (``--set key.path=value``): every distinct key is an axis of the grid; giving the
same key several times lists that axis's values. ``--set duration=4 --set
robots.0.planner.checkpoint=zara1_stl --set robots.0.planner.checkpoint=zara1_nostl`` is a
grid of two points, both with ``duration=4``.

Example:
    >>> from crowdsim.sweep.tasks import parse_seeds, override_grid
    >>> parse_seeds("0:3"), parse_seeds("5"), parse_seeds("0:6:2,9")
    ([0, 1, 2], [5], [0, 2, 4, 9])
    >>> override_grid(["duration=4", "crowd.radius=0.2", "crowd.radius=0.3"])
    [('duration=4', 'crowd.radius=0.2'), ('duration=4', 'crowd.radius=0.3')]
"""

from __future__ import annotations

import hashlib
import itertools
import json
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from crowdsim.errors import UserError

MAX_TASKS = 1_000_000  # a guard against a typo such as --seeds 0:10000000000
_RANGE = re.compile(r"^(\d+):(\d+)(?::(\d+))?$")


@dataclass(frozen=True)
class Task:
    """One episode of a sweep: a scenario (with its overrides applied), a seed, a backend.

    ``spec`` is the validated :class:`~crowdsim.scenario.Scenario` the episode runs; it travels
    with the task to the worker, so workers need no access to the scenario file.
    """

    task_id: str
    scenario: str  # label: the file stem (the path as given when two files share a stem)
    scenario_file: str  # absolute path of the scenario file
    seed: int
    overrides: tuple[str, ...]  # the grid point: "key.path=value", in the order given
    backend: str | None  # None: each robot keeps the scenario's backend
    spec: Any = field(default=None, compare=False, repr=False)

    @property
    def group(self) -> tuple[str, str, str]:
        """The summary group: every task of a group differs only by its seed."""
        return (self.scenario, "; ".join(self.overrides), self.backend or "")


def parse_seeds(text: str) -> list[int]:
    """``"0:100"`` (start:stop, stop excluded), ``"0:100:5"`` (step), ``"7"``, or a comma list
    of those (``"0:3,10"``). Duplicates are dropped, order kept."""
    seeds: list[int] = []
    parts = [p.strip() for p in str(text).split(",")]
    if not text or not all(parts):
        raise UserError(f"--seeds {text!r}: expected START:STOP, START:STOP:STEP or N (e.g. 0:100)")
    for part in parts:
        m = _RANGE.match(part)
        if m:
            start, stop, step = int(m.group(1)), int(m.group(2)), int(m.group(3) or 1)
            if stop <= start or step < 1:
                raise UserError(
                    f"--seeds {text!r}: range {part!r} is empty; allowed: START:STOP with "
                    "STOP > START >= 0 and STEP >= 1"
                )
            if (stop - start) // step > MAX_TASKS:
                raise UserError(f"--seeds {text!r}: more than {MAX_TASKS} seeds")
            seeds.extend(range(start, stop, step))
        elif part.isdigit():
            seeds.append(int(part))
        else:
            raise UserError(
                f"--seeds {text!r}: cannot read {part!r}; allowed: START:STOP, START:STOP:STEP "
                "or N (non-negative integers), comma-separated"
            )
    return list(dict.fromkeys(seeds))


def override_grid(overrides: Sequence[str]) -> list[tuple[str, ...]]:
    """The grid points of ``--set`` overrides: one axis per distinct key (first-seen order),
    its values in the order given; the cross product of the axes."""
    axes: dict[str, list[str]] = {}
    for ov in overrides:
        if "=" not in ov:
            raise UserError(f"--set {ov!r}: expected key.path=value (e.g. duration=10)")
        key, value = ov.split("=", 1)
        key = key.strip()
        if not key:
            raise UserError(f"--set {ov!r}: empty key; expected key.path=value")
        values = axes.setdefault(key, [])
        if value not in values:
            values.append(value)
    if not axes:
        return [()]
    keys = list(axes)
    return [
        tuple(f"{k}={v}" for k, v in zip(keys, combo, strict=True))
        for combo in itertools.product(*(axes[k] for k in keys))
    ]


def scenario_labels(paths: Sequence[str | Path]) -> list[str]:
    """A short label per scenario file: its stem, or the path as given if two stems clash."""
    resolved = [Path(p).resolve() for p in paths]
    stems: dict[str, set[Path]] = {}
    for p in resolved:
        stems.setdefault(p.stem, set()).add(p)
    return [
        Path(p).stem if len(stems[r.stem]) == 1 else Path(p).as_posix()
        for p, r in zip(paths, resolved, strict=True)
    ]


def task_id(label: str, spec_json: str, seed: int, backend: str | None) -> str:
    """16 hex digits of SHA-256 over what decides the episode."""
    payload = json.dumps([label, spec_json, int(seed), backend], separators=(",", ":"))
    return hashlib.sha256(payload.encode()).hexdigest()[:16]


def _spec_json(spec: Any) -> str:
    if hasattr(spec, "model_dump"):
        data = spec.model_dump(mode="json")
    else:  # a plain mapping (unit tests with an injected loader)
        data = spec
    return json.dumps(data, sort_keys=True, separators=(",", ":"), default=str)


Loader = Callable[[Path, Sequence[str]], Any]


def _default_loader(path: Path, overrides: Sequence[str]) -> Any:
    from crowdsim.scenario import load_scenario

    return load_scenario(path, overrides)


def expand_tasks(
    scenarios: Sequence[str | Path],
    seeds: Sequence[int],
    overrides: Sequence[str] = (),
    *,
    backend: str | None = None,
    loader: Loader | None = None,
) -> list[Task]:
    """All tasks of a sweep, in a fixed order (scenario, grid point, seed).

    Every (scenario, grid point) is loaded and validated here, once, so a bad ``--set`` or
    scenario file ends the sweep before any episode runs (a one-line UserError).
    """
    if not scenarios:
        raise UserError("no scenario given")
    if not seeds:
        raise UserError("no seeds given")
    from crowdsim.scenario import BACKENDS

    if backend is not None and backend not in BACKENDS:
        raise UserError(f"--backend {backend!r}: allowed: {', '.join(BACKENDS)}")
    load = loader or _default_loader
    grid = override_grid(overrides)
    if len(scenarios) * len(grid) * len(seeds) > MAX_TASKS:
        raise UserError(f"the sweep has more than {MAX_TASKS} episodes; split it")
    labels = scenario_labels(scenarios)
    tasks: list[Task] = []
    seen: set[str] = set()
    for path, label in zip(scenarios, labels, strict=True):
        path = Path(path)
        for point in grid:
            spec = load(path, point)
            # substitute: all = one episode per pedestrian, pooled in the grid point's group
            specs = [load(path, (*point, f"crowd.dataset.substitute={pid}"))
                     for pid in every_substitute(spec)] or [spec]  # fmt: skip
            for one in specs:
                spec_json = _spec_json(one)
                for seed in seeds:
                    tid = task_id(label, spec_json, seed, backend)
                    if tid in seen:  # the same file given twice
                        continue
                    seen.add(tid)
                    tasks.append(
                        Task(
                            task_id=tid,
                            scenario=label,
                            scenario_file=str(path.resolve()),
                            seed=int(seed),
                            overrides=point,
                            backend=backend,
                            spec=one,
                        )
                    )
    return tasks


def every_substitute(spec: Any) -> list[int]:
    """The pedestrian ids ``crowd.dataset.substitute: all`` stands for (the tracks of
    :func:`crowdsim.scenario_tracks.substitute_candidates`, after ``start_frame``); [] when the
    scenario does not say ``all``."""
    ds = getattr(getattr(spec, "crowd", None), "dataset", None)
    if ds is None or ds.substitute != "all":
        return []
    from crowdsim.scenario_tracks import source_tracks, substitute_candidates

    tracks = source_tracks(spec)
    ids = substitute_candidates(tracks).tolist()
    if not ids:
        raise UserError(f"{tracks.source}: substitute: all: no track fits (8 s, 6 m, 0.6 m gap)")
    return [int(i) for i in ids]
