import functools
import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from planners.stl import LocomotionSpecs, path_margins, path_signals
from robot.limits import (
    DEFAULT_LIMITS,
    ENVELOPE_NAMES,
    MEASURED,
    PUBLISHED,
    SpeedBound,
    envelope,
)

T = DEFAULT_LIMITS.step_time
L = MEASURED  # the box cases (the default REGION: test_region_specs below)


def signals(points, heading0=0.0):
    path = torch.tensor(points, dtype=torch.float64)[None]
    return path_signals(path, torch.tensor([heading0], dtype=torch.float64), T)


def test_straight_walk_signals_and_robustness():
    path = [[0.4 * k, 0.0] for k in range(1, 9)]
    s = signals(path)
    np.testing.assert_allclose(s.v_sag[0], 1.0)
    np.testing.assert_allclose(s.v_lat[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(s.dth[0], 0.0, atol=1e-12)
    rho = LocomotionSpecs(L).robustness(torch.tensor([path]), torch.zeros(1))
    # at v_sag = v_max exactly the sagittal margin is 0 (the smallest of the four margins)
    assert float(rho["velocity"][0]) == pytest.approx(L.v_sag_max - 1.0, abs=1e-6)
    assert float(rho["heading"][0]) == pytest.approx(L.dth_max, abs=1e-6)


def test_left_turn_by_hand():
    # step 1: 0.2 m along +x; step 2: 0.2 m along +y, measured on the axes of th_1 = 0
    s = signals([[0.2, 0.0], [0.2, 0.2]])
    np.testing.assert_allclose(s.v_sag[0], [0.5, 0.0], atol=1e-12)
    np.testing.assert_allclose(s.v_lat[0], [0.0, 0.5], atol=1e-12)  # left is positive
    np.testing.assert_allclose(s.dth[0], [0.0, math.pi / 2], atol=1e-12)
    rho = LocomotionSpecs(L).robustness(torch.tensor([[[0.2, 0.0], [0.2, 0.2]]]), torch.zeros(1))
    assert float(rho["velocity"][0]) == pytest.approx(L.v_lat_max - 0.5, abs=1e-6)
    assert float(rho["heading"][0]) == pytest.approx(L.dth_max - math.pi / 2, abs=1e-6)


def test_heading_is_held_on_sub_millimetre_steps():
    s = signals([[0.0005, 0.0], [0.0005, 0.0], [0.0005, 0.3]], heading0=1.0)
    np.testing.assert_allclose(s.heading[0, :2], 1.0)  # too short to carry a heading
    np.testing.assert_allclose(s.dth[0, :2], 0.0, atol=1e-12)
    assert float(s.heading[0, 2]) == pytest.approx(math.pi / 2)
    assert float(s.dth[0, 2]) == pytest.approx(math.pi / 2 - 1.0)


def test_heading_change_is_wrapped():
    # from 3.1 rad to -3.1 rad is a turn of 2 pi - 6.2 = +0.083 rad, not -6.2
    d = [math.cos(-3.1), math.sin(-3.1)]
    s = signals([[0.3 * d[0], 0.3 * d[1]]], heading0=3.1)
    assert float(s.dth[0, 0]) == pytest.approx(2 * math.pi - 6.2, abs=1e-9)


def test_backward_step_violates_both_specs():
    s = signals([[-0.2, 0.0]])
    assert float(s.v_sag[0, 0]) == pytest.approx(-0.5)
    assert abs(float(s.dth[0, 0])) == pytest.approx(math.pi)


def test_bounds_come_from_the_limits_object():
    slow = L.with_updates(v_sag_max=0.5)
    path = torch.tensor([[[0.4 * k, 0.0] for k in range(1, 9)]])
    rho = LocomotionSpecs(slow).robustness(path, torch.zeros(1))
    assert float(rho["velocity"][0]) == pytest.approx(0.5 - 1.0, abs=1e-6)


def closed_form(v_sag, v_lat, dth):
    vel = np.minimum.reduce(
        [L.v_sag_max - v_sag, v_sag - L.v_sag_min, L.v_lat_max - v_lat, v_lat + L.v_lat_max]
    ).min(-1)
    head = np.minimum(L.dth_max - dth, dth + L.dth_max).min(-1)
    return vel, head


def test_stlcgpp_matches_closed_form_on_a_batch():
    gen = torch.Generator().manual_seed(3)
    paths = torch.cumsum(torch.randn(64, 8, 2, generator=gen) * 0.3, dim=1)
    heading0 = torch.rand(64, generator=gen) * 6 - 3
    specs = LocomotionSpecs(L)
    rho = specs.robustness(paths, heading0)
    s = specs.signals(paths, heading0)
    vel, head = closed_form(s.v_sag.numpy(), s.v_lat.numpy(), s.dth.numpy())
    np.testing.assert_allclose(rho["velocity"].numpy(), vel, atol=1e-5)
    np.testing.assert_allclose(rho["heading"].numpy(), head, atol=1e-5)
    fast = specs.margins(paths, heading0)  # the closed form used for best-of-K at run time
    np.testing.assert_allclose(fast["velocity"].numpy(), vel, atol=1e-5)
    np.testing.assert_allclose(fast["heading"].numpy(), head, atol=1e-5)


@functools.cache
def rtamt_velocity_spec():
    rtamt = pytest.importorskip("rtamt")
    spec = rtamt.StlDiscreteTimeSpecification()
    spec.declare_var("vsag", "float")
    spec.declare_var("vlat", "float")
    spec.spec = (
        f"always((vsag <= {L.v_sag_max}) and (vsag >= {L.v_sag_min}) "
        f"and (vlat <= {L.v_lat_max}) and (vlat >= -{L.v_lat_max}))"
    )
    spec.parse()
    return spec


@settings(max_examples=25, deadline=None, database=None)
@given(
    st.lists(st.floats(-1.5, 1.5), min_size=8, max_size=8),
    st.lists(st.floats(-1.0, 1.0), min_size=8, max_size=8),
)
def test_stlcgpp_matches_rtamt(v_sag, v_lat):
    """stlcgpp's phi_vel against an independent monitor (rtamt, offline discrete time)."""
    spec = rtamt_velocity_spec()
    expected = spec.evaluate({"time": list(range(8)), "vsag": v_sag, "vlat": v_lat})[0][1]
    signal = torch.tensor([v_sag, v_lat], dtype=torch.float32).T
    got = LocomotionSpecs(L).phi_vel.robustness(signal)
    assert float(got) == pytest.approx(expected, abs=1e-5)


def test_logsumexp_is_a_lower_bound_that_tightens_with_temperature():
    gen = torch.Generator().manual_seed(0)
    paths = torch.cumsum(torch.randn(32, 8, 2, generator=gen) * 0.3, dim=1)
    h0 = torch.zeros(32)
    exact = LocomotionSpecs(L).robustness(paths, h0)
    gaps = []
    for temp in (5.0, 50.0, 500.0):
        soft = LocomotionSpecs(L, method="logsumexp", temperature=temp).robustness(paths, h0)
        for key in exact:
            assert (soft[key] <= exact[key] + 1e-5).all()
        gaps.append(float((exact["velocity"] - soft["velocity"]).max()))
    assert gaps[0] > gaps[1] > gaps[2] and gaps[2] < 0.02


def test_losses_have_finite_gradients_even_for_a_standing_robot():
    path = torch.zeros(2, 8, 2, requires_grad=True)
    losses = LocomotionSpecs(L, method="logsumexp").losses(path, torch.zeros(2))
    (losses["velocity"].sum() + losses["heading"].sum()).backward()
    assert torch.isfinite(path.grad).all()
    with pytest.raises(ValueError, match="allowed"):
        LocomotionSpecs(L, method="softest")


def test_vectorised_signals_equal_the_step_by_step_definition() -> None:
    """path_signals (running-max gather) against the definition, one waypoint at a time."""
    gen = torch.Generator().manual_seed(0)
    path = torch.randn(6, 8, 2, generator=gen, dtype=torch.float64).cumsum(-2)
    path[:, 3] = path[:, 2]  # standing steps hold the heading
    path[1, :3] = 0.0  # no move before step 3: heading0 is held
    heading0 = torch.randn(6, generator=gen, dtype=torch.float64)
    sig = path_signals(path, heading0, 0.4)
    prev_p, prev_h = torch.zeros(6, 2, dtype=torch.float64), heading0
    for k in range(8):
        d = path[:, k] - prev_p
        c, s = torch.cos(prev_h), torch.sin(prev_h)
        torch.testing.assert_close(sig.v_sag[:, k], (d[:, 0] * c + d[:, 1] * s) / 0.4)
        torch.testing.assert_close(sig.v_lat[:, k], (-d[:, 0] * s + d[:, 1] * c) / 0.4)
        moving = torch.linalg.vector_norm(d, dim=-1) >= 1e-3
        h = torch.where(moving, torch.atan2(d[:, 1], d[:, 0]), prev_h)
        torch.testing.assert_close(sig.heading[:, k], h)
        torch.testing.assert_close(
            sig.dth[:, k], torch.atan2(torch.sin(h - prev_h), torch.cos(h - prev_h))
        )
        prev_p, prev_h = path[:, k], h


REGION = PUBLISHED.with_updates(
    v_sag_max=1.3, dth_max=0.4, v_lat_max=0.3,
    dth_bound=SpeedBound((-0.1, 0.3, 1.0, 1.3), (0.4, 0.4, 0.2617, 0.05)),
    v_lat_bound=SpeedBound((-0.1, 0.6, 1.3), (0.3, 0.3, 0.0)),
)  # fmt: skip


def test_region_specs_bound_the_turn_and_lateral_speed_by_the_speed() -> None:
    specs = LocomotionSpecs(REGION)

    def arc(v: float, dth: float) -> torch.Tensor:  # 8 steps of v T, turning dth per step
        heading = dth * torch.arange(1, 9, dtype=torch.float64)
        steps = v * REGION.step_time * torch.stack([torch.cos(heading), torch.sin(heading)], -1)
        return torch.cumsum(steps, 0)[None]

    rho = specs.robustness(arc(0.9, 0.1), torch.zeros(1))  # f(0.9) = 0.28, g(0.9) = 0.17
    assert float(rho["heading"][0]) > 0 and float(rho["velocity"][0]) > 0
    assert float(specs.robustness(arc(0.3, 0.35), torch.zeros(1))["heading"][0]) > 0
    assert float(specs.robustness(arc(1.25, 0.2), torch.zeros(1))["heading"][0]) < 0
    assert (
        float(LocomotionSpecs(PUBLISHED).robustness(arc(0.3, 0.35), torch.zeros(1))["heading"][0])
        < 0
    )
    # The closed form equals stlcgpp's exact robustness on a random batch.
    gen = torch.Generator().manual_seed(0)
    path = torch.cumsum(torch.randn(64, 8, 2, generator=gen) * 0.25 + 0.3, 1)
    heading0 = torch.randn(64, generator=gen) * 0.3
    exact, closed = specs.robustness(path, heading0), specs.margins(path, heading0)
    for key in ("velocity", "heading"):
        assert torch.allclose(exact[key], closed[key].float(), atol=1e-5)


def _random_paths(rng: np.random.Generator, trial: int) -> np.ndarray:
    """Batches (m,) or (b, k) of paths: walked ones with held waypoints (steps under MIN_STEP
    keep the heading) or uniform ones from +-1 mm to +-8 m (the raw action space)."""
    shape = (int(rng.integers(1, 6)),) if trial % 2 else tuple(rng.integers(1, 6, 2))
    if trial % 3 == 0:
        p = np.cumsum(rng.normal(0.0, 0.25, (*shape, 8, 2)), axis=-2)
        hold = rng.random((*shape, 8)) < 0.3
        for k in range(1, 8):
            p[..., k, :][hold[..., k]] = p[..., k - 1, :][hold[..., k]]
        return p
    scale = rng.choice([8.0, 1.0, 0.2, 0.01, 1e-3])
    return rng.uniform(-scale, scale, (*shape, 8, 2))


@pytest.mark.parametrize("name", [None, *ENVELOPE_NAMES])  # boxes and the region's bounds
@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_margins_of_arrays_and_tensors_are_the_same_bits(name, dtype) -> None:
    """path_margins is one code for tensors (best-of-K) and NumPy arrays (the env's STL
    term): both give the same bits, and the arrays keep their dtype."""
    limits = envelope(name)
    rng = np.random.default_rng(0)
    for trial in range(150):
        paths = _random_paths(rng, trial).astype(dtype)
        heading = rng.uniform(-np.pi, np.pi, paths.shape[:-2]).astype(dtype)
        want = path_margins(torch.from_numpy(paths), torch.from_numpy(heading), limits)
        got = path_margins(paths, heading, limits)
        for key in ("velocity", "heading"):
            assert got[key].dtype == dtype and got[key].shape == paths.shape[:-2]
            np.testing.assert_array_equal(got[key], want[key].numpy())


@pytest.mark.parametrize("name", [None, *ENVELOPE_NAMES])
def test_the_compiled_margins_of_one_batch_are_the_general_codes_bits(name, monkeypatch) -> None:
    """planners.stl_array (finite float64 (m, 8, 2), the env's STL term) against the general
    NumPy code of path_margins, which other arrays keep taking."""
    from planners import stl_array

    limits = envelope(name)
    rng = np.random.default_rng(1)
    batches = [_random_paths(rng, 2 * trial + 1) for trial in range(200)]  # (m,) batches
    headings = [rng.uniform(-4.0, 4.0, p.shape[:1]) for p in batches]
    assert all(stl_array.usable(p, h) for p, h in zip(batches, headings, strict=True))
    fast = [path_margins(p, h, limits) for p, h in zip(batches, headings, strict=True)]
    monkeypatch.setattr(stl_array, "usable", lambda *_: False)
    for p, h, got in zip(batches, headings, fast, strict=True):
        want = path_margins(p, h, limits)
        for key in ("velocity", "heading"):
            assert got[key].dtype == np.float64 and got[key].tobytes() == want[key].tobytes()


def test_only_finite_float64_batches_take_the_compiled_margins() -> None:
    from planners.stl_array import usable

    p, h = np.cumsum(np.full((2, 8, 2), 0.1), axis=1), np.zeros(2)
    assert usable(p, h)
    bad = p.copy()
    bad[1, 3, 0] = np.nan
    assert not usable(bad, h) and not usable(p, np.array([0.0, np.inf]))
    assert not usable(p.astype(np.float32), h.astype(np.float32))
    assert not usable(p[None], h[None]) and not usable(torch.from_numpy(p), torch.zeros(2))
