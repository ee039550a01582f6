"""Park & Martin (1994): rotation from the logarithms of the motions.

F. C. Park and B. J. Martin, "Robot sensor calibration: solving AX = XB on the Euclidean
group", IEEE Trans. Robotics and Automation 10(5), 1994.  Review (Ma & Chirikjian) section
3.2.2, eqs. 11-12.
"""
from __future__ import annotations


import numpy as np

from ..errors import DegenerateMotionError
from ..motions import PoseMotions
from ._common import half_angle_log_factor, translation_least_squares

_VECTOR_PART = np.eye(4)[1:]
_FLIP_LAST = np.array([1.0, 1.0, -1.0])


def solve_park(motions: PoseMotions):
    """``R_X = (M^T M)^{-1/2} M^T`` with ``M = sum beta alpha^T`` (review eq. 11; eq. 10 for two motions).

    ``alpha = log R_A`` and ``beta = log R_B`` are rotation vectors; written as
    ``g(w) v`` from the relative quaternions ``(w, v)``, the sum over pairs is a weighted
    second moment of bilinear quantities.  The translation is the least-squares solution of
    ``(I - R_A) t_X = t_A - R_X t_B`` (review eq. 12).

    Returns
    -------
    R : ndarray (3, 3)
    t : ndarray (3,)
        Normalised length unit.
    """
    pairs = motions.pairs

    def log_weights(block):
        return half_angle_log_factor(motions.w_A(block)) * half_angle_log_factor(motions.w_B(block))

    if pairs.explicit:
        # The motions' quaternions are at hand: M is one product of their vector parts.
        qA, qB = motions.explicit_quaternions()
        g = half_angle_log_factor(qA[:, 0]) * half_angle_log_factor(qB[:, 0])
        M = (qB[:, 1:] * g[:, None]).T.dot(qA[:, 1:])
    else:
        vA = motions.quat_A().map(_VECTOR_PART)
        vB = motions.quat_B().map(_VECTOR_PART)
        M = vB.moment(vA, pairs, log_weights)
    # (M^T M)^{-1/2} M^T is the orthogonal polar factor of M^T = U S V^T, i.e. U V^T.  Through
    # the SVD it stays defined when M has rank 2 (two motions, or all axes in one plane), where
    # the unique rotation is U diag(1, 1, det(U V^T)) V^T; for rank 3 and det > 0 it is
    # exactly OpenCV's formula.
    U, S, Vt = np.linalg.svd(M.T)
    if not np.all(np.isfinite(S)) or S[1] <= 1e-12 * max(S[0], 1e-300):
        raise DegenerateMotionError(
            "Park's rotation is undetermined: M has rank < 2 (parallel rotation axes or no "
            "rotation); OpenCV returns NaN here"
        )
    R = U @ Vt
    if np.linalg.det(R) <= 0:
        R = (U * _FLIP_LAST) @ Vt  # U diag(1, 1, -1) V^T
    t = translation_least_squares(motions, R)
    return R, t
