"""Walking trials of Digit alone: a per-step command sequence in, falls and tracking out.

A trial resets :class:`robot.sim.DigitSim`, perturbs the initial root velocity with the seed
(so repeats over seeds differ), waits for the weight shift, then applies one command per
0.4 s walking step and measures each step. Metrics:

- ``mean_speed``: mean over walking steps of the CoM displacement along the step's mean
  commanded heading divided by T;
- ``speed_error``: mean over steps of |measured step speed - command of the step before|. The
  end-of-step momentum is set by the foot placement of the step before (the ALIP's, and the
  LIP step map's, one-step delay), so step j answers the command of step j - 1;
- ``heading_error``: mean over steps of |pelvis yaw - commanded heading| at step ends;
- ``real_time_factor``: simulated seconds per wall-clock second;
- ``pelvis_yaw_pp``: largest peak-to-peak, over walking steps after the first two, of the
  pelvis yaw minus the controller's yaw reference (the heading ramped through the step), rad;
- ``max_joint_speed_ratio``: largest |joint speed| / the joint's speed limit while walking
  (``joint_speed_ratio`` per joint), sampled at every 1 ms tick.

Example:
    >>> import numpy as np
    >>> from robot.trials import run_trial
    >>> r = run_trial(np.tile([0.3, 0.0, 0.0], (5, 1)), seed=0)
    >>> r.fell
    False
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np

from robot.gait import WalkerParams
from robot.limits import DEFAULT_LIMITS, LocomotionLimits
from robot.lip import wrap_angle
from robot.sim import DigitSim

STEP = 0.4  # s


@dataclass
class TrialResult:
    """Outcome of one walking trial (SI units; per-step arrays as lists for JSON)."""

    fell: bool
    fall_time: float | None
    fall_reason: str | None
    mean_speed: float
    speed_error: float
    heading_error: float
    real_time_factor: float
    duration: float
    step_speed: list[float] = field(default_factory=list)
    commands: list[list[float]] = field(default_factory=list)
    com_xy: list[list[float]] = field(default_factory=list)
    yaw: list[float] = field(default_factory=list)
    total_turn: float = 0.0
    pelvis_yaw_pp: float = 0.0
    max_joint_speed_ratio: float = 0.0
    joint_speed_ratio: dict[str, float] = field(default_factory=dict)
    footsteps: list[list[float]] = field(default_factory=list)
    bodies: list[list[list[float]]] = field(default_factory=list)

    def summary(self) -> dict:
        d = asdict(self)
        for k in (
            "step_speed",
            "commands",
            "com_xy",
            "yaw",
            "footsteps",
            "bodies",
            "joint_speed_ratio",
        ):
            d.pop(k)
        return d


def ramp_commands(v: float, dth: float, v_lat: float, n_steps: int, dv: float = 0.2) -> np.ndarray:
    """Constant command reached from rest with |change of speed| <= dv per step."""
    out = np.zeros((n_steps, 3))
    vc = 0.0
    for k in range(n_steps):
        vc += float(np.clip(v - vc, -dv, dv))
        out[k] = (vc, dth, v_lat)
    return out


def random_commands(
    rng: np.random.Generator,
    n_steps: int,
    limits: LocomotionLimits = DEFAULT_LIMITS,
    hold: tuple[int, int] = (5, 15),
    dv: float = 0.2,
    margin: float = 1.0,
) -> np.ndarray:
    """Seeded piecewise-constant commands inside ``limits`` (x margin), ramped by dv per step.

    Each target (sagittal speed, heading change, lateral speed) is held 5-15 steps; the speed
    is ramped so that it changes at most ``dv`` per step (as a step planner would). Turn and
    lateral speed are drawn inside the region's bounds at the target speed, and every step's
    are clipped to the bounds at its ramped speed (every command is inside the region) and,
    for a region with change bounds, to within them of the step before (the smaller of the
    bounds at both speeds, as the MPC's rows: robot/mpc/rate_rows.py).
    """
    out = np.zeros((n_steps, 3))
    vc, k = 0.0, 0
    target = np.zeros(3)
    prev = np.zeros(3)
    while k < n_steps:
        v = rng.uniform(limits.v_sag_min, limits.v_sag_max) * margin
        # the turn and lateral bounds of the region at that speed (the box: dth_max, v_lat_max)
        dth_max, v_lat_max = float(limits.dth_limit(v)), float(limits.v_lat_limit(v))
        target = np.array(
            [
                v,
                rng.uniform(-dth_max, dth_max) * margin,
                rng.uniform(-v_lat_max, v_lat_max) * margin * (rng.random() < 0.3),
            ]
        )
        for _ in range(int(rng.integers(hold[0], hold[1] + 1))):
            if k >= n_steps:
                break
            vc += float(np.clip(target[0] - vc, -dv, dv))
            d_lim, l_lim = float(limits.dth_limit(vc)), float(limits.v_lat_limit(vc))
            r = np.array([min(limits.dth_change_limit(vc), limits.dth_change_limit(prev[0])),
                          min(limits.v_lat_change_limit(vc), limits.v_lat_change_limit(prev[0]))],
                         float)  # fmt: skip
            turn = np.clip(target[1:], prev[1:] - r, prev[1:] + r)
            out[k] = (vc, np.clip(turn[0], -d_lim, d_lim), np.clip(turn[1], -l_lim, l_lim))
            prev = out[k].copy()
            k += 1
    return out


def run_trial(
    commands: np.ndarray,
    seed: int = 0,
    sim: DigitSim | None = None,
    perturb: float = 0.05,
    push: tuple[float, tuple[float, float, float], float] | None = None,
    progress: Callable[[int], None] | None = None,
    record_bodies: bool = False,
    heading: float | None = None,
    params: WalkerParams | None = None,
) -> TrialResult:
    """Walk ``commands`` (n_steps x [v_sag, dth, v_lat]) from standing; stop at a fall.

    ``push`` = (time after walking starts, force N, duration s) applies one external push at
    the pelvis (disturbance tests only). ``progress(k)`` is called after each step;
    ``record_bodies`` keeps the robot's body positions at every step end (for filmstrips);
    ``heading`` fixes the initial heading (default: drawn from the seed); ``params`` are the
    walking controller's settings when no ``sim`` is given (default: WalkerParams()).
    """
    commands = np.asarray(commands, dtype=float).reshape(-1, 3)
    sim = sim or DigitSim(seed=seed, n_pedestrian_slots=1, params=params)
    rng = np.random.default_rng(seed)
    heading0 = float(rng.uniform(-math.pi, math.pi))  # drawn always: same stream either way
    if heading is not None:
        heading0 = float(heading)
    sim.reset(0.0, 0.0, heading0)
    # Initial root velocity perturbation: the only randomness of a trial.
    sim.data.qvel[0:2] += rng.normal(0.0, perturb, size=2)
    wall = time.perf_counter()
    sim.advance(sim.start_delay)
    # Joint speeds count from the first walking step: the root-velocity kick at reset can
    # flap an ankle past its limit while standing (seed 1008: 1.18x for 0.03 s).
    sim.reset_joint_speed_peak()
    com_prev = sim.com_position()[:2]
    heading_cmd = heading0
    speeds, yaw_err, com_xy, yaws = [], [], [com_prev.tolist()], [sim.heading_unwrapped()]
    robot_bodies = [b for b in range(sim.model.nbody) if sim.model.body_rootid[b] == sim.map.pelvis]
    bodies: list[list[list[float]]] = []
    for k, (v, dth, vl) in enumerate(commands):
        sim.set_command(v, dth, vl)
        if push is not None and push[0] >= k * STEP and push[0] < (k + 1) * STEP:
            sim.advance(round(push[0] - k * STEP, 3))
            sim.push(push[1], push[2])
            sim.advance(round((k + 1) * STEP - push[0], 3))
        else:
            sim.advance(STEP)
        if sim.fell:
            break
        mid = heading_cmd + 0.5 * dth
        heading_cmd += dth
        com = sim.com_position()[:2]
        speeds.append(float(np.array([math.cos(mid), math.sin(mid)]) @ (com - com_prev)) / STEP)
        com_prev = com
        yaw_err.append(abs(wrap_angle(sim.heading() - heading_cmd)))
        com_xy.append(com.tolist())
        yaws.append(sim.heading_unwrapped())
        if record_bodies:
            bodies.append(sim.data.xpos[robot_bodies].tolist())
        if progress is not None:
            progress(k)
    wall = time.perf_counter() - wall
    ratios = sim.joint_speed_ratios()
    n = len(speeds)
    errs = [abs(speeds[j] - commands[j - 1, 0]) for j in range(2, n)]
    return TrialResult(
        fell=bool(sim.fell),
        fall_time=None if sim.fall_time is None else sim.fall_time - sim.start_delay,
        fall_reason=sim.fall_reason,
        mean_speed=float(np.mean(speeds)) if speeds else 0.0,
        speed_error=float(np.mean(errs)) if errs else 0.0,
        heading_error=float(np.mean(yaw_err)) if yaw_err else 0.0,
        real_time_factor=float(sim.time / wall) if wall > 0 else float("inf"),
        duration=float(sim.time - sim.start_delay),
        step_speed=speeds,
        commands=commands.tolist(),
        com_xy=com_xy,
        yaw=yaws,
        total_turn=float(sim.heading_unwrapped() - heading0),
        pelvis_yaw_pp=float(max(sim.controller.yaw_error_pp[2:], default=0.0)),
        max_joint_speed_ratio=max(ratios.values()),
        joint_speed_ratio=ratios,
        footsteps=[[f.time - sim.start_delay, f.x, f.y, f.yaw] for f in sim.footsteps],
        bodies=bodies,
    )
