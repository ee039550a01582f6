"""Does X explain the motions, and when it does not, what is the probable cause?

A motion and its conjugate keep their rotation angle (``A = X B X^-1``), so the gap between
the gripper's and the camera's rotation angle of a motion measures the data's noise whatever
X is.  When X's rotation residuals are many times that gap, X is wrong as a whole, and the
usual causes leave the angles untouched:

- the robot poses inverted for the setup (the most common eye-to-hand mistake: gripper2base
  passed where ``cv2.calibrateHandEye`` wants base2gripper, or the reverse), or the camera
  poses inverted (cam2target given instead of target2cam): the motions cannot tell these
  two apart, so the warning names both;
- Tsai's parameterisation near its singularity (X rotating by 180 degrees), where the modified
  Rodrigues vector ``P' = tan(theta / 2) n`` of X is infinite.

:func:`explain_misfit` judges X on a small, fixed subset of the motions (O(n) work, straight
from the poses: :func:`pose_fit`), and only when X does not fit tries each alternative and
names the one that fits.  The checks run only after a calibration, on data the
solver already accepted; they never change an answer of the OpenCV façade.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from . import geometry as geo
from .errors import HandEyeError
from ._motions import PoseMotions
from .registry import get_method
from ._robust_stats import median, upper_quartile

__all__ = ["Fit", "check_pairs", "pose_fit", "rotation_fit", "explain_misfit",
           "half_turn_singularity_note", "solve_in_turned_frame",
           "TSAI_SINGULAR_MARGIN_DEG", "FIT_RATIO", "FIT_MIN_DEG", "GAP_MAX_DEG"]

#: X does not fit when its RMS rotation residual exceeds both FIT_RATIO times the motions'
#: own RMS angle gap and FIT_MIN_DEG degrees.
FIT_RATIO = 10.0
FIT_MIN_DEG = 2.0
#: The motions are inconsistent as a whole when a quarter of them turn the gripper and the
#: camera by angles that differ by more than this.  The upper quartile of the difference is
#: 0.08 to 2.2 deg on four real recordings (the largest: an AR tag tracked at a distance, with
#: a gross outlier pose) and at most 0.52 deg on 60 simulated rigs; rotation vectors in
#: degrees, Euler angles or poses out of order give tens of degrees.
GAP_MAX_DEG = 5.0
#: Tsai's answer is flagged when X rotates by more than 180 deg minus this margin.  Measured
#: on 30 noisy scenes per angle (2 mrad / 2 mm camera noise, 10 poses): Tsai's RMS rotation
#: error is 1.4x Park's at 178 deg, 2.5x at 179.5 deg and 9x at 179.8 deg; with larger noise
#: the bad region widens, so the warning starts well before it.
TSAI_SINGULAR_MARGIN_DEG = 10.0
_COS_HALF_TURN_LIMIT = float(np.cos(np.radians(180.0 - TSAI_SINGULAR_MARGIN_DEG)))
#: Methods without Tsai's singular point, named in its warning.
NON_SINGULAR_METHODS = ("park", "horaud", "andreff", "daniilidis")


@dataclass(frozen=True)
class Fit:
    """How well an X explains a set of motions.

    Attributes
    ----------
    rms_residual_deg : float
        RMS angle between ``R_A R_X`` and ``R_X R_B`` over the motions.
    angle_consistency_deg : float
        RMS of ``|theta_A - theta_B|``: the noise level of the motions, independent of X.
    gap_quartile_deg : float
        Upper quartile of ``|theta_A - theta_B|``: what a quarter of the motions reach, whatever
        a bad pose or two does to the others.
    largest_rotation_deg : float
        Largest gripper rotation ``theta_A`` among the motions.
    median_rotation_deg : float
        Median gripper rotation ``theta_A``: the scale the angle gaps are judged against when
        the input is read in other ways (:mod:`axxb_cv._input_mistakes`).
    """

    rms_residual_deg: float
    angle_consistency_deg: float
    gap_quartile_deg: float = 0.0
    largest_rotation_deg: float = 180.0
    median_rotation_deg: float = 180.0

    @property
    def fits(self) -> bool:
        """Whether X explains the motions as well as their own angle consistency allows."""
        return not (self.rms_residual_deg > max(FIT_RATIO * self.angle_consistency_deg, FIT_MIN_DEG))

    @property
    def consistent(self) -> bool:
        """Whether the motions rotate the gripper and the camera by the same angles.

        A motion and its conjugate ``A = X B X^-1`` turn by the same angle, so when a quarter
        of the motions differ by more than :data:`GAP_MAX_DEG` no X can fit the data (while a
        large residual with consistent angles points to a convention: :attr:`fits`).
        """
        return not self.gap_quartile_deg > GAP_MAX_DEG


def check_pairs(n: int) -> np.ndarray:
    """The pose pairs the checks use: consecutive ones and ones half a recording apart.

    ``(i, i + 1)`` and ``(i, i + n // 2)``: about ``1.5 n`` motions, O(n), with both short and
    long baselines so that a slowly moving recording still rotates between some of them.
    """
    return np.stack(_check_pair_indices(n), axis=1)


@functools.lru_cache(maxsize=32)
def _check_pair_indices(n: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`check_pairs` as read-only ``(i, j)`` arrays, cached: every calibration checks."""
    half = max(n // 2, 2)
    far = max(n - half, 0)
    i = np.concatenate([np.arange(n - 1), np.arange(far)])
    j = i + np.repeat(np.array([1, half]), [n - 1, far])
    i.flags.writeable = False
    j.flags.writeable = False
    return i, j


def pose_fit(G: np.ndarray, C: np.ndarray, X: np.ndarray, pairs) -> Fit:
    """:class:`Fit` of ``X`` on the motions of the pose pairs ``pairs``, from the poses directly.

    The rotation residuals of :func:`axxb_cv._residuals.motion_residuals` and the angle gaps of
    the diagnostics, on ``PoseMotions(G, C, pairs)``, without forming the motions: the check runs after every calibration and must cost little beside the solve.
    Every angle is a chord: a rotation ``R`` turns by ``2 asin(|R - I|_F / (2 sqrt 2))``, and
    the norms needed are differences of per-pose matrices (norms are invariant under
    rotations): ``|R_A - I| = |R_Gi - R_Gj|``, ``|R_B - I| = |R_Cj - R_Ci|``, and the residual
    ``|R_A R_X - R_X R_B| = |Y_i - Y_j|`` with ``Y = R_G R_X R_C``, constant where X fits.

    Parameters
    ----------
    G, C : ndarray, shape (n, 4, 4)
        The poses as the solver took them.
    X : ndarray, shape (4, 4)
    pairs : ndarray of int, shape (m, 2), or a tuple ``(i, j)`` of two (m,) arrays

    Returns
    -------
    Fit
        The RMS angle between ``R_A R_X`` and ``R_X R_B`` and the RMS gap between the
        rotation angles of ``A`` and ``B`` (degrees).
    """
    return rotation_fit(G[:, :3, :3], C[:, :3, :3], np.asarray(X, dtype=float)[:3, :3], pairs)


def rotation_fit(RG: np.ndarray, RC: np.ndarray, RX: np.ndarray, pairs) -> Fit:
    """:func:`pose_fit` from the poses' rotations alone (it needs nothing else).

    Parameters
    ----------
    RG, RC : ndarray, shape (n, 3, 3)
        Rotations of the poses ``G_i`` and ``C_i``.
    RX : ndarray, shape (3, 3)
        Rotation of X.
    pairs : ndarray of int, shape (m, 2), or a tuple ``(i, j)`` of two (m,) arrays

    Returns
    -------
    Fit
    """
    i, j = (pairs[:, 0], pairs[:, 1]) if isinstance(pairs, np.ndarray) else pairs
    n, m = len(RG), len(i)
    # Per pose the rows of R_G, R_C and Y side by side (n, 27): only norms of differences are
    # needed, so any fixed flattening serves; the differences are one product.
    Y = RG.reshape(3 * n, 3).dot(RX).reshape(n, 3, 3) @ RC
    P = np.concatenate([RG, RC, Y], axis=1).reshape(n, 27)
    if n <= _DIFFERENCE_PRODUCT_MAX_POSES:
        D = _difference_matrix(n, i, j).dot(P).reshape(m, 3, 9)
    else:
        D = (P[i] - P[j]).reshape(m, 3, 9)
    half_chord = np.sqrt(np.square(D, out=D).dot(_HALF_CHORD_SQ))
    # halves of [angle A, angle B, residual] (m, 3), then of [gap A - B, residual] (m, 2),
    # whose sums of squares are the diagonal of one Gram product
    halves = np.arcsin(np.minimum(half_chord, 1.0, out=half_chord))
    theta = halves.dot(_GAP_RESIDUAL)
    (gap_sq, _), (_, res_sq) = theta.T.dot(theta).tolist()
    return Fit(math.degrees(2.0 * math.sqrt(res_sq / m)), math.degrees(2.0 * math.sqrt(gap_sq / m)),
               math.degrees(2.0 * upper_quartile(np.abs(theta[:, 0]))),
               math.degrees(2.0 * float(halves[:, 0].max())),
               math.degrees(2.0 * median(halves[:, 0])))


# |R - I|_F / (2 sqrt 2) = sin(theta / 2): the half chord of a rotation's angle.
_HALF_CHORD = 0.5 / math.sqrt(2.0)
_HALF_CHORD_SQ = np.full(9, _HALF_CHORD ** 2)  # sums the 9 squares of a chord, scaled
_GAP_RESIDUAL = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0]])
# Up to this many poses the differences P[i] - P[j] are one product with an (m, n) matrix of
# +-1 (cheaper than two gathers for a few dozen rows); beyond, that matrix grows as n^2.
_DIFFERENCE_PRODUCT_MAX_POSES = 64


def _difference_matrix(n: int, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """``D (m, n)`` with ``D @ P = P[i] - P[j]``; cached for the fixed check pairs."""
    ci, cj = _check_pair_indices(n)
    if i is ci and j is cj:
        return _check_difference_matrix(n)
    return _pair_difference_matrix(n, i, j)


def _pair_difference_matrix(n: int, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    D = np.zeros((len(i), n))
    rows = np.arange(len(i))
    D[rows, i] += 1.0
    D[rows, j] -= 1.0
    return D


@functools.lru_cache(maxsize=32)
def _check_difference_matrix(n: int) -> np.ndarray:
    D = _pair_difference_matrix(n, *_check_pair_indices(n))
    D.flags.writeable = False
    return D


def _park_fit(G, C, pairs) -> Fit | None:
    from .solvers import solve  # the registry imports this package's solvers lazily

    try:
        X = solve(PoseMotions(G, C, pairs), "park")
    except HandEyeError:
        return None
    return pose_fit(G, C, X, pairs)


def _turned_fit(G, C, pairs, R_start, method) -> Fit | None:
    """``method`` in a camera frame turned so that X is near the identity (:func:`solve_in_turned_frame`)."""
    try:
        X = solve_in_turned_frame(PoseMotions(G, C, pairs), R_start, method)
    except HandEyeError:
        return None
    return pose_fit(G, C, X, pairs)


def solve_in_turned_frame(motions: PoseMotions, R_start, method) -> np.ndarray:
    """``method`` on a camera frame turned by ``R_start^T``, then turned back.

    With ``Q = R_start^T`` (as a rotation-only transform), ``C'_i = Q^T C_i`` gives the motions
    ``B' = Q^T B Q`` and ``A (X Q) = (X Q) B'``: the method solves for ``X' = X Q``, which is
    near the identity when ``R_start`` is near ``R_X``, far from a 180-degree singularity of
    its parameterisation (Tsai's); ``X = X' Q^T``.
    """
    from .solvers import solve

    Q = np.eye(4)
    Q[:3, :3] = np.asarray(R_start).T
    X_rot = solve(motions.with_camera_turned(R_start), method)
    return X_rot @ Q.T


def half_turn_singularity_note(R_X: np.ndarray, method: str = "tsai") -> str | None:
    """A warning when X rotates within :data:`TSAI_SINGULAR_MARGIN_DEG` of 180 deg.

    For the methods registered with ``singular_at_half_turn`` (Tsai's).
    """
    R_X = np.asarray(R_X, dtype=float)
    # cos(angle) = (trace - 1) / 2 decides at once for all but a sliver around the threshold,
    # where the accurate angle (and the message's) is computed.
    if 0.5 * (float(R_X[0, 0]) + float(R_X[1, 1]) + float(R_X[2, 2]) - 1.0) \
            > _COS_HALF_TURN_LIMIT + 1e-9:
        return None
    angle = float(np.degrees(geo.rotation_angle(R_X[None])[0]))
    if angle <= 180.0 - TSAI_SINGULAR_MARGIN_DEG:
        return None
    return _half_turn_message(method, f"X rotates by {angle:.1f} deg")


def _half_turn_message(method: str, what: str) -> str:
    return (f"{_display(method)} method is near its singular point: {what}, and its "
            "parameterisation (Tsai's modified Rodrigues vector tan(theta/2) n) is infinite at "
            "180 deg (a camera mounted upside down about one axis), so its answer can be far "
            "off; use a method without that point: " + ", ".join(NON_SINGULAR_METHODS))


def _display(method: str) -> str:
    """``"tsai"`` -> ``"Tsai's"``."""
    return method.replace("_", " ").title() + "'s"


def explain_misfit(G: np.ndarray, C: np.ndarray, X: np.ndarray, method: str, *,
                   api: str = "cv2", setup: str = "eye_in_hand") -> str | None:
    """A warning naming the probable cause when ``X`` does not explain the motions.

    Parameters
    ----------
    G, C : ndarray, shape (n, 4, 4)
        The poses as the solver took them (``G`` gripper2base eye-in-hand, base2gripper
        eye-to-hand; ``C`` target2cam), input length unit.
    X : ndarray, shape (4, 4)
        The calibrated transform, input length unit.
    method : str
    api : {"cv2", "pythonic"}
        Which entry point the fix is phrased for: ``calibrateHandEye``'s arguments or
        ``calibrate_hand_eye``'s ``setup=``.
    setup : str
        The pythonic entry's setup (for ``api="pythonic"``).

    Returns
    -------
    str or None
        None when X fits; otherwise the cause and the fix, or, when no alternative fits
        either, a plain statement of the misfit.
    """
    n = len(G)
    if n < 3:
        return None
    # Only the first fit runs after every calibration (a few batched products on the poses,
    # pose_fit); the alternatives are tried when it fails.
    fit = pose_fit(G, C, X, _check_pair_indices(n))
    if fit.fits:
        return None
    pairs = check_pairs(n)
    seen = (f"X does not fit the motions: RMS rotation residual {fit.rms_residual_deg:.3g} deg, "
            f"while the motions' own angle consistency is {fit.angle_consistency_deg:.2g} deg RMS")
    if get_method(method).singular_at_half_turn:
        alt = _turned_fit(G, C, pairs, _park_rotation(G, C, pairs), method)
        if alt is not None and alt.fits:
            return _half_turn_message(method, "its answer does not fit the motions, while its own "
                                      "equations in a turned camera frame do")
    # Inverting the robot poses and inverting the camera poses explain the same motions
    # (with G_i X C_i = Y, inv(C) makes the motions fit X' = Y once G is inverted too), so
    # one fit names both causes.
    inverted_G = _park_fit(geo.se3_inverse(G), C, pairs)
    if inverted_G is not None and inverted_G.fits:
        camera = "R_target2cam/t_target2cam" if api == "cv2" else "T_target2cam"
        if api == "cv2":
            fix = ("for eye-to-hand (camera fixed, target on the gripper) pass base2gripper, the "
                   "inverse of the robot's gripper2base poses, as R_gripper2base/t_gripper2base "
                   "and read the result as cam2base; for eye-in-hand pass gripper2base")
        else:
            other = "eye_to_hand" if setup == "eye_in_hand" else "eye_in_hand"
            fix = (f"pass setup={other!r} (T_gripper2base is always gripper2base; "
                   "calibrate_hand_eye inverts it itself for eye-to-hand)")
        return (f"{seen}; with the robot poses inverted it does: probably the wrong setup - {fix}; "
                f"or {camera} holds cam2target (the camera's pose in the target frame), "
                "whose inverse is wanted")
    return (f"{seen} - check the setup (eye-in-hand vs eye-to-hand) and that the poses are "
            "gripper2base and target2cam, not their inverses")


def _park_rotation(G, C, pairs) -> np.ndarray:
    from .solvers import solve

    try:
        return solve(PoseMotions(G, C, pairs), "park")[:3, :3]
    except HandEyeError:
        return np.eye(3)
