"""The world's substep after the model has spoken, as numba kernels (no Python per body).

:func:`advance_bodies` turns a model's drive (velocities, kinematic flags, presence) into
Pymunk body states, steps the space through :mod:`crowdsim._chipmunk_native`, reads the bodies
back into the crowd arrays, puts back discs that crossed a wall and lists the contacts.
:func:`finish_substep` runs after the model's ``sync``: pedestrians leaving at their goal and
the geometric robot contacts. The arithmetic is the one the world did in numpy before (same
operations in the same order, no fastmath), so trajectories are bitwise unchanged.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from crowdsim._chipmunk_native import (
    arbiter_rows,
    bool_pointer,
    f64_pointer,
    i64_pointer,
    step_space,
    uintp_pointer,
)
from crowdsim.pedestrians.grid import uncross_walls
from crowdsim.pedestrians.orca import plan_velocities as orca_velocities
from crowdsim.pedestrians.social_force import plan_velocities as social_force_velocities

_CODE_ROBOT = -1
_CODE_STATIC = -2
_CODE_UNKNOWN = -3


@numba.njit(cache=True)
def _code_of(body_id, lookup_ids, lookup_code):
    """Pedestrian index of a Pymunk body id, or -1 robot, -2 static, -3 unknown."""
    k = np.searchsorted(lookup_ids, body_id)
    if k < lookup_ids.size and lookup_ids[k] == body_id:
        return lookup_code[k]
    return _CODE_UNKNOWN


_TOUCH = 0.02  # m: a pedestrian this close to a robot's disc pushes it


@numba.njit(cache=True)
def _touches_a_robot(p, reach, disc_state):  # pragma: no cover - compiled
    for j in range(disc_state.shape[0]):
        if math.hypot(p[0] - disc_state[j, 0], p[1] - disc_state[j, 1]) < reach + _TOUCH:
            return True
    return False


@numba.njit(cache=True)
def advance_bodies(
    addr, values, got, before, rows_ped, ped_index, rows_robot, robot_index, park,
    position, velocity, mass, radius, ids, crowd_active,
    command, kinematic, drive_active, target,
    robot_now, robot_next, segments4, wall_radius, dt, max_force, robot_radius, lookup_ids,
    lookup_code,
    pairs_out, walls_out, rows_disc, disc_state,
):  # fmt: skip
    """One Pymunk substep of the crowd (in place on position, velocity, crowd_active).

    ``values`` is the NativeSpace's (n_bodies * 6) set array, ``got`` (n_bodies, 4) and
    ``before`` (n, 2) scratch. Reactive pedestrians get their ``command`` velocity as the force
    that reaches it within dt (they keep their contact-corrected velocity), its norm capped at
    ``max_force`` while they touch a robot's disc (of ``robot_radius``; a person pushes a robot
    no harder than a human push); kinematic ones and
    robots get positions and velocities directly; absent ones wait at ``park``. The robots'
    dynamic discs (``rows_disc``, robot order) keep their own state ``disc_state`` (m, 4),
    updated in place.
    Returns (non-finite commands zeroed, wall corrections, and :func:`list_contacts`' counts).
    """
    n = position.shape[0]
    nan_events = 0
    for i in range(n):
        if not (math.isfinite(command[i, 0]) and math.isfinite(command[i, 1])):
            command[i, 0] = 0.0  # never let a NaN into the physics: stop, count it
            command[i, 1] = 0.0
            nan_events += 1
    vals = values.reshape(-1, 6)
    vals[:] = 0.0
    for k in range(rows_ped.size):
        r = rows_ped[k]
        i = ped_index[k]
        if drive_active[i]:
            vals[r, 0] = position[i, 0]
            vals[r, 1] = position[i, 1]
            if kinematic[i]:
                vals[r, 2] = command[i, 0]
                vals[r, 3] = command[i, 1]
            else:
                vals[r, 2] = velocity[i, 0]
                vals[r, 3] = velocity[i, 1]
                fx = mass[i] * (command[i, 0] - velocity[i, 0]) / dt
                fy = mass[i] * (command[i, 1] - velocity[i, 1]) / dt
                norm = math.hypot(fx, fy)
                if norm > max_force and _touches_a_robot(position[i], radius[i] + robot_radius,
                                                         disc_state):  # fmt: skip
                    fx *= max_force / norm
                    fy *= max_force / norm
                vals[r, 4] = fx
                vals[r, 5] = fy
        else:
            vals[r, 0] = park[i, 0]
            vals[r, 1] = park[i, 1]
    for k in range(rows_robot.size):
        r = rows_robot[k]
        j = robot_index[k]
        vals[r, 0] = robot_now[j, 0]
        vals[r, 1] = robot_now[j, 1]
        vals[r, 2] = (robot_next[j, 0] - robot_now[j, 0]) / dt
        vals[r, 3] = (robot_next[j, 1] - robot_now[j, 1]) / dt
    for j in range(rows_disc.size):
        r = rows_disc[j]
        for c in range(4):
            vals[r, c] = disc_state[j, c]
    step_space(addr, dt, got)
    for j in range(rows_disc.size):
        r = rows_disc[j]
        for c in range(4):
            disc_state[j, c] = got[r, c]

    before[:] = position
    movable = np.empty(n, np.bool_)
    for k in range(rows_ped.size):
        i = ped_index[k]
        movable[i] = drive_active[i] and not kinematic[i]
        if movable[i]:
            r = rows_ped[k]
            position[i, 0] = got[r, 0]
            position[i, 1] = got[r, 1]
            velocity[i, 0] = got[r, 2]
            velocity[i, 1] = got[r, 3]
    fixes = 0
    if segments4.shape[0]:
        fixes = uncross_walls(before, position, velocity, radius, movable, segments4, wall_radius)
    for i in range(n):
        if drive_active[i] and kinematic[i]:
            position[i, 0] = target[i, 0]
            position[i, 1] = target[i, 1]
            velocity[i, 0] = command[i, 0]
            velocity[i, 1] = command[i, 1]
        elif not drive_active[i]:
            velocity[i, 0] = 0.0
            velocity[i, 1] = 0.0
        crowd_active[i] = drive_active[i]

    n_pairs, n_walls = list_contacts(
        addr, ids, crowd_active, lookup_ids, lookup_code, pairs_out, walls_out
    )
    return nan_events, fixes, n_pairs, n_walls


@numba.njit(cache=True)
def list_contacts(addr, ids, active, lookup_ids, lookup_code, pairs_out, walls_out):
    """Id pairs (smaller first) of present pedestrians in contact, and ids of those touching
    a wall, from the space's arbiters with contact points (those of shapes that parted in the
    last two steps have none). Returns the counts; rows beyond a buffer's length are counted,
    not written (call again with larger buffers: the arbiters stay until the next step)."""
    bodies = arbiter_rows(addr)
    n_pairs = 0
    n_walls = 0
    for k in range(bodies.shape[0]):
        if bodies[k, 2] == 0:
            continue  # parted: cached, not touching
        a = _code_of(bodies[k, 0], lookup_ids, lookup_code)
        b = _code_of(bodies[k, 1], lookup_ids, lookup_code)
        if a >= 0 and b >= 0:
            if active[a] and active[b]:
                if n_pairs < pairs_out.shape[0]:
                    pairs_out[n_pairs, 0] = min(ids[a], ids[b])
                    pairs_out[n_pairs, 1] = max(ids[a], ids[b])
                n_pairs += 1
        elif (a >= 0 and b == _CODE_STATIC) or (b >= 0 and a == _CODE_STATIC):
            p = a if a >= 0 else b
            if active[p]:
                if n_walls < walls_out.shape[0]:
                    walls_out[n_walls] = ids[p]
                n_walls += 1
    return n_pairs, n_walls


@numba.njit(cache=True)
def leave_at_goal(position, goal, active, kinematic, tolerance):
    """Reactive pedestrians within ``tolerance`` of their goal leave (``arrived``'s test)."""
    for i in range(position.shape[0]):
        if active[i] and not kinematic[i]:
            dx = goal[i, 0] - position[i, 0]
            dy = goal[i, 1] - position[i, 1]
            if math.sqrt(dx * dx + dy * dy) < tolerance:
                active[i] = False


@numba.njit(cache=True)
def robot_contacts(robots, robot_radius, position, radius, active, min_clearance, hits):
    """Each robot's smallest surface clearance to a present pedestrian (in place on
    ``min_clearance``) and the overlaps as (robot, pedestrian index) rows of ``hits``.
    Returns the number of overlaps."""
    n_hits = 0
    for r in range(robots.shape[0]):
        best = np.inf
        for i in range(position.shape[0]):
            if not active[i]:
                continue
            dx = robots[r, 0] - position[i, 0]
            dy = robots[r, 1] - position[i, 1]
            d = math.sqrt(dx * dx + dy * dy) - (robot_radius + radius[i])
            best = min(best, d)
            if d < 0.0 and n_hits < hits.shape[0]:
                hits[n_hits, 0] = r
                hits[n_hits, 1] = i
                n_hits += 1
        min_clearance[r] = min(min_clearance[r], best)
    return n_hits


@numba.njit(cache=True)
def segment_clearance(points, segments4):
    """(n,) distance of each point to the nearest segment (``Obstacles.clearance`` without
    polygons, the same arithmetic)."""
    out = np.full(points.shape[0], np.inf)
    for i in range(points.shape[0]):
        for k in range(segments4.shape[0]):
            ax, ay = segments4[k, 0], segments4[k, 1]
            abx, aby = segments4[k, 2] - ax, segments4[k, 3] - ay
            t = ((points[i, 0] - ax) * abx + (points[i, 1] - ay) * aby) / max(
                abx * abx + aby * aby, 1e-18
            )
            t = min(max(t, 0.0), 1.0)
            dx = points[i, 0] - (ax + t * abx)
            dy = points[i, 1] - (ay + t * aby)
            out[i] = min(out[i], math.sqrt(dx * dx + dy * dy))
    return out


# --- the fused substep: model, Pymunk step and robot contacts in one compiled call --------
# Unboxing each array argument of a numba call costs about 60 ns, and the three calls of a
# substep (model, bodies, robot contacts) took over 50: at N = 10 that was most of the
# substep. The world's own arrays (buffers that live as long as the world) are therefore read
# through one table of data pointers and shapes (KernelTable), the crowd's too (the world's
# BoundCrowd, whose arrays are never replaced); only the robot states, the step's contact
# record and the model's per-substep inputs are passed.
TABLE_SLOTS = (
    # (name, dtype, ndim) in table order; the kernels index the table by these positions
    ("addresses", np.uint64, 1), ("set_values", np.float64, 1), ("got", np.float64, 2),
    ("before", np.float64, 2), ("rows_ped", np.int64, 1), ("ped_index", np.int64, 1),
    ("rows_robot", np.int64, 1), ("robot_index", np.int64, 1), ("park", np.float64, 2),
    ("segments4", np.float64, 2), ("lookup_ids", np.uintp, 1), ("lookup_code", np.int64, 1),
    ("pairs", np.int64, 2), ("walls", np.int64, 1), ("rows_disc", np.int64, 1),
    ("disc_state", np.float64, 2), ("command", np.float64, 2), ("no_kinematic", np.bool_, 1),
    ("agents", np.float64, 2), ("hits", np.int64, 2), ("controlled", np.bool_, 1),
    ("commanded", np.float64, 2), ("wall_gap", np.float64, 1), ("counts", np.int64, 1),
    ("scalars", np.float64, 1),
    # the world's crowd (a BoundCrowd: its arrays are never replaced)
    ("position", np.float64, 2), ("velocity", np.float64, 2), ("goal", np.float64, 2),
    ("speed", np.float64, 1), ("mass", np.float64, 1), ("radius", np.float64, 1),
    ("ids", np.int64, 1), ("active", np.bool_, 1),
)
(_ADDR, _VALUES, _GOT, _BEFORE, _ROWS_PED, _PED_INDEX, _ROWS_ROBOT, _ROBOT_INDEX, _PARK, _SEG,
 _LOOKUP_IDS, _LOOKUP_CODE, _PAIRS, _WALLS, _ROWS_DISC, _DISC, _COMMAND, _NO_KIN, _AGENTS, _HITS,
 _CONTROLLED, _COMMANDED, _WALL_GAP, _COUNTS, _SCALARS, _POSITION, _VELOCITY, _GOAL, _SPEED,
 _MASS, _RADIUS, _IDS, _ACTIVE) = range(len(TABLE_SLOTS))  # fmt: skip
# the ``scalars`` slot: settings of the world (floats; flags 0 or 1)
SCALARS = ("dt", "wall_radius", "max_force", "robot_radius", "goal_tolerance", "robots_visible",
           "leave_at_goal", "any_controlled", "robot_wall_check")  # fmt: skip
(_S_DT, _S_WALL_RADIUS, _S_MAX_FORCE, _S_ROBOT_RADIUS, _S_TOLERANCE, _S_VISIBLE, _S_LEAVE,
 _S_CONTROLLED, _S_WALL_CHECK) = range(len(SCALARS))  # fmt: skip
# the ``counts`` slot after a fused substep
COUNTS = ("nan_events", "wall_corrections", "pairs", "walls", "robot_hits", "robot_walls")


class KernelTable:
    """Data pointers and shapes of the arrays named in ``TABLE_SLOTS``, for the fused kernels.

    The table holds references to the arrays, so the pointers stay valid while it lives; the
    owner must build a new table whenever it replaces one of the arrays (the kernels read
    whatever memory the pointers name). Dtypes, dimensions and contiguity are checked here,
    because a kernel cannot check them.
    """

    def __init__(self, arrays: dict[str, np.ndarray]) -> None:
        rows = []
        for name, dtype, ndim in TABLE_SLOTS:
            a = arrays[name]
            if a.dtype != dtype or a.ndim != ndim or not a.flags.c_contiguous:
                raise TypeError(f"KernelTable {name}: {a.dtype} {a.shape} is not C {dtype} {ndim}d")
            rows.append((a.ctypes.data, a.shape[0], a.shape[1] if ndim == 2 else 1))
        self.arrays = tuple(arrays[name] for name, _, _ in TABLE_SLOTS)  # keeps them alive
        self.table = np.array(rows, dtype=np.uint64)


@numba.njit(cache=True)
def _f1(tab, k):
    return numba.carray(f64_pointer(tab[k, 0]), int(tab[k, 1]))


@numba.njit(cache=True)
def _f2(tab, k):
    return numba.carray(f64_pointer(tab[k, 0]), (int(tab[k, 1]), int(tab[k, 2])))


@numba.njit(cache=True)
def _i1(tab, k):
    return numba.carray(i64_pointer(tab[k, 0]), int(tab[k, 1]))


@numba.njit(cache=True)
def _i2(tab, k):
    return numba.carray(i64_pointer(tab[k, 0]), (int(tab[k, 1]), int(tab[k, 2])))


@numba.njit(cache=True)
def _u1(tab, k):
    return numba.carray(uintp_pointer(tab[k, 0]), int(tab[k, 1]))


@numba.njit(cache=True)
def _b1(tab, k):
    return numba.carray(bool_pointer(tab[k, 0]), int(tab[k, 1]))


@numba.njit(cache=True)
def _visible_agents(tab, robot_next):
    """The robots the models see: [x, y, vx, vy, radius] at their next pose, or none."""
    agents = _f2(tab, _AGENTS)
    if _f1(tab, _SCALARS)[_S_VISIBLE] == 0.0:
        return agents[:0]
    for r in range(agents.shape[0]):
        for c in range(4):
            agents[r, c] = robot_next[r, c]
    return agents[:]


@numba.njit(cache=True)
def _after_model(tab, position, velocity, goal, mass, radius, ids, active, robot_now, robot_next,
                 min_clearance):  # fmt: skip
    """External commands over the model's, the Pymunk step (:func:`advance_bodies`), leaving
    at the goal, the geometric robot contacts: what ``World.substep``'s fast path did between
    and after its kernel calls, in the same order. Counts into the ``counts`` slot; returns
    their sum (0: nothing to record)."""
    s = _f1(tab, _SCALARS)
    command = _f2(tab, _COMMAND)
    if s[_S_CONTROLLED] != 0.0:
        controlled = _b1(tab, _CONTROLLED)
        commanded = _f2(tab, _COMMANDED)
        for i in range(controlled.size):
            if controlled[i]:
                command[i, 0] = commanded[i, 0]
                command[i, 1] = commanded[i, 1]
    no_kinematic = _b1(tab, _NO_KIN)
    seg = _f2(tab, _SEG)
    wall_radius = s[_S_WALL_RADIUS]
    robot_radius = s[_S_ROBOT_RADIUS]
    nan, fixes, n_pairs, n_walls = advance_bodies(
        _u1(tab, _ADDR), _f1(tab, _VALUES), _f2(tab, _GOT), _f2(tab, _BEFORE),
        _i1(tab, _ROWS_PED), _i1(tab, _PED_INDEX), _i1(tab, _ROWS_ROBOT), _i1(tab, _ROBOT_INDEX),
        _f2(tab, _PARK), position, velocity, mass, radius, ids, active,
        command, no_kinematic, active, position,
        robot_now, robot_next, seg, wall_radius, s[_S_DT], s[_S_MAX_FORCE], robot_radius,
        _u1(tab, _LOOKUP_IDS), _i1(tab, _LOOKUP_CODE),
        _i2(tab, _PAIRS), _i1(tab, _WALLS), _i1(tab, _ROWS_DISC), _f2(tab, _DISC),
    )  # fmt: skip
    if s[_S_LEAVE] != 0.0:
        leave_at_goal(position, goal, active, no_kinematic, s[_S_TOLERANCE])
    n_hits = 0
    n_robot_walls = 0
    if robot_next.shape[0]:
        n_hits = robot_contacts(robot_next, robot_radius, position, radius, active,
                                min_clearance, _i2(tab, _HITS))  # fmt: skip
        if s[_S_WALL_CHECK] != 0.0:  # walls only (with polygons the world checks in numpy)
            gap = _f1(tab, _WALL_GAP)
            clearance = segment_clearance(robot_next, seg)
            for r in range(robot_next.shape[0]):
                gap[r] = clearance[r] - robot_radius - wall_radius
                if gap[r] < 0.0:
                    n_robot_walls += 1
    counts = _i1(tab, _COUNTS)
    counts[0] = nan
    counts[1] = fixes
    counts[2] = n_pairs
    counts[3] = n_walls
    counts[4] = n_hits
    counts[5] = n_robot_walls
    return nan + fixes + n_pairs + n_walls + n_hits + n_robot_walls


@numba.njit(cache=True)
def substep_social_force(tab, robot_now, robot_next, min_clearance, noise, k, arrived_at):
    """One substep of a social-force crowd (``SocialForce.kernel_inputs``: noise, k and the
    arrival state)."""
    position, velocity, goal = _f2(tab, _POSITION), _f2(tab, _VELOCITY), _f2(tab, _GOAL)
    speed, mass, radius = _f1(tab, _SPEED), _f1(tab, _MASS), _f1(tab, _RADIUS)
    ids, active = _i1(tab, _IDS), _b1(tab, _ACTIVE)
    agents = _visible_agents(tab, robot_next)
    social_force_velocities(position, velocity, radius, goal, speed, active, agents,
                            _f2(tab, _SEG), True, _f1(tab, _SCALARS)[_S_DT], noise, k,
                            _f2(tab, _COMMAND), arrived_at)  # fmt: skip
    return _after_model(tab, position, velocity, goal, mass, radius, ids, active, robot_now,
                        robot_next, min_clearance)  # fmt: skip


@numba.njit(cache=True)
def substep_orca(tab, robot_now, robot_next, min_clearance, draws, k, stats, arrived_at):
    """One substep of an ORCA crowd (``Orca.kernel_inputs``: draws, k, stats and the arrival
    state)."""
    position, velocity, goal = _f2(tab, _POSITION), _f2(tab, _VELOCITY), _f2(tab, _GOAL)
    speed, mass, radius = _f1(tab, _SPEED), _f1(tab, _MASS), _f1(tab, _RADIUS)
    ids, active = _i1(tab, _IDS), _b1(tab, _ACTIVE)
    agents = _visible_agents(tab, robot_next)
    orca_velocities(position, velocity, radius, goal, speed, active, active, agents,
                    _f2(tab, _SEG), True, _f1(tab, _SCALARS)[_S_DT], draws, k,
                    _f2(tab, _COMMAND), stats, arrived_at)  # fmt: skip
    return _after_model(tab, position, velocity, goal, mass, radius, ids, active, robot_now,
                        robot_next, min_clearance)  # fmt: skip


FUSED = {"social_force": substep_social_force, "orca": substep_orca}
