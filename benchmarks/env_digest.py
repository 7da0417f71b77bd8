"""A digest of env episodes: proof that a speed-up left ``crowdsim.parallel_env`` bitwise alone.

Each case steps one env with random actions from its own seeded generators, resets
included, and hashes everything an env step gives back: every observation, reward,
termination and truncation, every info value (floats as their exact hex), each agent's
``details()``, ``state()``, the world's pedestrians and the robots' contact events. Run it
on two trees; equal lines mean equal episodes, case by case.

    python -m benchmarks.env_digest [--cases lip12 ...] [--steps-scale 1.0]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import hashlib  # noqa: E402
import time  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

LEARNING = {"flatten_observation": True, "normalize_actions": True, "reward_scale": "bounded"}
# name: (env config, steps); the throughput benchmark's case first
CASES: dict[str, tuple[dict[str, Any], int]] = {
    "lip12": ({"backend": "lip", "n_pedestrians": 12}, 400),
    "lip4_learning": ({"backend": "lip", "n_pedestrians": 4, **LEARNING}, 300),
    "lip32": ({"backend": "lip", "n_pedestrians": 32}, 150),
    "corridor_orca_2robots": ({"backend": "lip", "scene": "corridor", "n_pedestrians": 12,
                               "pedestrian_model": "orca", "n_robots": 2,
                               "keep_agents": True, "pedestrian_agents": 2}, 120),  # fmt: skip
    "circle_lip_direct": ({"backend": "lip_direct", "scene": "circle", "n_pedestrians": 12}, 200),
    "zara1_substituted": ({"backend": "lip", "scene": "zara1", **LEARNING}, 120),
    "mujoco12": ({"backend": "mujoco", "n_pedestrians": 12}, 12),
}


def _feed(h: Any, x: Any) -> None:
    """Hash ``x`` exactly: arrays by bytes, floats by hex, containers in key order."""
    if isinstance(x, np.ndarray):
        h.update(f"{x.dtype}{x.shape}".encode())
        h.update(np.ascontiguousarray(x).tobytes())
    elif isinstance(x, dict):
        for k in sorted(x, key=str):
            h.update(str(k).encode())
            _feed(h, x[k])
    elif isinstance(x, list | tuple):
        h.update(b"[")
        for v in x:
            _feed(h, v)
        h.update(b"]")
    elif isinstance(x, float | np.floating):
        h.update(float(x).hex().encode())
    else:
        h.update(repr(x).encode())


def digest(config: dict[str, Any], steps: int, seed: int = 0) -> str:
    """The hash of ``steps`` random-action steps of the env ``config`` from ``seed``."""
    import torch

    import crowdsim

    torch.set_num_threads(1)
    env = crowdsim.parallel_env(**config)
    h = hashlib.blake2b(digest_size=8)
    _feed(h, env.reset(seed=seed))
    rng = np.random.default_rng(seed + 1)
    for a in env.possible_agents:
        env.action_space(a).seed(int(rng.integers(1 << 31)))
    for _ in range(steps):
        if not env.agents:
            _feed(h, env.reset())
        out = env.step({a: env.action_space(a).sample() for a in env.agents})
        _feed(h, out)
        _feed(h, {a: env.details(a) for a in env.possible_agents})
        _feed(h, env.state())
        world = env.unwrapped._scene.world
        _feed(h, [world.crowd.position, world.crowd.velocity, world.crowd.active])
    _feed(h, [[vars(c) for c in getattr(b, "contacts", [])] for b in env.unwrapped._backends])
    env.close()
    return h.hexdigest()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", choices=list(CASES), default=list(CASES))
    ap.add_argument("--steps-scale", type=float, default=1.0)
    args = ap.parse_args()
    for name in args.cases:
        config, steps = CASES[name]
        t0 = time.perf_counter()
        d = digest(config, max(1, int(steps * args.steps_scale)))
        print(f"{name:<24}{d}  ({time.perf_counter() - t0:.1f} s)", flush=True)


if __name__ == "__main__":
    main()
