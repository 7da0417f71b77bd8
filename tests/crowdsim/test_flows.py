"""Synthetic flows: seeded, non-overlapping, inside their walls, goals inside the world."""

from __future__ import annotations

import numpy as np
import pytest

from crowdsim.errors import UserError
from crowdsim.flows import FLOW_NAMES, make_flow


@pytest.mark.parametrize("name", FLOW_NAMES)
def test_flow_is_seeded_and_valid(name) -> None:
    a = make_flow(name, 30, np.random.default_rng(3))
    b = make_flow(name, 30, np.random.default_rng(3))
    c = make_flow(name, 30, np.random.default_rng(4))
    np.testing.assert_array_equal(a.crowd.position, b.crowd.position)
    assert not np.array_equal(a.crowd.speed, c.crowd.speed)
    p, g = a.crowd.position, a.crowd.goal
    d = np.linalg.norm(p[:, None] - p[None], axis=-1) + np.eye(30) * 9
    assert d.min() >= 0.5
    xmin, ymin, xmax, ymax = a.bounds
    for pts in (p, g, a.robot_start, a.robot_goal):
        assert (pts[:, 0] > xmin).all() and (pts[:, 0] < xmax).all()
        assert (pts[:, 1] > ymin).all() and (pts[:, 1] < ymax).all()
    assert (a.obstacles.clearance(p) > 0.25).all()
    assert (np.linalg.norm(p - a.robot_start[0], axis=1) > 0.55).all()


def test_unknown_flow_and_overfull_region() -> None:
    with pytest.raises(UserError, match="unknown flow"):
        make_flow("spiral", 3, np.random.default_rng(0))
    with pytest.raises(UserError, match="cannot place"):
        from crowdsim.flows import Region, sample_in_regions

        sample_in_regions((Region(0, 0, 1, 1),), [20], np.random.default_rng(0))


def test_plot_command_writes_one_picture_per_flow(tmp_path) -> None:
    from crowdsim.flows import main

    assert main(["--plot", str(tmp_path), "-n", "6"]) == 0
    assert sorted(f.name for f in tmp_path.iterdir()) == [
        f"flow_{n}.png" for n in sorted(FLOW_NAMES)
    ]


def test_a_count_the_region_cannot_place_names_one_that_fits_quickly():
    import re

    with pytest.raises(UserError) as exc:
        make_flow("corridor", 5000, np.random.default_rng(0))  # used to take minutes
    fits = int(re.search(r"; (\d+) can", str(exc.value)).group(1))
    assert 0 < fits < 5000
    assert make_flow("corridor", fits, np.random.default_rng(0)).crowd.n == fits
