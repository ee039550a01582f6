"""The separable Kronecker-product method: rotation from a null space, then translation.

N. Andreff, R. Horaud and B. Espiau, "On-line hand-eye calibration", 3DIM 1999, in the
separable form of the review, section 3.5, eqs. 30-33: ``vec(R_X)`` is the
null vector of the stacked ``I9 - R_B (x) R_A`` (eq. 30), made a rotation (eqs. 32-33), and
``t_X`` follows from the stacked translation equations (eq. 31).  OpenCV's Andreff method
(:mod:`axxb_cv.solvers._andreff`, the review's eq. 29) solves rotation and translation in one
linear system instead; the two differ under noise.
"""
from __future__ import annotations

import numpy as np

from ..errors import DegenerateMotionError
from ..geometry import unvec
# stacked_translation_least_squares (eq. 31) sits in _common beside the pair-sum translation
# step; it is re-exported here, its documented home.
from ._common import RANK_TOL, rank_deficient, stacked_translation_least_squares

__all__ = ["solve_kronecker", "kronecker_rotation", "stacked_translation_least_squares"]

_I9 = np.eye(9)


def kronecker_rotation(RA, RB):
    """``R_X`` from the null space of the stacked ``I9 - R_B (x) R_A`` (eqs. 30, 32, 33).

    Parameters
    ----------
    RA, RB : ndarray, shape (m, 3, 3)
        Rotations of the motions.

    Returns
    -------
    ndarray, shape (3, 3)
        A proper rotation.

    Raises
    ------
    DegenerateMotionError
        See :func:`solve_kronecker`.
    """
    m = len(RA)
    # sum K_i with K = R_B (x) R_A: K[(i, k), (j, l)] = R_B[i, j] R_A[k, l] in the
    # column-major ordering (row index of vec(M) for M[k, i] is 3 i + k).
    S = np.einsum("nij,nkl->ikjl", RB, RA).reshape(9, 9)
    # K^T K = (R_B^T R_B) (x) (R_A^T R_A); it is I9 for exact rotations, but summing it keeps
    # the normal matrix that of the stacked system whatever the rounding of the inputs.
    KtK = np.einsum("nij,nkl->ikjl", np.swapaxes(RB, 1, 2) @ RB,
                    np.swapaxes(RA, 1, 2) @ RA).reshape(9, 9)
    N = m * _I9 - S - S.T + KtK
    lam, V = np.linalg.eigh(0.5 * (N + N.T))
    if rank_deficient(lam, 1):
        n_null = int(np.sum(lam <= RANK_TOL * max(lam[-1], 1e-300)))
        raise DegenerateMotionError(
            f"the Kronecker system (eq. 30) has a {max(n_null, 2)}-dimensional null space, not one: "
            f"the {m} motion(s) do not determine the rotation of X (at least two motions with "
            "non-parallel rotation axes are needed)"
        )
    R = unvec(V[:, 0])
    U, s, Vt = np.linalg.svd(R)
    if s[-1] <= 1e-6 * s[0]:
        raise DegenerateMotionError(
            "the null vector of the Kronecker system (eq. 30) is not a scaled rotation (singular "
            f"values {s[0]:.3g}, {s[1]:.3g}, {s[2]:.3g}): the motions are inconsistent"
        )
    R_e = U @ Vt                                    # eq. 32
    det = np.linalg.det(R_e)
    R_n = np.sign(det) / np.cbrt(abs(det)) * R_e    # eq. 33
    return R_n


def solve_kronecker(A, B):
    """Separable Kronecker solution of ``A_i X = X B_i`` (the review, section 3.5, eqs. 30-33).

    The rotation is the null vector of the stacked Kronecker system, made a rotation; the
    translation follows by stacked least squares (see Notes for the steps).

    Parameters
    ----------
    A, B : ndarray, shape (m, 4, 4)
        Corresponding motions (eye-in-hand: gripper and camera), validated, translations in
        the normalised length unit.

    Returns
    -------
    R : ndarray, shape (3, 3)
        Rotation of X.
    t : ndarray, shape (3,)
        Translation of X, same length unit as the motions.

    Raises
    ------
    DegenerateMotionError
        When the null space of eq. 30 is not one-dimensional (fewer than two motions with
        non-parallel rotation axes, pure translations), when its null vector is not a
        scaled rotation of full rank, or when eq. 31 is rank deficient.

    Notes
    -----
    1. Eq. 30: ``R_A R_X R_B^T = R_X`` is ``(I9 - R_B (x) R_A) vec(R_X) = 0`` with the
       column-major ``vec`` of the review (``vec(P M Q) = (Q^T (x) P) vec(M)``).  The
       least-squares null vector of the ``9m x 9`` stack is the eigenvector of the smallest
       eigenvalue of its 9x9 normal matrix ``sum (I9 - K_i)^T (I9 - K_i)``, accumulated
       over the motions without forming the stack.
    2. Eq. 32: the null vector, reshaped column-major, is a rotation up to scale and sign;
       ``R (R^T R)^{-1/2}`` (the orthogonal polar factor ``U V^T`` of its SVD) removes the
       scale and the noise.
    3. Eq. 33: ``sign(det) / |det|^{1/3}`` fixes the arbitrary sign of the null vector
       (after eq. 32 ``|det| = 1``, so this is the reflection fix alone; the review's
       order of 32 and 33 and Andreff's opposite order give the same rotation, since the
       polar factor of ``c R`` is ``sign(c)`` times that of ``R``).
    4. Eq. 31: ``t_X`` by stacked least squares
       (:func:`stacked_translation_least_squares`).
    """
    R = kronecker_rotation(A[:, :3, :3], B[:, :3, :3])
    return R, stacked_translation_least_squares(A, B, R)

