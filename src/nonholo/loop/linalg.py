"""Allocation-free small dense linear algebra for the loop kernels.

Plain functions of arrays and sizes (no binding): the Python path calls
them as they are, the compiled core wraps them with ``numba.njit``.
"""

from __future__ import annotations

import math

__all__ = ["rank2_lost", "solve2", "ldl_factor", "ldl_solve", "ldl_solve_vec", "lu_solve_vec"]


def rank2_lost(R, n):
    """True when the n×2 matrix R has σ_min/σ_max ≤ 1e-8 (or is not finite): the rank check of Assumption 3.

    From the Gram matrix G = RᵀR in closed form: λ_max(G) = tr/2 + √(((a − c)/2)² + b²) and det G as the sum of the
    squared 2×2 minors of R (Cauchy–Binet, no cancellation between terms); σ_min²/σ_max² = det G / λ_max² ≤ 1e-16.
    """
    a = 0.0
    b = 0.0
    c = 0.0
    det = 0.0
    for i in range(n):
        a += R[i, 0] * R[i, 0]
        b += R[i, 0] * R[i, 1]
        c += R[i, 1] * R[i, 1]
        for j in range(i + 1, n):
            minor = R[i, 0] * R[j, 1] - R[j, 0] * R[i, 1]
            det += minor * minor
    half = 0.5 * (a - c)
    lmax = 0.5 * (a + c) + math.sqrt(half * half + b * b)
    return not (det > 1e-16 * lmax * lmax)


def solve2(a00, a01, a10, a11, b0, b1):
    """Solve the 2×2 system [[a00, a01], [a10, a11]] x = b; returns (x0, x1).

    Cramer's rule with one division: x = adj(A) b / det A.  For n = 2 it is forward stable (Higham, *Accuracy and
    Stability of Numerical Algorithms*, 2nd ed., §1.10.1), with no branch and one division where elimination with
    pivoting has a branch and two divisions in sequence — both on the loop's critical path (the reference's u̇_d
    and the torque split), about 17 ns of a paper-case right-hand side.  A singular A gives non-finite x, which the
    loop's finiteness checks report.
    """
    r = 1.0 / (a00 * a11 - a01 * a10)
    return (a11 * b0 - a01 * b1) * r, (a00 * b1 - a10 * b0) * r


def ldl_factor(A, dinv, k):
    """A = L diag(d) Lᵀ in place for a symmetric positive definite A (k × k, lower part read).

    The diagonal of A keeps d, ``dinv`` (k,) receives 1/d.
    """
    for j in range(k):
        d = A[j, j]
        for l in range(j):
            d -= A[j, l] * A[j, l] * A[l, l]
        A[j, j] = d
        r = 1.0 / d
        dinv[j] = r
        for i in range(j + 1, k):
            s = A[i, j]
            for l in range(j):
                s -= A[i, l] * A[j, l] * A[l, l]
            A[i, j] = s * r


def ldl_solve(A, dinv, X, k, c):
    """Solve (L D Lᵀ) X = X in place; X of shape (k, c), A and dinv from :func:`ldl_factor`."""
    for col in range(c):
        for i in range(k):
            s = X[i, col]
            for l in range(i):
                s -= A[i, l] * X[l, col]
            X[i, col] = s
        for i in range(k):
            X[i, col] = X[i, col] * dinv[i]
        for i in range(k - 1, -1, -1):
            s = X[i, col]
            for l in range(i + 1, k):
                s -= A[l, i] * X[l, col]
            X[i, col] = s


def ldl_solve_vec(A, dinv, x, k):
    """Solve (L D Lᵀ) x = x in place for one vector x (k,)."""
    for i in range(k):
        s = x[i]
        for l in range(i):
            s -= A[i, l] * x[l]
        x[i] = s
    for i in range(k):
        x[i] = x[i] * dinv[i]
    for i in range(k - 1, -1, -1):
        s = x[i]
        for l in range(i + 1, k):
            s -= A[l, i] * x[l]
        x[i] = s


def lu_solve_vec(A, b, k):
    """Gaussian elimination with partial pivoting: A (k × k) and b (k,) are overwritten, b holds x."""
    for j in range(k):
        p = j
        amax = abs(A[j, j])
        for i in range(j + 1, k):
            if abs(A[i, j]) > amax:
                amax = abs(A[i, j])
                p = i
        if p != j:
            for l in range(k):
                tmp = A[j, l]
                A[j, l] = A[p, l]
                A[p, l] = tmp
            tmp = b[j]
            b[j] = b[p]
            b[p] = tmp
        for i in range(j + 1, k):
            f = A[i, j] / A[j, j]
            for l in range(j + 1, k):
                A[i, l] -= f * A[j, l]
            b[i] -= f * b[j]
    for i in range(k - 1, -1, -1):
        s = b[i]
        for l in range(i + 1, k):
            s -= A[i, l] * b[l]
        b[i] = s / A[i, i]
