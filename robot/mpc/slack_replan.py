"""Re-planning a step whose plan needs CBF slack: slower (``MpcConfig.slack_speed``) and, with
``MpcConfig.change_rows = "slack"``, with the limits' change bounds.

A plan that needs slack cannot keep someone out of the barrier's disc, and its L1-penalised
slack is least when it gets past the person fast: on the demo (MuJoCo, REGION) such plans sped
up to the region's top (1.1 m/s) towards people 0.7 m ahead, and Digit, which walks a stop a
step late (robot/mpc/sagittal_lag.py), walked into them (docs/scenarios.md, issue 14 sixth
round).  With ``slack_speed`` (default 0.34 m/s) a plan that needs slack is re-planned from
itself with its end-of-step speeds at most that: it brakes instead, and its slack is mostly
smaller (the fast plan is a local minimum the SQP walked into from the last step's plan).

In MuJoCo Digit fell without any contact after plans in CBF slack whose turn and lateral
commands reversed between their bounds from one step to the next at the box's top speed
(docs/scenarios.md, issue 14 fourth round), where the region's trials measured what the walker
takes (robot/limits.py change bounds: 0.3 rad and m/s per step up to 0.3 m/s mean speed, 0.13
up to 0.6, 0.065 up to 0.8).  With ``change_rows="slack"`` each step is planned first with the
change rows free (they stay in the layout); a plan that needs slack is re-planned from it with
the change bounds (and the slow-down: the SQP takes the change bounds at the iterate's speeds
and so does not see the agility slower steps would buy, the measured bound being a staircase
in speed).  Above its top speed the slowed re-plan takes the measured change bounds
(robot/mpc/rate_rows.py), for its first step's start at the speed walked: its minorant over
the slow speeds alone, held flat beyond 0.34 m/s, let a re-plan's first step, from 0.85 m/s
walked, turn 0.26 rad more than the step before (the region: 0.065), and Digit fell
(univ_fig5 seed 6, issue 14 session 12).  The slowed re-plan has its own
:class:`SequentialQp` (the speed bound is a bound of the QP); its plan becomes the main SQP's
warm start.

Example:
    >>> from dataclasses import replace
    >>> from robot.limits import MEASURED, REGION
    >>> from robot.mpc import MpcConfig
    >>> box = replace(MEASURED, dth_change_bound=REGION.dth_change_bound,
    ...               v_lat_change_bound=REGION.v_lat_change_bound)
    >>> rp = SlackReplan(MpcConfig(change_rows="slack", slack_speed=0.34), box)
    >>> rp.active, rp.first_limits.dth_change_bound is None, rp.slow_limits.v_sag_max
    (True, True, 0.34)
    >>> SlackReplan(MpcConfig(), REGION).slow_limits.v_sag_max  # the default: slowed, always
    0.34
    >>> SlackReplan(MpcConfig(slack_speed=None), REGION).active
    False
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np

from robot.limits import LocomotionLimits
from robot.mpc.config import MpcConfig
from robot.mpc.problem import MpcProblem
from robot.mpc.rate_rows import has_rate_rows
from robot.mpc.restarts import Restarts
from robot.mpc.result import MpcResult
from robot.mpc.sqp import SequentialQp


class SlackReplan:
    """The limits of a step's first plan and the re-plan of one that needs slack."""

    def __init__(self, config: MpcConfig, limits: LocomotionLimits) -> None:
        self.limits = limits
        self.first_limits = limits  # the change bounds held in every plan (change_rows always)
        self.slow_limits = limits
        self.slow: SequentialQp | None = None
        # the last call's re-plan: the limits of the program its plan answers and the plan it
        # replaced (None: not re-planned), for benchmarks that solve the same program
        self.replanned_with: LocomotionLimits | None = None
        self.replaced: MpcResult | None = None
        if config.change_rows == "slack" and has_rate_rows(limits):
            self.first_limits = replace(limits, dth_change_bound=None, v_lat_change_bound=None)
        if config.slack_speed is not None:  # with the change bounds held always, too
            top = min(float(limits.v_sag_max), float(config.slack_speed))
            self.slow_limits = replace(limits, v_sag_max=top)
            self.slow = SequentialQp(config, self.slow_limits)

    @property
    def active(self) -> bool:
        return self.first_limits is not self.limits or self.slow is not None

    def reset(self) -> None:
        self.replanned_with, self.replaced = None, None
        if self.slow is not None:
            self.slow.reset()

    def replan(
        self,
        problem: Callable[[LocomotionLimits], MpcProblem],
        res: MpcResult,
        sqp: SequentialQp,
        restarts: Restarts,
    ) -> MpcResult:
        """``res`` if it needs no slack (or neither option is on), else its re-plan; ``problem``
        builds the step's problem under given limits."""
        self.replanned_with, self.replaced = None, None
        if not self.active or res.status != "slack":
            return res
        self.replaced = res
        if self.slow is None:  # the change bounds at the limits' own speeds
            self.replanned_with = self.limits
            prob = problem(self.limits)
            return restarts.apply(prob, sqp.solve(prob), fresh=True)
        u = np.column_stack([res.u_f, res.u_dth, res.u_lat])
        slowed = self.slow.solve(problem(self.slow_limits), (u, None), candidate=True)
        if slowed.status == "safe_stop":  # its first QP failed: the plan as it was
            self.replaced = None
            return res
        self.replanned_with = self.slow_limits
        sqp.warm = (np.column_stack([slowed.u_f, slowed.u_dth, slowed.u_lat]), None)
        return slowed
