"""The envelope's trials of speeding up out of a turn, and the turn bound they give.

The held trials of robot/envelope.py start each corner's turn at the start of the speed ramp
and the changing trials (robot/envelope_changes.py) stay at their speed.  Neither walks what a
planner does after a sharp slow turn: speed up while the turn winds down, as fast as the
change bounds let it.  The slow test's seed 7 (tests/robot/test_digit_walk.py) fell so: 8 steps
at 0.36 m/s turning 0.397 rad/step, then 0.2 m/s per step to 1.0 m/s with the turn wound down
at the change bound; the pelvis yaw ran away at 0.9 m/s.

:func:`ramp_commands_from` walks that case, harder: the turn winds down towards the faster
speed's corner (same sign), not towards straight.  At each region speed ``v0`` whose turn
bound is larger than at a faster one, for each candidate scale ``s`` of ``RAMP_SCALES``, Digit
holds (s f(v0), g(v0)) for ``RAMP_HOLD`` steps, then speeds up 0.2 m/s per step to each faster
region speed (the turn and lateral speed inside the candidate region and its change bounds at
every step), and holds that.  :func:`ramp_scales` gives per ``v0`` the largest scale under
which every ramp from it held, and every larger one fell or none was larger;
:func:`with_ramp_bounds` puts s f(v0) into the region's turn bound at v0.

Example:
    >>> from robot.limits import REGION
    >>> c = ramp_commands_from(REGION, 0.3, 1.0, 1.0, 1.0)
    >>> c.shape[1], bool(all(REGION.contains(*row) for row in c[5:]))
    (3, True)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from multiprocessing import get_context

import numpy as np

from robot.envelope import BASELINE_SPEED, BASELINE_STEPS
from robot.gait import WalkerParams
from robot.limits import LocomotionLimits, SpeedBound
from robot.trials import run_trial

# candidate scales of the turn bound at the slow speed: the first RAMP_ALWAYS at every slow
# speed, the smaller ones only at a slow speed where every scale so far had a fall
RAMP_SCALES = (1.0, 0.9, 0.8, 0.7, 0.6, 0.5)
RAMP_ALWAYS = 3
RAMP_HOLD = 8  # steps of the slow corner before speeding up (seed 7: 8)
RAMP_AFTER = 8  # steps at the faster speed
RAMP_SEEDS = (2, 3)  # the second mirrored
SPEED_RAMP = 0.2  # m/s per step (as robot.trials.random_commands)


def scaled_region(limits: LocomotionLimits, v0: float, scale: float) -> LocomotionLimits:
    """``limits`` with its turn bound at the knot ``v0`` scaled by ``scale``."""
    f = limits.dth_bound
    if f is None or scale == 1.0:
        return limits
    values = tuple(round(b * scale, 4) if v == v0 else b
                   for v, b in zip(f.speeds, f.values, strict=True))  # fmt: skip
    return replace(limits, dth_bound=SpeedBound(f.speeds, values))


def ramp_commands_from(
    limits: LocomotionLimits, v0: float, v1: float, scale: float, sign: float
) -> np.ndarray:
    """Baseline walking, the corner (scale f(v0), g(v0)) held at v0 (reached at 0.2 m/s per
    step), then 0.2 m/s per step up to v1 with the turn and lateral speed moved towards v1's
    corner inside the candidate region and its change bounds, then v1's corner held."""
    region = scaled_region(limits, v0, scale)
    rows = [(BASELINE_SPEED, 0.0, 0.0)] * BASELINE_STEPS
    corner = sign * np.array([float(region.dth_limit(v0)), float(region.v_lat_limit(v0))])
    vc = BASELINE_SPEED
    while abs(vc - v0) > 1e-9:
        vc += float(np.clip(v0 - vc, -SPEED_RAMP, SPEED_RAMP))
        rows.append((vc, *corner))
    rows += [(v0, *corner)] * RAMP_HOLD
    target = sign * np.array([float(region.dth_limit(v1)), float(region.v_lat_limit(v1))])
    prev, n_after = corner, 0
    while n_after < RAMP_AFTER:
        v_before = vc
        vc += float(np.clip(v1 - vc, -SPEED_RAMP, SPEED_RAMP))
        r = np.array([min(region.dth_change_limit(vc), region.dth_change_limit(v_before)),
                      min(region.v_lat_change_limit(vc), region.v_lat_change_limit(v_before))],
                     float)  # fmt: skip
        bound = np.array([float(region.dth_limit(vc)), float(region.v_lat_limit(vc))])
        turn = np.clip(np.clip(target, prev - r, prev + r), -bound, bound)
        rows.append((vc, *turn))
        prev = turn
        n_after += abs(vc - v1) < 1e-9
    return np.array(rows)


def ramp_cells(
    limits: LocomotionLimits, scales: tuple[float, ...] = RAMP_SCALES[:RAMP_ALWAYS]
) -> list[tuple[float, float, float, int]]:
    """(v0, v1, scale, seed) of the ramp trials: from every region speed v0 (the backward
    knot below the backward bound included, as robot.envelope_changes.change_cells) to every
    faster one v1 whose turn bound is smaller (the turn must wind down)."""
    f = limits.dth_bound
    if f is None:
        return []
    speeds = [v for v in f.speeds if limits.v_sag_min - 0.05 <= v <= limits.v_sag_max]
    out = []
    for v0 in speeds:
        faster = [v for v in speeds if v > v0 and limits.dth_limit(v) < limits.dth_limit(v0)]
        for scale in scales:
            for v1 in faster:
                for seed in RAMP_SEEDS:
                    out.append((v0, v1, scale, seed))
    return out


def run_ramp(args: tuple) -> dict:
    """One ramp trial: (limits, v0, v1, scale, seed[, params]) -> its record (odd seeds
    mirrored; params: the WalkerParams, None: the defaults)."""
    limits, v0, v1, scale, seed, *rest = args
    commands = ramp_commands_from(limits, v0, v1, scale, -1.0 if seed % 2 else 1.0)
    r = run_trial(commands, seed=seed, params=rest[0] if rest else None)
    return {
        "v0": v0, "v1": v1, "scale": scale, "seed": seed, "fell": r.fell,
        "fall_time": r.fall_time, "fall_reason": r.fall_reason,
        "speed_error": r.speed_error, "max_joint_speed_ratio": r.max_joint_speed_ratio,
        "pelvis_yaw_pp": r.pelvis_yaw_pp,
    }  # fmt: skip


def measure_ramps(
    limits: LocomotionLimits,
    workers: int = 1,
    progress: Callable[[dict], None] | None = None,
    params: WalkerParams | None = None,
) -> list[dict]:
    """Run :func:`ramp_cells` on ``limits``, then the smaller scales one by one at the slow
    speeds where every scale so far had a fall; one record per trial (walked with ``params``,
    None: WalkerParams())."""
    pool = get_context("spawn").Pool(workers) if workers > 1 else None
    out: list[dict] = []

    def run(cells: list[tuple]) -> None:
        jobs = [(limits, *cell, params) for cell in cells]
        for rec in pool.imap(run_ramp, jobs) if pool else map(run_ramp, jobs):
            out.append(rec)
            if progress:
                progress(rec)

    run(ramp_cells(limits))
    for scale in RAMP_SCALES[RAMP_ALWAYS:]:
        failing = {v0 for v0, s in ramp_scales(out).items() if s == 0.0}
        run([c for c in ramp_cells(limits, (scale,)) if c[0] in failing])
    if pool:
        pool.close()
    return out


def ramp_scales(ramps: list[dict]) -> dict[float, float]:
    """Per slow speed v0, the largest measured scale under which no ramp from v0 fell, nor
    under any smaller measured scale (0.0 where every scale had a fall)."""
    out = {}
    for v0 in sorted({t["v0"] for t in ramps}):
        scales = sorted({t["scale"] for t in ramps if t["v0"] == v0})
        best = 0.0
        for s in scales:
            if any(t["fell"] for t in ramps if t["v0"] == v0 and t["scale"] <= s):
                break
            best = s
        out[v0] = best
    return out


def with_ramp_bounds(region: LocomotionLimits, ramps: list[dict]) -> LocomotionLimits:
    """``region`` with its turn bound at each ramp start speed scaled by :func:`ramp_scales`
    (unchanged without ramp trials)."""
    if not ramps:
        return region
    scales = ramp_scales(ramps)
    for v0, s in scales.items():
        region = scaled_region(region, v0, s)
    told = ", ".join(f"{s:g} at {v0:g}" for v0, s in scales.items())
    return replace(
        region,
        source=f"{region.source}; turn bound scaled by speeding-up trials (from a slow "
        f"speed's corner, {len(ramps)} trials): {told} m/s",
    )
