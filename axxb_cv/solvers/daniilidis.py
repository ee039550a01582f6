"""Daniilidis (1999): dual quaternions, as OpenCV implements it with its 2024 fix.

K. Daniilidis, "Hand-eye calibration using dual quaternions", Int. J. Robotics Research
18(3), 1999.  Review section 3.4, eqs. 21-28.
"""
from __future__ import annotations

import math

import numpy as np

from .. import geometry as geo
from ..errors import DegenerateMotionError
from ..motions import PoseMotions, matrix_of_quaternion
from ..pairs import moments
from ._common import equilibration_ratio, sign_agreement, translation_least_squares

_VEC = [1, 2, 3, 5, 6, 7]  # vector parts of the real and dual quaternions


def _system_basis() -> np.ndarray:
    """``T_k`` with ``T = sum_k d_k T_k`` for ``d = (a, a', b, b')`` (review eq. 26)."""
    basis = np.zeros((12, 6, 8))
    for k in range(12):
        d = np.zeros(12)
        d[k] = 1.0
        a, ap, b, bp = d[0:3], d[3:6], d[6:9], d[9:12]
        T = basis[k]
        T[0:3, 0] = a - b
        T[0:3, 1:4] = geo.hat(a + b)
        T[3:6, 0] = ap - bp
        T[3:6, 1:4] = geo.hat(ap + bp)
        T[3:6, 4] = a - b
        T[3:6, 5:8] = geo.hat(a + b)
    return basis


_BASIS = _system_basis()
# _GRAM_ROT[(k, l), (r, s)] = sum_p T_k[p, r] T_l[p, s] over the unitless rows p < 3, and
# _GRAM_DUAL over the rows p >= 3 that carry lengths.
_GRAM_ROT = np.einsum("kpr,lps->klrs", _BASIS[:, :3], _BASIS[:, :3]).reshape(144, 64)
_GRAM_DUAL = np.einsum("kpr,lps->klrs", _BASIS[:, 3:], _BASIS[:, 3:]).reshape(144, 64)
_SELECT = np.eye(8)[_VEC]
_DUAL = np.r_[np.zeros(3), np.ones(3), np.zeros(3), np.ones(3)].astype(bool)


def _translation_of(q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """``t = 2 vec(q' conj(q))`` of the dual quaternion ``(q, q')`` of a unit ``q``, in floats.

    ``q' conj(q) = (w' w + v'.v, w v' - w' v - v' x v)``; what
    ``geometry.quat_multiply(qd, quat_conjugate(q))`` gives, without its fixed cost.
    """
    w, x, y, z = q.tolist()
    wd, xd, yd, zd = qd.tolist()
    return 2.0 * np.array([w * xd - wd * x - (yd * z - zd * y),
                           w * yd - wd * y - (zd * x - xd * z),
                           w * zd - wd * z - (xd * y - yd * x)])


def solve_daniilidis(motions: PoseMotions, *, equilibrate: bool = True):
    """The dual quaternion of X from the 2-dimensional null space of ``T`` (review eqs. 25-28;
    Daniilidis' eqs. 31-35 for the quadratic that fixes the combination).

    ``T^T T = sum_k,l D[k, l] T_k^T T_l`` with ``D = sum d d^T``; the motion-motion blocks of
    ``D`` are sign-free sums, the gripper-camera block carries the sign that makes both real
    parts non-negative.  The two eigenvectors of the smallest eigenvalues of ``T^T T`` play the
    role of OpenCV's last two right singular vectors of ``T``.

    OpenCV's rotation rows are unitless and its dual rows carry the user's length unit, so
    its answer changes between metres and millimetres.  Here lengths are normalised, and with
    ``equilibrate`` (default) the length unit is then chosen so that both blocks of rows leave
    residuals of the same RMS (each block weighted by an estimate of its inverse noise, which
    no unit can change); on noise-free data every weighting gives the exact X.

    Parameters
    ----------
    motions : PoseMotions
    equilibrate : bool
        Re-weight the dual rows by the residual ratio of a first solve (up to three passes).

    Returns
    -------
    R : ndarray (3, 3)
    t : ndarray (3,)
        Normalised length unit.
    """
    pairs = motions.pairs
    alpha = motions.dualquat_A().map(_SELECT)
    beta = motions.dualquat_B().map(_SELECT)

    def sign_product(block):
        return sign_agreement(motions.w_A(block), motions.w_B(block))

    (D_aa, D_bb) = moments(pairs, None, [(alpha, alpha), (beta, beta)])
    D_ab = alpha.moment(beta, pairs, sign_product)
    D = np.empty((12, 12))
    D[:6, :6] = D_aa
    D[:6, 6:] = D_ab
    D[6:, :6] = D_ab.T
    D[6:, 6:] = D_bb
    # Rows 0-2 of each S_i (eq. 26) are unitless; rows 3-5 carry lengths through a', b'.
    # sum_kl D[k, l] T_k^T T_l over either block of rows is one product with a constant.
    TT_rot = (D.reshape(144) @ _GRAM_ROT).reshape(8, 8)
    scale = 1.0
    for _ in range(3 if equilibrate else 1):
        # Lengths in units of `scale`: a', b' (and q'_X) divide by it.
        S = np.where(_DUAL, 1.0 / scale, 1.0)
        TT_dual = ((D * np.outer(S, S)).reshape(144) @ _GRAM_DUAL).reshape(8, 8)
        dq = _null_space_solution(TT_rot + TT_dual)
        if not equilibrate:
            break
        rot_sq, dual_sq = float(dq @ TT_rot @ dq), float(dq @ TT_dual @ dq)
        ratio = equilibration_ratio(rot_sq, dual_sq, np.trace(TT_rot), np.trace(TT_dual))
        if ratio is None:
            break
        scale *= ratio
    q, qd = dq[:4], dq[4:]
    R = matrix_of_quaternion(q)
    if scale == 1.0:
        return R, _translation_of(q, qd)
    # Re-weighted rows trade translation accuracy for rotation accuracy inside the joint
    # null vector; t is then re-solved from the translation equations with the final
    # rotation (for exact data this is the same t).
    return R, translation_least_squares(motions, R)


def _null_space_solution(TT: np.ndarray) -> np.ndarray:
    """The unit dual quaternion in the span of the two smallest eigenvectors (eqs. 28, 34-35)."""
    lam, V = np.linalg.eigh(TT)
    if lam[2] <= 1e-10 * max(lam[-1], 1e-300):
        raise DegenerateMotionError(
            "Daniilidis' system has a null space of dimension > 2: the motions do not determine "
            "X (parallel rotation axes or no rotation)"
        )
    v7, v8 = V[:, 1], V[:, 0]  # OpenCV's v(:, 6) and v(:, 7)
    # Every inner product of u1, v1, u2, v2 (v7 = [u1, v1], v8 = [u2, v2]) in one product,
    # then the quadratic in Python floats.
    W = V[:, 1::-1].T.reshape(4, 4)  # rows u1, v1, u2, v2
    P = (W @ W.T).tolist()
    u1u1, a, u1u2, u1v2 = P[0]
    v1u2 = P[1][2]
    u2u2, c = P[2][2], P[2][3]
    b = u1v2 + v1u2
    disc = b * b - 4 * a * c
    if not math.isfinite(disc) or disc < 0:
        raise DegenerateMotionError(
            f"Daniilidis' quadratic for the null-space combination has no real root "
            f"(a = {a:.3g}, discriminant = {disc:.3g}); OpenCV returns NaN here"
        )
    if abs(a) <= 1e-12 * max(abs(b), abs(c)):
        # v7 alone already satisfies q . q' = 0: one root s = lambda1 / lambda2 is infinite,
        # and it is the one OpenCV's rule (larger |s u1 + u2|^2) picks in the limit.
        norm = math.sqrt(u1u1)
        if not norm > 0:
            raise DegenerateMotionError("Daniilidis' solution has a zero rotation quaternion")
        return v7 / norm
    root = math.sqrt(disc)
    s1 = (-b + root) / (2 * a)
    s2 = (-b - root) / (2 * a)
    val1 = s1 * s1 * u1u1 + 2 * s1 * u1u2 + u2u2
    val2 = s2 * s2 * u1u1 + 2 * s2 * u1u2 + u2u2
    s, val = (s1, val1) if val1 > val2 else (s2, val2)
    if not val > 0:
        raise DegenerateMotionError("Daniilidis' solution has a zero rotation quaternion")
    lambda2 = math.sqrt(1.0 / val)
    lambda1 = s * lambda2
    return lambda1 * v7 + lambda2 * v8
