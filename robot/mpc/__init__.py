"""Reduced-order MPC step planner for Digit (see :mod:`robot.mpc.planner` and docs/mpc.md)."""

from robot.mpc.planner import MpcResult, StepPlanner, apply_first_step, safe_stop_inputs
from robot.mpc.problem import MpcConfig, MpcProblem, build_problem

__all__ = [
    "MpcConfig",
    "MpcProblem",
    "MpcResult",
    "StepPlanner",
    "apply_first_step",
    "build_problem",
    "safe_stop_inputs",
]
