import numpy as np
import pytest
import torch

from crowdsim.data import build_windows
from crowdsim.data.reader import Tracks
from planners.baselines import ConstantVelocity
from planners.cvae import CVAE, CVAEConfig
from planners.evaluate import evaluate
from planners.planner import CVAEPlanner
from robot.limits import DEFAULT_LIMITS as LIM

REQUIRED = {
    "ade", "fde", "mean_ade", "ade_compliant", "fde_compliant", "compliance_cost_ade",
    "gt_velocity_violation_rate", "gt_heading_violation_rate", "velocity_violation_rate",
    "heading_violation_rate", "velocity_violation_mean", "heading_violation_mean", "n_windows",
    "baselines",
}  # fmt: skip


def straight_walkers(speed: float) -> Tracks:
    """Three pedestrians walking straight lines at ``speed`` m/s for 20 frames."""
    n = 20
    pos = np.full((n, 3, 2), np.nan)
    for j, angle in enumerate((0.0, 2.0, -2.0)):
        d = speed * 0.4 * np.array([np.cos(angle), np.sin(angle)])
        pos[:, j] = np.arange(n)[:, None] * d + [5.0 * j, 0.0]
    return Tracks("walkers", np.arange(n) * 10, np.array([1, 2, 3]), pos)


def test_constant_velocity_is_exact_on_straight_walkers():
    w = build_windows([straight_walkers(0.8 * LIM.v_sag_max)])  # 0.8 m/s published
    r = evaluate(ConstantVelocity(), w, samples=3, seed=0).report
    assert REQUIRED <= set(r)
    assert r["ade"] == pytest.approx(0.0, abs=1e-6) and r["fde"] == pytest.approx(0.0, abs=1e-6)
    assert r["baselines"]["cvm"]["ade"] == pytest.approx(0.0, abs=1e-6)
    assert r["baselines"]["cvm_s"]["ade"] > 0.0  # rotated samples miss a straight line
    # straight lines at 0.8 v_sag_max are inside the envelope: compliant GT = GT, no violations
    assert r["compliance_cost_ade"] == pytest.approx(0.0, abs=1e-6)
    assert r["gt_velocity_violation_rate"] == 0.0 and r["gt_heading_violation_rate"] == 0.0
    assert r["n_windows"] == len(w) == 3 * 5


def test_fast_walkers_violate_and_their_projection_costs_accuracy():
    w = build_windows([straight_walkers(1.5 * LIM.v_sag_max)])  # 1.5 m/s published
    r = evaluate(ConstantVelocity(), w, samples=1, nostl_planner=ConstantVelocity()).report
    assert r["gt_velocity_violation_rate"] == 1.0 and r["velocity_violation_rate"] == 1.0
    # projected: capped at v_sag_max, so 0.5 v_sag_max slower -> known error per step
    expected = np.mean([0.5 * LIM.v_sag_max * LIM.step_time * k for k in range(1, 9)])
    assert r["compliance_cost_ade"] == pytest.approx(expected, rel=1e-4)
    proj = r["baselines"]["nostl_projected"]
    assert proj["velocity_violation_rate"] == 0.0 and proj["ade_compliant"] == pytest.approx(
        0.0, abs=1e-5
    )
    assert proj["ade"] == pytest.approx(expected, rel=1e-4)


def test_min_over_k_is_separate_for_ade_and_fde():
    class TwoPaths:
        def plan(self, observation, samples=1, seed=0):
            b = observation["goal"].shape[0]
            good_start = np.stack([np.linspace(0.4, 3.2, 8), np.zeros(8)], -1)
            good_end = good_start.copy()
            good_start[-1] = [10.0, 0.0]  # right until the last point
            good_end[:-1] = 0.0  # wrong until the last point
            return np.broadcast_to(np.stack([good_start, good_end])[None], (b, 2, 8, 2))

    w = build_windows([straight_walkers(1.0)]).subset(slice(0, 1))  # ped 1 walks along +x
    r = evaluate(TwoPaths(), w, samples=2).report
    assert r["fde"] == pytest.approx(0.0, abs=1e-6)
    assert r["ade"] == pytest.approx((10.0 - 3.2) / 8, abs=1e-6)


def test_evaluation_is_deterministic_per_seed(tiny_windows):
    _, val = tiny_windows
    torch.manual_seed(0)
    planner = CVAEPlanner(CVAE(CVAEConfig(decoder_hidden=(32,))))
    a = evaluate(planner, val, samples=6, seed=4).report
    b = evaluate(planner, val, samples=6, seed=4).report
    c = evaluate(planner, val, samples=6, seed=5).report
    assert a == b
    assert a["ade"] != c["ade"] and a["baselines"]["cvm_s"]["ade"] != c["baselines"]["cvm_s"]["ade"]
