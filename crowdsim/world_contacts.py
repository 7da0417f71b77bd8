"""What touched what during one env step of the crowd world (``World.contacts``)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class StepContacts:
    """Contacts during one env step (unique pairs over its substeps)."""

    robot_ped: set[tuple[int, int]] = field(default_factory=set)  # (robot index, ped id)
    robot_wall: set[int] = field(default_factory=set)  # robot indices touching a wall
    min_clearance: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (m,) m, surfaces
    wall_corrections: int = 0  # discs put back behind a wall the solver let them cross
    # per substep, as arrays (sets are built on first use: the hot path stays in numpy)
    _pair_chunks: list[np.ndarray] = field(default_factory=list)
    _wall_chunks: list[np.ndarray] = field(default_factory=list)

    @property
    def ped_ped(self) -> set[tuple[int, int]]:
        """Pedestrian id pairs (smaller id first) that touched."""
        if not self._pair_chunks:
            return set()
        # the set drops the repeats (np.unique(axis=0) found the same pairs, 10x slower)
        return set(map(tuple, np.concatenate(self._pair_chunks).tolist()))

    @property
    def ped_wall(self) -> set[int]:
        """Pedestrian ids that touched a wall or polygon."""
        if not self._wall_chunks:
            return set()
        return set(np.concatenate(self._wall_chunks).tolist())

    def as_dict(self) -> dict:
        return {
            "ped_ped_contacts": len(self.ped_ped),
            "ped_wall_contacts": len(self.ped_wall),
            "robot_ped_contacts": sorted(self.robot_ped),
            "robot_wall_contacts": sorted(self.robot_wall),
            "wall_corrections": self.wall_corrections,
        }
