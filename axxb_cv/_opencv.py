"""The OpenCV-compatible façade: ``calibrateHandEye``, ``calibrateRobotWorldHandEye`` and the
``cv2`` plugin.

``calibrateHandEye`` has ``cv2.calibrateHandEye``'s signature, inputs, defaults and outputs,
gives its answers (to 1e-9) for the five methods OpenCV ships, and raises a named error
where OpenCV returns the identity or NaN.  ``calibrateRobotWorldHandEye`` does the same for
``cv2.calibrateRobotWorldHandEye`` (``A_i X = Z B_i``, :mod:`axxb_cv.robot_world`): Shah's
answers are OpenCV's, Li's on exact data, and a named error where OpenCV returns zero matrices
or an arbitrary answer.  ``patch_cv2()`` puts both into the ``cv2`` module for code that cannot
be edited.  Both take the method constants of their problem's registry rows
(:mod:`axxb_cv.registry`), OpenCV's values for OpenCV's methods.
"""
from __future__ import annotations


import numpy as np

from . import geometry as geo
from ._validation import as_pose_arguments, check_pose_count
from ._consistency import check_pairs, half_turn_singularity_note
from ._diagnostics import check_answer, failure_notes
from .constants import CALIB_HAND_EYE_TSAI
from .registry import Kind, Problem, constant_name, get_method, method_name, methods
from .errors import DegenerateMotionError, HandEyeWarning
from ._warning_context import warn
from ._motions import PoseMotions
from ._optional_dependencies import require_extra
from ._pairs import single_threaded_blas
from ._robot_world_constants import CALIB_ROBOT_WORLD_HAND_EYE_SHAH, robot_world_method_name
from ._robot_world_diagnostics import answer_notes as robot_world_answer_notes
from ._robot_world_diagnostics import failure_notes as robot_world_failure_notes
from .solvers import solve, solve_robot_world

__all__ = ["calibrateHandEye", "calibrateRobotWorldHandEye", "patch_cv2", "unpatch_cv2"]


def calibrateHandEye(R_gripper2base, t_gripper2base, R_target2cam, t_target2cam,
                     R_cam2gripper=None, t_cam2gripper=None, method=CALIB_HAND_EYE_TSAI):
    """Hand-eye calibration with ``cv2.calibrateHandEye``'s interface.

    Parameters
    ----------
    R_gripper2base, t_gripper2base : sequence or ndarray
        Per pose ``i``, the rotation (3x3 matrix or rotation vector of shape (3,), (3, 1),
        (1, 3)) and translation ((3,), (3, 1), (1, 3)) of gripper2base ``G_i``, which maps
        gripper coordinates to robot-base coordinates.  Lists, tuples or stacked arrays; any
        float dtype.  For eye-to-hand, pass base2gripper (``inv(G_i)``) here and read the
        result as cam2base: OpenCV's own rule.
    R_target2cam, t_target2cam : sequence or ndarray
        The same for target2cam ``C_i`` (target coordinates to camera coordinates).
    R_cam2gripper, t_cam2gripper : ndarray, optional
        Output arrays, as in OpenCV: when given as float64 arrays of shape (3, 3) and (3, 1)
        they are filled in place and returned.
    method : int or str
        ``CALIB_HAND_EYE_TSAI`` (default, as in OpenCV), ``_PARK``, ``_HORAUD``, ``_ANDREFF``,
        ``_DANIILIDIS``, or their lower-case names.

    Returns
    -------
    R_cam2gripper : ndarray, shape (3, 3), float64
        A proper rotation (orthonormal to 1e-12, det +1).
    t_cam2gripper : ndarray, shape (3, 1), float64
        In the unit of the input translations.

    Notes
    -----
    Motions are formed from all pairs ``i < j`` as OpenCV does,
    ``A_ij = inv(G_j) G_i`` and ``B_ij = C_j inv(C_i)``, but never materialised: the sums
    the closed forms need are computed from per-pose quantities, O(n) or O(n^2) in BLAS
    blocks instead of OpenCV's per-pair loops.  Andreff and Daniilidis work in normalised
    length units, so unlike OpenCV's they give the same rotation, and 1000x the translation,
    for data in millimetres as in metres.

    Raises
    ------
    InvalidInputError
        Wrong shapes or lengths, fewer than 3 poses, NaN or inf, matrices that are not
        rotations, an unknown method (OpenCV silently returns the identity).
    DegenerateMotionError
        The motions cannot determine X: pure translations, parallel rotation axes, too few
        informative motions for Tsai (OpenCV logs and returns the identity), or a method whose
        closed form breaks down (OpenCV returns NaN); the message adds what the checks find on
        Park's answer (units, disagreeing angles and their cause).
    TypeError
        For non-numeric inputs.

    Warns
    -----
    HandEyeWarning
        With OpenCV's answer still returned, whenever the call can tell that it is wrong or
        poorly determined, each message naming the probable causes: gripper and camera
        lengths in different units (with the factor); all rotations small; rotation axes
        nearly parallel; motions whose rotation angles disagree, so that no X fits (rotation
        vectors in degrees or Euler angles - tried and named when they explain the data -
        poses paired out of order or shifted by one, poses from different recordings); angles
        that agree but an X that does not fit them (the robot poses inverted for the setup -
        the common eye-to-hand mistake - or the camera poses inverted); and for Tsai when X
        rotates by nearly 180 deg, the singular point of its parameterisation.  The checks
        use the check motions' rotation fit and per-pose sums
        (:func:`axxb_cv._diagnostics.check_answer`); a right call gives none.
    """
    name = method_name(method)
    spec = get_method(name)
    (RG, tG), (RC, tC) = as_pose_arguments(
        (R_gripper2base, R_target2cam), (t_gripper2base, t_target2cam),
        (("R_gripper2base", "t_gripper2base"), ("R_target2cam", "t_target2cam")))
    check_pose_count({"R_gripper2base": len(RG), "t_gripper2base": len(tG),
                      "R_target2cam": len(RC), "t_target2cam": len(tC)}, minimum=3)
    # A correspondence-free method forms each stream's motions from its own consecutive
    # poses (all pairs of a recording do not scatter about one mean); every other method uses
    # all pairs i < j, as OpenCV does.
    n = len(RG)
    correspondence_free = spec.kind is Kind.SETS
    pairs = np.stack([np.arange(n - 1), np.arange(1, n)], axis=1) if correspondence_free else None
    # Large recordings' skinny products run on one BLAS thread (pairs.single_threaded_blas):
    # spread over busy cores they wait for each other, several times the single-threaded time.
    motions = PoseMotions.from_parts(RG, tG, RC, tC, pairs)
    rotations = (R_gripper2base, R_target2cam)
    with single_threaded_blas(n):
        try:
            X = solve(motions, name)
        except DegenerateMotionError as exc:
            # Wrong units or inconsistent data break some closed forms (cv2 returns NaN or an
            # error about a determinant there): say why if known.
            notes = failure_notes(motions, tG, tC, api="cv2", rotation_arguments=rotations)
            hint = _restricted_hint(RG, tG, RC, tC)
            notes += [hint] if hint else []
            if not notes:
                raise
            raise DegenerateMotionError("; ".join([str(exc)] + notes)) from exc
        # cv2's answer is kept; what is known to be wrong about it is said (HandEyeWarning).
        note = half_turn_singularity_note(X[:3, :3], name) if spec.singular_at_half_turn else None
        notes = check_answer(motions, tG, tC, X, name, api="cv2", rotation_arguments=rotations)
    if note:
        # Tsai's singular point explains a misfit better than the general causes do.
        notes = [line for line in notes if not line.startswith("X does not fit the motions:")] + [note]
    for line in notes:
        warn(line, HandEyeWarning, stacklevel=2)
    R = np.ascontiguousarray(X[:3, :3])
    t = np.ascontiguousarray(X[:3, 3:4])
    return _fill(R_cam2gripper, R), _fill(t_cam2gripper, t)


def _restricted_hint(RG, tG, RC, tC) -> str | None:
    """Where to go when the robot rotates about one axis only or only translates.

    Judged on the check motions (about ``1.5 n``, :func:`axxb_cv._consistency.check_pairs`):
    forming all ``n (n - 1) / 2`` motions of a large recording on this error path would cost
    memory quadratic in the poses.
    """
    from .restricted_motions import restricted_motion_hint

    i, j = check_pairs(len(RG)).T
    G = geo.make_transform(RG, tG)
    C = geo.make_transform(RC, tC)
    return restricted_motion_hint(geo.se3_inverse(G[j]) @ G[i], C[j] @ geo.se3_inverse(C[i]))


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
        notes = robot_world_failure_notes(A, B, "cv2", rotations)
        if not notes:
            raise
        raise DegenerateMotionError("; ".join([str(exc)] + notes)) from exc
    for note in robot_world_answer_notes(A, B, Z, name, "cv2", rotations):
        warn(note, HandEyeWarning, stacklevel=2)
    return (_fill(R_base2world, np.ascontiguousarray(X[:3, :3])),
            _fill(t_base2world, np.ascontiguousarray(X[:3, 3:4])),
            _fill(R_gripper2cam, np.ascontiguousarray(Z[:3, :3])),
            _fill(t_gripper2cam, np.ascontiguousarray(Z[:3, 3:4])))


def _fill(out, value):
    """``out`` filled with ``value`` when it can hold it (cv2's output arrays), else ``value``."""
    if isinstance(out, np.ndarray) and out.shape == value.shape and out.dtype == np.float64 \
            and out.flags.writeable:
        out[...] = value
        return out
    return value


# ---------------------------------------------------------------- the cv2 plugin
_SAVED: dict = {}
# The functions patch_cv2 replaces; a cv2 without one of them gets it, and loses it again.
_MISSING = object()


def _functions():
    return {"calibrateHandEye": calibrateHandEye,
            "calibrateRobotWorldHandEye": calibrateRobotWorldHandEye}


def _constant_names():
    for problem in Problem:
        for method in methods(problem):
            yield constant_name(method), method.code


def patch_cv2():
    """Make ``cv2.calibrateHandEye`` run :func:`calibrateHandEye`, and
    ``cv2.calibrateRobotWorldHandEye`` :func:`calibrateRobotWorldHandEye`.

    Unchanged code that calls them then gets our answers and errors, and the new method
    constants (``cv2.CALIB_HAND_EYE_KRONECKER``, ``cv2.CALIB_ROBOT_WORLD_HAND_EYE_DORNAIKA_HORAUD``,
    ...) exist on ``cv2``.  Calling it twice is harmless; :func:`unpatch_cv2` restores OpenCV's
    own functions and constants.

    Raises
    ------
    InvalidInputError
        When OpenCV is not installed (the message names the ``pip install`` line).
    """
    require_extra("opencv", "patch_cv2()")
    import cv2

    functions = _functions()
    if "functions" not in _SAVED:
        _SAVED["functions"] = {k: getattr(cv2, k, _MISSING) for k in functions}
        _SAVED["constants"] = {k: getattr(cv2, k) for k, _ in _constant_names() if hasattr(cv2, k)}
    for k, f in functions.items():
        setattr(cv2, k, f)
    for k, v in _constant_names():
        setattr(cv2, k, v)
    return cv2


def unpatch_cv2():
    """Restore ``cv2.calibrateHandEye``, ``cv2.calibrateRobotWorldHandEye`` and OpenCV's
    constants, and remove the constants :func:`patch_cv2` added."""
    require_extra("opencv", "unpatch_cv2()")
    import cv2

    if "functions" not in _SAVED:
        return cv2
    for k, f in _SAVED.pop("functions").items():
        if f is not _MISSING:
            setattr(cv2, k, f)
        elif hasattr(cv2, k):
            delattr(cv2, k)
    saved = _SAVED.pop("constants")
    for k, _ in _constant_names():
        if k in saved:
            setattr(cv2, k, saved[k])
        elif hasattr(cv2, k):
            delattr(cv2, k)
    return cv2

