"""Symmetric 3x3 linear algebra in Python floats: the closed forms' last step.

Every closed form ends in one or two 3x3 normal equations.  For a single 3x3 matrix numpy's
fixed cost per call (argument checks, the LAPACK dispatch, the result array) is several
times the arithmetic, and the alternations of some solvers solve one per step; here the
solve is a few dozen float operations.  Batches of matrices belong in numpy; these
functions take one matrix.

The eigenvalues for the rank tests stay with LAPACK (:func:`numpy.linalg.eigvalsh`): the
trigonometric closed form for 3x3 eigenvalues loses half the digits of the small ones where
two eigenvalues nearly coincide, which is exactly the rank-deficient case those tests must
see.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["solve_spd3"]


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
        A Cholesky solve, backward stable for symmetric positive definite ``S``.  Falls back to :func:`numpy.linalg.solve` when a pivot is not positive (a matrix that
        rounding has made indefinite: only matrices a rank test has passed should get here).
    """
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
    return np.array([x0, x1, x2])


def _general_solve(rows, rhs) -> np.ndarray:
    return np.linalg.solve(np.asarray(rows, dtype=float), np.asarray(rhs, dtype=float))
