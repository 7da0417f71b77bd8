"""Social path planners: observation -> 8-waypoint path relative to the robot.

Every planner has ``plan(observation, samples=1, seed=0) -> (B, K, 8, 2)`` (metres, relative
to each robot, world-aligned axes), where ``observation`` is the dict of
:meth:`crowdsim.data.Windows.observation` (also the environment's robot observation).

Example:
    >>> import planners
    >>> p = planners.make_planner("cvae", checkpoint=planners.weights_path("univ_stl"))
    >>> p.plan(p.example_observation(batch=2), samples=20).shape
    (2, 20, 8, 2)
    >>> planners.PLANNERS.names()
    ('cvae', 'straight', 'cvm', 'cvm_s', 'social_force')
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from crowdsim.errors import UserError
from crowdsim.registry import Registry

WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"


def weights_path(name: str) -> Path:
    """Path of a shipped checkpoint, e.g. ``weights_path("zara1_stl")``."""
    path = WEIGHTS_DIR / f"{name.removesuffix('.pt')}.pt"
    if not path.is_file():
        shipped = sorted(p.stem for p in WEIGHTS_DIR.glob("*.pt"))
        raise UserError(f"no shipped planner weights {name!r}; shipped: {', '.join(shipped)}")
    return path


def _cvae(checkpoint: str | Path | None = None, **kwargs: Any) -> Any:
    if checkpoint is None:
        raise UserError("planner 'cvae' needs checkpoint=FILE (e.g. weights_path('zara1_stl'))")
    from planners.planner import load_planner

    path = Path(checkpoint)
    if not path.exists() and not path.suffix:
        path = weights_path(str(checkpoint))  # a shipped name like "zara1_stl"
    return load_planner(path, **kwargs)


def _cvm() -> Any:
    from planners.baselines import ConstantVelocity

    return ConstantVelocity(0.0)


def _cvm_s(angle_std: float | None = None) -> Any:
    from planners.baselines import CVM_S_ANGLE_STD, ConstantVelocity

    return ConstantVelocity(CVM_S_ANGLE_STD if angle_std is None else angle_std)


# The one list of planner names (the scenario schema validates against it).  A new planner:
# its module, and one line here; an outside package: an entry point in the group
# "crowdsim.planners", or "package.module:Class" as the name.  Entries are imported on use.
PLANNERS = Registry("planner", group="crowdsim.planners")
PLANNERS.register("cvae", _cvae)
PLANNERS.register("straight", "planners.baselines:StraightToGoal")
PLANNERS.register("cvm", _cvm)
PLANNERS.register("cvm_s", _cvm_s)
PLANNERS.register("social_force", "planners.social_force_planner:SocialForcePlanner")


def make_planner(name: str, **kwargs: Any) -> Any:
    """Build a planner by name: "cvae" (checkpoint=FILE or shipped name), "straight", ...,
    or "package.module:Class"."""
    return PLANNERS.make(name, **kwargs)


_LAZY = {
    "CVAEPlanner": "planners.planner",
    "load_planner": "planners.planner",
    "ConstantVelocity": "planners.baselines",
    "StraightToGoal": "planners.baselines",
}


def __getattr__(name: str) -> Any:
    # the torch-backed classes load on first use: listing planner names stays cheap
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'planners' has no attribute {name!r}")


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
