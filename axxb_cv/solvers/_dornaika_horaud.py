"""Dornaika & Horaud (1998): robot-world calibration with quaternion rotations.

Equations are numbered as in :mod:`axxb_cv.robot_world`.  With unit quaternions ``a_i, b_i, x,
z`` of ``R_Ai, R_Bi, R_X, R_Z``, eq. (2) is ``a_i x = s_i z b_i``, ``s_i = +-1``, and

    sum_i |a_i x - s_i z b_i|^2 = 2 n - 2 x^T S z,    S = sum_i s_i Q(a_i)^T W(b_i)     (7)

(``Q(p) q = p q``, ``W(p) q = q p``): ``x`` and ``z`` are the first singular vectors of the
4x4 ``S`` (their 8x8 eigenproblem, in its reduced form).  The translations then follow from eq.
(6) (:func:`axxb_cv.solvers._robot_world.translations`).

References
----------
.. [DH] F. Dornaika and R. Horaud, "Simultaneous robot-world and hand-eye calibration", IEEE
   Trans. Robotics and Automation 14(4), 617-622, 1998.
"""
from __future__ import annotations

import numpy as np

from .. import geometry as geo
from .._motions import HAMILTON
from ._robot_world import translations
from ._shah import shah_rotations

__all__ = ["solve_dornaika_horaud"]

# (a x)_k = sum H[k, p, m] a_p x_m and (z b)_k = sum H[k, l, q] z_l b_q, so
# sum_k (a x)_k (z b)_k = a^T P(x, z) b = x^T S(a b^T) z with these two contractions.
_HH = np.einsum("kpm,klq->pmlq", HAMILTON, HAMILTON)      # [p, m, l, q]


def solve_dornaika_horaud(RA, tA, RB, tB):
    """Dornaika & Horaud (1998): quaternion rotations from eq. (7), then translations (eq. 6).

    The signs ``s_i`` of eq. (7) (a rotation's quaternion is defined up to sign, and
    ``a_i x = z b_i`` holds for one sign per pose) are those of ``(a_i x) . (z b_i)`` at a
    sign-free estimate, Shah's rotations (eq. 4); the solve is repeated with the signs of its
    own answer until they no longer change (at most three solves).

    Parameters
    ----------
    RA, RB : ndarray, shape (n, 3, 3)
    tA, tB : ndarray, shape (n, 3)

    Returns
    -------
    X, Z : ndarray, shape (4, 4)
        Input unit.
    extras : dict
        ``"singular_values"``: of ``S`` (4,), descending; ``2 n - 2 sigma_1`` is the
        quaternion cost at the solution.
    """
    qa = geo.quat_from_matrix(RA)
    qb = geo.quat_from_matrix(RB)
    RX0, RZ0 = shah_rotations(RA, RB)
    x = geo.quat_from_matrix(RX0)
    z = geo.quat_from_matrix(RZ0)
    signs = None
    for _ in range(3):
        P = np.einsum("pmlq,m,l->pq", _HH, x, z)
        new = np.where(np.einsum("np,pq,nq->n", qa, P, qb) < 0.0, -1.0, 1.0)
        if signs is not None and np.array_equal(new, signs):
            break
        signs = new
        M = np.einsum("n,np,nq->pq", signs, qa, qb)
        S = np.einsum("pmlq,pq->ml", _HH, M)
        U, sv, Vt = np.linalg.svd(S)
        x, z = U[:, 0], Vt[0]
    RX, RZ = geo.matrix_from_quat(x), geo.matrix_from_quat(z)
    tX, tZ = translations(RA, tA, RB, tB, RX, RZ)
    return geo.make_transform(RX, tX), geo.make_transform(RZ, tZ), {"singular_values": sv}
