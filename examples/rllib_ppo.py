"""Multi-agent PPO from RLlib on crowdsim, on a local Ray cluster or an existing one.

Every agent (robots, and pedestrian agents if any) maps to one shared policy; rollouts come
from ``--env-runners`` Ray actors, each building its own env through RLlib's own
``ParallelPettingZooEnv``. ``--ray-address`` joins a running cluster (``ray start --head`` or
``auto``); without it a local one is started with ``--env-runners + 1`` CPUs.

    python examples/rllib_ppo.py --iterations 50 --env-runners 4 --ray-address auto
    python examples/rllib_ppo.py --ci     # one tiny training iteration, 2 env runners (CI)
"""

from __future__ import annotations

import argparse
import os

import ray
from ray.rllib.algorithms.ppo import PPOConfig
from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv
from ray.tune.registry import register_env

import crowdsim


def env_creator(config: dict) -> ParallelPettingZooEnv:
    return ParallelPettingZooEnv(crowdsim.parallel_env(**config))


def build_config(args: argparse.Namespace) -> PPOConfig:
    env_config = {
        "backend": args.backend, "n_pedestrians": args.peds, "n_robots": args.robots,
        "max_steps": args.max_steps, "flatten_observation": True, "flatten_action": True,
        "normalize_actions": True,
        "reward_scale": "bounded", "keep_agents": True,
    }  # fmt: skip
    return (
        PPOConfig()
        .environment("crowdsim", env_config=env_config)
        .framework("torch")
        .env_runners(num_env_runners=args.env_runners, rollout_fragment_length=args.fragment,
                     num_cpus_per_env_runner=1)  # fmt: skip
        .learners(num_learners=0)
        .training(train_batch_size=args.batch, minibatch_size=min(args.batch, 128),
                  num_epochs=args.epochs)  # fmt: skip
        .multi_agent(policies={"shared"}, policy_mapping_fn=lambda agent_id, *_, **__: "shared")
        .debugging(seed=args.seed)
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iterations", type=int, default=20)
    ap.add_argument("--env-runners", type=int, default=2)
    ap.add_argument("--ray-address", default=None, help="a running cluster (default: local)")
    ap.add_argument("--backend", default="lip")
    ap.add_argument("--peds", type=int, default=12)
    ap.add_argument("--robots", type=int, default=1)
    ap.add_argument("--max-steps", type=int, default=100)
    ap.add_argument("--fragment", type=int, default=100, help="env steps per runner and batch")
    ap.add_argument("--batch", type=int, default=2000)
    ap.add_argument("--epochs", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--ci", action="store_true", help="one tiny iteration on 2 env runners")
    args = ap.parse_args()
    if args.ci:
        args.iterations, args.env_runners, args.max_steps = 1, 2, 10
        args.fragment, args.batch, args.epochs, args.peds = 10, 20, 1, 4
    if args.ray_address:
        ray.init(address=args.ray_address)
    else:
        # the workers import crowdsim from wherever this process does
        paths = {"PYTHONPATH": os.environ.get("PYTHONPATH", "")}
        ray.init(num_cpus=args.env_runners + 1, include_dashboard=False,
                 runtime_env={"env_vars": paths})  # fmt: skip
    register_env("crowdsim", env_creator)
    algo = build_config(args).build_algo()
    try:
        for i in range(args.iterations):
            result = algo.train()
            runners = result.get("env_runners", {})
            steps = runners.get("num_env_steps_sampled_lifetime", "?")
            ret = runners.get("episode_return_mean", float("nan"))
            print(f"iteration {i + 1}: env steps {steps}, mean episode return {ret}")
    finally:
        algo.stop()
        ray.shutdown()


if __name__ == "__main__":
    main()
