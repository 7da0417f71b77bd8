"""Pedestrian behaviour models behind one interface, and their name registry.

Example:
    >>> from crowdsim.pedestrians import MODEL_NAMES, make_model
    >>> MODEL_NAMES
    ('replay', 'social_force', 'orca', 'mixed')
    >>> make_model("orca", time_horizon=3.0).params.time_horizon
    3.0
"""

from __future__ import annotations

from typing import Any

from crowdsim.errors import UserError
from crowdsim.pedestrians.base import (
    Clock,
    CrowdState,
    Drive,
    PedestrianModel,
    Surroundings,
)
from crowdsim.pedestrians.mixed import MixedModel
from crowdsim.pedestrians.orca import Orca, OrcaParams
from crowdsim.pedestrians.replay import ReplayModel
from crowdsim.pedestrians.social_force import SocialForce, SocialForceParams
from crowdsim.registry import Registry

# The reactive models by name: a class taking its parameter dict (a new model: its module and
# one line here; an outside one: the entry-point group "crowdsim.pedestrian_models").  With
# "replay" and "mixed" (a replay handing pedestrians over to a reactive model) they are the
# one list of model names the scenario schema and the env validate against.
REACTIVE_MODELS = Registry("reactive pedestrian model", group="crowdsim.pedestrian_models")
REACTIVE_MODELS.register("social_force", SocialForce)
REACTIVE_MODELS.register("orca", Orca)
MODEL_NAMES: tuple[str, ...] = ("replay", *REACTIVE_MODELS.names(), "mixed")


def make_model(name: str, replay: ReplayModel | None = None, **params: Any) -> PedestrianModel:
    """A model by name. ``replay`` is required for "replay" and "mixed"; ``params`` are the
    model's parameters (for "mixed": switch_radius, switch_back, back_radius, reactive=<name>,
    reactive_params={...})."""
    if name in REACTIVE_MODELS:
        return REACTIVE_MODELS.get(name)(params)
    if name in ("replay", "mixed") and replay is None:
        raise UserError(f"pedestrian model {name!r} needs a dataset scene to replay")
    if name == "replay":
        if params:
            raise UserError(f"replay model takes no parameters, got {sorted(params)[0]!r}")
        return replay
    if name == "mixed":
        params = dict(params)
        reactive_name = params.pop("reactive", "social_force")
        if reactive_name not in REACTIVE_MODELS:
            raise UserError(
                f"unknown reactive model {reactive_name!r} for 'mixed'; allowed: "
                f"{REACTIVE_MODELS.allowed()}"
            )
        reactive = REACTIVE_MODELS.get(reactive_name)(params.pop("reactive_params", None))
        allowed = {"switch_radius", "switch_back", "back_radius", "rejoin_tolerance"}
        unknown = sorted(set(params) - allowed)
        if unknown:
            raise UserError(
                f"unknown mixed-model parameter {unknown[0]!r}; allowed: "
                f"reactive, reactive_params, {', '.join(sorted(allowed))}"
            )
        return MixedModel(replay, reactive, **params)
    raise UserError(f"unknown pedestrian model {name!r}; allowed: {', '.join(MODEL_NAMES)}")


__all__ = [
    "MODEL_NAMES",
    "REACTIVE_MODELS",
    "Clock",
    "CrowdState",
    "Drive",
    "MixedModel",
    "Orca",
    "OrcaParams",
    "PedestrianModel",
    "ReplayModel",
    "SocialForce",
    "SocialForceParams",
    "Surroundings",
    "make_model",
]
