"""`crowdsim walk` and `crowdsim envelope`: reports, user errors, limits written in place."""

from __future__ import annotations

import importlib.util
import json
import sys
from dataclasses import asdict, replace
from pathlib import Path

import pytest

from crowdsim.cli import main
from robot.envelope import (
    REGION_GRID,
    EnvelopeGrid,
    consistency_problems,
    measure,
    safe_box,
    safe_limits,
    safe_region,
    write_limits,
)
from robot.gait import WalkerParams
from robot.limits import PUBLISHED


def test_walk_reports_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "walk.json"
    assert main(["walk", "--speed", "0.3", "--duration", "1.6", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    for key in ("fell", "fall_time", "mean_speed", "speed_error", "heading_error",
                "pelvis_yaw_pp", "max_joint_speed_ratio"):  # fmt: skip
        assert key in text
    report = json.loads(out.read_text())["summary"]
    assert report["fell"] is False
    assert 0.0 < report["max_joint_speed_ratio"] < 1.0 and report["pelvis_yaw_pp"] >= 0.0
    assert report["real_time_factor"] > 0
    # Nothing the user had is overwritten.
    assert main(["walk", "--duration", "0.4", "--json", str(out)]) == 2
    assert main(["walk", "--duration", "-1"]) == 2
    assert main(["walk", "--model", str(tmp_path / "missing.xml")]) == 2


def _rows(safe: dict[tuple[float, float, float], bool]) -> list[dict]:
    return [
        {"v_sag": v, "dth": d, "v_lat": vl, "mode": "held", "trials": 1, "falls": int(not ok),
         "fall_fraction": float(not ok), "speed_error": 0.0}
        for (v, d, vl), ok in safe.items()
    ]  # fmt: skip


def test_safe_limits_take_the_largest_safe_box() -> None:
    grid = EnvelopeGrid(speeds=(-0.4, 0.0, 0.5, 1.0), turns=(0.0, 0.2, 0.4), laterals=(0.0, 0.3))
    safe = {
        (v, d, vl): not (v == 1.0 or d == 0.4 or (v == -0.4 and vl == 0.3))
        for v in grid.speeds
        for d in grid.turns
        for vl in grid.laterals
    }
    box = safe_box(_rows(safe), grid)
    assert box is not None
    assert (box.v_sag_max, box.dth_max) == (0.45, 0.18)  # 0.5 and 0.2 with the 0.9 margin
    assert (box.v_sag_min, box.v_lat_max) in {(-0.36, 0.0), (0.0, 0.27)}
    assert box.step_time == PUBLISHED.step_time and box.u_f_max == PUBLISHED.u_f_max
    # the limits: the box capped at the published bounds (or not), saying how it was measured
    lim = safe_limits(_rows(safe), grid)
    assert lim.v_sag_min == max(box.v_sag_min, PUBLISHED.v_sag_min)
    assert (lim.v_sag_max, lim.dth_max, lim.v_lat_max) == (0.45, 0.18, box.v_lat_max)
    assert lim.source.startswith("measured") and "capped" in lim.source
    wide = safe_limits(_rows({k: True for k in safe}), grid)  # every cell safe
    assert (wide.v_sag_min, wide.v_sag_max) == (PUBLISHED.v_sag_min, 0.9)  # -0.36 capped
    assert wide.dth_max == PUBLISHED.dth_max and wide.v_lat_max == 0.27
    raw = safe_limits(_rows({k: True for k in safe}), grid, cap=None)
    assert (raw.v_sag_min, raw.v_sag_max, raw.dth_max) == (-0.36, 0.9, 0.36)
    assert "capped" not in raw.source
    assert safe_limits(_rows({k: False for k in safe}), grid) is None


def test_consistency_of_the_other_fields() -> None:
    assert consistency_problems(PUBLISHED) == []
    # steady walking at 3 m/s needs a foot placement beyond u_f_max and the CoM far off the foot
    fast = consistency_problems(PUBLISHED.with_updates(v_sag_max=3.0))
    assert len(fast) == 2 and all("3.0 m/s" in p for p in fast)
    assert consistency_problems(PUBLISHED.with_updates(step_time=0.5))
    assert consistency_problems(PUBLISHED.with_updates(v_sag_min=0.1))  # no standing still
    with pytest.raises(ValueError, match="inconsistent"):
        write_limits(PUBLISHED.with_updates(v_sag_max=3.0), Path("never_written.py"))


def test_write_limits_replaces_only_the_measured_statement(tmp_path: Path) -> None:
    original = Path(__file__).parents[2] / "robot" / "limits.py"
    copy = tmp_path / "limits.py"
    copy.write_text(original.read_text())
    lim = PUBLISHED.with_updates(v_sag_max=0.8, dth_max=0.2, source="measured: " + "x " * 120)
    write_limits(lim, copy)
    write_limits(lim.with_updates(v_sag_max=0.7), copy)  # a second write replaces the first
    assert max(len(line) for line in copy.read_text().splitlines()) <= 100  # ruff's length
    spec = importlib.util.spec_from_file_location("limits_copy", copy)
    module = importlib.util.module_from_spec(spec)
    sys.modules["limits_copy"] = module  # dataclasses resolve annotations through it
    try:
        spec.loader.exec_module(module)
    finally:
        del sys.modules["limits_copy"]
    assert module.MEASURED.v_sag_max == 0.7 and module.MEASURED.dth_max == 0.2
    assert module.MEASURED.source == lim.source  # a long source survives its line breaks
    assert module.DEFAULT_LIMITS is module.REGION
    # Everything around the MEASURED statement is unchanged.
    before, after = original.read_text(), copy.read_text()
    head = before[: before.index("MEASURED: LocomotionLimits")]
    tail = before[before.index("DEFAULT_LIMITS: LocomotionLimits") :]
    assert after.startswith(head) and after.endswith(tail)


def test_envelope_separates_safe_from_fatal_commands(tmp_path: Path) -> None:
    grid = EnvelopeGrid(
        speeds=(0.3, 2.5), turns=(0.0,), laterals=(0.0,), modes=("stepped",), seeds=(0,),
        duration=2.4,
    )  # fmt: skip
    rows, trials = measure(grid)
    falls = {r["v_sag"]: r["falls"] for r in rows}
    assert falls == {0.3: 0, 2.5: 1}
    assert all(t["fall_reason"] for t in trials if t["fell"])
    out = tmp_path / "env.json"
    out.write_text(json.dumps({"grid": grid.__dict__, "rows": rows, "trials": trials}))
    plot = tmp_path / "env.png"
    assert main(["envelope", "--from-json", str(out), "--plot", str(plot)]) == 0
    assert plot.stat().st_size > 0
    assert main(["envelope", "--from-json", str(tmp_path / "nope.json")]) == 2


def test_envelope_trials_walk_with_the_walker_settings(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """EnvelopeGrid.walker (crowdsim envelope --walker NAME=VALUE): every trial walks with
    those WalkerParams settings, the --json file's grid keeps them and --from-json takes them
    (--walker over them); a bad setting is one line and exit 2."""
    grid = EnvelopeGrid(speeds=(0.6,), turns=(0.2,), laterals=(0.0,), modes=("stepped",),
                        seeds=(0,), duration=0.8)  # fmt: skip
    costed = replace(grid, walker={"stance_yaw_moment_cost": 0.1, "height_weight": 10.0})
    assert costed.walker == (("stance_yaw_moment_cost", 0.1), ("height_weight", 10.0))
    assert costed.params().height_weight == 10.0 and grid.params() == WalkerParams()
    plain, walked = measure(grid)[1][0], measure(costed)[1][0]
    assert plain["mean_speed"] != walked["mean_speed"]  # another controller walked it
    out = tmp_path / "env.json"
    out.write_text(json.dumps({"grid": asdict(costed), "rows": [], "trials": []}))
    assert main(["envelope", "--from-json", str(out)]) == 0
    assert "stance_yaw_moment_cost=0.1, height_weight=10.0" in capsys.readouterr().out
    assert main(["envelope", "--from-json", str(out), "--walker", "height_weight=3"]) == 0
    told = capsys.readouterr().out
    assert "height_weight=3.0" in told and "stance_yaw_moment_cost" not in told
    for bad in ("nope=1", "height_weight", "height_weight=-1", "height_weight=x"):
        assert main(["envelope", "--from-json", str(out), "--walker", bad]) == 2
    assert main(["walk", "--duration", "0.4", "--walker", "step_time=0.5"]) == 2
    with pytest.raises(ValueError, match="allowed: .*stance_yaw_moment_cost"):
        EnvelopeGrid(walker=(("nope", 1.0),))


def test_envelope_cli_prints_the_box_and_the_capped_limits(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    grid = EnvelopeGrid(speeds=(-0.4, 0.0, 0.5), turns=(0.0, 0.4), laterals=(0.0,), modes=("held",))
    rows = _rows({(v, d, 0.0): True for v in grid.speeds for d in grid.turns})
    out = tmp_path / "env.json"
    out.write_text(json.dumps({"grid": grid.__dict__, "rows": rows, "trials": []}))
    assert main(["envelope", "--from-json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "safe box: v_sag -0.360..+0.450 m/s, |dth| <= 0.3600" in text
    assert "safe limits: v_sag -0.100..+0.450 m/s, |dth| <= 0.2617" in text  # capped
    assert main(["envelope", "--from-json", str(out), "--uncapped"]) == 0
    assert "safe limits: v_sag -0.360..+0.450 m/s, |dth| <= 0.3600" in capsys.readouterr().out


def _region_rows(unsafe) -> list[dict]:  # noqa: ANN001
    grid = REGION_GRID
    return [
        {"v_sag": v, "dth": d, "v_lat": vl, "mode": "held", "trials": 1,
         "falls": int(unsafe(v, d, vl)), "fall_fraction": float(unsafe(v, d, vl))}
        for v in grid.speeds
        for d, vl in grid.pairs()
    ]  # fmt: skip


def test_safe_region_takes_each_speeds_largest_safe_turn(tmp_path: Path) -> None:
    def unsafe(v: float, d: float, vl: float) -> bool:
        return v >= 1.45 or (v >= 1.3 and d > 0.2) or (v >= 0.8 and d >= 0.4) or v + vl > 1.3

    region = safe_region(_region_rows(unsafe), REGION_GRID)
    assert region is not None and region.is_region
    assert (region.v_sag_min, region.v_sag_max) == (-0.1, 1.3)  # backward capped as before
    f, g = region.dth_bound, region.v_lat_bound
    # Every knot is a safe corner: the largest turn, then the largest lateral speed with it.
    for v, d, vl in zip(f.speeds, f.values, g.values, strict=True):
        assert not unsafe(v, d, vl)
    assert (f(0.3), g(0.3)) == (0.4, 0.3)
    assert (f(1.0), g(1.0)) == (0.2617, 0.3)
    assert (f(1.3), g(1.3)) == (0.0, 0.0)  # every corner with v_lat > 0 fell there
    assert region.contains(1.3, 0.0, 0.0) and not region.contains(1.3, 0.05, 0.0)
    assert not region.contains(1.35, 0.0, 0.0)
    assert consistency_problems(region) == []
    # Written into a copy of robot/limits.py (as REGION) and read back, it is the same.
    copy = tmp_path / "limits_copy.py"
    copy.write_text((Path(__file__).parents[2] / "robot" / "limits.py").read_text())
    write_limits(region, copy)
    spec = importlib.util.spec_from_file_location("limits_copy", copy)
    module = importlib.util.module_from_spec(spec)
    sys.modules["limits_copy"] = module
    try:
        spec.loader.exec_module(module)
    finally:
        del sys.modules["limits_copy"]
    assert module.REGION.as_dict() == region.as_dict()
    assert module.DEFAULT_LIMITS is module.REGION


def test_speed_bound_refuses_bad_knots() -> None:
    from robot.limits import SpeedBound

    with pytest.raises(ValueError, match="increase"):
        SpeedBound(speeds=(0.0, 0.0), values=(0.3, 0.2))
    with pytest.raises(ValueError, match=">= 0"):
        SpeedBound(speeds=(0.0, 1.0), values=(0.3, -0.1))
    with pytest.raises(ValueError, match="as many"):
        SpeedBound(speeds=(0.0, 1.0), values=(0.3,))


def test_changing_modes_change_every_step_inside_the_box_and_the_bound() -> None:
    """flipped alternates between the corner and its mirror as far as the change bound lets
    it; random walks the box within the bound; both start from the same steady walking."""
    import numpy as np

    from robot.envelope import BASELINE_STEPS, trial_commands

    flip = trial_commands(1.0, 0.2617, 0.075, "flipped", 4.0, (0.13, 0.13))[BASELINE_STEPS:]
    assert np.allclose(np.abs(np.diff(flip[:, 1])), 0.13)  # 0.2617 <-> 0.1317: the bound
    assert np.allclose(flip[:, 2], [0.075, -0.055] * 5)  # 0.075 - 0.13
    free = trial_commands(1.0, 0.2617, 0.075, "flipped", 4.0)[BASELINE_STEPS:]
    assert np.allclose(free[:, 1], [0.2617, -0.2617] * 5)  # no bound: a sign flip per step
    rand = trial_commands(0.6, 0.4, 0.3, "random", 8.0, (0.1, 0.05), seed=3)[BASELINE_STEPS:]
    assert np.all(np.abs(rand[:, 1]) <= 0.4) and np.all(np.abs(rand[:, 2]) <= 0.3)
    assert np.all(np.abs(np.diff(rand[1:, 1:], axis=0)) <= np.array([0.1, 0.05]) + 1e-12)
    assert len({round(x, 6) for x in rand[:, 1]}) >= 10  # it changes nearly every step
    again = trial_commands(0.6, 0.4, 0.3, "random", 8.0, (0.1, 0.05), seed=3)
    assert np.array_equal(again[BASELINE_STEPS:], rand)  # seeded
    with pytest.raises(ValueError, match="mode 'wobbly'"):
        trial_commands(0.6, 0.4, 0.3, "wobbly", 8.0)


def test_change_bounds_take_each_speeds_largest_rate_that_held(tmp_path: Path) -> None:
    """Per speed the largest candidate rate whose changing trials, and every smaller one's,
    held (0 where none did); written with the region into a copy of robot/limits.py and read
    back the same."""
    from dataclasses import replace

    from robot.envelope_changes import change_bounds, change_cells, with_change_bounds
    from robot.limits import REGION

    grid = replace(REGION_GRID, change_rates=(0.3, 0.13, 0.065))
    cells = change_cells(REGION, grid)
    assert {c[0] for c in cells} == set(REGION.dth_bound.speeds)  # every knot speed
    assert all((c[1], c[2]) == (REGION.dth_limit(c[0]), REGION.v_lat_limit(c[0])) for c in cells)

    def fell(v: float, rate: float) -> bool:
        return (v >= 0.6 and rate > 0.13) or (v >= 1.0 and rate > 0.065) or v >= 1.3

    changes = [{"v_sag": c[0], "rate": c[5], "mode": c[3], "fell": fell(c[0], c[5])}
               for c in cells]  # fmt: skip
    dth, lat = change_bounds(changes, grid)
    assert dth == lat and dth(0.3) == 0.3 and dth(0.6) == 0.13 and dth(1.15) == 0.065
    assert dth(0.45) == 0.13 and dth(0.31) == 0.13  # between: the smaller neighbour
    assert dth(1.3) == 0.0  # no candidate held there: the region stops below
    assert with_change_bounds(REGION, changes, grid).v_sag_max == 1.15
    region = with_change_bounds(REGION, changes, grid)
    assert region.dth_change_limit(0.8) == pytest.approx(0.13)
    copy = tmp_path / "limits_copy.py"
    copy.write_text((Path(__file__).parents[2] / "robot" / "limits.py").read_text())
    write_limits(region, copy)
    spec = importlib.util.spec_from_file_location("limits_copy2", copy)
    module = importlib.util.module_from_spec(spec)
    sys.modules["limits_copy2"] = module
    try:
        spec.loader.exec_module(module)
    finally:
        del sys.modules["limits_copy2"]
    assert module.REGION.as_dict() == region.as_dict()


def test_a_speed_whose_changing_trials_all_fell_takes_its_next_smaller_corner() -> None:
    """Where the changing trials fell under every candidate rate at a speed's corner, that
    speed keeps a smaller safe corner of the held and stepped trials (measured there in turn)
    instead of leaving the region."""
    from dataclasses import replace

    from robot.envelope import safe_region
    from robot.envelope_changes import change_cells, shrink_corners, with_change_bounds

    corners = ((0.0, 0.0), (0.065, 0.075), (0.13, 0.3))
    grid = replace(REGION_GRID, speeds=(0.0, 0.3), corners=corners, change_rates=(0.13, 0.03))
    rows = [{"v_sag": v, "dth": d, "v_lat": vl, "falls": 0} for v in grid.speeds
            for d, vl in corners]  # fmt: skip
    held = safe_region(rows, grid, cap=None)
    assert (held.dth_limit(0.3), held.v_lat_limit(0.3)) == (0.13, 0.3)

    def trials(limits, fell):  # noqa: ANN001, ANN202
        return [{"v_sag": c[0], "dth": c[1], "v_lat": c[2], "rate": c[5], "mode": c[3],
                 "fell": fell(c)} for c in change_cells(limits, grid)]  # fmt: skip

    changes = trials(held, lambda c: c[0] == 0.3)  # every rate fell at 0.3's corner
    assert with_change_bounds(held, changes, grid).v_sag_max == 0.0
    shrunk = shrink_corners(held, changes, rows, grid)
    assert (shrunk.dth_limit(0.3), shrunk.v_lat_limit(0.3)) == (0.065, 0.075)
    todo = change_cells(shrunk, grid, changes)
    assert todo and {c[0] for c in todo} == {0.3}  # only the new corner is walked
    changes += [t for t in trials(shrunk, lambda c: c[5] > 0.03) if t["v_sag"] == 0.3]
    assert shrink_corners(shrunk, changes, rows, grid) == shrunk  # 0.03 held: it stays
    region = with_change_bounds(shrunk, changes, grid)
    assert region.v_sag_max == 0.3 and region.dth_change_limit(0.3) == 0.03
