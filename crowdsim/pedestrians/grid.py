"""Uniform-grid neighbour search shared by the social-force and ORCA kernels (numba).

A counting sort of points into square cells of side >= the interaction cutoff: a point's
neighbours are in its own and the 8 surrounding cells, so each query is O(local density).
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True)
def build_grid(pts: np.ndarray, valid: np.ndarray, cell: float):
    """Bucket the valid rows of ``pts`` (m, >=2). Returns (origin, nx, ny, start, order)."""
    m = pts.shape[0]
    xmin = 1e300
    ymin = 1e300
    xmax = -1e300
    ymax = -1e300
    for i in range(m):
        if valid[i]:
            xmin = min(xmin, pts[i, 0])
            ymin = min(ymin, pts[i, 1])
            xmax = max(xmax, pts[i, 0])
            ymax = max(ymax, pts[i, 1])
    if xmin > xmax:
        xmin = ymin = 0.0
        xmax = ymax = 0.0
    nx = int((xmax - xmin) / cell) + 1
    ny = int((ymax - ymin) / cell) + 1
    # a huge sparse extent would make a huge grid: cap the cell count, enlarge the cells
    while nx * ny > 4 * m + 64:
        cell *= 2.0
        nx = int((xmax - xmin) / cell) + 1
        ny = int((ymax - ymin) / cell) + 1
    counts = np.zeros(nx * ny + 1, np.int64)
    key = np.full(m, -1, np.int64)
    for i in range(m):
        if valid[i]:
            cx = int((pts[i, 0] - xmin) / cell)
            cy = int((pts[i, 1] - ymin) / cell)
            key[i] = cx * ny + cy
            counts[key[i] + 1] += 1
    start = np.cumsum(counts)
    fill = start[:-1].copy()
    order = np.empty(start[-1], np.int64)
    for i in range(m):
        if key[i] >= 0:
            order[fill[key[i]]] = i
            fill[key[i]] += 1
    origin = np.array([xmin, ymin, cell])
    return origin, nx, ny, start, order


@numba.njit(cache=True)
def cell_of(x: float, y: float, origin: np.ndarray, nx: int, ny: int):
    cx = int(np.floor((x - origin[0]) / origin[2]))
    cy = int(np.floor((y - origin[1]) / origin[2]))
    return cx, cy


@numba.njit(cache=True)
def closest_on_segment(px: float, py: float, seg: np.ndarray):
    """Closest point of segment seg = (ax, ay, bx, by) to (px, py)."""
    ax, ay, bx, by = seg[0], seg[1], seg[2], seg[3]
    dx = bx - ax
    dy = by - ay
    ll = dx * dx + dy * dy
    t = 0.0
    if ll > 0.0:
        t = ((px - ax) * dx + (py - ay) * dy) / ll
        t = min(1.0, max(0.0, t))
    return ax + t * dx, ay + t * dy


_BOX_MARGIN = 1e-6  # m: far beyond any rounding of the exact distances the callers compute


@numba.njit(cache=True)
def beyond_reach(x0, y0, x1, y1, seg, reach):
    """True if the box spanned by (x0, y0) and (x1, y1) is more than ``reach`` (+ 1 um) from
    segment seg's bounding box along x or y: then every point of it is farther than ``reach``
    from the segment, and a path inside it cannot cross the segment. A cheap exact test that
    lets the kernels skip a far segment before computing its distance; it never skips one the
    exact test would keep, so the results do not change."""
    r = reach + _BOX_MARGIN
    return (
        min(x0, x1) > max(seg[0], seg[2]) + r
        or max(x0, x1) < min(seg[0], seg[2]) - r
        or min(y0, y1) > max(seg[1], seg[3]) + r
        or max(y0, y1) < min(seg[1], seg[3]) - r
    )


ARRIVAL = ("hold", "wait", "yield")  # what a person does at its goal (both models' ``arrival``)


@numba.njit(cache=True)
def planned_position_and_goal_velocity(
    i: int, position, velocity, goal, speed, active, ahead: bool, dt: float, tolerance: float,
    arrived_at, wait_radius: float,
):  # fmt: skip
    """Pedestrian i's position one substep ahead (if ``ahead``) and its goal-seeking velocity.

    The desired speed tapers inside 1 m of the goal and is zero within ``tolerance`` of it;
    both reactive models plan from these (crowdsim.pedestrians.social_force and .orca).

    ``wait_radius`` 0 is the ``"hold"`` arrival: the goal is a point, a displaced person walks
    back to it. ``wait_radius`` > 0 is ``"wait"`` (docs/crowd.md, "Arrived people"): once
    within ``tolerance`` of its goal a person waits there, its goal a zone of that radius; it
    has no drive inside it (others' forces move it, it does not return) and walks back to the
    zone's edge, tapering as before, when pushed out. ``arrived_at`` (n, 2) holds the goal at
    which each person arrived (NaN: not yet), written here; a person whose goal has changed
    since (the mixed model's way back to its recording) seeks the new one.
    """
    px, py = position[i, 0], position[i, 1]
    if ahead and active[i]:
        px = px + dt * velocity[i, 0]
        py = py + dt * velocity[i, 1]
    dx = goal[i, 0] - px
    dy = goal[i, 1] - py
    dist = math.sqrt(dx * dx + dy * dy)
    if wait_radius > 0.0 and active[i]:
        waiting = arrived_at[i, 0] == goal[i, 0] and arrived_at[i, 1] == goal[i, 1]
        if not waiting and dist <= tolerance:
            arrived_at[i, 0] = goal[i, 0]
            arrived_at[i, 1] = goal[i, 1]
            waiting = True
        if waiting:
            out = dist - wait_radius
            scale = speed[i] * min(1.0, out) / max(dist, 1e-9) if out > 0.0 else 0.0
            return px, py, dx * scale, dy * scale
    scale = speed[i] * min(1.0, dist) / max(dist, 1e-9) if dist > tolerance else 0.0
    return px, py, dx * scale, dy * scale


@numba.njit(cache=True)
def waiting(i: int, goal, arrived_at) -> bool:
    """Pedestrian i has arrived at its current goal (the ``"wait"`` / ``"yield"`` state)."""
    return arrived_at[i, 0] == goal[i, 0] and arrived_at[i, 1] == goal[i, 1]


@numba.njit(cache=True)
def make_room_velocity(
    px: float, py: float, radius: float, speed: float, agents, personal: float, look: float
):  # fmt: skip
    """The ``"yield"`` arrival's step aside: the velocity a waiting person at (px, py) adds to
    keep the way of robots (``agents`` rows [x, y, vx, vy, radius]) clear. A robot's way is
    the segment it walks over the next ``look`` s at its velocity; against each robot whose
    way comes within a surface gap of ``personal`` m, the person steps away from the way's
    nearest point (sideways off its line, or straight away from a robot standing still) at up
    to ``speed``, growing linearly as the gap closes."""
    vx = 0.0
    vy = 0.0
    for j in range(agents.shape[0]):
        ax, ay = agents[j, 0], agents[j, 1]
        wx, wy = look * agents[j, 2], look * agents[j, 3]
        ww = wx * wx + wy * wy
        t = 0.0
        if ww > 0.0:
            t = min(1.0, max(0.0, ((px - ax) * wx + (py - ay) * wy) / ww))
        rx = px - (ax + t * wx)
        ry = py - (ay + t * wy)
        d = math.sqrt(rx * rx + ry * ry)
        gap = d - radius - agents[j, 4]
        if gap >= personal:
            continue
        if d < 1e-9:  # on the line itself: to its left
            if ww == 0.0:
                continue
            w = math.sqrt(ww)
            rx, ry, d = -wy / w, wx / w, 1.0
        want = speed * min(1.0, (personal - gap) / personal)
        vx += want * rx / d
        vy += want * ry / d
    return vx, vy


@numba.njit(cache=True)
def _orient(ax, ay, bx, by, px, py):
    return (bx - ax) * (py - ay) - (by - ay) * (px - ax)


@numba.njit(cache=True)
def uncross_walls(prev, pos, vel, radius, movable, seg, wall_radius):
    """Put back discs whose centre crossed a wall segment or entered its thickness.

    The rigid-body solver keeps discs off walls in all but extreme pressure (hundreds of bodies
    pushing at once), where its iterations cannot carry the wall's reaction through the crowd;
    this is the guarantee behind "no pedestrian passes through a wall". A disc whose centre
    path prev -> pos crosses a segment, or whose centre lies inside the wall's thickness, is
    placed back on the side it came from, touching the wall, with no velocity into it.
    Returns the number of corrections (in place on ``pos`` and ``vel``).
    """
    fixes = 0
    for i in range(pos.shape[0]):
        if not movable[i]:
            continue
        for k in range(seg.shape[0]):
            ax, ay, bx, by = seg[k, 0], seg[k, 1], seg[k, 2], seg[k, 3]
            p0x, p0y = prev[i, 0], prev[i, 1]
            p1x, p1y = pos[i, 0], pos[i, 1]
            if beyond_reach(p0x, p0y, p1x, p1y, seg[k], wall_radius):
                continue  # neither crossed nor inside the wall's thickness
            o1 = _orient(ax, ay, bx, by, p0x, p0y)
            o2 = _orient(ax, ay, bx, by, p1x, p1y)
            o3 = _orient(p0x, p0y, p1x, p1y, ax, ay)
            o4 = _orient(p0x, p0y, p1x, p1y, bx, by)
            crossed = o1 * o2 < 0.0 and o3 * o4 < 0.0
            cx, cy = closest_on_segment(p1x, p1y, seg[k])
            inside = (p1x - cx) ** 2 + (p1y - cy) ** 2 < wall_radius * wall_radius
            if not (crossed or inside):
                continue
            dx, dy = bx - ax, by - ay
            ll = math.sqrt(dx * dx + dy * dy)
            if ll < 1e-12:
                nx, ny = p0x - cx, p0y - cy
                nn = math.sqrt(nx * nx + ny * ny)
                if nn < 1e-12:
                    continue
                nx, ny = nx / nn, ny / nn
            else:
                side = o1 if o1 != 0.0 else -o2
                s = 1.0 if side > 0.0 else -1.0
                nx, ny = -dy / ll * s, dx / ll * s  # unit normal toward where it came from
            gap = radius[i] + wall_radius
            pos[i, 0] = cx + nx * gap
            pos[i, 1] = cy + ny * gap
            vn = vel[i, 0] * nx + vel[i, 1] * ny
            if vn < 0.0:
                vel[i, 0] -= vn * nx
                vel[i, 1] -= vn * ny
            fixes += 1
    return fixes
