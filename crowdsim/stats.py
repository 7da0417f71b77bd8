"""Intervals and paired tests for results over seeds: one module for sweeps, compare and docs.

Each kind of metric gets the interval that holds for it at the handful of seeds a run has:

- a **rate** (k successes of n episodes): the Wilson score interval. Unlike the normal or
  Student-t interval it stays inside [0, 1] and is not empty at 0/n or n/n
  (0 of 3 gives [0, 0.56], not [0, 0] as Student t does).
- a **count per episode** (collisions, falls): the exact Poisson (Garwood) interval of the
  mean count, from the chi-square quantiles; never below zero, not empty when every count is 0.
- any other **value** (times, distances): a seeded percentile bootstrap of the mean, which
  never leaves the range of the data (so a time or a distance never gets a negative bound).
- two planners on the **same seeds**, binary outcome: the exact McNemar test (a two-sided
  binomial test of the discordant pairs).

``interval(values)`` picks the kind from the values: booleans are a rate, non-negative
integers a count, anything else a value.

Example:
    >>> [round(x, 3) for x in wilson(0, 3)]
    [0.0, 0.0, 0.561]
    >>> [round(x, 3) for x in poisson_mean([0, 2, 1])]
    [1.0, 0.206, 2.922]
    >>> round(mcnemar_exact([True] * 6, [False] * 6).p_value, 4)
    0.0312
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

CONFIDENCE = 0.95
BOOTSTRAP_RESAMPLES = 4000
BOOTSTRAP_SEED = 0  # fixed: the same values give the same interval, run after run

Kind = Literal["rate", "count", "value"]


@dataclass(frozen=True)
class Interval:
    """An estimate with its interval and the method that gave it."""

    estimate: float
    low: float
    high: float
    method: str  # "wilson", "poisson", "bootstrap" or "none" (fewer values than it needs)
    n: int


def _z(confidence: float) -> float:
    from scipy.stats import norm

    return float(norm.ppf(0.5 + confidence / 2))


def wilson(k: int, n: int, confidence: float = CONFIDENCE) -> tuple[float, float, float]:
    """(k / n, low, high) of the Wilson score interval; nan for n = 0."""
    if n <= 0:
        return math.nan, math.nan, math.nan
    if not 0 <= k <= n:
        raise ValueError(f"wilson: k={k} outside 0..n={n}")
    z = _z(confidence)
    p = k / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    # at k = 0 or k = n the bound is exactly 0 or 1; rounding must not push it past
    low = 0.0 if k == 0 else max(0.0, centre - half)
    high = 1.0 if k == n else min(1.0, centre + half)
    return p, low, high


def poisson_mean(
    counts: Sequence[int], confidence: float = CONFIDENCE
) -> tuple[float, float, float]:
    """(mean count, low, high): the exact (Garwood) interval of a Poisson mean over
    ``len(counts)`` episodes; nan for no episodes."""
    from scipy.stats import chi2

    n = len(counts)
    if n == 0:
        return math.nan, math.nan, math.nan
    total = int(sum(counts))
    if total < 0:
        raise ValueError("poisson_mean: counts must be >= 0")
    alpha = 1 - confidence
    low = 0.0 if total == 0 else float(chi2.ppf(alpha / 2, 2 * total)) / 2
    high = float(chi2.ppf(1 - alpha / 2, 2 * total + 2)) / 2
    return total / n, low / n, high / n


def bootstrap_mean(
    values: Sequence[float],
    confidence: float = CONFIDENCE,
    *,
    resamples: int = BOOTSTRAP_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
) -> tuple[float, float, float]:
    """(mean, low, high) of the seeded percentile bootstrap of the mean; low = high = nan
    for fewer than 2 values. The bounds never leave [min(values), max(values)]."""
    x = np.asarray(values, dtype=float)
    if x.size == 0:
        return math.nan, math.nan, math.nan
    mean = math.fsum(x.tolist()) / x.size
    if x.size < 2:
        return mean, math.nan, math.nan
    rng = np.random.default_rng(seed)
    means = x[rng.integers(0, x.size, size=(resamples, x.size))].mean(axis=1)
    alpha = 1 - confidence
    low, high = np.quantile(means, [alpha / 2, 1 - alpha / 2])
    return mean, float(low), float(high)


def kind_of(values: Sequence[object]) -> Kind:
    """``"rate"`` for booleans, ``"count"`` for non-negative integers, else ``"value"``."""
    if values and all(isinstance(v, (bool, np.bool_)) for v in values):
        return "rate"
    if values and all(
        isinstance(v, (int, np.integer)) and not isinstance(v, bool) and v >= 0 for v in values
    ):
        return "count"
    return "value"


def interval(
    values: Sequence[object], kind: Kind | None = None, confidence: float = CONFIDENCE
) -> Interval:
    """The interval that fits ``values`` (or the given ``kind``): Wilson for a rate, exact
    Poisson for counts per episode, bootstrap of the mean for anything else."""
    kind = kind or kind_of(values)
    n = len(values)
    if kind == "rate":
        est, low, high = wilson(sum(bool(v) for v in values), n, confidence)
        method = "wilson"
    elif kind == "count":
        est, low, high = poisson_mean([int(v) for v in values], confidence)  # type: ignore[call-overload]
        method = "poisson"
    else:
        est, low, high = bootstrap_mean([float(v) for v in values], confidence)  # type: ignore[arg-type]
        method = "bootstrap"
    if n == 0 or math.isnan(low):
        method = "none"
    return Interval(est, low, high, method, n)


@dataclass(frozen=True)
class PairedTest:
    """Exact McNemar test of two planners' binary outcomes on the same seeds."""

    n: int  # pairs
    only_a: int  # pairs where A succeeded and B did not
    only_b: int  # pairs where B succeeded and A did not
    p_value: float

    @property
    def line(self) -> str:
        """One-line summary, e.g. ``only A 6, only B 2 of 8 pairs: p = 0.289``."""
        return (f"only A {self.only_a}, only B {self.only_b} of {self.n} pairs: "
                f"p = {self.p_value:.3g}")  # fmt: skip


def mcnemar_exact(a: Sequence[bool], b: Sequence[bool]) -> PairedTest:
    """Exact McNemar test: under "A and B are as good", each discordant pair is A's with
    probability 1/2, so the p-value is the two-sided binomial tail of ``only_a`` of the
    ``only_a + only_b`` discordant pairs (1 when there are none)."""
    from scipy.stats import binom

    if len(a) != len(b):
        raise ValueError(f"mcnemar_exact: {len(a)} outcomes for A, {len(b)} for B (pair them)")
    only_a = sum(bool(x) and not bool(y) for x, y in zip(a, b, strict=True))
    only_b = sum(bool(y) and not bool(x) for x, y in zip(a, b, strict=True))
    d = only_a + only_b
    p = 1.0 if d == 0 else min(1.0, 2 * float(binom.cdf(min(only_a, only_b), d, 0.5)))
    return PairedTest(len(a), only_a, only_b, p)


def fisher_exact(k_a: int, n_a: int, k_b: int, n_b: int) -> float:
    """Two-sided Fisher exact p-value of k_a/n_a against k_b/n_b (unpaired episodes)."""
    from scipy.stats import fisher_exact as _fisher

    return float(_fisher([[k_a, n_a - k_a], [k_b, n_b - k_b]]).pvalue)
