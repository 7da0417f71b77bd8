"""A kernel that calls a kernel of another module is recompiled when only that module changes."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from robot.numba_cache import STAMP_NAME, drop_stale_caches

INIT = """
from pathlib import Path
from robot.numba_cache import drop_stale_caches
drop_stale_caches(Path(__file__).parent)
"""
CALLER = """
from numba import njit
from kernelpkg.callee import offset

@njit(cache=True)
def shifted(x):
    return offset(x)
"""
CALLEE = """
from numba import njit

@njit(cache=True)
def offset(x):
    return x + {}
"""


def _call(root: Path, cache_dir: Path | None) -> str:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(root), *sys.path]))
    env.pop("NUMBA_CACHE_DIR", None)
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = str(cache_dir)
    out = subprocess.run(
        [sys.executable, "-c", "from kernelpkg.caller import shifted; print(shifted(1))"],
        env=env, capture_output=True, text=True, check=True, timeout=120,
    )  # fmt: skip
    return out.stdout.strip()


@pytest.mark.parametrize("where", ["tree", "NUMBA_CACHE_DIR"])
def test_a_changed_callee_module_reaches_its_cached_caller(tmp_path: Path, where: str) -> None:
    cache_dir = None if where == "tree" else tmp_path / "numba-cache"
    pkg = tmp_path / "kernelpkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text(textwrap.dedent(INIT))
    (pkg / "caller.py").write_text(textwrap.dedent(CALLER))
    (pkg / "callee.py").write_text(textwrap.dedent(CALLEE.format(1)))
    assert _call(tmp_path, cache_dir) == "2"
    # NUMBA_CACHE_DIR holds the package's mirrored tree and the stamps' folders beside it
    cached = (pkg / "__pycache__") if cache_dir is None else cache_dir
    assert any(p.suffix == ".nbi" for p in cached.rglob("*"))
    (pkg / "callee.py").write_text(textwrap.dedent(CALLEE.format(10)))
    assert _call(tmp_path, cache_dir) == "11"  # numba alone would load the caller's stale code: 2


def test_unchanged_sources_keep_the_caches(tmp_path: Path) -> None:
    (tmp_path / "k.py").write_text("x = 1\n")
    cache = tmp_path / "__pycache__"
    cache.mkdir()
    assert drop_stale_caches(tmp_path) == 0
    (cache / "k.f-1.py311.nbi").write_bytes(b"")
    assert drop_stale_caches(tmp_path) == 0  # stamp matches: numba's cache stays
    assert (cache / STAMP_NAME).is_file()
    assert drop_stale_caches(tmp_path, extra=("pymunk 99",)) == 1  # a new library version
