"""Vectorised env throughput, lock step against asynchronous: the same envs, seeds and actions.

Three ways to step ``procs * k`` lip envs (12 pedestrians, the learning options), each env
``--steps-per-env`` steps after a warm-up, resets included, each env's actions drawn from its
own generator (so every way does the same work: the run hashes each env's observations,
rewards and dones and checks the three agree):

* ``one process``: this process steps the envs in turn (the baseline);
* ``lock step``: ``crowdsim.vec_env(procs * k, n_procs=procs)``, SB3's ``VecEnv`` (this
  process steps one share, waiting each step for the slower process);
* ``async``: ``crowdsim.async_vec_env(procs * k, n_procs=procs, batch_size=k)``, EnvPool's
  send / recv (``procs`` workers; this process routes, each recv returns the first k envs
  done).

The window ends when every env has taken its steps, so the async figure pays its tail (the
last envs finishing alone). Reported: env steps per second (wall), the ratio to one process
in the same repeat, and steps per CPU second of the busiest process (from /proc; what each
would give with a core of its own). Interleaved, medians of ``--repeats``.

    python -m benchmarks.env_async [--envs-per-proc 1 2 4] [--procs 2] [--steps-per-env 400]
        [--repeats 3] [--json OUT]

Run it on an otherwise idle machine: the wall-clock figures are only as quiet as the cores.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import hashlib  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from benchmarks.env_throughput import LEARNING, _cpu_seconds  # noqa: E402

CONFIG = {"backend": "lip", "n_pedestrians": 12, **LEARNING}
WARM_UP = 5  # steps per env before the window (numba, the first QP set-ups)
WAYS = ("one_process", "lock_step", "async")


class _PerEnv:
    """Each env's action generator and digest."""

    def __init__(self, n_envs: int, seed: int, action_shape: tuple[int, ...]) -> None:
        self.rngs = [np.random.default_rng(seed + 1000 + i) for i in range(n_envs)]
        self.digests = [hashlib.blake2b(digest_size=8) for _ in range(n_envs)]
        self.shape = action_shape

    def action(self, i: int) -> np.ndarray:
        return self.rngs[i].uniform(-1, 1, self.shape).astype(np.float32)

    def note(self, i: int, *arrays: object) -> None:
        for a in arrays:
            self.digests[i].update(np.ascontiguousarray(a).tobytes())

    def digest(self) -> str:
        return ",".join(d.hexdigest() for d in self.digests)


def _timed(window: Callable[[], object], pids: list[int]) -> tuple[float, float]:
    """(wall seconds of ``window()``, the CPU seconds the busiest of this process and the
    workers ``pids`` spent in it)."""
    cpu0 = [time.process_time()] + [_cpu_seconds(p) for p in pids]
    t0 = time.perf_counter()
    window()
    wall = time.perf_counter() - t0
    cpu1 = [time.process_time()] + [_cpu_seconds(p) for p in pids]
    return wall, max(b - a for a, b in zip(cpu0, cpu1, strict=True))


def one_process(n_envs: int, steps: int, seed: int) -> dict:
    import crowdsim

    envs = [crowdsim.parallel_env(**CONFIG) for _ in range(n_envs)]
    per = _PerEnv(n_envs, seed, envs[0].action_space("digit_0").shape)
    for i, env in enumerate(envs):
        per.note(i, env.reset(seed=seed + i)[0]["digit_0"])

    def step(i: int) -> None:
        env = envs[i]
        obs, rew, term, trunc, _ = env.step({"digit_0": per.action(i)})
        if not env.agents:
            obs, _ = env.reset()
        per.note(i, obs["digit_0"], np.float32(rew["digit_0"]),
                 np.array([term["digit_0"] or trunc["digit_0"]]))  # fmt: skip

    for _ in range(WARM_UP):
        for i in range(n_envs):
            step(i)
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(steps):
        for i in range(n_envs):
            step(i)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    for env in envs:
        env.close()
    n = n_envs * steps
    return {"wall": n / wall, "capacity": n / cpu, "digest": per.digest()}


def lock_step(n_envs: int, procs: int, steps: int, seed: int) -> dict:
    import crowdsim

    vec = crowdsim.vec_env(n_envs, procs, seed=seed, **CONFIG)
    try:
        per = _PerEnv(n_envs, seed, vec.action_space.shape)
        first = vec.reset()
        for i in range(n_envs):
            per.note(i, first[i])

        def step() -> None:
            obs, rew, done, _ = vec.step(np.stack([per.action(i) for i in range(n_envs)]))
            for i in range(n_envs):
                per.note(i, obs[i], rew[i : i + 1], done[i : i + 1])

        for _ in range(WARM_UP):
            step()
        wall, busiest = _timed(lambda: [step() for _ in range(steps)], vec.worker_pids)
    finally:
        vec.close()
    n = n_envs * steps
    return {"wall": n / wall, "capacity": n / busiest, "digest": per.digest()}


def asynchronous(n_envs: int, procs: int, batch: int, steps: int, seed: int) -> dict:
    import crowdsim

    pool = crowdsim.async_vec_env(n_envs, procs, batch, seed=seed, **CONFIG)
    try:
        per = _PerEnv(n_envs, seed, pool.single_action_space.shape)
        taken = np.zeros(n_envs, int)
        started = np.zeros(n_envs, bool)

        def run(until: int) -> None:
            """Step every env to ``until`` steps; returns once every answer is back."""
            go = [i for i in range(n_envs) if not pool._busy[i] and taken[i] < until]
            if go:
                taken[go] += 1
                pool.send(np.stack([per.action(i) for i in go]), go)
            while pool._busy.any():
                obs, rew, term, trunc, _, ids = pool.recv()
                go = []
                for j, i in enumerate(ids.tolist()):
                    if started[i]:
                        per.note(i, obs[j], rew[j : j + 1], np.array([term[j] or trunc[j]]))
                    else:  # the answer to the reset
                        per.note(i, obs[j])
                        started[i] = True
                    if taken[i] < until:
                        go.append(i)
                if go:
                    taken[go] += 1
                    pool.send(np.stack([per.action(i) for i in go]), go)
                left = int(pool._busy.sum())
                if 0 < left < pool.batch_size:
                    pool.batch_size = left  # the tail: fewer envs left than a batch

        pool.async_reset()
        run(WARM_UP)
        pool.batch_size = batch
        wall, busiest = _timed(lambda: run(WARM_UP + steps), pool.worker_pids)
    finally:
        pool.close()
    n = n_envs * steps
    return {"wall": n / wall, "capacity": n / busiest, "digest": per.digest()}


def rows(procs: int, ks: list[int], steps: int, repeats: int, seed: int = 0) -> dict:
    out: dict = {"procs": procs, "steps_per_env": steps, "config": CONFIG, "k": {}}
    med = statistics.median
    for k in ks:
        n_envs = procs * k
        runs: dict[str, list[dict]] = {w: [] for w in WAYS}
        for _ in range(repeats):
            runs["one_process"].append(one_process(n_envs, steps, seed))
            runs["lock_step"].append(lock_step(n_envs, procs, steps, seed))
            runs["async"].append(asynchronous(n_envs, procs, k, steps, seed))
        base = runs["one_process"]
        row: dict = {"n_envs": n_envs, "batch_size": k, "runs": runs}
        for way in WAYS:
            row[way] = {
                "wall": med(r["wall"] for r in runs[way]),
                "ratio": med(r["wall"] / b["wall"] for r, b in zip(runs[way], base, strict=True)),
                "capacity_ratio": med(r["capacity"] / b["capacity"]
                                      for r, b in zip(runs[way], base, strict=True)),
            }  # fmt: skip
        row["same_work"] = all(len({runs[w][i]["digest"] for w in WAYS}) == 1
                               for i in range(repeats))  # fmt: skip
        out["k"][str(k)] = row
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--procs", type=int, default=2)
    ap.add_argument("--envs-per-proc", nargs="+", type=int, default=[1, 2, 4])
    ap.add_argument("--steps-per-env", type=int, default=400)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    load0 = os.getloadavg()
    out = rows(args.procs, args.envs_per_proc, args.steps_per_env, args.repeats, args.seed)
    out["load_before"], out["load_after"] = load0, os.getloadavg()
    print(f"load average before {load0[0]:.2f}, after {out['load_after'][0]:.2f}")
    for k, row in out["k"].items():
        cells = "; ".join(
            f"{way.replace('_', ' ')} {row[way]['wall']:.1f} steps/s"
            + ("" if way == "one_process" else f" ({row[way]['ratio']:.2f}x wall, "
               f"{row[way]['capacity_ratio']:.2f}x per busiest-process CPU second)")
            for way in WAYS
        )  # fmt: skip
        print(f"{args.procs} x {k} env(s), lip 12 peds: {cells}; same work: {row['same_work']}")
    if args.json:
        args.json.write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
