"""`crowdsim sweep` argument errors: one line, exit code 2, nothing written."""

from __future__ import annotations

import pytest

from crowdsim.cli import main
from crowdsim.scenario import builtin_scenario_path


@pytest.mark.parametrize(
    ("extra", "expect"),
    [
        (["--seeds", "5:1"], "--seeds '5:1': range '5:1' is empty"),
        (["--seeds", "x"], "--seeds 'x': cannot read 'x'"),
        (["--set", "duration"], "--set 'duration': expected key.path=value"),
        (["--set", "durration=3"], "durration: unknown key"),
        (["--set", "duration=-2"], "duration: got -2"),
        (["--workers", "0"], "--workers 0"),
        (["--ray-runtime-env", "{nope"], "--ray-runtime-env: not JSON"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(tmp_path, capsys, extra, expect) -> None:
    out = tmp_path / "out"
    code = main(["sweep", str(builtin_scenario_path("demo")), "--out", str(out), *extra])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and err.startswith("crowdsim sweep: error: "), err
    assert expect in err
    assert not out.exists()
