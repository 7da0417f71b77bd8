"""The step planner: one MPC solve per walking step (the middle layer of Shamsah & Zhao).

Every walking step (0.4 s) the planner takes the robot's LIP state, the social planner's
waypoints, the goal and the pedestrians, and plans ``N`` steps of foot placement ``u_f``,
heading change ``u_dth`` and lateral velocity ``u_lat`` (the program: :mod:`robot.mpc.problem`,
docs/mpc.md).  The low level walks the first step with the commanded end-of-step sagittal
velocity ``v_sag_cmd``, heading change ``dth_cmd`` and lateral velocity ``v_lat_cmd``.  The
lateral command sets the drift one step later (:mod:`robot.mpc.lateral`), so the planner keeps
the last two it gave (:attr:`StepPlanner.lateral`) and assumes they are walked.  With
``MpcConfig(sagittal_lag=True)`` (MuJoCo Digit, :mod:`robot.mpc.sagittal_lag`) the sagittal
command lags alike: ``v_sag_cmd`` is xdot_2 and xdot_1 is :attr:`StepPlanner.sagittal`, the
command sent last.  A plan that needs CBF slack is re-planned with its speeds at most
``MpcConfig.slack_speed`` (it brakes rather than hurry past the person); with
``MpcConfig(change_rows="slack")`` the limits' change bounds (:mod:`robot.mpc.rate_rows`) hold
only in such a step, in its re-plan (:mod:`robot.mpc.slack_replan`).
The solve is the sequential QP of :mod:`robot.mpc.sqp`, with the
restart rules of :mod:`robot.mpc.restarts`; ``MpcConfig(rti=True)``: one QP per call
(real-time iteration).  If the QP solver fails the result is a safe-stop plan (decelerate
within bounds, no heading change) with ``status = "safe_stop"``.  No call raises for
numerical reasons and no result holds NaN.

Example:
    >>> import numpy as np
    >>> from robot.lip import LipState, advance
    >>> from robot.mpc import StepPlanner, apply_first_step
    >>> planner = StepPlanner()
    >>> state = LipState(x=0.0, y=0.0, theta=0.0, xdot=0.5)
    >>> path = np.column_stack([0.18 * np.arange(1, 9), np.zeros(8)])
    >>> peds = np.array([[2.5, 0.5, -0.5, 0.0]])          # x, y, vx, vy (world)
    >>> res = planner.solve(state, path, goal_world=np.array([5.0, 0.0]), pedestrians=peds)
    >>> res.status in ("solved", "max_iter")
    True
    >>> bool(res.min_h >= 0.0)
    True
    >>> nxt = apply_first_step(state, res)  # the `lip` backend's step (robot.lip.advance)
    >>> nxt == advance(state, res.u_f[0], res.u_dth[0])  # no lateral drift commanded before
    True
    >>> res.u_lat.shape, planner.lateral == (res.u_lat[0], res.u_lat[1])
    ((8,), True)
"""

from __future__ import annotations

import time

import numpy as np

from robot.limits import DEFAULT_LIMITS, LocomotionLimits
from robot.lip import LipState
from robot.mpc.config import MpcConfig
from robot.mpc.problem import MpcProblem, build_problem, project_inputs
from robot.mpc.restarts import Restarts
from robot.mpc.result import MpcResult
from robot.mpc.slack_replan import SlackReplan
from robot.mpc.sqp import SequentialQp


class StepPlanner:
    """Sequential-QP step planner with restarts (see the module docstring for an example).

    Args:
        config: weights and solver settings (:class:`MpcConfig`); ``config.rti`` selects the
            real-time-iteration mode (one QP per call).
        limits: Digit's envelope; every bound of the program comes from it.

    Attributes:
        sqp: the sequential QP (QP form, solver, warm start).
        restarts: the restart rules and their memory of the last step.
    """

    def __init__(
        self, config: MpcConfig | None = None, limits: LocomotionLimits = DEFAULT_LIMITS
    ) -> None:
        self.config = config if config is not None else MpcConfig()
        self.limits = limits
        n, k = self.config.horizon, self.config.n_pedestrians
        if n < 2 or k < 0:
            raise ValueError(
                f"MpcConfig: horizon must be >= 2 and n_pedestrians >= 0 (got {n}, {k})"
            )
        # a failed QP drops everything learnt: warm start, restart memory, solver state
        self.sqp = SequentialQp(self.config, limits, on_failure=self.reset)
        self.restarts = Restarts(self.config, self.sqp)
        # a plan that needs slack re-planned slower (MpcConfig.slack_speed) and, with
        # change_rows "slack", with the change bounds that its first plan goes without
        # (robot/mpc/slack_replan.py)
        self.slack_replan = SlackReplan(self.config, limits)
        self.reset()

    def reset(self) -> None:
        """Drop the warm start (a new episode); so the same inputs after a reset give bitwise
        the same plan (the QP solver is set up afresh, once per episode)."""
        self.restarts.reset()
        self.sqp.reset()
        self.slack_replan.reset()
        # (e_0, e_1): the lateral drift velocities already commanded (robot.mpc.lateral)
        self.lateral: tuple[float, float] = (0.0, 0.0)
        # the heading change commanded last (a region's change rows: robot/mpc/rate_rows.py)
        self.turn = 0.0
        # the end-of-step speed commanded last, walked one step late with config.sagittal_lag
        # (robot/mpc/sagittal_lag.py); None: nothing sent since the reset
        self.sagittal: float | None = None

    def solve(
        self,
        state: LipState,
        path_world: np.ndarray,
        goal_world: np.ndarray,
        pedestrians: np.ndarray,
    ) -> MpcResult:
        """Plan N steps from ``state`` along ``path_world`` (M, 2) towards ``goal_world`` (2,)
        among ``pedestrians`` (n, 4) = [x, y, vx, vy] in the world frame."""
        t0 = time.perf_counter()
        try:

            def problem(limits: LocomotionLimits) -> MpcProblem:
                return build_problem(
                    state, path_world, goal_world, pedestrians, self.config, limits,
                    lateral=self.lateral, turn=self.turn, sagittal=self.sagittal,
                )  # fmt: skip

            prob = problem(self.slack_replan.first_limits)
            if not np.all(np.isfinite(prob.s0)):
                raise FloatingPointError("non-finite robot state")
            cold = self.sqp.cold
            fresh = cold or self.config.restarts == "binding"
            # a cold start (first step of an episode) gets twice the iterations: it has no
            # previous plan to start near
            budget = None if (self.config.rti or not cold) else 2 * self.config.max_iter
            res = self.restarts.apply(prob, self.sqp.solve(prob, max_iter=budget), fresh=fresh)
            res = self.slack_replan.replan(problem, res, self.sqp, self.restarts)
        except (FloatingPointError, ValueError, np.linalg.LinAlgError, ArithmeticError):
            res = self.sqp.safe_stop(state, None, lateral=self.lateral, sagittal=self.sagittal)
        res.solve_time = time.perf_counter() - t0
        self.remember(res)
        return res

    def remember(self, res: MpcResult) -> None:
        """Take ``res``'s first two lateral inputs and its first heading change as commanded
        (the walker walks them), and its sagittal command."""
        self.lateral = (float(res.u_lat[0]), float(res.u_lat[1]))
        self.turn = float(res.u_dth[0])
        self.sagittal = float(res.v_sag_cmd)

    def plan_problem(self, prob: MpcProblem, inputs0: np.ndarray | None = None) -> MpcResult:
        """Solve a prepared :class:`MpcProblem` (benchmarks and tests); ``inputs0`` (N, 2)
        replaces the warm start as the initial guess (its duals are dropped); (N, 2) inputs
        get no lateral motion."""
        t0 = time.perf_counter()
        if inputs0 is not None:
            u0 = np.asarray(inputs0, dtype=float)
            if u0.shape[-1] == 2:
                u0 = np.column_stack([u0, np.zeros(u0.shape[0])])
            self.sqp.qp.reset_step_size()  # and the solver's adapted step size
            res = self.sqp.solve(prob, (u0, None))
        else:
            res = self.sqp.solve(prob)
        res = self.restarts.apply(prob, res, fresh=True)
        res.solve_time = time.perf_counter() - t0
        return res

    def peek_initial_inputs(self, prob: MpcProblem) -> np.ndarray:
        """The initial input guess (N, 3) the next call would start from (benchmarks)."""
        u, _ = self.sqp.initial_inputs(prob)
        return project_inputs(prob.s0[3], u, self.limits, self.sqp.coef, prob.lateral)
