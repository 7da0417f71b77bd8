"""Shortest routes around a scene's walls and obstacles (a visibility graph).

The social planners and the MPC see people, not walls: with a box between the robot and its
goal they would walk into it. :func:`route_waypoint` gives the first corner of the shortest
route around the obstacles (inflated by a clearance) from the robot to its goal, or the goal
itself when it is in sight; :func:`route_goal` turns the route into the goal the environment
hands the planner and the MPC for the step (``EnvConfig.route_goals``): towards the next
corner, as far as the rest of the route; so the ETH/UCY-trained planners keep their
observation layout.

Nodes are the obstacles' corners pushed out by the clearance (polygon vertices along their
outward bisector, wall ends beyond the end and to both sides); an edge joins two nodes whose
straight line keeps the clearance from every obstacle. Dijkstra over at most a few dozen
nodes: microseconds to a millisecond per call.

Example:
    >>> import numpy as np
    >>> from crowdsim.world import Obstacles
    >>> box = np.array([[2.0, -4.0], [3.0, -4.0], [3.0, 4.0], [2.0, 4.0]])
    >>> w = route_waypoint([0.0, 0.0], [5.0, 0.0], Obstacles(polygons=(box,)), clearance=0.5)
    >>> bool(abs(w[1]) > 4.0), bool(w[0] < 2.5)
    (True, True)
    >>> route_waypoint([0.0, 0.0], [1.5, 0.0], Obstacles(polygons=(box,)), clearance=0.5)
    array([1.5, 0. ])
"""

from __future__ import annotations

import heapq
import math
import weakref

import numpy as np

from crowdsim.obstacles import inside_polygons, padded_polygons

# m a line out of a start inside the clearance may come closer than the start is, per retry,
# when no route keeps the start's own clearance (ZARA2 bench seed 3's doorway: 1-20 mm)
START_GIVE = 0.05
START_RETRIES = 2


def _segment_distances(p: np.ndarray, q: np.ndarray, segs: np.ndarray) -> np.ndarray:
    """(m, k) distance between each segment p[i] q[i] (p, q: (m, 2)) and each of ``segs``
    (k, 2, 2): every element the arithmetic of one segment at a time.

    The four point-to-segment distances (p and q to each seg, its ends to pq) run stacked,
    (4, m, k); sums of two terms are written out (either order gives the same number) and
    so are np.clip's and np.linalg.norm's (the same operations)."""
    m, k = p.shape[0], segs.shape[0]
    if k == 0:
        return np.zeros((m, 0))
    a, b = segs[:, 0], segs[:, 1]
    pk, qk = p[:, None], q[:, None]  # (m, 1, 2) against every segment
    x, s0, s1 = np.empty((4, m, k, 2)), np.empty((4, m, k, 2)), np.empty((4, m, k, 2))
    x[0], x[1], x[2], x[3] = pk, qk, a, b
    s0[:2], s0[2:] = a, pk
    s1[:2], s1[2:] = b, qk
    d = s1 - s0
    w, dd = (x - s0) * d, d * d
    t = (w[..., 0] + w[..., 1]) / np.maximum(dd[..., 0] + dd[..., 1], 1e-18)
    t = np.minimum(np.maximum(t, 0.0), 1.0)
    e = x - (s0 + t[..., None] * d)
    e *= e
    dist = np.minimum.reduce(np.sqrt(e[..., 0] + e[..., 1]), axis=0)
    r, s = q - p, b - a  # (m, 2), (k, 2)
    den = r[:, None, 0] * s[:, 1] - r[:, None, 1] * s[:, 0]
    ok = np.abs(den) > 1e-12
    if not ok.any():  # every line parallel to every segment, or points: nothing crosses
        return dist
    ap = a - pk
    safe = np.where(ok, den, 1.0)
    t = np.where(ok, (ap[..., 0] * s[:, 1] - ap[..., 1] * s[:, 0]) / safe, -1.0)
    u = np.where(ok, (ap[..., 0] * r[:, None, 1] - ap[..., 1] * r[:, None, 0]) / safe, -1.0)
    crossing = ok & (t >= 0) & (t <= 1) & (u >= 0) & (u <= 1)
    return np.where(crossing, 0.0, dist)


def _visible(
    p: np.ndarray, q: np.ndarray, c: np.ndarray | float, segs: np.ndarray, polys: tuple
) -> np.ndarray:
    """(m,) whether each line p[i] q[i] keeps clearance ``c`` (or c[i]) from every segment
    and crosses no polygon (its midpoint is outside all of them; ``polys``: padded_polygons)."""
    clear = _segment_distances(p, q, segs).min(axis=1, initial=np.inf) >= c
    return clear & ~inside_polygons(0.5 * (p + q), *polys)


def _corner_nodes(obstacles, clearance: float) -> np.ndarray:  # noqa: ANN001 - Obstacles
    out = (clearance + 0.05) * math.sqrt(2.0)  # a little outside the inflated corner
    nodes = []
    for poly in obstacles.polygons:
        poly = np.asarray(poly, float)
        centre = poly.mean(axis=0)
        for k, v in enumerate(poly):
            e1 = v - poly[k - 1]
            e2 = poly[(k + 1) % len(poly)] - v
            n1 = np.array([e1[1], -e1[0]]) / max(np.linalg.norm(e1), 1e-12)
            n2 = np.array([e2[1], -e2[0]]) / max(np.linalg.norm(e2), 1e-12)
            bis = n1 + n2
            if np.dot(bis, v - centre) < 0:  # clockwise polygon: the normals point in
                bis = -bis
            nodes.append(v + out * bis / max(np.linalg.norm(bis), 1e-12))
    for a, b in np.asarray(obstacles.segments, float).reshape(-1, 2, 2):
        d = b - a
        t = d / max(np.linalg.norm(d), 1e-12)
        n = np.array([-t[1], t[0]])
        for end, away in ((a, -t), (b, t)):
            for side in (n, -n):
                nodes.append(end + out * (away + side) / math.sqrt(2.0))
    return np.array(nodes).reshape(-1, 2)


def route_waypoint(
    start: np.ndarray,
    goal: np.ndarray,
    obstacles,  # noqa: ANN001 - crowdsim.world.Obstacles
    clearance: float,
) -> np.ndarray:
    """The first waypoint of the shortest route from ``start`` to ``goal`` that keeps
    ``clearance`` from every obstacle (``goal`` itself when in sight or when no route is
    found). Lines from ``start`` (to ``goal``) may come as close to an obstacle as ``start``
    (``goal``) already is."""
    return route(start, goal, obstacles, clearance)[1]


def route_goal(
    start: np.ndarray,
    goal: np.ndarray,
    obstacles,  # noqa: ANN001 - crowdsim.world.Obstacles
    clearance: float,
    reach: float = 0.6,
) -> np.ndarray:
    """The goal to hand a planner: ``goal`` when in sight; else a point towards the route's
    next corner (the one after it once within ``reach`` of it) as far away as the rest of the
    route is long, so that a planner which slows down near its goal slows down near the real
    goal only, not at every corner."""
    pts = route(start, goal, obstacles, clearance)
    if len(pts) == 2:
        return pts[1]
    k = 2 if float(np.linalg.norm(pts[1] - pts[0])) < reach else 1
    remaining = float(np.linalg.norm(pts[k] - pts[0])) + sum(
        float(np.linalg.norm(pts[i + 1] - pts[i])) for i in range(k, len(pts) - 1)
    )
    d = pts[k] - pts[0]
    return pts[0] + d / max(float(np.linalg.norm(d)), 1e-9) * remaining


def route(
    start: np.ndarray,
    goal: np.ndarray,
    obstacles,  # noqa: ANN001 - crowdsim.world.Obstacles
    clearance: float,
) -> list[np.ndarray]:
    """The shortest route [start, corner, ..., goal] (just [start, goal] when in sight or
    when no route is found). Lines from a start inside the clearance keep the start's own;
    when no route does, they may come ``START_GIVE`` closer, up to ``START_RETRIES`` times."""
    start, goal = np.asarray(start, float).reshape(2), np.asarray(goal, float).reshape(2)
    segs = np.asarray(obstacles.all_segments(), float).reshape(-1, 2, 2)
    if segs.shape[0] == 0:
        return [start, goal.copy()]
    graph = _corner_graph(obstacles, clearance, segs)
    if graph.far_from_segments(start, goal):  # what the batch below would find, in a few calls
        middle = 0.5 * (start[None] + goal[None])
        if not (graph.polys[0].shape[0] and inside_polygons(middle, *graph.polys)[0]):
            return [start, goal.copy()]
    # the clearance a line from/to start (goal) may keep there: as close as it already is;
    # the start-to-goal line in the same batch: a goal in sight (most steps of most scenes)
    # needs no corner
    ends = np.stack([start, goal])
    near = _segment_distances(ends[[0, 1, 0]], ends[[0, 1, 1]], segs).min(axis=1)
    first, last = (min(clearance, max(float(d) - 1e-3, 0.0)) for d in near[:2])
    middle = 0.5 * (ends[:1] + ends[1:])
    if near[2] >= min(first, last) and not inside_polygons(middle, *graph.polys)[0]:
        return [start, goal.copy()]
    nodes = np.concatenate([ends, graph.corners])  # start, goal, corners
    to_goal = graph.to_goal(goal, last)
    # no route keeps the start's clearance (a start in a doorway: every line out passes the
    # other side's corner a little closer): lines from start may give up to START_GIVE more
    inside_middle = bool(inside_polygons(middle, *graph.polys)[0])
    for k in range(START_RETRIES + 1):
        tight = first - k * START_GIVE
        if k and (tight <= 0.0 or first >= clearance):
            break  # nothing left to give, or a start clear of everything: no line closer
        if k and near[2] >= min(tight, last) and not inside_middle:
            return [start, goal.copy()]
        found = _search(start, goal, nodes, graph, segs, tight, to_goal)
        if found is not None:
            return found
    return [start, goal.copy()]


def _search(
    start: np.ndarray,
    goal: np.ndarray,
    nodes: np.ndarray,
    graph: _CornerGraph,
    segs: np.ndarray,
    first: float,
    to_goal: np.ndarray,
) -> list[np.ndarray] | None:
    """Dijkstra from start (lines out of it keep ``first``) over the corners to the goal:
    the route, or None when there is none."""
    n = nodes.shape[0]
    from_start = _visible(np.broadcast_to(start, (n - 2, 2)), nodes[2:], first, segs, graph.polys)
    best = [math.inf] * n
    prev = [-1] * n
    best[0] = 0.0
    heap = [(0.0, 0)]
    while heap:
        d, i = heapq.heappop(heap)
        if d > best[i]:
            continue
        if i == 1:
            break
        # the lines out of node i as (node, length), the goal first, then in node order
        if i == 0:
            lines = [
                (j, float(np.linalg.norm(nodes[j] - start)))
                for j in (np.flatnonzero(from_start) + 2).tolist()
            ]
        else:
            lines = graph.lines(i - 2)
            if to_goal[i - 2]:
                lines = [(1, float(np.linalg.norm(goal - nodes[i]))), *lines]
        for j, length in lines:
            nd = d + length
            if nd < best[j]:
                best[j], prev[j] = nd, i
                heapq.heappush(heap, (nd, j))
    if prev[1] < 0:
        return None
    chain = [1]
    while prev[chain[-1]] != 0:
        chain.append(prev[chain[-1]])
    return [start] + [nodes[j].copy() for j in reversed(chain)]


class _CornerGraph:
    """A scene's routing corners kept at one clearance, and memos of which corner sees which
    (with the lengths of those lines) and which corners see a goal.

    They depend on the obstacles (and a robot's goal) only, so a scene pays for them once, not
    at every step of every robot (ZARA1's measured geometry has 60 corners: 3600 visibility
    tests a route)."""

    GOALS = 64  # goals remembered (a run's robots keep theirs); the oldest is dropped first

    def __init__(self, obstacles, clearance: float, segs: np.ndarray) -> None:  # noqa: ANN001
        self.clearance, self.segs = clearance, segs
        self.polys = padded_polygons(obstacles.polygons)
        nodes = _corner_nodes(obstacles, clearance)
        keep = _segment_distances(nodes, nodes, segs).min(axis=1, initial=np.inf) >= clearance
        keep &= ~inside_polygons(nodes, *self.polys)
        self.corners = nodes[keep]
        self._box_lo, self._box_hi = segs.min(axis=1), segs.max(axis=1)
        # the start, the goal and the line between them each keep the clearance from a segment
        # (and so route's first test passes) when farther than this: 1e-3 is route's own
        # allowance, 1e-6 covers the rounding of the bounding boxes' gap
        self._far = (clearance + 1e-3 + 1e-6) ** 2
        self._rows: dict[int, list[tuple[int, float]]] = {}
        self._goals: dict[tuple[bytes, float], np.ndarray] = {}

    def far_from_segments(self, start: np.ndarray, goal: np.ndarray) -> bool:
        """Whether the line start-goal is provably farther than the clearance from every
        segment: the gap between its bounding box and each segment's is a lower bound of
        their distance."""
        lo, hi = np.minimum(start, goal), np.maximum(start, goal)
        gap = np.maximum(np.maximum(self._box_lo - hi, lo - self._box_hi), 0.0)
        return bool((gap[:, 0] * gap[:, 0] + gap[:, 1] * gap[:, 1] > self._far).all())

    def lines(self, a: int) -> list[tuple[int, float]]:
        """The corners corner a sees, as (node index: corner + 2, line length), in order."""
        row = self._rows.get(a)
        if row is None:
            c = self.corners
            seen = _visible(
                np.broadcast_to(c[a], c.shape), c, self.clearance, self.segs, self.polys
            )
            seen[a] = False
            row = self._rows[a] = [
                (b + 2, float(np.linalg.norm(c[b] - c[a]))) for b in np.flatnonzero(seen).tolist()
            ]
        return row

    def to_goal(self, goal: np.ndarray, last: float) -> np.ndarray:
        """(corners,) whether each corner sees ``goal`` at clearance ``last`` near it."""
        key = (goal.tobytes(), last)
        seen = self._goals.get(key)
        if seen is None:
            if len(self._goals) >= self.GOALS:
                self._goals.pop(next(iter(self._goals)))
            c = self.corners
            reach = min(self.clearance, last)
            seen = self._goals[key] = _visible(
                c, np.broadcast_to(goal, c.shape), reach, self.segs, self.polys
            )
        return seen


_GRAPHS: dict[tuple[int, float], _CornerGraph] = {}


def _corner_graph(obstacles, clearance: float, segs: np.ndarray) -> _CornerGraph:  # noqa: ANN001
    key = (id(obstacles), float(clearance))
    graph = _GRAPHS.get(key)
    if graph is None:
        graph = _GRAPHS[key] = _CornerGraph(obstacles, clearance, segs)
        weakref.finalize(obstacles, _GRAPHS.pop, key, None)  # an id is reused after collection
    return graph
