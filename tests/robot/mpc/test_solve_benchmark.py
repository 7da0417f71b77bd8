"""benchmarks/mpc_solve.py on a tiny scene set: the JSON's keys, IPOPT on the program each plan
answers, and --basins' re-solves.  Slow (about 2.5 min at load 10: two CasADi builds of the
REGION program and the kernels' compilation): ``python -m pytest -m slow``; CI runs the
planner's own tests, the benchmark's figures are checked where docs/mpc.md reports them."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from benchmarks.mpc_solve import main

pytest.importorskip("casadi")


@pytest.mark.slow
def test_a_tiny_run_writes_the_like_with_like_figures_and_the_basins(tmp_path: Path) -> None:
    out = tmp_path / "solve.json"
    argv = ["--scenes", "1", "--steps", "3", "--loops", "sqp", "--qp-solvers", "daqp",
            "--basins", "2", "--json", str(out)]  # fmt: skip
    assert main(argv) == 0
    row = json.loads(out.read_text())["rows"][0]
    assert row["qp_solver"] == "daqp" and row["loop"] == "sqp"
    for key in ("cost_gap", "cost_gap_first_program", "replanned",
                "feasible_first_plan_violations"):  # fmt: skip
        assert key in row
    assert row["cost_gap_first_program"] >= row["cost_gap"] - 1e-9 or row["replanned"] == 0
    assert len(row["basins"]) == 2
    for b in row["basins"]:
        # re-solved from its own plan, the SQP does no worse than the plan it had
        assert b["sqp_from_its_plan"] <= b["sqp_cost"] + 1e-6 * max(1.0, abs(b["sqp_cost"]))
    assert main(argv) == 2  # the JSON is not overwritten
