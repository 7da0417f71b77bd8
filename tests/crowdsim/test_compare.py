"""`crowdsim compare`: one scenario, several planners, a table over seeds."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from crowdsim.cli import main
from crowdsim.commands.compare import parse_seeds, planner_override, summarise
from crowdsim.errors import UserError
from crowdsim.scenario import builtin_scenario_path


def test_parse_seeds() -> None:
    assert parse_seeds("0:3") == [0, 1, 2]
    assert parse_seeds("4") == [4] and parse_seeds("1,5") == [1, 5]
    with pytest.raises(UserError):
        parse_seeds("a:b")


def test_planner_override_names() -> None:
    assert planner_override("straight", 2) == [
        "robots.0.planner={name: straight}",
        "robots.1.planner={name: straight}",
    ]
    assert planner_override("zara1_nostl", 1) == [
        "robots.0.planner={name: cvae, checkpoint: zara1_nostl}"
    ]


def test_compare_two_baselines(tmp_path: Path, capsys) -> None:
    out = tmp_path / "cmp"
    args = ["compare", str(builtin_scenario_path("demo")), "--planner", "straight",
            "--planner", "social_force", "--seeds", "0:2", "--backend", "lip",
            "--duration", "1.6", "--out", str(out), "--quiet"]  # fmt: skip
    assert main(args) == 0
    table = capsys.readouterr().out
    assert "straight" in table and "social_force" in table and "success" in table
    data = json.loads((out / "compare.json").read_text())
    assert [s["planner"] for s in data["summaries"]] == ["straight", "social_force"]
    assert all(s["episodes"] == 2 for s in data["summaries"])
    assert len(data["episodes"]["straight"]) == 2
    assert (out / "compare.png").stat().st_size > 0
    md = (out / "compare.md").read_text()
    assert "| straight | 2 |" in md and "| social_force vs straight | success | 2 |" in md
    assert data["paired_tests"][0]["pairs"] == 2 and "exact McNemar p =" in table
    assert "| success | Wilson |" in table  # the intervals are printed, not only in compare.md
    assert main(args) == 2  # never overwritten without --force


def test_summary_counts() -> None:
    def robot(success, falls, rho_v, rho_h, hits):
        return {
            "success": success, "falls": falls, "min_distance": 1.0,
            "collisions": {"total": hits, "robot_hit_person": hits, "person_hit_robot": 0,
                           "events": [{"time": 1.0}] * hits},
            "fall_time": 5.0 if falls else None,
            "stl_robustness_velocity": rho_v, "stl_robustness_heading": rho_h,
            "personal_space_intrusions": {"intimate": {"time": 0.0}},
            "time_to_goal": 10.0 if success else None, "ade": None,
        }  # fmt: skip

    eps = [
        {"robots": {"digit_0": robot(True, 0, 0.1, 0.2, 0)}},
        {"robots": {"digit_0": robot(False, 1, -0.5, -1e-7, 2)}},
    ]
    s = summarise(eps)
    assert s["success_rate"] == 0.5 and s["falls"] == 1 and s["collisions"] == 2
    assert s["falls_without_contact"] == 0  # that fall came after a contact
    eps.append({"robots": {"digit_0": robot(False, 1, -0.5, -0.5, 0)}})
    assert summarise(eps)["falls_without_contact"] == 1
    assert s["velocity_violation_rate"] == 0.5
    assert s["heading_violation_rate"] == 0.0  # a saturated bound (-1e-7) is no violation
    assert s["mean_time_to_goal"] == 10.0


def _robot(success: bool, reached: bool, at_fault: int) -> dict:
    return {"success": success, "reached_goal": reached, "falls": 0, "min_distance": 0.8,
            "collisions": {"total": at_fault, "robot_hit_person": at_fault,
                           "person_hit_robot": 0, "at_fault": at_fault, "events": []},
            "fall_time": None, "stl_robustness_velocity": 0.1, "stl_robustness_heading": 0.1,
            "personal_space_intrusions": {"intimate": {"time": 0.0}},
            "time_to_goal": 9.0 if reached else None, "ade": None}  # fmt: skip


def test_intervals_and_paired_test_hold_at_few_seeds() -> None:
    """0 of 3 successes keep an upper bound, counts never go below 0, and the paired test
    counts only the discordant seeds (against scipy's binomial test)."""
    from scipy import stats

    from crowdsim.commands.compare import compare_markdown, paired_tests

    a = [{"robots": {"digit_0": _robot(False, False, c)}} for c in (0, 0, 3)]
    s = summarise(a)["intervals"]
    assert s["success_rate"]["low"] == 0.0 and s["success_rate"]["high"] == pytest.approx(
        stats.binomtest(0, 3).proportion_ci(method="wilson").high
    )
    assert s["at_fault_per_episode"]["method"] == "poisson"
    assert 0 < s["at_fault_per_episode"]["low"] < 1.0 < s["at_fault_per_episode"]["high"]
    assert s["mean_time_to_goal"]["n"] == 0 and s["mean_time_to_goal"]["estimate"] is None
    outcomes = [(True, True, 0)] * 6 + [(False, False, 1)] * 2 + [(False, True, 0)]
    ref = [{"robots": {"digit_0": _robot(False, False, 1)}} for _ in outcomes]
    other = [{"robots": {"digit_0": _robot(*o)}} for o in outcomes]
    tests = paired_tests({"ref": ref, "mine": other})
    by = {t["outcome"]: t for t in tests}
    assert (by["success"]["only_reference"], by["success"]["only_planner"]) == (0, 6)
    assert by["success"]["p_value"] == pytest.approx(stats.binomtest(0, 6).pvalue)
    assert by["reached goal"]["only_planner"] == 7
    assert by["no contact at fault"]["p_value"] == pytest.approx(stats.binomtest(7, 7).pvalue)
    summaries = [{"planner": "ref", **summarise(ref)}, {"planner": "mine", **summarise(other)}]
    text = compare_markdown(summaries, tests)
    assert "| mine vs ref | success | 9 | 0 | 6 | 0.0312 |" in text
    assert "| success | Wilson |" in text
