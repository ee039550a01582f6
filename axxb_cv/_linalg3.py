"""Symmetric 3x3 linear algebra in Python floats: the closed forms' last step.

Every closed form ends in one or two 3x3 normal equations.  For a single 3x3 matrix numpy's
fixed cost per call (argument checks, the LAPACK dispatch, the result array) is several
times the arithmetic, and the alternations of some solvers solve one per step; here the
solve is a few dozen float operations.  Batches of matrices belong in numpy; these
functions take one matrix.

The eigenvalues for the rank tests stay with LAPACK (:func:`numpy.linalg.eigvalsh`): the
trigonometric closed form for 3x3 eigenvalues loses half the digits of the small ones where
two eigenvalues nearly coincide, which is exactly the rank-deficient case those tests must
see.  What is done here is cheaper and cannot be wrong: :func:`eigenvalue_ratio_bounds` gives
*lower bounds* of the eigenvalue ratios from the matrix's invariants, with the rounding of
their evaluation accounted for, so that a rank test can pass a clearly well-conditioned
matrix without LAPACK and leave every doubtful one to it.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["eigenvalue_ratio_bounds", "solve_spd3", "solve_spd3_floats"]

_EPS = np.finfo(float).eps


def solve_spd3(S, rhs) -> np.ndarray:
    """``x`` with ``S x = rhs`` for a symmetric positive definite 3x3 ``S`` (Cholesky).

    Parameters
    ----------
    S : ndarray, shape (3, 3), or nested sequence
        Symmetric positive definite; only the lower triangle is read.
    rhs : ndarray, shape (3,), or sequence

    Returns
    -------
    ndarray, shape (3,), float64
        A Cholesky solve, backward stable for symmetric positive definite ``S``.  Falls back
        to :func:`numpy.linalg.solve` when a pivot is not positive (a matrix that rounding
        has made indefinite: only matrices a rank test has passed should get here).
    """
    return np.array(solve_spd3_floats(S, rhs))


def solve_spd3_floats(S, rhs) -> tuple[float, float, float]:
    """:func:`solve_spd3` as a tuple of Python floats, for callers that go on in floats."""
    rows = S.tolist() if isinstance(S, np.ndarray) else S
    (s00, _, _), (s10, s11, _), (s20, s21, s22) = rows
    y0, y1, y2 = rhs.tolist() if isinstance(rhs, np.ndarray) else rhs
    p0 = s00
    if not p0 > 0:
        return _general_solve(rows, (y0, y1, y2))
    l0 = math.sqrt(p0)
    l10, l20 = s10 / l0, s20 / l0
    p1 = s11 - l10 * l10
    if not p1 > 0:
        return _general_solve(rows, (y0, y1, y2))
    l1 = math.sqrt(p1)
    l21 = (s21 - l20 * l10) / l1
    p2 = s22 - l20 * l20 - l21 * l21
    if not p2 > 0:
        return _general_solve(rows, (y0, y1, y2))
    l2 = math.sqrt(p2)
    # L z = rhs, then L^T x = z
    z0 = y0 / l0
    z1 = (y1 - l10 * z0) / l1
    z2 = (y2 - l20 * z0 - l21 * z1) / l2
    x2 = z2 / l2
    x1 = (z1 - l21 * x2) / l1
    x0 = (z0 - l10 * x1 - l20 * x2) / l0
    return x0, x1, x2


def _general_solve(rows, rhs) -> tuple[float, float, float]:
    x0, x1, x2 = np.linalg.solve(np.asarray(rows, dtype=float),
                                 np.asarray(rhs, dtype=float)).tolist()
    return x0, x1, x2


def eigenvalue_ratio_bounds(S) -> tuple[float, float]:
    """Lower bounds of ``l2 / l1`` and ``l3 / l1`` for the eigenvalues ``l1 >= l2 >= l3`` of a
    symmetric 3x3 matrix, guaranteed despite rounding.

    From the invariants ``tr``, ``c2`` (the sum of the principal 2x2 minors) and ``det``:
    when all three are positive every eigenvalue is (the characteristic polynomial's signs
    alternate), ``l1 <= |S|_F``, ``l1 l2 <= c2 <= 3 l1 l2`` and ``det = l1 l2 l3``, so

        l2 / l1 >= c2 / (3 |S|_F^2),      l3 / l1 >= det / (c2 |S|_F).

    The second only needs ``c2 > 0`` and ``tr > 0`` (then ``l2 > 0`` whatever ``l3``).  Each
    invariant is taken at the end of its rounding interval that makes the bound smaller
    (errors bounded by a multiple of ``eps`` times the sum of the absolute values of the
    products it adds), so a bound never exceeds the true ratio of ``S``'s own eigenvalues.
    The bounds are tight within a factor of a few for a well-conditioned matrix and 0 when
    nothing can be certified (non-finite entries, invariants not clearly positive).

    Parameters
    ----------
    S : ndarray, shape (3, 3), or nested sequence
        Symmetric; only the upper triangle is read.

    Returns
    -------
    mid, low : float
        Lower bounds of ``l2 / l1`` and ``l3 / l1`` (>= 0).
    """
    rows = S.tolist() if isinstance(S, np.ndarray) else S
    (a, b, c), (_, d, e), (_, _, f) = rows
    fro2 = a * a + d * d + f * f + 2.0 * (b * b + c * c + e * e)
    if not (math.isfinite(fro2) and fro2 > 0.0):
        return 0.0, 0.0
    fro_hi = math.sqrt(fro2 * (1.0 + 8.0 * _EPS))
    tr = a + d + f
    tr_lo = tr - 4.0 * _EPS * (abs(a) + abs(d) + abs(f))
    m_ad, m_af, m_df = a * d - b * b, a * f - c * c, d * f - e * e
    c2 = m_ad + m_af + m_df
    c2_err = 8.0 * _EPS * (abs(a * d) + b * b + abs(a * f) + c * c + abs(d * f) + e * e)
    c2_lo, c2_hi = c2 - c2_err, c2 + c2_err
    if not (tr_lo > 0.0 and c2_lo > 0.0):
        return 0.0, 0.0
    mid = c2_lo / (3.0 * fro_hi * fro_hi)
    det = a * m_df - b * (b * f - c * e) + c * (b * e - c * d)
    det_err = 16.0 * _EPS * (abs(a * d * f) + abs(a) * e * e + b * b * abs(f)
                             + 2.0 * abs(b * c * e) + c * c * abs(d))
    det_lo = det - det_err
    low = det_lo / (c2_hi * fro_hi) if det_lo > 0.0 else 0.0
    return mid, low
