"""The step planner's settings: weights, CBF, SQP, restart rules, QP solver.

Bounds are not settings: they come from Digit's envelope (:mod:`robot.limits`).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from robot.checks import check_bool, check_choice, check_int, check_number, fail
from robot.limits import PEDESTRIAN_RADIUS, ROBOT_RADIUS
from robot.mpc.qp import QP_BACKENDS

_INT_FIELDS = (
    "horizon", "n_pedestrians", "max_iter", "restart_every", "restart_iter",
    "line_search_steps", "osqp_max_iter", "osqp_check_termination",
    "osqp_adaptive_rho_interval", "osqp_scaling", "curvature_escapes",
)  # fmt: skip


@dataclass(frozen=True)
class MpcConfig:
    """Weights and solver settings of the step planner (limits live in robot/limits.py).

    Example:
        >>> from robot.mpc import MpcConfig
        >>> MpcConfig().radius
        0.55
    """

    horizon: int = 8  # N, walking steps
    running_weights: tuple[float, float, float, float] = (10.0, 10.0, 1.0, 1.0)  # W1
    terminal_weights: tuple[float, float, float, float] = (20.0, 20.0, 1.0, 1.0)  # W2
    input_weights: tuple[float, float] = (1.0, 1.0)  # R on (u_f, u_dth) - reference
    # lateral velocity (robot/mpc/lateral.py): planned inside the envelope's |v_lat| <= g(v_sag)
    # and walked by both backends; False: the planner never steps sideways; None: True with the
    # condensed form, False with the sparse one (it has no lateral drift in its step map)
    lateral: bool | None = None
    # R on v_lat (reference 0), (m/s)^-2: at 1 the planner walked diagonally on a straight path
    # (heading -0.1 rad, v_lat 0.27) to gain on a target beyond its reach; at 5 it crab-walked
    # towards a path off its heading where turning costs 10% less (tests/robot/mpc's IPOPT
    # instances: OSQP ended at the turn, DAQP and IPOPT at the crab walk); at 10 neither
    lateral_weight: float = 10.0
    # the low level reaches a commanded end-of-step speed one step late (MuJoCo Digit's ALIP
    # walker; robot/mpc/sagittal_lag.py): xdot_1 is fixed at the command already sent and the
    # command sent is xdot_2.  Off by default on both stacks: on MuJoCo it halves the planned-
    # vs-walked speed error but the demo's 18 seeds got worse (16/18 -> 13/18; docs/mpc.md)
    sagittal_lag: bool = False
    # m/s of mean speed: the commanded speed changes at most this from the command sent last
    # (robot/mpc/sagittal_lag.py).  MuJoCo Digit's walker takes no larger change per step
    # (robot/gait.py WalkerParams.max_speed_step, 0.4): plans that braked deeper were walked
    # at the clipped command while the next plan started from a brake that never happened
    # (corridor_sf, docs/scenarios.md session 13).  None: no bound (the seed paper's LIP)
    sagittal_step: float | None = 0.4
    # when the limits' change bounds (robot/mpc/rate_rows.py) hold: "always"; "slack": only in
    # a step whose plan without them needs CBF slack (that step is re-planned with them), so
    # that the inputs do not reverse at their bounds from step to step while someone is
    # inside the barrier's disc (docs/scenarios.md, issue 14 fourth round)
    change_rows: str = "always"
    # m/s: a plan that needs CBF slack (someone it cannot keep out of the barrier's disc) is
    # re-planned with its end-of-step speeds at most this (robot/mpc/slack_replan.py; None:
    # not re-planned, or with change_rows "slack" at the limits' top).  The L1-penalised slack
    # is least when the plan hurries past the person: on the demo (MuJoCo, REGION) such plans
    # sped up to 1.1 m/s at people 0.7 m ahead and walked into them (seeds 10 and 14, the
    # stop walked a step late).  0.34 m/s end-of-step is REGION's 0.3 m/s mean speed, below
    # which its change bounds are widest (0.3 rad and m/s per step); demo 16/18 -> 18/18
    # (docs/scenarios.md, issue 14 sixth round)
    slack_speed: float | None = 0.34
    gamma: float = 0.3  # CBF decay (FACTS.md: 0.2-0.7 in related code)
    pedestrian_radius: float = PEDESTRIAN_RADIUS  # m (robot.limits)
    robot_radius: float = ROBOT_RADIUS  # m (robot.limits)
    cbf_radius: float | None = None  # m; None: pedestrian_radius + robot_radius
    n_pedestrians: int = 3  # k closest pedestrians in the CBF (with cbf_range: at most k)
    # m; > 0: every pedestrian whose constant-velocity prediction comes within this of the
    # reference path (the robot at t_0 included) gets a CBF row, up to n_pedestrians rows
    # (closest first); 0: the n_pedestrians closest, however far
    cbf_range: float = 0.0
    goal_reach: float = 1.0  # m: the terminal target is the goal, at most this beyond the path
    slack_l1: float = 1.0e3  # rho_1, exact penalty on CBF slack
    slack_l2: float = 1.0e2  # rho_2
    cbf_margin: float = 3.0e-4  # the QP asks g >= margin: absorbs linearisation error
    slack_tol: float = 1.0e-3  # a plan whose CBF rows miss by more than this is "slack"
    # SQP
    max_iter: int = 10
    rti: bool = False  # real-time iteration: one QP per call
    # restarts from turning right / left (the CBF is non-convex): "never", when the plan needs
    # slack ("slack"), when a pedestrian starts to bind ("active"), whenever one binds
    # ("binding")
    restarts: str = "active"
    restart_jump: float = 1.1  # ... or when the plan costs this many times the last one
    restart_every: int = 0  # with "active": also re-check the sides every this many steps
    restart_iter: int = 3  # SQP iterations per restart before the best start is refined
    # a first plan turning by more than this fraction of dth_max per step (first half of the
    # horizon) is restarted from the other side only
    restart_side_turn: float = 0.25
    # a new encounter restarts only for a pedestrian within this |sin(bearing)| of the plan's
    # heading where it comes closest (0: every one)
    restart_bearing: float = 0.6
    # a plan that still needs slack is re-solved from itself with rho_1 times this (1: off)
    slack_retry_penalty: float = 10.0
    tol: float = 1.0e-3  # stop when |alpha du|_inf is below this
    tol_cost: float = 1.0e-3  # ... or when the predicted decrease is below this (relative)
    tol_gain: float = 1.0e-3  # ... or when a full step gained less than this (relative); 0: off
    # exact QP back ends (DAQP): ... or after a full step whose QP predicted a decrease below
    # tol_taken (relative) and that gained it within taken_match (relative); 0: off
    tol_taken: float = 1.0e-2
    taken_match: float = 0.1
    # exact back ends: ... or after a full step whose gain missed the QP's prediction by less
    # than this (relative) and after which the speed-coupled rows keep their pieces
    # (rate_rows.same_pieces): the confirming QP would predict about that error; 0: off
    tol_model: float = 0.0
    # exact back ends: at a stopping point with negative curvature on the active rows, leave
    # along it (robot/mpc/curvature.py) at most this many times per solve; 0: off
    curvature_escapes: int = 2
    curvature_step: float = 0.25  # the first trial's largest change of a QP variable
    line_search_steps: int = 8
    armijo: float = 1.0e-4
    hessian_floor: float = 1.0e-6  # eigenvalue floor of the per-stage Hessian blocks
    # OSQP
    osqp_eps: float = 1.0e-2  # with polishing (exact once ADMM has found the active set)
    osqp_polish: bool = True
    osqp_max_iter: int = 300
    osqp_check_termination: int = 10  # ADMM iterations between convergence checks
    # Ruiz equilibration passes (OSQP's default 10); none: OSQP redoes them at every matrix
    # update, which made a QP 40% dearer here, and these QPs (built in well-scaled variables)
    # take as many ADMM iterations without (docs/mpc.md)
    osqp_scaling: int = 0
    osqp_rho: float = 0.3  # OSQP's initial ADMM step size
    # ADMM iterations between rho updates; fixed, because OSQP's default (0) times the
    # factorisation and so made results depend on the machine's load
    osqp_adaptive_rho_interval: int = 25
    # the QP solver behind the SQP: a name of robot.mpc.qp.QP_BACKENDS ("osqp": ADMM to
    # osqp_eps with polishing; "daqp": exact dual active set, dense, warm-started from the
    # last QP's active set)
    qp_solver: str = "daqp"
    # "condensed": the states eliminated, a dense QP in the 2N inputs (+ slacks), Hessian
    # clipped as a whole at condensed_floor; "sparse": states and inputs, per-stage clipping
    qp_form: str = "condensed"
    condensed_floor: float = 1.0e-2
    # condensed form: a CBF row gets a slack when the iterate misses it by more than this
    # (rows that bind within round-off stay hard: slack multipliers of rho_1 slow ADMM down)
    cbf_soft_below: float = -1.0e-4

    @classmethod
    def from_settings(cls, settings: dict) -> MpcConfig:
        """A config from plain settings (parsed YAML, command lines): unknown keys and bad
        values raise ValueError naming the key; lists become tuples.

        >>> MpcConfig.from_settings({"max_iter": 5.0, "running_weights": [10, 10, 1, 1]}).max_iter
        5
        """
        allowed = {f.name for f in fields(cls)}
        unknown = sorted(set(settings) - allowed)
        if unknown:
            raise ValueError(f"unknown key {unknown[0]!r}; allowed: {', '.join(sorted(allowed))}")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in settings.items()})

    def __post_init__(self) -> None:
        """Every value checked by robot/checks.py (``MpcConfig.KEY VALUE: must be WHAT``)."""

        def key(name: str) -> str:
            return f"MpcConfig.{name}"

        # settings read from YAML or JSON can arrive as 10.0 for 10: whole numbers become ints
        # (OSQP and range() take C ints), anything else is refused with its key
        lows = {"horizon": 2, "n_pedestrians": 0, "max_iter": 1, "restart_iter": 1,
                "osqp_max_iter": 1, "osqp_scaling": 0, "curvature_escapes": 0}  # fmt: skip
        for name in _INT_FIELDS:
            value = getattr(self, name)
            if isinstance(value, (float, np.floating)) and float(value).is_integer():
                value = int(value)
            object.__setattr__(self, name, int(check_int(key(name), value, lows.get(name))))
        for f in fields(self):
            value = getattr(self, f.name)
            if f.type == "bool":
                check_bool(key(f.name), value)
            elif f.type == "float" or (f.type == "float | None" and value is not None):
                check_number(key(f.name), value)
        check_number(key("gamma"), self.gamma, 0.0, 1.0, low_open=True)
        for name, size in (("running_weights", 4), ("terminal_weights", 4), ("input_weights", 2)):
            w = tuple(getattr(self, name))
            if len(w) != size or not all(_is_weight(v) for v in w):
                fail(key(name), w, f"{size} finite numbers >= 0")
        check_number(key("cbf_range"), self.cbf_range, 0.0, unit="m (0: the n_pedestrians closest)")
        if self.cbf_radius is not None:
            check_number(key("cbf_radius"), self.cbf_radius, 0.0, low_open=True, unit="m")
        check_number(key("pedestrian_radius + robot_radius"), self.radius, 0.0, low_open=True)
        check_choice(key("qp_form"), self.qp_form, ("condensed", "sparse"))
        if self.lateral is None:
            object.__setattr__(self, "lateral", self.qp_form == "condensed")
        check_bool(key("lateral"), self.lateral)
        if self.qp_form == "sparse" and self.lateral:
            fail(key("lateral"), True, "false with qp_form sparse (it has no lateral input)")
        check_number(key("lateral_weight"), self.lateral_weight, 0.0)
        check_choice(key("qp_solver"), self.qp_solver, QP_BACKENDS)
        check_choice(key("change_rows"), self.change_rows, ("always", "slack"))
        if self.sagittal_step is not None:
            check_number(key("sagittal_step"), self.sagittal_step, 0.0, low_open=True, unit="m/s")
        if self.slack_speed is not None:
            check_number(key("slack_speed"), self.slack_speed, 0.0, low_open=True, unit="m/s")
        check_choice(key("restarts"), self.restarts, ("never", "slack", "active", "binding"))
        check_number(key("slack_retry_penalty"), self.slack_retry_penalty, 1.0)
        check_number(key("restart_jump"), self.restart_jump, 1.0, low_open=True)
        check_number(key("restart_bearing"), self.restart_bearing, 0.0, 1.0)
        for name in ("restart_side_turn", "tol_taken", "taken_match", "tol_model", "slack_l2",
                     "goal_reach"):
            check_number(key(name), getattr(self, name), 0.0)
        check_number(key("slack_l1"), self.slack_l1, 0.0, low_open=True)
        check_number(key("curvature_step"), self.curvature_step, 0.0, low_open=True)

    @property
    def radius(self) -> float:
        if self.cbf_radius is not None:
            return float(self.cbf_radius)
        return float(self.pedestrian_radius + self.robot_radius)


def _is_weight(value: object) -> bool:
    return (
        isinstance(value, (int, float, np.integer, np.floating))
        and not isinstance(value, (bool, np.bool_))
        and bool(np.isfinite(value))
        and value >= 0
    )
