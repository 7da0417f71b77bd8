import numpy as np
import pytest
import torch

import planners
from crowdsim.errors import CheckpointError, UserError
from planners.checkpoint import FORMAT, VERSION, load_checkpoint, save_checkpoint
from planners.cvae import CVAE, CVAEConfig, example_inputs
from planners.planner import CVAEPlanner

SMALL = CVAEConfig(
    ped_hidden=(16,), ego_hidden=(16,), traj_hidden=(16,), latent_hidden=(16,),
    decoder_hidden=(32,), ped_dim=8, ego_dim=8, traj_dim=8, goal_dim=8, z_dim=4,
)  # fmt: skip


def small_planner(seed: int = 0, config: CVAEConfig = SMALL) -> CVAEPlanner:
    torch.manual_seed(seed)
    return CVAEPlanner(CVAE(config))


def test_config_round_trip_is_plain_data():
    data = SMALL.to_dict()
    assert all(isinstance(v, (int, float, bool, list)) for v in data.values())
    assert CVAEConfig.from_dict(data) == SMALL
    with pytest.raises(CheckpointError, match="unknown model config keys"):
        CVAEConfig.from_dict({**data, "layers": 3})


def test_ego_history_option_changes_the_inputs():
    with_ego, without = CVAE(SMALL), CVAE(CVAEConfig(**{**SMALL.__dict__, "ego_history": False}))
    assert with_ego.e_ego is not None and without.e_ego is None
    assert with_ego.config.env_dim == without.config.env_dim + SMALL.ego_dim


def test_heading_only_ego_encoder_ignores_the_past_positions():
    torch.manual_seed(0)
    net = CVAE(CVAEConfig(**{**SMALL.__dict__, "ego_past": False}))
    assert net.e_ego[0].in_features == 2  # cos, sin of the heading
    obs = {k: torch.as_tensor(v) for k, v in example_inputs(2).items()}
    slowed = dict(obs, ego_past=obs["ego_past"] * 0.1)  # the same robot, lagging
    assert torch.equal(net.environment(obs), net.environment(slowed))
    turned = dict(obs, heading=obs["heading"] + 1.0)
    assert not torch.equal(net.environment(obs), net.environment(turned))
    with pytest.raises(CheckpointError, match="ego_past"):
        CVAEConfig.from_dict({**CVAEConfig().to_dict(), "ego_past": 1})
    # checkpoints written before the option load as before (past positions encoded)
    old = {k: v for k, v in CVAEConfig().to_dict().items() if k != "ego_past"}
    assert CVAEConfig.from_dict(old).ego_past is True


def test_plan_shapes_determinism_and_zero_latent():
    p = small_planner()
    obs = p.example_observation(batch=3)
    one = p.plan(obs)
    assert one.shape == (3, 1, 8, 2) and one.dtype == np.float32
    # K = 1 decodes z = 0: independent of the seed
    np.testing.assert_array_equal(one, p.plan(obs, seed=123))
    many = p.plan(obs, samples=20, seed=5)
    assert many.shape == (3, 20, 8, 2)
    np.testing.assert_array_equal(many, p.plan(obs, samples=20, seed=5))
    assert not np.array_equal(many, p.plan(obs, samples=20, seed=6))
    best = p.plan(obs, samples=20, seed=5, select="best_of_k")
    assert best.shape == (3, 1, 8, 2)
    # the chosen path is one of the samples
    assert any(np.allclose(best[0, 0], many[0, k]) for k in range(20))


def test_a_single_unbatched_observation_is_accepted():
    p = small_planner()
    obs = {k: v[0] for k, v in p.example_observation(batch=1).items()}
    assert p.plan(obs).shape == (1, 1, 8, 2)


def test_empty_neighbour_slots_do_not_change_the_plan():
    p = small_planner()
    obs = p.example_observation(batch=2)
    trimmed = dict(
        obs, neighbours=obs["neighbours"][:, :2], neighbour_mask=obs["neighbour_mask"][:, :2]
    )
    np.testing.assert_allclose(p.plan(obs, samples=4), p.plan(trimmed, samples=4), atol=1e-6)


def test_bad_observations_name_the_key():
    p = small_planner()
    obs = p.example_observation()
    with pytest.raises(UserError, match="lacks keys"):
        p.plan({k: v for k, v in obs.items() if k != "goal"})
    with pytest.raises(UserError, match="goal"):
        p.plan({**obs, "goal": np.zeros((1, 3))})
    with pytest.raises(UserError, match="samples"):
        p.plan(obs, samples=0)


def test_checkpoint_round_trip(tmp_path):
    p = small_planner(seed=3)
    path = save_checkpoint(tmp_path / "m.pt", p.model, {"stl": True}, {"val_min_ade": 0.1})
    loaded = planners.load_planner(path)
    obs = p.example_observation(batch=2)
    np.testing.assert_array_equal(loaded.plan(obs, samples=5), p.plan(obs, samples=5))
    assert loaded.info.train_config == {"stl": True}
    # torch.load(weights_only=True) reads it: nothing but tensors and plain data inside
    raw = torch.load(path, weights_only=True)
    assert raw["format"] == FORMAT and raw["version"] == VERSION
    with pytest.raises(UserError, match="exists"):
        save_checkpoint(path, p.model, {}, {})


def test_checkpoint_of_another_version_or_shape_fails_clearly(tmp_path):
    p = small_planner()
    good = save_checkpoint(tmp_path / "good.pt", p.model, {}, {})
    raw = torch.load(good, weights_only=True)

    old = tmp_path / "old.pt"
    torch.save({**raw, "version": VERSION + 1}, old)
    with pytest.raises(CheckpointError, match="version"):
        load_checkpoint(old)

    reshaped = tmp_path / "shape.pt"
    torch.save({**raw, "model_config": {**raw["model_config"], "decoder_hidden": [64]}}, reshaped)
    with pytest.raises(CheckpointError, match="do not match"):
        load_checkpoint(reshaped)

    foreign = tmp_path / "foreign.pt"
    torch.save({"weights": torch.zeros(3)}, foreign)
    with pytest.raises(CheckpointError, match="not a crowdsim"):
        load_checkpoint(foreign)

    garbage = tmp_path / "garbage.pt"
    garbage.write_bytes(b"not a zip file at all")
    with pytest.raises(CheckpointError, match="not a readable checkpoint"):
        load_checkpoint(garbage)

    with pytest.raises(CheckpointError, match="no such"):
        load_checkpoint(tmp_path / "missing.pt")


@pytest.mark.parametrize(
    "name",
    ["univ_stl", "univ_nostl", "zara1_stl", "zara1_nostl", "eth_stl", "hotel_stl", "zara2_stl",
     "univ_stl_box", "zara1_stl_box", "eth_stl_box", "hotel_stl_box", "zara2_stl_box"],
)  # fmt: skip
def test_shipped_weights_load_and_plan(name):
    path = planners.weights_path(name)
    assert path.stat().st_size < 5 * 2**20
    p = planners.make_planner("cvae", checkpoint=name)
    obs = p.example_observation(batch=2)
    paths = p.plan(obs, samples=20)
    assert paths.shape == (2, 20, 8, 2) and np.isfinite(paths).all()
    # walking +x towards a goal 8 m ahead: the deterministic plan moves forward
    assert (p.plan(obs)[:, 0, -1, 0] > 0.5).all()


@pytest.mark.parametrize("scene", ["univ", "zara1", "eth", "hotel", "zara2"])
def test_shipped_stl_weights_are_trained_for_a_region_and_the_box_ones_for_the_box(scene):
    from robot.limits import DEFAULT_LIMITS, MEASURED

    limits = torch.load(planners.weights_path(f"{scene}_stl"), weights_only=True)["train_config"]
    assert limits["limits"]["dth_bound"] is not None  # a speed-dependent region
    assert limits["limits"] == DEFAULT_LIMITS.as_dict()  # retrained for today's region
    box = torch.load(planners.weights_path(f"{scene}_stl_box"), weights_only=True)["train_config"]
    assert {k: MEASURED.as_dict()[k] for k in box["limits"]} == box["limits"]  # the box's bounds


@pytest.mark.parametrize("scene", ["univ", "zara1"])
def test_shipped_substitution_weights_keep_their_pace_whatever_the_robots_past(scene):
    # heading-only ego encoder (docs/planner.md, "Keeping pace"): a robot slowed by its start
    # from rest or by a stop gets the plan of one walking at full speed
    p = planners.make_planner("cvae", checkpoint=f"{scene}_stl")
    assert p.config.ego_past is False
    obs = p.example_observation()  # walking +x at 1 m/s, goal 8 m ahead
    obs["neighbour_mask"][:] = False
    slow = dict(obs, ego_past=obs["ego_past"] * 0.0)  # the same robot standing
    np.testing.assert_array_equal(p.plan(obs), p.plan(slow))
    assert np.linalg.norm(p.plan(slow)[0, 0, -1]) / 3.2 > 0.7  # m/s, from rest


def test_registry():
    assert set(planners.PLANNERS) >= {"cvae", "straight", "cvm", "cvm_s"}
    with pytest.raises(UserError, match="allowed"):
        planners.make_planner("teleport")
    with pytest.raises(UserError, match="checkpoint"):
        planners.make_planner("cvae")
    with pytest.raises(UserError, match="shipped"):
        planners.weights_path("mars_stl")
