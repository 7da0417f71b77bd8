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


def _segment_distance(p: np.ndarray, q: np.ndarray, segs: np.ndarray) -> np.ndarray:
    """Distance between segment pq and each of ``segs`` (k, 2, 2).

    The four point-to-segment distances (p and q to each seg, its ends to pq) run stacked,
    (4, k): the same operations on the same numbers as one call each, a third of the numpy
    calls (a route asks this 3 times an env step: 72 -> 25 us with 4 walls)."""
    k = segs.shape[0]
    if k == 0:
        return np.zeros(0)
    a, b = segs[:, 0], segs[:, 1]
    x, s0, s1 = np.empty((4, k, 2)), np.empty((4, k, 2)), np.empty((4, k, 2))
    x[0], x[1], x[2], x[3] = p, q, a, b
    s0[:2], s0[2:] = a, p
    s1[:2], s1[2:] = b, q
    d = s1 - s0
    w, dd = (x - s0) * d, d * d  # sums of two terms: any order gives the same number
    t = (w[..., 0] + w[..., 1]) / np.maximum(dd[..., 0] + dd[..., 1], 1e-18)
    t = np.minimum(np.maximum(t, 0.0), 1.0)  # np.clip's values, without its wrapper
    e = x - (s0 + t[..., None] * d)
    e *= e
    dist = np.minimum.reduce(np.sqrt(e[..., 0] + e[..., 1]), axis=0)  # np.linalg.norm's sum
    r, s = q - p, b - a
    den = r[0] * s[:, 1] - r[1] * s[:, 0]
    ok = np.abs(den) > 1e-12
    if not ok.any():  # pq parallel to every segment, or a point: nothing crosses
        return dist
    ap = a - p
    safe = np.where(ok, den, 1.0)
    t = np.where(ok, (ap[:, 0] * s[:, 1] - ap[:, 1] * s[:, 0]) / safe, -1.0)
    u = np.where(ok, (ap[:, 0] * r[1] - ap[:, 1] * r[0]) / safe, -1.0)
    crossing = ok & (t >= 0) & (t <= 1) & (u >= 0) & (u <= 1)
    return np.where(crossing, 0.0, dist)


def _visible(p: np.ndarray, q: np.ndarray, c: float, segs: np.ndarray, polys: tuple) -> bool:
    """Whether the line pq keeps clearance ``c`` from every segment and crosses no polygon."""
    if float(_segment_distance(p, q, segs).min()) < c:
        return False
    return not _inside_any(0.5 * (p + q), polys)


def _inside_any(point: np.ndarray, polygons: tuple[np.ndarray, ...]) -> bool:
    for poly in polygons:
        edges = np.roll(poly, -1, axis=0) - poly
        rel = point - poly
        c = edges[:, 0] * rel[:, 1] - edges[:, 1] * rel[:, 0]
        if (c >= 0).all() or (c <= 0).all():
            return True
    return False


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
    when no route is found)."""
    start, goal = np.asarray(start, float).reshape(2), np.asarray(goal, float).reshape(2)
    segs = np.asarray(obstacles.all_segments(), float).reshape(-1, 2, 2)
    if segs.shape[0] == 0:
        return [start, goal.copy()]
    polys = tuple(np.asarray(p, float) for p in obstacles.polygons)

    def own(p: np.ndarray) -> float:  # the clearance a line from/to p may keep there
        return min(clearance, max(float(_segment_distance(p, p, segs).min()) - 1e-3, 0.0))

    first, last = own(start), own(goal)

    def visible(p: np.ndarray, q: np.ndarray, c: float) -> bool:
        return _visible(p, q, c, segs, polys)

    if visible(start, goal, min(first, last)):
        return [start, goal.copy()]
    graph = _corner_graph(obstacles, clearance, segs, polys)
    nodes = [start, goal, *graph.corners]
    n = len(nodes)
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
        for j in range(1, n):
            if j == i:
                continue
            if i >= 2 and j >= 2:  # corner to corner: static, memoised per scene
                if not graph.sees(i - 2, j - 2):
                    continue
            elif not visible(
                nodes[i],
                nodes[j],
                min(first if i == 0 else clearance, last if j == 1 else clearance),
            ):
                continue
            nd = d + float(np.linalg.norm(nodes[j] - nodes[i]))
            if nd < best[j]:
                best[j], prev[j] = nd, i
                heapq.heappush(heap, (nd, j))
    if prev[1] < 0:
        return [start, goal.copy()]
    chain = [1]
    while prev[chain[-1]] != 0:
        chain.append(prev[chain[-1]])
    return [start] + [np.asarray(nodes[j], float).copy() for j in reversed(chain)]


class _CornerGraph:
    """A scene's routing corners kept at one clearance, and a memo of which corner sees which.

    Both depend on the obstacles only, so a scene pays for them once, not at every step of
    every robot (ZARA1's measured geometry has 60 corners: 3600 visibility tests a route)."""

    def __init__(self, obstacles, clearance: float, segs: np.ndarray, polys: tuple) -> None:  # noqa: ANN001
        self.clearance, self.segs, self.polys = clearance, segs, polys
        self.corners = [
            c
            for c in _corner_nodes(obstacles, clearance)
            if float(_segment_distance(c, c, segs).min()) >= clearance and not _inside_any(c, polys)
        ]
        self._seen: dict[tuple[int, int], bool] = {}

    def sees(self, a: int, b: int) -> bool:
        """Whether corner a sees corner b (the line from a to b, as the route walks it)."""
        key = (a, b)
        if key not in self._seen:
            p, q = self.corners[a], self.corners[b]
            self._seen[key] = _visible(p, q, self.clearance, self.segs, self.polys)
        return self._seen[key]


_GRAPHS: dict[tuple[int, float], _CornerGraph] = {}


def _corner_graph(obstacles, clearance: float, segs: np.ndarray, polys) -> _CornerGraph:  # noqa: ANN001
    key = (id(obstacles), float(clearance))
    graph = _GRAPHS.get(key)
    if graph is None:
        graph = _GRAPHS[key] = _CornerGraph(obstacles, clearance, segs, polys)
        weakref.finalize(obstacles, _GRAPHS.pop, key, None)  # an id is reused after collection
    return graph
