"""The speeding-up trials of the envelope (robot/envelope_ramps.py): commands, cells, the scale
rule (synthetic records; the MuJoCo trials themselves run in `crowdsim envelope`)."""

from __future__ import annotations

import numpy as np
import pytest

from robot.envelope import BASELINE_STEPS
from robot.envelope_ramps import (
    RAMP_HOLD,
    ramp_cells,
    ramp_commands_from,
    ramp_scales,
    scaled_region,
    with_ramp_bounds,
)
from robot.limits import MEASURED, REGION


@pytest.mark.parametrize(("v0", "v1", "sign"), [(0.3, 1.0, 1.0), (0.0, 1.15, -1.0)])
def test_a_ramp_holds_the_slow_corner_then_speeds_up_inside_the_region(
    v0: float, v1: float, sign: float
) -> None:
    c = ramp_commands_from(REGION, v0, v1, 0.9, sign)
    region = scaled_region(REGION, v0, 0.9)
    corner = (sign * 0.9 * REGION.dth_limit(v0), sign * REGION.v_lat_limit(v0))
    at_v0 = np.flatnonzero(np.isclose(c[:, 0], v0))
    assert len(at_v0) >= RAMP_HOLD and np.allclose(c[at_v0[-1], 1:], corner)
    assert np.all(np.abs(np.diff(c[BASELINE_STEPS:, 0])) <= 0.2 + 1e-12)
    after = c[at_v0[-1] :]
    assert all(region.contains(*row) for row in after)
    for a, b in zip(after[:-1], after[1:], strict=True):  # the change bounds at both speeds
        r = min(region.dth_change_limit(a[0]), region.dth_change_limit(b[0]))
        assert abs(b[1] - a[1]) <= r + 1e-12
    assert np.allclose(c[-1], (v1, sign * REGION.dth_limit(v1), sign * REGION.v_lat_limit(v1)))
    assert np.sign(c[-1, 1]) == sign  # it keeps turning the same way (harder than unwinding)


def test_cells_start_where_a_faster_speed_turns_less() -> None:
    cells = ramp_cells(REGION)
    for v0, v1, _scale, _seed in cells:
        assert v1 > v0 and REGION.dth_limit(v1) < REGION.dth_limit(v0)
    assert (0.3, 1.0, 1.0, 2) in cells and not any(c[0] == 1.15 for c in cells)
    assert ramp_cells(MEASURED) == []  # a box has no turn bound by speed


def test_the_scale_is_the_largest_that_held_with_every_smaller_one() -> None:
    def rec(v0: float, scale: float, fell: bool) -> dict:
        return {"v0": v0, "v1": 1.0, "scale": scale, "seed": 2, "fell": fell}

    ramps = [rec(0.3, 1.0, True), rec(0.3, 0.9, False), rec(0.3, 0.8, False),
             rec(0.6, 1.0, False), rec(0.6, 0.9, True), rec(0.6, 0.8, False),
             rec(0.8, 1.0, False), rec(0.8, 0.9, False),
             rec(0.0, 1.0, True), rec(0.0, 0.9, True)]  # fmt: skip
    assert ramp_scales(ramps) == {0.0: 0.0, 0.3: 0.9, 0.6: 0.8, 0.8: 1.0}
    region = with_ramp_bounds(REGION, ramps)
    assert region.dth_limit(0.3) == pytest.approx(0.9 * REGION.dth_limit(0.3))
    assert region.dth_limit(0.8) == REGION.dth_limit(0.8)
    assert with_ramp_bounds(REGION, []) is REGION
