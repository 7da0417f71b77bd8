"""Real-time factor of a coupled ZARA1 substitution episode, against its parts run alone.

Measures ``crowdsim.runner.run_episode`` on scenarios/zara1_substitution.yaml (30 s by default;
replayed pedestrians near Digit switch to ORCA unless ``--replay-only``)
with the ``mujoco`` backend (planner -> MPC -> Digit in MuJoCo, Pymunk crowd in lock-step) and
the ``lip`` backend (planner -> MPC -> LIP step map), and in the same run the peers that bound
what the coupling costs:

- ``digit_alone``: DigitSim with its walking controller and no crowd, planner or MPC, walking
  the same simulated time at 0.8 m/s (robot/sim.py alone);
- ``lip_direct``: the same env episode with the env's MPC-free LIP tracker (``lip_direct``),
  so ``lip / lip_direct`` is the cost of the MPC.

Goals (issue 6): RTF >= 1 with mujoco and >= 20 with lip on 2 cores. Episodes that end early
(goal reached or a fall) are timed over what they ran; the simulated seconds are reported.

    python benchmarks/episode_rtf.py --json out.json [--repeats 3] [--duration 30]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


# Replayed pedestrians walk through Digit (kinematic), and a 1.2 m/s push knocks it over after
# about 10 s; near Digit they switch to ORCA here so the episode runs its course.
MIXED = [
    "crowd.dataset.switch_radius=2.0",
    "crowd.dataset.switch_model=orca",
    "crowd.dataset.switch_back=true",
]


def _scenario(planner: str | None, replay_only: bool = False):
    from crowdsim.scenario import load_scenario

    overrides = [] if replay_only else list(MIXED)
    if planner in ("straight", "social_force"):
        overrides.append(f"robots.0.planner={{name: {planner}}}")
    elif planner:
        overrides.append(f"robots.0.planner={{name: cvae, checkpoint: {planner}}}")
    return load_scenario(ROOT / "scenarios" / "zara1_substitution.yaml", overrides)


def coupled(sc, backend: str, duration: float) -> dict:
    from crowdsim.runner import run_episode

    res = run_episode(sc, seed=0, backend=backend, duration=duration)
    m = res.metrics
    r = m["robots"]["digit_0"]
    return {
        "rtf": m["real_time_factor"],
        "simulated_s": m["simulated_time"],
        "wall_s": m["wall_time"],
        "planner_ms": r["planner_ms"],
        "mpc_ms": r["mpc_ms"],
        "fell": bool(r["falls"]),
        "reached_goal": r["reached_goal"],
    }


def digit_alone(duration: float) -> dict:
    from robot.sim import DigitSim

    sim = DigitSim(seed=0)
    sim.reset(0.0, 0.0, 0.0)
    sim.advance(sim.start_delay)
    steps = int(round(duration / 0.4))
    t0 = time.perf_counter()
    for _ in range(steps):
        sim.set_command(0.8, 0.0)
        for _ in range(8):  # the same 0.05 s chunks as the coupled run
            sim.advance(0.05)
    wall = time.perf_counter() - t0
    return {"rtf": steps * 0.4 / wall, "simulated_s": steps * 0.4, "wall_s": wall, "fell": sim.fell}


def lip_direct(sc, duration: float) -> dict:
    from dataclasses import replace

    import numpy as np

    from crowdsim.env import CrowdEnv
    from crowdsim.runner import OBS_KEYS, make_planner
    from crowdsim.scenario_scene import scenario_env_config, scenario_scene

    n = int(math.ceil(duration / 0.4))
    planner = make_planner(sc.robots[0].planner, sc.base_dir)
    cfg = replace(scenario_env_config(sc, 0, n), backend="lip_direct")
    env = CrowdEnv(cfg, scene=scenario_scene(sc, 0, n))
    obs, _ = env.reset(seed=0)
    steps = 0
    t0 = time.perf_counter()
    while env.agents and steps < n:
        batch = {k: np.asarray(obs["digit_0"][k])[None] for k in OBS_KEYS}
        path = planner.plan(batch, samples=1, seed=steps)[0, 0]
        obs, *_ = env.step({"digit_0": path.astype(np.float32)})
        steps += 1
    wall = time.perf_counter() - t0
    return {"rtf": steps * 0.4 / wall, "simulated_s": steps * 0.4, "wall_s": wall}


def median_of(runs: list[dict]) -> dict:
    out = dict(runs[len(runs) // 2])
    out["rtf"] = statistics.median(r["rtf"] for r in runs)
    out["rtf_runs"] = [r["rtf"] for r in runs]
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", default=None, help="write the results here")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--duration", type=float, default=30.0)
    parser.add_argument(
        "--planner", default=None, help="override the scenario's planner (default: zara1_stl)"
    )
    parser.add_argument(
        "--replay-only", action="store_true", help="pure replay (no ORCA switching near Digit)"
    )
    args = parser.parse_args(argv)
    os.environ.setdefault("CROWDSIM_DATA", str(ROOT.parent / "shared" / "datasets" / "eth_ucy"))
    import torch

    torch.set_num_threads(1)
    sc = _scenario(args.planner, args.replay_only)
    results: dict = {"scenario": sc.name, "planner": sc.robots[0].planner.checkpoint
                     or sc.robots[0].planner.name, "duration": args.duration,
                     "overrides": [] if args.replay_only else MIXED}  # fmt: skip
    coupled(sc, "lip", 2.0)  # warm-up: imports, numba compilation
    for name, fn in (
        ("mujoco", lambda: coupled(sc, "mujoco", args.duration)),
        ("lip", lambda: coupled(sc, "lip", args.duration)),
        ("digit_alone", lambda: digit_alone(args.duration)),
        ("lip_direct", lambda: lip_direct(sc, args.duration)),
    ):
        runs = [fn() for _ in range(args.repeats)]
        results[name] = median_of(runs)
        print(f"{name:12s} RTF {results[name]['rtf']:8.2f}  "
              f"({results[name]['simulated_s']:.1f} s simulated)", file=sys.stderr)  # fmt: skip
    results["ratios"] = {
        "mujoco_vs_digit_alone": results["mujoco"]["rtf"] / results["digit_alone"]["rtf"],
        "lip_vs_lip_direct": results["lip"]["rtf"] / results["lip_direct"]["rtf"],
    }
    results["goals"] = {
        "mujoco_rtf_at_least_1": results["mujoco"]["rtf"] >= 1.0,
        "lip_rtf_at_least_20": results["lip"]["rtf"] >= 20.0,
    }
    text = json.dumps(results, indent=2)
    if args.json:
        Path(args.json).write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
