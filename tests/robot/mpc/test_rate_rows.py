"""A region's change rows (robot/mpc/rate_rows.py): the convex minorant of the measured change
bound, and the rows' speed entries and bounds as the program's derivatives in both QP forms
(finite differences, the turn rows beside them)."""

from __future__ import annotations

import numpy as np
import pytest

from robot.limits import REGION, SpeedBound
from robot.lip import LipState, rollout, step_coefficients
from robot.mpc import MpcConfig, build_problem
from robot.mpc.condensed import CondensedQp
from robot.mpc.lateral import lateral_rollout
from robot.mpc.rate_rows import change_knots, convex_minorant
from robot.mpc.sparse import SparseQp


def test_the_planners_change_bound_is_the_convex_minorant_of_the_measured_one() -> None:
    """Below the measured staircase at every speed the MPC commands, convex (so each QP's
    tangent is below it too), and equal to it at the staircase's lower corners."""
    v_all, r_dth_all, r_lat_all = change_knots(REGION)
    inside = v_all <= _kappa() * REGION.v_sag_max + 1e-12  # the mean speeds it commands
    v, r_dth, r_lat = v_all[inside], r_dth_all[inside], r_lat_all[inside]
    speeds = np.linspace(v[0], v[-1], 2001)
    for r, measured in ((r_dth, REGION.dth_change_bound), (r_lat, REGION.v_lat_change_bound)):
        at = np.interp(speeds, v, r)
        assert np.all(at <= measured(speeds) + 1e-12)
        slopes = np.diff(r) / np.diff(v)
        assert np.all(np.diff(slopes) >= -1e-12)
        for i in range(len(v) - 1):  # every tangent lies below r everywhere
            tangent = r[i] + slopes[i] * (speeds - v[i])
            assert np.all(tangent <= at + 1e-12)
        assert np.allclose(r[1:-1], measured(v[1:-1]))  # through the staircase's corners
    # REGION: 0.13 rad from 0.31 m/s, 0.065 from 0.61, 0.03 from 0.81 (mean speeds)
    assert np.interp([0.31, 0.61, 0.81], v, r_dth) == pytest.approx([0.13, 0.065, 0.03])


def _kappa() -> float:
    from robot.mpc.lateral import KAPPA, lateral_array

    return float(lateral_array(REGION)[KAPPA])


def test_beyond_the_commanded_speeds_the_change_bound_is_the_measured_one() -> None:
    """Faster than the MPC commands (a step's start only: the speed walked) r is the measured
    bound, at most r at the top speed: REGION's change bound is 0 above 1.15 m/s mean."""
    v, r_dth, r_lat = change_knots(REGION)
    top = _kappa() * REGION.v_sag_max
    beyond = v > top + 1e-12
    assert beyond.any()
    for r, measured in ((r_dth, REGION.dth_change_bound), (r_lat, REGION.v_lat_change_bound)):
        at_top = float(np.interp(top, v, r))
        assert np.allclose(r[beyond], np.minimum(at_top, measured(v[beyond])))
    assert float(np.interp(1.2, v, r_dth)) == 0.0


def test_a_slowed_replans_change_bounds_beyond_its_top_are_the_measured_ones() -> None:
    """slack_replan's slowed limits (top 0.34 m/s) keep their own r at their speeds (0.26 at
    the top) and the measured bound faster, where only the speed walked at a step's start
    gets (0.065 walking 0.85 m/s), not r at 0.34 m/s held flat (univ_fig5 seed 6 fell); and no
    row of a speed at the top looks ahead past it."""
    from dataclasses import replace

    from robot.mpc.lateral import lateral_array
    from robot.mpc.rate_rows import LOOK_AHEAD, change_segments

    slow = replace(REGION, v_sag_max=0.34)
    v, r_dth, _ = change_knots(slow)
    top = _kappa() * 0.34
    assert float(np.interp(top, v, r_dth)) == pytest.approx(0.2625, abs=1e-3)
    walked = _kappa() * 0.85
    assert float(np.interp(walked, v, r_dth)) == pytest.approx(
        float(REGION.dth_change_limit(walked)))
    lat = lateral_array(slow)
    r_top, slope, _, _ = change_segments(lat, 0.34, LOOK_AHEAD)  # the row at the cap
    assert r_top == pytest.approx(0.2625, abs=1e-3) and slope <= 0.0
    assert change_segments(lat, 0.85, LOOK_AHEAD)[0] <= float(REGION.dth_change_limit(walked))


def test_a_convex_bound_is_its_own_minorant() -> None:
    bound = SpeedBound(speeds=(0.0, 0.5, 1.0), values=(0.3, 0.1, 0.05))
    v, r = convex_minorant(bound, 0.0, 1.0)
    assert v.tolist() == [0.0, 0.5, 1.0] and r.tolist() == [0.3, 0.1, 0.05]


def _problem(cfg: MpcConfig, seed: int = 4):
    """A region problem at 0.5 m/s (inside one segment of every bound: the rows are smooth
    there), inputs near steady walking with turns and lateral speeds that change."""
    rng = np.random.default_rng(seed)
    xdot = 0.5
    speeds = np.r_[xdot, xdot + rng.uniform(-0.03, 0.03, 8)]  # xdot_0..xdot_8
    coef = step_coefficients(REGION)
    u = np.column_stack([
        (speeds[1:] - coef.c * speeds[:-1]) / coef.d,
        0.04 + np.cumsum(rng.uniform(-0.05, 0.05, 8)),  # changes inside r (~0.1 here)
        np.cumsum(rng.uniform(-0.05, 0.05, 8)) if cfg.lateral else np.zeros(8),
    ])  # fmt: skip
    lateral = (0.05, float(u[0, 2])) if cfg.lateral else (0.0, 0.0)
    path = np.column_stack([0.2 * np.arange(1, 9), 0.05 * np.arange(1, 9)])
    peds = np.array([[1.0, 0.6, -0.3, 0.1]])
    prob = build_problem(LipState(0.0, 0.0, 0.1, xdot), path, np.array([3.0, 1.0]), peds, cfg,
                         REGION, lateral=lateral, turn=0.04)  # fmt: skip
    return prob, u


def _region_rows(prob, lay, planes, S, U, change_rows, at) -> dict[int, float]:
    """The region's row functions c(z) whose gradients are the rows of A: the turn rows
    u_dth -+ b xdot, the change rows (conftest's change_rows)."""
    out = {}
    for i, (_a, b) in enumerate(planes):
        for q in range(lay.horizon):
            out[lay.turn_rows[q, 2 * i]] = U[q, 1] - b * S[q + 1, 3]
            out[lay.turn_rows[q, 2 * i + 1]] = U[q, 1] + b * S[q + 1, 3]
    return out | change_rows(lay, S, U, prob.lateral, REGION, at)


def _check(qp, lay, z0, unpack, n_vars, change_rows) -> None:
    """A's region rows against finite differences of _region_rows, and the change rows' bounds:
    each row c(z) <= 0 (upper) or >= 0 (lower) as c(z0) + A dz."""
    at = unpack(z0)[0][:, 3]
    rows = sorted(_region_rows(qp.problem, lay, qp.turn_planes, *unpack(z0), change_rows, at))
    assert len(rows) == lay.turn_rows.size + lay.rate_rows.size and lay.rate_rows.shape[1] == 8

    def c(z):
        got = _region_rows(qp.problem, lay, qp.turn_planes, *unpack(z), change_rows, at)
        return np.array([got[r] for r in rows])

    eye, eps = np.eye(z0.size)[:n_vars], 1e-6  # the inputs' (and states') columns
    jac = np.array([(c(z0 + eps * e) - c(z0 - eps * e)) / (2 * eps) for e in eye]).T
    A = qp.matrices()[2].toarray()
    np.testing.assert_allclose(A[rows, :n_vars], jac, atol=1e-6)
    at = c(z0)
    free = lay.rate_rows[0, 4:]  # the lateral change rows of stage 0 (v_lat,0 is fixed)
    for i, r in enumerate(rows):
        if r not in lay.rate_rows:  # (the turn rows: c <= a_i, c >= -a_i)
            continue
        if r in free:
            assert qp.lo[r] <= -1e29 and qp.hi[r] >= 1e29
        elif qp.hi[r] < 1e29:  # an upper row (the iterate inside: no relaxation)
            assert at[i] < 0.0 and qp.hi[r] == pytest.approx(-at[i], abs=1e-12)
        else:
            assert at[i] > 0.0 and qp.lo[r] == pytest.approx(-at[i], abs=1e-12)
    # the change rows carry speed entries (r falls with speed at 0.5 m/s)
    assert np.count_nonzero(A[lay.rate_rows[:, :4].ravel()][:, :n_vars]) > 2 * lay.horizon * 4


def test_sparse_region_rows_are_the_programs_derivatives(change_rows) -> None:
    cfg = MpcConfig(qp_form="sparse")
    qp = SparseQp(cfg, REGION)
    lay = qp.layout
    prob, u = _problem(cfg)
    s = rollout(prob.s0, u[:, :2], REGION)
    assert np.all(np.abs(s[:, 3] - 0.5) < 0.05)  # away from the kinks
    qp.load(prob.kernel_arrays, s, u, None)
    qp.problem = prob

    def unpack(z):
        return np.vstack([prob.s0, z[lay.state_vars]]), z[lay.input_vars]

    z0 = np.zeros(lay.n_vars)
    z0[lay.state_vars], z0[lay.input_vars] = s[1:], u
    _check(qp, lay, z0, unpack, lay.n_vars, change_rows)


def test_condensed_region_rows_are_the_programs_derivatives(change_rows) -> None:
    cfg = MpcConfig(qp_form="condensed")
    qp = CondensedQp(cfg, REGION)
    lay = qp.layout
    prob, u = _problem(cfg)
    s = lateral_rollout(prob.s0, u, prob.lateral, REGION)
    qp.load(prob.kernel_arrays, s, u, None, False)
    qp.problem = prob
    tm = qp.tmat
    nw = tm.shape[0]

    def unpack(w):
        inputs = (tm @ w[:nw]).reshape(-1, 3)
        return lateral_rollout(prob.s0, inputs, prob.lateral, REGION), inputs

    w0 = np.zeros(lay.n_vars)
    w0[:nw] = np.linalg.solve(tm, u.ravel())
    _check(qp, lay, w0, unpack, nw, change_rows)


def test_same_pieces_sees_a_speed_cross_a_knot_of_the_change_bound() -> None:
    """rate_rows.same_pieces (the SQP's tol_model stop): the same rollout keeps every piece;
    a speed moved across one of r's knots does not."""
    import numpy as np

    from robot.limits import REGION
    from robot.mpc.lateral import KAPPA, lateral_array
    from robot.mpc.rate_rows import change_knots, same_pieces

    lat = lateral_array(REGION, 0.0, 0.0)
    v, _, _ = change_knots(REGION)
    s = np.zeros((9, 4))
    s[:, 3] = 0.5 * (v[1] + v[2]) / lat[KAPPA]  # mid-piece, away from the look-ahead
    assert same_pieces(lat, s, s.copy())
    t = s.copy()
    t[4, 3] = 0.5 * (v[2] + v[3]) / lat[KAPPA]  # the next piece at one stage
    assert not same_pieces(lat, s, t)
