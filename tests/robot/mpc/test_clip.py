"""The partial eigenvalue clip (robot/mpc/clip.py) against the full eigendecomposition's."""

from __future__ import annotations

import numpy as np
import pytest

from robot.mpc.clip import _clip_partial, _matvec, clip_below, tridiagonalise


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


def _tred2_one_at_a_time(a: np.ndarray, d: np.ndarray, e: np.ndarray) -> None:
    """tridiagonalise as it was before its dot products were taken four at a time (the
    textbook tred2 loops, one sum at a time): the reference for bitwise equality."""
    n = a.shape[0]
    for i in range(n - 1, 0, -1):
        l = i - 1  # noqa: E741
        h = 0.0
        if l > 0:
            scale = 0.0
            for k in range(l + 1):  # in order (np.sum adds pairwise)
                scale += abs(a[i, k])
            if scale == 0.0:
                e[i] = a[i, l]
            else:
                for k in range(l + 1):
                    a[i, k] /= scale
                    h += a[i, k] * a[i, k]
                f = a[i, l]
                g = -np.sqrt(h) if f >= 0.0 else np.sqrt(h)
                e[i] = scale * g
                h -= f * g
                a[i, l] = f - g
                f = 0.0
                for j in range(l + 1):
                    a[j, i] = a[i, j] / h
                    g = 0.0
                    for k in range(j + 1):
                        g += a[j, k] * a[i, k]
                    for k in range(j + 1, l + 1):
                        g += a[k, j] * a[i, k]
                    e[j] = g / h
                    f += e[j] * a[i, j]
                hh = f / (h + h)
                for j in range(l + 1):
                    f = a[i, j]
                    g = e[j] - hh * f
                    e[j] = g
                    for k in range(j + 1):
                        a[j, k] -= f * e[k] + g * a[i, k]
        else:
            e[i] = a[i, l]
        d[i] = h
    d[0] = e[0] = 0.0
    for i in range(n):
        l = i - 1  # noqa: E741
        if d[i] != 0.0:
            for j in range(l + 1):
                g = 0.0
                for k in range(l + 1):
                    g += a[i, k] * a[k, j]
                for k in range(l + 1):
                    a[k, j] -= g * a[k, i]
        d[i] = a[i, i]
        a[i, i] = 1.0
        a[: l + 1, i] = 0.0
        a[i, : l + 1] = 0.0


@pytest.mark.parametrize("n", [1, 2, 3, 5, 6, 9, 24])
def test_four_sums_at_a_time_give_the_serial_loops_bits(n: int) -> None:
    # the clip's dot products run four side by side for speed; each sum keeps its order, so
    # the plans stay bitwise (benchmarks/mpc_plan_digest.py): Q, T and the matrix-vector
    # products equal the one-at-a-time loops' to the last bit (odd n: the remainders)
    rng = np.random.default_rng(100 + n)
    for _ in range(5):
        a = rng.standard_normal((n, n)) * rng.uniform(0.1, 50.0)
        h = a + a.T
        q, d, e = h.copy(), np.empty(n), np.empty(n)
        tridiagonalise(q, d, e)
        q_ref, d_ref, e_ref = h.copy(), np.empty(n), np.empty(n)
        _tred2_one_at_a_time(q_ref, d_ref, e_ref)
        for got, want in ((q, q_ref), (d, d_ref), (e, e_ref)):
            assert got.tobytes() == want.tobytes()
        x, out = rng.standard_normal(n), np.empty(n)
        _matvec(h, x, out, False, 0.0)
        want = np.array([sum((h[i, j] * x[j] for j in range(n)), 0.0) for i in range(n)])
        assert out.tobytes() == want.tobytes()
        _matvec(h, x, out, True, -0.7)
        want = np.array([sum((h[i, j] * x[j] for j in range(n)), -0.7 * x[i]) for i in range(n)])
        assert out.tobytes() == want.tobytes()
