"""Cross-checks of a scenario's substitutions: which robots take which dataset pedestrians.

``crowd.dataset.substitute`` names the pedestrians (an id, ``auto``, ``random``, a list,
``{random: N}``, ``all``); robots with ``substitute: true`` (or naming an id of the list)
take them over, one robot each.

Example:
    >>> n_substitutes([3, 7]), n_substitutes("auto"), n_substitutes(None)
    (2, 1, 0)
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from pydantic import BaseModel, ConfigDict, Field


class RandomSubstitutes(BaseModel):
    """``substitute: {random: N}``: N pedestrians drawn with the episode seed that can be
    taken over together (crowdsim.scenario_tracks.random_substitutes)."""

    model_config = ConfigDict(extra="forbid", frozen=True)  # as every scenario section
    random: int = Field(ge=1, le=16)


def n_substitutes(substitute: Any) -> int:
    """How many robots take a pedestrian over under ``crowd.dataset.substitute`` (0: none)."""
    if substitute is None:
        return 0
    if isinstance(substitute, list):
        return len(substitute)
    return int(getattr(substitute, "random", 1))


def check_substitutes(ds: Any, robots: Sequence[Any], subs: list[int]) -> None:
    """As many substituting robots (``subs``: their indices) as crowd.dataset.substitute
    (``ds``) names; an id a robot names is one of them, and no two robots name the same.
    Raises ValueError (the schema's validator reports it with the key's line)."""
    if isinstance(ds.substitute, list) and len(set(ds.substitute)) != len(ds.substitute):
        raise ValueError(f"crowd.dataset.substitute lists a pedestrian twice: {ds.substitute}")
    want = n_substitutes(ds.substitute)
    if want and not subs:
        raise ValueError("crowd.dataset.substitute is set but no robot has 'substitute: true'")
    if ds.substitute == "all" and len(subs) != 1:
        raise ValueError("substitute: all hands every pedestrian in turn to one robot: give "
                         f"exactly one robot 'substitute: true' ({len(subs)} have it)")  # fmt: skip
    if len(subs) != want:
        raise ValueError(
            f"crowd.dataset.substitute names {want} pedestrian(s) but {len(subs)} robot(s) have "
            "'substitute'; give one substituting robot per pedestrian"
        )
    named = [robots[i].substitute for i in subs if robots[i].substitute is not True]
    if len(set(named)) != len(named):
        raise ValueError(f"two robots substitute the same pedestrian ({named})")
    allowed = ds.substitute if isinstance(ds.substitute, list) else (
        [ds.substitute] if isinstance(ds.substitute, int) else [])  # fmt: skip
    for i in subs:
        pid = robots[i].substitute
        if pid is not True and pid not in allowed:
            what = f"one of {allowed}" if allowed else "true (the pedestrians are drawn)"
            raise ValueError(
                f"robots[{i}].substitute {pid} is not in crowd.dataset.substitute; allowed: {what}"
            )
