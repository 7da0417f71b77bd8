from __future__ import annotations

import math

import pytest
from scipy import stats

from crowdsim.sweep.summary import mean_ci, render_summary, summarize


def test_mean_ci_matches_student_t() -> None:
    values = [0.3, 1.1, 0.7, 2.0, 0.9]
    mean, low, high = mean_ci(values)
    ref = stats.t.interval(0.95, len(values) - 1, loc=stats.tmean(values), scale=stats.sem(values))
    assert mean == pytest.approx(sum(values) / 5)
    assert (low, high) == pytest.approx(ref)
    m1, lo1, hi1 = mean_ci([4.0])
    assert m1 == 4.0 and math.isnan(lo1) and math.isnan(hi1)
    assert mean_ci([2.0, 2.0, 2.0]) == (2.0, 2.0, 2.0)


def _rows() -> list[dict]:
    rows = []
    for seed in range(4):
        rows.append({"task_id": f"a{seed}", "scenario": "cross", "overrides": "k=1",
                     "backend": "lip", "seed": seed, "status": "ok", "set.k": "1", "set.d": "4",
                     "digit_0.success": seed % 2 == 0, "digit_0.min_distance": 0.5 + seed,
                     "digit_0.time_to_goal": None if seed == 0 else 5.0})  # fmt: skip
    rows.append({"task_id": "a9", "scenario": "cross", "overrides": "k=1", "backend": "lip",
                 "seed": 9, "status": "failed", "error": "ValueError: boom | bad", "set.k": "1",
                 "set.d": "4"})  # fmt: skip
    rows.append({"task_id": "b0", "scenario": "corr", "overrides": "", "backend": "lip",
                 "seed": 0, "status": "ok", "digit_0.success": True, "set.k": "2",
                 "set.d": "4"})  # fmt: skip
    return rows


def test_summarize_groups_and_excludes_failed() -> None:
    groups = summarize(_rows())
    assert [(g.scenario, g.episodes, g.failed) for g in groups] == [("cross", 5, 1), ("corr", 1, 0)]
    by = {s.name: s for s in groups[0].stats}
    assert by["digit_0.success"].n == 4 and by["digit_0.success"].mean == 0.5
    assert by["digit_0.time_to_goal"].n == 3  # missing values are not zeros
    assert by["digit_0.min_distance"].mean == pytest.approx(2.0)
    assert "seed" not in by


def test_render_lists_failures_with_errors() -> None:
    text = render_summary(_rows(), title="T")
    assert text.startswith("# T")
    assert "6 episodes, 5 ok, 1 failed, 2 groups." in text
    assert "ValueError: boom \\| bad" in text  # the table cell is escaped, not dropped
    assert "| cross \\| k=1 | 5 | 1 |" in text  # only what varies labels a group
    assert "| corr \\| k=2 | 1 | 0 |" in text
    assert "Every episode: `backend=lip`; `d=4`." in text
    lo, hi = mean_ci([0.5, 1.5, 2.5, 3.5])[1:]
    assert f"[{lo:.4g}, {hi:.4g}]" in text
