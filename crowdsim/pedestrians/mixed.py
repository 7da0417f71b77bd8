"""Mixed: replayed pedestrians that turn reactive when a robot comes near (and optionally back).

Each replayed pedestrian follows its recording until a robot comes within ``switch_radius``;
from then on a reactive model (social force or ORCA) drives it toward its recorded goal, so
a replayed crowd reacts to the robot. With ``switch_back`` a reactive pedestrian whose
robots are all farther than ``back_radius`` steers back toward where its recording is now and
rejoins the replay when within ``rejoin_tolerance`` of it. Reactive pedestrians whose
recording has ended leave at their goal. ``switch_radius=inf`` makes every pedestrian reactive
from its first frame (a dataset scene with a reactive model).

A replayed pedestrian whose first recorded position overlaps a robot's disc waits outside the
world until its recorded position is clear of every robot, and enters there (as crowd
simulators' sources spawn into free space only, e.g. Vadere's ``useFreeSpaceOnly``): in a
substitution the robot walks where the replaced pedestrian was not, and a person who in the
recording enters the camera's view there would otherwise appear inside the robot.

Example:
    >>> import numpy as np
    >>> from crowdsim.data.reader import Tracks
    >>> from crowdsim.pedestrians.base import Clock, Surroundings
    >>> pos = np.stack([np.arange(10) * 0.5, np.zeros(10)], 1)[:, None, :]
    >>> mixed = MixedModel(ReplayModel(Tracks("toy", np.arange(10) * 10, np.array([1]), pos)))
    >>> crowd = mixed.initial_crowd()
    >>> robot = Surroundings(np.zeros((0, 2, 2)), np.array([[1.0, 0.0, 0.0, 0.0, 0.3]]))
    >>> mixed.drive(crowd, robot, Clock(0, 0.05, 8)).kinematic.tolist()
    [False]
"""

from __future__ import annotations

import dataclasses

import numpy as np

from crowdsim.errors import UserError
from crowdsim.pedestrians.base import (
    GOAL_TOLERANCE,
    Clock,
    CrowdState,
    Drive,
    PedestrianModel,
    Surroundings,
    arrived,
)
from crowdsim.pedestrians.orca import Orca
from crowdsim.pedestrians.replay import ReplayModel
from crowdsim.pedestrians.social_force import SocialForce


class MixedModel(PedestrianModel):
    """Replay that hands pedestrians to a reactive model near robots."""

    name = "mixed"

    def __init__(
        self,
        replay: ReplayModel,
        reactive: PedestrianModel | None = None,
        switch_radius: float = 2.0,
        switch_back: bool = False,
        back_radius: float | None = None,
        rejoin_tolerance: float = 0.2,
    ) -> None:
        if switch_radius <= 0:
            raise UserError("mixed model: switch_radius must be > 0")
        self.replay = replay
        self.reactive = reactive if reactive is not None else SocialForce()
        params = getattr(self.reactive, "params", None)
        if getattr(params, "arrival", "hold") != "hold":
            # its people leave at their goal and rejoin their recording at a moving point:
            # nobody waits there ("hold", crowdsim.pedestrians.grid), as before session 12
            self.reactive.params = dataclasses.replace(params, arrival="hold")
        self.switch_radius = float(switch_radius)
        self.switch_back = bool(switch_back)
        self.back_radius = float(back_radius if back_radius is not None else 1.5 * switch_radius)
        self.rejoin_tolerance = float(rejoin_tolerance)
        self.is_reactive = np.zeros(replay.ids.size, bool)
        self.seen = np.zeros(replay.ids.size, bool)  # has been in the world
        self.waiting = np.zeros(replay.ids.size, bool)  # first frame inside a robot: held out
        self._robots = np.zeros((0, 5))

    def initial_crowd(self) -> CrowdState:
        return self.replay.initial_crowd()

    def reset(self, crowd: CrowdState, rng: np.random.Generator) -> None:
        self.is_reactive = np.zeros(crowd.n, bool)
        self.seen = np.zeros(crowd.n, bool)
        self.waiting = np.zeros(crowd.n, bool)
        self._robots = np.zeros((0, 5))
        self.replay.reset(crowd, rng)
        self.reactive.reset(crowd, rng)

    def _robot_distance(self, crowd: CrowdState, surroundings: Surroundings) -> np.ndarray:
        if surroundings.agents.shape[0] == 0:
            return np.full(crowd.n, np.inf)
        d = crowd.position[:, None, :] - surroundings.agents[None, :, :2]
        return np.linalg.norm(d, axis=-1).min(axis=1)

    def sync(self, crowd: CrowdState, clock: Clock) -> None:
        pos, present = self.replay.at(clock)
        replayed = ~self.is_reactive
        crowd.position[replayed & present] = pos[replayed & present]
        self._hold_entries(crowd, present)
        # reactive pedestrians stay until they reach their goal, replayed ones follow the data
        done = self.is_reactive & arrived(crowd, GOAL_TOLERANCE)
        crowd.active[:] = np.where(self.is_reactive, crowd.active & ~done, present & ~self.waiting)

    def _hold_entries(self, crowd: CrowdState, present: np.ndarray) -> None:
        """Of those present for the first time, who enters now: those whose recorded position
        is clear of every robot's disc (the robots as the last drive saw them; none before
        the first substep); the others wait (``waiting``) and are asked again next substep."""
        fresh = present & ~self.seen & ~self.is_reactive
        self.waiting[:] = False
        robots = self._robots
        if fresh.any() and robots.shape[0]:
            gap = np.linalg.norm(crowd.position[:, None, :] - robots[None, :, :2], axis=-1)
            gap -= robots[None, :, 4] + crowd.radius[:, None]
            self.waiting[:] = fresh & (gap.min(axis=1) <= 0.0)
        self.seen |= fresh & ~self.waiting

    def drive(self, crowd: CrowdState, surroundings: Surroundings, clock: Clock) -> Drive:
        self._robots = surroundings.agents.copy()  # where the next sync's entries look
        entering = crowd.active  # sync left out those waiting to enter
        dist = self._robot_distance(crowd, surroundings)
        if np.isinf(self.switch_radius):  # everybody reactive from the first frame
            self.is_reactive |= entering
        self.is_reactive |= entering & (dist < self.switch_radius)
        rep = self.replay.drive(crowd, surroundings, clock)  # also sets replayed velocities
        view = crowd
        if self.switch_back:
            now, present = self.replay.at(clock)
            back = self.is_reactive & present & (dist > self.back_radius)
            rejoin = back & (
                np.linalg.norm(crowd.position - np.nan_to_num(now), axis=1) < self.rejoin_tolerance
            )
            self.is_reactive &= ~rejoin
            if back.any():
                view = crowd.copy()
                view.goal[back] = now[back]
        reactive = self.is_reactive & crowd.active
        if isinstance(self.reactive, Orca):
            v = self.reactive.velocities(view, surroundings, clock.dt, responsive=reactive)
        elif isinstance(self.reactive, SocialForce):
            v = self.reactive.velocities(view, surroundings, clock.dt)
        else:
            v = self.reactive.drive(view, surroundings, clock).velocity
        velocity = np.where(reactive[:, None], v, rep.velocity)
        return Drive(
            velocity=velocity,
            kinematic=~self.is_reactive,
            target=np.where(reactive[:, None], crowd.position, rep.target),
            active=np.where(self.is_reactive, crowd.active, rep.active & ~self.waiting),
        )
