"""The environment's observation layout, spelled once: names, shapes, bounds and dtypes.

Every agent observes the planner's input (``crowdsim.data.windows.Windows.observation()`` of
one window) plus its own velocity. :data:`OBSERVATION_SPEC` builds both gymnasium spaces the
env offers: the Dict layout (the default, what planners take) and, with
``flatten_observation=True``, one float32 Box whose layout is the Dict's keys in
:attr:`ObservationSpec.names` order, each flattened in C order (``offsets`` gives the slices).

Every array has at least one dimension and is float32 (the mask holds 0.0 / 1.0), as the
RL libraries expect; planners read the mask as bool and the heading's single element.

Example:
    >>> spec = OBSERVATION_SPEC
    >>> spec.names
    ('ego_past', 'neighbours', 'neighbour_mask', 'goal', 'heading', 'velocity')
    >>> spec.flat_size, spec.offsets["goal"]
    (789, slice(784, 786, None))
    >>> obs = spec.zeros()
    >>> spec.flatten(obs).shape, spec.dict_space().contains(obs)
    ((789,), True)
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import gymnasium
import numpy as np

from crowdsim.data.windows import MAX_NEIGHBOURS, PAST_LEN


@dataclass(frozen=True)
class Field:
    """One observation entry."""

    name: str
    shape: tuple[int, ...]
    low: float
    high: float
    doc: str

    @property
    def size(self) -> int:
        return math.prod(self.shape)


class ObservationSpec:
    """An ordered set of :class:`Field` s and the spaces and flattening built from them."""

    def __init__(self, fields: tuple[Field, ...]) -> None:
        self.fields = fields
        self.names = tuple(f.name for f in fields)
        self.offsets: dict[str, slice] = {}
        start = 0
        for f in fields:
            self.offsets[f.name] = slice(start, start + f.size)
            start += f.size
        self.flat_size = start

    def dict_space(self) -> gymnasium.spaces.Dict:
        return gymnasium.spaces.Dict(
            {
                f.name: gymnasium.spaces.Box(f.low, f.high, f.shape, np.float32)
                for f in self.fields
            }
        )

    def flat_space(self) -> gymnasium.spaces.Box:
        low = np.concatenate([np.full(f.size, f.low, np.float32) for f in self.fields])
        high = np.concatenate([np.full(f.size, f.high, np.float32) for f in self.fields])
        return gymnasium.spaces.Box(low, high, (self.flat_size,), np.float32)

    def space(self, flatten: bool) -> gymnasium.spaces.Space:
        return self.flat_space() if flatten else self.dict_space()

    def zeros(self) -> dict[str, np.ndarray]:
        return {f.name: np.zeros(f.shape, np.float32) for f in self.fields}

    def flatten(self, obs: Mapping[str, np.ndarray]) -> np.ndarray:
        """One (flat_size,) float32 vector in :attr:`names` order."""
        return np.concatenate([np.asarray(obs[n], np.float32).ravel() for n in self.names])

    def unflatten(self, flat: np.ndarray) -> dict[str, np.ndarray]:
        flat = np.asarray(flat, np.float32)
        return {f.name: flat[self.offsets[f.name]].reshape(f.shape) for f in self.fields}

    def describe(self) -> str:
        """A table of the layout (docs/rl.md prints it)."""
        rows = [f"{'name':<16}{'shape':<12}{'flat slice':<14}meaning"]
        for f in self.fields:
            s = self.offsets[f.name]
            rows.append(f"{f.name:<16}{str(f.shape):<12}{f'{s.start}:{s.stop}':<14}{f.doc}")
        return "\n".join(rows)


_INF = float("inf")

OBSERVATION_SPEC = ObservationSpec(
    (
        Field("ego_past", (PAST_LEN, 2), -_INF, _INF,
              "own positions t-7..t, m, relative to the agent now (last row 0)"),
        Field("neighbours", (MAX_NEIGHBOURS, PAST_LEN, 2), -_INF, _INF,
              "the 32 closest others within 4 m, positions t-7..t relative to the agent"),
        Field("neighbour_mask", (MAX_NEIGHBOURS, PAST_LEN), 0.0, 1.0,
              "1 where that neighbour frame was observed"),
        Field("goal", (2,), -_INF, _INF, "goal relative to the agent, m"),
        Field("heading", (1,), -math.pi, math.pi, "heading now, rad"),
        Field("velocity", (2,), -_INF, _INF, "own velocity, m/s, world axes"),
    )
)  # fmt: skip

# What the planners take (crowdsim.data.windows.Windows.observation()): all but the velocity.
PLANNER_KEYS: tuple[str, ...] = OBSERVATION_SPEC.names[:5]
