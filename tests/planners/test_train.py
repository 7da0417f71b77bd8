import numpy as np
import pytest
import torch

from crowdsim.errors import UserError
from planners.cvae import CVAEConfig
from planners.data import window_tensors
from planners.planner import CVAEPlanner
from planners.train import TrainConfig, kl_divergence, lag_augment, rest_augment, train

TINY_MODEL = CVAEConfig(
    ped_hidden=(16,), ego_hidden=(16,), traj_hidden=(16,), latent_hidden=(16,),
    decoder_hidden=(32,), ped_dim=8, ego_dim=8, traj_dim=8, goal_dim=8, z_dim=4,
).to_dict()  # fmt: skip


def tiny_config(**changes) -> TrainConfig:
    base = TrainConfig(epochs=4, batch_size=32, val_samples=4, model=TINY_MODEL, patience=10)
    return base.with_updates(**changes)


def test_kl_is_a_per_sample_mean():
    mu = torch.ones(10, 4)
    assert float(kl_divergence(mu, torch.zeros(10, 4))) == pytest.approx(2.0)  # 0.5 * 4 dims


def test_training_smoke_on_a_synthetic_crowd(tiny_windows):
    train_w, val_w = tiny_windows
    assert len(train_w) > 50 and len(val_w) > 20
    logs = []
    result = train(tiny_config(alpha_ramp_epochs=0), train_w, val_w, progress=logs.append)
    assert [log.epoch for log in logs] == [1, 2, 3, 4]
    assert all(np.isfinite(log.train_loss) for log in logs)
    assert logs[-1].train_loss < logs[0].train_loss  # it learns something
    best = min(logs, key=lambda log: log.val_score)
    assert result.best_epoch == best.epoch and best.best
    paths = CVAEPlanner(result.model).plan(val_w.subset(slice(0, 3)).observation(), samples=5)
    assert paths.shape == (3, 5, 8, 2) and np.isfinite(paths).all()
    m = result.metrics()
    assert m["best_epoch"] == result.best_epoch and m["epochs_run"] == 4


def test_training_is_bitwise_deterministic_per_seed(tiny_windows):
    train_w, val_w = tiny_windows
    cfg = tiny_config(epochs=2, robustness="logsumexp")
    a, b = train(cfg, train_w, val_w), train(cfg, train_w, val_w)
    c = train(cfg.with_updates(seed=1), train_w, val_w)
    for key, value in a.model.state_dict().items():
        assert torch.equal(value, b.model.state_dict()[key]), key
    assert [h.train_loss for h in a.history] == [h.train_loss for h in b.history]
    assert not all(torch.equal(v, c.model.state_dict()[k]) for k, v in a.model.state_dict().items())


def test_stl_losses_lower_violation_on_the_training_crowd(tiny_windows):
    train_w, val_w = tiny_windows
    free = train(tiny_config(stl=False, epochs=6), train_w, val_w)
    safe = train(
        tiny_config(stl=True, alpha_heading=20.0, alpha_vel=20.0, epochs=6), train_w, val_w
    )
    best = lambda r: r.history[r.best_epoch - 1]  # noqa: E731
    v_free = best(free).val_heading_violation + best(free).val_velocity_violation
    v_safe = best(safe).val_heading_violation + best(safe).val_velocity_violation
    assert v_safe < v_free


def test_alpha_ramp_and_no_stl():
    from planners.train import Trainer

    t = Trainer.__new__(Trainer)
    t.config = tiny_config(alpha_heading=10.0, alpha_vel=2.0, alpha_ramp_epochs=4)
    assert t.alphas(1) == (2.5, 0.5) and t.alphas(4) == (10.0, 2.0) and t.alphas(9) == (10.0, 2.0)
    t.config = tiny_config(stl=False)
    assert t.alphas(5) == (0.0, 0.0)


def test_bad_configs_are_user_errors(tiny_windows):
    with pytest.raises(UserError, match="robustness"):
        tiny_config(robustness="fuzzy")
    with pytest.raises(UserError, match="epochs"):
        tiny_config(epochs=0)
    with pytest.raises(UserError, match="alpha_vel"):
        tiny_config(alpha_vel=-1.0)
    train_w, val_w = tiny_windows
    with pytest.raises(UserError, match="no training windows"):
        train(tiny_config(), train_w.subset(slice(0, 0)), val_w)


def test_compliant_targets_are_the_projected_futures(tiny_windows):
    from planners.projection import project_paths
    from planners.train import Trainer

    train_w, val_w = tiny_windows
    t = Trainer(tiny_config(target="compliant"), train_w, val_w)
    expected = project_paths(train_w.future, train_w.heading)
    np.testing.assert_allclose(t.train_data["future"].numpy(), expected, atol=1e-5)
    raw = Trainer(tiny_config(), train_w, val_w)
    np.testing.assert_allclose(raw.train_data["future"].numpy(), train_w.future, atol=1e-5)
    with pytest.raises(UserError, match="target"):
        tiny_config(target="imagined")
    with pytest.raises(UserError, match="stl_margin"):
        tiny_config(stl_margin=-0.1)


def test_rest_augmentation_probability_and_determinism(tiny_windows):
    batch = window_tensors(tiny_windows[0])
    n = batch["goal"].shape[0]
    reps = {k: v.repeat((40,) + (1,) * (v.dim() - 1)) for k, v in batch.items()}
    out, chosen = rest_augment(reps, 0.25, torch.Generator().manual_seed(3))
    assert abs(float(chosen.float().mean()) - 0.25) < 0.03  # 40 x n windows, binomial
    assert torch.all(out["ego_past"][chosen] == 0)
    assert torch.equal(out["ego_past"][~chosen], reps["ego_past"][~chosen])
    moving = reps["ego_past"].abs().sum((1, 2)) > 0
    assert bool((chosen & moving).any())  # real histories were replaced
    for key in ("heading", "future", "goal", "neighbours", "neighbour_mask"):
        assert torch.equal(out[key], reps[key]), key  # the facing and the target are kept
    again, chosen2 = rest_augment(reps, 0.25, torch.Generator().manual_seed(3))
    assert torch.equal(chosen, chosen2) and torch.equal(again["ego_past"], out["ego_past"])
    other = rest_augment(reps, 0.25, torch.Generator().manual_seed(4))[1]
    assert not torch.equal(chosen, other)
    assert not rest_augment(batch, 0.0, torch.Generator())[1].any()
    assert rest_augment(batch, 1.0, torch.Generator())[1].sum() == n


def test_rest_augmentation_in_training(tiny_windows):
    train_w, val_w = tiny_windows
    cfg = tiny_config(epochs=2, rest_augmentation=0.3)
    a, b = train(cfg, train_w, val_w), train(cfg, train_w, val_w)
    plain = train(cfg.with_updates(rest_augmentation=0.0), train_w, val_w)
    for key, value in a.model.state_dict().items():
        assert torch.equal(value, b.model.state_dict()[key]), key  # deterministic
    assert not all(
        torch.equal(v, plain.model.state_dict()[k]) for k, v in a.model.state_dict().items()
    )
    assert TrainConfig.from_dict(cfg.to_dict()).rest_augmentation == 0.3
    for bad in (-0.1, 1.5, float("nan")):
        with pytest.raises(UserError):
            tiny_config(rest_augmentation=bad)


def test_lag_augmentation_slows_the_ego_history_only(tiny_windows):
    batch = window_tensors(tiny_windows[0])
    reps = {k: v.repeat((40,) + (1,) * (v.dim() - 1)) for k, v in batch.items()}
    out, factor = lag_augment(reps, 0.25, torch.Generator().manual_seed(3))
    chosen = factor < 1.0
    assert abs(float(chosen.float().mean()) - 0.25) < 0.03
    assert float(factor.min()) >= 0.0 and torch.all(factor[~chosen] == 1.0)
    # the same path at s times the speed: every past position scaled about the current one
    torch.testing.assert_close(out["ego_past"], reps["ego_past"] * factor[:, None, None])
    assert torch.equal(out["ego_past"][~chosen], reps["ego_past"][~chosen])
    moving = reps["ego_past"].abs().sum((1, 2)) > 0
    slowed = out["ego_past"].abs().sum((1, 2)) < reps["ego_past"].abs().sum((1, 2))
    assert bool((chosen & moving & slowed).any())
    for key in ("heading", "future", "goal", "neighbours", "neighbour_mask"):
        assert torch.equal(out[key], reps[key]), key
    again = lag_augment(reps, 0.25, torch.Generator().manual_seed(3))[1]
    assert torch.equal(again, factor)
    assert torch.all(lag_augment(batch, 0.0, torch.Generator())[1] == 1.0)


def test_lag_augmentation_in_training(tiny_windows):
    train_w, val_w = tiny_windows
    cfg = tiny_config(epochs=2, rest_augmentation=0.2, lag_augmentation=0.3)
    a, b = train(cfg, train_w, val_w), train(cfg, train_w, val_w)
    plain = train(cfg.with_updates(lag_augmentation=0.0), train_w, val_w)
    for key, value in a.model.state_dict().items():
        assert torch.equal(value, b.model.state_dict()[key]), key  # deterministic
    assert not all(
        torch.equal(v, plain.model.state_dict()[k]) for k, v in a.model.state_dict().items()
    )
    assert TrainConfig.from_dict(cfg.to_dict()).lag_augmentation == 0.3
    for bad in (-0.1, 1.5, float("nan")):
        with pytest.raises(UserError):
            tiny_config(lag_augmentation=bad)


def test_per_bound_margin_is_the_shrunk_region(tiny_windows):
    """With a region, the per-bound margin asks |v_lat| <= 0.95 g(v) (a step 2% inside g has
    no loss), where 5% of v_max on phi_vel's robustness asks more than g at speed."""
    from planners.stl import LocomotionSpecs, shrunk_limits
    from planners.train import Trainer
    from robot.limits import REGION

    train_w, val_w = tiny_windows
    cfg = tiny_config(stl_margin=0.05, alpha_ramp_epochs=0)
    per_bound = Trainer(cfg.with_updates(stl_margin_per_bound=True), train_w, val_w, REGION)
    assert per_bound.margin_specs is not None
    assert Trainer(cfg, train_w, val_w, REGION).margin_specs is None
    # 1.05 m/s along +x, a sideways drift of 0.98 x g(1.05) = 0.0735 m/s in the 4th step
    path = torch.zeros(1, 8, 2)
    path[0, :, 0] = 0.42 * torch.arange(1, 9)
    path[0, 3:, 1] = 0.98 * 0.075 * 0.4
    heading = torch.zeros(1)
    rho_full = LocomotionSpecs(REGION).robustness(path, heading)["velocity"]
    rho_shrunk = per_bound.margin_specs.robustness(path, heading)["velocity"]
    assert 0.0 < float(rho_full) < 0.05 * REGION.v_sag_max  # the absolute margin's hinge is on
    assert float(rho_shrunk) < 0.0  # the shrunk lateral bound 0.07125 < 0.0735: a loss, small
    assert float(-rho_shrunk) < 0.003
    small = shrunk_limits(REGION, 0.05)
    assert small.v_sag_max == pytest.approx(0.95 * REGION.v_sag_max)
    assert float(small.dth_limit(1.05)) == pytest.approx(0.95 * float(REGION.dth_limit(1.05)))
