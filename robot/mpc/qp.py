"""QP back ends of the step planner: the interface the SQP loop sees, OSQP behind it here and
DAQP in robot.mpc.qp_daqp.

The SQP solves one QP per iteration with the same sparsity every time, so a back end is set
up once on a representative QP and then, each iteration, has its values written in place,
is warm-started and solved:

    backend = make_qp_backend("osqp", P, q, A, lo, hi, config)   # P: upper triangle, CSC
    backend.update(q, lo, hi, P.data, A.data)                     # same patterns
    backend.warm_start(x, y)
    sol = backend.solve()                                         # QpSolution

Rows read ``lo <= A x <= hi`` with :data:`QP_INF` for a missing bound.  To add a solver:
write a class with the methods of :class:`QpBackend` (its constructor takes the arguments of
:func:`make_qp_backend` but the name) and add it to :data:`QP_BACKENDS`; the planner picks it
with ``MpcConfig(qp_solver=NAME)``.

Example:
    >>> import numpy as np, scipy.sparse as sp
    >>> from robot.mpc import MpcConfig
    >>> P, A = sp.csc_matrix(np.eye(2)), sp.csc_matrix(np.eye(2))
    >>> qp = make_qp_backend("osqp", P, np.array([-1.0, 0.0]), A, np.full(2, -0.5),
    ...                      np.full(2, 0.5), MpcConfig())
    >>> sol = qp.solve()
    >>> sol.usable, bool(abs(sol.x[0] - 0.5) < 1e-2)
    (True, True)
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np
import osqp
import scipy.sparse as sp

if TYPE_CHECKING:
    from robot.mpc.config import MpcConfig

QP_INF = 1.0e30  # "no bound" (OSQP's infinity)


class QpStatus(enum.Enum):
    SOLVED = "solved"
    INACCURATE = "inaccurate"  # solved to a looser tolerance
    MAX_ITER = "max_iter"  # stopped at the iteration limit: x is an approximate answer
    FAILED = "failed"  # infeasible, non-convex or a numerical failure


@dataclass
class QpSolution:
    status: QpStatus
    iterations: int  # the solver's own iterations (ADMM for OSQP)
    x: np.ndarray  # primal (a copy the caller may keep)
    y: np.ndarray  # multipliers of the rows, OSQP's sign convention (y > 0: upper bound)
    # the QP's objective 1/2 x'Px + q'x at x where the back end gives it (the model's
    # predicted change of the SQP's merit: exact for an exact back end), else NaN
    objective: float = math.nan

    @property
    def usable(self) -> bool:
        """Whether ``x`` may serve as a search direction: the line search on the true
        objective decides whether it helps, so an inaccurate or unfinished answer is kept."""
        return self.status is not QpStatus.FAILED


class QpBackend(Protocol):
    """One set-up QP whose values change between solves (patterns fixed at set-up)."""

    def update(
        self, q: np.ndarray, lo: np.ndarray, hi: np.ndarray, p_values: np.ndarray,
        a_values: np.ndarray,
    ) -> None:  # fmt: skip
        """New q, bounds and the values of P's and A's entries (in their CSC data order)."""

    def warm_start(self, x: np.ndarray, y: np.ndarray) -> None:
        """Primal and dual starting point of the next solve."""

    def set_precise(self, precise: bool) -> None:
        """The back end's tight tolerances (True) or the configured ones (False)."""

    def reset_step_size(self) -> None:
        """Forget what earlier solves adapted (OSQP: its ADMM step size rho)."""

    # class attributes a back end may set (read with getattr, default False):
    # exact: its answers are exact optima (the SQP then skips its precise re-solve and may
    #     stop on the predicted decrease of a full step, see robot.mpc.sqp);
    # drops_fixed_variables: it eliminates variables whose bounds meet (a hard CBF row's
    #     slack) itself, so the condensed form needs no slack-free twin QP for it.

    def solve(self) -> QpSolution:
        """Solve the QP as last written."""


_OSQP_STATUS = {
    osqp.SolverStatus.OSQP_SOLVED: QpStatus.SOLVED,
    osqp.SolverStatus.OSQP_SOLVED_INACCURATE: QpStatus.INACCURATE,
    osqp.SolverStatus.OSQP_MAX_ITER_REACHED: QpStatus.MAX_ITER,
}
_OSQP_STATUS = {int(k): v for k, v in _OSQP_STATUS.items()}
_OSQP_SIGINT = int(osqp.constant("OSQP_SIGINT"))


class OsqpBackend:
    """OSQP, set up once; in-place data updates, warm start, solve.

    Goes straight to the compiled solver object when the Python wrapper exposes it (the
    wrapper adds about 10 us of bookkeeping per call), else through the public methods."""

    def __init__(
        self, P: sp.csc_matrix, q: np.ndarray, A: sp.csc_matrix, lo: np.ndarray,  # noqa: N803
        hi: np.ndarray, config: MpcConfig,
    ) -> None:  # fmt: skip
        self.config = config
        solver = osqp.OSQP()
        solver.setup(
            P,
            q,
            A,
            lo,
            hi,
            verbose=False,
            polishing=config.osqp_polish,
            eps_abs=config.osqp_eps,
            eps_rel=config.osqp_eps,
            max_iter=config.osqp_max_iter,
            check_termination=config.osqp_check_termination,
            scaling=config.osqp_scaling,
            adaptive_rho_interval=config.osqp_adaptive_rho_interval,
            warm_starting=True,
            rho=config.osqp_rho,
        )
        self._pub = solver
        raw = getattr(solver, "_solver", None)
        needed = ("update_data_vec", "update_data_mat", "warm_start", "solve", "solution", "info")
        self._raw = raw if raw is not None and all(hasattr(raw, a) for a in needed) else None

    def update(self, q, lo, hi, p_values, a_values) -> None:
        if self._raw is not None:
            self._raw.update_data_vec(q=q, l=lo, u=hi)
            self._raw.update_data_mat(P_x=p_values, P_i=None, A_x=a_values, A_i=None)
        else:
            self._pub.update(q=q, l=lo, u=hi, Px=p_values, Ax=a_values)

    def warm_start(self, x: np.ndarray, y: np.ndarray) -> None:
        (self._raw or self._pub).warm_start(x, y)

    def set_precise(self, precise: bool) -> None:
        """Tight: eps 1e-5 and 5x the iterations; else the configured eps and limit."""
        c = self.config
        eps = 1.0e-5 if precise else c.osqp_eps
        cap = 5 * c.osqp_max_iter if precise else c.osqp_max_iter
        self._pub.update_settings(eps_abs=eps, eps_rel=eps, max_iter=cap)

    def reset_step_size(self) -> None:
        self._pub.update_settings(rho=self.config.osqp_rho)

    def solve(self) -> QpSolution:
        if self._raw is not None:
            self._raw.solve()
            info, sol = self._raw.info, self._raw.solution
            status, iters, x, y = int(info.status_val), int(info.iter), sol.x, sol.y
        else:
            out = self._pub.solve(raise_error=False)
            status, iters, x, y = int(out.info.status_val), int(out.info.iter), out.x, out.y
        # OSQP catches Ctrl-C inside its solve and returns a status instead; give it back to
        # Python, or an interrupted run would record a safe-stop plan as its result.
        if status == _OSQP_SIGINT:
            raise KeyboardInterrupt
        return QpSolution(_OSQP_STATUS.get(status, QpStatus.FAILED), iters, np.array(x),
                          np.array(y))  # fmt: skip


class QpBuffers:
    """Patterns (``P`` upper triangle, ``A``; CSC) and value buffers of one QP in delta form,
    written in place at every linearisation; the QP forms hold one each."""

    P: sp.csc_matrix
    A: sp.csc_matrix
    p_values: np.ndarray  # P.data
    a_values: np.ndarray  # A.data
    q: np.ndarray
    lo: np.ndarray
    hi: np.ndarray

    def matrices(self) -> tuple[sp.csc_matrix, np.ndarray, sp.csc_matrix, np.ndarray, np.ndarray]:
        """(P, q, A, lo, hi) as last written (copies)."""
        P, A = self.P.copy(), self.A.copy()  # noqa: N806
        P.data[:], A.data[:] = self.p_values, self.a_values
        return P, self.q.copy(), A, self.lo.copy(), self.hi.copy()

    def write_to(self, backend: QpBackend) -> None:
        """Hand the values to a back end set up on these patterns."""
        backend.update(self.q, self.lo, self.hi, self.p_values, self.a_values)


def _daqp_backend(*args) -> QpBackend:
    """robot.mpc.qp_daqp.DaqpBackend (imported on first use: it builds on this module)."""
    from robot.mpc.qp_daqp import DaqpBackend

    return DaqpBackend(*args)


# name -> class; MpcConfig.qp_solver picks one
QP_BACKENDS: dict[str, Callable[..., QpBackend]] = {"osqp": OsqpBackend, "daqp": _daqp_backend}


def make_qp_backend(
    name: str, P: sp.csc_matrix, q: np.ndarray, A: sp.csc_matrix, lo: np.ndarray,  # noqa: N803
    hi: np.ndarray, config: MpcConfig,
) -> QpBackend:  # fmt: skip
    """A back end of :data:`QP_BACKENDS` set up on one QP (copies of the arrays are kept by
    the solver; P is the upper triangle)."""
    if name not in QP_BACKENDS:
        raise ValueError(f"qp_solver {name!r}; allowed: {', '.join(QP_BACKENDS)}")
    return QP_BACKENDS[name](P, q, A, lo, hi, config)
