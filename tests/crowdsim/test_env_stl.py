"""The env's NumPy STL term equals planners.stl's closed-form robustness bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from crowdsim.env_stl import stl_margins, stl_violations
from planners.stl import LocomotionSpecs
from robot.limits import ENVELOPE_NAMES, envelope


def _paths(rng: np.random.Generator, trial: int) -> np.ndarray:
    m = int(rng.integers(1, 5))
    if trial % 3 == 0:  # walked paths with held waypoints (steps under MIN_STEP keep heading)
        p = np.cumsum(rng.normal(0.0, 0.25, (m, 8, 2)), axis=1)
        hold = rng.random((m, 8)) < 0.3
        for k in range(1, 8):
            p[:, k][hold[:, k]] = p[:, k - 1][hold[:, k]]
        return p
    scale = rng.choice([8.0, 1.0, 0.2, 0.01, 1e-3])  # +-8 m: the raw action space
    return rng.uniform(-scale, scale, (m, 8, 2))


@pytest.mark.parametrize("name", [None, *ENVELOPE_NAMES])  # boxes and the region's bounds
def test_margins_equal_planners_stl_bitwise(name) -> None:
    limits = envelope(name)
    specs = LocomotionSpecs(limits)
    rng = np.random.default_rng(0)
    for trial in range(600):
        paths = _paths(rng, trial)
        heading = rng.uniform(-np.pi, np.pi, paths.shape[0])
        want = specs.margins(torch.from_numpy(paths), torch.from_numpy(heading))
        vel, head = stl_margins(paths, heading, limits)
        np.testing.assert_array_equal(vel, want["velocity"].numpy())
        np.testing.assert_array_equal(head, want["heading"].numpy())


def test_violations_are_the_negative_parts() -> None:
    limits = envelope(None)
    slow = np.array([[[0.1 * k, 0.0] for k in range(1, 9)]])  # 0.25 m/s straight on
    back = -slow  # walking backwards at 0.25 m/s, turned round at once
    out = stl_violations(np.concatenate([slow, back]), np.zeros(2), limits)
    assert out[0].tolist() == [0.0, 0.0]
    assert out[1, 0] > 0.0 and out[1, 1] > 0.0  # below v_sag_min, and a turn of pi
