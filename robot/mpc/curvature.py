"""Second-order check where the SQP stops: leave a saddle along negative curvature.

The QPs take the Lagrangian's Hessian with its eigenvalues clipped at a floor (convex QPs and
the SQP's fast local convergence), so at a first-order KKT point the QP predicts no descent
even where the Lagrangian curves down along the active rows, and the SQP stops at a saddle
of the program.  At such a stopping point the Hessian before the clip is restricted to the
rows active in the last QP (multiplier non-zero) and its most negative curvature found: the
second-order necessary condition (Nocedal & Wright, Numerical Optimization, Thm. 12.5) fails
where there is one, and the direction of negative curvature is a descent direction of second
order (More & Sorensen, "On the use of directions of negative curvature in a modified Newton
method", Math. Programming 16, 1979).  The restriction is by penalty (Finsler's lemma):
H + mu G'G with G the active rows' gradients and mu large; its Cholesky factorisation tells
in a few microseconds that there is none (the usual case), else its lowest eigenvector is the
direction (within |lambda| / mu of G's null space).

Example:
    >>> import numpy as np
    >>> h = np.array([[1.0, 0.0], [0.0, -2.0]])
    >>> d, y = np.zeros(2), np.array([0.5])             # one row, active
    >>> on_x1 = row_entries(np.array([0]), np.array([1]), 1)   # the row x_1
    >>> float(negative_curvature(h, np.array([1.0]), *on_x1, y, 0.01, d))  # none left
    0.0
    >>> on_x0 = row_entries(np.array([0]), np.array([0]), 1)   # the row x_0: x_1 curves down
    >>> lam = negative_curvature(h, np.array([1.0]), *on_x0, y, 0.01, d)
    >>> round(float(lam), 6), np.round(np.abs(d), 6).tolist()
    (-2.0, [0.0, 1.0])
"""

from __future__ import annotations

import numpy as np
from numba import njit

from robot.mpc.condensed_kernel import above_floor

ACTIVE = 1e-9  # |multiplier| above which a row counts as active


def row_entries(rows: np.ndarray, cols: np.ndarray, n_rows: int):
    """A matrix's entries (in their data order, at ``rows``, ``cols``) grouped by row, for
    :func:`negative_curvature`: (row pointer (n_rows + 1), entry indices, their columns)."""
    order = np.argsort(rows, kind="stable")
    ptr = np.zeros(n_rows + 1, dtype=np.int64)
    np.add.at(ptr, rows + 1, 1)
    return np.cumsum(ptr), order.astype(np.int64), np.asarray(cols, np.int64)[order]


@njit(cache=True)
def negative_curvature(h, ax, r_ptr, r_ent, r_col, y, tol, d_out):  # pragma: no cover
    """The most negative curvature lambda < -tol of the symmetric ``h`` (n x n) on the null
    space of the rows r with |y_r| > ACTIVE of A (entries ``ax``, grouped by row as
    :func:`row_entries` gives them; columns >= n are ignored), its unit direction in
    ``d_out``; 0.0 when there is none."""
    n = h.shape[0]
    scale = 1.0
    for i in range(n):
        scale = max(scale, abs(h[i, i]))
    mu = 1.0e4 * scale
    m = h.copy()
    for r in range(y.shape[0]):
        if abs(y[r]) <= ACTIVE:
            continue
        for e1 in range(r_ptr[r], r_ptr[r + 1]):
            i = r_col[e1]
            if i >= n:
                continue
            gi = mu * ax[r_ent[e1]]
            for e2 in range(r_ptr[r], r_ptr[r + 1]):
                j = r_col[e2]
                if j < n:
                    m[i, j] += gi * ax[r_ent[e2]]
    # every eigenvalue above -tol (a Cholesky of m + tol I): no curvature below -tol on the
    # null space
    if above_floor(m, -tol):
        return 0.0
    lam, vec = np.linalg.eigh(m)
    if not lam[0] < -tol:
        return 0.0
    for i in range(n):
        d_out[i] = vec[i, 0]
    return lam[0]
