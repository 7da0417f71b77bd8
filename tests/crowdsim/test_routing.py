"""Routes round a scene's obstacles: the memos and the batched visibility tests are speed,
never a change (bitwise equal to a search that tests one line at a time, as it needs it)."""

import gc
import heapq
import math

import numpy as np
import pytest

from crowdsim import routing
from crowdsim.data.scene_geometry import GEOMETRY_SCENES, load_geometry
from crowdsim.obstacles import Obstacles, inside_polygons, padded_polygons


def _scene() -> Obstacles:
    boxes = [np.array([[x, y], [x + 1.0, y], [x + 1.0, y + 2.0], [x, y + 2.0]])
             for x, y in ((2.0, -1.0), (4.5, 0.5), (3.0, 3.0), (6.0, -2.5))]  # fmt: skip
    return Obstacles(polygons=tuple(boxes)).with_segments(np.array([[[0.0, 6.0], [9.0, 6.0]]]))


def _distance(p: np.ndarray, q: np.ndarray, segs: np.ndarray) -> float:
    """Distance between the one segment pq and the nearest of ``segs`` (k, 2, 2)."""
    a, b = segs[:, 0], segs[:, 1]
    pp, qq = np.broadcast_to(p, a.shape), np.broadcast_to(q, a.shape)

    def point_seg(x: np.ndarray, s0: np.ndarray, s1: np.ndarray) -> np.ndarray:
        d = s1 - s0
        t = np.clip(((x - s0) * d).sum(-1) / np.maximum((d * d).sum(-1), 1e-18), 0.0, 1.0)
        return np.linalg.norm(x - (s0 + t[:, None] * d), axis=-1)

    def cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
        return u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]

    dist = np.minimum.reduce(
        [point_seg(pp, a, b), point_seg(qq, a, b), point_seg(a, pp, qq), point_seg(b, pp, qq)]
    )
    r, s = qq - pp, b - a
    den = cross(r, s)
    ok = np.abs(den) > 1e-12
    t = np.where(ok, cross(a - pp, s) / np.where(ok, den, 1.0), -1.0)
    u = np.where(ok, cross(a - pp, r) / np.where(ok, den, 1.0), -1.0)
    crossing = ok & (t >= 0) & (t <= 1) & (u >= 0) & (u <= 1)
    return float(np.where(crossing, 0.0, dist).min())


def _inside(point: np.ndarray, polygons: tuple) -> bool:
    for poly in polygons:
        edges = np.roll(poly, -1, axis=0) - poly
        rel = point - poly
        c = edges[:, 0] * rel[:, 1] - edges[:, 1] * rel[:, 0]
        if (c >= 0).all() or (c <= 0).all():
            return True
    return False


def _straight_route(
    start: np.ndarray, goal: np.ndarray, obstacles: Obstacles, clearance: float, seen: dict
) -> list[np.ndarray]:
    """Dijkstra over [start, goal, corners] testing each line when the search reaches it
    (``seen``: the scene's corners and the corner-to-corner lines tested so far)."""
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    segs = obstacles.all_segments()
    polys = tuple(np.asarray(p, float) for p in obstacles.polygons)

    def visible(p: np.ndarray, q: np.ndarray, c: float) -> bool:
        return _distance(p, q, segs) >= c and not _inside(0.5 * (p + q), polys)

    def corner_sees(i: int, j: int) -> bool:
        if (i, j) not in seen:
            seen[i, j] = visible(nodes[i], nodes[j], clearance)
        return seen[i, j]

    first, last = (min(clearance, max(_distance(p, p, segs) - 1e-3, 0.0)) for p in (start, goal))
    if visible(start, goal, min(first, last)):
        return [start, goal]
    if "corners" not in seen:
        nodes = routing._corner_nodes(obstacles, clearance)
        seen["corners"] = [
            c for c in nodes if _distance(c, c, segs) >= clearance and not _inside(c, polys)
        ]
    corners = seen["corners"]
    nodes = [start, goal, *corners]
    for k in range(routing.START_RETRIES + 1):  # a start inside the clearance may give some
        tight = first - k * routing.START_GIVE
        if k and (tight <= 0.0 or first >= clearance):
            break
        if k and visible(start, goal, min(tight, last)):
            return [start, goal]
        best, prev, heap = [math.inf] * len(nodes), [-1] * len(nodes), [(0.0, 0)]
        best[0] = 0.0
        while heap:
            d, i = heapq.heappop(heap)
            if d > best[i]:
                continue
            if i == 1:
                break
            for j in range(1, len(nodes)):
                if j == i:
                    continue
                if i >= 2 and j >= 2:
                    if not corner_sees(i, j):
                        continue
                elif not visible(nodes[i], nodes[j],
                                 min(tight if i == 0 else clearance,
                                     last if j == 1 else clearance)):  # fmt: skip
                    continue
                nd = d + float(np.linalg.norm(nodes[j] - nodes[i]))
                if nd < best[j]:
                    best[j], prev[j] = nd, i
                    heapq.heappush(heap, (nd, j))
        if prev[1] < 0:
            continue
        chain = [1]
        while prev[chain[-1]] != 0:
            chain.append(prev[chain[-1]])
        return [start] + [nodes[j] for j in reversed(chain)]
    return [start, goal]


def _equal(a: list[np.ndarray], b: list[np.ndarray]) -> bool:
    return len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))


@pytest.mark.parametrize("scene", [*GEOMETRY_SCENES, "boxes_and_wall"])
def test_routes_equal_a_search_testing_one_line_at_a_time(scene: str) -> None:
    """Random queries over each scene's extent, some from inside the clearance of an obstacle
    (the start's own clearance), a fixed goal for several starts (the goal memo)."""
    if scene == "boxes_and_wall":
        obstacles, lo, hi = _scene(), np.array([-1.0, -3.0]), np.array([9.0, 7.0])
    else:
        g = load_geometry(scene)
        obstacles = Obstacles(polygons=g.polygons)
        lo, hi = np.array(g.extent[:2]), np.array(g.extent[2:])
    rng = np.random.default_rng(len(scene))
    goals = [rng.uniform(lo, hi) for _ in range(4)]
    queries = [(rng.uniform(lo, hi), goals[k % 4] if k % 2 else rng.uniform(lo, hi))
               for k in range(12)]  # fmt: skip
    segs = obstacles.all_segments()
    near = segs[rng.integers(len(segs), size=4)].mean(axis=1) + rng.normal(0.0, 0.2, (4, 2))
    queries += [(p, goals[0]) for p in near]
    for k in rng.integers(len(obstacles.polygons), size=8):  # across an obstacle
        poly = np.asarray(obstacles.polygons[k])
        centre, size = poly.mean(axis=0), float(np.ptp(poly, axis=0).max())
        v = rng.normal(size=2)
        side = v / np.linalg.norm(v) * (size + 1.0)
        queries.append((centre + side, centre - side))
    routed, seen = 0, {}
    for s, g in queries:
        got = routing.route(s, g, obstacles, 0.75)
        want = _straight_route(s, g, obstacles, 0.75, seen)
        assert _equal(got, want), (scene, s, g)
        routed += len(want) > 2
    assert routed >= 3  # the comparison covers routes round corners, not just lines of sight


def test_batched_distances_and_insides_equal_one_at_a_time_bitwise() -> None:
    """The batch's arithmetic per element is the single test's: distances (not only their
    thresholds) and insides, on the polygons' own vertices and edge midpoints (cross 0)."""
    g = load_geometry("zara1")
    obstacles = Obstacles(polygons=g.polygons)
    segs = obstacles.all_segments()
    rng = np.random.default_rng(5)
    p = rng.uniform(g.extent[:2], g.extent[2:], (60, 2))
    q = np.concatenate([p[:20], rng.uniform(g.extent[:2], g.extent[2:], (40, 2))])  # points too
    got = routing._segment_distances(p, q, segs).min(axis=1)
    assert [float(d) for d in got] == [_distance(a, b, segs) for a, b in zip(p, q, strict=True)]
    polys = tuple(np.asarray(v, float) for v in obstacles.polygons)
    edges = np.concatenate([0.5 * (v + np.roll(v, -1, axis=0)) for v in polys])
    pts = np.concatenate([p, *polys, edges])
    want = [_inside(x, polys) for x in pts]
    assert sum(want) > len(polys)
    assert inside_polygons(pts, *padded_polygons(obstacles.polygons)).tolist() == want


def test_memoised_routes_equal_fresh_ones_bitwise() -> None:
    rng = np.random.default_rng(3)
    queries = [(rng.uniform(-1, 9, 2), rng.uniform(-1, 9, 2)) for _ in range(40)]
    scene = _scene()
    cached = [routing.route(s, g, scene, 0.55) for s, g in queries]
    assert sum(len(r) > 2 for r in cached) >= 5  # some go round corners
    for (s, g), want in zip(queries, cached, strict=True):
        routing._GRAPHS.clear()  # a fresh graph for each query: what the memo replaces
        assert _equal(routing.route(s, g, scene, 0.55), want)


def test_a_scene_graph_goes_with_its_obstacles() -> None:
    scene = _scene()
    routing.route([0.0, 0.0], [8.0, 1.0], scene, 0.55)
    key = (id(scene), 0.55)
    assert key in routing._GRAPHS
    del scene
    gc.collect()
    assert key not in routing._GRAPHS  # a later scene with the same id gets its own graph


def test_a_goal_in_sight_is_one_line_test(monkeypatch: pytest.MonkeyPatch) -> None:
    """A goal in sight costs the start-to-goal line (in the batch of the ends' own clearance),
    not the start against every corner, and nothing when the line's bounding box keeps the
    clearance from every segment's; a goal behind a box still gets its route round it."""
    scene = _scene()
    routing.route([0.0, 0.0], [8.0, 1.0], scene, 0.55)  # the scene's corner graph, memoised
    tested = []
    distances = routing._segment_distances

    def counting(p: np.ndarray, q: np.ndarray, segs: np.ndarray) -> np.ndarray:
        tested.append(len(p))
        return distances(p, q, segs)

    monkeypatch.setattr(routing, "_segment_distances", counting)
    assert _equal(routing.route([0.0, 0.0], [1.0, 0.5], scene, 0.55),
                  [np.array([0.0, 0.0]), np.array([1.0, 0.5])])  # fmt: skip
    assert tested == []  # 1 m from the nearest box: the bounding boxes tell
    assert _equal(routing.route([0.0, 0.0], [1.5, 0.5], scene, 0.55),
                  [np.array([0.0, 0.0]), np.array([1.5, 0.5])])  # fmt: skip
    assert tested == [3]  # 0.5 m from the box: start and goal (a point each), the line
    tested.clear()
    behind = routing.route([0.0, 0.0], [4.0, 0.0], scene, 0.55)  # the box at x 2..3 between
    assert len(behind) > 2
    assert tested[:2] == [3, len(routing._GRAPHS[id(scene), 0.55].corners)]


def test_the_bounding_box_shortcut_only_skips_what_the_full_test_finds(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Where the line's bounding box is far from every segment's, the ends and the line keep
    the clearance (and 1e-3 more) by the exact distances, and routes are the same with the
    shortcut turned off; lines of every length, near and far from the walls and boxes."""
    scene, clearance = _scene(), 0.55
    segs = scene.all_segments()
    rng = np.random.default_rng(11)
    starts = rng.uniform([-1.0, -3.0], [9.0, 7.0], (400, 2))
    goals = starts + rng.normal(0.0, 1.0, (400, 1)) * rng.normal(0.0, 1.5, (400, 2))
    graph = routing._corner_graph(scene, clearance, segs)
    far = [graph.far_from_segments(s, g) for s, g in zip(starts, goals, strict=True)]
    assert 40 < sum(far) < 360  # both kinds of query
    for s, g, f in zip(starts, goals, far, strict=True):
        if f:
            ends = np.stack([s, g])
            near = routing._segment_distances(ends[[0, 1, 0]], ends[[0, 1, 1]], segs).min(axis=1)
            assert near.min() > clearance + 1e-3
    shortcut = [routing.route(s, g, scene, clearance) for s, g in zip(starts, goals, strict=True)]
    monkeypatch.setattr(routing._CornerGraph, "far_from_segments", lambda *_: False)
    for s, g, want in zip(starts, goals, shortcut, strict=True):
        assert _equal(routing.route(s, g, scene, clearance), want)
