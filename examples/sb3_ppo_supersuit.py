"""PPO from Stable-Baselines3 on crowdsim through SuperSuit, the PettingZoo tutorial route.

The parallel env (flat observations, normalised actions, bounded reward) becomes a vector env
of its agents (``pettingzoo_env_to_vec_env_v1``), copies of it run in ``--envs`` worker
processes (``concat_vec_envs_v1``; the env pickles), and one shared PPO policy learns on all.

    python examples/sb3_ppo_supersuit.py --timesteps 200000 --envs 4 --save ppo_crowdsim.zip
    python examples/sb3_ppo_supersuit.py --ci     # the short form CI runs (seconds)
"""

from __future__ import annotations

import argparse

import supersuit as ss
from stable_baselines3 import PPO
from stable_baselines3.common.utils import set_random_seed
from stable_baselines3.common.vec_env import VecMonitor

import crowdsim


def make_vec_env(envs: int, seed: int, **config: object):  # noqa: ANN201 - an SB3 VecEnv
    env = crowdsim.parallel_env(flatten_observation=True, normalize_actions=True,
                                reward_scale="bounded", **config)  # fmt: skip
    vec = ss.pettingzoo_env_to_vec_env_v1(env)
    vec = ss.concat_vec_envs_v1(vec, envs, num_cpus=envs, base_class="stable_baselines3")
    # SuperSuit's SB3 adapter cannot take VecEnv.seed(); its inner vector env seeds worker i
    # with seed + i, and later resets continue each worker's own stream
    vec.venv.reset(seed=seed)
    return VecMonitor(vec)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--timesteps", type=int, default=200_000)
    ap.add_argument("--envs", type=int, default=2, help="worker processes, one env each")
    ap.add_argument("--n-steps", type=int, default=256, help="PPO rollout length per env")
    ap.add_argument("--backend", default="lip")
    ap.add_argument("--peds", type=int, default=12)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--save", default=None, help="write the trained model here (.zip)")
    ap.add_argument("--ci", action="store_true", help="one short PPO update (CI)")
    args = ap.parse_args()
    if args.ci:
        args.timesteps, args.n_steps, args.envs = 64, 32, 2
    vec = make_vec_env(args.envs, args.seed, backend=args.backend, n_pedestrians=args.peds,
                       max_steps=100)  # fmt: skip
    try:
        set_random_seed(args.seed)  # torch and numpy of the learner (the envs: above)
        model = PPO("MlpPolicy", vec, n_steps=args.n_steps, batch_size=min(64, args.n_steps),
                    device="cpu", verbose=0 if args.ci else 1)  # fmt: skip
        model.learn(total_timesteps=args.timesteps)
        if args.save:
            model.save(args.save)
        print(f"trained PPO for {model.num_timesteps} steps on {args.envs} processes")
    finally:
        vec.close()


if __name__ == "__main__":
    main()
