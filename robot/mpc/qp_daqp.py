"""DAQP back end: the step planner's QPs solved exactly by a dual active-set method (dense).

The QP forms hand every back end the same sparse QP (``lo <= A x <= hi``, P's upper triangle
in CSC; :mod:`robot.mpc.qp`); here it is gathered into DAQP's dense form at each solve, by one
compiled pass over the CSC values:

* rows with a single entry (the velocity, heading-change and slack rows of the condensed QP)
  become DAQP's simple bounds on their variable, scaled by the entry;
* a variable whose simple bounds meet (lo == hi: the slack of a hard CBF row, fixed at zero)
  is eliminated: its value moves into f and the other rows' bounds.  DAQP would otherwise
  carry it as a bound that is active in every iteration, so the slack-free twin of the
  condensed QP that OSQP needs is not needed here;
* the other rows are DAQP's general rows, less those with no finite bound that the warm
  start leaves inactive (the CBF rows of padding pedestrians): DAQP would never add them, and
  its answer is bitwise the same without them (tests/robot/mpc/test_daqp_c.py).

The solve is one compiled call where robot.mpc.daqp_c knows the installed DAQP's structs
(gather, DAQP's C solver, scatter; bitwise what ``daqp.solve`` gives), else ``daqp.solve``.

Warm start: the sign of each row's multiplier in the warm-start duals (the last QP's, shifted
by one stage between walking steps) marks the row active at its upper (+) or lower (-) bound;
DAQP drops the ones that do not belong to the new active set.  The answer comes back in the
sparse QP's variables and rows with OSQP's sign convention (an eliminated variable's bound
gets the multiplier its stationarity asks for), and with the QP's objective at the answer
(the model's predicted change, exact here).

Example:
    >>> import numpy as np, scipy.sparse as sp
    >>> from robot.mpc import MpcConfig
    >>> P, A = sp.csc_matrix(np.eye(2)), sp.csc_matrix(np.eye(2))
    >>> qp = DaqpBackend(P, np.array([-1.0, 0.0]), A, np.full(2, -0.5), np.full(2, 0.5),
    ...                  MpcConfig())
    >>> sol = qp.solve()
    >>> sol.usable, sol.x.tolist(), sol.y.tolist()
    (True, [0.5, 0.0], [0.5, 0.0])
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import daqp
import numpy as np
import scipy.sparse as sp
from numba import njit

from robot.mpc.daqp_c import PROBLEM_WORDS, RESULT_WORDS, DaqpC, c_solver, quadprog
from robot.mpc.qp import QP_INF, QpSolution, QpStatus

if TYPE_CHECKING:
    from robot.mpc.config import MpcConfig

_OPTIMAL = (1, 2)  # DAQP's exit flags: optimal, optimal with soft constraints
_INFEASIBLE = -1
# a QP of the planner's sizes takes 5-50 active-set iterations; far more means cycling
ITER_LIMIT = 1000


class DaqpBackend:
    """The QP gathered into dense form and solved with DAQP at every :meth:`solve`.

    Exact: :meth:`set_precise` and :meth:`reset_step_size` have nothing to do, and the SQP
    may trust the answer (``exact = True``)."""

    exact = True  # answers are exact optima (the SQP skips its precise re-solves)
    drops_fixed_variables = True  # no slack-free twin QP needed (see the module docstring)

    def __init__(
        self, P: sp.csc_matrix, q: np.ndarray, A: sp.csc_matrix, lo: np.ndarray,  # noqa: N803
        hi: np.ndarray, config: MpcConfig,
    ) -> None:  # fmt: skip
        self.config = config
        n, m = P.shape[0], A.shape[0]
        self._p_r, self._p_c = _entries(P)
        self._a_r, self._a_c = _entries(A)
        # a row with one entry bounds its variable alone: the first such row of a variable
        # becomes a simple bound, any further one stays a general row
        per_row = np.bincount(self._a_r, minlength=m)
        self._simple_pos = np.full(n, -1, dtype=np.int64)  # entry index in A.data
        row_is_simple = np.zeros(m, dtype=np.bool_)
        for e in np.flatnonzero(per_row[self._a_r] == 1):
            col, row = self._a_c[e], self._a_r[e]
            if self._simple_pos[col] < 0:
                self._simple_pos[col] = e
                row_is_simple[row] = True
        self._general = np.flatnonzero(~row_is_simple).astype(np.int64)
        ng = self._general.size
        self._gpos = np.full(m, -1, dtype=np.int64)  # each row's general index, -1: simple
        self._gpos[self._general] = np.arange(ng)
        self._H = np.zeros(n * n)  # flat: DAQP needs C-contiguous arrays of the used size
        self._A = np.zeros(ng * n)
        self._f = np.zeros(n)
        self._bu = np.zeros(n + ng)
        self._bl = np.zeros(n + ng)
        self._sense = np.zeros(n + ng, dtype=np.int32)
        self._vmap = np.zeros(n, dtype=np.int64)
        self._xfix = np.zeros(n)
        self._offset = np.zeros(ng)
        self._gmap = np.zeros(ng, dtype=np.int64)  # each general row's dense index, -1: left out
        self._grad = np.zeros(n)
        self._y_warm = np.zeros(m)
        self._warm = False
        self._p_values = np.asarray(P.data, dtype=float).copy()
        self._a_values = np.asarray(A.data, dtype=float).copy()
        self._q, self._lo, self._hi = q.astype(float), lo.astype(float), hi.astype(float)
        self.n_vars, self.n_rows = n, m
        # the compiled path's answer buffers and struct scratch (its solver is looked up at
        # each solve: an address must not travel with a copy of this object)
        self._x = np.zeros(n)
        self._lam = np.zeros(n + ng)
        self._c_problem = np.zeros(PROBLEM_WORDS, dtype=np.int64)
        self._c_result = np.zeros(RESULT_WORDS, dtype=np.int64)

    def update(self, q, lo, hi, p_values, a_values) -> None:
        # references, not copies: the QP forms own these buffers and do not write them
        # between update and solve
        self._q, self._lo, self._hi = q, lo, hi
        self._p_values, self._a_values = p_values, a_values

    def warm_start(self, x: np.ndarray, y: np.ndarray) -> None:
        """The signs of ``y`` give the starting active set (``x`` is not used: DAQP starts
        from the active set's own primal)."""
        self._y_warm[:] = y
        self._warm = None  # whether any y is non-zero: found in the compiled solve

    def set_precise(self, precise: bool) -> None:
        """(exact already)"""

    def reset_step_size(self) -> None:
        """(no step size)"""

    def solve(self) -> QpSolution:
        c = c_solver(ITER_LIMIT)
        if c is not None:
            return self._solve_compiled(c)
        if self._warm is None:
            self._warm = bool(np.any(self._y_warm))
        nv, nb, ng = _gather(
            self._p_values, self._p_r, self._p_c, self._a_values, self._a_r, self._a_c,
            self._q, self._lo, self._hi, self._y_warm, self._warm, self._simple_pos,
            self._general, self._gpos, self._H, self._A, self._f, self._bu, self._bl, self._sense,
            self._vmap, self._xfix, self._offset, self._gmap,
        )  # fmt: skip
        H = self._H[: nv * nv].reshape(nv, nv)  # noqa: N806
        A = self._A[: ng * nv].reshape(ng, nv)  # noqa: N806
        f, bu, bl = self._f[:nv], self._bu[: nb + ng], self._bl[: nb + ng]
        x, _, flag, info = daqp.solve(H, f, A, bu, bl, self._sense[: nb + ng],
                                      iter_limit=ITER_LIMIT)  # fmt: skip
        iters = int(info["iterations"])
        if flag not in _OPTIMAL and flag != _INFEASIBLE and self._warm:
            # an active set DAQP could not start from (or cycled from): once more, cold
            x, _, flag, info = daqp.solve(H, f, A, bu, bl, iter_limit=ITER_LIMIT)
            iters += int(info["iterations"])
        dz, y = np.zeros(self.n_vars), np.zeros(self.n_rows)
        if flag not in _OPTIMAL or not np.all(np.isfinite(x)):
            return QpSolution(QpStatus.FAILED, iters, dz, y)
        model = _scatter(
            x, info["lam"], self._p_values, self._p_r, self._p_c, self._a_values, self._a_r,
            self._a_c, self._q, self._simple_pos, self._general, self._gmap, self._vmap,
            self._xfix, nb, self._grad, dz, y,
        )  # fmt: skip
        return QpSolution(QpStatus.SOLVED, iters, dz, y, model)

    def dense_buffers(self) -> tuple:
        """The index maps and dense buffers solve_dense takes after the QP's values and the
        warm start (robot/mpc/condensed_daqp.py)."""
        return (
            self._p_r, self._p_c, self._a_r, self._a_c, self._simple_pos, self._general,
            self._gpos, self._H, self._A, self._f, self._bu, self._bl, self._sense, self._vmap,
            self._xfix, self._offset, self._gmap, self._grad,
        )  # fmt: skip

    def answer_buffers(self) -> tuple:
        """DAQP's primal and dual buffers and the struct scratch, after the C entry point."""
        return self._x, self._lam, self._c_problem, self._c_result

    def _solve_compiled(self, c: DaqpC) -> QpSolution:
        ok, iters, dz, y, model = solve_dense(
            self._p_values, self._p_r, self._p_c, self._a_values, self._a_r, self._a_c,
            self._q, self._lo, self._hi, self._y_warm, self._warm is not False,
            self._simple_pos, self._general, self._gpos, self._H, self._A, self._f, self._bu,
            self._bl, self._sense, self._vmap, self._xfix, self._offset, self._gmap, self._grad,
            c.address, c.settings, self._x, self._lam, self._c_problem, self._c_result,
        )  # fmt: skip
        if not ok:
            return QpSolution(QpStatus.FAILED, int(iters), dz, y)
        return QpSolution(QpStatus.SOLVED, int(iters), dz, y, model)


@njit(cache=True)
def solve_dense(  # pragma: no cover - compiled
    px, p_r, p_c, ax, a_r, a_c, q, lo, hi, y_warm, maybe_warm, simple_pos, general, gpos,
    H, A, f, bu, bl, sense, vmap, xfix, offset, gmap, grad, fn, settings, x, lam, problem, result,
):  # fmt: skip
    """DaqpBackend.solve in one compiled call: _gather, DAQP's C solver (once more cold
    when a warm start fails short of infeasibility), _scatter.  ``maybe_warm``: y_warm may
    hold a non-zero (it is looked at here).  Returns (optimal and finite, iterations, dz, y,
    the QP's objective)."""
    warm = False
    if maybe_warm:
        for i in range(y_warm.shape[0]):
            if y_warm[i] != 0.0:
                warm = True
                break
    nv, nb, ng = _gather(px, p_r, p_c, ax, a_r, a_c, q, lo, hi, y_warm, warm, simple_pos,
                         general, gpos, H, A, f, bu, bl, sense, vmap, xfix, offset,
                         gmap)  # fmt: skip
    m = nb + ng
    flag, iters = quadprog(fn, settings, H, f, A, bu, bl, sense, nv, m, nb, x, lam, problem,
                           result)  # fmt: skip
    if flag != 1 and flag != 2 and flag != _INFEASIBLE and warm:
        for i in range(m):
            sense[i] = 0
        flag, more = quadprog(fn, settings, H, f, A, bu, bl, sense, nv, m, nb, x, lam, problem,
                              result)  # fmt: skip
        iters += more
    dz = np.zeros(vmap.shape[0])
    y = np.zeros(y_warm.shape[0])
    ok = flag == 1 or flag == 2
    for i in range(nv):
        if not math.isfinite(x[i]):
            ok = False
    if not ok:
        return False, iters, dz, y, 0.0
    model = _scatter(x, lam, px, p_r, p_c, ax, a_r, a_c, q, simple_pos, general, gmap, vmap,
                     xfix, nb, grad, dz, y)  # fmt: skip
    return True, iters, dz, y, model


def _entries(m: sp.csc_matrix) -> tuple[np.ndarray, np.ndarray]:
    """(row, column) of every stored entry of a CSC matrix, in its data order."""
    cols = np.repeat(np.arange(m.shape[1]), np.diff(m.indptr))
    return np.ascontiguousarray(m.indices, dtype=np.int64), cols.astype(np.int64)


@njit(cache=True)
def _gather(  # pragma: no cover - compiled
    px, p_r, p_c, ax, a_r, a_c, q, lo, hi, y, warm, simple_pos, general, gpos,
    H, A, f, bu, bl, sense, vmap, xfix, offset, gmap,
):  # fmt: skip
    """DAQP's dense QP (module docstring) into the flat H (nv x nv) and A (ng x nv), f, the
    bounds (nb simple ones first, then the general rows) and the warm-start senses.  Returns
    (nv, nb, ng).  vmap: each variable's dense index, -1 when eliminated at xfix; the variables
    with simple bounds come first.  gmap: each general row's dense index, -1 for a row left
    out: one with no finite bound that the warm start does not mark active (the CBF rows of
    padding pedestrians: half the rows in a crowd).  DAQP never adds such a row (its slack is
    infinite) and its multiplier stays zero; the rows kept keep their order, so DAQP's answer
    is bitwise the same with or without them, for less work per iteration."""
    n, n_general = vmap.shape[0], general.shape[0]
    nb = 0
    for i in range(n):  # variables with simple bounds (unless fixed), in order
        vmap[i] = -1
        xfix[i] = 0.0
        e = simple_pos[i]
        if e < 0:
            continue
        a, r = ax[e], a_r[e]
        if a == 0.0:
            continue
        # the row a x_i in [lo, hi] as a bound on x_i (infinite ends stay infinite)
        low = -QP_INF if lo[r] <= -QP_INF else lo[r] / a
        up = QP_INF if hi[r] >= QP_INF else hi[r] / a
        if a < 0.0:
            low, up = (-QP_INF if hi[r] >= QP_INF else hi[r] / a,
                       QP_INF if lo[r] <= -QP_INF else lo[r] / a)  # fmt: skip
        if low == up:
            xfix[i] = low
            continue
        vmap[i] = nb
        bl[nb], bu[nb] = low, up
        s = 0
        if warm:
            if y[r] * a > 1e-10:
                s = 1  # active at the upper bound
            elif y[r] * a < -1e-10:
                s = 3  # active at the lower bound
        sense[nb] = s
        nb += 1
    nv = nb
    for i in range(n):  # the free variables after them
        if vmap[i] < 0 and (simple_pos[i] < 0 or ax[simple_pos[i]] == 0.0):
            vmap[i] = nv
            nv += 1
    ng = 0
    for g in range(n_general):
        r = general[g]
        keep = lo[r] > -QP_INF or hi[r] < QP_INF
        if not keep and warm:
            keep = y[r] > 1e-10 or y[r] < -1e-10
        if keep:
            gmap[g] = ng
            ng += 1
        else:
            gmap[g] = -1
    for i in range(nv * nv):
        H[i] = 0.0
    for i in range(ng * nv):
        A[i] = 0.0
    for i in range(n):
        if vmap[i] >= 0:
            f[vmap[i]] = q[i]
    for e in range(px.shape[0]):  # P's upper triangle: both halves; fixed columns into f
        r, c = p_r[e], p_c[e]
        i, j = vmap[r], vmap[c]
        if i >= 0 and j >= 0:
            H[i * nv + j] = px[e]
            H[j * nv + i] = px[e]
        elif i >= 0:
            f[i] += px[e] * xfix[c]
        elif j >= 0 and r != c:
            f[j] += px[e] * xfix[r]
    # general rows: dense row index g; fixed columns move into the bounds
    for g in range(n_general):
        offset[g] = 0.0
    for e in range(ax.shape[0]):
        g = gpos[a_r[e]]
        if g < 0 or gmap[g] < 0:
            continue
        j = vmap[a_c[e]]
        if j >= 0:
            A[gmap[g] * nv + j] = ax[e]
        else:
            offset[g] += ax[e] * xfix[a_c[e]]
    for g in range(n_general):
        if gmap[g] < 0:
            continue
        r = general[g]
        d = nb + gmap[g]
        bl[d] = lo[r] - offset[g] if lo[r] > -QP_INF else -QP_INF
        bu[d] = hi[r] - offset[g] if hi[r] < QP_INF else QP_INF
        s = 0
        if lo[r] == hi[r]:
            s = 5  # an equality (DAQP: active and immutable), e.g. the sparse form's dynamics
        elif warm:
            if y[r] > 1e-10:
                s = 1
            elif y[r] < -1e-10:
                s = 3
        sense[d] = s
    return nv, nb, ng


@njit(cache=True)
def _scatter(  # pragma: no cover - compiled
    x, lam, px, p_r, p_c, ax, a_r, a_c, q, simple_pos, general, gmap, vmap, xfix, nb, grad, dz,
    y,
):  # fmt: skip
    """DAQP's answer in the sparse QP's variables and rows (dz, y); an eliminated variable's
    bound row gets the multiplier of its stationarity, -(P dz + q + A^T y)_i / a.  Returns the
    QP's objective at dz, 1/2 dz' P dz + q' dz."""
    n = vmap.shape[0]
    for i in range(n):
        dz[i] = x[vmap[i]] if vmap[i] >= 0 else xfix[i]
    for i in range(n):
        e = simple_pos[i]
        if e >= 0 and vmap[i] >= 0 and vmap[i] < nb:
            y[a_r[e]] = lam[vmap[i]] / ax[e]
    for g in range(general.shape[0]):
        y[general[g]] = lam[nb + gmap[g]] if gmap[g] >= 0 else 0.0
    for i in range(n):
        grad[i] = q[i]
    quad = 0.0
    for e in range(px.shape[0]):
        r, c = p_r[e], p_c[e]
        grad[r] += px[e] * dz[c]
        quad += px[e] * dz[r] * dz[c]
        if r != c:
            grad[c] += px[e] * dz[r]
            quad += px[e] * dz[r] * dz[c]
    model = 0.5 * quad
    for i in range(n):
        model += q[i] * dz[i]
    for e in range(ax.shape[0]):
        grad[a_c[e]] += ax[e] * y[a_r[e]]
    for i in range(n):
        e = simple_pos[i]
        if e >= 0 and vmap[i] < 0 and ax[e] != 0.0:
            # grad so far includes this row's own y (zero): its multiplier closes the gap
            y[a_r[e]] = -grad[i] / ax[e]
    return model
