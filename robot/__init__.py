"""Digit: locomotion envelope, reduced-order planning, low-level control, MuJoCo simulation."""

from pathlib import Path

from robot.numba_cache import drop_stale_caches

# before any kernel loads: numba's caches do not see changes to the kernels they inline
drop_stale_caches(Path(__file__).parent)
