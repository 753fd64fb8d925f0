r"""The eigenvalues of the margin's small Jacobians (n ≤ 15), compiled: balancing, Hessenberg reduction, shifted QR.

Why not numpy's or SciPy's eigensolver inside the compiled check: numba compiles ``np.linalg.eigvals`` through
SciPy's LAPACK bindings (``scipy.linalg.cython_lapack``), and SciPy is not a runtime dependency of this package
(requirements/runtime.txt); on a real matrix it raises ``ValueError`` ("must not cause a domain change") as soon as
an eigenvalue is complex, which the closed-loop Jacobian's are, so it would have to run complex (``zgeev``) on a
copy; and that route costs 30 / 56 / 103 µs per matrix of size 8 / 11 / 15 against 5.5 / 11 / 22 µs here (CPU time,
medians of 3 runs of ``PYTHONPATH=. python benchmarks/eigen_cost.py`` at load 10-14), about 5 times as much, where
the live check's cost bar is 5 % of the kernel (README, "Stability margin"). A QR iteration that does not converge
returns ``ok`` False instead of raising inside ``nogil`` code, and the engine then takes numpy's LAPACK in Python
(:func:`omr_core.jacobian.spectral_margin`). The algorithms are the textbook ones (EISPACK's balanc, elmhes, hqr);
tests/core/test_margin.py checks them against numpy on generated matrices, badly scaled ones included.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def _balance(a, n):
    """Balance a (1-based, n×n) by powers of 2 so that rows and columns have similar norms (eigenvalues kept)."""
    done = False
    while not done:
        done = True
        for i in range(1, n + 1):
            r = 0.0
            c = 0.0
            for j in range(1, n + 1):
                if j != i:
                    c += abs(a[j, i])
                    r += abs(a[i, j])
            if c != 0.0 and r != 0.0:
                g = r / 2.0
                f = 1.0
                tot = c + r
                while c < g:
                    f *= 2.0
                    c *= 4.0
                g = r * 2.0
                while c > g:
                    f /= 2.0
                    c /= 4.0
                if (c + r) / f < 0.95 * tot:
                    done = False
                    for j in range(1, n + 1):
                        a[i, j] /= f
                        a[j, i] *= f


@njit(cache=True, nogil=True)
def _hessenberg(a, n):
    """Reduce a (1-based) to upper Hessenberg form by stabilised elimination (eigenvalues kept)."""
    for m in range(2, n):
        x = 0.0
        i = m
        for j in range(m, n + 1):
            if abs(a[j, m - 1]) > abs(x):
                x = a[j, m - 1]
                i = j
        if i != m:
            for j in range(m - 1, n + 1):
                a[i, j], a[m, j] = a[m, j], a[i, j]
            for j in range(1, n + 1):
                a[j, i], a[j, m] = a[j, m], a[j, i]
        if x != 0.0:
            for i in range(m + 1, n + 1):
                y = a[i, m - 1]
                if y != 0.0:
                    y /= x
                    a[i, m - 1] = y
                    for j in range(m, n + 1):
                        a[i, j] -= y * a[m, j]
                    for j in range(1, n + 1):
                        a[j, m] += y * a[j, i]
    for i in range(3, n + 1):
        for j in range(1, i - 1):
            a[i, j] = 0.0


@njit(cache=True, nogil=True)
def _hqr(a, n, wr, wi):
    """Eigenvalues of an upper Hessenberg a (1-based) by the shifted (Francis double-step) QR algorithm.

    Returns False if an eigenvalue did not converge in 60 iterations (the caller falls back to LAPACK).
    """
    anorm = 0.0
    for i in range(1, n + 1):
        for j in range(max(i - 1, 1), n + 1):
            anorm += abs(a[i, j])
    nn = n
    t = 0.0
    p = q = r = x = y = z = w = 0.0
    while nn >= 1:
        its = 0
        while True:
            l = 1  # noqa: E741
            for ll in range(nn, 1, -1):
                s = abs(a[ll - 1, ll - 1]) + abs(a[ll, ll])
                if s == 0.0:
                    s = anorm
                if abs(a[ll, ll - 1]) + s == s:
                    a[ll, ll - 1] = 0.0
                    l = ll  # noqa: E741
                    break
            x = a[nn, nn]
            if l == nn:  # one root found
                wr[nn] = x + t
                wi[nn] = 0.0
                nn -= 1
            else:
                y = a[nn - 1, nn - 1]
                w = a[nn, nn - 1] * a[nn - 1, nn]
                if l == nn - 1:  # two roots found
                    p = 0.5 * (y - x)
                    q = p * p + w
                    z = math.sqrt(abs(q))
                    x += t
                    if q >= 0.0:
                        z = p + (z if p >= 0.0 else -z)
                        wr[nn - 1] = wr[nn] = x + z
                        if z != 0.0:
                            wr[nn] = x - w / z
                        wi[nn - 1] = wi[nn] = 0.0
                    else:
                        wr[nn - 1] = wr[nn] = x + p
                        wi[nn - 1] = -z
                        wi[nn] = z
                    nn -= 2
                else:  # no roots yet: a double-shift QR step
                    if its == 60:
                        return False
                    if its == 10 or its == 20 or its == 40:  # exceptional shift
                        t += x
                        for i in range(1, nn + 1):
                            a[i, i] -= x
                        s = abs(a[nn, nn - 1]) + abs(a[nn - 1, nn - 2])
                        y = x = 0.75 * s
                        w = -0.4375 * s * s
                    its += 1
                    m = nn - 2
                    while m >= l:
                        z = a[m, m]
                        r = x - z
                        s = y - z
                        p = (r * s - w) / a[m + 1, m] + a[m, m + 1]
                        q = a[m + 1, m + 1] - z - r - s
                        r = a[m + 2, m + 1]
                        s = abs(p) + abs(q) + abs(r)
                        p /= s
                        q /= s
                        r /= s
                        if m == l:
                            break
                        u = abs(a[m, m - 1]) * (abs(q) + abs(r))
                        v = abs(p) * (abs(a[m - 1, m - 1]) + abs(z) + abs(a[m + 1, m + 1]))
                        if u + v == v:
                            break
                        m -= 1
                    for i in range(m + 2, nn + 1):
                        a[i, i - 2] = 0.0
                        if i != m + 2:
                            a[i, i - 3] = 0.0
                    for k in range(m, nn):
                        if k != m:
                            p = a[k, k - 1]
                            q = a[k + 1, k - 1]
                            r = 0.0
                            if k != nn - 1:
                                r = a[k + 2, k - 1]
                            x = abs(p) + abs(q) + abs(r)
                            if x != 0.0:
                                p /= x
                                q /= x
                                r /= x
                        s = math.sqrt(p * p + q * q + r * r)
                        if p < 0.0:
                            s = -s
                        if s != 0.0:
                            if k == m:
                                if l != m:
                                    a[k, k - 1] = -a[k, k - 1]
                            else:
                                a[k, k - 1] = -s * x
                            p += s
                            x = p / s
                            y = q / s
                            z = r / s
                            q /= p
                            r /= p
                            for j in range(k, nn + 1):
                                p = a[k, j] + q * a[k + 1, j]
                                if k != nn - 1:
                                    p += r * a[k + 2, j]
                                    a[k + 2, j] -= p * z
                                a[k + 1, j] -= p * y
                                a[k, j] -= p * x
                            mmin = nn if nn < k + 3 else k + 3
                            for i in range(l, mmin + 1):
                                p = x * a[i, k] + y * a[i, k + 1]
                                if k != nn - 1:
                                    p += z * a[i, k + 2]
                                    a[i, k + 2] -= p * r
                                a[i, k + 1] -= p * q
                                a[i, k] -= p
            if l >= nn - 1:  # the active block is solved: restart on the deflated matrix
                break
    return True


@njit(cache=True, nogil=True)
def eigenvalues(J):
    """Eigenvalues of a small real square matrix: balancing, Hessenberg reduction, shifted QR.

    Parameters
    ----------
    J : ndarray, shape (n, n)

    Returns
    -------
    lam : ndarray, shape (n,), complex128
        The eigenvalues (in no particular order).
    ok : bool
        False if the QR iteration did not converge (``lam`` is then meaningless).
    """
    n = J.shape[0]
    a = np.zeros((n + 1, n + 1))
    for i in range(n):
        for j in range(n):
            a[i + 1, j + 1] = J[i, j]
    _balance(a, n)
    _hessenberg(a, n)
    wr = np.zeros(n + 1)
    wi = np.zeros(n + 1)
    ok = _hqr(a, n, wr, wi)
    lam = np.empty(n, dtype=np.complex128)
    for i in range(n):
        lam[i] = complex(wr[i + 1], wi[i + 1])
    return lam, ok


@njit(cache=True, nogil=True)
def _lu(B):
    """In-place LU factorisation with partial pivoting of a complex square matrix; returns the pivots."""
    n = B.shape[0]
    piv = np.arange(n)
    for c in range(n):
        p = c
        for r in range(c + 1, n):
            if abs(B[r, c]) > abs(B[p, c]):
                p = r
        if p != c:
            for k in range(n):
                B[c, k], B[p, k] = B[p, k], B[c, k]
            piv[c], piv[p] = piv[p], piv[c]
        if B[c, c] == 0.0:
            B[c, c] = 1e-300  # exactly singular: the shift makes this a direction of the eigenvector
        for r in range(c + 1, n):
            f = B[r, c] / B[c, c]
            B[r, c] = f
            for k in range(c + 1, n):
                B[r, k] -= f * B[c, k]
    return piv


@njit(cache=True, nogil=True)
def _lu_solve(B, piv, b, transpose):
    """Solve (P⁻¹LU) x = b, or its transpose, with the factors of :func:`_lu` (P B = L U)."""
    n = B.shape[0]
    x = np.empty(n, dtype=np.complex128)
    if not transpose:
        for r in range(n):
            x[r] = b[piv[r]]
        for r in range(n):
            for k in range(r):
                x[r] -= B[r, k] * x[k]
        for r in range(n - 1, -1, -1):
            for k in range(r + 1, n):
                x[r] -= B[r, k] * x[k]
            x[r] /= B[r, r]
        return x
    y = b.copy()  # Bᵀ = Uᵀ Lᵀ P: solve Uᵀ z = b, Lᵀ u = z, x = Pᵀ u
    for r in range(n):
        for k in range(r):
            y[r] -= B[k, r] * y[k]
        y[r] /= B[r, r]
    for r in range(n - 1, -1, -1):
        for k in range(r + 1, n):
            y[r] -= B[k, r] * y[k]
    for r in range(n):
        x[piv[r]] = y[r]
    return x
