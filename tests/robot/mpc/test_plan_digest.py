"""The step planner's plans are pinned: a change of robot/mpc's behaviour changes the digest
here, and its commit updates PLAN_DIGEST deliberately (saying old -> new in its message).

The pin is ``python -m benchmarks.mpc_plan_digest``'s digest: sha256 over every closed-loop
plan of the MPC benchmark's seeded scene set (12 scenes x 25 steps) in its four loops (sqp,
binding restarts, rti, the sparse QP form). A refactoring leaves it as it is. About 2 s of
CPU once the kernels are compiled (the other MPC tests compile them too).

The digest also depends on the platform (numpy's SIMD kernels, library versions: see
benchmarks/mpc_plan_digest.py), so it is checked where it was recorded, the platform
PLAN_PLATFORM names; elsewhere the test is skipped and says this platform's digest. On a new
machine, record main's digest and key (both printed by the command) before changing code.
"""

from __future__ import annotations

import pytest

from benchmarks.mpc_plan_digest import plan_digest, platform_key

PLAN_DIGEST = "8bc45abf2b630c45"  # python -m benchmarks.mpc_plan_digest
PLAN_PLATFORM = "798e2528f6a1d687"  # its "platform key" line, where PLAN_DIGEST was recorded


def test_plans_of_the_benchmark_scene_set_are_pinned() -> None:
    digest, per_loop = plan_digest()
    loops = ", ".join(f"{name} {hexd[:16]}" for name, (hexd, _) in per_loop.items())
    here = platform_key()
    if here != PLAN_PLATFORM:
        pytest.skip(f"PLAN_DIGEST was recorded on platform {PLAN_PLATFORM}; this is {here}, "
                    f"where the plans' digest is {digest} ({loops})")  # fmt: skip
    assert digest == PLAN_DIGEST, (
        f"the MPC's plans changed: digest {digest} ({loops}), pinned {PLAN_DIGEST}. A "
        "refactoring must not change them; a behaviour change updates PLAN_DIGEST in "
        "tests/robot/mpc/test_plan_digest.py in its own commit, old -> new in the message"
    )


def test_platform_key_is_stable_and_short() -> None:
    key = platform_key()
    assert key == platform_key() and len(key) == 16 and int(key, 16) >= 0
