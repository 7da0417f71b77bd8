"""Env throughput: steps per second of ``crowdsim.parallel_env``, per backend and crowd size,
one env in this process and vectorised over worker processes (SuperSuit, the SB3 route).

Single env: random actions from the action space (the planner-scale paths of +-8 m, as the
issue measured), a reset whenever the episode ends (its time included), after a warm-up
(numba compilation, first OSQP set-up) excluded. Reported per step: wall-clock and this
process's CPU time (what one core delivers, less inflated by other jobs on a shared machine);
``--repeats`` runs interleaved, medians.

Vectorised, two routes (``--routes``): ``supersuit`` = ``concat_vec_envs_v1`` over
``pettingzoo_env_to_vec_env_v1`` of the flat-observation env (the PettingZoo tutorial's SB3
route: ``--procs`` worker processes, the parent idle meanwhile) and ``crowdsim`` =
``crowdsim.vec_env`` (``--procs`` processes, the parent one of them). Per ``--envs-per-proc``
k, ``procs * k`` envs stepped by ``procs`` processes against the same ``procs * k`` envs
stepped by one process, with the same seeds per env and the same actions for the same
``--env-steps`` env steps (after a warm-up; resets included): the same work, which the run
checks by hashing every observation, reward and done of both (``same work``). Interleaved,
medians of ``--repeats``. The ratio is what the second process buys (ideal: the number of
processes, on that many idle cores). On a shared machine the wall-clock ratio measures the
other jobs as much as the env, so the run also reports figures from CPU clocks, which other
jobs inflate far less: steps per CPU second of the busiest process (from /proc: the rate
with a core per process); the lock step from each process's CPU clock at the end of its part
of each vector step (each vector step costs its slowest process's CPU plus what the parent
does alone), with the shares of it spent waiting for the slower process and in the parent
alone; CPU per env step of all processes together. The ceiling for any vector env:
``--procs`` independent processes, each stepping its own k envs, against one.

    python benchmarks/env_throughput.py [--backends lip lip_direct mujoco] [--peds 4 12 32]
        [--seconds 6] [--repeats 3] [--procs 2] [--envs-per-proc 1 4] [--json OUT]
    python -m benchmarks.env_throughput --vector-only --envs-per-proc 1 4  # vector rows only
    python benchmarks/env_throughput.py --reward-terms 500   # reward scales, random actions
    python -m benchmarks.env_throughput --breakdown 1000       # where a lip step's CPU goes

Run it on an otherwise idle machine: the wall-clock figures are only as quiet as the cores.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from pettingzoo.utils.wrappers import BaseParallelWrapper  # noqa: E402


def single_env(backend: str, peds: int, seconds: float, seed: int = 0) -> dict[str, float]:
    """(steps/s wall, steps/s CPU) of one env stepping for about ``seconds``."""
    import torch

    import crowdsim

    torch.set_num_threads(1)
    env = crowdsim.parallel_env(backend=backend, n_pedestrians=peds)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)

    def run(n: int) -> int:
        done = 0
        for _ in range(n):
            if not env.agents:
                env.reset()
            env.step({a: env.action_space(a).sample() for a in env.agents})
            done += 1
        return done

    for a in env.possible_agents:
        env.action_space(a).seed(int(rng.integers(1 << 31)))
    run(5)
    steps, wall0, cpu0 = 0, time.perf_counter(), time.process_time()
    while time.perf_counter() - wall0 < seconds:
        steps += run(5)
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    return {"wall": steps / wall, "cpu": steps / cpu}


LEARNING = {"flatten_observation": True, "normalize_actions": True, "reward_scale": "bounded"}


def _flat_env(backend: str, peds: int, clock_dir: str | None = None):  # noqa: ANN202
    """The flat-observation env of the SB3 route (a pettingzoo ParallelEnv); with
    ``clock_dir``, wrapped in :class:`_StepClock`."""
    import crowdsim

    env = crowdsim.parallel_env(backend=backend, n_pedestrians=peds, **LEARNING)
    return env if clock_dir is None else _StepClock(env, clock_dir)


class _StepClock(BaseParallelWrapper):
    """Notes its process's CPU clock after every step, in ``<dir>/<pid>-<id>.npy`` (a memory
    map the parent reads: how it learns each worker's CPU per vector step; SuperSuit's
    workers never run their envs' close())."""

    CAPACITY = 1 << 20  # steps

    def __init__(self, env, clock_dir: str) -> None:  # noqa: ANN001 - a ParallelEnv
        super().__init__(env)
        self.clock_dir, self.ends, self.n = clock_dir, None, 0

    def step(self, actions):  # noqa: ANN001, ANN201 - the ParallelEnv's
        out = self.env.step(actions)
        if self.ends is None:  # in the process that steps it
            path = Path(self.clock_dir) / f"{os.getpid()}-{id(self)}.npy"
            self.ends = np.lib.format.open_memmap(path, "w+", np.float64, (self.CAPACITY,))
        self.ends[self.n] = time.process_time()
        self.n += 1
        return out


def _cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


WARM_UP = 5  # vector steps before the window (first QP set-ups)
ROUTES = ("supersuit", "crowdsim")  # concat_vec_envs_v1 (the SB3 tutorial route), crowdsim.vec_env


def vectorised(
    route: str, backend: str, peds: int, procs: int, per_proc: int, in_procs: int,
    env_steps: int, seed: int = 0,
) -> dict[str, float]:  # fmt: skip
    """One run of ``procs * per_proc`` envs stepped by ``in_procs`` processes (1 or ``procs``)
    through ``route``: ``supersuit`` = ``concat_vec_envs_v1(vec, procs * per_proc,
    num_cpus=in_procs)`` (``in_procs=1``: SuperSuit steps all envs in this process),
    ``crowdsim`` = ``crowdsim.vec_env(procs * per_proc, n_procs=in_procs)``. Both layouts of
    a route get the same seeds per env and the same actions, and step ``env_steps`` env steps
    (summed over envs) after the warm-up, resets included, so they do the same work:
    ``digest`` hashes every observation, reward and done, and equal digests show it.
    Reported: ``wall`` env steps per second; ``capacity`` = steps over the largest CPU time
    any one process (this one or a worker) spent in the window, the rate if each had a core
    of its own; ``cpu_us`` = CPU microseconds of all processes together per env step; with
    workers, ``synchronous`` = the lock step's rate from the CPU clocks (:func:`_lock_step`)."""
    import hashlib
    import tempfile

    n_envs = procs * per_proc
    with tempfile.TemporaryDirectory() as clock_dir:
        vec, workers, first = _make_vector(route, backend, peds, procs, per_proc, in_procs,
                                           seed, clock_dir)  # fmt: skip
        try:
            digest = hashlib.blake2b(digest_size=8)
            digest.update(np.ascontiguousarray(first).tobytes())
            shape = (vec.num_envs, *vec.action_space.shape)
            rng = np.random.default_rng(seed)

            def step() -> None:
                obs, rew, done, _ = vec.step(rng.uniform(-1, 1, shape).astype(np.float32))
                for a in (obs, rew, done):
                    digest.update(np.ascontiguousarray(a).tobytes())

            for _ in range(WARM_UP):
                step()
            cpu0 = [time.process_time()] + [_cpu_seconds(p) for p in workers]
            parent, clocks, t0 = [], [], time.perf_counter()
            for _ in range(env_steps // n_envs):
                c = time.process_time()
                step()
                parent.append((c, time.process_time()))
                if route == "crowdsim":
                    clocks.append(vec.process_clocks)
            wall = time.perf_counter() - t0
            cpu1 = [time.process_time()] + [_cpu_seconds(p) for p in workers]
        finally:
            vec.close()
        steps = len(parent) * n_envs
        used = [b - a for a, b in zip(cpu0, cpu1, strict=True)]
        out = {"wall": steps / wall, "capacity": steps / max(used),
               "cpu_us": sum(used) / steps * 1e6, "digest": digest.hexdigest()}  # fmt: skip
        if workers:
            out.update(_lock_step(route, np.array(parent), np.array(clocks), clock_dir,
                                  workers, steps))  # fmt: skip
    return out


def _lock_step(route, parent, clocks, clock_dir, workers, steps) -> dict[str, float]:  # noqa: ANN001
    """The rate on cores of their own from the CPU clocks, each vector step costing
    SuperSuit: its slowest worker's CPU for it, then this process's (idle meanwhile);
    crowdsim: the larger of this process's CPU up to the end of its own envs' step and each
    worker's CPU for the step, then this process's CPU after it. None of it overlapped, other
    jobs' time left out; with the shares of it spent waiting for the slower process and in
    this process alone."""
    start, end = parent[:, 0], parent[:, 1]
    if route == "supersuit":
        busy = _worker_steps(Path(clock_dir), workers, len(parent))  # (workers, steps)
        alone = end - start
    else:  # the window's first step has no worker clock before it: left out
        own = clocks[1:, 0] - start[1:]  # this process: its message, its own envs' step
        busy = np.vstack([own, np.diff(clocks[:, 1:], axis=0).T])  # (processes, steps - 1)
        alone = end[1:] - clocks[1:, 0]
    slowest, mean = busy.max(axis=0), busy.mean(axis=0)
    lock_step = float(slowest.sum() + alone.sum())
    n = steps * busy.shape[1] / len(parent)  # env steps in the steps counted
    return {"synchronous": n / lock_step,
            "straggler_share": float((slowest - mean).sum()) / lock_step,
            "parent_share": float(alone.sum()) / lock_step}  # fmt: skip


def _make_vector(route, backend, peds, procs, per_proc, in_procs, seed, clock_dir):  # noqa: ANN001, ANN202
    """(the SB3-style vector env, its worker pids, the observations of its reset): env j of
    process i (the ``procs`` layout) gets SuperSuit's seed + i + j on both of that route's
    layouts; env e gets crowdsim's seed + e."""
    n_envs = procs * per_proc
    if route == "crowdsim":
        import crowdsim

        vec = crowdsim.vec_env(n_envs, in_procs, seed=seed, backend=backend, n_pedestrians=peds,
                               **LEARNING)  # fmt: skip
        return vec, vec.worker_pids, vec.reset()
    import supersuit as ss

    vec = ss.pettingzoo_env_to_vec_env_v1(_flat_env(backend, peds, clock_dir))
    vec = ss.concat_vec_envs_v1(vec, n_envs, num_cpus=in_procs,
                                base_class="stable_baselines3")  # fmt: skip
    seeds = [seed + i + j for i in range(procs) for j in range(per_proc)]
    if in_procs > 1:
        first, _ = vec.venv.reset(seed=seed)  # worker i: seed + i, its env j: seed + i + j
    else:
        first = np.concatenate([env.reset(seed=s)[0] for env, s in
                                zip(vec.venv.vec_envs, seeds, strict=True)])  # fmt: skip
    return vec, [p.pid for p in getattr(vec.venv, "procs", [])], first


def _worker_steps(clock_dir: Path, workers: list[int], steps: int) -> np.ndarray:
    """(workers, steps) CPU seconds of each worker in each vector step of the window: a
    worker's step ends when its last env's does, and costs its CPU since its previous end."""
    per_worker = []
    for pid in workers:
        ends = np.max([np.load(f) for f in clock_dir.glob(f"{pid}-*.npy")], axis=0)
        ends = ends[: np.flatnonzero(ends)[-1] + 1]  # the steps noted
        window = ends[WARM_UP - 1 : WARM_UP + steps]  # the end before the window's first
        per_worker.append(np.diff(window))
    return np.array(per_worker)


def independent(
    backend: str, peds: int, procs: int, seconds: float, per_proc: int = 1
) -> dict[str, float]:
    """The ceiling for any vector env: ``procs`` processes each stepping its own
    ``per_proc`` envs in turn at the same time, nothing between them; env steps per second
    summed (``wall``) and per CPU second of the busiest (``capacity``)."""
    import multiprocessing as mp

    queue, start = mp.Queue(), mp.Barrier(procs)
    args = (backend, peds, per_proc, seconds, start, queue)
    runs = [mp.Process(target=_independent_run, args=(i, *args)) for i in range(procs)]
    for r in runs:
        r.start()
    got = [queue.get() for _ in runs]
    for r in runs:
        r.join()
    return {"wall": sum(g["wall"] for g in got),
            "capacity": procs * min(g["cpu"] for g in got)}  # fmt: skip


def _independent_run(index, backend, peds, per_proc, seconds, start, queue) -> None:  # noqa: ANN001
    envs = [_flat_env(backend, peds) for _ in range(per_proc)]
    spaces = []
    for j, env in enumerate(envs):  # seeds: process i's env j gets i * per_proc + j
        env.reset(seed=index * per_proc + j)
        spaces.append(env.action_space(env.possible_agents[0]))
        spaces[-1].seed(index * per_proc + j)
    steps, cpu0, t0 = 0, 0.0, 0.0
    for i in range(WARM_UP + 1_000_000):
        if i == WARM_UP:
            start.wait()
            cpu0, t0 = time.process_time(), time.perf_counter()
        for env, space in zip(envs, spaces, strict=True):
            if not env.agents:
                env.reset()
            env.step({a: space.sample() for a in env.agents})
        steps += per_proc * (i >= WARM_UP)
        if i > WARM_UP and time.perf_counter() - t0 >= seconds:
            break
    wall, cpu = time.perf_counter() - t0, time.process_time() - cpu0
    queue.put({"wall": steps / wall, "cpu": steps / cpu})


def reward_terms(steps: int, seed: int = 0) -> dict[str, dict[str, float]]:
    """Mean per-step reward terms of random actions: planner scale with raw +-8 m paths vs
    the learning options (normalised actions, bounded reward); lip_direct, 12 pedestrians."""
    import crowdsim

    out = {}
    learning = {"normalize_actions": True, "reward_scale": "bounded"}
    for name, opts in (("planner", {}), ("learning", learning)):
        env = crowdsim.parallel_env(backend="lip_direct", n_pedestrians=12, **opts)
        env.reset(seed=seed)
        env.action_space("digit_0").seed(seed)
        sums: dict[str, float] = {}
        for _ in range(steps):
            if not env.agents:
                env.reset()
            _, rew, _, _, infos = env.step({"digit_0": env.action_space("digit_0").sample()})
            info = infos["digit_0"]
            for key in ("reward_progress", "reward_stl", "reward_collision", "reward_goal"):
                sums[key] = sums.get(key, 0.0) + info[key]
            sums["reward"] = sums.get("reward", 0.0) + rew["digit_0"]
        out[name] = {k: v / steps for k, v in sums.items()}
    return out


def breakdown(steps: int, peds: int = 12, seed: int = 0) -> dict[str, float]:
    """CPU microseconds per lip env step spent in each of the parts of a step (nested: a
    part includes those it calls), timed by wrapping them, random actions, resets included."""
    import functools

    import torch

    import crowdsim
    from crowdsim import env as env_module
    from crowdsim import low_levels, robot_backends, world

    torch.set_num_threads(1)
    spent: dict[str, float] = {}
    parts = [
        (env_module.CrowdEnv, "step", "env.step"),
        (env_module, "advance", "lockstep.advance (backends + world)"),
        (robot_backends.RobotStack, "begin_step", "backend.begin_step (MPC)"),
        (robot_backends.RobotStack, "advance", "backend.advance (8 substeps)"),
        (low_levels.LipLowLevel, "position_velocity", "LIP flow"),
        (world.World, "substep", "world.substep (8)"),
        (env_module.CrowdEnv, "_stl_violations", "env STL term"),
        (env_module.CrowdEnv, "_finish_step", "env rewards, infos, observations"),
        (env_module.CrowdEnv, "_observe", "env observations (with route goal)"),
        (env_module.CrowdEnv, "_step_goal", "env route goal"),
    ]
    originals = [(owner, name, getattr(owner, name)) for owner, name, _ in parts]

    def timed(fn, label):  # noqa: ANN001, ANN202
        @functools.wraps(fn)
        def run(*args, **kwargs):  # noqa: ANN202
            t0 = time.process_time()
            try:
                return fn(*args, **kwargs)
            finally:
                spent[label] = spent.get(label, 0.0) + time.process_time() - t0

        return run

    for owner, name, label in parts:
        setattr(owner, name, timed(getattr(owner, name), label))
    try:
        env = crowdsim.parallel_env(backend="lip", n_pedestrians=peds)
        env.reset(seed=seed)
        env.action_space("digit_0").seed(seed)
        for i in range(steps + 20):
            if i == 20:  # after the warm-up (numba, first QP set-up)
                spent.clear()
            if not env.agents:
                env.reset()
            env.step({a: env.action_space(a).sample() for a in env.agents})
    finally:
        for owner, name, fn in originals:
            setattr(owner, name, fn)
    return {label: spent.get(label, 0.0) / steps * 1e6 for _, _, label in parts}


def vector_rows(args: argparse.Namespace) -> dict:
    """The vectorised measurements, per route and per ``--envs-per-proc`` k: ``procs``
    processes stepping k envs each against one process stepping the same ``procs * k`` envs
    (same seeds, same actions, same env steps: the digests must agree), interleaved; and
    ``procs`` independent processes of k envs against one (the ceiling)."""
    backend, peds, procs = args.vector_backend, args.vector_peds, args.procs
    rows: dict = {"backend": backend, "peds": peds, "procs": procs, "env_steps": args.env_steps,
                  "routes": {r: {} for r in args.routes}, "independent": {}}  # fmt: skip
    med = statistics.median
    for k in args.envs_per_proc:
        runs: dict[str, tuple[list, list]] = {r: ([], []) for r in args.routes}
        for _ in range(args.repeats):
            for route in args.routes:
                for in_procs, into in ((1, runs[route][0]), (procs, runs[route][1])):
                    into.append(vectorised(route, backend, peds, procs, k, in_procs,
                                           args.env_steps))  # fmt: skip
        for route, (one, many) in runs.items():
            pairs = list(zip(many, one, strict=True))
            row = {
                "one_process": med(o["wall"] for o in one),
                "n_processes": med(m["wall"] for m in many),
                "ratio": med(m["wall"] / o["wall"] for m, o in pairs),
                "capacity_ratio": med(m["capacity"] / o["capacity"] for m, o in pairs),
                "cpu_us_one": med(o["cpu_us"] for o in one),
                "cpu_us_n": med(m["cpu_us"] for m in many),
                "same_work": all(m["digest"] == o["digest"] for m, o in pairs),
                "runs_one": one, "runs_n": many,
            }  # fmt: skip
            if "synchronous" in many[0]:
                row.update({
                    "synchronous": med(m["synchronous"] for m in many),
                    # the one process's rate per CPU second: what it does on a core of its own
                    "synchronous_ratio": med(m["synchronous"] / o["capacity"] for m, o in pairs),
                    "straggler_share": med(m["straggler_share"] for m in many),
                    "parent_share": med(m["parent_share"] for m in many),
                })  # fmt: skip
            rows["routes"][route][str(k)] = row
        if args.independent:
            ind_one, ind_many = [], []
            for _ in range(args.repeats):
                ind_one.append(independent(backend, peds, 1, args.seconds, per_proc=k))
                ind_many.append(independent(backend, peds, procs, args.seconds, per_proc=k))
            pairs = list(zip(ind_many, ind_one, strict=True))
            rows["independent"][str(k)] = {
                "ratio": med(m["wall"] / o["wall"] for m, o in pairs),
                "capacity_ratio": med(m["capacity"] / o["capacity"] for m, o in pairs),
                "runs_one": ind_one, "runs_n": ind_many,
            }  # fmt: skip
    return rows


def print_vector(rows: dict) -> None:
    procs = rows["procs"]
    for route, by_k in rows["routes"].items():
        for k, v in by_k.items():
            line = (
                f"{route} {rows['backend']} {rows['peds']} peds, {procs} x {k} env(s): 1 process "
                f"{v['one_process']:.1f}, {procs} processes {v['n_processes']:.1f} steps/s wall, "
                f"ratio {v['ratio']:.2f}; per busiest-process CPU second {v['capacity_ratio']:.2f}"
                f"; CPU us per env step {v['cpu_us_one']:.0f} vs {v['cpu_us_n']:.0f} (all "
                f"processes); same work (digests equal): {v['same_work']}"
            )
            if "synchronous" in v:
                line += (
                    f"; lock step from CPU clocks ratio {v['synchronous_ratio']:.2f}, slower "
                    f"worker waited {v['straggler_share']:.1%}, parent {v['parent_share']:.1%}"
                )
            print(line)
    for k, v in rows["independent"].items():
        print(
            f"{procs} independent processes of {k} env(s) (no vector env): ratio "
            f"{v['ratio']:.2f} wall, {v['capacity_ratio']:.2f} per busiest-process CPU second"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--backends", nargs="+", default=["lip", "lip_direct", "mujoco"])
    ap.add_argument("--peds", nargs="+", type=int, default=[4, 12, 32])
    ap.add_argument("--seconds", type=float, default=6.0, help="per measurement (mujoco: x2)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--procs", type=int, default=2)
    ap.add_argument("--envs-per-proc", nargs="+", type=int, default=[1, 4],
                    help="envs each vector env process steps (one row each)")  # fmt: skip
    ap.add_argument("--routes", nargs="+", choices=ROUTES, default=list(ROUTES),
                    help="supersuit: concat_vec_envs_v1; crowdsim: crowdsim.vec_env")  # fmt: skip
    ap.add_argument("--env-steps", type=int, default=2400,
                    help="env steps (over all envs) in each vectorised run")  # fmt: skip
    ap.add_argument("--no-independent", dest="independent", action="store_false",
                    help="skip the independent processes' rows")  # fmt: skip
    ap.add_argument("--vector-only", action="store_true", help="skip the single-env rows")
    ap.add_argument("--vector-backend", default="lip")
    ap.add_argument("--vector-peds", type=int, default=12)
    ap.add_argument("--json", type=Path)
    ap.add_argument("--reward-terms", type=int, default=0, metavar="STEPS",
                    help="only report mean reward terms of random actions")  # fmt: skip
    ap.add_argument("--breakdown", type=int, default=0, metavar="STEPS",
                    help="only report CPU us per lip step in each part of the step")  # fmt: skip
    args = ap.parse_args()
    if args.breakdown:
        print(f"load average {os.getloadavg()[0]:.2f}; CPU us per lip step (12 pedestrians):")
        for label, us in breakdown(args.breakdown).items():
            print(f"{label:<40}{us:8.0f}")
        print(f"load average {os.getloadavg()[0]:.2f}")
        return
    if args.reward_terms:
        terms = reward_terms(args.reward_terms)
        for name, t in terms.items():
            print(name, " ".join(f"{k} {v:+.3f}" for k, v in t.items()))
        if args.json:
            args.json.write_text(json.dumps(terms, indent=2) + "\n")
        return
    load0 = os.getloadavg()
    single: dict[str, dict[str, list[dict]]] = {}
    for _ in range(0 if args.vector_only else args.repeats):
        for backend in args.backends:
            secs = args.seconds * (2 if backend == "mujoco" else 1)
            for n in args.peds:
                r = single_env(backend, n, secs)
                single.setdefault(backend, {}).setdefault(str(n), []).append(r)
    out: dict = {"single": {}, "load_before": load0}
    for backend, by_n in single.items():
        out["single"][backend] = {
            n: {k: statistics.median(r[k] for r in runs) for k in ("wall", "cpu")}
            for n, runs in by_n.items()
        }
    if args.procs > 1:
        out["vector"] = vector_rows(args)
    out["load_after"] = os.getloadavg()
    print(f"load average before {load0[0]:.2f}, after {out['load_after'][0]:.2f}")
    if single:
        print(f"{'backend':<12}{'peds':>6}{'steps/s wall':>14}{'steps/s CPU':>13}")
    for backend, by_n in out["single"].items():
        for n, r in by_n.items():
            print(f"{backend:<12}{n:>6}{r['wall']:>14.1f}{r['cpu']:>13.1f}")
    if "vector" in out:
        print_vector(out["vector"])
    if args.json:
        args.json.write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
