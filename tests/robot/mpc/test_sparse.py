"""The sparse QP form (robot/mpc/sparse.py): its values are the program's derivatives."""

from __future__ import annotations

import numpy as np
import pytest

from robot.limits import DEFAULT_LIMITS
from robot.lip import rollout, step_coefficients
from robot.mpc import MpcConfig
from robot.mpc.sparse import SparseQp


def test_qp_derivatives_match_finite_differences(derivative_problem, change_rows) -> None:
    """The in-place A values are the constraint Jacobian; P (unclipped) the Lagrangian
    Hessian; q the objective gradient."""
    cfg = MpcConfig(qp_form="sparse", hessian_floor=-1e12)
    no_clip = SparseQp(cfg)
    lay = no_clip.layout
    prob, u, y = derivative_problem(cfg, lay.n_rows)
    s = rollout(prob.s0, u)
    no_clip.load(prob.kernel_arrays, s, u, y)
    coef = step_coefficients(DEFAULT_LIMITS)

    def unpack(z):
        return np.vstack([prob.s0, z[lay.state_vars]]), z[lay.input_vars], z[lay.slack_vars]

    def cons(z):
        S, U, E = unpack(z)
        c = np.zeros(lay.n_rows)
        dx = coef.a * S[:-1, 3] + coef.b * U[:, 0]
        phi = np.column_stack(
            [
                S[:-1, 0] + np.cos(S[:-1, 2]) * dx,
                S[:-1, 1] + np.sin(S[:-1, 2]) * dx,
                S[:-1, 2] + U[:, 1],
                coef.c * S[:-1, 3] + coef.d * U[:, 0],
            ]
        )
        c[lay.dynamics_rows] = S[1:] - phi
        c[lay.com_rows] = coef.a * S[:-1, 3] - coef.c * U[:, 0]
        c[lay.velocity_rows] = S[1:, 3]
        c[lay.input_rows] = U
        c[lay.slack_rows] = E
        c[lay.cbf_rows] = prob.cbf_values(S) + E
        # +-v_lat against the envelope's g (a box: no speed term)
        c[lay.lateral_rows] = np.column_stack([U[:, 2], -U[:, 2]])
        for i, (_a, b) in enumerate(no_clip.turn_planes):  # the region's speed-turn rows
            c[lay.turn_rows[:, 2 * i]] = U[:, 1] - b * S[1:, 3]
            c[lay.turn_rows[:, 2 * i + 1]] = U[:, 1] + b * S[1:, 3]
        for row, value in change_rows(lay, S, U, prob.lateral, DEFAULT_LIMITS, s[:, 3]).items():
            c[row] = value  # a region's change rows (robot/mpc/rate_rows.py)
        return c

    def lag(z):
        S, U, E = unpack(z)
        return prob.tracking_cost(S, U) + prob.slack_cost(E) + y @ cons(z)

    z = np.zeros(lay.n_vars)
    z[lay.state_vars], z[lay.input_vars] = s[1:], u
    eye = np.eye(lay.n_vars)
    eps = 1e-6
    jac = np.array([(cons(z + eps * e) - cons(z - eps * e)) / (2 * eps) for e in eye]).T
    P, q, A, _, _ = no_clip.matrices()
    np.testing.assert_allclose(A.toarray(), jac, atol=1e-6)
    P = P.toarray()
    P = np.triu(P) + np.triu(P, 1).T
    h = 1e-4
    idx = np.r_[lay.state_vars[:3].ravel(), lay.input_vars[:3].ravel()]  # a few stages are enough
    for i in idx:
        for j in idx:
            ei, ej = eye[i] * h, eye[j] * h
            fd = (lag(z + ei + ej) - lag(z + ei - ej) - lag(z - ei + ej) + lag(z - ei - ej)) / (
                4 * h * h
            )
            assert P[i, j] == pytest.approx(fd, abs=2e-3)
    grad = np.array([(lag(z + eps * e) - lag(z - eps * e)) / (2 * eps) for e in eye])
    grad -= jac.T @ y  # objective gradient only
    free = np.r_[lay.state_vars.ravel(), lay.input_vars.ravel()]
    np.testing.assert_allclose(q[free], grad[free], atol=1e-5)
