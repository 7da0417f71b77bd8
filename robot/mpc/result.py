"""One plan of the step planner, the walking step it commands, and the safe-stop inputs.

Example:
    >>> import numpy as np
    >>> u = safe_stop_inputs(0.8, horizon=4)
    >>> bool(np.all(u[:, 1] == 0.0)), u.shape
    (True, (4, 2))
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from robot.limits import DEFAULT_LIMITS, LocomotionLimits
from robot.lip import LipState, advance, step_coefficients
from robot.mpc.layout import NU
from robot.mpc.problem import project_inputs


@dataclass
class MpcResult:
    """One plan.  ``states`` (N+1, 4) are S_0..S_N (heading wrapped), ``u_f``/``u_dth`` (N,)."""

    u_f: np.ndarray
    u_dth: np.ndarray
    states: np.ndarray
    v_sag_cmd: float  # commanded sagittal velocity at the end of the next step, m/s
    dth_cmd: float  # commanded heading change for the next step, rad
    status: str  # "solved" | "max_iter" | "slack" | "safe_stop"
    iterations: int  # SQP iterations (QPs solved)
    qp_iterations: int  # QP solver iterations (OSQP: ADMM), all QPs together
    solve_time: float  # s, wall time of the call
    min_h: float  # min over q = 1..N and the k pedestrians of h(S_q); inf without pedestrians
    cost: float  # objective of the program (tracking + slack penalty)
    max_slack: float  # largest CBF violation of the plan (0 when the CBF holds)
    pedestrians: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    # CBF values g (N, k) of the plan when the solver kept them (the restart rules read them)
    cbf_values: np.ndarray | None = field(default=None, repr=False, compare=False)

    @property
    def footsteps(self) -> np.ndarray:
        """World positions of the N planned stance feet (N, 2): p_q + [cos, sin](th_q) u_f,q."""
        th = self.states[:-1, 2]
        return self.states[:-1, :2] + self.u_f[:, None] * np.column_stack([np.cos(th), np.sin(th)])


def apply_first_step(
    state: LipState, result: MpcResult, limits: LocomotionLimits = DEFAULT_LIMITS
) -> LipState:
    """The ``lip`` backend's walking step: ``state`` advanced by the plan's first input with
    the LIP step map (robot.lip.advance)."""
    return advance(state, float(result.u_f[0]), float(result.u_dth[0]), limits)


def safe_stop_inputs(
    xdot0: float, horizon: int, limits: LocomotionLimits = DEFAULT_LIMITS
) -> np.ndarray:
    """Inputs (N, 2) that bring the sagittal velocity towards zero as fast as the bounds allow,
    with no heading change."""
    coef = step_coefficients(limits)
    u = np.zeros((horizon, NU))
    xdot = float(xdot0)
    for q in range(horizon):
        u[q, 0] = -coef.c * xdot / coef.d  # foot placement that stops the CoM in one step
        u[q:] = project_inputs(xdot, u[q:], limits, coef)
        xdot = coef.c * xdot + coef.d * u[q, 0]
    return u
