"""The partial eigenvalue clip (robot/mpc/clip.py) against the full eigendecomposition's."""

from __future__ import annotations

import numpy as np
import pytest

from robot.mpc.clip import _clip_partial, clip_below


def _full_clip(h: np.ndarray, floor: float) -> np.ndarray:
    lam, vec = np.linalg.eigh(h)
    return (vec * np.maximum(lam, floor)) @ vec.T


@pytest.mark.parametrize("n", [1, 2, 7, 24, 40])
def test_partial_clip_is_the_full_clip(n: int) -> None:
    rng = np.random.default_rng(n)
    for t in range(60):
        if t % 3 == 0:  # clustered and repeated eigenvalues below and above the floor
            q, _ = np.linalg.qr(rng.standard_normal((n, n)))
            lam = rng.choice([-5.0, -5.0 + 1e-10, -1e-3, 0.0, 0.01, 2.0, 2.0], n)
            h = (q * lam) @ q.T
        else:
            a = rng.standard_normal((n, n)) * rng.uniform(0.1, 100.0)
            h = a + a.T + (rng.uniform(0, 20) if t % 2 else 0.0) * np.eye(n)
        ref = _full_clip(h, 0.01)
        out = np.empty_like(h)
        assert _clip_partial(h, 0.01, out)  # no fallback needed
        got = clip_below(h, 0.01)
        assert np.array_equal(got, got.T)
        assert np.abs(got - ref).max() <= 1e-10 * max(1.0, np.abs(ref).max())
        assert np.linalg.eigvalsh(got).min() >= 0.01 - 1e-9 * max(1.0, np.abs(ref).max())


def test_an_already_clipped_matrix_is_returned_as_it_is() -> None:
    h = np.diag([3.0, 0.5, 0.02])
    assert np.array_equal(clip_below(h, 0.01), h)
