"""The condensed QP linearised and solved by DAQP in one compiled call.

An SQP iteration with the DAQP back end on the condensed form was two compiled calls with
Python between them: the linearisation (condensed_kernel.load_condensed, then a region's turn
and change rows and the relaxed linear bounds) and DAQP's gather, solve and scatter
(qp_daqp.solve_dense), handed over through the back end's buffers.  Here they are one call
on the same buffers, in the same order, so the answers are bitwise those of the two calls;
what goes is the Python between them and one argument unboxing of the buffers.  Used by
:meth:`robot.mpc.condensed.CondensedQp.load_solve` where DAQP's C entry point is usable
(robot/mpc/daqp_c.py); elsewhere the two calls remain.

Example:
    >>> import numpy as np
    >>> from robot.lip import LipState, rollout
    >>> from robot.mpc import MpcConfig, build_problem
    >>> from robot.mpc.condensed import CondensedQp
    >>> cfg = MpcConfig()
    >>> path = np.column_stack([0.2 * np.arange(1, 9), np.zeros(8)])
    >>> prob = build_problem(LipState(0, 0, 0, 0.5), path, path[-1], np.zeros((0, 4)), cfg)
    >>> qp, u = CondensedQp(cfg), prob.u_ref
    >>> qp.set_up(prob.kernel_arrays, rollout(prob.s0, u), u)
    >>> fused = qp.load_solve(prob.kernel_arrays, rollout(prob.s0, u), u, None, False)
    >>> qp.load(prob.kernel_arrays, rollout(prob.s0, u), u, None, False)
    >>> bool(np.array_equal(fused.x, qp.solve(None).x))
    True
"""

from __future__ import annotations

from numba import njit

from robot.mpc.condensed_kernel import load_condensed
from robot.mpc.linearisation import relax_missed_bounds
from robot.mpc.qp_daqp import solve_dense
from robot.mpc.rate_rows import write_rate_bounds
from robot.mpc.turn_rows import write_turn_bounds


@njit(cache=True)
def load_solve_daqp(  # pragma: no cover - compiled
    s, u, y, use_y, soft, prob_ref, prob_target, prob_uref, w, peds, active, cbf, lat,
    lims, coef4, margin, soft_below, floor, dmat, dxd, tidx, tval, slack_l2, p_pos, a_pos, r_cbf0,
    r_input0, r_lat0, lat_pos, px, ax, qv, lo, hi, h_raw,
    turn_planes, turn_rows, rate_rows, rate_xdot_at, relax_rows,
    p_r, p_c, a_r, a_c, simple_pos, general, gpos, H, A, f, bu, bl, sense, vmap, xfix, offset,
    gmap, grad, fn, settings, x, lam, problem, result,
):  # fmt: skip
    """load_condensed (its arguments first), a region's turn rows (``turn_planes`` with
    rows) and change rows (``rate_rows``, (N, 0) without; their speed entries at
    ``rate_xdot_at``), the linear bounds the rollout misses relaxed (``relax_rows``, none: not
    relaxed), then solve_dense warm-started from ``y`` (DAQP's dense buffers and C entry
    after it).  Returns (h_raw above the floor, optimal and finite, DAQP iterations, dz, y,
    the QP's objective)."""
    convex = load_condensed(
        s, u, y, use_y, soft, prob_ref, prob_target, prob_uref, w, peds, active, cbf, lat,
        lims, coef4, margin, soft_below, floor, dmat, dxd, tidx, tval, slack_l2, p_pos, a_pos,
        r_cbf0, r_input0, r_lat0, lat_pos, px, ax, qv, lo, hi, h_raw,
    )  # fmt: skip
    if turn_planes.shape[0] > 0:
        write_turn_bounds(s, u, turn_planes, turn_rows, lo, hi)
    if rate_rows.shape[1] > 0:
        write_rate_bounds(s, u, lat, rate_rows, rate_xdot_at, ax, lo, hi)
    relax_missed_bounds(lo, hi, relax_rows)
    ok, iters, dz, y_out, model = solve_dense(
        px, p_r, p_c, ax, a_r, a_c, qv, lo, hi, y, True, simple_pos, general, gpos,
        H, A, f, bu, bl, sense, vmap, xfix, offset, gmap, grad, fn, settings, x, lam, problem,
        result,
    )  # fmt: skip
    return convex, ok, iters, dz, y_out, model
