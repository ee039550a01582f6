"""Andreff, Horaud & Espiau (1999): rotation and translation jointly, by Kronecker products.

N. Andreff, R. Horaud and B. Espiau, "On-line hand-eye calibration", 3DIM 1999.  This is
OpenCV's joint linear form (their eq. 10, the review's eq. 29 in section 3.5); the review's
separable Kronecker method (eqs. 30-33) is a different solver.

With ``estimate_scale=True`` it is the scaled form of N. Andreff, R. Horaud and B. Espiau,
"Robot hand-eye calibration using structure-from-motion", IJRR 20(3), 2001, for a camera
whose translations are known only up to one factor (structure from motion, monocular visual
odometry): their linear formulation with the scale as one more unknown.  Written in this
module's notation, for ``t_B = lambda t_B,true``, ``A X = X B`` becomes

``(I9 - R_A (x) R_B) vec(R_X) = 0``,   ``(I3 (x) t_B^T) vec(R_X) + (I3 - R_A) t'_X - lambda t_A = 0``

with ``t'_X = lambda t_X`` (X's translation in the camera's unit): homogeneous and linear in
``[vec(R_X), t'_X, lambda]``.
"""
from __future__ import annotations


import numpy as np

from .. import geometry as geo
from ..errors import DegenerateMotionError
from .._motions import PoseMotions
from .._pairs import pair_sums
from ._common import (equilibration_ratio, rank_deficient, translation_least_squares,
                      translation_normal_equations, translation_sums)

_I9 = np.eye(9)
_R3 = np.arange(3)
# Smallest cube root of det of the joint solution's rotation block (mu R_X + noise, mu = 1 on
# exact data) that counts as a scale fixed by the translation rows.  The rotation rows pull mu
# towards 0 by their noise, the translation rows towards 1 by the part of the gripper
# translations that is not a rotation about one common point; below 1/2 the noise has won.
_MIN_BLOCK_SCALE = 0.5
# Largest share of sum |R_X t_B|^2 that a rotation about one common point may leave
# unexplained for a shrunk rotation block to be put down to such motions (rather than to
# inconsistent data, where the joint solution is kept): a third of it in RMS, above what
# measurement noise leaves of wrist rotations and below what translations that are not
# rotations about one point give.
_ONE_POINT_SHARE = 0.1
# The scale's residual sum of squares |e|^2 - y . rhs is a difference of sums: below this
# many times |e|^2 (a few hundred eps) it is their rounding, and counts as 0.
_RSS_ROUNDING = 64 * np.finfo(float).eps


def solve_andreff(motions: PoseMotions, *, equilibrate: bool = True, estimate_scale: bool = False):
    """Least squares of ``[[I9 - R_A (x) R_B, 0], [I3 (x) t_B^T, I3 - R_A]] x = [0; t_A]``.

    ``x = [vec(R_X) (row-major), t_X]``.  Solved through the 12x12 normal equations, whose
    blocks are pair sums; the rotation block is then made a rotation as OpenCV does (scale to
    unit determinant, nearest orthogonal matrix, reflection fix).

    Lengths are normalised first, and with ``equilibrate`` (default) the translation rows are
    re-weighted against the rotation rows as
    :func:`~axxb_cv.solvers._common.equilibration_ratio` describes.

    Parameters
    ----------
    motions : PoseMotions
    equilibrate : bool
        Re-weight the translation rows by the residual ratio of a first solve (up to three
        passes); ``False`` solves once in the normalised unit.
    estimate_scale : bool, default False
        The camera's translations are ``lambda`` times what the robot's unit gives
        (``t_B = lambda t_B,true``; a monocular sensor, or another unit): estimate
        ``lambda`` with X (the scaled form of Andreff et al. 2001, module notes).  X is then
        in the robot's unit.  See the Notes for how.

    Returns
    -------
    R : ndarray (3, 3)
    t : ndarray (3,)
        Normalised length unit (of the robot, with ``estimate_scale``).
    extras : dict
        Only with ``estimate_scale``: ``"scale"``, ``lambda`` (the camera's length unit per
        the robot's: ``t_eye = lambda t_true``), and ``"scale_std"``, its standard error from
        the residual variance of the translation rows, ``s^2 = RSS / (3 m - 4)`` over ``m``
        motions taken as independent (right for independent motions; the motions of all
        pairs of a recording share poses, which makes it too small, increasingly so with more
        poses: :func:`axxb_cv.uncertainty.scale_covariance` accounts for the sharing).

    Raises
    ------
    DegenerateMotionError
        When the rotation rows do not determine ``R_X`` up to scale (parallel rotation axes,
        no rotation), or the joint system is singular, or its rotation block is, on motions
        that do not all rotate about one point.  With ``estimate_scale``, also when
        ``lambda`` is undetermined: no translation on one side, or every motion rotating
        about one common point (then ``t'_X - lambda p`` is all the translation rows fix).

    Notes
    -----
    The rotation rows are homogeneous: only the translation rows fix the scale of the
    rotation block, through ``R_X t_B = t_A - (I - R_A) t_X``.  When every motion rotates
    about one common point ``p`` (pure wrist rotations: ``t_A = (I - R_A) p`` for every
    motion, and ``t_B = (I - R_B) X^-1 p``), ``(vec(R_X), t_X - p)`` is a null vector of the
    joint system, and ``(0, p)`` solves it exactly whatever the camera measured (OpenCV
    raises "determinant(R) is null" there): the joint system cannot separate the scale of the
    rotation block from the translation, and with noise its solution shrinks towards that
    zero block.  The rotation rows alone (eq. 30) still determine ``R_X`` up to scale, and
    eq. 31 then ``t_X``, as for the separable methods.
    So when the joint system is singular, or its rotation block has shrunk to
    ``|det|^(1/3) < 1/2`` (about 1 whenever the scale is fixed), and a rotation about one point
    explains all but a tenth of ``sum |R_X t_B|^2`` (:func:`_share_not_about_one_point`),
    ``R_X`` is taken from the rotation rows (made a rotation by eqs. 32-33) and ``t_X`` from
    eq. 31 with it.  A block that shrinks on other motions signals inconsistent data: it is
    made a rotation as usual, or reported singular.

    The scale.  The unconstrained rotation block of the joint system already absorbs a
    common factor of the camera's translations (it solves for ``R_X / lambda``), so with
    ``estimate_scale`` the same joint solve gives ``R_X``, after the camera's translations
    are brought to the RMS size of the gripper's (``t_B -> r t_B``, ``r = rms|t_A| / rms|t_B|``,
    which keeps that block near a rotation whatever the camera's unit).  ``t'_X`` and
    ``lambda`` then come from the translation rows of the scaled system with ``R_X`` fixed,

    ``(I3 - R_A) t'_X - lambda t_A = -R_X t_B``,

    four unknowns by least squares.  Their regressors are the robot's (``R_A``, ``t_A``) and
    the camera's noise is on the right-hand side, so the camera's noise does not bias
    ``lambda`` towards zero as it would with ``R_X t_B`` as regressor (``(I3 - R_A) t_X +
    mu R_X t_B = t_A``, ``mu = 1 / lambda``).  Then ``t_X = t'_X / lambda``.  Exact on
    noise-free data, and invariant to both length units: a camera unit ``k`` times smaller
    multiplies ``lambda`` by ``k`` and changes nothing else.
    """
    rotA, rotB, transA, transB = motions.rot_A(), motions.rot_B(), motions.trans_A(), motions.trans_B()
    sums = pair_sums(motions.pairs, None, translation_sums(motions) + [
        (rotA, rotB), (transB, transB), (transA, transB), (transA, transA)])
    count, _, _, s_tB, _, m_RA_tB, m_kron, m_tBtB, m_tAtB, m_tAtA = sums
    K = float(count[0])
    # sum kron(R_A, R_B)[(a, c), (b, d)] = sum R_A[a, b] R_B[c, d]
    s_kron = m_kron.reshape(3, 3, 3, 3).transpose(0, 2, 1, 3).reshape(9, 9)
    # (I - K)^T (I - K) = 2 I - K - K^T for rotations: the rotation rows' normal block.
    N_rot = 2.0 * K * _I9 - s_kron - s_kron.T
    # The translation rows, with lengths in units of c (x = [vec R, t / c]): their blocks
    # scale as c^-2 (t_B t_B^T, t_A t_B^T, |t_A|^2), c^-1 (mixed) and c^0 ((I - R_A)^T (I - R_A)).
    T_RR = np.zeros((9, 9))   # kron(I3, sum t_B t_B^T)
    for r in range(3):
        T_RR[3 * r:3 * r + 3, 3 * r:3 * r + 3] = m_tBtB
    # the translation rows' own blocks are eq. 31's (= eq. 12's) normal equations, sum
    # (I - R_A)^T (I - R_A) and the t_A part of the right-hand side, sum (I - R_A)^T t_A (R = 0)
    T_tt, b_t = translation_normal_equations(sums, np.zeros((3, 3)))
    tA2 = float(np.trace(m_tAtA))
    r_B = 1.0
    if estimate_scale:
        r_B = _camera_rescaling(tA2, float(np.trace(m_tBtB)))
        # t_B -> r_B t_B in every moment that holds it (they are linear in each t_B).
        s_tB, m_RA_tB, m_tAtB, m_tBtB = r_B * s_tB, r_B * m_RA_tB, r_B * m_tAtB, r_B ** 2 * m_tBtB
        T_RR *= r_B ** 2
    # kron(I3, t_B) (I3 - R_A): [(r, c), k] = t_B[c] (delta_rk - R_A[r, k])
    T_Rt = -m_RA_tB.reshape(3, 3, 3).transpose(0, 2, 1)
    T_Rt[_R3, :, _R3] += s_tB
    T_Rt = T_Rt.reshape(9, 3)
    b_R = m_tAtB.reshape(9)  # kron(I3, t_B) t_A = vec(t_A t_B^T)

    def assemble(c):
        N = np.empty((12, 12))
        N[:9, :9] = N_rot + T_RR / c**2
        N[:9, 9:] = T_Rt / c
        N[9:, :9] = N[:9, 9:].T
        N[9:, 9:] = T_tt
        rhs = np.concatenate([b_R / c**2, b_t / c])
        return N, rhs

    c = 1.0
    x = None
    for _ in range(3 if equilibrate else 1):
        N, rhs = assemble(c)
        lam = np.linalg.eigvalsh(N)
        if not np.all(np.isfinite(lam)):
            raise DegenerateMotionError("Andreff's linear system is not finite")
        if lam[0] <= 1e-13 * lam[-1]:
            x = None  # singular: see the Notes; the rotation rows alone are tried below
            break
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
    det = np.nan
    if x is not None:
        with np.errstate(all="ignore"):  # a shrunk or singular block is handled just below
            det = float(np.linalg.det(x[:9].reshape(3, 3)))
    if not abs(det) >= _MIN_BLOCK_SCALE ** 3:
        # The translation rows have not fixed the scale of the rotation block.  If that is
        # because the motions rotate about one point (Notes), the rotation rows still
        # determine R_X, and the translation equations then t_X.
        R = _rotation_of_rows(N_rot)
        if _share_not_about_one_point(R, T_tt, s_tB, m_RA_tB, m_tBtB) <= _ONE_POINT_SHARE:
            if estimate_scale:
                raise DegenerateMotionError(
                    "the camera's scale is undetermined: the motions (nearly) all rotate about one "
                    "common point, so the translations fix only t_X - lambda p (add motions that "
                    "translate the gripper, not only turn its wrist)")
            return R, translation_least_squares(motions, R)
    if x is None:
        raise DegenerateMotionError(
            "Andreff's linear system is rank deficient: the motions do not determine X"
        )
    if not np.isfinite(det) or abs(det) < np.finfo(np.float32).eps:
        raise DegenerateMotionError(
            f"Andreff's rotation block is singular (det = {det:.3g}); OpenCV raises 'determinant(R) is null'"
        )
    Rp = _nearest_rotation(x[:9].reshape(3, 3), det)
    if estimate_scale:
        return _scaled_translation(Rp, K, T_tt, b_t, tA2, s_tB, m_RA_tB, m_tAtB, m_tBtB, r_B)
    if not equilibrate:
        return Rp, c * x[9:]
    # The joint t absorbs the scale error of the unconstrained rotation block; once the rows
    # are re-weighted that leak grows, so t is re-solved from the translation rows with the
    # final rotation (for exact data this is the same t).
    return Rp, translation_least_squares(motions, Rp)


def _camera_rescaling(tA2: float, tB2: float) -> float:
    """``r = rms|t_A| / rms|t_B|``, the factor that brings the camera's translations to the
    gripper's size (``tA2``, ``tB2``: their sums of squares over the motions).

    Raises
    ------
    DegenerateMotionError
        When either side does not translate: then nothing relates the two units.
    """
    if not (tA2 > 0 and tB2 > 0 and np.isfinite(tA2) and np.isfinite(tB2)):
        side = "gripper (A)" if not tA2 > 0 else "camera (B)"
        raise DegenerateMotionError(
            f"the camera's scale is undetermined: the {side} motions do not translate")
    return float(np.sqrt(tA2 / tB2))


def _scaled_translation(R, K, T_tt, b_t, tA2, s_tB, m_RA_tB, m_tAtB, m_tBtB, r_B):
    """``t_X`` and ``lambda`` from the scaled translation rows with ``R_X`` fixed (Notes of
    :func:`solve_andreff`): least squares of ``(I3 - R_A) t'_X - lambda' t_A = -R_X t_B'``.

    Parameters
    ----------
    R : ndarray (3, 3)
        ``R_X``.
    K : float
        Number of motions ``m``.
    T_tt : ndarray (3, 3)
        ``sum (I - R_A)^T (I - R_A)``.
    b_t : ndarray (3,)
        ``sum (I - R_A)^T t_A``.
    tA2 : float
        ``sum |t_A|^2``.
    s_tB : ndarray (3,)
    m_RA_tB : ndarray (9, 3)
    m_tAtB, m_tBtB : ndarray (3, 3)
        ``sum t_B'``, ``sum vec(R_A) t_B'^T``, ``sum t_A t_B'^T``, ``sum t_B' t_B'^T`` of the
        rescaled camera translations ``t_B' = r_B t_B``.
    r_B : float
        That rescaling: ``lambda = lambda' / r_B``.

    Returns
    -------
    R : ndarray (3, 3)
    t : ndarray (3,)
        ``t'_X / lambda'``, the robot's normalised unit.
    extras : dict
        ``"scale"`` and ``"scale_std"`` (Returns of :func:`solve_andreff`).
    """
    # Normal equations of the rows D_k = [(I - R_A), -t_A], right-hand side e_k = -R t_B'.
    N = np.empty((4, 4))
    N[:3, :3] = T_tt
    N[:3, 3] = N[3, :3] = -b_t
    N[3, 3] = tA2
    # sum (I - R_A)^T R t_B' = R sum t_B' - sum R_A^T R t_B'
    RtB = R @ s_tB - np.einsum("abc,ac->b", m_RA_tB.reshape(3, 3, 3), R)
    rhs = np.concatenate([-RtB, [float(np.sum(R * m_tAtB))]])
    lam = np.linalg.eigvalsh(N)
    if rank_deficient(lam):
        raise DegenerateMotionError(
            "the camera's scale is undetermined: the translation rows do not separate t_X from "
            "the scale (every motion rotates about one common point, or the rotation axes do not "
            "span two directions)")
    y = np.linalg.solve(N, rhs)
    scale = float(y[3])
    if not scale > 0:
        raise DegenerateMotionError(
            f"the estimated camera scale is not positive ({scale / r_B:.3g}): the camera's "
            "translations do not follow the gripper's (wrong frames or corrupted poses?)")
    # RSS = |e|^2 - y . rhs at the solution.  The difference carries the rounding of its
    # terms, a few eps |e|^2: below that it is indistinguishable from 0 (exact data), where
    # its sign and size are rounding alone.
    e_sq = float(np.trace(m_tBtB))
    rss = e_sq - float(y @ rhs)
    if not rss > _RSS_ROUNDING * e_sq:
        rss = 0.0
    dof = max(3.0 * K - 4.0, 1.0)
    var = rss / dof * float(np.linalg.inv(N)[3, 3])
    extras = {"scale": scale / r_B, "scale_std": float(np.sqrt(var)) / r_B}
    return R, y[:3] / scale, extras


def _nearest_rotation(M: np.ndarray, det: float) -> np.ndarray:
    """The rotation of a block ``M`` ~ ``mu R_X``: scaled to unit determinant (review eq. 33),
    then the nearest rotation (eq. 32, with OpenCV's reflection fix:
    :func:`axxb_cv.geometry.project_to_so3`).

    Parameters
    ----------
    M : ndarray (3, 3)
    det : float
        ``det(M)``, non-zero.
    """
    return geo.project_to_so3(np.cbrt(np.copysign(1.0, det) / abs(det)) * M)


def _share_not_about_one_point(R, T_tt, s_tB, m_RA_tB, m_tBtB) -> float:
    """Share of ``sum |R_X t_B|^2`` that no rotation about one common point explains.

    ``min_p sum |R_X t_B - (I - R_A) p|^2 / sum |t_B|^2``: the translation rows fix the scale
    of the rotation block only through this part of their ``R_X t_B`` column (the rest is
    absorbed by ``t_X``).  On exact data ``R_X t_B = t_A - (I - R_A) t_X``, so it is 0 exactly
    when ``t_A = (I - R_A) p`` for every motion: all rotate about the point ``p``.

    Parameters
    ----------
    R : ndarray (3, 3)
        Rotation of X.
    T_tt : ndarray (3, 3)
        ``sum (I - R_A)^T (I - R_A)``.
    s_tB : ndarray (3,)
        ``sum t_B``.
    m_RA_tB : ndarray (9, 3)
        ``sum vec(R_A) t_B^T``.
    m_tBtB : ndarray (3, 3)
        ``sum t_B t_B^T``.

    Returns
    -------
    float
        In [0, 1]; 1 when ``T_tt`` is singular (parallel axes: no common point is determined)
        and 0 when no motion translates the camera.
    """
    size = float(np.trace(m_tBtB))
    if not size > 0:
        return 0.0
    if rank_deficient(np.linalg.eigvalsh(T_tt)):
        return 1.0
    # sum (I - R_A)^T R t_B = R sum t_B - sum R_A^T R t_B
    b = R @ s_tB - np.einsum("abc,ac->b", m_RA_tB.reshape(3, 3, 3), R)
    return max(size - float(b @ np.linalg.solve(T_tt, b)), 0.0) / size


def _rotation_of_rows(N_rot: np.ndarray) -> np.ndarray:
    """R_X from the rotation rows ``(I9 - R_A (x) R_B) vec(R_X) = 0`` alone (review eq. 30).

    Their normal matrix has a 1-dimensional null space, ``vec(R_X)`` up to scale, whenever the
    rotation axes span two directions; its eigenvector of the smallest eigenvalue is made a
    rotation as in the joint solve (eqs. 32-33).

    Raises
    ------
    DegenerateMotionError
        When that null space has more dimensions (parallel rotation axes, no rotation).
    """
    lam, V = np.linalg.eigh(N_rot)
    if rank_deficient(lam, nullity=1):
        raise DegenerateMotionError(
            "Andreff's linear system is rank deficient: the motions do not determine X (its "
            "rotation rows have a null space of dimension > 1: parallel rotation axes or no "
            "rotation)"
        )
    M = V[:, 0].reshape(3, 3)
    return _nearest_rotation(M, float(np.linalg.det(M)))
