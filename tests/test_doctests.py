"""Every module's docstring examples stay true: the modules are collected, not listed.

Any module of robot/, crowdsim/ or planners/ whose source holds a ``>>>`` example is run with
doctest; a module with examples that doctest does not find (an example in a string) fails.
"""

from __future__ import annotations

import doctest
import importlib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# examples that need an optional dependency
NEEDS = {"robot.mpc.reference": "casadi", "robot.mpc.qp_daqp": "daqp",
         "crowdsim.data.measure_geometry": "shapely"}
# known stale examples, each with its owner's issue: remove the entry with the fix
STALE: dict[str, str] = {}


def _modules_with_examples() -> list[str]:
    out = []
    for pkg in ("robot", "crowdsim", "planners"):
        for path in sorted((ROOT / pkg).rglob("*.py")):
            if ">>> " in path.read_text():
                parts = list(path.relative_to(ROOT).with_suffix("").parts)
                out.append(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    return out


def _param(name: str):  # noqa: ANN202
    marks = [pytest.mark.xfail(reason=STALE[name], strict=True)] if name in STALE else []
    return pytest.param(name, marks=marks, id=name)


@pytest.mark.parametrize("name", [_param(n) for n in _modules_with_examples()])
def test_docstring_examples(name: str, monkeypatch) -> None:
    if name in NEEDS:
        pytest.importorskip(NEEDS[name])
    monkeypatch.chdir(ROOT)  # examples that name repository files read them from the root
    module = importlib.import_module(name)
    found = sum(len(t.examples) for t in doctest.DocTestFinder().find(module))
    assert found > 0, f"{name}: its examples are not in a docstring doctest reads"
    assert doctest.testmod(module, optionflags=doctest.ELLIPSIS).failed == 0
