"""crowdsim.stats against hand and scipy values."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats as sps

from crowdsim.stats import (
    bootstrap_mean,
    fisher_exact,
    interval,
    kind_of,
    mcnemar_exact,
    poisson_mean,
    wilson,
)


def test_wilson_known_values() -> None:
    # 0/3 by hand: z = 1.95996, high = z^2 / (n + z^2) = 3.8415 / 6.8415
    z2 = sps.norm.ppf(0.975) ** 2
    assert wilson(0, 3) == pytest.approx((0.0, 0.0, z2 / (3 + z2)))
    assert wilson(3, 3) == pytest.approx((1.0, 3 / (3 + z2), 1.0))
    assert wilson(0, 3)[2] == pytest.approx(0.5615, abs=1e-4)
    for k, n in [(0, 3), (3, 3), (7, 20), (1, 1), (13, 40)]:
        ref = sps.binomtest(k, n).proportion_ci(0.95, method="wilson")
        assert wilson(k, n)[1:] == pytest.approx((ref.low, ref.high), abs=1e-12)
    assert wilson(7, 20)[1:] == pytest.approx((0.1812, 0.5671), abs=1e-4)
    assert all(math.isnan(x) for x in wilson(0, 0))
    with pytest.raises(ValueError):
        wilson(4, 3)


def test_poisson_interval_is_garwood_and_never_negative() -> None:
    # total 0 over 3 episodes: upper = -ln(0.025) / 3 (chi2 with 2 dof)
    assert poisson_mean([0, 0, 0]) == pytest.approx((0.0, 0.0, -math.log(0.025) / 3))
    mean, low, high = poisson_mean([0, 1, 4])
    assert mean == pytest.approx(5 / 3)
    assert (low * 3, high * 3) == pytest.approx((1.6235, 11.6683), abs=1e-4)  # Garwood, 5 events
    # the t interval of these counts reaches below zero; this one does not
    assert sps.t.interval(0.95, 2, loc=mean, scale=sps.sem([0, 1, 4]))[0] < 0 < low


def test_bootstrap_is_seeded_and_inside_the_data() -> None:
    values = [0.0, 0.1, 0.0, 7.5, 0.2]
    a, b = bootstrap_mean(values), bootstrap_mean(values)
    assert a == b  # bitwise
    mean, low, high = a
    assert mean == pytest.approx(np.mean(values))
    assert 0.0 <= low < mean < high <= 7.5
    longer = [0.3 * i + 0.01 * i * i for i in range(12)]
    assert bootstrap_mean(longer, seed=1) != bootstrap_mean(longer)  # the seed is used
    assert math.isnan(bootstrap_mean([3.0])[1])


def test_interval_picks_the_method() -> None:
    assert kind_of([True, False]) == "rate"
    assert kind_of([0, 2, 1]) == "count"
    assert kind_of([0.5, 2]) == "value" and kind_of([-1, 2]) == "value"
    r = interval([False, False, False])
    assert (r.method, r.estimate, r.low) == ("wilson", 0.0, 0.0) and r.high > 0.5
    c = interval([0, 3, 0])
    assert c.method == "poisson" and c.low > 0
    v = interval([1.0, 2.0, 3.0])
    assert v.method == "bootstrap" and 1.0 <= v.low < 2.0 < v.high <= 3.0
    assert interval([2.5]).method == "none"


def test_mcnemar_exact_matches_binomtest() -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        a = rng.random(15) < 0.6
        b = rng.random(15) < 0.4
        t = mcnemar_exact(list(a), list(b))
        d = t.only_a + t.only_b
        ref = 1.0 if d == 0 else sps.binomtest(t.only_a, d, 0.5).pvalue
        assert t.p_value == pytest.approx(ref, rel=1e-12)
        assert t.only_a == int(np.sum(a & ~b)) and t.only_b == int(np.sum(b & ~a))
    same = mcnemar_exact([True, False], [True, False])
    assert (same.only_a, same.only_b, same.p_value) == (0, 0, 1.0)
    assert mcnemar_exact([True] * 6, [False] * 6).p_value == pytest.approx(2 / 64)
    with pytest.raises(ValueError):
        mcnemar_exact([True], [True, False])


def test_fisher_exact_matches_scipy() -> None:
    assert fisher_exact(3, 10, 7, 10) == pytest.approx(sps.fisher_exact([[3, 7], [7, 3]]).pvalue)
