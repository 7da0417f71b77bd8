"""The second-order check at the SQP's stopping points (robot/mpc/curvature.py)."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks.mpc_solve import scene, straight_path
from robot.limits import MEASURED
from robot.mpc import MpcConfig, StepPlanner, apply_first_step
from robot.mpc.curvature import negative_curvature, row_entries


def _null_space_curvature(h: np.ndarray, g: np.ndarray) -> float:
    """The lowest eigenvalue of h on the null space of g's rows (SVD), +inf if it is {0}."""
    if g.shape[0] == 0:
        return float(np.linalg.eigvalsh(h)[0])
    _, sv, vt = np.linalg.svd(g)
    z = vt[int(np.sum(sv > 1e-10)):].T
    return float(np.linalg.eigvalsh(z.T @ h @ z)[0]) if z.shape[1] else np.inf


@pytest.mark.parametrize("seed", range(40))
def test_finds_the_negative_curvature_on_the_active_rows(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n, m = 8, int(rng.integers(0, 7))
    q = np.linalg.qr(rng.normal(size=(n, n)))[0]
    h = q @ np.diag(rng.uniform(-3.0, 5.0, n)) @ q.T
    g = rng.normal(size=(m + 2, n + 1))  # (a slack column beyond n: ignored)
    y = np.r_[rng.uniform(0.5, 2.0, m) * rng.choice([-1.0, 1.0], m), 0.0, 0.0]  # 2 inactive
    rows, cols = np.nonzero(np.ones_like(g))
    d = np.zeros(n)
    lam = negative_curvature(h, g[rows, cols], *row_entries(rows, cols, m + 2), y, 1e-6, d)
    want = _null_space_curvature(h, g[:m, :n])
    if want < -1e-3:
        assert lam == pytest.approx(want, rel=1e-3)
        assert np.linalg.norm(d) == pytest.approx(1.0)
        assert np.abs(g[:m, :n] @ d).max(initial=0.0) < 1e-3  # (within |lambda| / mu of null g)
        assert d @ h @ d < 0.0
    elif want > 1e-3:
        assert lam == 0.0


def _closed_loop(escapes: int, steps: int = 12) -> list[float]:
    """Plan costs along the benchmark's scene 33 (seed 24's scene 9), where the SQP stops at
    a saddle at step 11 (a robot backing away from a pedestrian: docs/mpc.md).  The saddle
    is the box's (MEASURED, the default when it was found); under REGION the closed loop
    walks elsewhere and does not reach it."""
    cfg = MpcConfig(qp_solver="daqp", curvature_escapes=escapes)
    planner = StepPlanner(cfg, MEASURED)
    state, goal, peds = scene(33)
    costs = []
    for _ in range(steps):
        path = straight_path(state, goal, cfg.horizon)
        res = planner.solve(state, path, goal, peds)
        costs.append(res.cost)
        state = apply_first_step(state, res)
        peds = peds.copy()
        peds[:, :2] += MEASURED.step_time * peds[:, 2:4]
    return costs


def test_the_sqp_leaves_a_saddle_it_used_to_stop_at() -> None:
    off, on = _closed_loop(0), _closed_loop(2)
    assert off[:11] == on[:11]  # no escape before: the same plans, bit for bit
    assert on[11] < 0.95 * off[11]  # measured: 394.3 against 436.1 (IPOPT 222.8)
