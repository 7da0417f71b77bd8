"""Helpers of the step-planner tests: the straight path, the bound checks, a test problem."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from robot.limits import DEFAULT_LIMITS as LIM
from robot.lip import LipState, com_offset_end
from robot.mpc import MpcConfig, MpcProblem, MpcResult, build_problem
from robot.mpc.lateral import lateral_array, lateral_rollout

HORIZON = MpcConfig().horizon


def _straight_path(state: LipState, goal: np.ndarray, speed: float | None = None) -> np.ndarray:
    speed = 0.7 * LIM.v_sag_max if speed is None else speed  # 0.7 m/s published
    pos = np.array([state.x, state.y])
    d = goal - pos
    dist = float(np.hypot(*d))
    s = np.minimum(speed * LIM.step_time * np.arange(1, HORIZON + 1), dist)
    return pos + d / max(dist, 1e-9) * s[:, None]


def _check_bounds(res: MpcResult, tol: float = 1e-7) -> None:
    assert np.all(np.isfinite(res.states)) and np.all(np.isfinite(res.u_f))
    assert np.all(res.u_f >= LIM.u_f_min - tol) and np.all(res.u_f <= LIM.u_f_max + tol)
    assert np.all(np.abs(res.u_dth) <= LIM.dth_max + tol)
    v = res.states[1:, 3]
    assert np.all(v >= LIM.v_sag_min - tol) and np.all(v <= LIM.v_sag_max + tol)
    # a region's coupled bound: each step's turn inside it at the speed the step ends at
    assert np.all(np.abs(res.u_dth) <= LIM.dth_limit(v) + tol)
    offset = com_offset_end(res.states[:-1, 3], res.u_f)
    assert np.all(np.abs(offset) <= LIM.com_offset_max + tol)
    # the lateral commands inside the envelope beside the speed they are walked with
    lat = lateral_array(LIM, res.lateral_start, res.u_lat[0])
    kappa = lat[3]
    g = LIM.v_lat_limit(kappa * res.states[1:-1, 3])
    assert np.all(np.abs(res.u_lat[1:]) <= g + tol)
    # the predicted states are the LIP rollout of the planned inputs with the lateral drift
    traj = lateral_rollout(res.states[0], res.inputs, lat, LIM)
    np.testing.assert_allclose(traj[:, :2], res.states[:, :2], atol=1e-9)


def _derivative_problem(cfg: MpcConfig, n_rows: int) -> tuple[MpcProblem, np.ndarray, np.ndarray]:
    """(problem, inputs (8, 3), duals) of the finite-difference tests: three pedestrians near
    a slanted path, seeded random inputs (lateral ones and a lateral drift already commanded
    when ``cfg.lateral``) and QP duals for ``n_rows`` rows."""
    rng = np.random.default_rng(1)
    state = LipState(0.0, 0.0, 0.3, 0.5)
    path = np.column_stack([0.2 * np.arange(1, 9), 0.05 * np.arange(1, 9)])
    peds = np.array([[1.0, 0.5, -0.3, 0.1], [2, -0.2, 0, 0], [0.5, 1.0, 0.2, -0.2]])
    u = rng.uniform(-0.05, 0.2, (8, 3))
    lateral = (0.12, float(u[0, 2]))
    if not cfg.lateral:
        u[:, 2], lateral = 0.0, (0.0, 0.0)
    prob = build_problem(state, path, np.array([3.0, 1.0]), peds, cfg, lateral=lateral)
    return prob, u, rng.normal(size=n_rows)


def _change_rows(lay, S: np.ndarray, U: np.ndarray, lat: np.ndarray, limits, at: np.ndarray):
    """A region's change-row functions c(z) (row -> value) whose gradients are A's rows:
    change -+ r_i(kappa xdot_e), r_i the piece of r the QP takes at the iterate's speeds
    ``at`` (N+1,) (robot/mpc/rate_rows.py: LOOK_AHEAD); the lateral rows of stage 0 v_lat,0
    alone (free rows).  Empty without change bounds."""
    from robot.mpc.lateral import KAPPA
    from robot.mpc.rate_rows import LOOK_AHEAD, change_knots, has_rate_rows, last_turn

    if not has_rate_rows(limits):
        return {}
    v, r_dth, r_lat = change_knots(limits)
    kappa, turn = lat[KAPPA], last_turn(lat)

    def piece(r, mean, mean_at):
        i = int(np.clip(np.searchsorted(v, mean_at + LOOK_AHEAD, side="right") - 1, 0, v.size - 2))
        if mean_at + LOOK_AHEAD < v[0] or mean_at + LOOK_AHEAD >= v[-1]:  # flat beyond the ends
            return r[0] if mean_at + LOOK_AHEAD < v[0] else r[-1]
        return r[i] + (r[i + 1] - r[i]) / (v[i + 1] - v[i]) * (mean - v[i])

    out = {}
    for q in range(lay.horizon):
        for c, r in ((0, r_dth), (1, r_lat)):
            prev = (turn if q == 0 else U[q - 1, 1]) if c == 0 else (U[q - 1, 2] if q else 0.0)
            change = U[q, 1 + c] - prev
            for e in range(2):
                free = c == 1 and q == 0
                bound = 0.0 if free else piece(r, kappa * S[q + e, 3], kappa * at[q + e])
                out[lay.rate_rows[q, 4 * c + 2 * e]] = change - bound
                out[lay.rate_rows[q, 4 * c + 2 * e + 1]] = change + bound
    return out


@pytest.fixture(scope="session")
def change_rows() -> Callable[..., dict]:
    return _change_rows


@pytest.fixture(scope="session")
def straight_path() -> Callable[..., np.ndarray]:
    """Waypoints (N, 2) straight to the goal at 0.7 v_sag_max (or ``speed``), stopping there."""
    return _straight_path


@pytest.fixture(scope="session")
def check_bounds() -> Callable[..., None]:
    """Asserts every linear bound of the program and that the states are the inputs' rollout."""
    return _check_bounds


@pytest.fixture(scope="session")
def derivative_problem() -> Callable[..., tuple[MpcProblem, np.ndarray, np.ndarray]]:
    return _derivative_problem
