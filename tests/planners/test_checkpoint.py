"""A checkpoint's stored config and weights are checked before the planner exists."""

from __future__ import annotations

import pytest
import torch

from crowdsim.errors import CheckpointError
from planners.checkpoint import load_checkpoint, save_checkpoint
from planners.cvae import CVAE, MAX_WIDTH, CVAEConfig

SMALL = CVAEConfig(
    ped_hidden=(16,), ego_hidden=(16,), traj_hidden=(16,), latent_hidden=(16,),
    decoder_hidden=(32,), ped_dim=8, ego_dim=8, traj_dim=8, goal_dim=8, z_dim=4,
)  # fmt: skip


@pytest.fixture
def raw(tmp_path):
    torch.manual_seed(0)
    path = save_checkpoint(tmp_path / "good.pt", CVAE(SMALL), {}, {})
    return torch.load(path, weights_only=True)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"decoder_hidden": [10**6]}, f"width 1000000; expected an integer in [1, {MAX_WIDTH}]"),
        ({"ped_dim": -3}, "ped_dim: width -3"),
        ({"z_dim": 2.5}, "z_dim: width 2.5"),
        ({"traj_hidden": [16] * 50}, "at most 8 widths"),
        ({"past_len": 10**7}, "past_len/future_len"),
        ({"position_scale": float("nan")}, "position_scale nan"),
    ],
)
def test_insane_sizes_are_refused_before_allocating(tmp_path, raw, change, message):
    bad = tmp_path / "bad.pt"
    torch.save({**raw, "model_config": {**raw["model_config"], **change}}, bad)
    with pytest.raises(CheckpointError) as exc:
        load_checkpoint(bad)
    assert str(exc.value).startswith(f"{bad}: model config ") and message in str(exc.value)


def test_non_finite_weights_are_refused(tmp_path, raw):
    state = dict(raw["state_dict"])
    name = next(iter(state))
    state[name] = state[name].clone()
    state[name].view(-1)[0] = float("nan")
    bad = tmp_path / "nan.pt"
    torch.save({**raw, "state_dict": state}, bad)
    with pytest.raises(CheckpointError, match=f"weights {name} contain NaN"):
        load_checkpoint(bad)
