"""Social path planners: observation -> 8-waypoint path relative to the robot.

Every planner has ``plan(observation, samples=1, seed=0) -> (B, K, 8, 2)`` (metres, relative
to each robot, world-aligned axes), where ``observation`` is the dict of
:meth:`crowdsim.data.Windows.observation` (also the environment's robot observation).

Example:
    >>> import planners
    >>> p = planners.make_planner("cvae", checkpoint=planners.weights_path("univ_stl"))
    >>> p.plan(p.example_observation(batch=2), samples=20).shape
    (2, 20, 8, 2)
    >>> sorted(planners.PLANNERS)
    ['cvae', 'cvm', 'cvm_s', 'straight']
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from crowdsim.errors import UserError
from planners.baselines import CVM_S_ANGLE_STD, ConstantVelocity, StraightToGoal
from planners.planner import CVAEPlanner, load_planner

WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"


def weights_path(name: str) -> Path:
    """Path of a shipped checkpoint, e.g. ``weights_path("zara1_stl")``."""
    path = WEIGHTS_DIR / f"{name.removesuffix('.pt')}.pt"
    if not path.is_file():
        shipped = sorted(p.stem for p in WEIGHTS_DIR.glob("*.pt"))
        raise UserError(f"no shipped planner weights {name!r}; shipped: {', '.join(shipped)}")
    return path


def _cvae(checkpoint: str | Path | None = None, **kwargs: Any) -> CVAEPlanner:
    if checkpoint is None:
        raise UserError("planner 'cvae' needs checkpoint=FILE (e.g. weights_path('zara1_stl'))")
    path = Path(checkpoint)
    if not path.exists() and not path.suffix:
        path = weights_path(str(checkpoint))  # a shipped name like "zara1_stl"
    return load_planner(path, **kwargs)


PLANNERS: dict[str, Callable[..., Any]] = {
    "cvae": _cvae,
    "straight": StraightToGoal,
    "cvm": lambda: ConstantVelocity(0.0),
    "cvm_s": lambda angle_std=CVM_S_ANGLE_STD: ConstantVelocity(angle_std),
}


def make_planner(name: str, **kwargs: Any) -> Any:
    """Build a planner by name: "cvae" (checkpoint=FILE or shipped name), "straight", ..."""
    try:
        factory = PLANNERS[name]
    except KeyError:
        raise UserError(f"unknown planner {name!r}; allowed: {', '.join(PLANNERS)}") from None
    try:
        return factory(**kwargs)
    except TypeError as exc:
        raise UserError(f"planner {name!r}: {exc}") from None


__all__ = [
    "PLANNERS",
    "WEIGHTS_DIR",
    "CVAEPlanner",
    "ConstantVelocity",
    "StraightToGoal",
    "load_planner",
    "make_planner",
    "weights_path",
]
