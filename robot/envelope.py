"""Measure Digit's safe locomotion envelope in MuJoCo (the paper's "empirical knowledge").

Each trial starts from steady walking (2 s at 0.3 m/s, after the weight shift), then applies a
grid command (mean sagittal speed, heading change per step, lateral speed) for ``duration``
seconds either ``held`` (speed ramped 0.2 m/s per step, as a step planner does) or ``stepped``
(applied at once). Odd seeds mirror the turn and the lateral speed (the robot is symmetric);
every seed also changes the initial heading and root-velocity perturbation. A cell is safe if
no trial in it fell. The safe box is the largest box [v_min, v_max] x [0, dth_max] x
[0, v_lat_max] of safe cells (all cells inside it safe; largest in the balanced sense of
:func:`safe_box`), shrunk by ``margin`` (x0.9). The safe limits (:func:`safe_limits`) are that
box capped at the published bounds: the model may walk where the published figures do not
allow (backward at 0.36 m/s), but the MPC built on them has no cost against walking backward
and would use it to turn. The other fields (step time, foot placement and CoM offset bounds)
stay the published ones; :func:`consistency_problems` checks that steady walking at both speed
bounds still satisfies them.

Example:
    >>> from robot.envelope import EnvelopeGrid, measure
    >>> grid = EnvelopeGrid(speeds=(0.3,), turns=(0.0,), laterals=(0.0,), modes=("held",),
    ...                     seeds=(0,), duration=0.8)
    >>> rows, trials = measure(grid)
    >>> rows[0]["fall_fraction"]
    0.0
"""

from __future__ import annotations

import itertools
import json
import re
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from multiprocessing import get_context
from pathlib import Path

import numpy as np

from robot.limits import PUBLISHED, LocomotionLimits
from robot.trials import STEP, run_trial

BASELINE_SPEED = 0.3  # m/s, steady walking before the test command
BASELINE_STEPS = 5  # 2 s


@dataclass(frozen=True)
class EnvelopeGrid:
    """Commands tested and how (SI units)."""

    speeds: tuple[float, ...] = (-0.6, -0.4, -0.2, 0.0, 0.3, 0.6, 0.75, 0.9, 1.05, 1.2, 1.5)
    turns: tuple[float, ...] = (0.0, 0.15, 0.3, 0.45)
    laterals: tuple[float, ...] = (0.0, 0.3, 0.6)
    modes: tuple[str, ...] = ("held", "stepped")
    seeds: tuple[int, ...] = (0, 1)
    duration: float = 10.0
    margin: float = 0.9

    def cells(self) -> list[tuple[float, float, float, str, int]]:
        return list(
            itertools.product(self.speeds, self.turns, self.laterals, self.modes, self.seeds)
        )


QUICK_GRID = EnvelopeGrid(
    speeds=(0.3, 2.5), turns=(0.0, 1.0), laterals=(0.0,), modes=("held",), seeds=(0,),
    duration=4.0,
)  # fmt: skip


def trial_commands(v: float, dth: float, v_lat: float, mode: str, duration: float) -> np.ndarray:
    """Baseline steady walking then the test command, one row per 0.4 s step."""
    rows = [(BASELINE_SPEED, 0.0, 0.0)] * BASELINE_STEPS
    n = int(round(duration / STEP))
    vc = BASELINE_SPEED
    for _ in range(n):
        vc = v if mode == "stepped" else vc + float(np.clip(v - vc, -0.2, 0.2))
        rows.append((vc, dth, v_lat))
    return np.array(rows)


def _run_cell(args: tuple[float, float, float, str, int, float]) -> dict:
    v, dth, vl, mode, seed, duration = args
    sign = -1.0 if seed % 2 else 1.0
    result = run_trial(trial_commands(v, sign * dth, sign * vl, mode, duration), seed=seed)
    baseline = BASELINE_STEPS * STEP
    return {
        "v_sag": v,
        "dth": dth,
        "v_lat": vl,
        "mode": mode,
        "seed": seed,
        "fell": result.fell,
        "fall_time": None if result.fall_time is None else result.fall_time - baseline,
        "fall_reason": result.fall_reason,
        "speed_error": result.speed_error,
        "real_time_factor": result.real_time_factor,
    }


def measure(
    grid: EnvelopeGrid = EnvelopeGrid(),
    workers: int = 1,
    progress: Callable[[dict], None] | None = None,
) -> tuple[list[dict], list[dict]]:
    """Run every (cell, mode, seed) trial; return per-cell rows and per-trial records."""
    jobs = [(*c, grid.duration) for c in grid.cells()]
    trials: list[dict] = []
    if workers <= 1:
        for job in jobs:
            trials.append(_run_cell(job))
            if progress:
                progress(trials[-1])
    else:
        with get_context("spawn").Pool(workers) as pool:
            for rec in pool.imap(_run_cell, jobs):
                trials.append(rec)
                if progress:
                    progress(rec)
    rows = []
    for v, d, vl, mode in itertools.product(grid.speeds, grid.turns, grid.laterals, grid.modes):
        cell = [
            t for t in trials if (t["v_sag"], t["dth"], t["v_lat"], t["mode"]) == (v, d, vl, mode)
        ]
        falls = sum(t["fell"] for t in cell)
        rows.append(
            {
                "v_sag": v,
                "dth": d,
                "v_lat": vl,
                "mode": mode,
                "trials": len(cell),
                "falls": falls,
                "fall_fraction": falls / len(cell),
                "speed_error": float(np.mean([t["speed_error"] for t in cell if not t["fell"]]))
                if falls < len(cell)
                else None,
            }
        )
    return rows, trials


def safe_box(
    rows: list[dict], grid: EnvelopeGrid, base: LocomotionLimits = PUBLISHED
) -> LocomotionLimits | None:
    """Largest box of safe cells (containing standing still), shrunk by ``grid.margin``.

    "Largest" is balanced: the box whose smallest extent, relative to the same extent of the
    published envelope (``base``), is largest (ties broken by relative volume), so that no
    axis is traded away for another.
    """
    safe: dict[tuple[float, float, float], bool] = {}
    for r in rows:
        key = (r["v_sag"], r["dth"], r["v_lat"])
        safe[key] = safe.get(key, True) and r["falls"] == 0
    speeds = sorted(grid.speeds)
    lows = [v for v in speeds if v <= 0.0] or speeds[:1]
    highs = [v for v in speeds if v >= 0.0] or speeds[-1:]
    turns, lats = sorted(grid.turns), sorted(grid.laterals)
    best, best_score = None, -1.0
    for lo, hi, dmax, lmax in itertools.product(lows, highs, turns, lats):
        box = [
            (v, d, vl)
            for v in speeds
            if lo <= v <= hi
            for d in turns
            if d <= dmax
            for vl in lats
            if vl <= lmax
        ]
        if not all(safe.get(k, False) for k in box):
            continue
        # Balanced: the smallest extent relative to the published envelope's, then volume.
        # An axis the grid does not vary (one value, e.g. no lateral speed) is left out: its
        # extent is fixed, and its zero would make every box score the same.
        rel = [
            r
            for r, n in (
                ((hi - lo) / (base.v_sag_max - base.v_sag_min), len(speeds)),
                (dmax / base.dth_max, len(turns)),
                (lmax / base.v_lat_max, len(lats)),
            )
            if n > 1
        ] or [(hi - lo) / (base.v_sag_max - base.v_sag_min)]
        score = min(rel) + 1e-3 * float(np.prod(rel))
        if score > best_score:
            best, best_score = (lo, hi, dmax, lmax), score
    if best is None:
        return None
    lo, hi, dmax, lmax = best
    k = grid.margin
    return replace(
        base,
        v_sag_min=round(k * lo, 3),
        v_sag_max=round(k * hi, 3),
        dth_max=round(k * dmax, 4),
        v_lat_max=round(k * lmax, 3),
        source=f"measured: crowdsim envelope, robot/model/digit.xml (safe box x {k:g})",
    )


def safe_limits(
    rows: list[dict],
    grid: EnvelopeGrid,
    base: LocomotionLimits = PUBLISHED,
    cap: LocomotionLimits | None = PUBLISHED,
) -> LocomotionLimits | None:
    """The safe box of :func:`safe_box`, each speed and turn bound capped at ``cap``'s (None:
    uncapped); ``source`` says how it was measured and what the uncapped box was."""
    box = safe_box(rows, grid, base)
    if box is None:
        return None
    seeds = len(grid.seeds)
    how = (
        f"measured: crowdsim envelope, robot/model/digit.xml, {len(grid.speeds)}x"
        f"{len(grid.turns)}x{len(grid.laterals)} commands {'+'.join(grid.modes)} for "
        f"{grid.duration:g} s, {seeds} seed{'s' if seeds != 1 else ''} each; safe box x "
        f"{grid.margin:g}: v_sag {box.v_sag_min:g}..{box.v_sag_max:g} m/s, |dth| "
        f"{box.dth_max:g} rad, |v_lat| {box.v_lat_max:g} m/s"
    )
    if cap is None:
        return replace(box, source=how)
    return replace(
        box,
        v_sag_min=max(box.v_sag_min, cap.v_sag_min),
        v_sag_max=min(box.v_sag_max, cap.v_sag_max),
        dth_max=min(box.dth_max, cap.dth_max),
        v_lat_max=min(box.v_lat_max, cap.v_lat_max),
        source=how + "; capped at the published bounds",
    )


def consistency_problems(limits: LocomotionLimits) -> list[str]:
    """Why ``limits`` cannot be walked as one envelope (empty: consistent).

    Steady walking at both sagittal speed bounds must keep its foot placement inside
    [u_f_min, u_f_max] and its CoM offset inside com_offset_max, and the step time must be the
    walking trials' (one step per 0.4 s command)."""
    from robot.lip import com_offset_end, steady_state_foot_placement

    out = []
    if not limits.v_sag_min <= 0.0 < limits.v_sag_max:
        out.append(f"v_sag {limits.v_sag_min}..{limits.v_sag_max} does not contain standing")
    if limits.dth_max <= 0 or limits.v_lat_max < 0:
        out.append("dth_max must be > 0 and v_lat_max >= 0")
    if abs(limits.step_time - STEP) > 1e-12:
        out.append(f"step_time {limits.step_time} s is not the trials' step {STEP} s")
    for v in (limits.v_sag_min, limits.v_sag_max):
        u = float(steady_state_foot_placement(v, limits))
        if not limits.u_f_min <= u <= limits.u_f_max:
            out.append(f"steady walking at {v} m/s needs u_f {u:.3f} m outside the u_f bounds")
        off = abs(float(com_offset_end(v, u, limits)))
        if off > limits.com_offset_max:
            out.append(f"steady walking at {v} m/s puts the CoM {off:.3f} m off the stance foot")
    return out


_MEASURED_RE = re.compile(
    r"^MEASURED: LocomotionLimits \| None = (?:None|LocomotionLimits\((?:.|\n)*?^\))$",
    re.MULTILINE,
)


def _literal(value: object, width: int = 86) -> str:
    """Python source for a field value; a long string as parenthesised chunks of at most
    ``width`` characters (line length 100 at an indent of 8)."""
    if not isinstance(value, str):
        return repr(value)
    if len(value) + 20 <= width:
        return json.dumps(value)
    chunks, line = [], ""
    for word in value.split(" "):
        piece = word if not line else " " + word
        if line and len(json.dumps(line + piece)) > width:
            chunks.append(line + " ")
            line = word
        else:
            line += piece
    chunks.append(line)
    inner = "".join(f"        {json.dumps(c)}\n" for c in chunks)
    return f"(\n{inner}    )"


def write_limits(limits: LocomotionLimits, path: Path | None = None) -> Path:
    """Replace the ``MEASURED = ...`` statement of robot/limits.py (nothing else changes).

    Raises ValueError if ``limits`` fails :func:`consistency_problems`."""
    problems = consistency_problems(limits)
    if problems:
        raise ValueError("inconsistent limits: " + "; ".join(problems))
    path = path or Path(__file__).with_name("limits.py")
    text = path.read_text()
    if len(_MEASURED_RE.findall(text)) != 1:
        raise ValueError(f"{path}: no single 'MEASURED: LocomotionLimits | None = ...' statement")
    changed = {
        k: v for k, v in asdict(limits).items() if v != getattr(PUBLISHED, k) or k == "source"
    }
    # Double-quoted strings, one field per line: the file stays `ruff format` clean.
    body = "".join(f"    {k}={_literal(v)},\n" for k, v in changed.items())
    stmt = f"MEASURED: LocomotionLimits | None = LocomotionLimits(\n{body})"
    path.write_text(_MEASURED_RE.sub(lambda _m: stmt, text))
    return path
