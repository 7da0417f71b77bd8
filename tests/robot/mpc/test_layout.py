"""QP layouts (robot/mpc/layout.py): every variable and row once, the dual shift."""

from __future__ import annotations

import numpy as np
import pytest

from robot.mpc.layout import CondensedLayout, SparseLayout


@pytest.mark.parametrize("layout", [SparseLayout(5, 2), CondensedLayout(5, 2), SparseLayout(3, 0)])
def test_rows_and_variables_are_a_partition(layout) -> None:
    rows = np.concatenate([r.ravel() for r in layout.row_blocks()])
    np.testing.assert_array_equal(np.sort(rows), np.arange(layout.n_rows))
    names = ["input_vars", "slack_vars"] + (["state_vars"] if hasattr(layout, "state_vars") else [])
    cols = np.concatenate([getattr(layout, n).ravel() for n in names])
    np.testing.assert_array_equal(np.sort(cols), np.arange(layout.n_vars))


def test_duals_shift_by_one_stage_and_the_last_stage_keeps_its_own() -> None:
    lay = CondensedLayout(4, 1)
    shift = lay.shifted_rows()
    cbf = lay.cbf_rows[:, 0]
    np.testing.assert_array_equal(shift[cbf], np.r_[cbf[1:], cbf[-1]])
    inputs = lay.input_rows
    np.testing.assert_array_equal(shift[inputs[0]], inputs[1])
    np.testing.assert_array_equal(shift[inputs[-1]], inputs[-1])
