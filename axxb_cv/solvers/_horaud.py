"""Horaud & Dornaika (1995): rotation quaternion as an eigenvector, as in OpenCV (2024 fix).

R. Horaud and F. Dornaika, "Hand-eye calibration", Int. J. Robotics Research 14(3), 1995.
Review section 3.3.2, eqs. 18-20 (with the quaternion product of eq. 14).
"""
from __future__ import annotations

import numpy as np

from .. import geometry as geo
from ..errors import DegenerateMotionError
from .._motions import HAMILTON, PoseMotions
from ._common import sign_agreement, translation_least_squares

# (Q(r)^T W(s))[p, q] = sum_ab r_a s_b sum_k H[k, a, p] H[k, q, b]: the contraction of the
# two Hamilton tensors that turns the moment sum r s^T into sum Q(r)^T W(s).
_HH = np.einsum("kap,kqb->abpq", HAMILTON, HAMILTON).reshape(16, 16)
_I4 = np.eye(4)


def solve_horaud(motions: PoseMotions):
    """Unit ``q_X`` minimising ``sum |Q(q_A) q - W(q_B) q|^2`` (review eqs. 18-20), then eq. 12.

    ``Q(r)`` and ``W(r)`` are the left and right quaternion-multiplication matrices (eq. 14:
    ``r q = Q(r) q``, ``q r = W(r) q``) and each motion's quaternions are made
    real-non-negative first (OpenCV's 2024 fix).  The 4x4 matrix of eq. 18,
    ``K = sum (Q - W)^T (Q - W) = 2 m I - sum s (Q^T W + W^T Q)`` over ``m`` motions, needs only
    the moment ``sum s q_A q_B^T`` (``s`` the product of the two sign fixes); ``q_X`` is its
    eigenvector of the smallest eigenvalue (eq. 20).  The translation is review eq. 12.

    Parameters
    ----------
    motions : PoseMotions

    Returns
    -------
    R : ndarray (3, 3)
    t : ndarray (3,)
        Normalised length unit.

    Raises
    ------
    DegenerateMotionError
        When the two smallest eigenvalues of ``K`` coincide (parallel rotation axes or no
        rotation) or the translation is undetermined.
    """
    pairs = motions.pairs

    def sign_product(block):
        return sign_agreement(motions.w_A(block), motions.w_B(block))

    D = motions.quat_A().moment(motions.quat_B(), pairs, sign_product)
    T = D.reshape(16).dot(_HH).reshape(4, 4)
    K = 2.0 * pairs.n_pairs * _I4 - (T + T.T)
    lam, V = np.linalg.eigh(K)
    if lam[1] - lam[0] <= 1e-12 * max(lam[-1], 1e-300):
        raise DegenerateMotionError(
            "Horaud's rotation is undetermined: the two smallest eigenvalues coincide "
            "(parallel rotation axes or no rotation)"
        )
    R = geo.matrix_from_quat(V[:, 0])
    return R, translation_least_squares(motions, R)
