"""Shah (2013): robot-world calibration from the Kronecker product of the rotations.

Equations are numbered as in :mod:`axxb_cv.robot_world`.  By eq. (2), ``vec R_Z = (R_Bi (x)
R_Ai) vec R_X`` for every pose ``i`` (``vec`` column-stacking, :func:`axxb_cv.geometry.vec`,
``vec(P M Q) = (Q^T (x) P) vec M``).  Each term is an orthogonal 9x9 matrix, so

    K = sum_i R_Bi (x) R_Ai                                                         (4)

has singular values at most ``n``, and ``n`` is attained by ``vec R_X`` (every term maps it to
``vec R_Z``) and, for poses that determine X and Z, by no other direction: the first right and
left singular vectors of ``K`` are ``vec R_X`` and ``vec R_Z`` up to scale and sign.  The
translations then follow from eq. (6) (:func:`axxb_cv.solvers._robot_world.translations`).

References
----------
.. [Shah] M. Shah, "Solving the robot-world/hand-eye calibration problem using the Kronecker
   product", ASME J. Mechanisms and Robotics 5(3), 031007, 2013.
"""
from __future__ import annotations

import numpy as np

from .. import geometry as geo
from ._robot_world import block_rotation, translations

__all__ = ["solve_shah", "shah_rotations"]


def shah_rotations(RA, RB):
    """``R_X, R_Z`` of eq. (4): the first singular vectors of ``sum_i R_Bi (x) R_Ai`` (9x9)."""
    # kron(P, Q)[(a, c), (b, d)] = P[a, b] Q[c, d], summed over the poses in one contraction.
    K = np.einsum("nab,ncd->acbd", RB, RA).reshape(9, 9)
    U, _, Vt = np.linalg.svd(K)
    RX = block_rotation(geo.unvec(Vt[0]), "R_X")
    RZ = block_rotation(geo.unvec(U[:, 0]), "R_Z")
    return RX, RZ


def solve_shah(RA, tA, RB, tB):
    """Shah (2013): rotations from eq. (4), then translations from eq. (6).

    What ``cv2.calibrateRobotWorldHandEye(..., method=CALIB_ROBOT_WORLD_HAND_EYE_SHAH)``
    computes, from per-pose sums instead of its loops.

    Parameters
    ----------
    RA, RB : ndarray, shape (n, 3, 3)
        world2cam and base2gripper rotations.
    tA, tB : ndarray, shape (n, 3)
        Their translations, one length unit.

    Returns
    -------
    X, Z : ndarray, shape (4, 4)
        base2world and gripper2cam, in the input's unit.
    extras : dict
        Empty.
    """
    RX, RZ = shah_rotations(RA, RB)
    tX, tZ = translations(RA, tA, RB, tB, RX, RZ)
    return geo.make_transform(RX, tX), geo.make_transform(RZ, tZ), {}
