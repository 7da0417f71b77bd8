"""Real-time factor of Digit walking alone in MuJoCo with its 1 kHz controller, on one core.

Measured in the same run, interleaved, median of ``--repeats``:
- ``numba``: the default controller (per-tick task rows and KKT solve in numba kernels);
- ``numpy``: the same controller in plain Python/numpy (the peer; same results to 1e-8);
- ``physics``: MuJoCo's own time inside the numba run (mj_step1 + mj_step2 only), i.e. the
  ceiling a controller of zero cost would reach.

``rtf`` divides simulated time by wall time (the figure on an idle core); ``rtf_cpu`` by the
thread's CPU time, which stays close to it when other processes share the machine.

    python benchmarks/digit_rtf.py --json rtf.json

Each run: reset, weight shift, then walking at 0.6 m/s turning 0.05 rad per step for
``--seconds`` (default 8 s of simulated time).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from robot.sim import DigitSim  # noqa: E402


def one_run(backend: str, seconds: float, slots: int = 16) -> dict:
    sim = DigitSim(seed=0, n_pedestrian_slots=slots, backend=backend)
    sim.set_command(0.6, 0.05)
    sim.advance(0.01)  # compile / warm caches outside the timing
    sim.reset()
    sim.set_command(0.6, 0.05)
    m, d = sim.model, sim.data
    n = int(round(seconds / m.opt.timestep))
    physics = 0.0
    clock = time.perf_counter
    start, cpu_start = clock(), time.thread_time()
    # The body of DigitSim.advance (pedestrian bodies, the controller on its robot-only mirror,
    # joint speed peaks, fall check), with the physics calls timed separately.
    peds, dofs, peak = sim.peds, sim.map.actuated_dofs, sim._joint_speed_peak
    for _ in range(n):
        t0 = clock()
        mujoco.mj_step1(m, d)
        t1 = clock()
        if peds.n:
            peds.apply(d)
        d.ctrl[:] = sim.compute_control()
        t2 = clock()
        mujoco.mj_step2(m, d)
        t3 = clock()
        np.maximum(peak, np.abs(d.qvel[dofs]), out=peak)
        sim._tick += 1
        sim._check_fall()
        physics += (t1 - t0) + (t3 - t2)
    wall = clock() - start
    # CPU time of this thread: what one core spends, whatever else shares the machine (the
    # wall-clock figure is the honest one on an idle core; this one is stable under load).
    cpu = time.thread_time() - cpu_start
    return {
        "backend": backend,
        "sim_seconds": seconds,
        "wall_seconds": wall,
        "rtf": seconds / wall,
        "cpu_seconds": cpu,
        "rtf_cpu": seconds / cpu,
        "physics_rtf": seconds / physics,
        "us_per_tick": 1e6 * wall / n,
        "physics_us_per_tick": 1e6 * physics / n,
        "fell": bool(sim.fell),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=8.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", default=None)
    parser.add_argument(
        "--slots", type=int, default=16, help="parked pedestrian bodies (0: Digit alone)"
    )
    args = parser.parse_args(argv)
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})  # one core
    runs: dict[str, list[dict]] = {"numba": [], "numpy": []}
    for _ in range(args.repeats):
        for backend in runs:
            runs[backend].append(one_run(backend, args.seconds, args.slots))

    def med(backend: str, key: str) -> float:
        return statistics.median(r[key] for r in runs[backend])

    summary = {
        "rtf_numba": med("numba", "rtf"),
        "rtf_numpy": med("numpy", "rtf"),
        "rtf_cpu_numba": med("numba", "rtf_cpu"),
        "rtf_cpu_numpy": med("numpy", "rtf_cpu"),
        "rtf_physics_only": med("numba", "physics_rtf"),
        "us_per_tick_numba": med("numba", "us_per_tick"),
        "us_per_tick_numpy": med("numpy", "us_per_tick"),
        "us_per_tick_physics": med("numba", "physics_us_per_tick"),
    }
    summary["speedup_numba_vs_numpy"] = summary["rtf_numba"] / summary["rtf_numpy"]
    summary["numba_fraction_of_physics_ceiling"] = (
        summary["rtf_numba"] / summary["rtf_physics_only"]
    )
    summary["any_fall"] = any(r["fell"] for rs in runs.values() for r in rs)
    out = {
        "summary": summary,
        "runs": runs,
        "machine": {"python": platform.python_version(), "mujoco": mujoco.__version__,
                    "cpu": platform.processor() or platform.machine(),
                    "load_avg_1min": os.getloadavg()[0]},
    }  # fmt: skip
    for k, v in summary.items():
        print(f"{k:36s} {v:.3f}" if isinstance(v, float) else f"{k:36s} {v}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
