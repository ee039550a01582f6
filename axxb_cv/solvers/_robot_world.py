"""The steps the robot-world closed forms share: a rotation from a linear block, and eq. (6).

Equations are numbered as in :mod:`axxb_cv.robot_world`.  Given the rotations, eq. (3) is
linear in the translations,

    t_Z - R_Ai t_X = t_Ai - R_Z t_Bi                                                (6)

(3 rows per pose, 6 unknowns), which every closed form (:mod:`~axxb_cv.solvers._shah`,
:mod:`~axxb_cv.solvers._li`, :mod:`~axxb_cv.solvers._dornaika_horaud`) solves by least squares
(:func:`translations`).
"""
from __future__ import annotations

import numpy as np

from .. import geometry as geo
from ..errors import DegenerateMotionError

__all__ = ["block_rotation", "translations", "RANK_TOL"]

# A rotation block whose |det|^(1/3) is below this fraction of its RMS singular value is no
# rotation up to scale (OpenCV stops there with "determinant(R) is null").
MIN_BLOCK_DET = 1e-6
# Relative eigenvalue of a normal matrix at or below which a direction is undetermined.
RANK_TOL = 1e-12


def block_rotation(M: np.ndarray, what: str) -> np.ndarray:
    """The rotation of a linear estimate ``M ~ mu R`` (any sign and scale of ``mu``).

    As OpenCV's normalisation: ``M`` scaled by ``sign(det M) |det M|^(-1/3)`` (unit
    determinant, the sign of a singular vector or of ``mu`` undone), then the nearest rotation
    (:func:`axxb_cv.geometry.project_to_so3`; a positive scale does not change it).

    Raises
    ------
    DegenerateMotionError
        When ``M`` is not finite or its determinant is negligible (OpenCV raises
        "determinant(R) is null" there).
    """
    det = float(np.linalg.det(M)) if np.all(np.isfinite(M)) else np.nan
    size = float(np.linalg.norm(M)) / np.sqrt(3.0)
    if not np.isfinite(det) or not abs(det) > (MIN_BLOCK_DET * size) ** 3:
        raise DegenerateMotionError(
            f"the {what} block of the linear solution is singular (det = {det:.3g}): the poses "
            "do not determine X and Z")
    return geo.project_to_so3(np.copysign(1.0, det) * M)


def translations(RA, tA, RB, tB, RX, RZ, what="eq. 6"):
    """Least-squares ``t_X, t_Z`` of eq. (6), ``t_Z - R_Ai t_X = t_Ai - R_Z t_Bi``, given R_X, R_Z.

    With ``b_i = t_Ai - R_Z t_Bi`` the minimiser over ``t_Z`` is ``mean_i (R_Ai t_X + b_i)``;
    substituted, ``t_X`` minimises ``sum_i |D_i t_X + (b_i - mean b)|^2`` with ``D_i = R_Ai -
    mean R_A``: a 3x3 system in centred quantities with the least-squares solution of the
    stacked ``3 n x 6`` system (which OpenCV solves by SVD).

    Parameters
    ----------
    RA, RB : ndarray, shape (n, 3, 3)
    tA, tB : ndarray, shape (n, 3)
        Any length unit (the result is in it).
    RX, RZ : ndarray, shape (3, 3)

    Returns
    -------
    t_X, t_Z : ndarray, shape (3,)

    Raises
    ------
    DegenerateMotionError
        When the camera rotations do not vary enough to separate ``t_X`` from ``t_Z``.
    """
    b = tA - tB @ RZ.T
    RA_mean = RA.mean(axis=0)
    b_mean = b.mean(axis=0)
    D = RA - RA_mean
    H = np.einsum("nka,nkb->ab", D, D)
    g = np.einsum("nka,nk->a", D, b - b_mean)
    lam = np.linalg.eigvalsh(H)
    if not np.all(np.isfinite(lam)) or lam[0] <= RANK_TOL * max(lam[-1], 1e-300) or lam[-1] <= 0:
        raise DegenerateMotionError(
            f"the translations of X and Z are undetermined ({what} is rank deficient): the "
            "camera rotations do not vary about two different axes")
    tX = -np.linalg.solve(H, g)
    return tX, RA_mean @ tX + b_mean
