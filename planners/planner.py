"""The inference side of the CVAE planner: observation dict -> K paths per robot.

Example:
    >>> from planners import load_planner, weights_path
    >>> planner = load_planner(weights_path("zara1_stl"))
    >>> obs = planner.example_observation(batch=4)
    >>> planner.plan(obs).shape, planner.plan(obs, samples=20, seed=1).shape
    ((4, 1, 8, 2), (4, 20, 8, 2))
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
import torch

from crowdsim.data import PAST_LEN
from crowdsim.errors import UserError
from planners.checkpoint import Checkpoint, load_checkpoint
from planners.cvae import CVAE, OBSERVATION_KEYS, example_inputs
from planners.stl import LocomotionSpecs
from robot.limits import DEFAULT_LIMITS, LocomotionLimits

SELECTIONS = ("all", "best_of_k")


def as_batch(observation: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Check an observation dict and give it a leading batch axis if it has none."""
    missing = [k for k in OBSERVATION_KEYS if k not in observation]
    if missing:
        raise UserError(f"observation lacks keys {missing}; expected {list(OBSERVATION_KEYS)}")
    obs = {k: np.asarray(observation[k]) for k in OBSERVATION_KEYS}
    if obs["ego_past"].ndim == 2:  # a single robot
        obs = {k: v[None] for k, v in obs.items()}
    b = obs["ego_past"].shape[0]
    # the env's layout (crowdsim.obs_spec): heading (1,) and a float 0/1 mask per agent
    if obs["heading"].shape == (b, 1):
        obs["heading"] = obs["heading"][:, 0]
    obs["neighbour_mask"] = obs["neighbour_mask"].astype(bool, copy=False)
    expected = {
        "ego_past": (b, PAST_LEN, 2),
        "goal": (b, 2),
        "heading": (b,),
    }
    for key, shape in expected.items():
        if obs[key].shape != shape:
            raise UserError(f"observation[{key!r}] has shape {obs[key].shape}; expected {shape}")
    nb, nm = obs["neighbours"], obs["neighbour_mask"]
    if nb.ndim != 4 or nb.shape[0] != b or nb.shape[2:] != (PAST_LEN, 2):
        raise UserError(
            f"observation['neighbours'] has shape {nb.shape}; expected ({b}, M, {PAST_LEN}, 2)"
        )
    if nm.shape != nb.shape[:3]:
        raise UserError(
            f"observation['neighbour_mask'] has shape {nm.shape}; expected {nb.shape[:3]}"
        )
    return obs


def trim_neighbours(obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Drop trailing neighbour slots that are empty for the whole batch (they add nothing)."""
    present = obs["neighbour_mask"].any(axis=(0, 2))
    used = int(np.flatnonzero(present)[-1]) + 1 if present.any() else 1
    if used == present.shape[0]:
        return obs
    out = dict(obs)
    out["neighbours"] = obs["neighbours"][:, :used]
    out["neighbour_mask"] = obs["neighbour_mask"][:, :used]
    return out


def to_tensors(obs: Mapping[str, np.ndarray]) -> dict[str, torch.Tensor]:
    return {
        k: torch.from_numpy(
            np.ascontiguousarray(v, dtype=bool if k == "neighbour_mask" else np.float32)
        )
        for k, v in obs.items()
    }


class CVAEPlanner:
    """Samples K paths (B, K, 8, 2) relative to each robot from the trained CVAE.

    ``samples=1`` decodes z = 0 (the deterministic plan). ``samples=K > 1`` draws z ~
    N(0, sigma^2 I) from a generator seeded with ``seed`` (same seed, same paths).
    ``select="best_of_k"`` returns the single best of the K samples per robot: highest goal
    progress among those that satisfy both STL specs (else the least violating one).
    """

    name = "cvae"
    selections = SELECTIONS  # plan(select=...): the runner asks for best_of_k through this

    def __init__(
        self,
        model: CVAE,
        *,
        sample_sigma: float = 1.0,
        limits: LocomotionLimits = DEFAULT_LIMITS,
        info: Checkpoint | None = None,
    ) -> None:
        self.model = model.eval()
        self.config = model.config
        self.sample_sigma = float(sample_sigma)
        self.limits = limits
        self.info = info
        self._specs: LocomotionSpecs | None = None
        self._gen = torch.Generator()

    @property
    def specs(self) -> LocomotionSpecs:
        """The STL specifications of its envelope (rebuilt when ``limits`` is replaced)."""
        if self._specs is None or self._specs.limits is not self.limits:
            self._specs = LocomotionSpecs(self.limits)
        return self._specs

    @staticmethod
    def example_observation(batch: int = 1, seed: int = 0) -> dict[str, np.ndarray]:
        """A valid observation for ``batch`` robots (walking +x, goal 8 m ahead)."""
        return example_inputs(batch, seed)

    def latents(self, batch: int, samples: int, seed: int | None) -> torch.Tensor:
        if samples == 1:
            return torch.zeros(batch, 1, self.config.z_dim)
        self._gen.manual_seed(0 if seed is None else int(seed))  # reused: cheaper than a new one
        z = torch.randn(batch, samples, self.config.z_dim, generator=self._gen)
        return z if self.sample_sigma == 1.0 else z * self.sample_sigma

    def plan_tensor(
        self, obs: dict[str, torch.Tensor], samples: int, seed: int | None
    ) -> torch.Tensor:
        """Paths (B, K, 8, 2) from tensors, no checks (the fast path used by evaluation)."""
        env = self.model.environment(obs)
        return self.model.decode_samples(env, self.latents(env.shape[0], samples, seed))

    def plan(
        self,
        observation: Mapping[str, np.ndarray],
        samples: int = 1,
        seed: int | None = 0,
        select: str = "all",
    ) -> np.ndarray:
        """Paths (B, K, 8, 2) in metres relative to each robot (K = 1 for best_of_k)."""
        if samples < 1:
            raise UserError(f"samples must be >= 1, got {samples}")
        if select not in SELECTIONS:
            raise UserError(f"unknown selection {select!r}; allowed: {SELECTIONS}")
        obs = trim_neighbours(as_batch(observation))
        with torch.inference_mode():
            tens = to_tensors(obs)
            paths = self.plan_tensor(tens, samples, seed)
            if select == "best_of_k" and samples > 1:
                paths = self._best_of_k(paths, tens["goal"], tens["heading"])
        return paths.numpy()

    def _best_of_k(
        self, paths: torch.Tensor, goal: torch.Tensor, heading: torch.Tensor
    ) -> torch.Tensor:
        b, k = paths.shape[:2]
        rho = self.specs.margins(paths, heading[:, None].expand(b, k))
        worst = torch.minimum(rho["velocity"], rho["heading"])
        start = torch.linalg.vector_norm(goal, dim=-1)[:, None]
        progress = start - torch.linalg.vector_norm(paths[:, :, -1] - goal[:, None], dim=-1)
        # compliant paths first, ranked by progress; otherwise the least violating one
        score = torch.where(worst >= 0, progress, worst - 1e3)
        best = score.argmax(dim=1)
        return paths[torch.arange(b), best][:, None]


def load_planner(path: str | Path, sample_sigma: float | None = None) -> CVAEPlanner:
    """Load a CVAE planner checkpoint (``torch.load(weights_only=True)``)."""
    ckpt = load_checkpoint(path)
    sigma = sample_sigma if sample_sigma is not None else ckpt.train_config.get("sample_sigma", 1.0)
    return CVAEPlanner(ckpt.model, sample_sigma=float(sigma), info=ckpt)
