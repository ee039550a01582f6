"""Tsai & Lenz (1989), as OpenCV implements it with its 2024 fix.

R. Y. Tsai and R. K. Lenz, "A new technique for fully autonomous and efficient 3D robotics
hand/eye calibration", IEEE Trans. Robotics and Automation 5(3), 1989 (cited, not detailed,
in the review's section 3); the translation step is the review's eq. 12.
"""
from __future__ import annotations

import numpy as np

from .. import geometry as geo
from ..errors import DegenerateMotionError
from .._linalg3 import solve_spd3
from .._motions import PoseMotions
from .._pairs import pair_sums
from ._common import (rank_deficient3, sign_agreement, translation_from_sums,
                      translation_sums)

# OpenCV drops motions with |P| = 2 sin(theta/2) outside [0.3, 1.7], i.e. rotations below
# 17.25 deg or above 116.4 deg, whose modified Rodrigues vectors are ill-conditioned.
P_MIN, P_MAX = 0.3, 1.7
# |P|^2 / 4 = sin^2(theta/2) = 1 - w^2 in [P_MIN^2 / 4, P_MAX^2 / 4]: w^2 in [_W2_LO, _W2_HI]
_W2_LO, _W2_HI = 1.0 - (P_MAX / 2) ** 2, 1.0 - (P_MIN / 2) ** 2
_VECTOR_PART = np.eye(4)[1:]
_I3 = np.eye(3)


def solve_tsai(motions: PoseMotions):
    """Tsai-Lenz rotation (eqs. 12-14 of the paper) and translation (their eq. 15, review eq. 12).

    ``P = 2 sin(theta/2) n = 2 v`` of each motion's unit quaternion ``(w, v)``;
    ``skew(P_A + P_B) P' = P_B - P_A`` (eq. 12) is solved in the least-squares sense over the
    informative motions (both rotations between 17.25 and 116.4 deg, as in OpenCV), then
    ``P_X = 2 P' / sqrt(1 + |P'|^2)`` (eq. 14).  The camera's quaternion takes the sign ``s``
    that makes both real parts non-negative, so with ``p = P_A + s P_B`` the normal equations
    are ``sum skew(p)^T skew(p) = sum |p|^2 I - p p^T`` and
    ``sum skew(p)^T (s P_B - P_A) = -2 sum P_A x s P_B``: moments of the vector parts.  The
    translation sums are taken in the same pass over the informative motions.

    Parameters
    ----------
    motions : PoseMotions

    Returns
    -------
    R : ndarray (3, 3)
    t : ndarray (3,)
        In the normalised length unit of ``motions``.

    Raises
    ------
    DegenerateMotionError
        Fewer than two informative motions (OpenCV logs an error and returns the identity
        there), parallel rotation axes, X rotating by 180 deg (where ``P'`` is infinite), or an
        undetermined translation.
    """
    def informative(block):
        wa, wb = motions.w_A(block), motions.w_B(block)
        a, b = wa * wa, wb * wb
        w = ((a >= _W2_LO) & (a <= _W2_HI) & (b >= _W2_LO) & (b <= _W2_HI)).astype(float)
        return w, w * sign_agreement(wa, wb)

    vA = motions.quat_A().map(_VECTOR_PART)
    vB = motions.quat_B().map(_VECTOR_PART)
    sums = pair_sums(motions.pairs, informative,
                     [(vA, vA, 0), (vB, vB, 0), (vA, vB, 1)] + translation_sums(motions, 0))
    Mgg, Mcc, Mgc = sums[:3]
    count = float(sums[3][0])
    if count < 2:
        raise DegenerateMotionError(
            f"Tsai's method needs at least 2 informative motions (rotation between "
            f"{np.degrees(2 * np.arcsin(P_MIN / 2)):.2f} and {np.degrees(2 * np.arcsin(P_MAX / 2)):.1f} "
            f"deg for both gripper and camera); {int(count)} of {motions.pairs.n_pairs} qualify: "
            "include larger rotations"
        )
    # With P_A = 2 v_A and s P_B = 2 s v_B: sum p p^T = 4 (Mgg + Mcc + Mgc + Mgc^T) and
    # -2 sum P_A x s P_B = -8 vee(Mgc - Mgc^T) (the vee of an antisymmetric matrix).
    S = Mgg + Mcc + Mgc + Mgc.T
    N = 4.0 * (np.trace(S) * _I3 - S)
    G = Mgc - Mgc.T
    rhs = -8.0 * np.array([G[1, 2], G[2, 0], G[0, 1]])
    R = _rotation_of(N, rhs, Mgg)
    return R, translation_from_sums(sums[3:], R)


def _rotation_of(N: np.ndarray, rhs: np.ndarray, Mgg: np.ndarray) -> np.ndarray:
    """``R_X`` from Tsai's normal equations ``N P' = rhs`` (eqs. 12-14); ``Mgg`` the scatter
    of the gripper's ``v_A``, to tell the two rank-deficient cases apart."""
    if rank_deficient3(N):
        # Parallel gripper axes make the scatter of the P_A rank one.  If they are not
        # parallel, the sums P_A + P_B are: that happens when X rotates by exactly 180 deg
        # about u (R_X^T v = 2 (u.v) u - v makes every P_A + P_B parallel to u), where
        # P' = tan(theta/2) n is infinite - the singular point of Tsai's parameterisation.
        spread = np.linalg.eigvalsh(Mgg)
        if spread[1] > 1e-9 * spread[2]:
            raise DegenerateMotionError(
                "Tsai's rotation equations are singular: X rotates by 180 deg, where Tsai's "
                "parameterisation tan(theta/2) n is infinite (a camera mounted upside down about "
                "one axis); use a method without that point: park, horaud, andreff or daniilidis"
            )
        raise DegenerateMotionError(
            "Tsai's rotation equations are rank deficient: the informative motions' rotation "
            "axes are parallel"
        )
    P_prime = solve_spd3(N, rhs)
    # P = 2 P' / sqrt(1 + |P'|^2) (eq. 14), |P| = 2 sin(theta/2) < 2: P / 2 is the vector part
    # of a unit quaternion with w > 0.
    v = P_prime / np.sqrt(1.0 + P_prime @ P_prime)
    return geo.matrix_from_quat(np.concatenate([[np.sqrt(max(1.0 - v @ v, 0.0))], v]))
