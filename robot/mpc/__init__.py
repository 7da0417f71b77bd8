"""Reduced-order MPC step planner for Digit: LIP step map, discrete CBF, sequential QP.

Modules, bottom up (each imports only those above it in this list):

- ``layout``: where each QP variable and row lives; CSC pattern helpers.
- ``qp``: the QP back-end interface (set up, update values, warm start, solve) and OSQP;
  ``qp_daqp``: DAQP (exact, dense, dual active set) behind the same interface, calling
  DAQP's C solver from compiled code through ``daqp_c`` (the installed version's structs).
- ``config``: :class:`MpcConfig`, the weights and solver settings.
- ``lateral``: the lateral velocity input (sideways drift of a step, the envelope's
  |v_lat| <= g(v_sag) rows).
- ``kernels``: compiled rollout, objective, line search of the program.
- ``problem``: :class:`MpcProblem` and :func:`build_problem` (references, pedestrians).
- ``result``: :class:`MpcResult`, :func:`apply_first_step`, :func:`safe_stop_inputs`.
- ``linearisation``: compiled pieces both QP forms share (CBF geometry, bounds); ``clip``:
  the condensed Hessian's eigenvalue clip (only the eigenpairs below the floor).
- ``sparse`` / ``condensed`` (+ ``condensed_kernel``): the two QP forms.
- ``sqp``: the SQP loop; ``restarts``: the restart rules; ``planner``: :class:`StepPlanner`.
- ``reference``: CasADi + IPOPT on the same program (tests, benchmarks).

See :mod:`robot.mpc.planner` for an example and docs/mpc.md for the method and figures.
"""

from robot.mpc.config import MpcConfig
from robot.mpc.planner import StepPlanner
from robot.mpc.problem import MpcProblem, build_problem, project_inputs
from robot.mpc.result import MpcResult, apply_first_step, safe_stop_inputs

__all__ = [
    "MpcConfig",
    "MpcProblem",
    "MpcResult",
    "StepPlanner",
    "apply_first_step",
    "build_problem",
    "project_inputs",
    "safe_stop_inputs",
]
