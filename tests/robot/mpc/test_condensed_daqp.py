"""The condensed QP linearised and solved by DAQP in one compiled call (condensed_daqp.py)
answers bitwise as the linearisation and the back end's solve called one after the other."""

import numpy as np
import pytest

from robot.limits import DEFAULT_LIMITS, REGION
from robot.lip import LipState
from robot.mpc import MpcConfig, build_problem
from robot.mpc.condensed import CondensedQp
from robot.mpc.sqp import SequentialQp


@pytest.mark.parametrize("limits", [DEFAULT_LIMITS, REGION], ids=["default", "region"])
@pytest.mark.parametrize("soft", [False, True])
def test_load_solve_answers_as_load_then_solve(limits, soft) -> None:
    cfg = MpcConfig(qp_solver="daqp", n_pedestrians=4)
    rng = np.random.default_rng(5)
    path = np.column_stack([0.25 * np.arange(1, 9), 0.05 * np.arange(1, 9)])
    peds = np.array([[1.2, 0.3, -0.4, 0.0], [2.0, -0.5, 0.0, 0.4], [2.6, 0.9, -0.3, -0.2]])
    prob = build_problem(LipState(0.0, 0.0, 0.05, 0.5), path, path[-1], peds, cfg, limits,
                         lateral=(0.05, 0.02), turn=0.03)  # fmt: skip
    sqp = SequentialQp(cfg, limits)
    sqp.reset()
    fused, split = CondensedQp(cfg, limits), CondensedQp(cfg, limits)
    u0, s0 = sqp.feasible_rollout(prob.s0, prob.u_ref, prob.lateral)
    for qp in (fused, split):
        qp.set_up(prob.kernel_arrays, s0, u0)
    y = None
    for _ in range(6):
        u = prob.u_ref + rng.normal(0.0, [0.05, 0.05, 0.03], prob.u_ref.shape)
        u, s = sqp.feasible_rollout(prob.s0, u, prob.lateral)
        a = fused.load_solve(prob.kernel_arrays, s, u, y, soft)
        split.load(prob.kernel_arrays, s, u, y, soft)
        b = split.solve(y)
        assert a.status == b.status and a.iterations == b.iterations
        np.testing.assert_array_equal(a.x, b.x)
        np.testing.assert_array_equal(a.y, b.y)
        assert a.objective == b.objective and fused.convex == split.convex
        for name in ("p_values", "a_values", "q", "lo", "hi", "h_raw"):
            np.testing.assert_array_equal(getattr(fused, name), getattr(split, name))
        y = a.y if a.usable else None
