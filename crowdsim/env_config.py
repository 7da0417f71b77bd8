"""Configuration of the crowd environment: one frozen dataclass, validated at construction.

Every key of ``crowdsim.parallel_env(**config)`` is a field here; an unknown key, a wrong
type or an out-of-range value raises :class:`~crowdsim.errors.UserError` naming the key.

Example:
    >>> cfg = EnvConfig.from_kwargs(scene="corridor", n_pedestrians=6)
    >>> cfg.scene, cfg.resolved_model()
    ('corridor', 'social_force')
    >>> EnvConfig.from_kwargs(scene="mars")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    crowdsim.errors.UserError: unknown scene 'mars'; allowed: crossing, corridor, circle, ...
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from crowdsim.data import FRAME_DT
from crowdsim.data.scenes import SCENES
from crowdsim.errors import UserError
from crowdsim.flows import FLOW_NAMES
from crowdsim.pedestrians import MODEL_NAMES, REACTIVE_MODELS
from crowdsim.world import PEDESTRIAN_PUSH_FORCE
from robot.checks import check_bool, check_choice, check_int, check_number
from robot.limits import DEFAULT_LIMITS, ENVELOPE_NAMES, ROBOT_RADIUS

SCENE_NAMES: tuple[str, ...] = (*FLOW_NAMES, "custom", *SCENES)
RENDER_MODES: tuple[str | None, ...] = (None, "rgb_array", "human")


@dataclass(frozen=True)
class RewardConfig:
    """Reward weights (per env step)."""

    progress: float = 1.0  # per metre of distance to the goal gained
    collision: float = 10.0  # penalty per step with a robot contact (pedestrian or wall)
    stl: float = 1.0  # penalty per unit of STL violation of the commanded path
    goal: float = 10.0  # bonus on reaching the goal


@dataclass(frozen=True)
class EnvConfig:
    """All settings of one environment (see docs/crowd.md for the meaning of each)."""

    scene: str = "crossing"  # a synthetic flow, "custom", or a dataset scene (zara1, ...)
    n_pedestrians: int = 12  # synthetic flows
    pedestrian_model: str | None = None  # default: social_force (synthetic), replay (dataset)
    model_params: dict[str, Any] = field(default_factory=dict)
    n_robots: int = 1
    backend: str = "lip"
    backend_params: dict[str, Any] = field(default_factory=dict)
    pedestrian_agents: int = 0  # k pedestrians exposed as agents "ped_<id>"
    # dataset scenes: the pedestrian robot 0 takes over (an id or "auto"), or one entry per
    # robot (an id, or None: that robot substitutes nobody and needs robot_starts/goals)
    substitute: int | str | list | None = "auto"
    # dataset scenes: a substituting robot takes over after its pedestrian's first
    # observed_frames frames, with them as its observed past (1: at its first frame)
    observed_frames: int = 1
    recording: int = 0  # dataset scenes: which recording of the scene
    data_dir: str | None = None  # ETH/UCY folder (default: CROWDSIM_DATA or the user cache)
    max_steps: int | None = None  # default 100 (synthetic) or 2 x the substituted track
    step_time: float = DEFAULT_LIMITS.step_time  # s, one env step = one Digit step
    substep: float = 0.05  # s, Pymunk substep (backends advance in lock-step)
    robot_radius: float = ROBOT_RADIUS  # m
    robots_visible: bool = True  # pedestrians see and avoid robots
    push_force: float = PEDESTRIAN_PUSH_FORCE  # N, cap of a reactive pedestrian's drive
    # the robot's planner and MPC get the first corner of the shortest route around the
    # walls and obstacles as the step's goal (crowdsim/routing.py); the goal itself in sight
    route_goals: bool = True
    leave_at_goal: bool | None = None  # reactive pedestrians leave at their goal (default:
    # yes for the crossing and corridor streams, no elsewhere)
    goal_radius: float = 0.3  # m, robot within this of its goal: reached
    terminate_on_collision: bool = True
    robot_starts: list | None = None  # (n_robots, 2) override of the scene's starts
    robot_goals: list | None = None  # (n_robots, 2) override of the scene's goals
    custom: dict[str, Any] | None = None  # scene="custom": pedestrians, walls, bounds, robots
    # dataset scenes: static obstacles beside the replay, {walls: [[a, b], ...], polygons:
    # [[p, ...], ...]} (robots and reactive pedestrians meet them; the replay keeps its tracks)
    obstacles: dict[str, Any] | None = None
    # dataset scenes: reactive pedestrians beside the replay, {pedestrians: [{start, goal,
    # speed, radius, mass}, ...], model: "social_force", params: {...}} (they leave at goal)
    beside_replay: dict[str, Any] | None = None
    reward: RewardConfig = field(default_factory=RewardConfig)
    seed: int | None = None  # used by reset() when no seed is given the first time
    # --- PettingZoo conventions and learning options (docs/rl.md) ---
    render_mode: str | None = None  # None, "rgb_array" (top view image) or "human" (Meshcat)
    max_cycles: int | None = None  # PettingZoo's name for max_steps (give one of the two)
    flatten_observation: bool = False  # one float32 Box (crowdsim.obs_spec) instead of a Dict
    normalize_actions: bool = False  # actions in [-1, 1] scaled to the locomotion envelope
    # the robots' envelope (robot.limits.envelope: published, measured, region; None:
    # DEFAULT_LIMITS): the normalised actions' scale and the STL terms of infos and rewards
    envelope: str | None = None
    flatten_action: bool = False  # robot actions as one (16,) Box (rows one after the other)
    reward_scale: str = "planner"  # "planner" (raw weights) or "bounded" (every step in [-1, 1])
    keep_agents: bool = False  # finished agents stay (masked, infos["active"] = 0) to the end

    @classmethod
    def from_kwargs(cls, **kwargs: Any) -> EnvConfig:
        allowed = {f.name for f in fields(cls)}
        unknown = sorted(set(kwargs) - allowed)
        if unknown:
            raise UserError(
                f"unknown environment setting {unknown[0]!r}; allowed: {', '.join(sorted(allowed))}"
            )
        if isinstance(kwargs.get("reward"), dict):
            rallowed = {f.name for f in fields(RewardConfig)}
            bad = sorted(set(kwargs["reward"]) - rallowed)
            if bad:
                raise UserError(
                    f"unknown reward weight {bad[0]!r}; allowed: {', '.join(sorted(rallowed))}"
                )
            kwargs["reward"] = RewardConfig(**{k: float(v) for k, v in kwargs["reward"].items()})
        cfg = cls(**kwargs)
        cfg.validate()
        return cfg

    @property
    def is_dataset(self) -> bool:
        return self.scene in SCENES

    def resolved_model(self) -> str:
        if self.pedestrian_model is not None:
            return self.pedestrian_model
        return "replay" if self.is_dataset else "social_force"

    def validate(self) -> None:
        if self.scene not in SCENE_NAMES:
            raise UserError(f"unknown scene {self.scene!r}; allowed: {', '.join(SCENE_NAMES)}")
        model = self.resolved_model()
        if model not in ("replay", "mixed") and model not in REACTIVE_MODELS:
            raise UserError(
                f"unknown pedestrian_model {model!r}; allowed: {', '.join(MODEL_NAMES)} or "
                "'package.module:Factory'"
            )
        if model in ("replay", "mixed") and not self.is_dataset:
            raise UserError(
                f"pedestrian_model {model!r} needs a dataset scene ({', '.join(SCENES)})"
            )
        for key in ("obstacles", "beside_replay"):
            value = getattr(self, key)
            if value is not None and not (self.is_dataset and isinstance(value, dict)):
                raise UserError(
                    f"{key}={{...}} is for dataset scenes (custom scenes: custom=...)"
                )
        if self.scene == "custom" and not isinstance(self.custom, dict):
            raise UserError(
                "scene 'custom' needs custom={pedestrians: [...], walls: [...], bounds: [...]}"
            )
        ints = {"n_pedestrians": 0, "n_robots": 1, "pedestrian_agents": 0, "recording": 0}
        for key, low in ints.items():
            check_int(key, getattr(self, key), low=low, error=UserError)
        if self.max_steps is not None:
            check_int("max_steps", self.max_steps, low=1, error=UserError)
        for key in ("step_time", "substep", "robot_radius", "goal_radius"):
            check_number(key, getattr(self, key), 0.0, low_open=True, error=UserError)
        if not isinstance(self.push_force, (int, float)) or not self.push_force > 0:
            raise UserError(f"push_force must be a force > 0 N (inf: uncapped), got "
                            f"{self.push_force!r}")  # fmt: skip
        if self.is_dataset:
            self.robot_substitutes()  # raises on a malformed substitute
        if isinstance(self.observed_frames, bool) or not isinstance(
            self.observed_frames, int
        ) or not 1 <= self.observed_frames <= 100:
            raise UserError(
                f"observed_frames must be an integer in [1, 100], got {self.observed_frames!r}"
            )
        if self.is_dataset and abs(self.step_time - FRAME_DT) > 1e-9:
            raise UserError(
                f"dataset scenes replay {FRAME_DT} s frames: step_time must be {FRAME_DT}"
            )
        if not isinstance(self.model_params, dict) or not isinstance(self.backend_params, dict):
            raise UserError("model_params and backend_params must be mappings")
        check_choice("render_mode", self.render_mode, RENDER_MODES, error=UserError)
        if self.envelope is not None:
            check_choice("envelope", self.envelope, ENVELOPE_NAMES, error=UserError)
        if self.max_cycles is not None:
            check_int("max_cycles", self.max_cycles, low=1, error=UserError)
            if self.max_steps is not None and self.max_steps != self.max_cycles:
                raise UserError("max_cycles and max_steps name the same limit: give one of them")
        check_choice("reward_scale", self.reward_scale, ("planner", "bounded"), error=UserError)
        for key in ("flatten_observation", "flatten_action", "normalize_actions", "keep_agents"):
            check_bool(key, getattr(self, key), error=UserError)

    def robot_substitutes(self) -> list[int | str | None]:
        """Per robot: the pedestrian it takes over (an id or "auto"), or None."""
        sub = self.substitute
        if isinstance(sub, list | tuple):
            if len(sub) != self.n_robots:
                raise UserError(
                    f"substitute lists {len(sub)} entries; give one per robot ({self.n_robots})"
                )
            entries = list(sub)
        else:
            entries = [sub] + [None] * (self.n_robots - 1)
        for e in entries:
            ok = e is None or e == "auto" or (isinstance(e, int | np.integer) and
                                               not isinstance(e, bool) and e >= 0)  # fmt: skip
            if not ok:
                raise UserError(
                    f"substitute entry {e!r}; allowed: a pedestrian id (integer >= 0), "
                    "'auto' or None"
                )
        picked = [int(e) for e in entries if e is not None and e != "auto"]
        if len(set(picked)) != len(picked) or sum(e == "auto" for e in entries) > 1:
            raise UserError(f"substitute {entries!r}: each pedestrian goes to one robot")
        return [e if e is None or e == "auto" else int(e) for e in entries]

    @property
    def step_limit(self) -> int | None:
        """max_steps or max_cycles, whichever is given (None: the scene's default)."""
        return self.max_steps if self.max_steps is not None else self.max_cycles
