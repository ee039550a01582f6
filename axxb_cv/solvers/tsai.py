"""Tsai & Lenz (1989), as OpenCV implements it with its 2024 fix.

R. Y. Tsai and R. K. Lenz, "A new technique for fully autonomous and efficient 3D robotics
hand/eye calibration", IEEE Trans. Robotics and Automation 5(3), 1989 (cited, not detailed,
in the review's section 3).
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import DegenerateMotionError
from ..motions import PoseMotions, matrix_of_quaternion
from ..pairs import pair_sums
from ..linalg3 import solve_spd3_floats
from ._common import quaternion_translation, rank_deficient3, sign_agreement, translation_least_squares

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

    if pairs.explicit:
        return _solve_explicit(motions, w2_lo, w2_hi)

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

    vA = motions.quat_A().map(_VECTOR_PART)
    vB = motions.quat_B().map(_VECTOR_PART)
    count, Mgg, Mcc, Mgc = pair_sums(
        pairs, informative, [(motions.ones(), 0), (vA, vA, 0), (vB, vB, 0), (vA, vB, 1)])
    _require_informative_count(float(count[0]), pairs.n_pairs)
    # With P_A = 2 v_A, P_B = 2 s v_B and p = P_A + P_B:
    #   sum skew(p)^T skew(p) = sum |p|^2 I - p p^T,   sum skew(p)^T (P_B - P_A) = -2 sum P_A x P_B.
    S = Mgg + Mcc + Mgc + Mgc.T
    N = 4.0 * (np.trace(S) * _I3 - S)
    # -8 sum_ab eps_kab Mgc_ab: the vee of the antisymmetric part of Mgc
    g = Mgc.ravel()
    rhs = -8.0 * (g[[5, 6, 1]] - g[[7, 2, 3]])
    R = _rotation_of(N, rhs, Mgg)
    t = translation_least_squares(motions, R, weight=informative_only)
    return R, t


def _solve_explicit(motions: PoseMotions, w2_lo: float, w2_hi: float):
    """:func:`solve_tsai` on a small pair set, from the motions' quaternions at hand.

    The same sums as the pair-sum path, as one product of the informative motions' rows
    ``[v_A, s v_B]`` (both quaternions turned to non-negative real parts, which gives the
    sign ``s`` of their product), and the 3x3 algebra in Python floats.  The translation
    (eq. 15) is the same least-squares solve over the informative motions, written with their
    quaternions (:func:`~axxb_cv.solvers._common.quaternion_translation`).
    """
    q = motions.explicit_quaternion_pairs()
    w2 = q[:, ::4] ** 2                          # (m, 2): w_A^2, w_B^2
    F = ((w2 >= w2_lo) & (w2 <= w2_hi)).all(axis=1)
    qF = q[F].reshape(-1, 2, 4)
    _require_informative_count(float(len(qF)), motions.pairs.n_pairs)
    np.negative(qF, out=qF, where=qF[:, :, :1] < 0.0)
    V = qF[:, :, 1:].reshape(-1, 6)
    M = V.T.dot(V)
    m = M.tolist()
    # S = Mgg + Mcc + Mgc + Mgc^T and N = 4 (trace(S) I - S), as in solve_tsai
    S = [[m[a][b] + m[a + 3][b + 3] + m[a][b + 3] + m[b][a + 3] for b in range(3)]
         for a in range(3)]
    trace = S[0][0] + S[1][1] + S[2][2]
    N = [[4.0 * ((trace if a == b else 0.0) - S[a][b]) for b in range(3)] for a in range(3)]
    g = m[0][3:], m[1][3:], m[2][3:]             # Mgc
    rhs = [-8.0 * (g[1][2] - g[2][1]), -8.0 * (g[2][0] - g[0][2]), -8.0 * (g[0][1] - g[1][0])]
    R = _rotation_of(N, rhs, M[:3, :3])
    tA, tB = motions.explicit_translations()
    t = quaternion_translation(qF[:, 0], tA[F], tB[F], R)
    return R, t


def _require_informative_count(count: float, n_pairs: int) -> None:
    if count < 2:
        raise DegenerateMotionError(
            f"Tsai's method needs at least 2 informative motions (rotation between "
            f"{np.degrees(2 * np.arcsin(P_MIN / 2)):.2f} and {np.degrees(2 * np.arcsin(P_MAX / 2)):.1f} deg "
            f"for both gripper and camera); {int(count)} of {n_pairs} qualify: include larger rotations"
        )


def _rotation_of(N, rhs, Mgg) -> np.ndarray:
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
    x, y, z = solve_spd3_floats(N, rhs)                     # P'
    # P = 2 P' / sqrt(1 + |P'|^2) (eq. 14), |P| = 2 sin(theta/2) < 2: P / 2 is the vector part
    # of a unit quaternion with w > 0.
    k = 1.0 / math.sqrt(1.0 + x * x + y * y + z * z)
    x, y, z = x * k, y * k, z * k
    return matrix_of_quaternion([math.sqrt(max(1.0 - (x * x + y * y + z * z), 0.0)), x, y, z])
