"""The CVAE social path planner network (the seed paper's Sec. II-B, after PECNet).

E_ped encodes each neighbour's past 8 positions (and which frames were observed); the
features of all present neighbours are summed. E_goal encodes the goal G. F_env is their
concatenation, plus (beyond the paper, on by default) E_ego's code of the robot's own past 8
positions and its current heading: without it the network cannot know the heading the STL
heading spec is measured from (``ego_past=False``: the heading only, so that the plan's pace
does not continue a robot's own lag; the shipped ``univ_stl`` / ``zara1_stl``). E_traj
encodes the ground-truth future (training only); E_latent maps [F_env, E_traj] to (mu,
logvar); D_latent maps [F_env, z] to the 8 future positions. All
sub-networks are ReLU MLPs; their sizes live in :class:`CVAEConfig`, which is stored inside
every checkpoint.

Positions are divided by ``config.position_scale`` inside the network (PECNet's data scale).

Example:
    >>> import torch
    >>> net = CVAE(CVAEConfig())
    >>> obs = {k: torch.as_tensor(v) for k, v in example_inputs(3).items()}
    >>> net.decode(net.environment(obs), torch.zeros(3, net.config.z_dim)).shape
    torch.Size([3, 8, 2])
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from crowdsim.data import FRAME_DT, FUTURE_LEN, MAX_NEIGHBOURS, PAST_LEN
from crowdsim.errors import CheckpointError

OBSERVATION_KEYS = ("ego_past", "neighbours", "neighbour_mask", "goal", "heading")


@dataclass(frozen=True)
class CVAEConfig:
    """Sizes and options of the network (plain numbers/lists: checkpoint-safe)."""

    ego_history: bool = True  # beyond the paper: encode the robot's own past 8 positions
    # False: E_ego sees the current heading only, not the past positions.  In closed loop the
    # past is the robot's own, which its start from rest and every stop slow down; a planner
    # that reads its pace from that past continues the robot's lag (docs/planner.md)
    ego_past: bool = True
    ped_hidden: tuple[int, ...] = (128, 64)
    ped_dim: int = 32
    goal_hidden: tuple[int, ...] = (16,)  # PECNet's destination encoder [8, 16]
    goal_dim: int = 16
    ego_hidden: tuple[int, ...] = (128, 64)
    ego_dim: int = 32
    traj_hidden: tuple[int, ...] = (128, 64)
    traj_dim: int = 32
    latent_hidden: tuple[int, ...] = (64, 64)  # PECNet's latent encoder [8, 50]
    z_dim: int = 16  # PECNet's zdim
    decoder_hidden: tuple[int, ...] = (256, 256)
    position_scale: float = 2.0  # m per network unit
    past_len: int = PAST_LEN
    future_len: int = FUTURE_LEN

    @property
    def env_dim(self) -> int:
        return self.ped_dim + self.goal_dim + (self.ego_dim if self.ego_history else 0)

    def to_dict(self) -> dict:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, data: dict) -> CVAEConfig:
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise CheckpointError(f"unknown model config keys {unknown}; allowed: {sorted(names)}")
        values = {k: tuple(v) if isinstance(v, list) else v for k, v in data.items()}
        config = cls(**values)
        config.check()
        return config

    def check(self) -> None:
        """Refuse sizes that cannot be a planner of ours before any tensor is allocated.

        Widths are integers in [1, MAX_WIDTH], at most MAX_LAYERS hidden layers per MLP (a
        stored config asking for 1e6-wide layers would try to allocate terabytes); the
        horizons are the observation's (PAST_LEN, FUTURE_LEN); the scale a positive number.
        """
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name.endswith("_hidden"):
                if not isinstance(value, tuple) or len(value) > MAX_LAYERS:
                    raise CheckpointError(
                        f"model config {f.name}: expected a list of at most {MAX_LAYERS} widths"
                    )
                for width in value:
                    _check_width(f.name, width)
            elif f.name.endswith("_dim"):
                _check_width(f.name, value)
        for name in ("ego_history", "ego_past"):
            if not isinstance(getattr(self, name), bool):
                raise CheckpointError(f"model config {name} {getattr(self, name)!r}: expected bool")
        if (self.past_len, self.future_len) != (PAST_LEN, FUTURE_LEN):
            raise CheckpointError(
                f"model config past_len/future_len {self.past_len}/{self.future_len}: "
                f"this crowdsim observes {PAST_LEN} past and plans {FUTURE_LEN} future frames"
            )
        scale = self.position_scale
        if isinstance(scale, bool) or not isinstance(scale, int | float) or not 0 < scale < 1e3:
            raise CheckpointError(f"model config position_scale {scale!r}: expected (0, 1000) m")


MAX_WIDTH = 4096  # units per layer: 16x the widest layer we train
MAX_LAYERS = 8  # hidden layers per MLP


def _check_width(name: str, width: object) -> None:
    if isinstance(width, bool) or not isinstance(width, int) or not 1 <= width <= MAX_WIDTH:
        raise CheckpointError(
            f"model config {name}: width {width!r}; expected an integer in [1, {MAX_WIDTH}]"
        )


def mlp(sizes: tuple[int, ...] | list[int], last_relu: bool = False) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2 or last_relu:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


def run_mlp(seq: nn.Sequential, x: torch.Tensor) -> torch.Tensor:
    """Apply an :func:`mlp` functionally (skips per-module call overhead: inference is ~us)."""
    for layer in seq:
        x = F.linear(x, layer.weight, layer.bias) if isinstance(layer, nn.Linear) else F.relu(x)
    return x


class CVAE(nn.Module):
    """E_ped, E_goal, (E_ego), E_traj, E_latent, D_latent."""

    def __init__(self, config: CVAEConfig) -> None:
        super().__init__()
        self.config = c = config
        self.e_ped = mlp((3 * c.past_len, *c.ped_hidden, c.ped_dim), last_relu=True)
        self.e_goal = mlp((2, *c.goal_hidden, c.goal_dim), last_relu=True)
        self.e_ego = (
            mlp(
                ((2 * c.past_len if c.ego_past else 0) + 2, *c.ego_hidden, c.ego_dim),
                last_relu=True,
            )
            if c.ego_history
            else None
        )
        self.e_traj = mlp((2 * c.future_len, *c.traj_hidden, c.traj_dim), last_relu=True)
        self.e_latent = mlp((c.env_dim + c.traj_dim, *c.latent_hidden, 2 * c.z_dim))
        self.d_latent = mlp((c.env_dim + c.z_dim, *c.decoder_hidden, 2 * c.future_len))

    def environment(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        """F_env (B, env_dim) from an observation batch (tensors, float32)."""
        s = 1.0 / self.config.position_scale
        nb = obs["neighbours"] * s  # (B, M, 8, 2)
        mask = obs["neighbour_mask"].to(nb.dtype)  # (B, M, 8)
        b, m = nb.shape[:2]
        ped_in = torch.cat([nb.reshape(b, m, -1), mask], -1)
        present = mask[..., -1:]  # a neighbour counts when observed at t
        ped = (run_mlp(self.e_ped, ped_in) * present).sum(1)
        parts = [ped, run_mlp(self.e_goal, obs["goal"] * s)]
        if self.e_ego is not None:
            # the current heading explicitly: from positions alone it is ill-conditioned when
            # the robot moves slowly, and the STL heading spec is measured from it
            h = obs["heading"]
            ego_in = [torch.cos(h)[:, None], torch.sin(h)[:, None]]
            if self.config.ego_past:
                ego_in.insert(0, obs["ego_past"].reshape(b, -1) * s)
            parts.append(run_mlp(self.e_ego, torch.cat(ego_in, -1)))
        return torch.cat(parts, -1)

    def posterior(
        self, env: torch.Tensor, future: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """(mu, logvar) of q(z | F_env, future); ``future`` (B, 8, 2) in metres."""
        code = run_mlp(
            self.e_traj, future.reshape(future.shape[0], -1) / self.config.position_scale
        )
        out = run_mlp(self.e_latent, torch.cat([env, code], -1))
        return out[:, : self.config.z_dim], out[:, self.config.z_dim :]

    def decode(self, env: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """Future positions (B, 8, 2) in metres from F_env (B, E) and z (B, Z)."""
        out = run_mlp(self.d_latent, torch.cat([env, z], -1))
        return out.reshape(-1, self.config.future_len, 2) * self.config.position_scale

    def decode_samples(self, env: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """Paths (B, K, 8, 2) from F_env (B, E) and K latents per window z (B, K, Z).

        Same result as :meth:`decode` on the repeated F_env, but the first decoder layer's
        F_env part is computed once per window rather than K times (inference speed).
        """
        first = self.d_latent[0]
        e = env.shape[-1]
        h = F.linear(env, first.weight[:, :e], first.bias)[:, None]  # (B, 1, H)
        h = F.relu(h + F.linear(z, first.weight[:, e:]))  # (B, K, H)
        out = run_mlp(self.d_latent[2:], h)
        b, k = z.shape[:2]
        return out.reshape(b, k, self.config.future_len, 2) * self.config.position_scale


def example_inputs(batch: int = 1, seed: int = 0) -> dict[str, np.ndarray]:
    """A valid observation batch: walking along +x at 1 m/s, a goal 8 m ahead, 2 neighbours."""
    rng = np.random.default_rng(seed)
    steps = np.arange(-PAST_LEN + 1, 1, dtype=np.float32)[:, None]
    ego_past = np.repeat((steps * np.array([FRAME_DT, 0.0], np.float32))[None], batch, 0)
    neighbours = np.zeros((batch, MAX_NEIGHBOURS, PAST_LEN, 2), np.float32)
    mask = np.zeros((batch, MAX_NEIGHBOURS, PAST_LEN), bool)
    start = rng.uniform(-3.0, 3.0, size=(batch, 2, 2)).astype(np.float32)
    velocity = rng.uniform(-0.5, 0.5, size=(batch, 2, 2)).astype(np.float32)
    neighbours[:, :2] = start[:, :, None] + steps[None, None] * velocity[:, :, None] * FRAME_DT
    mask[:, :2] = True
    return {
        "ego_past": ego_past,
        "neighbours": neighbours,
        "neighbour_mask": mask,
        "goal": np.repeat(np.array([[8.0, 0.0]], np.float32), batch, 0),
        "heading": np.zeros(batch, np.float32),
    }
