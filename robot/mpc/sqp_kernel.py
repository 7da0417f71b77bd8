"""The SQP iterations of the DAQP back end on the condensed QP form in one compiled call.

robot/mpc/sqp.py's loop, for an exact back end whose QP is linearised and solved in one
compiled call (robot/mpc/condensed_daqp.py), ran each iteration through Python: the fused QP
call (65 arguments unboxed per QP), the step's inputs (du = T dw), its slope, the line search
(another 20 arguments) and the stopping rules, with a few small arrays and a result object
per QP.  :func:`sqp_iterations` runs the same iterations, in the same order and with the same
arithmetic (``np.dot`` for the step and the slope: the BLAS calls NumPy makes), so its plans
are bitwise those of the Python loop; it returns at the points where the Python loop leaves
the iterations (a stopping point, the iteration budget, a failed QP), and the caller goes on
from there (the saddle check at a stopping point, the result).  The Python loop stays for the
other back ends and forms, and where DAQP's C entry point is not usable.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from robot.mpc.condensed_daqp import load_solve_daqp
from robot.mpc.kernels import line_search
from robot.mpc.rate_rows import same_pieces

# sqp_iterations' outcomes: the iterations ended (converged or not), or the first QP failed
# (the caller plans a safe stop)
ENDED, FIRST_QP_FAILED = 0, 1


@njit(cache=True)
def sqp_iterations(  # pragma: no cover - compiled
    s0, u_bar, s_bar, merit, g_bar, y, have_y, soft, iters, qp_iters, max_iter, rules,
    steps, bounds, coef4, arrays, zero_y, head, fn, settings, tail, tmat, qv,
):  # fmt: skip
    """SQP iterations from (u_bar, s_bar, merit, g_bar) with duals ``y`` (``have_y``: False
    for sqp.py's ``y = None``) until a stopping rule fires, ``max_iter`` iterations are done or
    a QP fails.  ``rules`` = (tol_cost, slack_tol, armijo, tol, tol_taken, taken_match,
    tol_model, tol_gain); ``steps``: the line search's; ``arrays``: the problem's kernel
    arrays; ``head`` / ``tail``: the fused call's arguments before / after DAQP's C entry
    ``fn`` and ``settings`` (CondensedQp._fused_arguments); ``tmat``: du = T dw; ``qv``: the
    QP's gradient buffer (written by each linearisation).

    Returns (outcome, u_bar, s_bar, merit, g_bar, y, have_y, soft, iters, qp_iters,
    converged, convex: the last QP's Hessian needed no clip)."""
    tol_cost, slack_tol, armijo, tol, tol_taken, taken_match, tol_model, tol_gain = rules
    lat = arrays[7]
    nu = tmat.shape[0]
    g_min = _least(g_bar)
    converged = False
    convex = False
    while iters < max_iter:
        ok, finite = False, False
        dz, y_out = zero_y[:0], y
        model = 0.0
        for _attempt in range(2):
            convex, ok, qp_it, dz, y_out, model = load_solve_daqp(
                s_bar, u_bar, y if have_y else zero_y, have_y, soft, *arrays, *head, fn,
                settings, *tail,
            )  # fmt: skip
            qp_iters += qp_it
            total = 0.0
            finite = True
            for v in dz:
                if not math.isfinite(v):
                    finite = False
                total += v
            finite = finite and math.isfinite(total)
            if soft or (ok and finite):
                break
            # the hard rows are infeasible: every CBF row gets a slack
            soft, have_y = True, False
        iters += 1
        if not ok or not finite:
            if iters == 1:
                return (FIRST_QP_FAILED, u_bar, s_bar, merit, g_bar, y, have_y, soft, iters,
                        qp_iters, converged, convex)  # fmt: skip
            break
        y, have_y = y_out, True
        du = np.dot(tmat, dz[:nu]).reshape(-1, 3)
        slope = np.dot(qv, dz)
        violated = g_min < -slack_tol
        if slope >= -tol_cost * (1.0 + abs(merit)):
            if violated and not soft:
                soft, have_y = True, False  # stuck with violated rows: slacks on every row
                continue
            converged = True  # (almost) no descent left: a KKT point of the program
            break
        u_try, s_try = np.empty_like(u_bar), np.empty_like(s_bar)
        g_try = np.empty_like(g_bar)
        alpha, m_try = line_search(
            s0, u_bar, du, merit, slope, armijo, steps, bounds, coef4, *arrays, u_try, s_try,
            g_try,
        )  # fmt: skip
        if not alpha > 0.0:
            if violated and not soft:
                soft, have_y = True, False
                continue
            converged = True  # (an exact QP: no precise re-solve)
            break
        step = _largest_change(u_try, u_bar)
        gain = merit - m_try
        s_before = s_bar
        u_bar, s_bar, merit, g_bar = u_try, s_try, m_try, g_try
        g_min = _least(g_bar)
        if step < tol:
            converged = True
            break
        scale = 1.0 + abs(merit)
        if alpha == 1.0 and tol_taken > 0.0 and (soft or g_min >= -slack_tol):
            # sqp.py: a full step that predicted little and gained what it predicted
            predicted = -model
            if predicted < tol_taken * scale and (abs(gain - predicted) <= taken_match * predicted):
                converged = True
                break
            if abs(gain - predicted) < tol_model * scale and same_pieces(lat, s_before, s_bar):
                converged = True
                break
        if alpha == 1.0 and gain < tol_gain * scale:
            if g_min >= -slack_tol or soft:
                converged = True
                break
    return (ENDED, u_bar, s_bar, merit, g_bar, y, have_y, soft, iters, qp_iters, converged,
            convex)  # fmt: skip


@njit(cache=True)
def _least(g):  # pragma: no cover - compiled
    """g.min(initial=inf), NaN if g holds one (as NumPy's)."""
    out = np.inf
    for v in g.ravel():
        if v != v:
            return v
        if v < out:
            out = v
    return out


@njit(cache=True)
def _largest_change(a, b):  # pragma: no cover - compiled
    """np.max(np.abs(a - b)), NaN if a difference is one (as NumPy's)."""
    out = 0.0
    first = True
    for q in range(a.shape[0]):
        for c in range(a.shape[1]):
            d = abs(a[q, c] - b[q, c])
            if d != d:
                return d
            if first or d > out:
                out, first = d, False
    return out
