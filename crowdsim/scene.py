"""One scene: the world's geometry, the crowd it starts from, and the robots' slots in it.

A :class:`Scene` is what an episode is built from (the MPE ``make_world`` half): the
pedestrians at t = 0 and the model that moves them (reactive, replayed, or mixed, with the
in-memory recording), the static obstacles, the bounds, the world's physics settings, and one
:class:`RobotSlot` per robot (start, goal, heading, the dataset pedestrian it substitutes).
:meth:`Scene.new_world` builds a fresh Pymunk world from it for each episode (the
``reset_world`` half), so an episode depends on its reset seed only. Build one with
:mod:`crowdsim.scene_builders` (``crowd_scene``, ``replay_scene``, ``robot_slots``) or as
below; ``crowdsim.env_scene.scene_from_config`` builds one from an
:class:`~crowdsim.env_config.EnvConfig`, ``crowdsim.scenario_scene.scenario_scene`` from a
scenario.

Example:
    >>> import numpy as np
    >>> from crowdsim.pedestrians import CrowdState, SocialForce
    >>> from crowdsim.world import Obstacles, WorldConfig
    >>> crowd = CrowdState.create([[0.0, 1.0]], [[4.0, 1.0]])
    >>> slot = RobotSlot(start=np.array([0.0, 0.0]), goal=np.array([4.0, 0.0]), heading=0.0)
    >>> scene = Scene(crowd, SocialForce(), Obstacles(), (-1.0, -1.0, 5.0, 2.0), (slot,),
    ...               WorldConfig(), ped_agents=np.arange(1))
    >>> scene.robot_start.tolist(), scene.new_world().crowd.n
    ([[0.0, 0.0]], 1)
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from crowdsim.backend import RobotBackend
from crowdsim.pedestrians import CrowdState, PedestrianModel
from crowdsim.pedestrians.replay import ReplayModel
from crowdsim.substitution import Substitution
from crowdsim.world import Obstacles, World, WorldConfig


@dataclass(frozen=True)
class RobotSlot:
    """Where one robot starts and goes, and the dataset pedestrian it takes over (if any)."""

    start: np.ndarray  # (2,) m
    goal: np.ndarray  # (2,) m
    heading: float  # rad at the start
    substitution: Substitution | None = None
    # the robot's stack (planner -> MPC -> low level), built by whoever made the scene; None:
    # the env builds one from its config's backend name
    backend: RobotBackend | None = None


@dataclass(frozen=True)
class Scene:
    """Everything an episode starts from (see the module docstring)."""

    crowd: CrowdState  # the pedestrians at t = 0 (a world copies them)
    model: PedestrianModel
    obstacles: Obstacles
    bounds: tuple[float, float, float, float]
    robots: tuple[RobotSlot, ...]
    world_config: WorldConfig
    ped_agents: np.ndarray  # crowd indices of the pedestrians that are env agents
    max_steps: int = 100
    replay: ReplayModel | None = None  # the recording a dataset scene replays
    # a synthetic flow (name, count) whose people are drawn anew at every reset from the
    # env's generator (crowdsim.flows.make_flow); None: every episode starts from ``crowd``
    redraw: tuple[str, int] | None = None
    name: str = ""  # what the scene is called in recordings (a flow, a dataset scene, a scenario)

    @property
    def n_robots(self) -> int:
        return len(self.robots)

    @property
    def robot_start(self) -> np.ndarray:
        """(m, 2) start of every robot."""
        return np.array([slot.start for slot in self.robots], float).reshape(-1, 2)

    @property
    def robot_goal(self) -> np.ndarray:
        """(m, 2) goal of every robot."""
        return np.array([slot.goal for slot in self.robots], float).reshape(-1, 2)

    @property
    def robot_heading(self) -> np.ndarray:
        """(m,) start heading of every robot."""
        return np.array([slot.heading for slot in self.robots], float)

    @property
    def substitutions(self) -> list[Substitution | None] | None:
        """Per robot, the pedestrian it substitutes (None: nobody); None for a scene without a
        recording."""
        if self.replay is None:
            return None
        return [slot.substitution for slot in self.robots]

    @property
    def substitution(self) -> Substitution | None:
        """The first substituting robot's substitution (it sets the replay's start)."""
        return next((s.substitution for s in self.robots if s.substitution is not None), None)

    def with_backends(self, backends: list[RobotBackend]) -> Scene:
        """This scene with one given backend per robot slot, in order."""
        if len(backends) != self.n_robots:
            raise ValueError(f"{len(backends)} backends for {self.n_robots} robot slots")
        slots = tuple(replace(s, backend=b) for s, b in zip(self.robots, backends, strict=True))
        return replace(self, robots=slots)

    def new_world(self) -> World:
        """A fresh Pymunk world of this scene (the same model object)."""
        return World(self.crowd, self.model, self.obstacles, self.n_robots, self.world_config)
