"""Hand-eye calibration from motions that cannot determine all of X.

A SCARA robot, a palletising or a pick-and-place arm turns its tool about one axis only, and
a Cartesian gantry only translates.  The general solvers refuse such motions
(:class:`~axxb_cv.errors.DegenerateMotionError`), yet most of X is determined (Ulrich &
Steger 2016, "Hand-eye calibration of SCARA robots"):

- rotations about one axis ``a`` (gripper frame) and ``b = R_X^T a`` (camera frame): X's
  whole rotation and its translation perpendicular to ``a`` follow from the rotational and
  translational parts of the motions together; only the translation of X along ``a`` is
  undetermined, since ``(R_A - I) a = 0`` for every motion;
- pure translations: ``t_A = R_X t_B``, so X's rotation is determined (by two or more
  non-parallel translations) and its translation is not.

This module classifies motions (:func:`motion_class`), solves for the determined components
in closed form and fills the undetermined ones by a stated convention
(:func:`solve_restricted`), and refines the determined components by maximum likelihood with
their covariance: from the motions, treated as independent (:func:`restricted_maximum_likelihood`),
or, optimally, from the absolute poses, jointly with the other fixed transform
(:func:`calibrate_restricted`, whose errors reach the Cramer-Rao bound of the reduced problem,
:func:`restricted_cramer_rao_bound`, ``benchmarks/bench_restricted.py``).  Robot-world
calibration ``A_i X = Z B_i`` of such robots is the same problem
(:func:`calibrate_restricted_robot_world`).

Conventions (the README's)
--------------------------
Motions ``A_k`` (robot side) and ``B_k`` (camera side), ``(m, 4, 4)``, satisfy
``A_k X = X B_k``: ``R_A R_X = R_X R_B`` and ``(R_A - I) t_X = R_X t_B - t_A``.  Eye-in-hand,
``A_ij = inv(G_j) G_i`` from gripper2base poses, ``B_ij = C_j inv(C_i)`` from target2cam poses,
and X is cam2gripper.  Eye-to-hand, the same equations hold with base2gripper poses in place
of gripper2base (:func:`axxb_cv.calibrate_hand_eye` inverts them itself); X is then cam2base
and the robot's axis, and the undetermined direction, are in the base frame.

Perturbations of X are right-multiplicative, ``X exp(xi)`` with the twist
``xi = [omega, v]`` (rotation first): ``omega`` a rotation vector in radians in the camera
frame, ``v`` in the input's length unit, ``t_X -> t_X + R_X v`` to first order.  The
undetermined directions (``null_directions``) are unit twists of this form: ``[0, R_X^T a]``
for one axis, ``[0, e_1]``, ``[0, e_2]``, ``[0, e_3]`` for pure translations.

Lengths keep the unit of the input translations; they are divided internally by the RMS
translation of the motions, so that every threshold below is unit-free.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import geometry as geo
from .errors import DegenerateMotionError, InvalidInputError

__all__ = [
    "MotionClass",
    "RestrictedSolution",
    "RestrictedEstimate",
    "motion_class",
    "solve_restricted",
    "restricted_maximum_likelihood",
    "RestrictedCalibration",
    "calibrate_restricted",
    "restricted_cramer_rao_bound",
    "RestrictedRobotWorld",
    "calibrate_restricted_robot_world",
]

_KINDS = ("general", "single_axis", "translation_only")
_SETUPS = ("eye_in_hand", "eye_to_hand")
_I3 = np.eye(3)

# Noise-relative thresholds.  The rotation angle of a motion is the same on both sides for
# exact data (A = X B X^-1), and so is the length of a pure translation; the RMS of the
# differences, theta_A - theta_B and |t_A| - |t_B|, is the noise level of one component of
# the camera's rotation (rad) and translation (normalised unit).  A quantity counts as
# "present" only above _NOISE_FACTOR times what noise of that level gives it.
# At 1 mrad camera noise the pure translations of a gantry show camera rotations of about
# 2.4 mrad (two poses, three components: sqrt(6) mrad) and at most about 2 times that over
# tens of motions, where the angle differences have an RMS near 2.4 mrad: the threshold,
# 5 times that, is 12 mrad (0.7 deg).
_NOISE_FACTOR = 5.0
# Differences above these are not noise but disagreement (rotations that do not correspond,
# a wrong setup): the noise-derived thresholds are capped here, so that such data are not
# declared pure translations or single-axis.
_MAX_NOISE_ANGLE = math.radians(2.0)
_MAX_NOISE_SPREAD = math.radians(5.0)
# phi (the rotation of X about the axis) counts as undetermined when the camera's
# translations across the axis are explained, to this relative level (rounding, not noise),
# by the rotations alone: a robot that rotates about one fixed line without translating.
_PHI_DEGENERATE = 1e-10
# Residual levels never go below these (rad, normalised length): noise-free data.
_NOISE_FLOOR = 1e-13
# A direction has a component along a null direction when its projection exceeds this.
_NULL_TOL = 1e-9


# ----------------------------------------------------------------------------------
# result types
# ----------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class MotionClass:
    """What the motions can determine of X.

    Attributes
    ----------
    kind : {"general", "single_axis", "translation_only"}
        ``"single_axis"``: every rotating motion turns about one axis (within
        ``axis_threshold_deg``); ``"translation_only"``: no motion rotates by more than
        ``rotation_threshold_deg``; ``"general"`` otherwise (the general solvers apply).
    a : ndarray, shape (3,), or None
        ``single_axis`` only: the unit rotation axis of the robot-side motions A, in the
        gripper frame (the base frame for eye-to-hand), signed so that its largest component
        is positive.
    b : ndarray, shape (3,), or None
        ``single_axis`` only: the unit rotation axis of the camera motions B, in the camera
        frame, signed so that the motions turn the same way about ``a`` and ``b``
        (``a = R_X b``).
    axis_spread_deg : float
        RMS angle (deg) by which the rotation axes of the rotating motions leave their
        dominant axis, the larger of the two sides: ``sqrt(l2 / l1)`` of the eigenvalues
        ``l1 >= l2`` of ``sum sin^2(theta/2) n n^T``.  NaN when no motion rotates.
    max_rotation_deg : float
        The largest rotation angle of any motion, either side (deg).
    translation_spread_deg : float
        ``translation_only``: RMS angle (deg) by which the translations leave their dominant
        direction, the smaller of the two sides (as ``axis_spread_deg``, of
        ``sum t t^T``); below ``translation_threshold_deg`` the rotation of X about that
        direction is undetermined.  NaN for the other kinds.
    n_motions, n_rotating : int
        Number of motions, and of those that rotate by more than ``rotation_threshold_deg``.
    angle_noise_deg : float
        RMS of ``theta_A - theta_B`` over the motions (deg): the noise-like level of the
        rotation angles (0 for exact data).
    rotation_threshold_deg, axis_threshold_deg, translation_threshold_deg : float
        The thresholds used: the given tolerances, raised to noise-like levels (Notes of
        :func:`motion_class`).
    """

    kind: str
    a: np.ndarray | None
    b: np.ndarray | None
    axis_spread_deg: float
    max_rotation_deg: float
    translation_spread_deg: float
    n_motions: int
    n_rotating: int
    angle_noise_deg: float
    rotation_threshold_deg: float
    axis_threshold_deg: float
    translation_threshold_deg: float


@dataclass(frozen=True, eq=False)
class RestrictedSolution:
    """X with its determined components solved and its undetermined ones filled by convention.

    Attributes
    ----------
    X : ndarray, shape (4, 4)
        cam2gripper (eye-in-hand) or cam2base (eye-to-hand), in the input's length unit.
    kind : {"single_axis", "translation_only"}
    undetermined : list of str
        The components the motions cannot determine, in plain language (e.g. "translation
        along the gripper's z axis (the robot's rotation axis), (0.00, 0.00, 1.00) in the
        gripper frame").
    null_directions : ndarray, shape (k, 6)
        Orthonormal unit twists ``[omega, v]`` of the right perturbation ``X exp(xi)`` that
        leave every motion equation unchanged: ``[0, R_X^T a]`` (k = 1) for one axis ``a``,
        ``[0, e_i]`` (k = 3) for pure translations.  Unitless directions; ``v`` is in the
        camera frame.
    convention : str
        How the undetermined components were filled.
    """

    X: np.ndarray
    kind: str
    undetermined: list
    null_directions: np.ndarray
    convention: str


@dataclass(frozen=True, eq=False)
class RestrictedEstimate:
    """The maximum-likelihood refinement of a :class:`RestrictedSolution`.

    Attributes
    ----------
    X : ndarray, shape (4, 4)
        The refined X; its undetermined components are those of the solution it started from.
    covariance : ndarray, shape (6, 6)
        Covariance of the right perturbation ``xi = [omega (rad), v (length unit)]``, as the
        limit under a vanishing prior on the undetermined directions: ``S + P * inf`` with
        ``S = basis @ subspace_covariance @ basis.T`` and ``P`` the projector onto the null
        directions.  An entry is ``+inf`` or ``-inf`` (the sign of ``P``'s entry) wherever
        ``P`` is non-zero, so every coordinate of ``xi`` with a component along a null
        direction has an infinite variance; the other entries are finite.  For one axis,
        ``P = [0, b] [0, b]^T`` touches the three ``v`` coordinates (unless ``b`` is a
        coordinate axis): the determined translation across the axis is then in
        ``subspace_covariance``, not in this matrix.
    information : ndarray, shape (6, 6)
        The Fisher information of ``xi`` on the determined subspace (finite, symmetric
        positive semi-definite, exactly zero along the null directions).
    basis : ndarray, shape (6, d)
        Orthonormal basis of the determined subspace, the complement of ``null_directions``
        (``d = 5`` for one axis, 3 for pure translations): the first three columns are the
        rotations ``[e_i, 0]``, the others unit translations ``[0, w]`` (camera frame) across
        the null directions.
    subspace_covariance : ndarray, shape (d, d)
        Covariance of ``p = basis.T @ xi``, the inverse Fisher information of the determined
        components with the undetermined ones held at their stated values: rows and columns
        ``omega`` (rad), then the translations across (length unit).
    null_directions : ndarray, shape (k, 6)
        The undetermined unit twists at the refined X.
    noise : tuple of float
        ``(rotation_noise (rad), translation_noise (length unit))`` used for whitening: as
        given, or estimated from the residuals.
    n_iterations : int
        Gauss-Newton iterations taken (all variance-component rounds together).
    """

    X: np.ndarray
    covariance: np.ndarray
    information: np.ndarray
    basis: np.ndarray
    subspace_covariance: np.ndarray
    null_directions: np.ndarray
    noise: tuple
    n_iterations: int

    def variance(self, direction) -> float:
        """Variance of ``direction @ xi``: finite on the determined subspace, else ``inf``.

        Parameters
        ----------
        direction : array_like, shape (6,)
            Coefficients of ``[omega (rad), v (length unit)]``.

        Returns
        -------
        float
            ``u^T S u`` when ``u`` has no component along a null direction (relative size
            1e-9), ``inf`` otherwise.
        """
        u = np.asarray(direction, dtype=float).reshape(6)
        along = self.null_directions @ u
        if np.linalg.norm(along) > _NULL_TOL * max(np.linalg.norm(u), 1e-300):
            return math.inf
        p = self.basis.T @ u
        return float(p @ self.subspace_covariance @ p)


# ----------------------------------------------------------------------------------
# input and small kernels
# ----------------------------------------------------------------------------------
def _motions(A, B):
    """``(R_A, t_A, R_B, t_B, length_scale)`` with the translations divided by the scale."""
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    for name, T in (("A", A), ("B", B)):
        if T.ndim != 3 or T.shape[1:] != (4, 4):
            raise InvalidInputError(f"Expected `{name}` to have shape (m, 4, 4), got {T.shape}.")
        if not np.all(np.isfinite(T)):
            bad = int(np.flatnonzero(~np.all(np.isfinite(T), axis=(1, 2)))[0])
            raise InvalidInputError(f"`{name}[{bad}]` is not finite")
        err = geo.orthonormality_error(T[:, :3, :3])
        det = np.linalg.det(T[:, :3, :3])
        bad = np.flatnonzero((err > 1e-6) | (det < 0))
        if len(bad):
            raise InvalidInputError(
                f"`{name}[{int(bad[0])}]` has no rotation block (orthonormality error "
                f"{err[bad[0]]:.2g}, det {det[bad[0]]:.3g})")
    if len(A) != len(B):
        raise InvalidInputError(f"A and B must hold the same number of motions, got {len(A)} "
                                f"and {len(B)}")
    if len(A) == 0:
        raise DegenerateMotionError("no motions: X cannot be determined")
    tA, tB = A[:, :3, 3], B[:, :3, 3]
    scale = float(np.sqrt(0.5 * np.mean(np.sum(tA * tA, axis=1) + np.sum(tB * tB, axis=1))))
    if not (scale > 0 and np.isfinite(scale)):
        scale = 1.0
    return A[:, :3, :3], tA / scale, B[:, :3, :3], tB / scale, scale


def _check_setup(setup):
    if setup not in _SETUPS:
        raise InvalidInputError(f"setup={setup!r}; expected one of {_SETUPS}")
    return "gripper" if setup == "eye_in_hand" else "base"


def _spread(S):
    """``(sqrt(l2 / l1), dominant unit eigenvector)`` of symmetric PSD matrices ``(..., 3, 3)``."""
    w, V = np.linalg.eigh(S)
    l1 = w[..., 2]
    ratio = np.where(l1 > 0, np.maximum(w[..., 1], 0.0) / np.where(l1 > 0, l1, 1.0), np.nan)
    return np.sqrt(ratio), V[..., :, 2]


def _canonical_sign(v):
    """``v`` signed so that its largest-magnitude component is positive."""
    return v if v[np.argmax(np.abs(v))] >= 0 else -v


def _rotation_about(axis, phi):
    """``Rot(axis, phi) = cos(phi) (I - a a^T) + sin(phi) [a]x + a a^T`` (3, 3)."""
    aa = np.outer(axis, axis)
    return math.cos(phi) * (_I3 - aa) + math.sin(phi) * geo.hat(axis) + aa


def _aligning_rotation(b, a):
    """A rotation ``R0`` with ``R0 b = a`` (unit vectors), the smallest one."""
    c = float(a @ b)
    if c > -1.0 + 1e-12:
        W = geo.hat(np.cross(b, a))
        return _I3 + W + (W @ W) / (1.0 + c)
    # a = -b: a half turn about any axis perpendicular to b
    n = np.cross(b, _I3[np.argmin(np.abs(b))])
    n /= np.linalg.norm(n)
    return 2.0 * np.outer(n, n) - _I3


def _plane_basis(a):
    """``Q`` (3, 2): orthonormal columns spanning the plane perpendicular to ``a``."""
    e1 = np.cross(a, _I3[np.argmin(np.abs(a))])
    e1 /= np.linalg.norm(e1)
    return np.stack([e1, np.cross(a, e1)], axis=1)


# ----------------------------------------------------------------------------------
# classification
# ----------------------------------------------------------------------------------
def motion_class(A, B, *, axis_tol_deg: float = 1.0, rotation_tol_deg: float = 0.05) -> MotionClass:
    """Classify motions by what they can determine of X.

    Parameters
    ----------
    A, B : array_like, shape (m, 4, 4)
        Corresponding robot-side and camera motions, ``A_k X = X B_k`` (module notes).
    axis_tol_deg : float, default 1.0
        Rotation axes within this RMS spread (deg) count as one axis; translations within it
        count as one direction (``translation_spread_deg``).
    rotation_tol_deg : float, default 0.05
        Motions that rotate by less (deg, either side) count as pure translations: about 1
        mrad, above the repeatability of a robot's joints.

    Returns
    -------
    MotionClass

    Notes
    -----
    The thresholds are the tolerances raised to noise-like levels measured in the data, so
    that camera noise does not masquerade as rotation or as axis spread:

    - angles: ``s = RMS(theta_A - theta_B)`` (rad) is about the camera's rotation noise per
      component; a motion rotates if its larger angle exceeds
      ``max(rotation_tol, min(5 s, 2 deg))``;
    - axes: noise of ``s`` per component tilts the vector ``sin(theta/2) n`` by about ``s / 2``
      across the axis, so the expected spread from noise is
      ``s / (2 RMS(sin(theta_k/2)))`` over the rotating motions; the axes are one if their
      spread is below ``max(axis_tol, min(5 times that, 5 deg))``;
    - translation directions (pure translations): as the axes, with
      ``RMS(|t_A| - |t_B|) / RMS(|t|)``.

    The caps (2 deg, 5 deg) keep data whose two sides disagree (rotations that do not
    correspond, a wrong setup) from being declared pure translations or single-axis.  Small
    rotations weigh little in the axis scatter (``sin^2(theta/2)``), and motions below the
    angle threshold are left out of it.
    """
    for name, value in (("axis_tol_deg", axis_tol_deg), ("rotation_tol_deg", rotation_tol_deg)):
        if not (np.isfinite(value) and value > 0):
            raise InvalidInputError(f"{name} must be a positive number, got {value!r}")
    RA, tA, RB, tB, _ = _motions(A, B)
    m = len(RA)
    R = np.concatenate([RA, RB])
    theta = geo.rotation_angle(R).reshape(2, m)                     # rad, [A; B]
    angle_noise = float(np.sqrt(np.mean((theta[0] - theta[1]) ** 2)))
    rot_thr = max(math.radians(rotation_tol_deg), min(_NOISE_FACTOR * angle_noise, _MAX_NOISE_ANGLE))
    biggest = theta.max(axis=0)
    rotating = biggest > rot_thr
    n_rot = int(np.count_nonzero(rotating))
    common = dict(max_rotation_deg=math.degrees(float(biggest.max())), n_motions=m, n_rotating=n_rot,
                  angle_noise_deg=math.degrees(angle_noise),
                  rotation_threshold_deg=math.degrees(rot_thr))

    if n_rot == 0:
        spread, trans_thr = _translation_spread(tA, tB, axis_tol_deg)
        return MotionClass(kind="translation_only", a=None, b=None, axis_spread_deg=math.nan,
                           translation_spread_deg=math.degrees(spread), axis_threshold_deg=math.nan,
                           translation_threshold_deg=math.degrees(trans_thr), **common)

    # quaternion vector parts sin(theta/2) n of the rotating motions, both sides
    q = geo.quat_from_matrix(R).reshape(2, m, 4)[:, rotating, 1:]
    S = np.einsum("smi,smj->sij", q, q)
    spreads, axes = _spread(S)
    spread = float(np.max(spreads))
    half = np.sin(0.5 * theta[:, rotating])
    noise_spread = angle_noise / (2.0 * float(np.sqrt(np.mean(half * half))))
    axis_thr = max(math.radians(axis_tol_deg), min(_NOISE_FACTOR * noise_spread, _MAX_NOISE_SPREAD))
    if not spread < axis_thr:
        return MotionClass(kind="general", a=None, b=None, axis_spread_deg=math.degrees(spread),
                           translation_spread_deg=math.nan, axis_threshold_deg=math.degrees(axis_thr),
                           translation_threshold_deg=math.nan, **common)
    a = _canonical_sign(axes[0])
    b = axes[1]
    # Signed turns about a and b: the skew parts sin(theta) n of both sides (these vanish at
    # half turns, whose axis sign is arbitrary in the logarithm).
    skew_A = 0.5 * geo.vee(RA - np.swapaxes(RA, 1, 2))
    skew_B = 0.5 * geo.vee(RB - np.swapaxes(RB, 1, 2))
    if float(np.sum((skew_A @ a) * (skew_B @ b))) < 0:
        b = -b
    return MotionClass(kind="single_axis", a=a, b=b, axis_spread_deg=math.degrees(spread),
                       translation_spread_deg=math.nan, axis_threshold_deg=math.degrees(axis_thr),
                       translation_threshold_deg=math.nan, **common)


def _translation_spread(tA, tB, tol_deg):
    """``(spread, threshold)`` (rad) of the translation directions of pure translations.

    The spread is the smaller of the two sides' ``sqrt(l2 / l1)`` of ``sum t t^T`` (the
    direction with less spread decides whether the rotation about it is determined); the
    threshold is ``tol_deg`` raised to 5 times the spread that the length differences
    ``|t_A| - |t_B|`` (noise) would give, capped at 5 deg.
    """
    S = np.stack([tA.T @ tA, tB.T @ tB])
    spreads, _ = _spread(S)
    spread = float(np.min(np.nan_to_num(spreads, nan=0.0)))
    la, lb = np.linalg.norm(tA, axis=1), np.linalg.norm(tB, axis=1)
    rms = float(np.sqrt(np.mean(0.5 * (la * la + lb * lb))))
    noise = float(np.sqrt(np.mean((la - lb) ** 2))) / rms if rms > 0 else 0.0
    return spread, max(math.radians(tol_deg), min(_NOISE_FACTOR * noise, _MAX_NOISE_SPREAD))


# ----------------------------------------------------------------------------------
# closed forms
# ----------------------------------------------------------------------------------
def solve_restricted(A, B, motion_class: MotionClass, *, X_prior=None,
                     setup: str = "eye_in_hand") -> RestrictedSolution:
    """Solve the determined components of X in closed form; fill the others by convention.

    Parameters
    ----------
    A, B : array_like, shape (m, 4, 4)
        Corresponding robot-side and camera motions, ``A_k X = X B_k`` (module notes).
    motion_class : MotionClass
        Of these motions (:func:`motion_class`); its axes ``a``, ``b`` are used as given.
    X_prior : array_like, shape (4, 4), optional
        A transform whose translation fills the undetermined translation (a CAD value, a
        measurement): its component along the axis (single axis) or all of it (pure
        translations), in the gripper frame (the base frame for eye-to-hand), X's frame.  Its
        rotation is not used: the motions determine X's rotation.
    setup : {"eye_in_hand", "eye_to_hand"}, default "eye_in_hand"
        Only names the robot-side frame in ``undetermined`` and ``convention`` (gripper or
        base).

    Returns
    -------
    RestrictedSolution

    Raises
    ------
    InvalidInputError
        For ``kind == "general"`` (the motions determine all of X: use the general solvers,
        :func:`axxb_cv.calibrate_hand_eye` or :func:`axxb_cv.solve_axxb`), malformed motions
        or ``X_prior``.
    DegenerateMotionError
        When even the restricted components are undetermined: pure translations along one
        direction only (the rotation of X about it); a single-axis robot that rotates about
        one fixed line without translating across it (the rotation of X about the axis).

    Notes
    -----
    Single axis.  ``R_X = Rot(a, phi) R0`` with ``R0 b = a`` (the smallest such rotation),
    so the rotation equations hold for every ``phi``.  With ``u_k = R0 t_Bk`` and
    ``Rot(a, phi) = c (I - a a^T) + s [a]x + a a^T``, the translation equations
    ``(R_A - I) t_X + t_A - R_X t_B = 0`` are linear in ``(t_X, c, s)``:
    ``(R_A - I) t_X - c (I - a a^T) u - s (a x u) = a (a . u) - t_A``.  ``t_X = Q tau + alpha a``
    with ``Q`` a basis of the plane across ``a`` and ``alpha`` fixed by the convention (the
    columns ``(R_A - I) a`` vanish); ``tau`` is eliminated in closed form (least squares), which
    leaves ``|F q - g|^2`` over the unit vector ``q = (c, s)``, a trigonometric polynomial in
    ``phi`` whose stationary points are the roots of a quartic (the eigenvalues of its 4x4
    companion matrix).  Motions without rotation (pairs with the same angle) enter the same
    system with ``R_A = I``.  Both signs of ``b`` are solved and the one whose motions fit
    better kept (only half turns leave the sign to the translations).  Exact on noise-free
    data; unweighted least squares otherwise (refine with
    :func:`restricted_maximum_likelihood`).

    Pure translations.  ``R_X`` minimises ``sum |t_A - R_X t_B|^2`` (orthogonal Procrustes:
    the SVD of ``sum t_A t_B^T``, with the sign that makes it a proper rotation); the
    rotation equations hold trivially (``R_A = R_B = I``).
    """
    frame = _check_setup(setup)
    if not isinstance(motion_class, MotionClass) or motion_class.kind not in _KINDS:
        raise InvalidInputError(f"motion_class must be a MotionClass, got {motion_class!r}")
    if motion_class.kind == "general":
        raise InvalidInputError(
            "the motions determine all of X (their rotation axes are not parallel): use the "
            "general solvers (calibrate_hand_eye, solve_axxb); solve_restricted is for "
            "single-axis and translation-only motions")
    RA, tA, RB, tB, scale = _motions(A, B)
    t_prior = None
    if X_prior is not None:
        Xp = np.asarray(X_prior, dtype=float)
        if Xp.shape != (4, 4) or not np.all(np.isfinite(Xp)):
            raise InvalidInputError(f"X_prior must be a finite (4, 4) transform, got shape {Xp.shape}")
        t_prior = Xp[:3, 3] / scale
    if motion_class.kind == "translation_only":
        return _solve_translation_only(RA, tA, RB, tB, scale, t_prior, frame, motion_class)
    return _solve_single_axis(RA, tA, RB, tB, scale, t_prior, frame, motion_class)


def _solve_translation_only(RA, tA, RB, tB, scale, t_prior, frame, mc):
    spread, threshold = _translation_spread(tA, tB, 1.0)
    if np.isfinite(mc.translation_threshold_deg):
        threshold = math.radians(mc.translation_threshold_deg)
    if not np.any(np.linalg.norm(tA, axis=1) > 0):
        raise DegenerateMotionError(
            "the robot does not move (every motion is the identity): X cannot be determined; "
            "translate the robot along at least two directions")
    if not spread >= threshold:
        raise DegenerateMotionError(
            f"the robot only translates, and along one direction only (translation spread "
            f"{math.degrees(spread):.2g} deg, below {math.degrees(threshold):.2g} deg): the rotation "
            "of X about that direction and all of X's translation are undetermined; translate "
            "along at least two directions, 30 deg or more apart")
    U, _, Vt = np.linalg.svd(tA.T @ tB)
    d = 1.0 if np.linalg.det(U @ Vt) > 0 else -1.0
    R_X = U @ np.diag([1.0, 1.0, d]) @ Vt
    if t_prior is None:
        t_X = np.zeros(3)
        convention = (f"t_X = 0: the camera's origin is put at the {frame}'s origin (the motions say "
                      "nothing about X's translation)")
    else:
        t_X = t_prior.copy()
        coords = ", ".join(f"{round(x * scale, 6) + 0.0:g}" for x in t_X)
        convention = f"t_X taken from X_prior: ({coords}) in the {frame} frame"
    null = np.concatenate([np.zeros((3, 3)), _I3], axis=1)
    return RestrictedSolution(X=geo.make_transform(R_X, t_X * scale), kind="translation_only",
                              undetermined=["translation of X (the robot only translates)"],
                              null_directions=null, convention=convention)


def _solve_single_axis(RA, tA, RB, tB, scale, t_prior, frame, mc):
    a = np.asarray(mc.a, dtype=float).reshape(3)
    b = np.asarray(mc.b, dtype=float).reshape(3)
    a = a / np.linalg.norm(a)
    b = b / np.linalg.norm(b)
    alpha = 0.0 if t_prior is None else float(a @ t_prior)
    best = None
    for sign in (1.0, -1.0):
        candidate = _single_axis_candidate(RA, tA, RB, tB, a, sign * b, alpha)
        if best is None or candidate[2] < best[2]:
            best = candidate
    R_X, t_X, _ = best
    words = _axis_words(a, frame)
    if t_prior is None:
        convention = (f"zero translation along the rotation axis (a . t_X = 0): the camera's origin "
                      f"is put in the plane through the {frame}'s origin perpendicular to the axis")
    else:
        convention = (f"translation along the rotation axis taken from X_prior (a . t_X = "
                      f"{alpha * scale:.6g})")
    null = np.concatenate([np.zeros(3), R_X.T @ a])[None, :]
    return RestrictedSolution(X=geo.make_transform(R_X, t_X * scale), kind="single_axis",
                              undetermined=[words], null_directions=null, convention=convention)


def _axis_words(a, frame):
    """"translation along the gripper's z axis (the robot's rotation axis), (0.00, 0.00, 1.00) in ..."""
    k = int(np.argmax(np.abs(a)))
    coords = ", ".join(f"{round(float(x), 2) + 0.0:.2f}" for x in a)
    if abs(a[k]) >= math.cos(math.radians(1.0)):
        name = f"the {frame}'s {'-' if a[k] < 0 else ''}{'xyz'[k]} axis (the robot's rotation axis)"
    else:
        name = "the robot's rotation axis"
    return f"translation along {name}, ({coords}) in the {frame} frame"


def _single_axis_candidate(RA, tA, RB, tB, a, b, alpha):
    """``(R_X, t_X, cost)`` of the single-axis closed form for one sign of ``b``."""
    m = len(RA)
    R0 = _aligning_rotation(b, a)
    Q = _plane_basis(a)
    u = tB @ R0.T                                                    # R0 t_B, (m, 3)
    au = u @ a
    D = RA - _I3                                                     # R_A - I, (m, 3, 3)
    M_tau = (D @ Q).reshape(3 * m, 2)
    M_cs = np.stack([-(u - au[:, None] * a), -np.cross(a, u)], axis=-1).reshape(3 * m, 2)
    rhs = (au[:, None] * a - tA - alpha * (D @ a)).reshape(3 * m)
    sv = np.linalg.svd(M_tau, compute_uv=False)
    if not sv[-1] > 1e-12 * max(sv[0], 1.0) or sv[0] == 0:
        raise DegenerateMotionError(
            "no motion rotates enough to determine X's translation across the rotation axis")
    coef = np.linalg.lstsq(M_tau, np.column_stack([M_cs, rhs]), rcond=None)[0]   # (2, 3)
    F = M_cs - M_tau @ coef[:, :2]
    g = rhs - M_tau @ coef[:, 2]
    lam = np.linalg.eigvalsh(F.T @ F)
    if not lam[0] > _PHI_DEGENERATE ** 2 * max(float(np.sum(M_cs * M_cs)), 1e-300):
        raise DegenerateMotionError(
            "the robot rotates about one fixed line without translating across it: the camera's "
            "translations follow from the rotations alone, so the rotation of X about the axis "
            "(and its translation across it) are undetermined; add motions that translate the "
            "gripper across the axis")
    phi = _minimum_on_circle(F, g)
    q = np.array([math.cos(phi), math.sin(phi)])
    tau = coef[:, 2] - coef[:, :2] @ q
    R_X = _rotation_about(a, phi) @ R0
    t_X = Q @ tau + alpha * a
    # Fit of both equations (normalised units), to choose the sign of b.
    rot = geo.so3_log(np.swapaxes(R_X, -1, -2) @ np.swapaxes(RA, 1, 2) @ R_X @ RB)
    trans = np.einsum("mij,j->mi", D, t_X) + tA - tB @ R_X.T
    return R_X, t_X, float(np.sum(rot * rot) + np.sum(trans * trans))


def _minimum_on_circle(F, g):
    """Global minimiser ``phi`` of ``|F q - g|^2``, ``q = (cos phi, sin phi)``.

    With ``H = F^T F``, ``h = F^T g`` and ``D = H11 - H22`` the derivative is
    ``f'(phi) = -D sin 2phi + 2 H12 cos 2phi + 2 h1 sin phi - 2 h2 cos phi``, which times
    ``z^2`` is a quartic in ``z = exp(i phi)``.  The angles of its roots, the direction of
    ``h`` and the eigenvectors of ``H`` are the candidates; the one with the smallest residual
    (evaluated as ``|F q - g|``, which resolves ``phi`` to rounding where the expanded
    quadratic form would resolve it only to ``sqrt(eps)``) is polished by Newton steps on
    ``f'``.
    """
    # |F q - g| = |R (q, -1)| for the triangular factor R of [F, g]: every evaluation below is
    # then on 3 rows, whatever the number of motions, and as accurate.
    R = np.linalg.qr(np.column_stack([F, g]), mode="r")
    F, g = R[:, :2], R[:, 2]
    H = F.T @ F
    h1, h2 = F.T @ g
    D = H[0, 0] - H[1, 1]
    H12 = H[0, 1]
    coeffs = np.array([0.5j * D + H12, -1j * h1 - h2, 0.0, 1j * h1 - h2, -0.5j * D + H12])
    candidates = [math.atan2(h2, h1)]
    nz = np.flatnonzero(np.abs(coeffs) > 0)
    if len(nz) and nz[-1] > nz[0]:
        roots = np.roots(coeffs[nz[0]:])
        candidates += [float(np.angle(z)) for z in roots if np.isfinite(z) and abs(z) > 0]
    _, V = np.linalg.eigh(H)
    for k in range(2):
        base = math.atan2(V[1, k], V[0, k])
        candidates += [base, base + math.pi]

    def misfit(p):
        r = F @ np.array([math.cos(p), math.sin(p)]) - g
        return float(r @ r)

    def slope(p):
        d1 = (-D * math.sin(2 * p) + 2 * H12 * math.cos(2 * p) + 2 * h1 * math.sin(p)
              - 2 * h2 * math.cos(p))
        d2 = (-2 * D * math.cos(2 * p) - 4 * H12 * math.sin(2 * p) + 2 * h1 * math.cos(p)
              + 2 * h2 * math.sin(p))
        return d1, d2

    phi = min(candidates, key=misfit)
    d1, d2 = slope(phi)
    for _ in range(6):
        if not d2 > 0:
            break
        step = phi - d1 / d2
        n1, n2 = slope(step)
        if not abs(n1) < abs(d1):
            break
        phi, d1, d2 = step, n1, n2
    return phi


# ----------------------------------------------------------------------------------
# maximum likelihood on the determined subspace
# ----------------------------------------------------------------------------------
def _residuals(RA, tA, RB, tB, R_X, t_X):
    """Rotation ``(m, 3)`` and translation ``(m, 3)`` residuals of the motions."""
    E = np.swapaxes(R_X, -1, -2) @ np.swapaxes(RA, 1, 2) @ R_X @ RB
    r_w = geo.so3_log(E)
    r_t = np.einsum("mij,j->mi", RA - _I3, t_X) + tA - tB @ R_X.T
    return r_w, r_t


def _jacobians(RA, RB, tB, R_X, r_w):
    """Jacobians ``(m, 3, 6)`` of the rotation and translation residuals w.r.t. ``xi``."""
    m = len(RA)
    J_w = np.zeros((m, 3, 6))
    J_w[:, :, :3] = (geo.so3_right_jacobian_inverse(r_w) @ np.swapaxes(RB, 1, 2)
                     - geo.so3_right_jacobian_inverse(-r_w))
    J_t = np.empty((m, 3, 6))
    J_t[:, :, :3] = R_X @ geo.hat(tB)
    J_t[:, :, 3:] = (RA - _I3) @ R_X
    return J_w, J_t


def restricted_maximum_likelihood(A, B, solution: RestrictedSolution, *, rotation_noise=None,
                                  translation_noise=None,
                                  max_iterations: int = 50) -> RestrictedEstimate:
    """Refine the determined components of X by maximum likelihood, with their covariance.

    Parameters
    ----------
    A, B : array_like, shape (m, 4, 4)
        The motions the solution was computed from.
    solution : RestrictedSolution
        The start (:func:`solve_restricted`); its undetermined components are kept.
    rotation_noise : float, optional
        Standard deviation (rad) of each component of a camera motion's rotation noise
        ``eta_w`` (Notes); default estimated from the residuals.  A motion between two camera
        poses with independent errors of ``s`` per component has about ``sqrt(2) s``.
    translation_noise : float, optional
        Standard deviation (input length unit) of each component of a camera motion's
        translation noise ``eta_v``; default estimated from the residuals.  From camera poses
        with ``s`` per component, about ``sqrt(2) s``, plus the rotation noise times the
        target's distance.
    max_iterations : int, default 50
        Gauss-Newton iterations per round of noise estimation.

    Returns
    -------
    RestrictedEstimate

    Notes
    -----
    Model: independent motions, the robot's exact, each camera motion measured as
    ``B_k exp(eta_k)`` with ``eta_k ~ N(0, diag(s_w^2 I, s_t^2 I))``.  To first order the
    residuals ``r_w = log(R_X^T R_A^T R_X R_B)`` (camera frame) and
    ``r_t = (R_A - I) t_X + t_A - R_X t_B`` (robot-side frame) then have the isotropic noise
    ``s_w`` and ``s_t`` (``-R_X R_B eta_v``): the estimate minimises
    ``sum |r_w|^2 / s_w^2 + |r_t|^2 / s_t^2`` over ``X exp(xi)``, ``xi = basis @ p``,
    the complement of the null directions (re-formed at each Gauss-Newton step, and the
    translation along them reset at the end, so the undetermined components stay as the
    solution stated them).

    Unknown levels are estimated with the fit by variance components (Foerstner): each
    level is its block's sum of squared residuals divided by its redundancy,
    ``3 m - trace(N^-1 N_block)``, alternated with the fit until they settle.

    Motions that share poses (all pairs ``i < j``, or consecutive pairs, of one recording)
    have correlated errors, which this model ignores: its covariance is then too small
    (increasingly with more poses on all pairs: about 8 times in variance at 15 poses, 16 at
    30, ``benchmarks/bench_restricted.py``) though the estimate stays consistent.  From the
    absolute poses, :func:`calibrate_restricted` has neither problem.  Camera
    pose noise also couples each motion's translation noise to its rotation noise (the lever
    arm of the target's distance), which the isotropic levels average.
    """
    RA, tA, RB, tB, scale = _motions(A, B)
    if not isinstance(solution, RestrictedSolution):
        raise InvalidInputError(f"solution must be a RestrictedSolution, got {type(solution).__name__}")
    null0 = np.asarray(solution.null_directions, dtype=float)
    if null0.ndim != 2 or null0.shape[1] != 6 or np.abs(null0[:, :3]).max(initial=0.0) > 1e-12:
        raise InvalidInputError("solution.null_directions must be (k, 6) pure-translation twists")
    fixed = []
    for name, value, unit in (("rotation_noise", rotation_noise, 1.0),
                              ("translation_noise", translation_noise, scale)):
        if value is not None and not (np.isfinite(value) and value > 0):
            raise InvalidInputError(f"{name} must be a positive number, got {value!r}")
        fixed.append(None if value is None else float(value) / unit)

    X0 = np.asarray(solution.X, dtype=float)
    R_X, t_X = X0[:3, :3].copy(), X0[:3, 3] / scale
    # The undetermined translation directions in the robot-side frame (fixed there).
    Dn = R_X @ null0[:, 3:].T                                      # (3, k)
    t_fixed = Dn.T @ t_X
    sigma = [fixed[0] if fixed[0] is not None else 1.0, fixed[1] if fixed[1] is not None else 1.0]
    if fixed[0] is None or fixed[1] is None:
        r_w, r_t = _residuals(RA, tA, RB, tB, R_X, t_X)
        for k, r in ((0, r_w), (1, r_t)):
            if fixed[k] is None:
                sigma[k] = max(float(np.sqrt(np.mean(r * r))), _NOISE_FLOOR)

    iterations = 0
    for _ in range(20):
        R_X, t_X, used = _gauss_newton(RA, tA, RB, tB, R_X, t_X, Dn, sigma, max_iterations)
        iterations += used
        if fixed[0] is not None and fixed[1] is not None:
            break
        new = _variance_components(RA, tA, RB, tB, R_X, t_X, Dn, sigma, fixed)
        settled = all(abs(n - s) <= 1e-6 * s for n, s in zip(new, sigma))
        sigma = new
        if settled:
            break
    t_X = t_X + Dn @ (t_fixed - Dn.T @ t_X)

    basis = _basis_at(R_X, Dn)
    null = np.concatenate([np.zeros((Dn.shape[1], 3)), (R_X.T @ Dn).T], axis=1)
    r_w, _ = _residuals(RA, tA, RB, tB, R_X, t_X)
    N_w, N_t = _normal_blocks(RA, RB, tB, R_X, r_w, basis)
    info_n = N_w / sigma[0] ** 2 + N_t / sigma[1] ** 2           # normalised lengths
    # Back to the input's unit: xi = U xi_n, U = diag(1, 1, 1, L, L, L), maps the subspace onto
    # itself, and on the block basis (rotations, then translations) it is K = diag(1, .., L, ..).
    K = np.array([1.0] * 3 + [scale] * (basis.shape[1] - 3))
    try:
        sub_cov = np.linalg.inv(info_n) * K[:, None] * K
    except np.linalg.LinAlgError:
        raise DegenerateMotionError(
            "the motions do not determine the components the restricted solution takes as "
            "determined (singular information matrix)") from None
    sub_cov = 0.5 * (sub_cov + sub_cov.T)
    info = info_n / K[:, None] / K
    S = basis @ sub_cov @ basis.T
    information = basis @ (0.5 * (info + info.T)) @ basis.T
    P = null.T @ null
    covariance = np.where(np.abs(P) > _NULL_TOL, np.copysign(np.inf, P), S)
    return RestrictedEstimate(X=geo.make_transform(R_X, t_X * scale), covariance=covariance,
                              information=information, basis=basis, subspace_covariance=sub_cov,
                              null_directions=null,
                              noise=(float(rotation_noise) if rotation_noise is not None else sigma[0],
                                     float(translation_noise) if translation_noise is not None
                                     else sigma[1] * scale),
                              n_iterations=iterations)


def _basis_at(R_X, Dn):
    """Orthonormal basis (6, d) of the twists that do not translate along ``Dn`` (3, k).

    ``Dn`` are unit directions in the robot-side frame; the twists' ``v`` is in the camera
    frame, where they are ``R_X^T Dn``.  The first three columns are the rotations
    ``[e_i, 0]``, the others the unit translations ``[0, w]`` with ``w`` across
    ``R_X^T Dn``.
    """
    k = Dn.shape[1]
    _, _, Vt = np.linalg.svd((R_X.T @ Dn).T, full_matrices=True)
    across = Vt[k:]                                                 # (3 - k, 3)
    basis = np.zeros((6, 6 - k))
    basis[:3, :3] = _I3
    basis[3:, 3:] = across.T
    return basis


def _normal_blocks(RA, RB, tB, R_X, r_w, basis):
    """``(N_w, N_t)``: ``sum J^T J`` of the two residual blocks on the basis, (d, d) each."""
    J_w, J_t = _jacobians(RA, RB, tB, R_X, r_w)
    Jw = (J_w @ basis).reshape(-1, basis.shape[1])
    Jt = (J_t @ basis).reshape(-1, basis.shape[1])
    return Jw.T @ Jw, Jt.T @ Jt


def _cost(r_w, r_t, sigma):
    return float(np.sum(r_w * r_w) / sigma[0] ** 2 + np.sum(r_t * r_t) / sigma[1] ** 2)


def _gauss_newton(RA, tA, RB, tB, R_X, t_X, Dn, sigma, max_iterations):
    """Weighted Gauss-Newton on the determined subspace; returns ``(R_X, t_X, iterations)``."""
    r_w, r_t = _residuals(RA, tA, RB, tB, R_X, t_X)
    cost = _cost(r_w, r_t, sigma)
    used = 0
    for used in range(1, max_iterations + 1):
        basis = _basis_at(R_X, Dn)
        J_w, J_t = _jacobians(RA, RB, tB, R_X, r_w)
        Jw = (J_w @ basis).reshape(-1, basis.shape[1])
        Jt = (J_t @ basis).reshape(-1, basis.shape[1])
        N = Jw.T @ Jw / sigma[0] ** 2 + Jt.T @ Jt / sigma[1] ** 2
        grad = Jw.T @ r_w.reshape(-1) / sigma[0] ** 2 + Jt.T @ r_t.reshape(-1) / sigma[1] ** 2
        try:
            dp = -np.linalg.solve(N, grad)
        except np.linalg.LinAlgError:
            dp = -np.linalg.lstsq(N, grad, rcond=None)[0]
        # dp^T N dp: twice the decrease the quadratic model predicts; converged when it is at
        # the rounding level of the cost
        decrease = -float(grad @ dp)
        if not decrease > 1e-13 * cost:
            break
        step = 1.0
        accepted = False
        for _ in range(30):
            T = geo.make_transform(R_X, t_X) @ geo.se3_exp(basis @ (step * dp))
            r_w_new, r_t_new = _residuals(RA, tA, RB, tB, T[:3, :3], T[:3, 3])
            new = _cost(r_w_new, r_t_new, sigma)
            if new <= cost:
                accepted = True
                break
            step *= 0.5
        if not accepted:
            break
        R_X, t_X, r_w, r_t = geo.project_to_so3(T[:3, :3]), T[:3, 3], r_w_new, r_t_new
        cost = new
    return R_X, t_X, used


def _variance_components(RA, tA, RB, tB, R_X, t_X, Dn, sigma, fixed):
    """New noise levels: each block's sum of squares over its redundancy (fixed ones kept)."""
    r_w, r_t = _residuals(RA, tA, RB, tB, R_X, t_X)
    basis = _basis_at(R_X, Dn)
    N_w, N_t = _normal_blocks(RA, RB, tB, R_X, r_w, basis)
    Nw, Nt = N_w / sigma[0] ** 2, N_t / sigma[1] ** 2
    Ninv = np.linalg.pinv(Nw + Nt)
    out = []
    for k, (r, Nk) in enumerate(((r_w, Nw), (r_t, Nt))):
        if fixed[k] is not None:
            out.append(fixed[k])
            continue
        redundancy = max(r.size - float(np.trace(Ninv @ Nk)), 0.5)
        out.append(max(float(np.sqrt(np.sum(r * r) / redundancy)), _NOISE_FLOOR))
    return out


def restricted_motion_hint(A, B) -> str | None:
    """For an error about degenerate motions: the motion class and where to go, or None.

    Parameters
    ----------
    A, B : array_like, shape (m, 4, 4)
        The motions a general solver refused.

    Returns
    -------
    str or None
        None for motions of neither restricted class.
    """
    try:
        kind = motion_class(A, B)
    except (DegenerateMotionError, InvalidInputError):
        return None
    if kind.kind == "general":
        return None
    what = ("the robot rotates its tool about one axis only (a SCARA, palletising or "
            "pick-and-place arm)" if kind.kind == "single_axis" else
            "the robot only translates (a Cartesian gantry)")
    return (f"{what}: these motions determine X except "
            + ("its translation along that axis" if kind.kind == "single_axis"
               else "its translation")
            + "; axxb_cv.calibrate_hand_eye(T_gripper2base, T_target2cam, X_prior=nominal_X) "
            "(axxb_cv.restricted_motions.calibrate_restricted, from the poses) solves what they "
            "determine and takes the rest from a nominal X; from motions, "
            "axxb_cv.restricted_motions.solve_restricted(A, B, motion_class(A, B), "
            "X_prior=nominal_X) (cv2.calibrateHandEye cannot return a partial X)")


# ----------------------------------------------------------------------------------
# from the absolute poses: X and the other fixed transform, on the determined subspace
# ----------------------------------------------------------------------------------
# The motions that classify the recording and give the closed-form start: every pair i < j up
# to this many, else consecutive pairs and a fixed pseudo-random sample (the start only has
# to lie in the basin of the minimum; the fit itself uses every pose once).
_CLASSIFY_PAIRS = 2048
# A null direction counts as weakly determined (not undetermined) when the part of its
# whitened Jacobian column that the determined parameters cannot reproduce exceeds this
# fraction of the column: an exact single-axis or translation-only robot leaves rounding
# (about 1e-15), an axis wobbling by 0.1 deg about 1e-3.
_WEAK_TOL = 1e-9
# Weak directions whose standard deviation exceeds this many times the recording's length
# scale are "practically undetermined" in the wording.
_PRACTICALLY_UNDETERMINED = 100.0


@dataclass(frozen=True, eq=False)
class RestrictedCalibration:
    """Hand-eye calibration of a single-axis or translation-only robot from its absolute poses.

    Attributes
    ----------
    X : ndarray, shape (4, 4)
        cam2gripper (eye-in-hand) or cam2base (eye-to-hand), in the input's length unit; its
        undetermined components are those of ``convention``.
    Y : ndarray, shape (4, 4)
        The other fixed transform of the loop ``H_i X C_i = Y``: target2base (eye-in-hand,
        ``H_i`` gripper2base) or target2gripper (eye-to-hand, ``H_i`` base2gripper).  Its
        undetermined translation follows X's (``convention``).
    kind : {"single_axis", "translation_only"}
    motion_class : MotionClass
        The classification of the motions of ``pairs``.
    covariance : ndarray, shape (6, 6)
        Covariance of X's right perturbation ``X exp(xi)``, ``xi = [omega (rad), v (length
        unit)]`` (camera frame), as :attr:`RestrictedEstimate.covariance`: ``+-inf`` wherever
        the projector onto ``null_directions`` is non-zero, finite elsewhere; the finite part
        ``basis @ subspace_covariance @ basis.T`` is the inverse Fisher information of the
        determined components marginalised over Y.
    information : ndarray, shape (6, 6)
        ``basis @ inv(subspace_covariance) @ basis.T``: X's Fisher information on the
        determined subspace, Y marginalised out; zero along the null directions.
    basis : ndarray, shape (6, d)
        Orthonormal basis of X's determined subspace (``d = 5`` one axis, 3 translations
        only): rotations ``[e_i, 0]`` first, then unit translations across the null
        directions (camera frame).
    subspace_covariance : ndarray, shape (d, d)
        Covariance of ``basis.T @ xi`` (rad, length unit): honest for independent camera-pose
        errors (the model of the Notes).
    null_directions : ndarray, shape (k, 6)
        X's undetermined unit twists ``[0, R_X^T d]`` (``d`` the robot-side direction: the
        axis ``a`` for one axis, k = 1; ``e_1, e_2, e_3`` for translations only, k = 3).
    covariance_Y : ndarray, shape (6, 6)
        Covariance of Y's right perturbation, the same representation: ``+-inf`` on the
        coordinates touched by ``null_directions_Y``.
    finite_covariance_Y : ndarray, shape (6, 6)
        The finite part of ``covariance_Y``: for a ``u`` orthogonal to ``null_directions_Y``
        the variance of ``u @ xi_Y`` is ``u @ finite_covariance_Y @ u`` (zero along them).
    finite_joint_covariance : ndarray, shape (12, 12)
        The finite covariance of ``[xi_X, xi_Y]`` together, X's part on its determined
        subspace (``basis``) and Y's off ``null_directions_Y``: its diagonal blocks are
        ``basis @ subspace_covariance @ basis.T`` and ``finite_covariance_Y``.
    null_directions_Y : ndarray, shape (k, 6)
        Y's undetermined unit twists.  One axis: ``[0, R_Y^T e]``, ``e = R_{H_i} a`` the axis
        seen from Y's reference frame (base eye-in-hand, gripper eye-to-hand), paired with
        ``null_directions``: ``X exp(s n_X)`` and ``Y exp(s n_Y)`` together (X moved by ``s a``,
        Y by ``s e``) leave every loop unchanged.  Translations only: ``[0, e_i]``, every
        translation of Y.
    undetermined : list of str
        The components of X the poses cannot determine, in plain language.
    convention : str
        How they were filled (from ``X_prior`` or the stated zero), and what that makes of Y.
    weak : list of str
        Null directions the poses determine only weakly (an axis that wobbles, a gantry that
        turns a little), each with its standard deviation from the Fisher information with
        nothing held fixed; empty when they are undetermined exactly.
    weak_directions : ndarray, shape (j, 6)
        Those directions as unit twists of X (``[0, v]``, camera frame).
    weak_std : ndarray, shape (j,)
        Their standard deviations (input length unit) from the poses alone.  The estimate
        does not use this information: it holds them at ``convention``.
    noise : tuple of float
        ``(rotation (rad), translation (length unit))`` standard deviations per component of
        the camera's pose noise: as given, or estimated from the residuals.
    residual_rms : tuple of float
        RMS per component of the pose residuals at the solution (rad, length unit).
    n_poses : int
    pairs : ndarray of int, shape (m, 2)
        The pose pairs of the motions that classified the recording and started the fit.
    setup : {"eye_in_hand", "eye_to_hand"}
    n_iterations : int
        Gauss-Newton iterations over all noise-estimation rounds.
    """

    X: np.ndarray
    Y: np.ndarray
    kind: str
    motion_class: MotionClass
    covariance: np.ndarray
    information: np.ndarray
    basis: np.ndarray
    subspace_covariance: np.ndarray
    null_directions: np.ndarray
    covariance_Y: np.ndarray
    finite_covariance_Y: np.ndarray
    finite_joint_covariance: np.ndarray
    null_directions_Y: np.ndarray
    undetermined: list
    convention: str
    weak: list
    weak_directions: np.ndarray
    weak_std: np.ndarray
    noise: tuple
    residual_rms: tuple
    n_poses: int
    pairs: np.ndarray
    setup: str
    n_iterations: int

    def variance(self, direction) -> float:
        """Variance of ``direction @ xi`` (X's twist): finite on the determined subspace, else inf.

        Parameters
        ----------
        direction : array_like, shape (6,)
            Coefficients of ``[omega (rad), v (length unit)]``.

        Returns
        -------
        float
        """
        return _subspace_variance(direction, self.null_directions, self.basis,
                                  self.subspace_covariance)

    def std(self, direction) -> float:
        """Standard deviation of ``direction @ xi`` (rad or length unit), ``inf`` off the subspace."""
        return math.sqrt(self.variance(direction))


def _subspace_variance(direction, null, basis, sub_cov) -> float:
    u = np.asarray(direction, dtype=float).reshape(6)
    along = null @ u
    if np.linalg.norm(along) > _NULL_TOL * max(np.linalg.norm(u), 1e-300):
        return math.inf
    p = basis.T @ u
    return float(p @ sub_cov @ p)


def _classify_pairs(pairs, n):
    """The pose pairs ``(m, 2)`` of the classifying motions (``None``: see _CLASSIFY_PAIRS)."""
    from ._validation import as_pairs

    if pairs is not None:
        return as_pairs(pairs, n)
    if n * (n - 1) // 2 <= _CLASSIFY_PAIRS:
        return as_pairs("all", n)
    rng = np.random.default_rng(0)
    i = rng.integers(0, n, size=_CLASSIFY_PAIRS)
    j = (i + rng.integers(1, n, size=_CLASSIFY_PAIRS)) % n
    chain = np.arange(n - 1)
    return np.concatenate([np.stack([chain, chain + 1], axis=1),
                           np.stack([np.minimum(i, j), np.maximum(i, j)], axis=1)])


def _loop_mean(H, C, X):
    """Y as the mean of the loops ``H_i X C_i`` (chordal mean of the rotations), (4, 4)."""
    loops = H @ X @ C
    return geo.make_transform(geo.project_to_so3(loops[:, :3, :3].mean(axis=0)),
                              loops[:, :3, 3].mean(axis=0))


def _pose_basis(R_X, Dn):
    """Basis (12, d + 6) of ``p = [omega_X, v_X, omega_Y, v_Y]`` with ``v_X`` across ``R_X^T Dn``.

    The translation of X along the robot-side directions ``Dn`` (3, k) is held (the gauge):
    with ``t_X = t_X0 + R_X0 v_X`` it is unchanged by every ``p`` of this span, exactly.  The
    first ``d`` columns are :func:`_basis_at`'s (X's determined subspace), the last six Y's
    coordinates.
    """
    bx = _basis_at(R_X, Dn)
    d = bx.shape[1]
    basis = np.zeros((12, d + 6))
    basis[:6, :d] = bx
    basis[6:, d:] = np.eye(6)
    return basis


def _pose_step(X, Y, p):
    """``(X', Y')`` for ``p = [omega_X, v_X, omega_Y, v_Y]`` (12,): ``R_X exp(omega_X)``,
    ``t_X + R_X v_X`` and the same for Y (the right perturbations to first order)."""
    Xn = geo.make_transform(geo.project_to_so3(X[:3, :3] @ geo.so3_exp(p[0:3])),
                            X[:3, 3] + X[:3, :3] @ p[3:6])
    Yn = geo.make_transform(geo.project_to_so3(Y[:3, :3] @ geo.so3_exp(p[6:9])),
                            Y[:3, 3] + Y[:3, :3] @ p[9:12])
    return Xn, Yn


def _pose_residuals(H, C, X, Y, sigma):
    """Whitened residuals (6 n,) of the loops (:func:`~axxb_cv.solvers._maximum_likelihood.
    ml_residuals`: ``[log(R_hat R_C^T), t_hat - t_C]`` of the predicted ``X^-1 H^-1 Y``) and
    the predicted poses ``R_hat (n, 3, 3)``, ``t_hat (n, 3)``."""
    from .solvers._maximum_likelihood import ml_residuals

    r, R_hat, t_hat = ml_residuals(H, C, X, Y)
    w = np.array([1.0 / sigma[0]] * 3 + [1.0 / sigma[1]] * 3)
    return (r * w).reshape(-1), r, R_hat, t_hat


def _pose_jacobian(H, C, X, Y, sigma):
    """Whitened residuals (6 n,) and Jacobian (6 n, 12) at ``(X, Y)`` w.r.t. ``p`` of :func:`_pose_step`.

    With ``R_hat = R_X^T R_H^T R_Y`` and ``t_hat = R_X^T (R_H^T (t_Y - t_H) - t_X)``: ``R_X
    exp(a)`` turns ``R_hat R_C^T`` into ``exp(-a) R_hat R_C^T`` and ``t_hat`` into ``exp(-a)
    t_hat``; ``R_Y exp(b)`` turns ``R_hat`` into ``exp(R_hat b) R_hat``; ``t_X + R_X u`` moves
    ``t_hat`` by ``-u``, ``t_Y + R_Y u`` by ``R_X^T R_H^T R_Y u``.  A left increment ``exp(c) E``
    moves ``log(E)`` by ``J_l^-1(log E) c = J_r^-1(-log E) c``.
    """
    rw, r, R_hat, t_hat = _pose_residuals(H, C, X, Y, sigma)
    n = len(H)
    Jl_inv = geo.so3_right_jacobian_inverse(-r[:, :3])
    J = np.zeros((n, 6, 12))
    J[:, :3, 0:3] = -Jl_inv
    J[:, :3, 6:9] = Jl_inv @ R_hat
    J[:, 3:, 0:3] = geo.hat(t_hat)
    J[:, 3:, 3:6] = -_I3
    J[:, 3:, 9:12] = X[:3, :3].T @ np.swapaxes(H[:, :3, :3], 1, 2) @ Y[:3, :3]
    w = np.array([1.0 / sigma[0]] * 3 + [1.0 / sigma[1]] * 3)
    return rw, (J * w[None, :, None]).reshape(6 * n, 12)


def _pose_gauss_newton(H, C, X, Y, Dn, sigma, max_iterations):
    """Weighted Gauss-Newton of the pose loops on the gauge ``_pose_basis``: ``(X, Y, iterations)``.

    Re-linearised at every accepted step; the steps never translate X along ``Dn``, so its
    translation along them stays as it started, to rounding.
    """
    r, J = _pose_jacobian(H, C, X, Y, sigma)
    cost = float(r @ r)
    used = 0
    for used in range(1, max_iterations + 1):
        basis = _pose_basis(X[:3, :3], Dn)
        Jq = J @ basis
        N = Jq.T @ Jq
        g = Jq.T @ r
        try:
            dq = -np.linalg.solve(N, g)
        except np.linalg.LinAlgError:
            dq = -np.linalg.lstsq(N, g, rcond=None)[0]
        if not (-float(g @ dq) > 1e-14 * cost) or not np.max(np.abs(dq)) > 1e-13:
            break
        step = 1.0
        for _ in range(30):
            Xn, Yn = _pose_step(X, Y, basis @ (step * dq))
            r_new = _pose_residuals(H, C, Xn, Yn, sigma)[0]
            new = float(r_new @ r_new)
            if new <= cost:
                break
            step *= 0.5
        else:
            break
        X, Y, cost = Xn, Yn, new
        r, J = _pose_jacobian(H, C, X, Y, sigma)
    return X, Y, used


def _pose_variance_components(H, C, X, Y, Dn, sigma, fixed):
    """New levels ``[rotation, translation]``: each block's squares over its redundancy."""
    r, J = _pose_jacobian(H, C, X, Y, sigma)
    Jq = J @ _pose_basis(X[:3, :3], Dn)
    n = len(H)
    rows = np.arange(6 * n).reshape(n, 6)
    Ninv = np.linalg.pinv(Jq.T @ Jq)
    out = []
    for k, block in enumerate((rows[:, :3].ravel(), rows[:, 3:].ravel())):
        if fixed[k] is not None:
            out.append(fixed[k])
            continue
        Jb = Jq[block]
        redundancy = max(3 * n - float(np.trace(Ninv @ (Jb.T @ Jb))), 0.5)
        # unwhitened squares: the whitened ones times the current level
        ss = float(np.sum(r[block] ** 2)) * sigma[k] ** 2
        out.append(max(math.sqrt(ss / redundancy), _NOISE_FLOOR))
    return out


def calibrate_restricted(T_gripper2base, T_target2cam, *, setup: str = "eye_in_hand",
                         X_prior=None, pairs=None, rotation_noise=None, translation_noise=None,
                         axis_tol_deg: float = 1.0,
                         max_iterations: int = 50) -> RestrictedCalibration:
    """Calibrate a single-axis or translation-only robot from its absolute poses.

    Classifies the motions (:func:`motion_class`), solves the determined components in closed
    form (:func:`solve_restricted`), then refines X's determined components jointly with the
    other fixed transform Y by maximum likelihood on the absolute poses, the loops
    ``H_i X C_i = Y`` (Ulrich & Steger 2016 for SCARA robots; the pose formulation of
    :mod:`axxb_cv.solvers._maximum_likelihood`).  The poses have independent errors, so the
    covariance is honest whatever pairs the motions used, where the motion-based
    :func:`restricted_maximum_likelihood` on all pairs claims several times too small a
    variance.

    Parameters
    ----------
    T_gripper2base : array_like, shape (n, 4, 4)
        Gripper-to-base poses ``G_i`` (always gripper2base, whatever the setup).
    T_target2cam : array_like, shape (n, 4, 4)
        Target-to-camera poses ``C_i``, same length unit.
    setup : {"eye_in_hand", "eye_to_hand"}, default "eye_in_hand"
        Eye-in-hand: ``H_i = G_i``, X = cam2gripper, Y = target2base.  Eye-to-hand (camera
        fixed, target on the gripper): ``H_i = inv(G_i)``, X = cam2base, Y = target2gripper.
    X_prior : array_like, shape (4, 4), optional
        Nominal X (a CAD value, a measurement) whose translation fills X's undetermined
        translation: along the robot's rotation axis (one axis) or all of it (translations
        only), in X's robot-side frame (gripper eye-in-hand, base eye-to-hand).  Its rotation
        is not used.  Without it: zero along the axis / zero translation (``convention``).
    pairs : {"all", "consecutive"} or array_like of int, shape (m, 2), optional
        The motions ``A = inv(H_j) H_i``, ``B = C_j inv(C_i)`` that classify the recording
        and give the closed-form start.  Default: all ``i < j`` up to 2048 pairs, else
        consecutive pairs and a fixed pseudo-random sample.  The fit uses every pose once.
    rotation_noise, translation_noise : float, optional
        Standard deviation per component of the camera's pose noise (rad; input length unit);
        default estimated from the residuals (variance components).
    axis_tol_deg : float, default 1.0
        Rotation axes within this RMS spread (deg) count as one axis (:func:`motion_class`);
        the translation along the axis of a robot whose axes spread less is held at
        ``convention``, and how weakly the poses determine it is reported in ``weak``.
    max_iterations : int, default 50
        Gauss-Newton iterations per noise-estimation round.

    Returns
    -------
    RestrictedCalibration

    Raises
    ------
    InvalidInputError
        Malformed poses, ``len(T_gripper2base) != len(T_target2cam)``, a bad ``setup``,
        ``X_prior`` or noise level, or motions of the general class (their rotation axes
        spread: :func:`axxb_cv.calibrate_hand_eye` determines all of X).
    DegenerateMotionError
        Fewer than 3 poses, or motions that do not determine even the restricted components
        (:func:`solve_restricted`).

    Notes
    -----
    Model: the robot's poses exact; each camera pose measured as ``R_C -> exp(w) R_C``,
    ``t_C -> t_C + v``, with ``w``, ``v`` independent, isotropic and Gaussian per component
    (the convention of :mod:`axxb_cv.synthetic`).  The residual of pose ``i`` is the camera-
    frame error of the predicted pose ``X^-1 H_i^-1 Y`` (:func:`~axxb_cv.solvers.
    maximum_likelihood.ml_residuals`), about ``-[w, v]``; the estimate minimises
    ``sum |r_rot|^2 / s_w^2 + |r_t|^2 / s_v^2`` over X's determined components and all of Y.

    Gauge.  With rotations about one axis, ``R_{H_i} a = e`` is the same for every pose, so
    ``H_i T(s a) X C_i = T(s e) H_i X C_i``: moving X by ``s a`` (robot-side frame) and Y by
    ``s e`` leaves every loop unchanged, for every ``s`` (the translation equation (3b) of
    the review, ``(R_A - I) t_X = R_X t_B - t_A``, never sees ``t_X`` along ``a``).  With pure
    translations ``R_{H_i}`` is constant and every translation of X moves Y likewise.  The fit
    holds X's translation along these directions at the convention (``t_X = t_X0 + R_X0
    v_X`` with ``v_X`` across them: exactly, not to first order) and estimates everything
    else; the covariance is the inverse Fisher information on that subspace, whose X block
    (rotation, translation across) does not depend on the gauge.

    Weak directions.  An axis that wobbles (0.1 deg), or a gantry that turns a little, breaks
    the exact invariance: the poses then carry some information on the translation along the
    axis, ``1 / |(I - P) J z|^2`` in the whitened Jacobian ``J``, ``z`` the direction and
    ``P`` the projector onto the fitted parameters' columns.  Its standard deviation is
    reported (``weak``, ``weak_std``) rather than used: at 1 mm camera noise and 0.1 deg of
    wobble it is of the order of a metre, and a fit that used it would give such answers.
    """
    frame = _check_setup(setup)
    from ._validation import as_transform_batch

    G = as_transform_batch(T_gripper2base, "T_gripper2base")
    C = as_transform_batch(T_target2cam, "T_target2cam")
    n = len(G)
    if len(C) != n:
        raise InvalidInputError(f"T_gripper2base and T_target2cam must hold the same number of "
                                f"poses, got {n} and {len(C)}")
    if n < 3:
        raise DegenerateMotionError(f"{n} poses: at least 3 are needed")
    fixed = []
    for name, value in (("rotation_noise", rotation_noise), ("translation_noise", translation_noise)):
        if value is not None and not (np.isfinite(value) and value > 0):
            raise InvalidInputError(f"{name} must be a positive number, got {value!r}")
        fixed.append(None if value is None else float(value))
    H = G if setup == "eye_in_hand" else geo.se3_inverse(G)
    index = _classify_pairs(pairs, n)
    A = geo.se3_inverse(H[index[:, 1]]) @ H[index[:, 0]]
    B = C[index[:, 1]] @ geo.se3_inverse(C[index[:, 0]])
    mc = motion_class(A, B, axis_tol_deg=axis_tol_deg)
    if mc.kind == "general":
        raise InvalidInputError(
            f"the robot's rotation axes spread by {mc.axis_spread_deg:.3g} deg (more than "
            f"{mc.axis_threshold_deg:.3g} deg): the motions determine all of X; use "
            "axxb_cv.calibrate_hand_eye (calibrate_restricted is for robots that rotate about "
            "one axis only or only translate)")
    sol = solve_restricted(A, B, mc, X_prior=X_prior, setup=setup)

    # Normalised lengths (the motions' RMS translation) for the fit.
    s = _motions(A, B)[4]
    Hn, Cn = H.copy(), C.copy()
    Hn[:, :3, 3] /= s
    Cn[:, :3, 3] /= s
    X = sol.X.copy()
    X[:3, 3] /= s
    Y = _loop_mean(Hn, Cn, X)
    Dn = (np.asarray(mc.a, dtype=float).reshape(3, 1) if sol.kind == "single_axis" else _I3.copy())
    fixed_n = [fixed[0], None if fixed[1] is None else fixed[1] / s]
    from .solvers._maximum_likelihood import ml_residuals

    r0 = ml_residuals(Hn, Cn, X, Y)[0]
    sigma = [fixed_n[k] if fixed_n[k] is not None else
             max(float(np.sqrt(np.mean(r0[:, 3 * k:3 * k + 3] ** 2))), _NOISE_FLOOR) for k in range(2)]
    iterations = 0
    for _ in range(20):
        X, Y, used = _pose_gauss_newton(Hn, Cn, X, Y, Dn, sigma, max_iterations)
        iterations += used
        if fixed_n[0] is not None and fixed_n[1] is not None:
            break
        new = _pose_variance_components(Hn, Cn, X, Y, Dn, sigma, fixed_n)
        settled = all(abs(a - b) <= 1e-6 * b for a, b in zip(new, sigma))
        sigma = new
        if settled:
            break

    R_X, R_Y = X[:3, :3], Y[:3, :3]
    r, J = _pose_jacobian(Hn, Cn, X, Y, sigma)
    basis12 = _pose_basis(R_X, Dn)
    Jq = J @ basis12
    try:
        cov_q = np.linalg.inv(Jq.T @ Jq)
    except np.linalg.LinAlgError:
        raise DegenerateMotionError(
            "the poses do not determine the components the restricted solution takes as "
            "determined (singular information matrix)") from None
    d = basis12.shape[1] - 6
    K = np.array([1.0] * 3 + [s] * (d - 3) + [1.0] * 3 + [s] * 3)
    cov_q = cov_q * K[:, None] * K
    cov_q = 0.5 * (cov_q + cov_q.T)
    basis = basis12[:6, :d]
    sub_cov = cov_q[:d, :d]
    null = np.concatenate([np.zeros((Dn.shape[1], 3)), (R_X.T @ Dn).T], axis=1)
    covariance = _with_infinite(basis @ sub_cov @ basis.T, null)
    information = basis @ np.linalg.inv(sub_cov) @ basis.T
    information = 0.5 * (information + information.T)
    # Y's null directions: the robot-side directions seen from Y's reference frame.
    E = np.einsum("nij,jk->nik", Hn[:, :3, :3], Dn).mean(axis=0)
    if E.shape[1] == 1:
        null_Y = np.concatenate([np.zeros(3), R_Y.T @ (E[:, 0] / np.linalg.norm(E))])[None, :]
    else:
        # every translation of Y: the unit twists [0, e_i]
        null_Y = np.concatenate([np.zeros((3, 3)), _I3], axis=1)
    PY = null_Y.T @ null_Y
    SY = (np.eye(6) - PY) @ cov_q[d:, d:] @ (np.eye(6) - PY)
    SY = 0.5 * (SY + SY.T)
    covariance_Y = _with_infinite(SY, null_Y)
    lift = np.zeros((12, d + 6))
    lift[:6, :d] = basis
    lift[6:, d:] = np.eye(6) - PY
    joint = lift @ cov_q @ lift.T

    weak, weak_dirs, weak_std = _weak_directions(J, Jq, R_X, Dn, s, mc, frame, sol.convention)
    raw = r.reshape(-1, 6) * np.array([sigma[0]] * 3 + [sigma[1]] * 3)
    rms = (float(np.sqrt(np.mean(raw[:, :3] ** 2))), float(np.sqrt(np.mean(raw[:, 3:] ** 2))) * s)
    X_out = geo.make_transform(R_X, X[:3, 3] * s)
    Y_out = geo.make_transform(R_Y, Y[:3, 3] * s)
    other = "target2base" if setup == "eye_in_hand" else "target2gripper"
    other_frame = "base" if setup == "eye_in_hand" else "gripper"
    convention = (sol.convention + f"; Y ({other}) follows: its translation along the same "
                  f"direction seen from the {other_frame} frame is the one the poses give with "
                  "that X")
    return RestrictedCalibration(
        X=X_out, Y=Y_out, kind=sol.kind, motion_class=mc, covariance=covariance,
        information=information, basis=basis, subspace_covariance=sub_cov, null_directions=null,
        covariance_Y=covariance_Y, finite_covariance_Y=SY, null_directions_Y=null_Y,
        finite_joint_covariance=0.5 * (joint + joint.T),
        undetermined=list(sol.undetermined), convention=convention, weak=weak, weak_directions=weak_dirs, weak_std=weak_std,
        noise=(fixed[0] if fixed[0] is not None else sigma[0],
               fixed[1] if fixed[1] is not None else sigma[1] * s),
        residual_rms=rms, n_poses=n, pairs=index, setup=setup, n_iterations=iterations)


def _with_infinite(S, null):
    """``S`` with ``+-inf`` (the sign of the projector's entry) where the projector onto ``null``
    (k, 6) is non-zero (the representation of :attr:`RestrictedEstimate.covariance`)."""
    P = null.T @ null
    return np.where(np.abs(P) > _NULL_TOL, np.copysign(np.inf, P), S)


def _weak_directions(J, Jq, R_X, Dn, scale, mc, frame, convention):
    """``(words, twists (j, 6), std (j,))`` of the null directions the poses see a little.

    ``J`` (6 n, 12) whitened at the solution, ``Jq = J @ basis``; the columns of X's
    translation along ``Dn`` (3, k) are ``Jz = J[:, 3:6] @ R_X^T Dn``.  Their part that the
    fitted parameters cannot reproduce, ``M = (I - P) Jz``, is the information the poses carry
    on those directions with everything else estimated: ``Cov = (M^T M)^-1``.
    """
    Jz = J[:, 3:6] @ (R_X.T @ Dn)
    coef = np.linalg.lstsq(Jq, Jz, rcond=None)[0]
    M = Jz - Jq @ coef
    _, sv, Vt = np.linalg.svd(M, full_matrices=False)
    size = max(float(np.linalg.norm(Jz, 2)), 1e-300)
    words, twists, stds = [], [], []
    for k in np.flatnonzero(sv > _WEAK_TOL * size):
        direction = _canonical_sign(Dn @ Vt[k])
        std = scale / float(sv[k])
        coords = ", ".join(f"{round(float(x), 2) + 0.0:.2f}" for x in direction)
        if mc.kind == "single_axis":
            what = (f"{_axis_words(direction, frame)} (the rotation axes spread by "
                    f"{mc.axis_spread_deg:.2g} deg)")
        else:
            what = (f"translation of X along ({coords}) in the {frame} frame (the robot turns by "
                    f"up to {mc.max_rotation_deg:.2g} deg)")
        level = ("practically undetermined" if std > _PRACTICALLY_UNDETERMINED * scale
                 else "only weakly determined")
        words.append(f"{what}: {level} by the poses, standard deviation {std:.3g} (input length "
                     f"unit, 1 sigma, from the Fisher information with nothing held fixed); so it "
                     f"is not estimated: {convention}")
        twists.append(np.concatenate([np.zeros(3), R_X.T @ direction]))
        stds.append(std)
    return words, np.array(twists).reshape(-1, 6), np.array(stds)


def restricted_cramer_rao_bound(T_gripper2base, X, Y, *, setup: str = "eye_in_hand", axis=None,
                                rotation_noise: float, translation_noise: float):
    """Cramer-Rao bound of X's determined components from absolute poses (the reduced problem).

    Parameters
    ----------
    T_gripper2base : array_like, shape (n, 4, 4)
        Gripper-to-base poses (exact), whatever the setup.
    X, Y : array_like, shape (4, 4)
        The true X and Y of :class:`RestrictedCalibration` (same frames, same length unit).
    setup : {"eye_in_hand", "eye_to_hand"}, default "eye_in_hand"
    axis : array_like, shape (3,), optional
        The robot's rotation axis in X's robot-side frame (gripper eye-in-hand, base
        eye-to-hand): a single-axis robot.  None: a translation-only robot.
    rotation_noise, translation_noise : float
        Standard deviation per component of the camera's pose noise (rad; length unit).

    Returns
    -------
    basis : ndarray, shape (6, d)
        X's determined subspace at ``X`` (as :attr:`RestrictedCalibration.basis`).
    bound : ndarray, shape (d, d)
        The inverse Fisher information of ``basis.T @ xi`` (rad, length unit) with Y and the
        determined components estimated, the undetermined ones known: the smallest
        covariance an unbiased estimator of these components can have under the noise model
        of :func:`calibrate_restricted`.
    """
    _check_setup(setup)
    from ._validation import as_transform_batch

    G = as_transform_batch(T_gripper2base, "T_gripper2base")
    X = np.asarray(X, dtype=float)
    Y = np.asarray(Y, dtype=float)
    H = G if setup == "eye_in_hand" else geo.se3_inverse(G)
    C = geo.se3_inverse(X) @ geo.se3_inverse(H) @ Y
    if axis is None:
        Dn = _I3.copy()
    else:
        a = np.asarray(axis, dtype=float).reshape(3)
        Dn = (a / np.linalg.norm(a)).reshape(3, 1)
    _, J = _pose_jacobian(H, C, X, Y, (float(rotation_noise), float(translation_noise)))
    basis12 = _pose_basis(X[:3, :3], Dn)
    Jq = J @ basis12
    cov = np.linalg.inv(Jq.T @ Jq)
    d = basis12.shape[1] - 6
    return basis12[:6, :d], 0.5 * (cov[:d, :d] + cov[:d, :d].T)


# ----------------------------------------------------------------------------------
# robot-world: A_i X = Z B_i
# ----------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class RestrictedRobotWorld:
    """Robot-world calibration ``A_i X = Z B_i`` of a single-axis or translation-only robot.

    Attributes
    ----------
    X : ndarray, shape (4, 4)
        base2world (the robot base in the target's frame), input length unit.
    Z : ndarray, shape (4, 4)
        gripper2cam (the gripper in the camera frame).
    kind : {"single_axis", "translation_only"}
    covariance : ndarray, shape (12, 12)
        Of ``[xi_X, xi_Z]`` together (the order of :attr:`axxb_cv.RobotWorldResult.covariance`),
        ``+-inf`` wherever the paired null directions ``[n_X, n_Z]`` enter.
    covariance_X, covariance_Z : ndarray, shape (6, 6)
        Covariances of the right perturbations ``X exp(xi_X)``, ``Z exp(xi_Z)``, ``xi = [omega
        (rad), v (length unit)]``, in the representation of
        :attr:`RestrictedCalibration.covariance`: ``+-inf`` on the coordinates touched by
        the null directions, finite elsewhere.
    null_directions_X, null_directions_Z : ndarray, shape (k, 6)
        Their undetermined unit twists ``[0, v]`` (``v`` in the base and the gripper frame).
        One axis: ``Z exp(s n_Z)`` and ``X exp(s n_X)`` together leave every
        ``A_i X = Z B_i`` unchanged, for every ``s``.
    undetermined : list of str
        What the poses cannot determine, in plain language.
    convention : str
        How it was filled (from ``Z_prior`` or zero).
    weak : list of str
        As :attr:`RestrictedCalibration.weak` (about ``inv(Z)``, the camera in the gripper frame).
    weak_std : ndarray, shape (j,)
        Their standard deviations (input length unit).
    hand_eye : RestrictedCalibration
        The same calibration as the eye-in-hand loop ``G_i inv(Z) A_i = inv(X)``
        (``G_i = inv(B_i)``): its X is ``inv(Z)``, its Y is ``inv(X)``.
    """

    X: np.ndarray
    Z: np.ndarray
    kind: str
    covariance: np.ndarray
    covariance_X: np.ndarray
    covariance_Z: np.ndarray
    null_directions_X: np.ndarray
    null_directions_Z: np.ndarray
    undetermined: list
    convention: str
    weak: list
    weak_std: np.ndarray
    hand_eye: RestrictedCalibration


def _inverse_covariance(T, S, null):
    """Covariance and null directions of ``inv(T)``'s right twist from ``T``'s.

    ``inv(T exp(xi)) = inv(T) exp(-Ad(T) xi)``: the finite part maps as ``Ad S Ad^T`` (then
    restricted to the complement of the new null directions, where its quadratic form is
    the old one's), and a pure translation ``[0, v]`` to the pure translation ``[0, -R v]``,
    listed as ``[0, R v]`` (a direction; the same sign for every transform keeps pairs of
    directions that move together paired).
    """
    Ad = geo.se3_adjoint(T)
    S_inv = Ad @ S @ Ad.T
    null_inv = np.concatenate([np.zeros((len(null), 3)), null[:, 3:] @ T[:3, :3].T], axis=1)
    P = null_inv.T @ null_inv
    Q = np.eye(6) - P
    return _with_infinite(0.5 * (Q @ (S_inv + S_inv.T) @ Q), null_inv), null_inv


def calibrate_restricted_robot_world(T_world2cam, T_base2gripper, *, Z_prior=None, pairs=None,
                                     rotation_noise=None, translation_noise=None,
                                     axis_tol_deg: float = 1.0) -> RestrictedRobotWorld:
    """Robot-world calibration ``A_i X = Z B_i`` of a robot that turns about one axis or only translates.

    ``A_i X = Z B_i`` is the eye-in-hand loop ``G_i inv(Z) A_i = inv(X)`` with ``G_i =
    inv(B_i)`` (gripper2base), ``inv(Z)`` = cam2gripper and ``inv(X)`` = world2base (target2base),
    so :func:`calibrate_restricted` solves it, with the same noise model (on the camera's
    ``A_i``) and the same optimality.  For a single-axis robot (axis ``a`` in the gripper
    frame, ``e`` in the base frame) the camera's offset from the gripper along ``a`` and the
    base's offset from the world along ``e`` are undetermined together; for pure translations
    both translations are.

    Parameters
    ----------
    T_world2cam : array_like, shape (n, 4, 4)
        ``A_i``: the target (world) in the camera frame.
    T_base2gripper : array_like, shape (n, 4, 4)
        ``B_i``: the robot base in the gripper frame, same length unit.
    Z_prior : array_like, shape (4, 4), optional
        Nominal gripper2cam; ``inv(Z_prior)``'s translation (the camera in the gripper frame)
        fills the undetermined part, as ``X_prior`` of :func:`calibrate_restricted`.
    pairs, rotation_noise, translation_noise, axis_tol_deg
        As :func:`calibrate_restricted`.

    Returns
    -------
    RestrictedRobotWorld
    """
    from ._validation import as_transform_batch

    A = as_transform_batch(T_world2cam, "T_world2cam")
    Bp = as_transform_batch(T_base2gripper, "T_base2gripper")
    prior = None
    if Z_prior is not None:
        Zp = np.asarray(Z_prior, dtype=float)
        if Zp.shape != (4, 4) or not np.all(np.isfinite(Zp)):
            raise InvalidInputError(f"Z_prior must be a finite (4, 4) transform, got shape {Zp.shape}")
        prior = geo.se3_inverse(Zp)
    he = calibrate_restricted(geo.se3_inverse(Bp), A, setup="eye_in_hand", X_prior=prior,
                              pairs=pairs, rotation_noise=rotation_noise,
                              translation_noise=translation_noise, axis_tol_deg=axis_tol_deg)
    cov_Z, null_Z = _inverse_covariance(he.X, he.basis @ he.subspace_covariance @ he.basis.T,
                                        he.null_directions)
    cov_X, null_X = _inverse_covariance(he.Y, he.finite_covariance_Y, he.null_directions_Y)
    # [xi_X, xi_Z] of X = inv(Y), Z = inv(X_he): xi = -Ad(T) xi_T for each (the sign cancels).
    M = np.zeros((12, 12))
    M[:6, 6:] = geo.se3_adjoint(he.Y)
    M[6:, :6] = geo.se3_adjoint(he.X)
    null = np.concatenate([null_X, null_Z], axis=1) / math.sqrt(2.0)
    Q = np.eye(12) - null.T @ null
    joint = Q @ M @ he.finite_joint_covariance @ M.T @ Q
    covariance = _with_infinite(0.5 * (joint + joint.T), null)
    if he.kind == "single_axis":
        words = _axis_words(he.motion_class.a, "gripper")
        undetermined = [f"Z (gripper2cam): the camera's offset from the gripper, {words}",
                        "X (base2world): the base's offset from the world along the robot's "
                        "rotation axis, the same amount (they move together)"]
    else:
        undetermined = ["Z (gripper2cam): the camera's offset from the gripper (the robot only "
                        "translates)",
                        "X (base2world): the base's offset from the world, the same amount"]
    # Worded here for X and Z (the hand-eye fit's words are about its X and Y).
    what = ("along the robot's rotation axis" if he.kind == "single_axis"
            else "(all of it: the robot only translates)")
    source = ("taken from Z_prior" if Z_prior is not None
              else "zero (pass Z_prior=..., a nominal gripper2cam, to take it from there)")
    convention = (f"the camera's offset from the gripper (inv(Z)'s translation) {what}: {source}; "
                  "X (base2world) follows")
    weak = [f"the camera's offset from the gripper along ({', '.join(f'{x:.2f}' for x in d[3:])}) "
            f"in the gripper frame: only weakly determined by the poses, standard deviation "
            f"{std:.3g} (input length unit, 1 sigma); so it is not estimated: {source}"
            for d, std in zip(he.weak_directions, he.weak_std)]
    return RestrictedRobotWorld(
        X=geo.se3_inverse(he.Y), Z=geo.se3_inverse(he.X), kind=he.kind, covariance=covariance,
        covariance_X=cov_X,
        covariance_Z=cov_Z, null_directions_X=null_X, null_directions_Z=null_Z,
        undetermined=undetermined, convention=convention,
        weak=weak, weak_std=he.weak_std,
        hand_eye=he)

