"""A fingerprint of the step planner's plans: sha256 over every closed-loop plan.

Runs the closed-loop scene set of benchmarks/mpc_solve.py (same seeded scenes, same straight
path, same LIP step map between solves; no IPOPT) for each of its loops and hashes, for every
plan, its inputs, states, status, iteration counts, cost, slack and min h (float64 bytes).  A
refactoring of robot/mpc that should change nothing must leave the digest as it was: record
it before, check it after every commit.

    python -m benchmarks.mpc_plan_digest [--scenes 12] [--steps 25] [--seed 0]
                                         [--envelope default|published] [--loops sqp,...]

Run it with ``-m`` from the repository root: ``python benchmarks/mpc_plan_digest.py`` would put
benchmarks/ first on the path and import the installed ``robot`` package, not this tree's.

Prints one line per loop (its digest and status counts) and the digest of all of them.
tests/robot/mpc/test_plan_digest.py pins the digest (in CI): a behaviour change of the
planner updates the pin there in its own commit.

The digest is a property of the code *and* the platform: numpy's SIMD kernels (its
transcendental functions differ in the last bit between AVX2 and AVX-512 builds of the same
version) and the libraries' versions change rounding, and the closed loop amplifies one ulp
into a different plan within a few steps (a 1e-15 relative shift of the people moves some
plans by metres). So the pin carries :func:`platform_key`, and the test checks it only on
the platform it was recorded on (CI runs on the session's own machine).
"""

from __future__ import annotations

import argparse
import hashlib
import importlib.metadata
import os
import platform

import numpy as np

from benchmarks.mpc_solve import LOOPS, scene, straight_path
from robot.limits import DEFAULT_LIMITS, ENVELOPE_NAMES, LocomotionLimits, envelope
from robot.mpc import MpcConfig, MpcResult, StepPlanner, apply_first_step


def plan_bytes(res: MpcResult) -> bytes:
    """The bytes of one plan that the digest covers (everything but the wall time)."""
    nums = np.array(
        [res.v_sag_cmd, res.dth_cmd, res.iterations, res.qp_iterations, res.min_h, res.cost,
         res.max_slack], dtype=np.float64,
    )  # fmt: skip
    parts = [np.ascontiguousarray(a, dtype=np.float64).tobytes()
             for a in (res.u_f, res.u_dth, res.states, nums)]  # fmt: skip
    parts.append(np.ascontiguousarray(res.pedestrians, dtype=np.int64).tobytes())
    return b"".join(parts) + res.status.encode()


def loop_digest(
    name: str, scenes: int, steps: int, seed: int, limits: LocomotionLimits
) -> tuple[str, dict[str, int]]:
    """(sha256 hex of the loop's plans in order, status counts)."""
    rti, overrides, _ = LOOPS[name]
    cfg = MpcConfig.from_settings({"rti": rti, **overrides})
    planner = StepPlanner(cfg, limits)
    digest = hashlib.sha256()
    statuses: dict[str, int] = {}
    for k in range(scenes):
        state, goal, peds = scene(seed + k)
        planner.reset()
        for _ in range(steps):
            path = straight_path(state, goal, cfg.horizon)
            res = planner.solve(state, path, goal, peds)
            digest.update(plan_bytes(res))
            statuses[res.status] = statuses.get(res.status, 0) + 1
            state = apply_first_step(state, res, limits)
            peds = peds.copy()
            peds[:, :2] += DEFAULT_LIMITS.step_time * peds[:, 2:4]
    return digest.hexdigest(), statuses


# what changes a plan's last bits: the libraries on the plan's path and their versions
_VERSIONED = ("numpy", "scipy", "numba", "llvmlite", "daqp", "osqp")


def platform_key() -> str:
    """16 hex digits naming what a plan's rounding depends on besides the code: CPU
    architecture, numpy's SIMD dispatch targets found on this CPU, the OpenBLAS core type
    forced by the environment, Python and the versions of ``_VERSIONED``."""
    import numpy as np

    try:  # numpy >= 2: the dispatch targets this CPU runs (e.g. X86_V3 vs X86_V4)
        from numpy._core._multiarray_umath import __cpu_features__ as features
    except ImportError:  # pragma: no cover - numpy 1.x
        from numpy.core._multiarray_umath import __cpu_features__ as features
    parts = [platform.machine(), platform.python_version(), np.__version__,
             ",".join(sorted(k for k, on in features.items() if on)),
             os.environ.get("OPENBLAS_CORETYPE", "")]  # fmt: skip
    for name in _VERSIONED:
        try:
            parts.append(f"{name}={importlib.metadata.version(name)}")
        except importlib.metadata.PackageNotFoundError:
            parts.append(f"{name}=-")
    return hashlib.sha256("|".join(parts).encode()).hexdigest()[:16]


def plan_digest(
    scenes: int = 12, steps: int = 25, seed: int = 0,
    limits: LocomotionLimits = DEFAULT_LIMITS, loops: tuple[str, ...] = tuple(LOOPS),
) -> tuple[str, dict[str, tuple[str, dict[str, int]]]]:
    """(the digest of all ``loops``, 16 hex digits; per loop its sha256 hex and status counts):
    what :func:`main` prints."""  # fmt: skip
    total = hashlib.sha256()
    per_loop = {}
    for name in loops:
        per_loop[name] = loop_digest(name, scenes, steps, seed, limits)
        total.update(per_loop[name][0].encode())
    return total.hexdigest()[:16], per_loop


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=12)
    ap.add_argument("--steps", type=int, default=25)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--envelope", choices=("default", *ENVELOPE_NAMES), default="default")
    ap.add_argument("--loops", default=",".join(LOOPS), help="comma-separated: " + ",".join(LOOPS))
    args = ap.parse_args(argv)
    loops = [x for x in args.loops.split(",") if x]
    if not loops or any(x not in LOOPS for x in loops):
        ap.error(f"--loops {args.loops!r}; allowed: {', '.join(LOOPS)}")
    lim = envelope(None if args.envelope == "default" else args.envelope)
    digest, per_loop = plan_digest(args.scenes, args.steps, args.seed, lim, tuple(loops))
    for name, (hexd, statuses) in per_loop.items():
        counts = " ".join(f"{k}={v}" for k, v in sorted(statuses.items()))
        print(f"{name:>8}: {hexd[:16]}  {counts}")
    print(f"mpc plan digest: {digest}")
    print(f"platform key: {platform_key()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
