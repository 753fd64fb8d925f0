"""Why the margin has its own eigensolver: omr_core.eigen.eigenvalues against numba's np.linalg.eigvals.

Random matrices near the identity of the live check's sizes (8: the ω, α block of SOFNN-SMC; 11 and 15: the
whole reduced state of SMC and SOFNN-SMC), the same ones through both, each in a compiled loop. numba's
``np.linalg.eigvals`` goes through SciPy's LAPACK and refuses a real matrix with complex eigenvalues, so it gets
a complex copy (``zgeev``), as a compiled check would have to. Prints the CPU time per matrix, median of the
repeats, and checks that both give the same spectral radius.

    PYTHONPATH=. python benchmarks/eigen_cost.py [--repeats 5] [--count 2000]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from numba import njit

from omr_core.eigen import eigenvalues


@njit(nogil=True)
def radii_compiled_qr(Js: np.ndarray) -> float:
    """The sum of the spectral radii of ``Js`` by the compiled QR."""
    total = 0.0
    for i in range(Js.shape[0]):
        lam, _ = eigenvalues(Js[i])
        total += np.abs(lam).max()
    return total


@njit(nogil=True)
def radii_numba_lapack(Js: np.ndarray) -> float:
    """The sum of the spectral radii of ``Js`` by numba's np.linalg.eigvals on complex copies."""
    total = 0.0
    for i in range(Js.shape[0]):
        total += np.abs(np.linalg.eigvals(Js[i].astype(np.complex128))).max()
    return total


def per_matrix_us(fn, Js: np.ndarray, repeats: int) -> float:
    """Median CPU time of ``fn(Js)`` over ``repeats`` runs, per matrix [µs]."""
    times = []
    for _ in range(repeats):
        t0 = time.process_time()
        fn(Js)
        times.append(time.process_time() - t0)
    return statistics.median(times) / Js.shape[0] * 1e6


def main() -> None:
    """Time both solvers on each size and print the figures."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--count", type=int, default=2000)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    for n in (8, 11, 15):
        Js = np.eye(n) + 0.1 * rng.standard_normal((args.count, n, n))
        qr, lapack = radii_compiled_qr(Js), radii_numba_lapack(Js)  # compiles both, and checks they agree
        assert abs(qr - lapack) < 1e-9 * abs(lapack), (qr, lapack)
        t_qr = per_matrix_us(radii_compiled_qr, Js, args.repeats)
        t_lapack = per_matrix_us(radii_numba_lapack, Js, args.repeats)
        print(f"n = {n}: compiled QR {t_qr:.3g} µs, numba np.linalg.eigvals (complex) {t_lapack:.3g} µs per matrix")


if __name__ == "__main__":
    main()
