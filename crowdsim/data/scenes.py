"""The ETH/UCY scene registry as typed constants (Social-GAN split conventions)."""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

from crowdsim.errors import UserError


class Recording(str, Enum):
    """One recorded file of the ETH/UCY collection (file stem in all_data/)."""

    BIWI_ETH = "biwi_eth"
    BIWI_HOTEL = "biwi_hotel"
    STUDENTS001 = "students001"
    STUDENTS003 = "students003"
    CROWDS_ZARA01 = "crowds_zara01"
    CROWDS_ZARA02 = "crowds_zara02"
    CROWDS_ZARA03 = "crowds_zara03"
    UNI_EXAMPLES = "uni_examples"


RECORDINGS: tuple[Recording, ...] = tuple(Recording)


@dataclass(frozen=True)
class Scene:
    """A scene of the leave-one-out benchmark (or a training-only crowd)."""

    name: str
    recordings: tuple[Recording, ...]
    held_out: bool  # True for the five test scenes; False for training-only crowds
    citation: str


_ETH = "Pellegrini et al. 2009"
_UCY = "Lerner et al. 2007"

SCENES: dict[str, Scene] = {
    s.name: s
    for s in (
        Scene("eth", (Recording.BIWI_ETH,), True, _ETH),
        Scene("hotel", (Recording.BIWI_HOTEL,), True, _ETH),
        Scene("univ", (Recording.STUDENTS001, Recording.STUDENTS003), True, _UCY),
        Scene("zara1", (Recording.CROWDS_ZARA01,), True, _UCY),
        Scene("zara2", (Recording.CROWDS_ZARA02,), True, _UCY),
        Scene("crowds_zara03", (Recording.CROWDS_ZARA03,), False, _UCY),
        Scene("uni_examples", (Recording.UNI_EXAMPLES,), False, _UCY),
    )
}

HELD_OUT_SCENES: tuple[str, ...] = tuple(n for n, s in SCENES.items() if s.held_out)


def scene_by_name(name: str) -> Scene:
    """Look a scene up by name, with a one-line error listing what is allowed."""
    try:
        return SCENES[name.lower()]
    except KeyError:
        allowed = ", ".join(SCENES)
        raise UserError(f"unknown scene {name!r}; allowed: {allowed}") from None
