"""Navigation, social and locomotion metrics of one episode (written to ``metrics.json``).

Everything is computed from the :class:`~crowdsim.recording.EpisodeRecord` (positions at the
0.4 s frames) plus the :class:`EpisodeLog` the runner keeps while stepping (contact events with
their attribution, solver timings, wall time). Robot-level metrics are keyed by robot id;
:func:`flatten_metrics` turns the nested dict into ``{"digit_0.success": ..., ...}`` rows.

Definitions (docs/scenarios.md repeats them):

- ``success``: the goal was reached (within the robot's tolerance) with no fall and no contact.
- ``time_to_goal``: first time within tolerance (s), ``None`` if never.
- ``path_length``: length of the executed CoM path at the 0.4 s frames (m).
- ``collisions``: contact onsets with pedestrians and obstacles. A person contact is
  ``robot_hit_person`` when the robot moved into the person: its velocity along the contact
  normal (towards the person) exceeds ``FAULT_SPEED`` and is at least the person's speed
  along it towards the robot (the larger share of the closing relative normal velocity);
  else ``person_hit_robot``. Touching a wall or obstacle is ``robot_hit_obstacle`` unless
  people pushed Digit into it: a person touched Digit within ``PUSH_WINDOW`` before, without
  Digit walking into them, and Digit's own plan did not move it towards the surface faster
  than ``FAULT_SPEED`` (``pushed_into_obstacle``, not at fault); another robot,
  ``robot_hit_robot`` (attributed as a person contact) or ``robot_hit_by_robot``
  (``robot_robot`` counts both). ``at_fault`` = robot_hit_person + robot_hit_obstacle +
  robot_hit_robot, reported apart from the rest; with the list of events.
- ``min_distance``: smallest centre-to-centre robot-pedestrian distance (m), on a grid of
  ``DENSE`` samples per step (positions linearly interpolated between frames);
  ``min_clearance`` the same minus both radii (surface to surface); ``min_robot_distance``
  the same to the other robots (``None`` with one robot); ``min_obstacle_clearance`` from the
  robot's disc to the nearest wall or obstacle edge (``None`` without obstacles).
- ``personal_space_intrusions``: Hall's proxemic zones on the clearance (surface distance):
  ``intimate`` < 0.45 m and ``personal`` < 1.2 m; for each, the number of entries and the
  time (s) spent inside.
- ``falls``: 1 if the robot fell (MuJoCo backend), else 0; ``fall_time`` (s) or ``None``;
  ``fell_without_contact``: it fell with no contact before the fall (the locomotion failed,
  nobody knocked it over).
- ``stl_robustness_velocity`` / ``stl_robustness_heading``: robustness of phi_vel and phi_dth
  (planners/stl.py: the training specifications and bounds) on the executed motion until goal
  or fall: per step, the CoM displacement along and across the robot's measured heading over
  T, and the measured heading change per step; CoM positions are first averaged over
  consecutive frames, which cancels walking's alternating lateral CoM sway.
- ``ade`` / ``fde``: robot CoM against the substituted pedestrian's ground truth at the frames
  where both exist (m); ``None`` without substitution.
- ``jerk``: mean |d^3 p / dt^3| of the CoM at the frames (m/s^3).
- ``path_length_ratio``: ``path_length`` over the straight distance from the first CoM to the
  goal, for a robot that reached it (>= 1; ``None`` otherwise). SocNavBench reports its inverse.
- ``path_irregularity``: the robot's total heading rotation on the executed path minus the
  least rotation that faces the goal from its first heading, per metre of path (rad/m;
  Guzzi et al. 2013, SocNavBench); ``None`` below ``MIN_PATH`` of path.
- ``mean_speed`` / ``max_speed`` (m/s) and ``mean_acceleration`` / ``max_acceleration``
  (m/s^2) of the CoM on the executed path, from the frames averaged over consecutive pairs
  (as for the STL signals: it cancels walking's alternating lateral sway).
- ``planner_ms`` / ``mpc_ms``: median wall time per step of the planner and the MPC (ms),
  leaving out the first call (it pays for compilation and warm-up; with one call, that one).
- ``real_time_factor`` (episode level): simulated seconds per wall-clock second.

Example:
    >>> import numpy as np
    >>> from crowdsim.recording import EpisodeRecord
    >>> rec = EpisodeRecord.empty(dt=0.4, n_steps=4, ped_ids=[1], robot_ids=["digit_0"])
    >>> track = rec.robots["digit_0"]
    >>> track.com[:] = np.stack([np.arange(5) * 0.4, np.zeros(5)], 1)
    >>> track.heading[:] = 0.0
    >>> track.goal[:] = [1.6, 0.0]
    >>> rec.ped_positions[:, 0] = [5.0, 5.0]
    >>> m = episode_metrics(rec, EpisodeLog(wall_time=1.0))
    >>> m["robots"]["digit_0"]["success"], round(m["robots"]["digit_0"]["path_length"], 2)
    (True, 1.2)
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from crowdsim.proximity import DENSE, INTIMATE, PERSONAL, ProximityMetrics, goal_distance
from crowdsim.recording import EpisodeRecord, frame_chunks
from robot.limits import ROBOT_RADIUS
from robot.lip import wrap_angle

__all__ = [
    "DENSE", "FAULT_SPEED", "INTIMATE", "PERSONAL", "PUSH_WINDOW", "ContactEvent", "EpisodeLog",
    "attribute_contact", "attribute_obstacle_contact", "episode_metrics", "flatten_metrics",
    "proximity_of", "robot_metrics",
]  # fmt: skip

# m/s: slower motion of the robot along the normal is not "moving into" anyone: the walking
# velocity the backends report (the MuJoCo robot's without its gait's sway, which alone is
# up to 0.4 m/s sideways: crowdsim.low_levels.GAIT_STEPS) varies by about 0.03 m/s stepping in
# place
FAULT_SPEED = 0.05
# s: a person who touched Digit this recently (and was not walked into) may have pushed it
# into a wall it touches now; people's shoves last 0.1-0.5 s and Digit's recovery steps
# take one to two 0.4 s steps to carry it the few centimetres to the wall
PUSH_WINDOW = 1.0
MIN_PATH = 0.1  # m: below it a path's irregularity (rotation per metre) is not defined


OBSTACLE_CONTACT_ID = -1  # ContactEvent.ped_id of a wall or obstacle
ROBOT_CONTACT_ID = -2  # ContactEvent.ped_id of another robot (named by ContactEvent.other)
AT_FAULT = ("robot_hit_person", "robot_hit_obstacle", "robot_hit_robot")


@dataclass
class ContactEvent:
    """One contact onset between a robot and a pedestrian, an obstacle or another robot."""

    time: float
    robot: str
    ped_id: int  # -1 for an obstacle, -2 for another robot
    # "robot_hit_person" | "person_hit_robot" | "robot_hit_obstacle" | "robot_hit_robot" |
    # "robot_hit_by_robot" | "pushed_into_obstacle"
    attribution: str
    robot_speed: float  # m/s towards the person (obstacle, robot) at onset
    person_speed: float  # m/s towards the robot at onset (the other robot's, for a robot)
    source: str = "pymunk"  # "pymunk" (2D world), "mujoco" (3D contact), "both", "lip"
    other: str = ""  # the other robot's id (robot contacts)

    def as_dict(self) -> dict[str, Any]:
        return dict(vars(self))


@dataclass
class EpisodeLog:
    """What the runner measures while stepping (beside the record)."""

    wall_time: float = 0.0  # s of wall-clock for the whole episode loop
    contacts: list[ContactEvent] = field(default_factory=list)
    planner_ms: dict[str, list[float]] = field(default_factory=dict)
    mpc_ms: dict[str, list[float]] = field(default_factory=dict)
    fall_time: dict[str, float] = field(default_factory=dict)
    goal_tolerance: dict[str, float] = field(default_factory=dict)
    robot_radius: dict[str, float] = field(default_factory=dict)
    mpc_status: dict[str, dict[str, int]] = field(default_factory=dict)
    # each robot's envelope (robot.limits.LocomotionLimits) for its STL robustness; a robot
    # not in it: DEFAULT_LIMITS
    limits: dict[str, Any] = field(default_factory=dict)


def attribute_contact(
    robot_pos: np.ndarray, robot_vel: np.ndarray, ped_pos: np.ndarray, ped_vel: np.ndarray
) -> tuple[str, float, float]:
    """Who hit whom, from each side's velocity along the contact normal at onset.

    The robot hit the person when it moved into them: its speed towards the person exceeds
    ``FAULT_SPEED`` and is at least the person's speed towards it (of the closing relative
    normal velocity, the robot's share is the larger). Returns (attribution, robot speed,
    person speed), speeds in m/s along the normal, positive towards the other.
    """
    n = np.asarray(ped_pos, float) - np.asarray(robot_pos, float)
    norm = float(np.linalg.norm(n))
    n = n / norm if norm > 1e-9 else np.zeros(2)
    robot_speed = float(np.dot(robot_vel, n))
    person_speed = float(np.dot(ped_vel, -n))
    moved_in = robot_speed > FAULT_SPEED and robot_speed >= person_speed
    who = "robot_hit_person" if moved_in else "person_hit_robot"
    return who, robot_speed, person_speed


def attribute_obstacle_contact(planned_speed: float, pushed: bool) -> str:
    """Who put Digit against a wall or obstacle: ``robot_hit_obstacle`` when its own plan
    moved it towards the surface (``planned_speed``, m/s along the inward normal, the MPC's
    first step) faster than ``FAULT_SPEED``, or when nobody pushed it (its own sway or
    stumble); ``pushed_into_obstacle`` when a person had just pushed it (``pushed``) and it
    did not walk there itself.

        >>> attribute_obstacle_contact(0.3, pushed=True), attribute_obstacle_contact(0.0, True)
        ('robot_hit_obstacle', 'pushed_into_obstacle')
    """
    if pushed and planned_speed <= FAULT_SPEED:
        return "pushed_into_obstacle"
    return "robot_hit_obstacle"


_SPECS: dict[Any, Any] = {}  # LocomotionLimits -> planners.stl.LocomotionSpecs


def _stl(
    com: np.ndarray, heading: np.ndarray, limits: Any = None
) -> tuple[float | None, float | None]:
    """Robustness of phi_vel and phi_dth (planners/stl.py) on the executed motion.

    Signals per step k -> k+1: the CoM displacement projected on the robot's measured heading
    (sagittal, lateral) over T, and the measured heading change per step. CoM positions (not
    headings) are first averaged over consecutive frames, which cancels walking's alternating
    lateral sway.
    """
    ok = ~np.isnan(com[:, 0]) & ~np.isnan(heading)
    pts, th = com[ok], np.unwrap(heading[ok])
    if pts.shape[0] < 3:
        return None, None
    import torch

    specs = _specs_of(limits)
    mid = 0.5 * (pts[1:] + pts[:-1])  # (T-1, 2): CoM averaged over frames k, k+1
    d = np.diff(mid, axis=0)  # displacement centred on frame k+1
    c, s = np.cos(th[1:-1]), np.sin(th[1:-1])
    step = specs.limits.step_time
    v_sag = (c * d[:, 0] + s * d[:, 1]) / step
    v_lat = (-s * d[:, 0] + c * d[:, 1]) / step
    dth = wrap_angle(np.diff(th))
    vel = torch.as_tensor(np.stack([v_sag, v_lat], -1), dtype=torch.float32)
    turn_signal = dth[:, None]
    if specs.limits.is_region:
        # the region bounds a turn by the speed: the larger of the speeds at the turn's two
        # frames (the bound falls with speed: the stricter one)
        vp = np.r_[v_sag[:1], v_sag, v_sag[-1:]]
        turn_signal = np.stack([dth, np.maximum(vp[:-1], vp[1:])], -1)
    turn = torch.as_tensor(turn_signal, dtype=torch.float32)
    return _always(specs.phi_vel, vel), _always(specs.phi_dth, turn)


def _specs_of(limits: Any) -> Any:
    """The STL specifications of an envelope (None: DEFAULT_LIMITS), built once each."""
    from planners.stl import LocomotionSpecs
    from robot.limits import DEFAULT_LIMITS

    limits = DEFAULT_LIMITS if limits is None else limits
    if limits not in _SPECS:
        _SPECS[limits] = LocomotionSpecs(limits)  # the training specs of that envelope
    return _SPECS[limits]


STL_CHUNK = 128  # steps per robustness evaluation (stlcgpp's Always holds (T, T) values)


def _always(formula: Any, signal: Any) -> float:
    """Robustness of an unbounded ``always`` formula over a long signal, in pieces.

    stlcgpp evaluates ``always`` over the whole signal with a (T, T) table: 4 GB and two
    minutes at T = 9000 steps. Its robustness at time 0 is the minimum over time of the
    pointwise robustness (exact min, no smoothing), so the minimum over pieces is the same
    number, bit for bit (tests/crowdsim/test_proximity.py checks it).
    """
    import torch

    n = int(signal.shape[0])
    starts = list(range(0, n, STL_CHUNK))
    if len(starts) > 1 and n - starts[-1] < 2:
        starts.pop()  # no one-step piece
    ends = starts[1:] + [n]
    values = [
        formula.robustness(signal[a:b], approx_method="true")
        for a, b in zip(starts, ends, strict=True)
    ]
    return float(torch.stack([torch.as_tensor(v).reshape(()) for v in values]).min())


def proximity_of(rec: EpisodeRecord, log: EpisodeLog, dense: int = DENSE) -> ProximityMetrics:
    """The distance metrics of a finished record, fed frame by frame (bounded memory)."""
    robots = {
        rid: (t.goal, log.goal_tolerance.get(rid, 0.5), log.robot_radius.get(rid, ROBOT_RADIUS))
        for rid, t in rec.robots.items()
    }
    acc = ProximityMetrics(robots, rec.ped_radius, rec.dt, dense)
    for rid in rec.robots:
        acc.note_fall(rid, log.fall_time.get(rid))
    coms = {rid: np.asarray(t.com, float) for rid, t in rec.robots.items()}
    for start, ped in frame_chunks(rec.ped_positions):
        for i in range(ped.shape[0]):
            acc.add_frame(ped[i], {rid: com[start + i] for rid, com in coms.items()})
    return acc


def _motion(executed: np.ndarray, dt: float) -> dict[str, float | None]:
    """Mean/max speed and acceleration of the sway-cancelled CoM (pairs of frames averaged)."""
    pts = executed[~np.isnan(executed[:, 0])]
    out: dict[str, float | None] = dict.fromkeys(
        ("mean_speed", "max_speed", "mean_acceleration", "max_acceleration")
    )
    if pts.shape[0] < 3:
        return out
    mid = 0.5 * (pts[1:] + pts[:-1])
    vel = np.diff(mid, axis=0) / dt
    speed = np.linalg.norm(vel, axis=1)
    out["mean_speed"], out["max_speed"] = float(speed.mean()), float(speed.max())
    if vel.shape[0] >= 2:
        acc = np.linalg.norm(np.diff(vel, axis=0), axis=1) / dt
        out["mean_acceleration"], out["max_acceleration"] = float(acc.mean()), float(acc.max())
    return out


def _irregularity(
    executed: np.ndarray, heading: np.ndarray, goal: np.ndarray, path_length: float
) -> float | None:
    """(total rotation - least rotation facing the goal) / path length, rad/m."""
    ok = ~np.isnan(executed[:, 0]) & ~np.isnan(heading)
    th = heading[ok]
    if path_length < MIN_PATH or th.size < 2 or np.isnan(goal).any():
        return None
    turns = np.diff(th)
    total = float(np.abs(wrap_angle(turns)).sum())
    to_goal = goal - executed[ok][0]
    bearing = math.atan2(float(to_goal[1]), float(to_goal[0])) - float(th[0])
    least = abs(wrap_angle(bearing))  # a float: libm's sin/cos, as before
    return max(0.0, total - least) / path_length


def robot_metrics(
    rec: EpisodeRecord,
    rid: str,
    log: EpisodeLog,
    dense: int = DENSE,
    proximity: ProximityMetrics | None = None,
) -> dict[str, Any]:
    """The robot-level metrics of robot ``rid`` (see the module docstring).

    ``proximity``: the distance metrics accumulated while the episode ran (the runner's);
    without it they are accumulated here from the record.
    """
    if proximity is None:
        proximity = proximity_of(rec, log, dense)
    track = rec.robots[rid]
    dt = rec.dt
    com = np.asarray(track.com, float)
    valid = ~np.isnan(com[:, 0])
    tol = log.goal_tolerance.get(rid, 0.5)
    goal = np.asarray(track.goal, float)
    d_goal = goal_distance(com, goal)
    reached_idx = np.flatnonzero(valid & (d_goal <= tol))
    reached = reached_idx.size > 0
    time_to_goal = float(rec.times[reached_idx[0]]) if reached else None
    fell = bool(track.fell)
    fall_time = log.fall_time.get(rid)
    # the executed path ends at the goal or the fall
    end = reached_idx[0] + 1 if reached else int(valid.sum())
    if fall_time is not None:
        end = min(end, int(math.floor(fall_time / dt + 1e-9)) + 1)
    end = max(end, 1)
    executed = com[:end]
    steps = np.diff(executed[~np.isnan(executed[:, 0])], axis=0)
    path_length = float(np.linalg.norm(steps, axis=1).sum()) if steps.size else 0.0

    near = proximity.robot(rid, end)  # distances on the dense grid

    events = [e for e in log.contacts if e.robot == rid]
    hit_person = sum(e.attribution == "robot_hit_person" for e in events)
    hit_obstacle = sum(e.attribution == "robot_hit_obstacle" for e in events)
    hit_robot = sum(e.attribution == "robot_hit_robot" for e in events)
    collisions = {
        "total": len(events),
        "at_fault": hit_person + hit_obstacle + hit_robot,
        "robot_hit_person": hit_person,
        "person_hit_robot": sum(e.attribution == "person_hit_robot" for e in events),
        "robot_hit_obstacle": hit_obstacle,
        "pushed_into_obstacle": sum(e.attribution == "pushed_into_obstacle" for e in events),
        "robot_robot": sum(e.ped_id == ROBOT_CONTACT_ID for e in events),
        "robot_hit_robot": hit_robot,
        "events": [e.as_dict() for e in events],
    }

    heading = np.asarray(track.heading, float)[:end]
    rho_vel, rho_dth = _stl(executed, heading, log.limits.get(rid))

    ade = fde = None
    if track.ground_truth is not None:
        gt = np.asarray(track.ground_truth, float)
        both = valid & ~np.isnan(gt[:, 0])
        both[end:] = False
        if both.any():
            err = np.linalg.norm(com[both] - gt[both], axis=1)
            ade, fde = float(err.mean()), float(err[-1])

    pts = executed[~np.isnan(executed[:, 0])]
    if pts.shape[0] >= 4:
        jerk = float(np.linalg.norm(np.diff(pts, n=3, axis=0), axis=1).mean() / dt**3)
    else:
        jerk = 0.0

    first = com[valid][0] if valid.any() else None
    straight = float(np.linalg.norm(goal - first)) if first is not None else math.nan
    ratio = path_length / straight if reached and straight > 1e-9 else None
    irregularity = _irregularity(
        executed, np.asarray(track.heading, float)[:end], goal, path_length
    )

    def _median_after_first(values: list[float] | None) -> float | None:
        if not values:
            return None
        return float(np.median(values[1:] if len(values) > 1 else values))

    return {
        "success": bool(reached and not fell and not events),
        "reached_goal": bool(reached),
        "time_to_goal": time_to_goal,
        "path_length": path_length,
        "collisions": collisions,
        "min_distance": near["min_distance"],
        "min_clearance": near["min_clearance"],
        "min_robot_distance": _min_robot_distance(rec, rid, end, dense),
        "min_obstacle_clearance": _min_obstacle_clearance(rec, rid, end, dense),
        "personal_space_intrusions": near["personal_space_intrusions"],
        "falls": int(fell),
        "fall_time": fall_time,
        "fell_without_contact": fell
        and not any(fall_time is None or e.time <= fall_time + 1e-9 for e in events),
        "stl_robustness_velocity": rho_vel,
        "stl_robustness_heading": rho_dth,
        "ade": ade,
        "fde": fde,
        "jerk": jerk,
        "path_length_ratio": ratio,
        "path_irregularity": irregularity,
        **_motion(executed, dt),
        "planner_ms": _median_after_first(log.planner_ms.get(rid)),
        "mpc_ms": _median_after_first(log.mpc_ms.get(rid)),
        "mpc_status": dict(log.mpc_status.get(rid, {})),
    }


def _dense(a: np.ndarray, dense: int) -> np.ndarray:
    """Linear interpolation of (T, ...) frames onto (T-1)*dense+1 samples (NaN propagates);
    robot tracks only (the pedestrians' distances are accumulated, crowdsim/proximity.py)."""
    t = a.shape[0]
    if t < 2:
        return a
    s = np.linspace(0.0, t - 1, (t - 1) * dense + 1)
    i0 = np.minimum(np.floor(s).astype(int), t - 2)
    w = (s - i0).reshape((-1,) + (1,) * (a.ndim - 1))
    return a[i0] * (1 - w) + a[i0 + 1] * w


def _min_robot_distance(rec: EpisodeRecord, rid: str, end: int, dense: int) -> float | None:
    """Smallest CoM distance (m) to another robot until this one's goal or fall; None alone."""
    com = _dense(np.asarray(rec.robots[rid].com, float)[:end], dense)
    best = math.inf
    for other, track in rec.robots.items():
        if other == rid:
            continue
        d = np.linalg.norm(_dense(np.asarray(track.com, float)[:end], dense) - com, axis=1)
        if np.isfinite(d).any():
            best = min(best, float(np.nanmin(d)))
    return best if math.isfinite(best) else None


def _min_obstacle_clearance(rec: EpisodeRecord, rid: str, end: int, dense: int) -> float | None:
    """Smallest distance (m) from the robot's disc to a wall or obstacle edge until its goal
    or fall (negative: overlapping the line); None in a scene without obstacles."""
    segs = np.asarray(rec.obstacles, float).reshape(-1, 2, 2)
    com = _dense(np.asarray(rec.robots[rid].com, float)[:end], dense)
    com = com[np.isfinite(com).all(axis=1)]
    if segs.shape[0] == 0 or com.shape[0] == 0:
        return None
    a, ab = segs[None, :, 0], segs[None, :, 1] - segs[None, :, 0]
    length2 = np.maximum((ab * ab).sum(-1), 1e-18)
    best = math.inf
    for chunk in np.array_split(com, max(1, com.shape[0] // 2048)):  # bounded memory
        rel = chunk[:, None] - a
        t = np.clip((rel * ab).sum(-1) / length2, 0.0, 1.0)
        best = min(best, float(np.linalg.norm(rel - t[..., None] * ab, axis=-1).min()))
    return best - float(rec.robots[rid].radius)


def episode_metrics(
    rec: EpisodeRecord, log: EpisodeLog, proximity: ProximityMetrics | None = None
) -> dict[str, Any]:
    """All metrics of an episode: episode-level keys plus ``robots: {id: {...}}``.

    ``proximity`` as in :func:`robot_metrics` (one pass over the record when not given).
    """
    if proximity is None:
        proximity = proximity_of(rec, log)
    sim_time = float(rec.times[-1] - rec.times[0]) if rec.n_frames > 1 else 0.0
    rtf = sim_time / log.wall_time if log.wall_time > 0 else None
    return {
        "simulated_time": sim_time,
        "steps": rec.n_frames - 1,
        "wall_time": log.wall_time,
        "real_time_factor": rtf,
        "pedestrians": proximity.pedestrians,
        "robots": {rid: robot_metrics(rec, rid, log, proximity=proximity) for rid in rec.robots},
    }


def flatten_metrics(metrics: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested metrics -> one flat row: ``robots.digit_0.collisions.total`` becomes
    ``digit_0.collisions.total``; event lists are dropped (they are not scalars)."""
    out: dict[str, Any] = {}
    for key, value in metrics.items():
        name = f"{prefix}{key}" if prefix or key != "robots" else ""
        if isinstance(value, Mapping):
            out.update(flatten_metrics(value, f"{name}." if name else ""))
        elif isinstance(value, list):
            continue
        else:
            out[name] = value
    return out
