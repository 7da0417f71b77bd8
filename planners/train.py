"""Training of the CVAE planner with the STL locomotion losses (the seed paper's Sec. II-D).

L = L0 + alpha_heading * L_dth + alpha_vel * L_vel, where L0 = kl_weight * KL (per-sample
mean) + endpoint loss + average-trajectory loss (PECNet's terms) and L_* = ReLU(-rho) of the
STL specifications (planners/stl.py). Practice that matters on ETH/UCY (the no-STL val loss
bottoms out after a few epochs): random rotation augmentation, early stopping on the val split
only (the test scene is never seen), small networks, and an optional linear alpha ramp.

Validation score per epoch: minADE over ``val_samples`` prior samples (fixed seed) plus, for
STL models, the alpha-weighted mean STL violation of those samples; the best epoch is kept.

Same seed, same thread count -> bitwise the same weights on CPU.

Example (a tiny synthetic crowd; real runs use `crowdsim train --holdout NAME`):
    >>> import numpy as np
    >>> from crowdsim.data import build_windows
    >>> from crowdsim.data.reader import Tracks
    >>> walk = np.stack([np.arange(30) * 0.4, np.zeros(30)], -1)[:, None]
    >>> w = build_windows([Tracks("walk", np.arange(30) * 10, np.array([1]), walk)])
    >>> small = {"decoder_hidden": [32], "ped_hidden": [16], "ego_hidden": [16]}
    >>> cfg = TrainConfig(epochs=2, model={**TrainConfig().model, **small})
    >>> result = train(cfg, w, w)
    >>> len(result.history), result.best_epoch in (1, 2)
    (2, True)
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, fields, replace

import torch

from crowdsim.data import Windows
from crowdsim.errors import UserError
from planners.cvae import CVAE, CVAEConfig
from planners.data import rotate, take, window_tensors
from planners.projection import project_paths
from planners.stl import ROBUSTNESS_METHODS, LocomotionSpecs, shrunk_limits
from robot.checks import check_choice, check_int, check_number
from robot.limits import DEFAULT_LIMITS, LocomotionLimits

TARGETS = ("raw", "compliant")


@dataclass(frozen=True)
class TrainConfig:
    """Everything that defines a training run (stored in the checkpoint)."""

    holdout: str = ""
    stl: bool = True
    alpha_heading: float = 1.0
    alpha_vel: float = 1.0
    alpha_ramp_epochs: int = 3  # alphas ramp linearly from 0 over these epochs (0 = off)
    stl_prior_samples: int = 1  # also apply the STL losses to this many prior samples
    target: str = "raw"  # reconstruct the "raw" future or its envelope-"compliant" projection
    stl_margin: float = 0.0  # hinge margin of the STL losses, as a fraction of v_max / dth_max
    # True: the margin is that fraction of each bound instead (v_sag, g(v) for v_lat, f(v) for
    # dth; planners.stl.shrunk_limits): with a region, F x v_max is most of g at speed
    stl_margin_per_bound: bool = False
    robustness: str = "exact"  # "exact" or "logsumexp"
    temperature: float = 20.0  # of the log-sum-exp min/max
    kl_weight: float = 0.02  # chosen on val minADE_20 (0.005 / 0.02 / 0.1 / 0.5 tried)
    endpoint_weight: float = 1.0
    traj_weight: float = 1.0
    epochs: int = 100  # maximum; early stopping usually ends sooner
    patience: int = 8
    batch_size: int = 256
    lr: float = 1e-3
    weight_decay: float = 0.0
    grad_clip: float = 5.0  # max gradient norm (atan2 makes heading gradients ~1/|step|)
    rotation_augment: bool = True
    # share of training windows whose ego history is replaced by standing still (all ego_past
    # = 0) with the real heading and future kept: teaches "from rest, walk toward the goal"
    rest_augmentation: float = 0.0
    # share of training windows whose ego history is slowed down (every past position scaled by
    # s ~ U(0, 1) about the current one) with heading and future kept: a robot that lags (from
    # rest, braking for someone) should plan the walk the scene asks for, not its own lag
    lag_augmentation: float = 0.0
    val_samples: int = 20
    sample_sigma: float = 1.0
    seed: int = 0
    threads: int = 1
    model: dict = field(default_factory=lambda: CVAEConfig().to_dict())

    def __post_init__(self) -> None:
        check_choice("target", self.target, TARGETS, error=UserError)
        check_choice("robustness", self.robustness, ROBUSTNESS_METHODS, error=UserError)
        for name in ("epochs", "batch_size", "val_samples", "threads"):
            check_int(name, getattr(self, name), low=1, error=UserError)
        for name in ("alpha_heading", "alpha_vel", "kl_weight", "lr", "stl_margin"):
            check_number(name, getattr(self, name), 0.0, error=UserError)
        check_number("rest_augmentation", self.rest_augmentation, 0.0, 1.0, error=UserError)
        check_number("lag_augmentation", self.lag_augmentation, 0.0, 1.0, error=UserError)

    @property
    def model_config(self) -> CVAEConfig:
        return CVAEConfig.from_dict(dict(self.model))

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> TrainConfig:
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in data.items() if k in names})

    def with_updates(self, **changes: object) -> TrainConfig:
        return replace(self, **changes)


@dataclass(frozen=True)
class EpochLog:
    epoch: int
    train_loss: float
    val_min_ade: float
    val_heading_violation: float
    val_velocity_violation: float
    val_score: float
    best: bool
    seconds: float


@dataclass
class TrainResult:
    model: CVAE
    config: TrainConfig
    history: list[EpochLog]
    best_epoch: int
    seconds: float
    cpu_seconds: float = 0.0  # process CPU time: the wall time on a dedicated core (1 thread)

    def metrics(self) -> dict:
        best = self.history[self.best_epoch - 1]
        return {
            "best_epoch": self.best_epoch,
            "epochs_run": len(self.history),
            "train_seconds": round(self.seconds, 2),
            "seconds_per_epoch": round(self.seconds / max(len(self.history), 1), 3),
            "train_cpu_seconds": round(self.cpu_seconds, 2),
            "val_min_ade": best.val_min_ade,
            "val_heading_violation": best.val_heading_violation,
            "val_velocity_violation": best.val_velocity_violation,
            "val_score": best.val_score,
        }


def kl_divergence(mu: torch.Tensor, logvar: torch.Tensor) -> torch.Tensor:
    """KL(q || N(0, I)) summed over latent dims, averaged over the batch (not a batch sum)."""
    return (-0.5 * (1 + logvar - mu.pow(2) - logvar.exp()).sum(-1)).mean()


def rest_augment(
    batch: dict[str, torch.Tensor], probability: float, gen: torch.Generator
) -> tuple[dict[str, torch.Tensor], torch.Tensor]:
    """Replace the ego history of a random share of windows by standing at the current position.

    Each window is chosen independently with ``probability`` (one draw from ``gen`` per window);
    a chosen window's ``ego_past`` becomes all zeros while its heading (the robot's facing, from
    the real past) and its future target stay. Returns the new batch and the (B,) bool mask.
    Humans who stand mostly keep standing, so without this a planner with an ego-history
    encoder plans near-zero speed for a robot starting from rest.
    """
    b = batch["goal"].shape[0]
    chosen = torch.rand(b, generator=gen) < probability
    out = dict(batch)
    out["ego_past"] = torch.where(
        chosen[:, None, None], torch.zeros_like(batch["ego_past"]), batch["ego_past"]
    )
    return out, chosen


def lag_augment(
    batch: dict[str, torch.Tensor], probability: float, gen: torch.Generator
) -> tuple[dict[str, torch.Tensor], torch.Tensor]:
    """Slow down the ego history of a random share of windows.

    Each window is chosen with ``probability`` (one draw from ``gen`` per window), then gets a
    factor s ~ U(0, 1) (one more draw per window): its ``ego_past`` (relative to the current
    position) becomes s times itself, the same path walked at s times the speed, while its
    heading and future target stay. In closed loop the ego history is the robot's own, which
    lags the crowd's pace after a start from rest or a stop for someone; a planner that only
    continues its own past keeps that lag. Returns the new batch and the (B,) factors (1 where
    not chosen).
    """
    b = batch["goal"].shape[0]
    chosen = torch.rand(b, generator=gen) < probability
    factor = torch.where(chosen, torch.rand(b, generator=gen), torch.ones(b))
    out = dict(batch)
    out["ego_past"] = batch["ego_past"] * factor[:, None, None]
    return out, factor


def reconstruction_losses(
    pred: torch.Tensor, future: torch.Tensor, scale: float
) -> tuple[torch.Tensor, torch.Tensor]:
    """(endpoint, average-trajectory) squared errors in network units, batch means."""
    err = (pred - future) / scale
    sq = err.pow(2).sum(-1)  # (B, 8)
    return sq[:, -1].mean(), sq.mean()


class Trainer:
    """One training run; :meth:`run` returns the best-on-val network."""

    def __init__(
        self,
        config: TrainConfig,
        train: Windows,
        val: Windows,
        limits: LocomotionLimits = DEFAULT_LIMITS,
    ) -> None:
        if len(train) == 0:
            raise UserError("no training windows (each needs 16 consecutive frames)")
        if len(val) == 0:
            raise UserError("no validation windows (each needs 16 consecutive frames)")
        self.config = config
        self.limits = limits
        self.train_data = window_tensors(train)
        self.val_data = window_tensors(val)
        if config.target == "compliant":
            # projection commutes with the rotation augmentation (heading rotates along)
            for data, w in ((self.train_data, train), (self.val_data, val)):
                target = project_paths(w.future, w.heading, limits)
                data["future"] = torch.from_numpy(target.astype("float32"))
        self.specs = LocomotionSpecs(limits, config.robustness, config.temperature)
        # per-bound margins: the specs of the shrunk envelope, hinge at 0
        self.margin_specs = (
            LocomotionSpecs(
                shrunk_limits(limits, config.stl_margin), config.robustness, config.temperature
            )
            if config.stl_margin_per_bound
            else None
        )
        # validation always measures with the exact robustness
        self.eval_specs = LocomotionSpecs(limits, "exact")

    def alphas(self, epoch: int) -> tuple[float, float]:
        c = self.config
        if not c.stl:
            return 0.0, 0.0
        ramp = 1.0 if c.alpha_ramp_epochs <= 0 else min(1.0, epoch / c.alpha_ramp_epochs)
        return c.alpha_heading * ramp, c.alpha_vel * ramp

    def step_loss(
        self,
        model: CVAE,
        batch: dict[str, torch.Tensor],
        gen: torch.Generator,
        alphas: tuple[float, float],
    ) -> torch.Tensor:
        c = self.config
        env = model.environment(batch)
        mu, logvar = model.posterior(env, batch["future"])
        eps = torch.randn(mu.shape, generator=gen)
        z = mu + eps * torch.exp(0.5 * logvar)
        pred = model.decode(env, z)
        endpoint, traj = reconstruction_losses(pred, batch["future"], model.config.position_scale)
        loss = c.kl_weight * kl_divergence(mu, logvar) + c.endpoint_weight * endpoint
        loss = loss + c.traj_weight * traj
        if alphas[0] > 0 or alphas[1] > 0:
            paths = [pred]
            for _ in range(c.stl_prior_samples):
                z_prior = torch.randn(mu.shape, generator=gen) * c.sample_sigma
                paths.append(model.decode(env, z_prior))
            paths_t = torch.stack(paths, 1)  # (B, 1 + P, 8, 2)
            heading = batch["heading"][:, None].expand(paths_t.shape[:2])
            if self.margin_specs is not None:
                rho = self.margin_specs.robustness(paths_t, heading)
                m_vel = m_dth = 0.0
            else:
                rho = self.specs.robustness(paths_t, heading)
                # ReLU(m - rho): m > 0 keeps plans strictly inside the envelope, not on its edge
                m_vel = c.stl_margin * self.limits.v_sag_max
                m_dth = c.stl_margin * self.limits.dth_max
            l_dth = torch.relu(m_dth - rho["heading"]).mean()
            l_vel = torch.relu(m_vel - rho["velocity"]).mean()
            loss = loss + alphas[0] * l_dth + alphas[1] * l_vel
        return loss

    @torch.no_grad()
    def validate(self, model: CVAE, epoch: int) -> tuple[float, float, float]:
        """(minADE_K, mean heading violation, mean velocity violation) on val, fixed seed."""
        c = self.config
        model.eval()
        gen = torch.Generator().manual_seed(c.seed + 7919)
        n = self.val_data["goal"].shape[0]
        ade_sum = h_sum = v_sum = 0.0
        for lo in range(0, n, 1024):
            batch = take(self.val_data, slice(lo, lo + 1024))
            b = batch["goal"].shape[0]
            env = model.environment(batch)
            z = torch.randn(b, c.val_samples, model.config.z_dim, generator=gen) * c.sample_sigma
            paths = model.decode_samples(env, z)
            err = torch.linalg.vector_norm(paths - batch["future"][:, None], dim=-1).mean(-1)
            ade_sum += float(err.min(1).values.sum())
            viol = self.eval_specs.losses(paths, batch["heading"][:, None].expand(b, c.val_samples))
            h_sum += float(viol["heading"].mean(1).sum())
            v_sum += float(viol["velocity"].mean(1).sum())
        model.train()
        return ade_sum / n, h_sum / n, v_sum / n

    def run(self, progress: Callable[[EpochLog], None] | None = None) -> TrainResult:
        c = self.config
        previous_threads = torch.get_num_threads()
        torch.set_num_threads(c.threads)
        try:
            return self._run(progress)
        finally:
            torch.set_num_threads(previous_threads)

    def _run(self, progress: Callable[[EpochLog], None] | None) -> TrainResult:
        c = self.config
        torch.manual_seed(c.seed)  # parameter initialisation
        model = CVAE(c.model_config)
        model.train()
        opt = torch.optim.Adam(model.parameters(), lr=c.lr, weight_decay=c.weight_decay)
        gen = torch.Generator().manual_seed(c.seed)
        n = self.train_data["goal"].shape[0]
        best_score, best_state, best_epoch = math.inf, None, 0
        history: list[EpochLog] = []
        start, cpu_start = time.perf_counter(), time.process_time()
        stale = 0
        for epoch in range(1, c.epochs + 1):
            t0 = time.perf_counter()
            alphas = self.alphas(epoch)
            order = torch.randperm(n, generator=gen)
            total, count = 0.0, 0
            for lo in range(0, n, c.batch_size):
                batch = take(self.train_data, order[lo : lo + c.batch_size])
                if c.rotation_augment:
                    angle = torch.rand(batch["goal"].shape[0], generator=gen) * (2 * math.pi)
                    batch = rotate(batch, angle)
                if c.rest_augmentation > 0:  # no draw when off: old runs stay bitwise the same
                    batch, _ = rest_augment(batch, c.rest_augmentation, gen)
                if c.lag_augmentation > 0:  # after the rest draw: runs without it stay the same
                    batch, _ = lag_augment(batch, c.lag_augmentation, gen)
                loss = self.step_loss(model, batch, gen, alphas)
                opt.zero_grad(set_to_none=True)
                loss.backward()
                if c.grad_clip > 0:
                    torch.nn.utils.clip_grad_norm_(model.parameters(), c.grad_clip)
                opt.step()
                total += float(loss.detach()) * batch["goal"].shape[0]
                count += batch["goal"].shape[0]
            ade, h_viol, v_viol = self.validate(model, epoch)
            # select on the full objective's alphas (not the ramped ones)
            score = ade + (c.alpha_heading * h_viol + c.alpha_vel * v_viol if c.stl else 0.0)
            is_best = score < best_score
            if is_best:
                best_score, best_epoch, stale = score, epoch, 0
                best_state = {k: v.detach().clone() for k, v in model.state_dict().items()}
            else:
                stale += 1
            log = EpochLog(
                epoch, total / count, ade, h_viol, v_viol, score, is_best, time.perf_counter() - t0
            )
            history.append(log)
            if progress is not None:
                progress(log)
            # the ramp must finish before early stopping may end the run
            if stale >= c.patience and epoch > c.alpha_ramp_epochs:
                break
        assert best_state is not None
        model.load_state_dict(best_state)
        model.eval()
        return TrainResult(
            model,
            c,
            history,
            best_epoch,
            time.perf_counter() - start,
            time.process_time() - cpu_start,
        )


def train(
    config: TrainConfig,
    train_windows: Windows,
    val_windows: Windows,
    progress: Callable[[EpochLog], None] | None = None,
    limits: LocomotionLimits = DEFAULT_LIMITS,
) -> TrainResult:
    """Train one CVAE planner; the returned model is the best epoch on ``val_windows``."""
    return Trainer(config, train_windows, val_windows, limits).run(progress)
