"""The step planner's plans are pinned: a change of robot/mpc's behaviour changes the digest
here, and its commit updates PLAN_DIGEST deliberately (saying old -> new in its message).

The pin is ``python -m benchmarks.mpc_plan_digest``'s digest: sha256 over every closed-loop
plan of the MPC benchmark's seeded scene set (12 scenes x 25 steps) in its four loops (sqp,
binding restarts, rti, the sparse QP form). A refactoring leaves it as it is. About 2 s of
CPU once the kernels are compiled (the other MPC tests compile them too).
"""

from __future__ import annotations

from benchmarks.mpc_plan_digest import plan_digest

PLAN_DIGEST = "8bc45abf2b630c45"  # python -m benchmarks.mpc_plan_digest


def test_plans_of_the_benchmark_scene_set_are_pinned() -> None:
    digest, per_loop = plan_digest()
    loops = ", ".join(f"{name} {hexd[:16]}" for name, (hexd, _) in per_loop.items())
    assert digest == PLAN_DIGEST, (
        f"the MPC's plans changed: digest {digest} ({loops}), pinned {PLAN_DIGEST}. A "
        "refactoring must not change them; a behaviour change updates PLAN_DIGEST in "
        "tests/robot/mpc/test_plan_digest.py in its own commit, old -> new in the message"
    )
