"""Where each variable and row of the step planner's QPs lives, and CSC pattern helpers.

Both QPs are in delta form (the variables are steps from the current iterate).  The sparse
form keeps the states: variables dS_1..dS_N (4N), du_0..du_(N-1) (3N), slacks (kN); rows:
dynamics (4N), then the rows both forms share.  The condensed form eliminates the states:
variables du (3N) and slacks (kN); rows: the shared ones only.  Shared rows, in order: xdot
bounds (N), input bounds (3N: u_f, u_dth, v_lat per stage), slack bounds (kN), CoM offset
(N), CBF (kN), lateral speed against the envelope's g(v_sag) (2N, robot/mpc/lateral.py), then
a region's coupled speed-turn rows (2m per stage for its m half-planes; robot/mpc/turn_rows.py;
none for a box), then a region's change rows (8 per stage, robot/mpc/rate_rows.py; none for a
box).  A new kind of row goes into :func:`_shared_rows` (both forms) and the kernels
that write its values
(robot/mpc/linearisation.py's ``write_bounds``, the forms' A patterns).

Example:
    >>> lay = CondensedLayout(horizon=8, n_pedestrians=3)
    >>> lay.n_vars, lay.n_rows, lay.cbf_rows.shape
    (48, 104, (8, 3))
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

NX = 4  # state (x_g, y_g, theta, xdot)
NU = 3  # input (u_f, u_dth, v_lat)


class _RowBlocks:
    """The rows both QP forms share, from ``start`` (index arrays shaped (N, per stage))."""

    def _shared_rows(self, start: int, n_turn_planes: int = 0, n_rate: int = 0) -> None:
        n, k = self.horizon, self.n_pedestrians
        r = start
        self.velocity_rows = np.arange(r, r + n)
        r += n
        self.input_rows = np.arange(r, r + NU * n).reshape(n, NU)
        r += NU * n
        self.slack_rows = np.arange(r, r + k * n).reshape(n, k)
        r += k * n
        self.com_rows = np.arange(r, r + n)
        r += n
        self.cbf_rows = np.arange(r, r + k * n).reshape(n, k)
        r += k * n
        self.lateral_rows = np.arange(r, r + 2 * n).reshape(n, 2)
        r += 2 * n
        m2 = 2 * n_turn_planes
        self.turn_rows = np.arange(r, r + m2 * n).reshape(n, m2)
        r += m2 * n
        self.rate_rows = np.arange(r, r + n_rate * n).reshape(n, n_rate)
        self.n_rows = r + n_rate * n

    def row_blocks(self) -> tuple[np.ndarray, ...]:
        """Every block of rows, each indexed by stage first."""
        return (self.dynamics_rows, self.velocity_rows, self.input_rows, self.slack_rows,
                self.com_rows, self.cbf_rows, self.lateral_rows, self.turn_rows,
                self.rate_rows)  # fmt: skip

    def shifted_rows(self) -> np.ndarray:
        """For each row, the row of the next stage in its block (the last stage keeps its
        own): the index map that shifts a plan's duals by one walking step."""
        shift = np.arange(self.n_rows)
        for rows in self.row_blocks():
            r = rows.reshape(self.horizon, -1)
            shift[r[:-1].ravel()] = r[1:].ravel()
        return shift


class SparseLayout(_RowBlocks):
    """Variables dS_1..dS_N (4N), du_0..du_(N-1) (3N), slacks (kN); dynamics rows first."""

    def __init__(
        self, horizon: int, n_pedestrians: int, n_turn_planes: int = 0, n_rate: int = 0
    ) -> None:
        n, k = horizon, n_pedestrians
        self.horizon, self.n_pedestrians = n, k
        self.state_vars = np.arange(NX * n).reshape(n, NX)  # row q-1 <-> S_q
        self.input_vars = NX * n + np.arange(NU * n).reshape(n, NU)
        self.slack_vars = (NX + NU) * n + np.arange(k * n).reshape(n, k)
        self.n_vars = (NX + NU + k) * n
        self.dynamics_rows = np.arange(NX * n).reshape(n, NX)
        self._shared_rows(start=NX * n, n_turn_planes=n_turn_planes, n_rate=n_rate)


class CondensedLayout(_RowBlocks):
    """Variables du_0..du_(N-1) (3N), slacks (kN); no dynamics rows (the states are
    functions of the inputs)."""

    def __init__(
        self, horizon: int, n_pedestrians: int, n_turn_planes: int = 0, n_rate: int = 0
    ) -> None:
        n, k = horizon, n_pedestrians
        self.horizon, self.n_pedestrians = n, k
        self.input_vars = np.arange(NU * n).reshape(n, NU)
        self.slack_vars = NU * n + np.arange(k * n).reshape(n, k)
        self.n_vars = (NU + k) * n
        self.dynamics_rows = np.zeros((n, 0), dtype=int)
        self._shared_rows(start=0, n_turn_planes=n_turn_planes, n_rate=n_rate)


def csc_positions(
    rows: np.ndarray, cols: np.ndarray, shape: tuple[int, int]
) -> tuple[sp.csc_matrix, np.ndarray]:
    """A CSC pattern and, for each (row, col) entry in the given order, its index in .data."""
    ids = np.arange(1, rows.size + 1, dtype=float)
    m = sp.csc_matrix((ids, (rows, cols)), shape=shape)
    m.sort_indices()
    if m.nnz != rows.size:
        raise AssertionError("duplicate entries in the QP pattern")
    pos = np.empty(rows.size, dtype=np.int64)
    pos[m.data.astype(np.int64) - 1] = np.arange(m.nnz)
    return m, pos


def with_fixed_variable(
    m: sp.csc_matrix, rows: np.ndarray, cols: np.ndarray
) -> tuple[sp.csc_matrix, np.ndarray]:
    """The CSC pattern of [[m[rows][:, cols], 0], [0, 1]] (values zero) and, for each of its
    entries but the last (the 1), the index of that entry in m.data."""
    ids = m.copy()
    ids.data = np.arange(1, m.nnz + 1, dtype=float)
    block = sp.block_diag([ids[rows][:, cols], sp.csc_matrix([[-1.0]])], format="csc")
    block.sort_indices()
    if block.data[-1] != -1.0:
        raise AssertionError("the fixed variable's entry must end the CSC data")
    where = block.data[:-1].astype(np.int64) - 1
    block.data[:] = 0.0
    return block, where


def as_block(rows: np.ndarray) -> slice:
    """Consecutive row indices as a slice (views instead of fancy-index copies)."""
    flat = rows.ravel()
    if flat.size and not np.array_equal(flat, np.arange(flat[0], flat[0] + flat.size)):
        raise AssertionError("the rows must be consecutive")
    return slice(int(flat[0]), int(flat[0]) + flat.size) if flat.size else slice(0)
