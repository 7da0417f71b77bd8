"""Planner inference and training speed (the issue's goals: K = 20 in <= 0.25 ms median on one
thread; 100 robots in one batched call <= 2 ms; training time per epoch).

There is no external peer for this network; the reference measured in the same run is the
CVM-S baseline's cost for the same call (numpy, Schoeller et al. 2020), as a floor for any
planner behind the same ``plan()`` interface.

    python benchmarks/planner_inference.py --json planner_inference.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from pathlib import Path

import torch

import planners
from planners.cvae import example_inputs


def median_ms(fn, repeats: int, warmup: int = 20) -> float:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times) * 1e3


def cpu_ms_per_call(fn, repeats: int) -> float:
    """Process CPU time per call: what a dedicated core would take, robust to other load."""
    fn()
    t0 = time.process_time()
    for _ in range(repeats):
        fn()
    return (time.process_time() - t0) / repeats * 1e3


def epoch_seconds(holdout: str, epochs: int) -> dict | None:
    """Seconds per training epoch (validation included) on a real split (None without data)."""
    from crowdsim.data import resolve_data_dir
    from crowdsim.errors import UserError
    from planners.data import load_split
    from planners.train import TrainConfig, train

    try:
        data = load_split(holdout, resolve_data_dir(None))
    except UserError:
        return None
    out = {}
    for stl in (False, True):
        cfg = TrainConfig(holdout=holdout, stl=stl, epochs=epochs, alpha_ramp_epochs=0)
        result = train(cfg, data.train, data.val)
        key = "stl" if stl else "nostl"
        out[f"{key}_wall_s"] = result.seconds / len(result.history)
        # CPU time of the (single-threaded) run: its wall time on a dedicated core
        out[f"{key}_cpu_s"] = result.cpu_seconds / len(result.history)
    out["n_train_windows"] = len(data.train)
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", default=None, help="write the results here")
    parser.add_argument("--checkpoint", default="zara1_stl")
    parser.add_argument("--repeats", type=int, default=2000)
    parser.add_argument("--train-holdout", default="zara1")
    parser.add_argument("--train-epochs", type=int, default=2, help="0 skips the training timing")
    args = parser.parse_args()

    torch.set_num_threads(1)
    planner = planners.make_planner("cvae", checkpoint=args.checkpoint)
    cvm_s = planners.make_planner("cvm_s")
    one, hundred = example_inputs(1), example_inputs(100)
    results = {
        "cvae_k20_one_robot_ms": median_ms(lambda: planner.plan(one, samples=20), args.repeats),
        "cvae_k1_100_robots_ms": median_ms(lambda: planner.plan(hundred), args.repeats),
        "cvae_k20_100_robots_ms": median_ms(
            lambda: planner.plan(hundred, samples=20), max(args.repeats // 10, 50)
        ),
        "cvae_k20_best_of_k_one_robot_ms": median_ms(
            lambda: planner.plan(one, samples=20, select="best_of_k"), args.repeats // 4
        ),
        "cvm_s_k20_one_robot_ms": median_ms(lambda: cvm_s.plan(one, samples=20), args.repeats),
        "cvm_s_k1_100_robots_ms": median_ms(lambda: cvm_s.plan(hundred), args.repeats),
    }
    # the machine may be shared: CPU time per call is what an idle core would take
    results["cvae_k20_one_robot_cpu_ms"] = cpu_ms_per_call(
        lambda: planner.plan(one, samples=20), args.repeats
    )
    results["cvae_k1_100_robots_cpu_ms"] = cpu_ms_per_call(
        lambda: planner.plan(hundred), args.repeats
    )
    results["cvm_s_k20_one_robot_cpu_ms"] = cpu_ms_per_call(
        lambda: cvm_s.plan(one, samples=20), args.repeats
    )
    results["ratio_cvae_vs_cvm_s_k20_one_robot"] = (
        results["cvae_k20_one_robot_ms"] / results["cvm_s_k20_one_robot_ms"]
    )
    results["ratio_cvae_vs_cvm_s_100_robots"] = (
        results["cvae_k1_100_robots_ms"] / results["cvm_s_k1_100_robots_ms"]
    )
    params = sum(p.numel() for p in planner.model.parameters())
    results["parameters"] = params
    results["checkpoint_bytes"] = planners.weights_path(args.checkpoint).stat().st_size
    if args.train_epochs > 0:
        torch.set_num_threads(1)
        results["train_seconds_per_epoch_1_thread"] = epoch_seconds(
            args.train_holdout, args.train_epochs
        )
    results["hardware"] = {
        "machine": platform.machine(),
        "processor": platform.processor() or "unknown",
        "cpu_count": os.cpu_count(),
        "torch": torch.__version__,
        "threads": 1,
        "loadavg_1min": os.getloadavg()[0],
    }
    text = json.dumps(results, indent=2)
    print(text)
    if args.json:
        Path(args.json).write_text(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
