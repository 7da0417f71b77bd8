"""`crowdsim stats compare.json`: the intervals and paired tests of a finished compare."""

from __future__ import annotations

import json
from pathlib import Path

from scipy import stats

from crowdsim.cli import main


def _robot(success: bool, falls: int) -> dict:
    return {"success": success, "reached_goal": success, "falls": falls, "min_distance": 0.8,
            "collisions": {"total": 0, "robot_hit_person": 0, "person_hit_robot": 0,
                           "events": []},
            "fall_time": 3.0 if falls else None, "stl_robustness_velocity": 0.1,
            "stl_robustness_heading": 0.1, "personal_space_intrusions": {"intimate": {"time": 0.0}},
            "time_to_goal": 9.0 if success else None, "ade": None}  # fmt: skip


def test_stats_recomputes_fisher_and_mcnemar(tmp_path: Path, capsys) -> None:
    # falls: 6 of 20 with A, 10 of 20 with B, B falls on every seed A falls on
    a = [{"robots": {"digit_0": _robot(i >= 6, int(i < 6))}} for i in range(20)]
    b = [{"robots": {"digit_0": _robot(i >= 10, int(i < 10))}} for i in range(20)]
    path = tmp_path / "compare.json"
    path.write_text(json.dumps({"episodes": {"A": a, "B": b}}))
    assert main(["stats", str(path)]) == 0
    out = capsys.readouterr().out
    fisher = stats.fisher_exact([[14, 6], [10, 10]]).pvalue
    mcnemar = stats.binomtest(0, 4).pvalue
    assert f"| B vs A | no fall | 20 | 4 | 0 | {mcnemar:.3g} | 14 vs 10 | {fisher:.3g} |" in out
    assert "| falls | Wilson | 30% [" in out
    assert main(["stats", str(path), "--reference", "B"]) == 0
    assert "| A vs B | no fall | 20 | 0 | 4 |" in capsys.readouterr().out


def test_stats_bad_input_is_one_line(tmp_path: Path, capsys) -> None:
    bad = tmp_path / "x.json"
    bad.write_text('{"summaries": []}')
    assert main(["stats", str(bad)]) == 2
    assert "not a compare.json" in capsys.readouterr().err
    assert main(["stats", str(tmp_path / "missing.json")]) == 2
    good = tmp_path / "c.json"
    good.write_text(json.dumps({"episodes": {"A": [{"robots": {"d": _robot(True, 0)}}]}}))
    assert main(["stats", str(good), "--reference", "Z"]) == 2
    assert "--reference 'Z'" in capsys.readouterr().err
