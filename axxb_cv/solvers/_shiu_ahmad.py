"""Shiu & Ahmad (1989): the one-parameter family of rotations of each motion, intersected.

Y. C. Shiu and S. Ahmad, "Calibration of wrist-mounted robotic sensors by solving
homogeneous transform equations of the form AX = XB", IEEE Trans. Robotics and Automation
5(1), 1989.  The review, section 3.1, eqs. 5-9.  The paper intersects the
families of two motions (eq. 8, a 9x4 linear system); here the same linear system is
stacked over any number of motions and solved in the least-squares sense.

The module also holds the near-180-degree axis-sign resolution that the axis-based solvers
(this one and Chou & Kamel's) share: :func:`solve_with_consistent_axes`.
"""
from __future__ import annotations

import numpy as np

from .. import geometry as geo
from ..errors import DegenerateMotionError
from ._common import rank_deficient, stacked_translation_least_squares
from ._kronecker import kronecker_rotation

__all__ = ["solve_shiu_ahmad", "motion_axes", "solve_with_consistent_axes"]

_I3 = np.eye(3)
_I9 = np.eye(9)


def motion_axes(R, min_angle):
    """Unit rotation axes and angles of rotations, from the logarithm.

    Parameters
    ----------
    R : ndarray, shape (m, 3, 3)
    min_angle : float
        Radians; rotations smaller than this get ``usable = False`` (their axis is noise).

    Returns
    -------
    axis : ndarray, shape (m, 3)
        ``log(R)^vee / |log(R)^vee|`` (the axis of a rotation by ``angle`` in [0, pi]);
        an arbitrary unit vector where ``usable`` is False.
    angle : ndarray, shape (m,)
        Radians, in [0, pi].
    usable : ndarray of bool, shape (m,)
    """
    w = geo.so3_log(R)
    angle = np.linalg.norm(w, axis=1)
    usable = angle >= min_angle
    safe = np.where(usable, angle, 1.0)
    axis = np.where(usable[:, None], w / safe[:, None], np.array([1.0, 0.0, 0.0]))
    return axis, angle, usable


def solve_with_consistent_axes(nA, nB, near_pi, RA, RB, solve_rotation):
    """Run an axis-based rotation solver after making the axis signs of A and B agree.

    The camera axes of the motions near a half turn (``near_pi``) get the sign that agrees
    with a rotation estimate that does not use axes (see Notes); the axis-based solver then
    runs on every motion.

    Parameters
    ----------
    nA, nB : ndarray, shape (m, 3)
        Unit axes of the motions used.
    near_pi : ndarray of bool, shape (m,)
    RA, RB : ndarray, shape (m, 3, 3)
        Rotations of the same motions.
    solve_rotation : callable
        ``solve_rotation(nA, nB) -> R (3, 3)``; raises :class:`DegenerateMotionError`.

    Returns
    -------
    R : ndarray, shape (3, 3)
    nB : ndarray, shape (m, 3)
        The sign-consistent camera axes.

    Notes
    -----
    For ``A = X B X^-1`` the axes of the same rotation direction satisfy ``n_A = R_X n_B``.
    ``log`` returns angles in [0, pi] and decides the axis sign from the skew part
    ``sin(theta) n`` (a quaternion's, from its real part ``cos(theta/2)``); within the
    callers' ``pi_margin`` of pi that part is below the measurement noise, so A and B may
    come out with opposite signs, and ``n_A = -R_X n_B`` would select the wrong constraint.
    The sign of those motions (``near_pi``) is therefore taken from a rotation estimate that
    does not use axes at all: the Kronecker null space of the review's eq. 30
    (:func:`axxb_cv.solvers._kronecker.kronecker_rotation`), which depends on ``R_A``, ``R_B``
    only.  ``n_B -> -n_B`` where ``n_A . R n_B < 0`` (with ``theta -> -theta`` it is the
    same rotation); the estimate has to be within 90 degrees of the truth for this, far
    more than noise ever moves it.
    """
    if np.any(near_pi):
        R1 = kronecker_rotation(RA, RB)
        agree = np.einsum("mi,ij,mj->m", nA, R1, nB)
        nB = np.where((near_pi & (agree < 0))[:, None], -nB, nB)
    return solve_rotation(nA, nB), nB


def _rotation_between(b, a):
    """``R_Xp`` of eq. 5: rotations taking unit vectors ``b`` to unit vectors ``a`` (m, 3, 3).

    Where ``b . a >= 0`` this is eq. 5 itself, the rotation about ``n_X = b x a`` by
    ``theta_X = atan2(|b x a|, b . a)``.  Towards anti-parallel vectors ``b x a`` vanishes
    and its direction is noise, so there the rotation is composed from a half turn taking
    ``b`` to ``-b`` (about an axis normal to ``b``) and eq. 5's rotation from ``-b`` to
    ``a``: another member of the same one-parameter family, which is all eq. 5 needs.
    """
    flip = np.einsum("mi,mi->m", b, a) < 0
    b1 = np.where(flip[:, None], -b, b)
    v = np.cross(b1, a)
    s = np.linalg.norm(v, axis=1)
    c = np.einsum("mi,mi->m", b1, a)
    theta = np.arctan2(s, c)                          # in [0, pi/2]
    tiny = s < 1e-8
    # theta / sin(theta) with its series where sin(theta) ~ theta ~ 0.
    ratio = np.where(tiny, 1.0 + s * s / 6.0, theta / np.where(tiny, 1.0, s))
    R = geo.so3_exp(ratio[:, None] * v)
    if np.any(flip):
        bf = b[flip]
        k = np.argmin(np.abs(bf), axis=1)             # the coordinate axis farthest from b
        u = np.cross(bf, np.eye(3)[k])
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        half_turn = 2.0 * u[:, :, None] * u[:, None, :] - _I3
        R[flip] = R[flip] @ half_turn
    return R


def _family_rotation(nA, nB):
    """Least-squares intersection of the rotation families of the motions (eqs. 5 and 8).

    Each motion allows ``R_X = exp(hat(n_A) beta_i) R_Xp,i`` (eq. 5); with
    ``exp(hat(n) beta) = n n^T + cos(beta) (-hat(n)^2) + sin(beta) hat(n)`` this is
    ``vec(R_X) = p_i + C_i y_i``, linear in ``y_i = (cos beta_i, sin beta_i)``, with
    ``p_i = vec(n_A n_A^T R_Xp)`` and ``C_i = [vec(-hat(n_A)^2 R_Xp), vec(hat(n_A) R_Xp)]``
    (9 x 2).  Stacked over the motions this is eq. 8 for ``n`` motions: one linear system in
    ``[vec(R_X), y_1, ..., y_n]``.  Minimising ``sum |vec(R_X) - p_i - C_i y_i|^2`` over each
    ``y_i`` first (the Schur complement of the ``y`` block) leaves the 9x9 system
    ``sum Q_i vec(R_X) = sum Q_i p_i`` with ``Q_i = I9 - C_i (C_i^T C_i)^-1 C_i^T``.  Its
    solution is a rotation for exact data and is projected onto SO(3) otherwise.
    ``vec`` is numpy's row-major one; any fixed ordering works, the system only uses
    Frobenius inner products of matrices.
    """
    m = len(nA)
    Rp = _rotation_between(nB, nA)
    H = geo.hat(nA)
    H2 = H @ H
    p = ((_I3 + H2) @ Rp).reshape(m, 9)
    C = np.stack([(-H2 @ Rp).reshape(m, 9), (H @ Rp).reshape(m, 9)], axis=-1)
    G = np.einsum("mai,maj->mij", C, C)
    CG = C @ np.linalg.inv(G)                       # C_i (C_i^T C_i)^-1, (m, 9, 2)
    M = m * _I9 - np.einsum("mai,mbi->ab", CG, C)
    rhs = p.sum(axis=0) - np.einsum("mai,mbi,mb->a", CG, C, p)
    lam = np.linalg.eigvalsh(0.5 * (M + M.T))
    if rank_deficient(lam):
        raise DegenerateMotionError(
            f"the rotation families of the {m} motion(s) do not intersect in one rotation (the "
            "Schur complement of eq. 8 is singular): at least two motions with non-parallel "
            "rotation axes are needed"
        )
    x = np.linalg.solve(M, rhs)
    return geo.project_to_so3(x.reshape(3, 3))


def solve_shiu_ahmad(A, B, *, min_angle=1e-6, pi_margin=1e-2):
    """Shiu & Ahmad's method for any number of motions (the review, section 3.1, eqs. 5-9).

    The rotation families of the motions are intersected by least squares, then the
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
        ``n_motions_used``: motions that entered the rotation step.

    Raises
    ------
    DegenerateMotionError
        Fewer than two motions that rotate, parallel rotation axes, or a rank-deficient
        translation system.

    Notes
    -----
    Steps:

    1. The unit axes ``n_A``, ``n_B`` of every motion from ``log R`` (angles in [0, pi]);
       motions rotating less than `min_angle` (on either side) are left out, their axes
       being undefined.
    2. Eq. 5 per motion: ``R_X = exp(hat(n_A) beta_i) R_Xp,i``, ``R_Xp,i`` taking ``n_B`` to
       ``n_A``; eq. 8 generalised to ``n`` motions and solved by eliminating the
       ``(cos beta_i, sin beta_i)`` (see :func:`_family_rotation`); projection onto SO(3).
    3. Eq. 9 generalised: ``t_X`` by least squares of ``(I - R_A) t_X = t_A - R_X t_B`` stacked
       over all motions, through the 3x3 normal equations.

    Near 180 degrees: motions whose angle is within `pi_margin` of pi have an axis sign
    that the measurement noise may flip between A and B; they get the camera-axis sign
    that agrees with a sign-free rotation estimate (eq. 30) and are then used like the
    others (:func:`solve_with_consistent_axes`).  At exactly pi the sign carries no
    information at all, and this still gives the right one.
    """
    nA, thA, okA = motion_axes(A[:, :3, :3], min_angle)
    nB, thB, okB = motion_axes(B[:, :3, :3], min_angle)
    used = okA & okB
    if np.sum(used) < 2:
        raise DegenerateMotionError(
            f"Shiu-Ahmad needs at least two motions that rotate by more than {min_angle:.2g} rad; "
            f"got {int(np.sum(used))} of {len(A)}"
        )
    nA, nB = nA[used], nB[used]
    near_pi = (np.pi - np.maximum(thA[used], thB[used])) < pi_margin
    R, _ = solve_with_consistent_axes(nA, nB, near_pi, A[used, :3, :3], B[used, :3, :3],
                                      _family_rotation)
    t = stacked_translation_least_squares(A, B, R)
    return R, t, {"n_motions_used": int(len(nA))}
