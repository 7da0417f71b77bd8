"""The social-force baseline planner."""

from __future__ import annotations

import numpy as np
import pytest

from crowdsim.errors import UserError
from planners.cvae import example_inputs
from planners.social_force_planner import SocialForcePlanner


def test_free_walk_heads_for_the_goal_at_preferred_speed() -> None:
    obs = example_inputs(1)
    obs["neighbour_mask"][:] = False
    path = SocialForcePlanner(speed=0.8).plan(obs, samples=3)
    assert path.shape == (1, 3, 8, 2)
    assert np.allclose(path[0, 0], path[0, 2])
    assert abs(path[0, 0, -1, 1]) < 0.1  # goal straight ahead (the start velocity may bend it)
    assert 0.8 * 3.2 * 0.6 < path[0, 0, -1, 0] <= 0.8 * 3.2 * 1.3 + 1e-6


def test_avoids_a_neighbour_on_the_way() -> None:
    obs = example_inputs(1)
    obs["neighbour_mask"][:] = False
    obs["neighbours"][0, 0] = np.column_stack([np.full(8, 1.2), np.full(8, 0.05)])
    obs["neighbour_mask"][0, 0] = True
    path = SocialForcePlanner(speed=0.8).plan(obs)[0, 0]
    d = np.linalg.norm(path - np.array([1.2, 0.05]), axis=1)
    assert d.min() > 0.55  # the discs (0.3 m robot, 0.25 m person) never overlap


def test_bad_parameters() -> None:
    with pytest.raises(UserError, match="unknown parameters"):
        SocialForcePlanner(nonsense=1.0)
    with pytest.raises(UserError, match="speed"):
        SocialForcePlanner(speed=-1.0)
