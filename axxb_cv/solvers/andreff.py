"""Andreff, Horaud & Espiau (1999): rotation and translation jointly, by Kronecker products.

N. Andreff, R. Horaud and B. Espiau, "On-line hand-eye calibration", 3DIM 1999.  This is
OpenCV's joint linear form (their eq. 10, the review's eq. 29 in section 3.5); the review's
separable Kronecker method (eqs. 30-33) is a different solver.
"""
from __future__ import annotations


import numpy as np

from ..errors import DegenerateMotionError
from ..motions import PoseMotions
from ..pairs import moments
from ._common import equilibration_ratio, translation_least_squares

_I3 = np.eye(3)
_I9 = np.eye(9)
_R3 = np.arange(3)


def solve_andreff(motions: PoseMotions, *, equilibrate: bool = True):
    """Least squares of ``[[I9 - R_A (x) R_B, 0], [I3 (x) t_B^T, I3 - R_A]] x = [0; t_A]``.

    ``x = [vec(R_X) (row-major), t_X]``.  Solved through the 12x12 normal equations, whose
    blocks are pair sums; the rotation block is then made a rotation as OpenCV does (scale to
    unit determinant, nearest orthogonal matrix, reflection fix).

    OpenCV's rotation rows are unitless and its translation rows are in the user's unit, so
    its answer changes between metres and millimetres.  Here the lengths are normalised
    first, and with ``equilibrate`` (default) the length unit is then chosen so that the
    rotation rows and the translation rows leave residuals of the same RMS: each block of
    equations is weighted by (an estimate of) the inverse of its noise, a choice no unit can
    change.  On noise-free data every weighting gives the exact X.

    Parameters
    ----------
    motions : PoseMotions
    equilibrate : bool
        Re-weight the translation rows by the residual ratio of a first solve (up to three
        passes); ``False`` solves once in the normalised unit.
    """
    pairs = motions.pairs
    rotA, rotB, transA, transB = motions.rot_A(), motions.rot_B(), motions.trans_A(), motions.trans_B()
    K = float(pairs.n_pairs)
    s_RA = rotA.sum(pairs).reshape(3, 3)
    s_tA = transA.sum(pairs)
    s_tB = transB.sum(pairs)
    m_kron, m_tBtB, m_RA_tB, m_tAtB, m_RA_tA, m_tAtA = moments(pairs, None, [
        (rotA, rotB), (transB, transB), (rotA, transB), (transA, transB), (rotA, transA),
        (transA, transA)])
    # sum kron(R_A, R_B)[(a, c), (b, d)] = sum R_A[a, b] R_B[c, d]
    s_kron = m_kron.reshape(3, 3, 3, 3).transpose(0, 2, 1, 3).reshape(9, 9)
    # (I - K)^T (I - K) = 2 I - K - K^T for rotations: the rotation rows' normal block.
    N_rot = 2.0 * K * _I9 - s_kron - s_kron.T
    # The translation rows, with lengths in units of c (x = [vec R, t / c]): their blocks
    # scale as c^-2 (t_B t_B^T, t_A t_B^T, |t_A|^2), c^-1 (mixed) and c^0 ((I - R_A)^T (I - R_A)).
    T_RR = np.zeros((9, 9))   # kron(I3, sum t_B t_B^T)
    for r in range(3):
        T_RR[3 * r:3 * r + 3, 3 * r:3 * r + 3] = m_tBtB
    # kron(I3, t_B) (I3 - R_A): [(r, c), k] = t_B[c] (delta_rk - R_A[r, k])
    T_Rt = -m_RA_tB.reshape(3, 3, 3).transpose(0, 2, 1)
    T_Rt[_R3, :, _R3] += s_tB
    T_Rt = T_Rt.reshape(9, 3)
    T_tt = 2.0 * K * _I3 - s_RA - s_RA.T
    b_R = m_tAtB.reshape(9)  # kron(I3, t_B) t_A = vec(t_A t_B^T)
    b_t = s_tA - np.trace(m_RA_tA.reshape(3, 3, 3), axis1=0, axis2=2)
    tA2 = float(np.trace(m_tAtA))

    def assemble(c):
        N = np.empty((12, 12))
        N[:9, :9] = N_rot + T_RR / c**2
        N[:9, 9:] = T_Rt / c
        N[9:, :9] = N[:9, 9:].T
        N[9:, 9:] = T_tt
        rhs = np.concatenate([b_R / c**2, b_t / c])
        return N, rhs

    c = 1.0
    for _ in range(3 if equilibrate else 1):
        N, rhs = assemble(c)
        lam = np.linalg.eigvalsh(N)
        if not np.all(np.isfinite(lam)) or lam[0] <= 1e-13 * lam[-1]:
            raise DegenerateMotionError(
                "Andreff's linear system is rank deficient: the motions do not determine X"
            )
        x = np.linalg.solve(N, rhs)
        if not equilibrate:
            break
        r = x[:9]
        rot_sq = float(r @ N_rot @ r)
        # translation rows: |M_t x - t_A / c|^2 = x^T N_t x - 2 x^T b + |t_A|^2 / c^2, with
        # N_t = N minus the rotation rows' block
        N_t = N.copy()
        N_t[:9, :9] -= N_rot
        trans_sq = float(x @ N_t @ x - 2 * x @ rhs + tA2 / c**2)
        ratio = equilibration_ratio(rot_sq, trans_sq, np.trace(N_rot), np.trace(T_tt))
        if ratio is None:
            break
        c *= ratio
    R = x[:9].reshape(3, 3)
    with np.errstate(all="ignore"):  # a singular block is reported just below, not warned about
        det = np.linalg.det(R)
    if not np.isfinite(det) or abs(det) < np.finfo(np.float32).eps:
        raise DegenerateMotionError(
            f"Andreff's rotation block is singular (det = {det:.3g}); OpenCV raises 'determinant(R) is null'"
        )
    R = np.cbrt(np.copysign(1.0, det) / abs(det)) * R
    U, _, Vt = np.linalg.svd(R)
    Rp = U @ Vt
    if np.linalg.det(Rp) < 0:
        Rp = U @ np.diag([1.0, 1.0, -1.0]) @ Vt
    if not equilibrate:
        return Rp, c * x[9:]
    # The joint t absorbs the scale error of the unconstrained rotation block; once the rows
    # are re-weighted that leak grows, so t is re-solved from the translation rows with the
    # final rotation (for exact data this is the same t).
    return Rp, translation_least_squares(motions, Rp)
