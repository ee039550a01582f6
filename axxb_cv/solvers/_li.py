"""Li, Wang & Wu (2010): robot-world calibration as one linear system.

Equations are numbered as in :mod:`axxb_cv.robot_world`.  With ``vec_r`` row-stacking
(``vec_r(P M Q) = (P (x) Q^T) vec_r M``), eqs. (2) and (3) of each pose are 12 linear rows in
``x = [vec_r R_X, vec_r R_Z, t_X, t_Z]``:

    (R_Ai (x) I) vec_r R_X - (I (x) R_Bi^T) vec_r R_Z = 0                            (5)
    (I (x) t_Bi^T) vec_r R_Z - R_Ai t_X + t_Z = t_Ai

(the first is Li's eq. 19, 9 rows; the second 3 rows).  Units: OpenCV solves the 9 unitless
rotation rows and the 3 translation rows together in the user's unit, so metres and
millimetres weigh them differently and give different answers.  :func:`solve_li` solves the
system in normalised lengths, weighs the translation rows so that both blocks leave residuals
of the same RMS per row (each block weighted by an estimate of its inverse noise, a choice no
unit changes), and re-solves the translations with the final rotations by eq. (6): identical to
OpenCV's on exact data, unit-invariant on noisy data.

References
----------
.. [Li] A. Li, L. Wang and D. Wu, "Simultaneous robot-world and hand-eye calibration using
   dual-quaternions and Kronecker product", Int. J. Physical Sciences 5(10), 1530-1536, 2010.
"""
from __future__ import annotations

import numpy as np

from .. import geometry as geo
from ..errors import DegenerateMotionError
from .._motions import translation_rms
from ._robot_world import RANK_TOL, block_rotation, translations

__all__ = ["solve_li"]

_I3 = np.eye(3)
# Li's row weighting: at most this many solves (each changes the weight by the residual ratio).
_EQUILIBRATION_PASSES = 4
# Relative residual below which data count as exact (every weighting then gives the same X, Z).
_EXACT = 1e-14


def solve_li(RA, tA, RB, tB, *, equilibrate: bool = True):
    """Li, Wang & Wu (2010): rotations and translations from one linear system, eq. (5).

    Least squares of the ``12 n x 24`` system ``x = [vec_r R_X, vec_r R_Z, t_X, t_Z]``, through
    its 24x24 normal equations (per-pose sums); the rotation blocks are then made rotations as
    OpenCV does (:func:`~axxb_cv.solvers._robot_world.block_rotation`), and the translations
    re-solved by eq. (6) with them.

    Parameters
    ----------
    RA, RB : ndarray, shape (n, 3, 3)
    tA, tB : ndarray, shape (n, 3)
        One length unit.
    equilibrate : bool, default True
        Weigh the translation rows by the ratio of the two blocks' RMS residual per row
        (repeated while it changes by more than 0.1 %, at most four solves); False solves once
        in the normalised unit.

    Returns
    -------
    X, Z : ndarray, shape (4, 4)
        Input unit.
    extras : dict
        ``"translation_weight"``: the final weight of the translation rows, in the normalised
        unit (the RMS over poses of ``sqrt((|t_A|^2 + |t_B|^2) / 2)``).

    Notes
    -----
    The normalisation makes the system the same for metres and millimetres (exact
    invariance: the unit is a property of the data).  The joint translations absorb the scale
    error of the unconstrained rotation blocks; solved again with the final rotations they do
    not (on exact data both are the same).
    """
    n = len(RA)
    s = translation_rms(tA, tB)
    a, b = tA / s, tB / s
    # Rotation rows (9 per pose): (R_A (x) I) vec_r R_X - (I (x) R_B^T) vec_r R_Z.  Their normal
    # block is [[n I, -K^T], [-K, n I]] with K = sum R_A (x) R_B (rotations are orthogonal).
    K = np.einsum("nab,ncd->acbd", RA, RB).reshape(9, 9)
    N_rot = np.zeros((24, 24))
    N_rot[:18, :18] = n * np.eye(18)
    N_rot[:9, 9:18] = -K.T
    N_rot[9:18, :9] = -K
    # Translation rows (3 per pose): (I (x) t_B^T) vec_r R_Z - R_A t_X + t_Z = t_A.
    J = np.zeros((n, 3, 24))
    for r in range(3):
        J[:, r, 9 + 3 * r:12 + 3 * r] = b
    J[:, :, 18:21] = -RA
    J[:, :, 21:24] = _I3
    N_t = np.einsum("nki,nkj->ij", J, J)
    g_t = np.einsum("nki,nk->i", J, a)
    rot_size, trans_size = np.trace(N_rot) / (9 * n), np.trace(N_t) / (3 * n)

    w = 1.0
    for _ in range(_EQUILIBRATION_PASSES if equilibrate else 1):
        N = N_rot + w * w * N_t
        lam = np.linalg.eigvalsh(N)
        if not np.all(np.isfinite(lam)) or lam[0] <= RANK_TOL * lam[-1]:
            raise DegenerateMotionError(
                "Li's linear system is rank deficient: the poses do not determine X and Z")
        x = np.linalg.solve(N, w * w * g_t)
        if not equilibrate:
            break
        rot_ms = float(x @ N_rot @ x) / (9 * n)
        e = np.einsum("nki,i->nk", J, x) - a
        trans_ms = float(np.einsum("nk,nk->", e, e)) / (3 * n)
        # Exact data: every weighting gives the same solution.
        if rot_ms <= _EXACT * rot_size or trans_ms <= _EXACT * trans_size:
            break
        w_new = float(np.clip(np.sqrt(rot_ms / trans_ms), 1e-3 * w, 1e3 * w))
        done = abs(w_new / w - 1.0) < 1e-3
        w = w_new
        if done:
            break
    RX = block_rotation(x[:9].reshape(3, 3), "R_X")
    RZ = block_rotation(x[9:18].reshape(3, 3), "R_Z")
    tX, tZ = translations(RA, tA, RB, tB, RX, RZ)
    return geo.make_transform(RX, tX), geo.make_transform(RZ, tZ), {"translation_weight": w}
