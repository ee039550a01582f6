"""What the robot-world entry points say about poses and answers: the hand-eye checks, read
for ``A_i X = Z B_i``.

``A_i X = Z B_i`` is ``G_i inv(Z) C_i = inv(X)`` with ``G_i = inv(B_i)`` (gripper2base) and
``C_i = A_i`` (:mod:`axxb_cv.robot_world`): the checks of :mod:`axxb_cv._diagnostics` apply to
that hand-eye view as they are, with ``X_he = inv(Z)``, and name the robot-world arguments
(``api="cv2"``: ``R_base2gripper``, ``R_world2cam``; ``"pythonic"``: ``T_base2gripper``,
``T_world2cam``).  Used by :func:`axxb_cv.calibrateRobotWorldHandEye` and
:func:`axxb_cv.calibrate_robot_world_hand_eye`.
"""
from __future__ import annotations

from . import geometry as geo
from ._consistency import check_pairs, pose_fit
from ._diagnostics import check_answer
from ._diagnostics import failure_notes as hand_eye_failure_notes
from .errors import HandEyeError
from ._motions import PoseMotions
from .solvers import solve

__all__ = ["answer_notes", "failure_notes", "misfit_note"]


def misfit_note(A, B, Z, api: str) -> str | None:
    """A warning naming the probable cause when ``inv(Z)`` does not explain the poses' motions.

    The hand-eye check of :mod:`axxb_cv._consistency` on ``G = inv(B)``, ``C = A``: a motion and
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


def answer_notes(A, B, Z, name: str, api: str, rotations=(None, None)) -> list[str]:
    """What the hand-eye checks (:func:`axxb_cv._diagnostics.check_answer`) find wrong with Z."""
    motions, tG, tC = _as_hand_eye(A, B)
    return check_answer(motions, tG, tC, geo.se3_inverse(Z), name, api=api,
                        rotation_arguments=rotations, names=_argument_names(api),
                        misfit_note=lambda: misfit_note(A, B, Z, api), robot_inverted=True)


def failure_notes(A, B, api: str, rotations=(None, None)) -> list[str]:
    """:func:`axxb_cv._diagnostics.failure_notes` for robot-world poses that a method refused."""
    motions, tG, tC = _as_hand_eye(A, B)
    return hand_eye_failure_notes(motions, tG, tC, api=api, rotation_arguments=rotations,
                                  names=_argument_names(api))
