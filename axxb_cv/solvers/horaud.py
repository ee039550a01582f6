"""Horaud & Dornaika (1995): rotation quaternion as an eigenvector, as in OpenCV (2024 fix).

R. Horaud and F. Dornaika, "Hand-eye calibration", Int. J. Robotics Research 14(3), 1995.
Review section 3.3.2, eqs. 18-20 (with the quaternion product of eq. 14).
"""
from __future__ import annotations


import numpy as np

from ..errors import DegenerateMotionError
from ..motions import HAMILTON, PoseMotions, matrix_of_quaternion
from ._common import sign_agreement, translation_least_squares

_HH = np.einsum("kap,kqb->abpq", HAMILTON, HAMILTON).reshape(16, 16)
_I4 = np.eye(4)


def solve_horaud(motions: PoseMotions):
    """Unit ``q_X`` minimising ``sum |Q(q_A) q - W(q_B) q|^2`` (their Appendix A).

    ``Q(r)`` and ``W(r)`` are the left and right quaternion-multiplication matrices and the
    motion quaternions are made real-non-negative first (OpenCV's 2024 fix).  The 4x4 matrix
    ``sum (Q - W)^T (Q - W) = 2 K I - sum s (Q^T W + W^T Q)`` needs only the weighted moment
    ``sum s q_A q_B^T``; its eigenvector of the smallest eigenvalue is ``q_X``.
    """
    pairs = motions.pairs

    def sign_product(block):
        return sign_agreement(motions.w_A(block), motions.w_B(block))

    if pairs.explicit:
        # The motions' quaternions are at hand: the moment is one product.
        qa, qb = motions.explicit_quaternions()
        D = (qa * sign_agreement(qa[:, 0], qb[:, 0])[:, None]).T.dot(qb)
    else:
        qA, qB = motions.quat_A(), motions.quat_B()
        D = qA.moment(qB, pairs, sign_product)
    # (Q(r)^T W(s))[p, q] = sum_ab r_a s_b sum_k H[k, a, p] H[k, q, b]: one product with the
    # constant (16, 16) contraction of the two Hamilton tensors.
    T = D.reshape(16).dot(_HH).reshape(4, 4)
    A = 2.0 * pairs.n_pairs * _I4 - (T + T.T)
    lam, V = np.linalg.eigh(A)
    if lam[1] - lam[0] <= 1e-12 * max(lam[-1], 1e-300):
        raise DegenerateMotionError(
            "Horaud's rotation is undetermined: the two smallest eigenvalues coincide "
            "(parallel rotation axes or no rotation)"
        )
    R = matrix_of_quaternion(V[:, 0])
    t = translation_least_squares(motions, R)
    return R, t
