"""Routes round a scene's obstacles: the per-scene corner graph is a memo, never a change."""

import gc

import numpy as np

from crowdsim import routing
from crowdsim.world import Obstacles


def _scene() -> Obstacles:
    boxes = [np.array([[x, y], [x + 1.0, y], [x + 1.0, y + 2.0], [x, y + 2.0]])
             for x, y in ((2.0, -1.0), (4.5, 0.5), (3.0, 3.0), (6.0, -2.5))]  # fmt: skip
    return Obstacles(polygons=tuple(boxes)).with_segments(np.array([[[0.0, 6.0], [9.0, 6.0]]]))


def test_memoised_routes_equal_fresh_ones_bitwise() -> None:
    rng = np.random.default_rng(3)
    queries = [(rng.uniform(-1, 9, 2), rng.uniform(-1, 9, 2)) for _ in range(40)]
    scene = _scene()
    cached = [routing.route(s, g, scene, 0.55) for s, g in queries]
    assert sum(len(r) > 2 for r in cached) >= 5  # some go round corners
    for (s, g), want in zip(queries, cached, strict=True):
        routing._GRAPHS.clear()  # a fresh graph for each query: what the memo replaces
        got = routing.route(s, g, scene, 0.55)
        assert len(got) == len(want)
        assert all(np.array_equal(a, b) for a, b in zip(got, want, strict=True))


def test_a_scene_graph_goes_with_its_obstacles() -> None:
    scene = _scene()
    routing.route([0.0, 0.0], [8.0, 1.0], scene, 0.55)
    key = (id(scene), 0.55)
    assert key in routing._GRAPHS
    del scene
    gc.collect()
    assert key not in routing._GRAPHS  # a later scene with the same id gets its own graph
