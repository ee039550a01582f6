"""Park & Martin (1994): rotation from the logarithms of the motions.

F. C. Park and B. J. Martin, "Robot sensor calibration: solving AX = XB on the Euclidean
group", IEEE Trans. Robotics and Automation 10(5), 1994.  Review (Ma & Chirikjian) section
3.2.2, eqs. 11-12.
"""
from __future__ import annotations

import numpy as np

from .._motions import PoseMotions
from ._common import half_angle_log_factor, park_rotation_from_moment, translation_least_squares

_VECTOR_PART = np.eye(4)[1:]


def solve_park(motions: PoseMotions):
    """``R_X = (M^T M)^{-1/2} M^T`` with ``M = sum beta alpha^T`` (review eq. 11), then eq. 12.

    ``alpha = log R_A`` and ``beta = log R_B`` are rotation vectors, ``g(w) v`` of the motions'
    unit quaternions ``(w, v)`` (:func:`~axxb_cv.solvers._common.half_angle_log_factor`), so
    ``M`` is the moment ``sum g(w_A) g(w_B) v_B v_A^T`` of the quaternions' vector parts,
    weighted per pair.  The translation is the least-squares solution of
    ``(I - R_A) t_X = t_A - R_X t_B`` (review eq. 12).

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
        When ``M`` has rank < 2 (parallel rotation axes or no rotation; OpenCV returns NaN)
        or the translation is undetermined.
    """
    def log_weights(block):
        return half_angle_log_factor(motions.w_A(block)) * half_angle_log_factor(motions.w_B(block))

    vA = motions.quat_A().map(_VECTOR_PART)
    vB = motions.quat_B().map(_VECTOR_PART)
    R = park_rotation_from_moment(vB.moment(vA, motions.pairs, log_weights))
    return R, translation_least_squares(motions, R)
