"""Trajectories do not depend on which kernels numba compiled (and cached) first.

Each case runs in a fresh process with its own empty numba cache (NUMBA_CACHE_DIR): a
social-force world compiled first, and the same world after an ORCA world has compiled and
cached the shared grid kernels. With fastmath's value-changing flags (contract, reassoc, afn,
arcp) on the social-force kernel these two gave different positions at N = 100 after 200
substeps (the throughput benchmark's room), since what LLVM inlined and vectorised differed
with the cache's contents.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = """
import hashlib, sys
import numpy as np

def digest(model, steps):
    from benchmarks.crowd_throughput import project_runner

    substep, _ = project_runner(100, model, 0.05, 40.0)  # the throughput benchmark's room
    for _ in range(steps):
        substep()
    crowd = substep.func.__self__.crowd
    state = np.concatenate([crowd.position, crowd.velocity])
    return hashlib.sha256(np.ascontiguousarray(state).tobytes()).hexdigest()

for model, steps in [tuple(arg.split(":")) for arg in sys.argv[1:]]:
    out = digest(model, int(steps))
print(out)
"""


def _digest(cache: Path, *runs: str) -> str:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
    done = subprocess.run([sys.executable, "-c", SCRIPT, *runs], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=600, check=True)  # fmt: skip
    return done.stdout.strip()


def test_social_force_bits_do_not_depend_on_what_was_compiled_first(tmp_path) -> None:
    fresh = _digest(tmp_path / "a", "social_force:200")
    after_orca = _digest(tmp_path / "b", "orca:1")  # caches the grid kernels ORCA's way
    assert len(after_orca) == 64
    assert _digest(tmp_path / "b", "social_force:200") == fresh
