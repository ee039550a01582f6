"""Ackerman & Chirikjian's batch method: X from unordered sets of motions.

M. K. Ackerman and G. S. Chirikjian, "A probabilistic solution to the AX = XB problem:
sensor calibration without correspondence", GSI 2013 (the *paper*); the review, section
3.8, eqs. (47)-(66).

The sets ``{A_i}`` and ``{B_j}`` are read as probability densities on SE(3).  For sets
related by conjugation, ``{A_i} = {X B_j X^-1}`` in any order, their means and covariances
satisfy (paper eq. 11, the review's eqs. 54-55)

    M_A = X M_B X^-1   and   Sigma_A = Ad(X) Sigma_B Ad(X)^T,

whatever the correspondence.  ``R_X`` comes from the eigenvectors of the rotation blocks of
the covariances, up to four sign choices; the translation from the rotation-translation
block; the right choice of the four from the mean relation.

Conventions (the README's): motions ``A_i X = X B_i``; se(3) vectors ``[omega, v]`` with
``Ad(T) = [[R, 0], [hat(t) R, R]]``.  The paper orders ``log^v(H) = [omega^T, v^T]^T`` and
writes ``Ad(H) = [[R, 0], [hat(t) R, R]]`` (its eq. 10, the review's eq. 53) too, so its
covariance blocks are ours without reordering: block 1 (top left) is the rotation block,
block 2 (top right) the rotation-translation block, block 4 the translation block.
"""
from __future__ import annotations

import numpy as np

from .. import geometry as geo
from ..errors import DegenerateMotionError

__all__ = ["solve_batch"]

# The four proper sign matrices of paper eq. (14)-(15) / the review's eq. (65): the eigenvectors
# of a covariance with distinct eigenvalues are fixed up to sign, and R_X must be proper.
_SIGNS = np.array([np.diag(d) for d in ((1, 1, 1), (-1, -1, 1), (-1, 1, -1), (1, -1, -1))],
                  dtype=float)

# Rotation covariance (rad^2) below which the set does not rotate about its mean at all:
# 1e-14 rad^2 is a spread of 1e-7 rad, the rounding level of rotations built in float64.
_NO_ROTATION_SPREAD = 1e-14

# hat(e_k) for the basis vectors: t -> S hat(t) is linear, with the columns S hat(e_k).
_HAT_BASIS = geo.hat(np.eye(3))


def _mean_and_covariance(T: np.ndarray, max_iterations: int, tolerance: float, name: str):
    """Mean ``M`` with ``sum_i log(M^-1 T_i) = 0`` and covariance of a set of motions.

    Paper eqs. (8)-(9), the review's eqs. (50)-(51).  The iteration is the paper's (after its ref.
    [15], Wang & Chirikjian 2008): start from ``M^0 = exp(mean_i log T_i)`` and step along
    the mean deviation, ``M <- M exp(mean_i log(M^-1 T_i))``, the descent direction of
    ``C(M) = |sum_i log(M^-1 T_i)|^2``, until the step is below ``tolerance``.  Loops over
    iterations; every iteration is one batched log over all motions.

    Returns
    -------
    M : ndarray, shape (4, 4)
    Sigma : ndarray, shape (6, 6)
        ``(1/n) sum_i xi_i xi_i^T`` with ``xi_i = log^v(M^-1 T_i)`` ([omega, v]).
    iterations : int
        Number of log evaluations of the whole set (the last one confirms convergence).
    """
    M = geo.se3_exp(geo.se3_log(T).mean(axis=0))
    for iteration in range(1, max_iterations + 1):
        xi = geo.se3_log(geo.se3_inverse(M) @ T)
        step = xi.mean(axis=0)
        size = float(np.linalg.norm(step))
        if not np.isfinite(size):
            raise DegenerateMotionError(f"the mean of the {name} motions is not finite")
        if size <= tolerance:
            Sigma = np.einsum("ni,nj->ij", xi, xi) / len(T)
            return M, Sigma, iteration
        M = M @ geo.se3_exp(step)
    raise DegenerateMotionError(
        f"the mean of the {name} motions did not converge in {max_iterations} iterations (last "
        f"step {size:.3g} > tolerance {tolerance:.3g}): the set is too spread out for the batch "
        "method, which needs motions clustered about their mean (small relative motions, e.g. "
        "between consecutive poses); raise max_iterations or use a subset"
    )


def _rotation_eigenbasis(Sigma: np.ndarray, name: str, gap_tolerance: float):
    """Eigenvalues (ascending) and a proper eigenvector basis of the rotation block.

    Raises when the eigenvalues are (nearly) repeated: the eigenvectors of a repeated
    eigenvalue are any rotation of one another, so the review's eq. (64) no longer confines
    ``R_X`` to the four candidates of eq. (65) (the review, after eq. 66).
    """
    lam, Q = np.linalg.eigh(Sigma[:3, :3])
    top = float(lam[-1])
    shown = np.array2string(lam, precision=4)
    if not np.isfinite(top) or top <= _NO_ROTATION_SPREAD:
        raise DegenerateMotionError(
            f"the rotations of the {name} motions do not vary about their mean (rotation "
            f"covariance eigenvalues {shown} rad^2): pure translations, or one repeated "
            "rotation, cannot determine R_X with the batch method; the motions must rotate "
            "about three different axes"
        )
    gaps = np.diff(lam) / top
    if gaps.min() < gap_tolerance:
        k = int(np.argmin(gaps))
        raise DegenerateMotionError(
            f"the rotation covariance of the {name} motions has (nearly) repeated eigenvalues "
            f"{shown} rad^2 (eigenvalues {k} and {k + 1} differ by {gaps[k]:.3g} of the largest, "
            f"below eigenvalue_gap={gap_tolerance:g}): its eigenvectors, and so R_X, are "
            "undetermined by the batch method; the rotations must spread by different amounts "
            "about three axes (rotations about parallel axes, or an isotropic spread, cannot "
            "fix them)"
        )
    # eigh's eigenvector signs are arbitrary; a proper basis makes every candidate of eq.
    # (15) a rotation, the paper's "Q_i constrained to be a rotation matrix".
    if np.linalg.det(Q) < 0:
        Q[:, 2] = -Q[:, 2]
    return lam, Q


def _translations(R: np.ndarray, Sigma_A: np.ndarray, Sigma_B: np.ndarray) -> np.ndarray:
    """``t_X`` for each candidate rotation from block 2 of the covariance relation.

    Block (1, 2) of ``Sigma_A = Ad(X) Sigma_B Ad(X)^T`` is
    ``S2_A = R S2_B R^T - S1_A hat(t)``: the paper's eq. (13) second part (the review's eq.
    63) multiplied by ``R`` on the left and ``R^T`` on the right.  It is linear in ``t``,
    nine equations in three unknowns, solved in least squares.  (Block 4 is quadratic in
    ``t``; it enters the choice among the candidates through the full residual of eq. 55.)

    Parameters
    ----------
    R : ndarray, shape (c, 3, 3)
        Candidate rotations.

    Returns
    -------
    t : ndarray, shape (c, 3)
    """
    S1A, S2A, S2B = Sigma_A[:3, :3], Sigma_A[:3, 3:], Sigma_B[:3, 3:]
    L = np.einsum("ij,kjl->ilk", S1A, _HAT_BASIS).reshape(9, 3)
    sv = np.linalg.svd(L, compute_uv=False)
    if not sv[-1] > 1e-10 * sv[0]:
        raise DegenerateMotionError(
            "the translation of X is undetermined by the batch method: the rotation "
            f"covariance of the A motions is too close to rank one (singular values of the "
            f"block-2 system {np.array2string(sv, precision=3)})"
        )
    rhs = (R @ S2B @ np.swapaxes(R, 1, 2) - S2A).reshape(len(R), 9)
    return np.linalg.lstsq(L, rhs.T, rcond=None)[0].T


def _candidate_errors(R, t, M_A, M_B, Sigma_A, Sigma_B) -> np.ndarray:
    """How far each candidate X is from satisfying both batch equations (review 54-55).

    ``|log^v(M_A) - Ad(X) log^v(M_B)|`` is the cylinder constraint of eq. (56), i.e. eqs.
    (57) and (58) together with the review's weight ``w = 1`` (in normalised length units),
    written with ``omega = theta n`` so that it stays defined when the mean does not rotate;
    ``|Sigma_A - Ad(X) Sigma_B Ad(X)^T|_F / |Sigma_A|_F`` is eq. (55), which also separates
    the candidates when the mean rotation is small or along an eigenvector.
    """
    X = geo.make_transform(R, t)
    Ad = geo.se3_adjoint(X)
    mean_error = np.linalg.norm(geo.se3_log(M_A) - Ad @ geo.se3_log(M_B), axis=-1)
    cov_error = np.linalg.norm(Sigma_A - Ad @ Sigma_B @ np.swapaxes(Ad, 1, 2), axis=(1, 2))
    return mean_error + cov_error / np.linalg.norm(Sigma_A)


def solve_batch(A, B, *, max_iterations: int = 100, tolerance: float = 1e-12,
                eigenvalue_gap: float = 1e-3, ambiguity_ratio: float = 0.5):
    """Solve ``A X = X B`` from unordered sets of motions, without correspondence.

    Parameters
    ----------
    A : ndarray, shape (m, 4, 4)
        Gripper motions (eye-in-hand), in any order, normalised length units.
    B : ndarray, shape (k, 4, 4)
        Camera motions, in any order; ``k`` may differ from ``m``.  The method assumes the
        two sets sample the same motions, ``{A_i} ~ {X B_j X^-1}``, clustered about their
        means with a rotation spread that differs about three axes.
    max_iterations : int
        Iterations allowed for each mean (paper eq. 9 / the review's eq. 51).
    tolerance : float
        The mean iteration stops when its step ``|mean_i log^v(M^-1 A_i)|`` is below this
        (radians plus normalised lengths).
    eigenvalue_gap : float
        Smallest accepted gap between consecutive eigenvalues of either rotation covariance,
        relative to the largest; below it R_X is undetermined (the review, after eq. 66).
    ambiguity_ratio : float
        The best of the four candidates must have an error below this fraction of the
        second best, else the candidates cannot be told apart and an error is raised.

    Returns
    -------
    R : ndarray, shape (3, 3)
    t : ndarray, shape (3,)
        In normalised length units.
    extras : dict
        ``eigenvalues_A``, ``eigenvalues_B``: ascending eigenvalues of the rotation blocks of
        the covariances (rad^2; equal for conjugate sets); ``candidates``: the errors of the
        four candidates of eq. (65), in the order of ``_SIGNS`` (identity first);
        ``candidate``: the index chosen; ``iterations``: ``(for A, for B)``.

    Raises
    ------
    DegenerateMotionError
        A set does not rotate about its mean (pure translations, one repeated rotation), its
        rotation covariance has (nearly) repeated eigenvalues (rotations spread about one
        axis, or isotropically), a mean does not converge, or the four candidates cannot be
        told apart.

    Notes
    -----
    1. Means ``M_A``, ``M_B`` and covariances ``Sigma_A``, ``Sigma_B`` (6x6, ``[omega, v]``):
       paper eqs. (8)-(9), the review's eqs. (50)-(51), by the iteration of
       :func:`_mean_and_covariance`.
    2. ``M_A X = X M_B`` and ``Ad(X^-1) Sigma_A Ad(X^-1)^T = Sigma_B``: paper eq. (11),
       the review's eqs. (54)-(55).  For conjugate sets both hold exactly, not only to first
       order: ``log^v(M_A^-1 A_i) = Ad(X) log^v(M_B^-1 B_i)``.
    3. The rotation blocks ``S1_A = R_X S1_B R_X^T`` (paper eq. 13, the review's eq. 63) have
       eigen-decompositions ``S1 = Q Lambda Q^T``, so ``Q_B^T R_X^T Q_A`` is a diagonal
       sign matrix (paper eq. 14, the review's eq. 64): ``R_X = Q_A D Q_B^T`` with ``D`` one of
       the four proper sign matrices (paper eq. 15, the review's eqs. 65-66).
    4. For each candidate, ``t_X`` from block 2 of eq. (55) (:func:`_translations`).
    5. The candidate with the smallest error in both batch equations
       (:func:`_candidate_errors`; the paper picks by eq. 12, the review by eqs. 57-58).
    """
    M_A, Sigma_A, it_A = _mean_and_covariance(A, max_iterations, tolerance, "A")
    M_B, Sigma_B, it_B = _mean_and_covariance(B, max_iterations, tolerance, "B")
    lam_A, Q_A = _rotation_eigenbasis(Sigma_A, "A", eigenvalue_gap)
    lam_B, Q_B = _rotation_eigenbasis(Sigma_B, "B", eigenvalue_gap)
    R = Q_A @ _SIGNS @ Q_B.T
    t = _translations(R, Sigma_A, Sigma_B)
    errors = _candidate_errors(R, t, M_A, M_B, Sigma_A, Sigma_B)
    order = np.argsort(errors)
    best, second = errors[order[0]], errors[order[1]]
    if not best < ambiguity_ratio * second:
        raise DegenerateMotionError(
            f"the four candidate rotations of the batch method fit the data about equally well "
            f"(errors {np.array2string(errors, precision=3)}; the best must be below "
            f"ambiguity_ratio={ambiguity_ratio:g} of the second): the sets are not related by "
            "X, too noisy, or too symmetric to tell the eigenvector signs apart"
        )
    k = int(order[0])
    extras = {
        "eigenvalues_A": lam_A,
        "eigenvalues_B": lam_B,
        "candidates": errors,
        "candidate": k,
        "iterations": (it_A, it_B),
    }
    return R[k], t[k], extras
