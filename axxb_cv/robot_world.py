"""Robot-world/hand-eye calibration, ``A_i X = Z B_i``: closed forms, maximum likelihood, cv2 façade.

OpenCV's naming (``cv2.calibrateRobotWorldHandEye``): a camera on the gripper observes a
static target (the *world*); at every station ``i``

- ``A_i`` = world2cam (the target in the camera frame, what ``cv2.solvePnP`` returns),
- ``B_i`` = base2gripper (the inverse of the robot's gripper2base pose),
- ``X`` = base2world (the robot base in the target frame), fixed,
- ``Z`` = gripper2cam (the gripper in the camera frame), fixed,

and both sides map base coordinates to camera coordinates::

    A_i X = Z B_i                                                                   (1)
    R_Ai R_X = R_Z R_Bi,    R_Ai t_X + t_Ai = R_Z t_Bi + t_Z                        (2), (3)

This is the hand-eye loop ``G_i X' C_i = Y'`` of :mod:`axxb_cv.solvers.maximum_likelihood` with
``G = inv(B)`` (gripper2base), ``C = A`` (target2cam), ``X' = inv(Z)`` (cam2gripper) and
``Y' = inv(X)`` (target2base): ``inv(Z)`` is the hand-eye answer.

Methods (``method=`` a constant or its name; the first two with OpenCV's values, ours from
100 as the hand-eye constants beyond OpenCV's):

- ``CALIB_ROBOT_WORLD_HAND_EYE_SHAH`` (0, ``"shah"``), Shah 2013: the rotations from the SVD of
  ``sum_i R_Bi (x) R_Ai`` (eq. 4), then the translations by least squares (eq. 6).
- ``CALIB_ROBOT_WORLD_HAND_EYE_LI`` (1, ``"li"``), Li, Wang & Wu 2010: eqs. (2) and (3) stacked
  as one linear system in ``vec R_X, vec R_Z, t_X, t_Z`` (eq. 5).
- ``CALIB_ROBOT_WORLD_HAND_EYE_DORNAIKA_HORAUD`` (100, ``"dornaika_horaud"``), Dornaika &
  Horaud 1998: the rotations as quaternions from a 4x4 SVD (eq. 7), then eq. (6).
- ``CALIB_ROBOT_WORLD_HAND_EYE_MAXIMUM_LIKELIHOOD`` (101, ``"maximum_likelihood"``): X and Z
  jointly from the absolute poses, each pose's residual weighted by its (given or estimated)
  noise: the hand-eye maximum likelihood on the mapped poses.

Equations, with ``vec`` column-stacking (:func:`axxb_cv.geometry.vec`, ``vec(P M Q) = (Q^T (x)
P) vec M``) and ``vec_r`` row-stacking (``vec_r(P M Q) = (P (x) Q^T) vec_r M``):

- (4) Shah: by (2), ``vec R_Z = (R_Bi (x) R_Ai) vec R_X`` for every ``i``.  Each term is an
  orthogonal 9x9 matrix, so ``K = sum_i R_Bi (x) R_Ai`` has singular values at most ``n``, and
  ``n`` is attained by ``vec R_X`` (every term maps it to ``vec R_Z``) and, for poses that
  determine X and Z, by no other direction: the first right and left singular vectors of ``K``
  are ``vec R_X`` and ``vec R_Z`` up to scale and sign.
- (5) Li: ``(R_Ai (x) I) vec_r R_X - (I (x) R_Bi^T) vec_r R_Z = 0`` (9 rows per pose, Li's eq.
  19) and ``(I (x) t_Bi^T) vec_r R_Z - R_Ai t_X + t_Z = t_Ai`` (3 rows).
- (6) translations given the rotations, eq. (3) as ``t_Z - R_Ai t_X = t_Ai - R_Z t_Bi``
  (3 rows per pose, 6 unknowns), by least squares.
- (7) Dornaika & Horaud: with unit quaternions ``a_i, b_i, x, z`` of ``R_Ai, R_Bi, R_X, R_Z``,
  (2) is ``a_i x = s_i z b_i``, ``s_i = +-1``; ``sum_i |a_i x - s_i z b_i|^2 = 2 n - 2 x^T S z``
  with ``S = sum_i s_i Q(a_i)^T W(b_i)`` (``Q(p) q = p q``, ``W(p) q = q p``): ``x`` and ``z``
  are the first singular vectors of the 4x4 ``S`` (their 8x8 eigenproblem, in its reduced form).

Units: Shah, Dornaika-Horaud and maximum likelihood are unit-invariant by construction (lengths
enter linearly, or are normalised).  OpenCV's Li is not: its 9 unitless rotation rows and 3
translation rows per pose are solved together in the user's unit, so metres and millimetres
weigh them differently and give different answers.  Ours solves Li's system in normalised
lengths, weighs the translation rows so that both blocks leave residuals of the same RMS per
row (each block weighted by an estimate of its inverse noise, a choice no unit changes), and
re-solves the translations with the final rotations by eq. (6): identical to OpenCV's on exact
data, unit-invariant on noisy data.

References
----------
.. [Shah] M. Shah, "Solving the robot-world/hand-eye calibration problem using the Kronecker
   product", ASME J. Mechanisms and Robotics 5(3), 031007, 2013.
.. [Li] A. Li, L. Wang and D. Wu, "Simultaneous robot-world and hand-eye calibration using
   dual-quaternions and Kronecker product", Int. J. Physical Sciences 5(10), 1530-1536, 2010.
.. [DH] F. Dornaika and R. Horaud, "Simultaneous robot-world and hand-eye calibration", IEEE
   Trans. Robotics and Automation 14(4), 617-622, 1998.
"""
from __future__ import annotations

import functools
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from . import geometry as geo
from .consistency import check_pairs, pose_fit
from .diagnostics import check_answer, failure_notes
from .errors import DegenerateMotionError, HandEyeError, HandEyeWarning, InvalidInputError
from .motions import HAMILTON, PoseMotions, translation_rms
from .residuals import ResidualSummary
from .validation import as_pose_arguments, as_transform_batch, check_pose_count

__all__ = [
    "calibrateRobotWorldHandEye", "calibrate_robot_world_hand_eye", "RobotWorldResult",
    "solve_robot_world", "robot_world_method_name", "pose_residuals", "inverse_covariance",
    "closed_form_covariance", "solve_shah", "solve_li", "solve_dornaika_horaud",
    "solve_maximum_likelihood",
    "ROBOT_WORLD_METHOD_NAMES",
    "CALIB_ROBOT_WORLD_HAND_EYE_SHAH", "CALIB_ROBOT_WORLD_HAND_EYE_LI",
    "CALIB_ROBOT_WORLD_HAND_EYE_DORNAIKA_HORAUD", "CALIB_ROBOT_WORLD_HAND_EYE_MAXIMUM_LIKELIHOOD",
]

#: OpenCV's values (``cv2.CALIB_ROBOT_WORLD_HAND_EYE_SHAH``, ``_LI``); ours from 100, clear of
#: OpenCV's range as the hand-eye constants are.
CALIB_ROBOT_WORLD_HAND_EYE_SHAH = 0
CALIB_ROBOT_WORLD_HAND_EYE_LI = 1
CALIB_ROBOT_WORLD_HAND_EYE_DORNAIKA_HORAUD = 100
CALIB_ROBOT_WORLD_HAND_EYE_MAXIMUM_LIKELIHOOD = 101

#: constant -> lower-case name of every robot-world method.
ROBOT_WORLD_METHOD_NAMES = {
    CALIB_ROBOT_WORLD_HAND_EYE_SHAH: "shah",
    CALIB_ROBOT_WORLD_HAND_EYE_LI: "li",
    CALIB_ROBOT_WORLD_HAND_EYE_DORNAIKA_HORAUD: "dornaika_horaud",
    CALIB_ROBOT_WORLD_HAND_EYE_MAXIMUM_LIKELIHOOD: "maximum_likelihood",
}
_BY_NAME = {name: code for code, name in ROBOT_WORLD_METHOD_NAMES.items()}
_PREFIX = "calib_robot_world_hand_eye_"

_I3 = np.eye(3)
# A rotation block whose |det|^(1/3) is below this fraction of its RMS singular value is no
# rotation up to scale (OpenCV stops there with "determinant(R) is null").
_MIN_BLOCK_DET = 1e-6
# Li's row weighting: at most this many solves (each changes the weight by the residual ratio).
_EQUILIBRATION_PASSES = 4
# Relative residual below which data count as exact (every weighting then gives the same X, Z).
_EXACT = 1e-14
# Relative eigenvalue of a normal matrix at or below which a direction is undetermined.
_RANK_TOL = 1e-12
# Floor of a noise level estimated from residuals (rad; normalised length), so that exact data
# give a tiny covariance instead of a division by zero.
_NOISE_FLOOR = 1e-12


# ----------------------------------------------------------------------------- methods

def robot_world_method_name(method) -> str:
    """The lower-case name of a robot-world method given as a constant or a name.

    Parameters
    ----------
    method : int or str
        ``CALIB_ROBOT_WORLD_HAND_EYE_SHAH`` (0), ``1``, ``"li"``, ``"LI"``,
        ``"CALIB_ROBOT_WORLD_HAND_EYE_DORNAIKA_HORAUD"``, ...

    Returns
    -------
    str
        One of ``"shah"``, ``"li"``, ``"dornaika_horaud"``, ``"maximum_likelihood"``.

    Raises
    ------
    InvalidInputError
        For an unknown method (``cv2.calibrateRobotWorldHandEye`` silently returns zero
        matrices there), listing the valid ones.
    """
    name = None
    if isinstance(method, str):
        name = method.strip().lower()
        if name.startswith(_PREFIX):
            name = name[len(_PREFIX):]
    elif not isinstance(method, bool) and hasattr(method, "__index__"):
        name = ROBOT_WORLD_METHOD_NAMES.get(int(method.__index__()))
    if name not in _BY_NAME:
        raise InvalidInputError(
            f"method={method!r} is not a known robot-world method; expected one of "
            + ", ".join(f"{n!r} ({c})" for c, n in ROBOT_WORLD_METHOD_NAMES.items()))
    return name


def _block_rotation(M: np.ndarray, what: str) -> np.ndarray:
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
    if not np.isfinite(det) or not abs(det) > (_MIN_BLOCK_DET * size) ** 3:
        raise DegenerateMotionError(
            f"the {what} block of the linear solution is singular (det = {det:.3g}): the poses "
            "do not determine X and Z")
    return geo.project_to_so3(np.copysign(1.0, det) * M)


def _translations(RA, tA, RB, tB, RX, RZ, what="eq. 6"):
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
    if not np.all(np.isfinite(lam)) or lam[0] <= _RANK_TOL * max(lam[-1], 1e-300) or lam[-1] <= 0:
        raise DegenerateMotionError(
            f"the translations of X and Z are undetermined ({what} is rank deficient): the "
            "camera rotations do not vary about two different axes")
    tX = -np.linalg.solve(H, g)
    return tX, RA_mean @ tX + b_mean


def _shah_rotations(RA, RB):
    """``R_X, R_Z`` of eq. (4): the first singular vectors of ``sum_i R_Bi (x) R_Ai`` (9x9)."""
    # kron(P, Q)[(a, c), (b, d)] = P[a, b] Q[c, d], summed over the poses in one contraction.
    K = np.einsum("nab,ncd->acbd", RB, RA).reshape(9, 9)
    U, _, Vt = np.linalg.svd(K)
    RX = _block_rotation(geo.unvec(Vt[0]), "R_X")
    RZ = _block_rotation(geo.unvec(U[:, 0]), "R_Z")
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
    RX, RZ = _shah_rotations(RA, RB)
    tX, tZ = _translations(RA, tA, RB, tB, RX, RZ)
    return geo.make_transform(RX, tX), geo.make_transform(RZ, tZ), {}


def solve_li(RA, tA, RB, tB, *, equilibrate: bool = True):
    """Li, Wang & Wu (2010): rotations and translations from one linear system, eq. (5).

    Least squares of the ``12 n x 24`` system ``x = [vec_r R_X, vec_r R_Z, t_X, t_Z]``, through
    its 24x24 normal equations (per-pose sums); the rotation blocks are then made rotations as
    OpenCV does (:func:`_block_rotation`), and the translations re-solved by eq. (6) with them.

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
        if not np.all(np.isfinite(lam)) or lam[0] <= _RANK_TOL * lam[-1]:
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
    RX = _block_rotation(x[:9].reshape(3, 3), "R_X")
    RZ = _block_rotation(x[9:18].reshape(3, 3), "R_Z")
    tX, tZ = _translations(RA, tA, RB, tB, RX, RZ)
    return geo.make_transform(RX, tX), geo.make_transform(RZ, tZ), {"translation_weight": w}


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
    RX0, RZ0 = _shah_rotations(RA, RB)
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
    tX, tZ = _translations(RA, tA, RB, tB, RX, RZ)
    return geo.make_transform(RX, tX), geo.make_transform(RZ, tZ), {"singular_values": sv}


def inverse_covariance(cov: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Covariance (6, 6) of ``inv(T)``'s right perturbation from that of ``T``.

    ``(T exp(xi))^-1 = exp(-xi) T^-1 = T^-1 exp(-Ad(T) xi)``, so ``inv(T) exp(xi')`` with
    ``xi' = -Ad(T) xi`` and ``cov' = Ad(T) cov Ad(T)^T`` (``xi = [omega (rad), v (length)]``,
    :func:`axxb_cv.geometry.se3_adjoint`).

    Parameters
    ----------
    cov : ndarray, shape (6, 6)
        Of ``xi`` with ``T exp(xi)``.
    T : ndarray, shape (4, 4)

    Returns
    -------
    ndarray, shape (6, 6)
    """
    Ad = geo.se3_adjoint(T)
    return Ad @ cov @ Ad.T


@functools.lru_cache(maxsize=1)
def _ml_options() -> tuple:
    """The hand-eye maximum likelihood's keyword options that robot-world calibration passes on."""
    import inspect

    from .solvers.maximum_likelihood import solve_maximum_likelihood as solve_ml

    params = inspect.signature(solve_ml).parameters
    return tuple(k for k, p in params.items() if p.kind is inspect.Parameter.KEYWORD_ONLY
                 and k not in ("setup", "length_scale"))


def solve_maximum_likelihood(A, B, **options):
    """Joint maximum likelihood of X and Z, by the hand-eye maximum likelihood.

    ``A_i X = Z B_i`` is ``G_i X' C_i = Y'`` with ``G_i = inv(B_i)``, ``C_i = A_i``,
    ``X' = inv(Z)`` and ``Y' = inv(X)`` (module notes), which
    :func:`axxb_cv.solvers.maximum_likelihood.solve_maximum_likelihood` solves with the noise
    on the camera's measurement ``A_i`` (camera frame) and, optionally, on the robot (a twist
    error of the gripper pose in the gripper frame).

    Parameters
    ----------
    A, B : ndarray, shape (n, 4, 4)
        world2cam and base2gripper, one length unit.
    **options
        The hand-eye maximum likelihood's: ``noise_model``, ``rotation_noise``,
        ``translation_noise``, ``camera_covariance`` (6, 6) or ``pose_covariances`` (n, 6, 6)
        of ``A_i``'s error ``[w (rad), v (length)]`` with ``R = exp(hat(w)) R_true``, ``t =
        t_true + v`` (camera frame); ``robot_rotation_noise``, ``robot_translation_noise``;
        ``starts``, ``estimate_scale``, ``loss``, ``f_scale``, ``max_nfev``.

    Returns
    -------
    X, Z : ndarray, shape (4, 4)
        Input unit.
    extras : dict
        The hand-eye solver's (its ``"Y"`` is ``inv(X)``, its ``"covariance"`` that of
        ``inv(Z)``), and ``"covariance_XZ"``: the (12, 12) covariance of ``[xi_X, xi_Z]`` for
        ``X exp(xi_X)``, ``Z exp(xi_Z)`` (rad, input length unit), from its ``"covariance_XY"``
        by :func:`inverse_covariance` applied blockwise (with the cross-covariance).

    Raises
    ------
    InvalidInputError
        For ``setup`` (the mapping fixes it) or an option the solver does not take.
    """
    from .solvers import solve_full  # the solvers package imports its modules lazily

    if "setup" in options:
        raise InvalidInputError(
            "setup is not an option of robot-world calibration: A_i X = Z B_i fixes it (the "
            "robot noise is a twist error of the gripper pose, gripper frame)")
    allowed = _ml_options()
    unknown = sorted(k for k in options if k not in allowed)
    if unknown:
        raise InvalidInputError(f"unknown option(s) {unknown} for method 'maximum_likelihood'; "
                                f"it takes {list(allowed)}")
    solution = solve_full(PoseMotions(geo.se3_inverse(B), A), "maximum_likelihood", **options)
    X_he, Y = solution.X, np.asarray(solution.extras["Y"])
    X, Z = geo.se3_inverse(Y), geo.se3_inverse(X_he)
    # [xi_X'; xi_Y'] -> [xi_X; xi_Z] = [-Ad(Y') xi_Y'; -Ad(X') xi_X']: the blocks swap places.
    M = np.zeros((12, 12))
    M[:6, 6:] = -geo.se3_adjoint(Y)
    M[6:, :6] = -geo.se3_adjoint(X_he)
    cov = M @ np.asarray(solution.extras["covariance_XY"]) @ M.T
    extras = dict(solution.extras, covariance_XZ=0.5 * (cov + cov.T))
    return X, Z, extras


_SOLVERS = {
    "shah": solve_shah,
    "li": solve_li,
    "dornaika_horaud": solve_dornaika_horaud,
}


def _require_determined(A, B) -> PoseMotions:
    """Raise :class:`DegenerateMotionError` when the poses cannot determine X and Z.

    X and Z are determined exactly when the hand-eye X of the same poses is (eqs. 1 and the
    module notes): at least 3 poses whose relative motions rotate about two different axes.
    Returns the hand-eye motions ``PoseMotions(inv(B), A)`` (all pairs).
    """
    n = len(A)
    if n < 3:
        raise DegenerateMotionError(
            f"at least 3 poses are needed to determine X and Z (two relative motions about "
            f"different axes); got {n}")
    motions = PoseMotions(geo.se3_inverse(B), A)
    try:
        motions.require_informative_rotations()
    except DegenerateMotionError as exc:
        text = (str(exc).replace("gripper (A)", "robot (B_i = base2gripper)")
                .replace("camera (B)", "camera (A_i = world2cam)")
                .replace("determine X", "determine X and Z"))
        raise DegenerateMotionError(
            "X (base2world) and Z (gripper2cam) are undetermined: " + text) from None
    return motions


def solve_robot_world(A, B, method: str = "maximum_likelihood", **options):
    """Solve ``A_i X = Z B_i`` with one method, after checking that the poses determine X and Z.

    Parameters
    ----------
    A : ndarray, shape (n, 4, 4)
        world2cam, validated rigid transforms.
    B : ndarray, shape (n, 4, 4)
        base2gripper, same length unit.
    method : str or int
        A name or constant (:data:`ROBOT_WORLD_METHOD_NAMES`).
    **options
        The method's options (``equilibrate`` for Li; maximum likelihood's, see
        :func:`solve_maximum_likelihood`); Shah and Dornaika-Horaud take none.

    Returns
    -------
    X, Z : ndarray, shape (4, 4)
        base2world and gripper2cam, input unit; ``R`` proper rotations.
    extras : dict

    Raises
    ------
    DegenerateMotionError
        Fewer than 3 poses, pure translations, parallel rotation axes, or a linear system that
        breaks down (never an identity or NaN).
    InvalidInputError
        An unknown method or option.
    """
    name = robot_world_method_name(method)
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    _require_determined(A, B)
    if name == "maximum_likelihood":
        X, Z, extras = solve_maximum_likelihood(A, B, **options)
    else:
        func = _SOLVERS[name]
        allowed = ("equilibrate",) if name == "li" else ()
        unknown = sorted(k for k in options if k not in allowed)
        if unknown:
            raise InvalidInputError(f"unknown option(s) {unknown} for method {name!r}; it takes "
                                    f"{list(allowed) or 'none'}")
        X, Z, extras = func(A[:, :3, :3], A[:, :3, 3], B[:, :3, :3], B[:, :3, 3], **options)
    for T, what in ((X, "X"), (Z, "Z")):
        if not np.all(np.isfinite(T)):
            raise DegenerateMotionError(f"the {name} method produced a non-finite {what}")
    return X, Z, extras


# ----------------------------------------------------------------------------- checks

def _misfit_note(A, B, Z, api: str) -> str | None:
    """A warning naming the probable cause when ``inv(Z)`` does not explain the poses' motions.

    The hand-eye check of :mod:`axxb_cv.consistency` on ``G = inv(B)``, ``C = A``: a motion and
    its conjugate keep their rotation angle, so inverted robot poses (gripper2base passed as
    base2gripper) or inverted camera poses (cam2world passed as world2cam) leave the angles
    consistent while no X, Z fits; when Park's method fits the poses with the robot poses
    inverted, that is the probable cause.
    """
    n = len(A)
    G = geo.se3_inverse(B)
    pairs = check_pairs(n)
    fit = pose_fit(G, A, geo.se3_inverse(Z), pairs)
    if fit.fits:
        return None
    from .solvers import solve

    seen = (f"X and Z do not fit the poses: RMS rotation residual of the relative motions "
            f"{fit.rms_residual_deg:.3g} deg, while their own angle consistency is "
            f"{fit.angle_consistency_deg:.2g} deg RMS")
    try:
        X_alt = solve(PoseMotions(B, A, pairs), "park")
        alt = pose_fit(B, A, X_alt, pairs)
    except HandEyeError:
        alt = None
    if alt is not None and alt.fits:
        robot, camera = (("R_base2gripper/t_base2gripper", "R_world2cam/t_world2cam") if api == "cv2"
                         else ("T_base2gripper", "T_world2cam"))
        return (f"{seen}; with the robot poses inverted they do: {robot} probably holds "
                "gripper2base (the robot's pose of its flange), whose inverse is wanted; or "
                f"{camera} holds cam2world (the camera's pose in the target frame)")
    return (f"{seen} - check that the poses are world2cam (target in the camera frame) and "
            "base2gripper (the inverse of the robot's gripper2base), not their inverses")


def _as_hand_eye(A, B):
    """The hand-eye view of robot-world poses: ``G = inv(B)`` (gripper2base), ``C = A``.

    ``A_i X = Z B_i`` is ``G_i inv(Z) C_i = inv(X)``: hand-eye calibration with
    ``X_he = inv(Z)`` (cam2gripper) and ``Y = inv(X)``, so the hand-eye checks apply as they are.
    """
    G = geo.se3_inverse(B)
    return PoseMotions(G, A), G[:, :3, 3], A[:, :3, 3]


def _argument_names(api: str):
    return ("R_base2gripper", "R_world2cam") if api == "cv2" else ("T_base2gripper", "T_world2cam")


def _answer_notes(A, B, Z, name: str, api: str, rotations=(None, None)) -> list[str]:
    """What the hand-eye checks (:func:`axxb_cv.diagnostics.check_answer`) find wrong with Z."""
    motions, tG, tC = _as_hand_eye(A, B)
    return check_answer(motions, tG, tC, geo.se3_inverse(Z), name, api=api,
                        rotation_arguments=rotations, names=_argument_names(api),
                        misfit_note=lambda: _misfit_note(A, B, Z, api), robot_inverted=True)


def _failure_notes(A, B, api: str, rotations=(None, None)) -> list[str]:
    """:func:`axxb_cv.diagnostics.failure_notes` for robot-world poses that a method refused."""
    motions, tG, tC = _as_hand_eye(A, B)
    return failure_notes(motions, tG, tC, api=api, rotation_arguments=rotations,
                         names=_argument_names(api))


# ----------------------------------------------------------------------------- cv2 façade

def calibrateRobotWorldHandEye(R_world2cam, t_world2cam, R_base2gripper, t_base2gripper,
                               R_base2world=None, t_base2world=None, R_gripper2cam=None,
                               t_gripper2cam=None, method=CALIB_ROBOT_WORLD_HAND_EYE_SHAH):
    """Robot-world/hand-eye calibration with ``cv2.calibrateRobotWorldHandEye``'s interface.

    Parameters
    ----------
    R_world2cam, t_world2cam : sequence or ndarray
        Per pose ``i``, the rotation (3x3 matrix or rotation vector of shape (3,), (3, 1),
        (1, 3)) and translation ((3,), (3, 1), (1, 3)) of world2cam ``A_i``: the target
        (world) frame to the camera frame.  Lists, tuples or stacked arrays; any float dtype.
    R_base2gripper, t_base2gripper : sequence or ndarray
        The same for base2gripper ``B_i`` (robot base to gripper: the inverse of the robot's
        gripper2base pose), in the same length unit.
    R_base2world, t_base2world, R_gripper2cam, t_gripper2cam : ndarray, optional
        Output arrays, as in OpenCV: when given as float64 arrays of shape (3, 3) and (3, 1)
        they are filled in place and returned.
    method : int or str
        ``CALIB_ROBOT_WORLD_HAND_EYE_SHAH`` (default, as in OpenCV), ``_LI``,
        ``_DORNAIKA_HORAUD``, ``_MAXIMUM_LIKELIHOOD``, or their lower-case names.

    Returns
    -------
    R_base2world : ndarray, shape (3, 3), float64
        Rotation of ``X`` (eq. 1), a proper rotation.
    t_base2world : ndarray, shape (3, 1), float64
        In the input's length unit.
    R_gripper2cam : ndarray, shape (3, 3), float64
        Rotation of ``Z``.
    t_gripper2cam : ndarray, shape (3, 1), float64

    Notes
    -----
    Shah's answers are OpenCV's (to rounding).  Li's are OpenCV's on exact data; on noisy data
    ours weighs the rotation and translation equations by their residual levels in normalised
    units instead of by the user's unit (module notes), so metres and millimetres give the
    same rotations and 1000x the translations.

    Raises
    ------
    InvalidInputError
        Wrong shapes or lengths, NaN or inf, matrices that are not rotations, an unknown
        method (OpenCV returns zero matrices).
    DegenerateMotionError
        Fewer than 3 poses (OpenCV: "At least 3 measurements are needed"), or poses that do not
        determine X and Z: pure translations, parallel rotation axes (OpenCV returns an
        arbitrary answer), a linear system that breaks down.

    Warns
    -----
    HandEyeWarning
        With the answer still returned, when the call can tell it is wrong or poorly
        determined: the checks of ``calibrateHandEye`` on the hand-eye view of the poses
        (``G = inv(B)``, ``C = A``, ``X_he = inv(Z)``): units, small rotations, near-parallel
        axes, rotation angles that disagree (degrees, Euler angles, poses out of order), and
        an X, Z that does not fit while the inverted robot poses would (gripper2base passed
        for base2gripper, or cam2world for world2cam).
    """
    from .opencv import _fill

    name = robot_world_method_name(method)
    (RA, tA), (RB, tB) = as_pose_arguments(
        (R_world2cam, R_base2gripper), (t_world2cam, t_base2gripper),
        (("R_world2cam", "t_world2cam"), ("R_base2gripper", "t_base2gripper")))
    check_pose_count({"R_world2cam": len(RA), "t_world2cam": len(tA),
                      "R_base2gripper": len(RB), "t_base2gripper": len(tB)}, minimum=0)
    A, B = geo.make_transform(RA, tA), geo.make_transform(RB, tB)
    rotations = (R_base2gripper, R_world2cam)
    try:
        X, Z, _ = solve_robot_world(A, B, name)
    except DegenerateMotionError as exc:
        notes = _failure_notes(A, B, "cv2", rotations)
        if not notes:
            raise
        raise DegenerateMotionError("; ".join([str(exc)] + notes)) from exc
    for note in _answer_notes(A, B, Z, name, "cv2", rotations):
        warnings.warn(note, HandEyeWarning, stacklevel=2)
    return (_fill(R_base2world, np.ascontiguousarray(X[:3, :3])),
            _fill(t_base2world, np.ascontiguousarray(X[:3, 3:4])),
            _fill(R_gripper2cam, np.ascontiguousarray(Z[:3, :3])),
            _fill(t_gripper2cam, np.ascontiguousarray(Z[:3, 3:4])))


# ----------------------------------------------------------------------------- pythonic API

def pose_residuals(A, B, X, Z):
    """Per-pose residuals of eq. (1) as the camera's measurement error.

    The predicted world2cam ``A_hat_i = Z B_i X^-1`` against the measured ``A_i``:
    ``r_i = [log(R_hat_i R_Ai^T), t_hat_i - t_Ai]``, the camera-frame error of the target's
    orientation and of its origin (what maximum likelihood minimises, whitened).

    Parameters
    ----------
    A, B : ndarray, shape (n, 4, 4)
        world2cam and base2gripper.
    X, Z : ndarray, shape (4, 4)
        base2world and gripper2cam.

    Returns
    -------
    r : ndarray, shape (n, 6)
        ``[rotation vector (rad), translation (length)]`` per pose.
    t_hat : ndarray, shape (n, 3)
        The predicted translations ``t_hat_i``.
    """
    A_hat = Z @ B @ geo.se3_inverse(X)
    r_rot = geo.so3_log(A_hat[:, :3, :3] @ np.swapaxes(A[:, :3, :3], 1, 2))
    t_hat = A_hat[:, :3, 3]
    return np.concatenate([r_rot, t_hat - A[:, :3, 3]], axis=1), t_hat


def closed_form_covariance(A, B, X, Z, translation_weight=0.0):
    """First-order covariance (12, 12) of a closed form's ``[xi_X, xi_Z]`` (sandwich form).

    The closed forms are, to first order, two least-squares steps on two per-pose residuals:
    the rotation residual ``rho_i = log(R_Z R_Bi R_X^T R_Ai^T)`` of eq. (2) and the translation
    residual ``e_i = R_Z t_Bi + t_Z - R_Ai t_X - t_Ai`` of eq. (3).  Step 1 fits the rotations
    to ``sum |rho_i|^2`` (Shah's eq. 4 and Dornaika-Horaud's eq. 7 are chordal forms of it),
    or for Li to ``sum |rho_i|^2 + w^2 |e_i|^2 / 2`` over all twelve parameters (eq. 5, whose
    rotation rows weigh ``|R_A R_X - R_Z R_B|_F^2 = 2 |rho|^2`` to first order); step 2 fits the
    translations to ``sum |e_i|^2`` given the rotations (eq. 6).  Each step's estimate moves
    linearly with the residuals, ``delta theta = sum_i K_i delta r_i``, and the residuals with
    the camera's measurement error ``n_i = [w_i, v_i]`` (``A_i -> exp(hat(w_i)) A_i``, ``t_Ai
    + v_i``) as ``delta r_i = M_i n_i``, ``M_i = [[-I, 0], [hat(R_Ai t_X), -I]]``.  So
    ``cov = sum_i K_i M_i Sigma_n M_i^T K_i^T``, with one rotation and one translation level
    in ``Sigma_n``, estimated from :func:`pose_residuals` (their mean squares over ``3 (n - 2)``
    components: 12 parameters from ``6 n`` residuals); the robot's noise is absorbed into them.

    Parameters
    ----------
    A, B : ndarray, shape (n, 4, 4)
        world2cam and base2gripper.
    X, Z : ndarray, shape (4, 4)
        The closed form's answer.
    translation_weight : float, default 0.0
        ``w`` of step 1 in inverse length units (0: rotations from eq. 2 alone, Shah and
        Dornaika-Horaud; Li's row weight divided by its length unit).

    Returns
    -------
    ndarray, shape (12, 12)
        Of ``[xi_X, xi_Z]`` for ``X exp(xi_X)``, ``Z exp(xi_Z)``, ``xi = [omega (rad), v
        (length)]``.
    """
    n = len(A)
    RA, tA, RB, tB = A[:, :3, :3], A[:, :3, 3], B[:, :3, :3], B[:, :3, 3]
    RX, tX, RZ = X[:3, :3], X[:3, 3], Z[:3, :3]
    r, _ = pose_residuals(A, B, X, Z)
    dof = 3.0 * max(n - 2, 1)
    scale = translation_rms(tA, tB)
    var_w = max(float(np.einsum("na,na->", r[:, :3], r[:, :3])) / dof, _NOISE_FLOOR ** 2)
    var_v = max(float(np.einsum("na,na->", r[:, 3:], r[:, 3:])) / dof, (_NOISE_FLOOR * scale) ** 2)
    # Jacobians of [rho_i; e_i] in [omega_X, v_X, omega_Z, v_Z] (right perturbations).
    J = np.zeros((n, 6, 12))
    J[:, :3, 0:3] = -RZ @ RB
    J[:, :3, 6:9] = RZ
    J[:, 3:, 3:6] = -RA @ RX
    J[:, 3:, 6:9] = -RZ @ geo.hat(tB)
    J[:, 3:, 9:12] = RZ
    M = np.zeros((n, 6, 6))
    M[:, :3, :3] = -_I3
    M[:, 3:, 3:] = -_I3
    M[:, 3:, :3] = geo.hat(np.einsum("nab,b->na", RA, tX))
    rot, trans = np.r_[0:3, 6:9], np.r_[3:6, 9:12]
    # Step 1: the rotations' influence, K_R (n, 6, 6) on delta r_i.
    K = np.zeros((n, 12, 6))
    if translation_weight > 0:
        W = np.array([1.0] * 3 + [0.5 * translation_weight ** 2] * 3)
        H = np.einsum("nki,k,nkj->ij", J, W, J)
        K1 = -np.linalg.solve(H, np.swapaxes(J * W[None, :, None], 1, 2))   # (n, 12, 6)
        K_R = K1[:, rot, :]
    else:
        Jr = J[:, :3, :][:, :, rot]                                          # (n, 3, 6)
        H = np.einsum("nki,nkj->ij", Jr, Jr)
        K_R = np.zeros((n, 6, 6))
        K_R[:, :, :3] = -np.linalg.solve(H, np.swapaxes(Jr, 1, 2))
    # Step 2: translations given the rotations,
    # delta p_t = -H_t^-1 sum J_et^T (delta e + J_eR delta p_R).
    Jet = J[:, 3:, :][:, :, trans]                                           # (n, 3, 6)
    JeR = J[:, 3:, :][:, :, rot]
    Ht = np.einsum("nki,nkj->ij", Jet, Jet)
    G = -np.linalg.solve(Ht, np.einsum("nki,nkj->ij", Jet, JeR))           # (6, 6)
    K[:, rot, :] = K_R
    K[:, trans, :] = np.einsum("ij,njk->nik", G, K_R)
    K[:, trans, 3:] += -np.linalg.solve(Ht, np.swapaxes(Jet, 1, 2))
    KM = K @ M
    cov = np.einsum("nik,k,njk->ij", KM, np.array([var_w] * 3 + [var_v] * 3), KM)
    return 0.5 * (cov + cov.T)


@dataclass(eq=False)
class RobotWorldResult(ResidualSummary):
    """The calibrated X and Z of ``A_i X = Z B_i`` and how well the poses agree with them.

    Attributes
    ----------
    X : ndarray, shape (4, 4)
        base2world: the robot base in the target (world) frame; translation in the input's
        length unit.
    Z : ndarray, shape (4, 4)
        gripper2cam: the gripper in the camera frame.  ``inv(Z)`` is the hand-eye answer
        cam2gripper (:attr:`cam2gripper`).
    method : str
        Lower-case method name.
    n_poses : int
    rotation_residuals_deg : ndarray, shape (n_poses,)
        Per pose, the angle between the predicted world2cam ``Z B_i X^-1`` and the measured
        ``A_i`` (equal to the angle between ``A_i X`` and ``Z B_i``), degrees.
    translation_residuals : ndarray, shape (n_poses,)
        Per pose, ``|t(Z B_i X^-1) - t_Ai|``: how far the target's origin is from where X and Z
        predict it, in the camera frame, input length unit.
    covariance : ndarray, shape (12, 12)
        Of ``[xi_X, xi_Z]`` for the right perturbations ``X exp(xi_X)``, ``Z exp(xi_Z)``,
        ``xi = [omega (rad), v (length)]``: maximum likelihood's inverse Fisher information
        (mapped from the hand-eye frames, :func:`inverse_covariance`), or for a closed form its
        first-order (sandwich) covariance, :func:`closed_form_covariance`.
    diagnostics : list of str
        Plain-language warnings (poses that no X, Z fits and their probable cause, notes of the
        solver); empty when nothing looks wrong.
    extras : dict
        What the method reported beside X and Z.
    """

    X: np.ndarray
    Z: np.ndarray
    method: str
    n_poses: int
    rotation_residuals_deg: np.ndarray
    translation_residuals: np.ndarray
    covariance: np.ndarray
    diagnostics: list = field(default_factory=list)
    extras: dict = field(default_factory=dict)

    @property
    def scale(self) -> float | None:
        """The camera's length unit per the robot's, ``lambda`` (``estimate_scale=True``), else None."""
        return self.extras.get("scale")

    @property
    def scale_std(self) -> float | None:
        """The standard error of :attr:`scale`, else None."""
        return self.extras.get("scale_std")

    @property
    def cam2gripper(self) -> np.ndarray:
        """``inv(Z)`` (4, 4): what :func:`axxb_cv.calibrate_hand_eye` estimates from these poses."""
        return geo.se3_inverse(self.Z)

    @property
    def standard_deviations(self) -> np.ndarray:
        """Square roots of the covariance's diagonal (12,): ``[omega_X, v_X, omega_Z, v_Z]``."""
        return np.sqrt(np.diag(self.covariance))

    def __repr__(self) -> str:
        fmt = {"float_kind": lambda v: f"{v:.6g}"}
        return (f"RobotWorldResult(method={self.method!r}, n_poses={self.n_poses}, "
                f"t_X={np.array2string(self.X[:3, 3], formatter=fmt)}, "
                f"t_Z={np.array2string(self.Z[:3, 3], formatter=fmt)}, "
                f"rms_rotation_deg={self.rms_rotation_deg:.4g}, "
                f"rms_translation={self.rms_translation:.4g}, diagnostics={len(self.diagnostics)})")


def calibrate_robot_world_hand_eye(T_world2cam: ArrayLike, T_base2gripper: ArrayLike, *,
                                   method: str | int = "maximum_likelihood",
                                   **options: Any) -> RobotWorldResult:
    """Calibrate ``A_i X = Z B_i`` from absolute poses and report residuals and covariance.

    Parameters
    ----------
    T_world2cam : array_like, shape (n, 4, 4)
        ``A_i``: the target (world) in the camera frame, e.g. from ``cv2.solvePnP``.
    T_base2gripper : array_like, shape (n, 4, 4)
        ``B_i``: the robot base in the gripper frame (the inverse of the robot's gripper2base),
        same length unit.
    method : str or int, default "maximum_likelihood"
        ``"maximum_likelihood"`` (the default: X and Z jointly from the absolute poses, each
        pose's residual weighted by its given or estimated noise, the most accurate on the
        benchmark scenes, ``benchmarks/bench_robot_world.py``), or a closed form: ``"shah"``,
        ``"li"``, ``"dornaika_horaud"``; or their constants.
    **options
        The method's options (:func:`solve_robot_world`); e.g. ``pose_covariances=`` (n, 6, 6)
        or ``robot_rotation_noise=`` for maximum likelihood.  An unknown one raises.
        ``estimate_scale=True`` (maximum likelihood): the camera measures ``lambda`` times the
        robot's lengths (a monocular sensor); X and Z are then in the robot's unit, and
        :attr:`RobotWorldResult.scale` is ``lambda``.

    Returns
    -------
    RobotWorldResult
        Every diagnostic is also issued as a :class:`~axxb_cv.errors.HandEyeWarning`.

    Raises
    ------
    InvalidInputError
        Malformed poses (shapes, lengths, NaN, not rigid), an unknown method or option.
    DegenerateMotionError
        When the poses cannot determine X and Z: fewer than 3, pure translations, rotations
        about parallel axes.
    """
    name = robot_world_method_name(method)
    A = as_transform_batch(T_world2cam, "T_world2cam")
    B = as_transform_batch(T_base2gripper, "T_base2gripper")
    n = check_pose_count({"T_world2cam": len(A), "T_base2gripper": len(B)}, minimum=0)
    try:
        X, Z, extras = solve_robot_world(A, B, name, **options)
    except DegenerateMotionError as exc:
        notes = _failure_notes(A, B, "pythonic")
        if not notes:
            raise
        raise DegenerateMotionError("; ".join([str(exc)] + notes)) from exc
    if "scale" in extras:
        # The camera's lengths in the robot's unit, where X and Z are: residuals and checks
        # then see what the model fits.
        A = A.copy()
        A[:, :3, 3] /= extras["scale"]
    r, t_hat = pose_residuals(A, B, X, Z)
    if name == "maximum_likelihood":
        cov = extras["covariance_XZ"]
    else:
        # Li's translation rows weigh e_i by w / (its length unit) against the rotation rows.
        weight = (extras["translation_weight"] / translation_rms(A[:, :3, 3], B[:, :3, 3])
                  if name == "li" else 0.0)
        cov = closed_form_covariance(A, B, X, Z, weight)
    notes = _answer_notes(A, B, Z, name, "pythonic")
    notes += [line for line in extras.get("notes", ()) if line not in notes]
    result = RobotWorldResult(
        X=X, Z=Z, method=name, n_poses=n,
        rotation_residuals_deg=np.degrees(np.linalg.norm(r[:, :3], axis=1)),
        translation_residuals=np.linalg.norm(r[:, 3:], axis=1),
        covariance=cov, diagnostics=notes, extras=extras)
    for line in notes:
        warnings.warn(line, HandEyeWarning, stacklevel=2)
    return result
