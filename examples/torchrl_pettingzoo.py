"""crowdsim in TorchRL: ``PettingZooWrapper`` around the parallel env, its specs checked, a
rollout collected (the start of any TorchRL multi-agent pipeline, e.g. MAPPO).

Robots share one group ("digit"), pedestrian agents another ("ped"); ``use_mask=True``
because agents leave the episode at different times (or pass ``keep_agents=True``).

    python examples/torchrl_pettingzoo.py --steps 100 --robots 2 --pedestrian-agents 2
    python examples/torchrl_pettingzoo.py --ci     # the short form CI runs (seconds)
"""

from __future__ import annotations

import argparse

import torch
from torchrl.envs.libs.pettingzoo import PettingZooWrapper
from torchrl.envs.utils import check_env_specs

import crowdsim


def make_env(robots: int, pedestrian_agents: int, max_steps: int, **config: object):  # noqa: ANN201
    env = crowdsim.parallel_env(n_robots=robots, pedestrian_agents=pedestrian_agents,
                                max_steps=max_steps, flatten_observation=True,
                                normalize_actions=True, reward_scale="bounded",
                                **config)  # fmt: skip
    return PettingZooWrapper(env=env, use_mask=True, categorical_actions=False, device="cpu")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--robots", type=int, default=2)
    ap.add_argument("--pedestrian-agents", type=int, default=2)
    ap.add_argument("--backend", default="lip")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--ci", action="store_true", help="a short rollout (CI)")
    args = ap.parse_args()
    if args.ci:
        args.steps = 8
    env = make_env(args.robots, args.pedestrian_agents, args.steps, backend=args.backend)
    env.set_seed(args.seed)
    torch.manual_seed(args.seed)
    check_env_specs(env, seed=args.seed)
    rollout = env.rollout(args.steps, break_when_any_done=False)
    for group in env.group_map:
        reward = rollout["next", group, "reward"]
        print(f"{group}: rollout {tuple(reward.shape)}, mean reward {reward.mean().item():.3f}")
    env.close()


if __name__ == "__main__":
    main()
