"""Commands that change every step, inside a region: the envelope's validation of them.

A step planner re-plans every step, and its first command can differ from the last one by
anything its bounds allow: a new speed (the walker takes at most ``max_speed_step`` = 0.4
m/s of it per step), a new heading change and lateral speed inside the region at that speed
and, for a region with change bounds, within them of the last (robot/mpc/rate_rows.py; the
smaller of the bounds at the two steps' speeds).
:func:`changing_commands` draws such sequences at random, half of the steps at the extremes
of what is allowed (the worst case: bang-bang, as an MPC at its bounds commands);
:func:`validate_changing` walks them in MuJoCo on seeds never used for measuring.

Example:
    >>> import numpy as np
    >>> from robot.limits import REGION
    >>> c = changing_commands(REGION, np.random.default_rng(0), 20)
    >>> c.shape, bool(all(REGION.contains(*row) for row in c))
    ((20, 3), True)
"""

from __future__ import annotations

from collections.abc import Callable
from multiprocessing import get_context

import numpy as np

from robot.envelope import BASELINE_SPEED, BASELINE_STEPS
from robot.gait import WalkerParams
from robot.limits import LocomotionLimits
from robot.trials import STEP, run_trial

CHANGING_SEED = 2000  # validation seeds of changing commands start here (never measured on)
SPEED_STEP = 0.4  # m/s: the largest change of speed per step the walker takes (WalkerParams)


def changing_commands(
    limits: LocomotionLimits, rng: np.random.Generator, n_steps: int, extreme: float = 0.5
) -> np.ndarray:
    """``n_steps`` commands (v_sag, dth, v_lat), each inside ``limits`` at its own speed and
    within the change bounds of the one before; a step's turn and lateral speed are drawn
    uniformly in what is allowed, or (probability ``extreme``) at one end of it."""
    out = np.zeros((n_steps, 3))
    v, dth, vl = BASELINE_SPEED, 0.0, 0.0
    target = v
    for k in range(n_steps):
        if k % 5 == 0:  # a new speed target every 2 s, reached at up to 0.4 m/s per step
            target = float(rng.uniform(limits.v_sag_min, limits.v_sag_max))
        v_before = v
        v = float(np.clip(v + np.clip(target - v, -SPEED_STEP, SPEED_STEP),
                          limits.v_sag_min, limits.v_sag_max))  # fmt: skip
        # the change bounds at both speeds, the smaller (as the MPC's rows)
        r_dth = float(min(limits.dth_change_limit(v), limits.dth_change_limit(v_before)))
        r_lat = float(min(limits.v_lat_change_limit(v), limits.v_lat_change_limit(v_before)))
        values = []
        for prev, bound, rate in (
            (dth, float(limits.dth_limit(v)), r_dth),
            (vl, float(limits.v_lat_limit(v)), r_lat),
        ):
            lo, hi = max(-bound, prev - rate), min(bound, prev + rate)
            if lo > hi:  # the speed's bound is tighter than the change allows: the bound wins
                lo = hi = float(np.clip(prev, -bound, bound))
            if rng.random() < extreme:
                values.append(lo if rng.random() < 0.5 else hi)
            else:
                values.append(float(rng.uniform(lo, hi)))
        dth, vl = values
        out[k] = (v, dth, vl)
    return out


def _run(args: tuple[LocomotionLimits, int, float, WalkerParams | None]) -> dict:
    limits, seed, duration, params = args
    commands = changing_commands(limits, np.random.default_rng(seed), int(round(duration / STEP)))
    # from steady walking, as the envelope's trials (2 s at 0.3 m/s after the weight shift)
    baseline = np.tile([BASELINE_SPEED, 0.0, 0.0], (BASELINE_STEPS, 1))
    r = run_trial(np.vstack([baseline, commands]), seed=seed, params=params)
    return {
        "mode": "changing",
        "seed": seed,
        "fell": r.fell,
        "fall_time": r.fall_time,
        "fall_reason": r.fall_reason,
        "speed_error": r.speed_error,
        "mean_speed": r.mean_speed,
        "pelvis_yaw_pp": r.pelvis_yaw_pp,
        "max_joint_speed_ratio": r.max_joint_speed_ratio,
        "max_speed": float(np.max(commands[:, 0])),
        "max_dth_change": float(np.max(np.abs(np.diff(commands[:, 1])))),
        "max_v_lat_change": float(np.max(np.abs(np.diff(commands[:, 2])))),
    }


def validate_changing(
    limits: LocomotionLimits,
    n: int = 20,
    duration: float = 20.0,
    workers: int = 1,
    progress: Callable[[dict], None] | None = None,
    seed: int = CHANGING_SEED,
    params: WalkerParams | None = None,
) -> list[dict]:
    """``n`` trials of :func:`changing_commands` of ``duration`` s, seeds ``seed`` on, walked
    with ``params`` (None: WalkerParams())."""
    jobs = [(limits, seed + i, duration, params) for i in range(n)]
    out: list[dict] = []
    if workers <= 1:
        for job in jobs:
            out.append(_run(job))
            if progress:
                progress(out[-1])
        return out
    with get_context("spawn").Pool(workers) as pool:
        for rec in pool.imap(_run, jobs):
            out.append(rec)
            if progress:
                progress(rec)
    return out
