"""Chou & Kamel (1991): the rotation quaternion as the null vector of the motions' axes.

J. C. K. Chou and M. Kamel, "Finding the position and orientation of a sensor on a robot
manipulator using quaternions", Int. J. Robotics Research 10(3), 1991.  The review,
section 3.3.1, eqs. 13-17.  The paper solves two exact motions; here the
normalised systems ``E0`` of any number of motions are stacked and solved in the
least-squares sense, and the translation step is generalised likewise.
"""
from __future__ import annotations

import numpy as np

from .. import geometry as geo
from ..errors import DegenerateMotionError
from ._common import rank_deficient
from ._shiu_ahmad import solve_with_consistent_axes

__all__ = ["solve_chou_kamel"]

_I3 = np.eye(3)


def _quaternion_axes(R, min_angle):
    """Sign-consistent unit quaternions of rotations as (unit axis, angle).

    The quaternion of each rotation is taken with a non-negative real part, so that
    ``q = (cos(theta/2), sin(theta/2) n)`` with ``theta`` in [0, pi]: the same convention
    for A and B, which makes ``theta_A = theta_B`` and ``n_A = R_X n_B`` (eq. 13).
    Rotations below `min_angle` radians are marked unusable: their axis is undefined.
    """
    q = geo.quat_from_matrix(R)
    # quat_from_matrix already returns w >= 0; the method depends on it, so it is enforced
    # here rather than assumed.
    q = np.where(q[:, :1] < 0, -q, q)
    v = q[:, 1:]
    s = np.linalg.norm(v, axis=1)                    # sin(theta / 2)
    angle = 2.0 * np.arctan2(s, q[:, 0])
    usable = angle >= min_angle
    axis = np.where(usable[:, None], v / np.where(usable, s, 1.0)[:, None],
                    np.array([1.0, 0.0, 0.0]))
    return axis, angle, usable


def _e0(nA, nB):
    """``E0`` of eq. 16 per motion, (m, 4, 4): ``E = sin(theta/2) E0``.

    ``q_A q_X = q_X q_B`` (eq. 13, products by eq. 14) reads ``(L(q_A) - R(q_B)) q_X = 0``
    with the left- and right-multiplication matrices ``L``, ``R``; for
    ``q = (cos(theta/2), sin(theta/2) n)`` with a common angle the ``cos`` terms cancel
    and ``E = sin(theta/2) [[0, -(n_A - n_B)^T], [n_A - n_B, hat(n_A + n_B)]]``.
    """
    m = len(nA)
    E = np.zeros((m, 4, 4))
    d = nA - nB
    E[:, 0, 1:] = -d
    E[:, 1:, 0] = d
    E[:, 1:, 1:] = geo.hat(nA + nB)
    return E


def _quaternion_rotation(nA, nB):
    """``q_X`` minimising ``sum |E0_i q_X|^2`` over unit quaternions (eqs. 15-16 stacked).

    The review's two-motion solution intersects the 2-dimensional null spaces ``V_2`` of
    the ``E0`` of two motions (eq. 16); for ``n`` noisy motions the least-squares null
    vector of the ``4n x 4`` stack is its right singular vector of the smallest singular
    value, the eigenvector of the smallest eigenvalue of ``sum E0_i^T E0_i`` (4x4).
    """
    E = _e0(nA, nB)
    N = np.einsum("mki,mkj->ij", E, E)
    lam, V = np.linalg.eigh(N)
    if rank_deficient(lam, 1):
        raise DegenerateMotionError(
            f"the stacked quaternion system E0 q_X = 0 (eqs. 15-16) of the {len(nA)} motion(s) "
            "has more than one null direction: at least two motions with non-parallel rotation "
            "axes are needed"
        )
    return geo.matrix_from_quat(V[:, 0])


def _translation(A, B, R, nA, thA):
    """``t_X`` from eq. 17's relation, generalised to ``n`` motions by least squares.

    Eq. 17 as printed in the review has lost its data terms: its operator
    ``cot(theta/2) hat(n)(R_A - I) + R_A + I`` equals ``2 n n^T`` for every rotation, so it
    only says that the component of ``t_X`` along ``n_A`` is free (the arbitrary ``z``).
    The relation it expresses is the closed-form inverse of ``R_A - I`` on the plane normal
    to ``n_A``: the translation equation ``(R_A - I) t_X = R_X t_B - t_A`` (eq. 3b, the vector
    part of the quaternion translation equation ``q_A t_X q_A* + t_A = q_X t_B q_X* + t_X``)
    has the solutions

        ``t_X = -1/2 (I - n_A n_A^T + cot(theta_A/2) hat(n_A)) (R_X t_B - t_A) + n_A z``.

    Projecting out ``n_A`` eliminates ``z`` per motion: ``P_i t_X = p_i`` with
    ``P_i = I - n_A n_A^T`` and ``p_i`` the particular solution above; the stacked least
    squares is ``(sum P_i) t_X = sum p_i``.  Each motion weighs equally, as each ``E0`` does
    in the rotation step.
    """
    d = B[:, :3, 3] @ R.T - A[:, :3, 3]
    P = _I3 - nA[:, :, None] * nA[:, None, :]
    cot = 1.0 / np.tan(0.5 * thA)
    p = -0.5 * (np.einsum("mij,mj->mi", P, d) + cot[:, None] * np.cross(nA, d))
    N = P.sum(axis=0)
    lam = np.linalg.eigvalsh(N)
    if rank_deficient(lam):
        raise DegenerateMotionError(
            "the translation of X is undetermined: the rotation axes of the motions do not span "
            "two directions (eq. 17 leaves the component along each axis free)"
        )
    return np.linalg.solve(N, p.sum(axis=0))


def solve_chou_kamel(A, B, *, min_angle=1e-6, pi_margin=1e-2):
    """Chou & Kamel's quaternion method for any number of motions (the review, section 3.3.1).

    ``q_X`` is the least-squares null vector of the stacked quaternion systems, then the
    translation follows by least squares (see Notes for the steps).

    Parameters
    ----------
    A, B : ndarray, shape (m, 4, 4)
        Corresponding motions (eye-in-hand: gripper and camera), validated, translations in
        the normalised length unit.
    min_angle : float, default 1e-6
        Radians.
    pi_margin : float, default 1e-2
        Radians.

    Returns
    -------
    R : ndarray, shape (3, 3)
    t : ndarray, shape (3,)
        Same length unit as the motions.
    extras : dict
        ``n_motions_used``: motions that entered both steps.

    Raises
    ------
    DegenerateMotionError
        Fewer than two motions that rotate, parallel rotation axes, or an undetermined
        translation.

    Notes
    -----
    Steps:

    1. The unit quaternions of ``R_A`` and ``R_B`` with non-negative real parts, as axis
       and angle in [0, pi]; motions rotating less than `min_angle` (either side) are left
       out of both steps (their axis, and ``cot(theta/2)``, are undefined).
    2. Eqs. 13-16: ``q_X`` as the least-squares null vector of the stacked normalised
       systems ``E0_i`` (see :func:`_quaternion_rotation`).
    3. Eq. 17 generalised: ``t_X`` by least squares of the per-motion solutions with their
       free component along ``n_A`` projected out (see :func:`_translation`).

    Near 180 degrees the real parts are near 0 and the sign of each quaternion, hence of
    its axis, is decided by noise, independently for A and B.  Motions within `pi_margin`
    of pi get the camera-axis sign that agrees with a sign-free rotation estimate (the
    Kronecker null space, eq. 30; see
    :func:`axxb_cv.solvers._shiu_ahmad.solve_with_consistent_axes`); the
    translation step does not depend on that sign (``cot(theta/2) hat(n)`` is even in
    ``(theta, n) -> (-theta, -n)``).
    """
    nA, thA, okA = _quaternion_axes(A[:, :3, :3], min_angle)
    nB, thB, okB = _quaternion_axes(B[:, :3, :3], min_angle)
    used = okA & okB
    if np.sum(used) < 2:
        raise DegenerateMotionError(
            f"Chou-Kamel needs at least two motions that rotate by more than {min_angle:.2g} rad; "
            f"got {int(np.sum(used))} of {len(A)}"
        )
    nA, nB, thA, thB = nA[used], nB[used], thA[used], thB[used]
    near_pi = (np.pi - np.maximum(thA, thB)) < pi_margin
    R, _ = solve_with_consistent_axes(nA, nB, near_pi, A[used, :3, :3], B[used, :3, :3],
                                      _quaternion_rotation)
    t = _translation(A[used], B[used], R, nA, thA)
    return R, t, {"n_motions_used": int(len(nA))}
