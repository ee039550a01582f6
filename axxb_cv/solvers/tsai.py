"""Tsai & Lenz (1989), as OpenCV implements it with its 2024 fix.

R. Y. Tsai and R. K. Lenz, "A new technique for fully autonomous and efficient 3D robotics
hand/eye calibration", IEEE Trans. Robotics and Automation 5(3), 1989 (cited, not detailed,
in the review's section 3).
"""
from __future__ import annotations


import numpy as np

from ..errors import DegenerateMotionError
from ..motions import PoseMotions, matrix_of_quaternion
from ..pairs import pair_sums
from ._common import sign_agreement, translation_least_squares

# OpenCV drops motions with |P| = 2 sin(theta/2) outside [0.3, 1.7], i.e. rotations below
# 17.25 deg or above 116.4 deg, whose modified Rodrigues vectors are ill-conditioned.
P_MIN, P_MAX = 0.3, 1.7


def _levi_civita() -> np.ndarray:
    eps = np.zeros((3, 3, 3))
    eps[0, 1, 2] = eps[1, 2, 0] = eps[2, 0, 1] = 1.0
    eps[0, 2, 1] = eps[2, 1, 0] = eps[1, 0, 2] = -1.0
    return eps


LEVI_CIVITA = _levi_civita()
_VECTOR_PART = np.eye(4)[1:]
_I3 = np.eye(3)


def solve_tsai(motions: PoseMotions):
    """Tsai-Lenz rotation (eqs. 12-14 of the paper) and translation (eq. 15).

    ``P = 2 sin(theta/2) n`` of each motion; ``skew(P_A + P_B) P' = P_B - P_A`` solved in the
    least-squares sense over the informative motions, ``P_X = 2 P' / sqrt(1 + |P'|^2)``.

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
        Fewer than two motions with rotations between 17.25 and 116.4 deg (OpenCV logs an
        error and returns the identity there).
    """
    pairs = motions.pairs
    # |P|^2 / 4 = sin^2(theta/2) = 1 - w^2 must lie in [lo, hi]: w^2 in [1 - hi, 1 - lo].
    w2_lo, w2_hi = 1.0 - (P_MAX / 2) ** 2, 1.0 - (P_MIN / 2) ** 2

    def informative_mask(wa, wb):
        a, b = wa * wa, wb * wb
        return (a >= w2_lo) & (a <= w2_hi) & (b >= w2_lo) & (b <= w2_hi)

    # The translation pass reuses the rotation pass's masks (one byte per pair).
    masks = {}

    def informative(block):
        wa, wb = motions.w_A(block), motions.w_B(block)
        F = informative_mask(wa, wb)
        masks[block.key] = F
        w = F.astype(float)
        return w, w * sign_agreement(wa, wb)

    def informative_only(block):
        F = masks.pop(block.key, None)
        if F is None:
            F = informative_mask(motions.w_A(block), motions.w_B(block))
        return F.astype(float)

    if pairs.explicit:
        # The motions' quaternions are at hand: the sums are one product of their informative
        # rows [v_A, s v_B].
        qA, qB = motions.explicit_quaternions()
        F = informative_mask(qA[:, 0], qB[:, 0])
        masks[(0, pairs.n_pairs)] = F
        V = np.concatenate([qA[F, 1:], qB[F, 1:]], axis=1)
        V[:, 3:] *= sign_agreement(qA[F, 0], qB[F, 0])[:, None]
        count = float(len(V))
        M = V.T @ V
        Mgg, Mcc, Mgc = M[:3, :3], M[3:, 3:], M[:3, 3:]
    else:
        vA = motions.quat_A().map(_VECTOR_PART)
        vB = motions.quat_B().map(_VECTOR_PART)
        count, Mgg, Mcc, Mgc = pair_sums(
            pairs, informative, [(motions.ones(), 0), (vA, vA, 0), (vB, vB, 0), (vA, vB, 1)])
        count = float(count[0])
    if count < 2:
        raise DegenerateMotionError(
            f"Tsai's method needs at least 2 informative motions (rotation between "
            f"{np.degrees(2 * np.arcsin(P_MIN / 2)):.2f} and {np.degrees(2 * np.arcsin(P_MAX / 2)):.1f} deg "
            f"for both gripper and camera); {int(count)} of {pairs.n_pairs} qualify: include larger rotations"
        )
    # With P_A = 2 v_A, P_B = 2 s v_B and p = P_A + P_B:
    #   sum skew(p)^T skew(p) = sum |p|^2 I - p p^T,   sum skew(p)^T (P_B - P_A) = -2 sum P_A x P_B.
    S = Mgg + Mcc + Mgc + Mgc.T
    N = 4.0 * (np.trace(S) * _I3 - S)
    # -8 sum_ab eps_kab Mgc_ab: the vee of the antisymmetric part of Mgc
    g = Mgc.ravel()
    rhs = -8.0 * (g[[5, 6, 1]] - g[[7, 2, 3]])
    lam = np.linalg.eigvalsh(N)
    if lam[0] <= 1e-12 * lam[-1]:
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
    P_prime = np.linalg.solve(N, rhs)
    P = 2.0 * P_prime / np.sqrt(1.0 + P_prime @ P_prime)  # eq. 14
    # |P| = 2 sin(theta/2) < 2: P / 2 is the vector part of a unit quaternion with w > 0.
    q = P / 2.0
    R = matrix_of_quaternion([np.sqrt(max(1.0 - q @ q, 0.0)), *q])

    t = translation_least_squares(motions, R, weight=informative_only)
    return R, t
