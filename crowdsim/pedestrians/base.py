"""The one small interface every pedestrian model implements: state arrays in, velocities out.

A model sees the whole crowd as arrays (:class:`CrowdState`), the static obstacles and the
other agents it must avoid (robots, :class:`Surroundings`), and returns a :class:`Drive`: the
velocity each pedestrian should have over the coming substep, which pedestrians are driven
kinematically (dataset replay: they follow their recording and are not pushed by contacts) and
which are present at all. The world turns a Drive into Pymunk body velocities; contacts are
resolved by the physics, never by the model.

Example:
    >>> import numpy as np
    >>> from crowdsim.pedestrians import make_model
    >>> crowd = CrowdState.create(np.array([[0.0, 0.0]]), np.array([[5.0, 0.0]]))
    >>> model = make_model("social_force")
    >>> model.reset(crowd, np.random.default_rng(0))
    >>> drive = model.drive(crowd, Surroundings.empty(), Clock(0, 0.05, 8))
    >>> bool(drive.velocity[0, 0] > 0)
    True
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from robot.limits import PEDESTRIAN_RADIUS

PED_MASS = 70.0  # kg, default pedestrian mass
PED_SPEED = 1.34  # m/s, mean preferred walking speed (Helbing & Molnar 1995)
GOAL_TOLERANCE = 0.3  # m: a pedestrian this close to its goal has arrived


@dataclass(frozen=True)
class Clock:
    """Integer time of the world: ``tick`` substeps of ``dt`` s, ``substeps`` per env step."""

    tick: int
    dt: float
    substeps: int

    @property
    def time(self) -> float:
        return self.tick * self.dt

    @property
    def step_index(self) -> int:
        """Env steps (= dataset frames) elapsed."""
        return self.tick // self.substeps

    @property
    def phase(self) -> int:
        """Substep inside the current env step, 0 .. substeps - 1."""
        return self.tick % self.substeps


@dataclass
class CrowdState:
    """Arrays of all pedestrians the world holds (fixed order; absent ones are inactive).

    ``position``/``velocity`` are (n, 2) world-frame, ``goal`` (n, 2), ``radius``/``mass``/
    ``speed`` (n,) the disc, mass and preferred speed, ``active`` (n,) present in the world,
    ``ids`` (n,) dataset or synthetic ids.
    """

    position: np.ndarray
    velocity: np.ndarray
    goal: np.ndarray
    radius: np.ndarray
    mass: np.ndarray
    speed: np.ndarray
    active: np.ndarray
    ids: np.ndarray

    @property
    def n(self) -> int:
        return int(self.position.shape[0])

    @staticmethod
    def create(
        position: np.ndarray,
        goal: np.ndarray,
        *,
        radius: np.ndarray | float = PEDESTRIAN_RADIUS,
        mass: np.ndarray | float = PED_MASS,
        speed: np.ndarray | float = PED_SPEED,
        ids: np.ndarray | None = None,
        active: np.ndarray | None = None,
    ) -> CrowdState:
        position = np.asarray(position, dtype=np.float64).reshape(-1, 2).copy()
        n = position.shape[0]

        def per_ped(value: np.ndarray | float) -> np.ndarray:
            return np.broadcast_to(np.asarray(value, dtype=np.float64), (n,)).copy()

        return CrowdState(
            position=position,
            velocity=np.zeros((n, 2)),
            goal=np.asarray(goal, dtype=np.float64).reshape(n, 2).copy(),
            radius=per_ped(radius),
            mass=per_ped(mass),
            speed=per_ped(speed),
            active=np.ones(n, bool) if active is None else np.asarray(active, bool).copy(),
            ids=np.arange(n, dtype=np.int64) if ids is None else np.asarray(ids, np.int64).copy(),
        )

    def copy(self) -> CrowdState:
        return CrowdState(**{k: v.copy() for k, v in self.__dict__.items()})


class BoundCrowd(CrowdState):
    """A world's own copy of a crowd (``World.crowd``): compiled kernels read its arrays by
    address, so they are written in place (``crowd.position[:] = p``) and never replaced;
    assigning a field raises. ``copy()`` gives a plain :class:`CrowdState`."""

    @classmethod
    def copy_of(cls, crowd: CrowdState) -> BoundCrowd:
        bound = object.__new__(cls)
        bound.__dict__.update({k: v.copy() for k, v in crowd.__dict__.items()})
        return bound

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError(
            f"world.crowd.{name}: the world's kernels read this array by address; write into "
            f"it (crowd.{name}[:] = ...) or reset the world with a new crowd"
        )


@dataclass(frozen=True)
class Surroundings:
    """What a model must avoid besides other pedestrians.

    ``segments`` (k, 2, 2) static wall segments (polygons are given by their edges);
    ``agents`` (m, 5) other agents [x, y, vx, vy, radius] (robots, when visible).
    """

    segments: np.ndarray
    agents: np.ndarray

    @staticmethod
    def empty() -> Surroundings:
        return Surroundings(np.zeros((0, 2, 2)), np.zeros((0, 5)))


@dataclass
class Drive:
    """A model's command for the coming substep.

    ``velocity`` (n, 2) m/s; ``kinematic`` (n,) bool: follow ``target`` exactly (replay);
    ``target`` (n, 2) position at the end of the substep for kinematic pedestrians;
    ``active`` (n,) bool: present during the substep.
    """

    velocity: np.ndarray
    kinematic: np.ndarray
    target: np.ndarray
    active: np.ndarray

    @staticmethod
    def reactive(crowd: CrowdState, velocity: np.ndarray) -> Drive:
        return Drive(
            velocity=velocity,
            kinematic=np.zeros(crowd.n, bool),
            target=crowd.position + 0.0,
            active=crowd.active.copy(),
        )


class PedestrianModel(ABC):
    """Base of all pedestrian models (see the module docstring for the contract)."""

    name: str = "base"

    def reset(self, crowd: CrowdState, rng: np.random.Generator) -> None:  # noqa: B027
        """Start of an episode (models with internal state override this)."""

    @abstractmethod
    def drive(self, crowd: CrowdState, surroundings: Surroundings, clock: Clock) -> Drive:
        """Velocities for the substep starting at ``clock`` (must be finite)."""

    def sync(self, crowd: CrowdState, clock: Clock) -> None:  # noqa: B027
        """After each substep (and at reset): fix exact positions / presence at ``clock``.

        Replay uses it so that recorded pedestrians sit exactly on their data at frame times
        and appear at their first frame; reactive models leave the crowd as the physics left it.
        """


def arrived(crowd: CrowdState, tolerance: float = GOAL_TOLERANCE) -> np.ndarray:
    """(n,) bool: pedestrian within ``tolerance`` of its goal."""
    return np.linalg.norm(crowd.goal - crowd.position, axis=1) < tolerance


def preferred_velocity(crowd: CrowdState, tolerance: float = GOAL_TOLERANCE) -> np.ndarray:
    """(n, 2) velocity of preferred speed toward the goal; slows down inside 1 m, 0 at goal."""
    d = crowd.goal - crowd.position
    dist = np.linalg.norm(d, axis=1)
    scale = np.where(
        dist > tolerance, crowd.speed * np.minimum(1.0, dist) / np.maximum(dist, 1e-9), 0
    )
    return d * scale[:, None]
