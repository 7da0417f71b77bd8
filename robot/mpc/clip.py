"""The eigenvalue clip of the condensed QP's Hessian, computing only the eigenpairs it moves.

The condensed Lagrangian Hessian (robot/mpc/condensed_kernel.py) is indefinite in almost every
QP with duals (the CBF rows' curvature), and the SQP converges in few QPs only with the exact
clip H + sum_(lambda_e < floor) (floor - lambda_e) v_e v_e' (cheaper convexifications cost
QPs and accuracy: docs/mpc.md).  A full symmetric eigendecomposition (LAPACK's dsyevd through
numba) spends most of its time on the QL iterations of all n eigenvectors and on the BLAS
calls of a 24 x 24 problem.  Here: Householder tridiagonalisation H = Q T Q' (its Q
accumulated), T's eigenvalues by the implicit QL method without vectors, and only the
eigenvectors below the floor, by inverse iteration on T (partial pivoting, re-orthogonalised
against the ones found before), mapped back by Q.  Every vector is checked (finite, residual
|H v - lambda v| small); if any check fails, LAPACK's eigh does the clip.

Example:
    >>> import numpy as np
    >>> h = np.array([[2.0, 1.0], [1.0, -1.0]])
    >>> c = clip_below(h, 0.01)
    >>> bool(np.all(np.linalg.eigvalsh(c) >= 0.01 - 1e-12))
    True
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def _sym_dot4(a, j0, x, l):  # pragma: no cover - compiled
    """(S x)_j for j = j0 .. j0 + 3 (all <= l), S the symmetric matrix whose lower triangle
    ``a`` holds (S[j, k] = a[j, k] for k <= j, a[k, j] above), summed over k = 0 .. l in order:
    each sum is the serial loop's, bit for bit; four of them side by side let the CPU overlap
    their additions (a 24 x 24 clip is latency-bound, not flop-bound)."""
    g0 = g1 = g2 = g3 = 0.0
    for k in range(j0 + 1):  # below every row's diagonal
        xk = x[k]
        g0 += a[j0, k] * xk
        g1 += a[j0 + 1, k] * xk
        g2 += a[j0 + 2, k] * xk
        g3 += a[j0 + 3, k] * xk
    x1, x2, x3 = x[j0 + 1], x[j0 + 2], x[j0 + 3]  # the 4 x 4 diagonal block's upper part
    g0 += a[j0 + 1, j0] * x1
    g1 += a[j0 + 1, j0 + 1] * x1
    g2 += a[j0 + 2, j0 + 1] * x1
    g3 += a[j0 + 3, j0 + 1] * x1
    g0 += a[j0 + 2, j0] * x2
    g1 += a[j0 + 2, j0 + 1] * x2
    g2 += a[j0 + 2, j0 + 2] * x2
    g3 += a[j0 + 3, j0 + 2] * x2
    g0 += a[j0 + 3, j0] * x3
    g1 += a[j0 + 3, j0 + 1] * x3
    g2 += a[j0 + 3, j0 + 2] * x3
    g3 += a[j0 + 3, j0 + 3] * x3
    for k in range(j0 + 4, l + 1):  # above every row's diagonal: a's columns
        xk = x[k]
        g0 += a[k, j0] * xk
        g1 += a[k, j0 + 1] * xk
        g2 += a[k, j0 + 2] * xk
        g3 += a[k, j0 + 3] * xk
    return g0, g1, g2, g3


@njit(cache=True)
def tridiagonalise(a, d, e):  # pragma: no cover - compiled
    """Householder reduction of the symmetric ``a`` (overwritten by Q) to T = Q' a Q with
    diagonal ``d`` and sub-diagonal ``e[1:]`` (e[0] = 0) (the tred2 algorithm).  The
    independent dot products are taken four at a time (_sym_dot4, and the accumulation of Q):
    the same sums in the same order as the one-at-a-time loops, so the same bits."""
    n = a.shape[0]
    for i in range(n - 1, 0, -1):
        l = i - 1  # noqa: E741
        h = 0.0
        if l > 0:
            scale = 0.0
            for k in range(l + 1):
                scale += abs(a[i, k])
            if scale == 0.0:
                e[i] = a[i, l]
            else:
                for k in range(l + 1):
                    a[i, k] /= scale
                    h += a[i, k] * a[i, k]
                f = a[i, l]
                g = -math.sqrt(h) if f >= 0.0 else math.sqrt(h)
                e[i] = scale * g
                h -= f * g
                a[i, l] = f - g
                # e[j] = (S a[i, :l+1])_j / h: no sum reads column i, which the loop writes
                x = a[i]
                j = 0
                while j + 3 <= l:
                    g0, g1, g2, g3 = _sym_dot4(a, j, x, l)
                    e[j], e[j + 1], e[j + 2], e[j + 3] = g0 / h, g1 / h, g2 / h, g3 / h
                    j += 4
                while j <= l:
                    g = 0.0
                    for k in range(j + 1):
                        g += a[j, k] * a[i, k]
                    for k in range(j + 1, l + 1):
                        g += a[k, j] * a[i, k]
                    e[j] = g / h
                    j += 1
                f = 0.0
                for j in range(l + 1):
                    a[j, i] = a[i, j] / h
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
    d[0] = 0.0
    e[0] = 0.0
    for i in range(n):  # accumulate Q
        l = i - 1  # noqa: E741
        if d[i] != 0.0:
            # g_j = a[i, :l+1] . a[:l+1, j], then column j -= g_j a[:l+1, i]: no g reads a
            # column the updates write (j <= l < i), so four g at a time, then their updates
            j = 0
            while j <= l:
                w = min(4, l + 1 - j)
                g0 = g1 = g2 = g3 = 0.0
                if w == 4:
                    for k in range(l + 1):
                        aik = a[i, k]
                        g0 += aik * a[k, j]
                        g1 += aik * a[k, j + 1]
                        g2 += aik * a[k, j + 2]
                        g3 += aik * a[k, j + 3]
                else:
                    for k in range(l + 1):
                        aik = a[i, k]
                        g0 += aik * a[k, j]
                        if w > 1:
                            g1 += aik * a[k, j + 1]
                        if w > 2:
                            g2 += aik * a[k, j + 2]
                for k in range(l + 1):
                    aki = a[k, i]
                    a[k, j] -= g0 * aki
                    if w > 1:
                        a[k, j + 1] -= g1 * aki
                    if w > 2:
                        a[k, j + 2] -= g2 * aki
                    if w > 3:
                        a[k, j + 3] -= g3 * aki
                j += w
        d[i] = a[i, i]
        a[i, i] = 1.0
        for j in range(l + 1):
            a[j, i] = 0.0
            a[i, j] = 0.0


@njit(cache=True)
def tridiagonal_eigenvalues(d, e):  # pragma: no cover - compiled
    """The eigenvalues of the symmetric tridiagonal (d, e[1:]) in ``d`` (unsorted), by the
    implicit QL method without vectors; ``e`` is destroyed.  False if it did not converge."""
    n = d.shape[0]
    for i in range(1, n):
        e[i - 1] = e[i]
    e[n - 1] = 0.0
    for l in range(n):  # noqa: E741
        it = 0
        while True:
            m = l
            while m < n - 1:
                dd = abs(d[m]) + abs(d[m + 1])
                if abs(e[m]) <= 2.2e-16 * dd:
                    break
                m += 1
            if m == l:
                break
            it += 1
            if it > 60:
                return False
            g = (d[l + 1] - d[l]) / (2.0 * e[l])
            r = math.sqrt(g * g + 1.0)
            g = d[m] - d[l] + e[l] / (g + (r if g >= 0.0 else -r))
            s = 1.0
            c = 1.0
            p = 0.0
            i = m - 1
            early = False
            while i >= l:
                f = s * e[i]
                b = c * e[i]
                r = math.sqrt(f * f + g * g)  # (hypot: 3x slower; no overflow here)
                e[i + 1] = r
                if r == 0.0:
                    d[i + 1] -= p
                    e[m] = 0.0
                    early = True
                    break
                s = f / r
                c = g / r
                g = d[i + 1] - p
                r = (d[i] - g) * s + 2.0 * c * b
                p = s * r
                d[i + 1] = g + p
                g = c * r - b
                i -= 1
            if early:
                continue
            d[l] -= p
            e[l] = g
            e[m] = 0.0
    return True


@njit(cache=True)
def _factor(d, e, shift, tiny, u0, u1, u2, mult, swap):  # pragma: no cover
    """T - shift I = L U, T = (d, e[1:]), by Gaussian elimination with partial pivoting (the
    factors in the scratch arrays); zero pivots are replaced by ``tiny``."""
    n = d.shape[0]
    c0 = d[0] - shift
    c1 = e[1] if n > 1 else 0.0
    for i in range(n - 1):
        below = e[i + 1]  # T[i+1, i]
        nd = d[i + 1] - shift
        nf = e[i + 2] if i + 2 < n else 0.0
        if abs(c0) >= abs(below):
            if c0 == 0.0:
                c0 = tiny
            m = below / c0
            u0[i], u1[i], u2[i] = c0, c1, 0.0
            swap[i] = False
            c0, c1 = nd - m * c1, nf
        else:
            m = c0 / below
            u0[i], u1[i], u2[i] = below, nd, nf
            swap[i] = True
            c0, c1 = c1 - m * nd, -m * nf
        mult[i] = m
    if c0 == 0.0:
        c0 = tiny
    u0[n - 1], u1[n - 1], u2[n - 1] = c0, 0.0, 0.0


@njit(cache=True)
def _solve_factored(x, u0, u1, u2, mult, swap):  # pragma: no cover
    """x <- (T - shift I)^-1 x from _factor's factors (one factorisation serves every
    inverse iteration of a shift: the same factors each time, so the same bits)."""
    n = x.shape[0]
    for i in range(n - 1):
        if swap[i]:
            x[i], x[i + 1] = x[i + 1], x[i]
        x[i + 1] -= mult[i] * x[i]
    for i in range(n - 1, -1, -1):
        acc = x[i]
        if i + 1 < n:
            acc -= u1[i] * x[i + 1]
        if i + 2 < n:
            acc -= u2[i] * x[i + 2]
        x[i] = acc / u0[i]


@njit(cache=True)
def _matvec(m, x, out, shift, c):  # pragma: no cover - compiled
    """out[i] = sum_j m[i, j] x[j] (``shift``: c x[i] + that sum), summed from the first term
    in j order as the serial loop does (its bits), four rows side by side."""
    n = m.shape[0]
    i = 0
    while i + 4 <= n:
        a0 = a1 = a2 = a3 = 0.0
        if shift:
            a0, a1, a2, a3 = c * x[i], c * x[i + 1], c * x[i + 2], c * x[i + 3]
        for j in range(n):
            xj = x[j]
            a0 += m[i, j] * xj
            a1 += m[i + 1, j] * xj
            a2 += m[i + 2, j] * xj
            a3 += m[i + 3, j] * xj
        out[i], out[i + 1], out[i + 2], out[i + 3] = a0, a1, a2, a3
        i += 4
    while i < n:
        acc = c * x[i] if shift else 0.0
        for j in range(n):
            acc += m[i, j] * x[j]
        out[i] = acc
        i += 1


@njit(cache=True)
def _clip_partial(h, floor, out):  # pragma: no cover - compiled
    """``out`` = h clipped at ``floor`` from the eigenpairs below it only; False if a check
    failed (out is then unusable)."""
    n = h.shape[0]
    q = h.copy()
    d = np.empty(n)
    e = np.empty(n)
    tridiagonalise(q, d, e)
    lam = d.copy()
    off = e.copy()
    if not tridiagonal_eigenvalues(lam, off):
        return False
    norm = 0.0
    for i in range(n):
        norm = max(norm, abs(d[i]) + abs(e[i]) + (abs(e[i + 1]) if i + 1 < n else 0.0))
    tiny = 2.2e-16 * max(norm, 1e-100)
    low = np.sort(lam)
    r = 0
    while r < n and low[r] < floor:
        r += 1
    for i in range(n):
        for j in range(n):
            out[i, j] = h[i, j]
    if r == 0:
        return True
    z = np.empty((r, n))
    u0, u1, u2, mult = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    swap = np.zeros(n, dtype=np.bool_)
    v = np.empty(n)
    resid = np.empty(n)
    for k in range(r):
        x = z[k]
        for i in range(n):
            x[i] = 1.0 + 0.01 * ((i * 7 + k * 3) % 11)  # a fixed start off any symmetry
        _factor(d, e, low[k], tiny, u0, u1, u2, mult, swap)
        for _it in range(3):
            _solve_factored(x, u0, u1, u2, mult, swap)
            for kk in range(k):  # re-orthogonalise against the vectors found before
                dot = 0.0
                for i in range(n):
                    dot += z[kk, i] * x[i]
                for i in range(n):
                    x[i] -= dot * z[kk, i]
            nrm = 0.0
            for i in range(n):
                nrm += x[i] * x[i]
            nrm = math.sqrt(nrm)
            if not (nrm > 0.0 and math.isfinite(nrm)):
                return False
            for i in range(n):
                x[i] /= nrm
        # the eigenvector of h: v = Q x; checked by its residual (four rows at a time: the
        # same sums, overlapped)
        _matvec(q, x, v, False, 0.0)
        _matvec(h, v, resid, True, -low[k])
        res = 0.0
        for i in range(n):
            res = max(res, abs(resid[i]))
        if not res <= 1e-9 * max(norm, 1.0):
            return False
        gap = floor - low[k]
        for i in range(n):
            gi = gap * v[i]
            for j in range(n):
                out[i, j] += gi * v[j]
    return True


@njit(cache=True)
def clip_below(h, floor):  # pragma: no cover - compiled
    """The symmetric ``h`` with every eigenvalue below ``floor`` raised to it (eigenvectors
    kept); LAPACK's full eigendecomposition when the partial one fails a check."""
    n = h.shape[0]
    out = np.empty((n, n))
    if _clip_partial(h, floor, out):
        for i in range(n):  # exactly symmetric, as the QP needs
            for j in range(i):
                out[i, j] = out[j, i] = 0.5 * (out[i, j] + out[j, i])
        return out
    lam, vec = np.linalg.eigh(h)
    for i in range(n):
        lam[i] = max(lam[i], floor)
    return (vec * lam) @ vec.T
