"""Measure Digit's safe locomotion envelope in MuJoCo (the paper's "empirical knowledge").

Each trial starts from steady walking (2 s at 0.3 m/s, after the weight shift), then applies a
grid command (mean sagittal speed, heading change per step, lateral speed) for ``duration``
seconds either ``held`` (speed ramped 0.2 m/s per step, as a step planner does) or ``stepped``
(applied at once). Odd seeds mirror the turn and the lateral speed (the robot is symmetric);
every seed also changes the initial heading and root-velocity perturbation. A cell is safe if
no trial in it fell. The region (:func:`safe_region`, on :data:`REGION_GRID`: speeds x
(turn, lateral) corners) gives per speed the largest safe box, |dth| <= f(v), |v_lat| <= g(v),
piecewise linear, checked by :func:`validate` on seeds never used for measuring. The safe box
of a product grid is the largest box [v_min, v_max] x [0, dth_max] x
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
from dataclasses import dataclass, fields, replace
from multiprocessing import get_context
from pathlib import Path

import numpy as np

from robot.gait import WalkerParams, walker_params
from robot.limits import PUBLISHED, LocomotionLimits, SpeedBound
from robot.trials import STEP, run_trial

BASELINE_SPEED = 0.3  # m/s, steady walking before the test command
BASELINE_STEPS = 5  # 2 s


# rad and m/s per step: the candidate bounds on the change of the heading change and of the
# lateral speed from one step to the next. Sign flips every step at the region's corners fell
# where the same command held did not (0.6 m/s, v_lat +-0.25: a change of 0.5 m/s; 1.0 m/s,
# dth +-0.2617: 0.52 rad; 1.3 m/s, dth +-0.065: 0.13 rad), so the bound falls with speed.
CHANGE_RATES = (0.3, 0.2, 0.13, 0.065, 0.03)


@dataclass(frozen=True)
class EnvelopeGrid:
    """Commands tested and how (SI units).

    With ``corners`` (pairs of heading change and lateral speed) each speed is tried at those
    corners only, instead of at every combination of ``turns`` x ``laterals``: a box
    |dth| <= d, |v_lat| <= l counts as safe at a speed when its corner (d, l) is (falls grow
    with |dth| and |v_lat|; the validation trials of :func:`validate` check the inside). With
    ``paired`` the seeds are shared out over the modes in turn (held on seed 0, stepped on seed 1,
    held on 2, ...).
    """

    speeds: tuple[float, ...] = (-0.6, -0.4, -0.2, 0.0, 0.3, 0.6, 0.75, 0.9, 1.05, 1.2, 1.5)
    turns: tuple[float, ...] = (0.0, 0.15, 0.3, 0.45)
    laterals: tuple[float, ...] = (0.0, 0.3, 0.6)
    modes: tuple[str, ...] = ("held", "stepped")
    seeds: tuple[int, ...] = (0, 1)
    duration: float = 10.0
    margin: float = 0.9
    corners: tuple[tuple[float, float], ...] | None = None
    paired: bool = False
    # Commands that change every step (:func:`measure_changes`): at each speed's safe corner
    # of the held and stepped trials, the modes ``change_modes`` on ``change_seeds`` (in turn)
    # under each candidate bound of ``change_rates`` on the change per step of the heading
    # change (rad) and of the lateral speed (m/s); None: not measured
    change_rates: tuple[float, ...] | None = None
    change_modes: tuple[str, ...] = ("flipped", "random")
    change_seeds: tuple[int, ...] = (2, 3)
    # Where every candidate rate fell at a speed's corner, walk the next smaller safe corner
    # there (robot/envelope_changes.py: shrink_corners); False: the speed leaves the region
    smaller_corners: bool = False
    # The walking controller's settings over WalkerParams()' defaults, (name, value) pairs
    # (robot.gait.walker_params): every trial of the grid walks with them
    walker: tuple[tuple[str, float | None], ...] = ()

    def __post_init__(self) -> None:
        pairs = self.walker.items() if isinstance(self.walker, dict) else self.walker
        object.__setattr__(self, "walker", tuple((str(k), v) for k, v in pairs))
        walker_params(dict(self.walker))  # ValueError for an unknown setting or bad value

    def params(self) -> WalkerParams:
        """The walking controller's settings of the trials."""
        return walker_params(dict(self.walker))

    def pairs(self) -> list[tuple[float, float]]:
        """(heading change, lateral speed) combinations tried at every speed."""
        if self.corners is not None:
            return [tuple(c) for c in self.corners]
        return list(itertools.product(self.turns, self.laterals))

    def runs(self) -> list[tuple[str, int]]:
        if self.paired:  # seeds shared out over the modes in turn
            n = len(self.modes)
            return [(self.modes[i % n], seed) for i, seed in enumerate(self.seeds)]
        return list(itertools.product(self.modes, self.seeds))

    def cells(self) -> list[tuple[float, float, float, str, int]]:
        return [
            (v, d, vl, mode, seed)
            for v in self.speeds
            for d, vl in self.pairs()
            for mode, seed in self.runs()
        ]


# The region's grid (`crowdsim envelope`): 9 speeds x 9 corners, held on seed 0 and stepped
# on seed 1 (mirrored), 8 s each: 162 trials. The product grid above (EnvelopeGrid()) is the
# earlier box measurement's (528 trials).
REGION_GRID = EnvelopeGrid(
    speeds=(-0.15, 0.0, 0.3, 0.6, 0.8, 1.0, 1.15, 1.3, 1.45),
    turns=(0.0, 0.13, 0.2617, 0.4),
    laterals=(0.0, 0.15, 0.3),
    duration=8.0,
    margin=1.0,
    corners=(
        (0.0, 0.0),
        (0.065, 0.075),
        (0.13, 0.075),
        (0.2617, 0.075),
        (0.13, 0.15),
        (0.2617, 0.15),
        (0.13, 0.3),
        (0.2617, 0.3),
        (0.4, 0.3),
    ),  # fmt: skip
    paired=True,
    change_rates=CHANGE_RATES,
    smaller_corners=True,
)

QUICK_GRID = EnvelopeGrid(
    speeds=(0.3, 2.5), turns=(0.0, 1.0), laterals=(0.0,), modes=("held",), seeds=(0,),
    duration=4.0,
)  # fmt: skip


MODES = ("held", "stepped", "flipped", "random")


def trial_commands(
    v: float,
    dth: float,
    v_lat: float,
    mode: str,
    duration: float,
    step_change: tuple[float, float] | None = None,
    seed: int = 0,
) -> np.ndarray:
    """Baseline steady walking then the test command, one row per 0.4 s step.

    ``held``: the corner (dth, v_lat) held, the speed ramped 0.2 m/s per step; ``stepped``: all
    of it at once. The changing modes ramp the speed as ``held`` and change the turn and the
    lateral speed every step, inside the box |dth| <= dth, |v_lat| <= v_lat and by at most
    ``step_change`` per step (None: unbounded): ``flipped`` alternates between the corner and
    the farthest point towards its mirror (the sign flips when the bound allows it), the worst
    case of commands that change every step; ``random`` walks the box at random (seeded by
    ``seed``), each step's change uniform within the bound.
    """
    if mode not in MODES:
        raise ValueError(f"mode {mode!r}: must be one of {', '.join(MODES)}")
    rows = [(BASELINE_SPEED, 0.0, 0.0)] * BASELINE_STEPS
    n = int(round(duration / STEP))
    box = np.array([dth, v_lat], float)
    rate = np.full(2, np.inf) if step_change is None else np.asarray(step_change, float)
    rng = np.random.default_rng([seed, 7])  # a stream of its own: the trial's is the sim's
    turn = box.copy()
    vc = BASELINE_SPEED
    for k in range(n):
        vc = v if mode == "stepped" else vc + float(np.clip(v - vc, -0.2, 0.2))
        if mode == "flipped" and k > 0:
            target = box if k % 2 == 0 else -box
            turn = turn + np.clip(target - turn, -rate, rate)
        elif mode == "random" and k > 0:
            reach = np.minimum(rate, 2.0 * np.abs(box))
            turn = np.clip(turn + rng.uniform(-1.0, 1.0, 2) * reach, -np.abs(box), np.abs(box))
        rows.append((vc, float(turn[0]), float(turn[1])))
    return np.array(rows)


def run_cell(args: tuple) -> dict:
    """One trial: (v, dth, v_lat, mode, seed, duration[, step_change[, params]]) -> its record
    (odd seeds mirror the turn and the lateral speed; params: the WalkerParams, None: the
    defaults)."""
    v, dth, vl, mode, seed, duration, *rest = args
    step_change = rest[0] if rest else None
    params = rest[1] if len(rest) > 1 else None
    sign = -1.0 if seed % 2 else 1.0
    commands = trial_commands(v, sign * dth, sign * vl, mode, duration, step_change, seed)
    result = run_trial(commands, seed=seed, params=params)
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
        "mean_speed": result.mean_speed,
        "pelvis_yaw_pp": result.pelvis_yaw_pp,
        "max_joint_speed_ratio": result.max_joint_speed_ratio,
        "real_time_factor": result.real_time_factor,
    }


def measure(
    grid: EnvelopeGrid = EnvelopeGrid(),
    workers: int = 1,
    progress: Callable[[dict], None] | None = None,
) -> tuple[list[dict], list[dict]]:
    """Run every (cell, mode, seed) trial; return per-cell rows and per-trial records."""
    jobs = [(*c, grid.duration, None, grid.params()) for c in grid.cells()]
    trials: list[dict] = []
    if workers <= 1:
        for job in jobs:
            trials.append(run_cell(job))
            if progress:
                progress(trials[-1])
    else:
        with get_context("spawn").Pool(workers) as pool:
            for rec in pool.imap(run_cell, jobs):
                trials.append(rec)
                if progress:
                    progress(rec)
    rows = []
    for v, (d, vl), mode in itertools.product(grid.speeds, grid.pairs(), grid.modes):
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


def safe_region(
    rows: list[dict],
    grid: EnvelopeGrid,
    base: LocomotionLimits = PUBLISHED,
    cap: LocomotionLimits | None = PUBLISHED,
) -> LocomotionLimits | None:
    """The speed-dependent safe region: |dth| <= f(v_sag), |v_lat| <= g(v_sag).

    Per grid speed, the box of the safe (heading change, lateral speed) corner with the largest
    heading change, then the largest lateral speed (every corner inside it safe too): a crowd
    planner turns more than it side-steps, and at speed the robot can do less of both at once.
    A speed counts if walking straight at it is safe; the speed range is the run of such
    speeds around standing. f and g are piecewise linear through those knots (x
    ``grid.margin``): the edges sit at the last safe grid value, the next value out fell;
    between the knots the validation trials (:func:`validate`) check it. ``cap`` bounds only the
    backward speed (the MPC has no cost against walking backward and would use it to turn).
    The step time, LIP height and step width stay ``base``'s; u_f_max and com_offset_max are
    raised to what steady walking at the top speed needs (MPC bounds, not measured limits).
    """
    safe: dict[tuple[float, float, float], bool] = {}
    for r in rows:
        key = (r["v_sag"], r["dth"], r["v_lat"])
        safe[key] = safe.get(key, True) and r["falls"] == 0
    pairs = grid.pairs()
    speeds = sorted(grid.speeds)
    boxes: dict[float, tuple[float, float]] = {}
    for v in speeds:
        if not safe.get((v, 0.0, 0.0), False):
            continue
        best, best_key = (0.0, 0.0), (-1.0, -1.0, -1.0)
        for d, vl in pairs:
            inside = [(dd, ll) for dd, ll in pairs if dd <= d and ll <= vl]
            if not all(safe.get((v, dd, ll), False) for dd, ll in inside):
                continue
            key = (d, vl)
            if key > best_key:
                best, best_key = (d, vl), key
        boxes[v] = best
    if 0.0 not in boxes:
        return None
    i0 = speeds.index(0.0)
    lo = hi = i0
    while lo > 0 and speeds[lo - 1] in boxes:
        lo -= 1
    while hi < len(speeds) - 1 and speeds[hi + 1] in boxes:
        hi += 1
    knots = speeds[lo : hi + 1]
    k = grid.margin
    f = [round(k * boxes[v][0], 4) for v in knots]
    g = [round(k * boxes[v][1], 4) for v in knots]
    v_min, v_max = knots[0], knots[-1]
    if cap is not None:
        v_min = max(v_min, cap.v_sag_min)
    from robot.lip import com_offset_end, mean_to_end_velocity, steady_state_foot_placement

    v_end = float(mean_to_end_velocity(v_max, base))
    u_top = float(steady_state_foot_placement(v_end, base))
    offset = abs(float(com_offset_end(v_end, u_top, base)))
    how = (
        f"measured: crowdsim envelope, robot/model/digit.xml, {len(speeds)} speeds x "
        f"{len(pairs)} (dth, v_lat) corners, {'+'.join(grid.modes)} for {grid.duration:g} s; "
        f"edges at the last safe grid value (x {k:g}); v_sag {knots[0]:g}..{v_max:g} m/s"
        + (f", backward capped at {cap.v_sag_min:g}" if cap is not None else "")
    )
    return replace(
        base,
        v_sag_min=round(v_min, 3),
        v_sag_max=round(v_max, 3),
        dth_max=max(f),
        v_lat_max=max(g),
        u_f_max=round(max(base.u_f_max, u_top + 0.02), 3),
        com_offset_max=round(max(base.com_offset_max, offset + 0.02), 3),
        dth_bound=SpeedBound(tuple(knots), tuple(f)),
        v_lat_bound=SpeedBound(tuple(knots), tuple(g)),
        source=how,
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


def _statement_re(name: str) -> re.Pattern:
    return re.compile(
        rf"^{name}: LocomotionLimits \| None = (?:None|LocomotionLimits\((?:.|\n)*?^\))$",
        re.MULTILINE,
    )


def _literal(value: object, width: int = 86) -> str:
    """Python source for a field value; a long string as parenthesised chunks of at most
    ``width`` characters (line length 100 at an indent of 8)."""
    if isinstance(value, SpeedBound):
        return (
            f"SpeedBound(\n        speeds={value.speeds!r},\n"
            f"        values={value.values!r},\n    )"
        )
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


def write_limits(
    limits: LocomotionLimits, path: Path | None = None, name: str | None = None
) -> Path:
    """Replace the ``MEASURED = ...`` statement of robot/limits.py (a box) or its
    ``REGION = ...`` (a region: ``limits.is_region``), nothing else.

    Raises ValueError if ``limits`` fails :func:`consistency_problems`."""
    name = name or ("REGION" if limits.is_region else "MEASURED")
    pattern = _statement_re(name)
    problems = consistency_problems(limits)
    if problems:
        raise ValueError("inconsistent limits: " + "; ".join(problems))
    path = path or Path(__file__).with_name("limits.py")
    text = path.read_text()
    if len(pattern.findall(text)) != 1:
        raise ValueError(f"{path}: no single '{name}: LocomotionLimits | None = ...' statement")
    changed = {
        f.name: getattr(limits, f.name)
        for f in fields(limits)
        if getattr(limits, f.name) != getattr(PUBLISHED, f.name) or f.name == "source"
    }
    # Double-quoted strings, one field per line: the file stays `ruff format` clean.
    body = "".join(f"    {k}={_literal(v)},\n" for k, v in changed.items())
    stmt = f"{name}: LocomotionLimits | None = LocomotionLimits(\n{body})"
    path.write_text(pattern.sub(lambda _m: stmt, text))
    return path


VALIDATION_SEED = 1000  # validation seeds start here: never used while tuning or measuring


def validation_commands(
    limits: LocomotionLimits, n: int, seed: int = VALIDATION_SEED
) -> list[tuple[float, float, float, str, int]]:
    """``n`` region-edge commands (v, dth, v_lat, mode, seed): a speed drawn uniformly in the
    region with the heading change and lateral speed at its bounds there (the corner of the
    region's box at that speed, the hardest point of it), held and stepped in turn, each on
    its own seed from ``seed`` on."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        v = float(rng.uniform(limits.v_sag_min, limits.v_sag_max))
        d, vl = float(limits.dth_limit(v)), float(limits.v_lat_limit(v))
        out.append((round(v, 4), round(d, 4), round(vl, 4), ("held", "stepped")[i % 2], seed + i))
    return out


def validate(
    limits: LocomotionLimits,
    n: int = 40,
    duration: float = 8.0,
    workers: int = 1,
    progress: Callable[[dict], None] | None = None,
    params: WalkerParams | None = None,
) -> list[dict]:
    """Trials of :func:`validation_commands` (odd seeds mirror the turn and lateral speed),
    walked with ``params`` (None: WalkerParams())."""
    jobs = [(*c, duration, None, params) for c in validation_commands(limits, n)]
    out: list[dict] = []
    if workers <= 1:
        for job in jobs:
            out.append(run_cell(job))
            if progress:
                progress(out[-1])
        return out
    with get_context("spawn").Pool(workers) as pool:
        for rec in pool.imap(run_cell, jobs):
            out.append(rec)
            if progress:
                progress(rec)
    return out
