"""The pythonic robot-world entry point: :func:`calibrate_robot_world_hand_eye` and its result.

The counterpart for ``A_i X = Z B_i`` (:mod:`axxb_cv.robot_world`) of :mod:`axxb_cv._api`: 4x4
poses in, :class:`RobotWorldResult` out, with per-pose residuals, the covariance of X and Z,
and the diagnostics (also issued as :class:`~axxb_cv.errors.HandEyeWarning`).  The methods are
the registry's robot-world rows (:mod:`axxb_cv.registry`), run by
:func:`axxb_cv.solvers.solve_robot_world`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from . import geometry as geo
from .errors import HandEyeError, DegenerateMotionError, HandEyeWarning
from ._warning_context import warn
from ._motions import translation_rms
from ._residuals import ResidualSummary
from ._robot_world_constants import robot_world_method_name
from ._robot_world_diagnostics import answer_notes, failure_notes
from ._robot_world_uncertainty import closed_form_covariance, pose_residuals
from .solvers import solve_robot_world
from ._validation import as_transform_batch, check_pose_count

__all__ = ["RobotWorldResult", "calibrate_robot_world_hand_eye"]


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
        (mapped from the hand-eye frames, :func:`axxb_cv.robot_world.inverse_covariance`), or
        for a closed form its first-order (sandwich) covariance,
        :func:`axxb_cv.robot_world.closed_form_covariance`.
    diagnostics : list of str
        Plain-language warnings (poses that no X, Z fits and their probable cause, notes of the
        solver); empty when nothing looks wrong.
    extras : dict
        What the method reported beside X and Z.
    undetermined : list of str
        What the poses did not determine, in plain words; ``[]`` for a general robot.  For a
        robot that rotates about one axis only or only translates, the camera's offset from
        the gripper along that axis (all of it for a gantry) and the base's offset from the
        world by the same amount come from ``Z_prior`` (or zero), and :attr:`covariance` gives
        them infinite variance; ``extras["restricted"]`` holds the
        :class:`~axxb_cv.restricted_motions.RestrictedRobotWorld`.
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
    undetermined: list = field(default_factory=list)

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
                                   estimate_scale: bool = False, Z_prior: ArrayLike | None = None,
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
        ``"li"``, ``"dornaika_horaud"``; or their constants (or a method registered with
        ``problem="robot_world"``, :func:`axxb_cv.registry.register_method`).
    Z_prior : array_like, shape (4, 4), optional
        A nominal gripper2cam (from CAD or a ruler), used only where the poses cannot
        determine X and Z: for a robot that rotates about one axis only (SCARA, palletising
        arms) or only translates (a gantry) the camera's offset from the gripper along the axis
        (all of it for a gantry) is taken from ``inv(Z_prior)``, the rest solved by maximum
        likelihood (:func:`axxb_cv.restricted_motions.calibrate_restricted_robot_world`), and
        ``result.undetermined`` says what was not determined.  Without it: zero, with a
        warning.  General robots ignore it.
    estimate_scale : bool, default False
        True (maximum likelihood): the camera measures ``lambda`` times the robot's lengths (a
        monocular sensor); X and Z are then in the robot's unit, and
        :attr:`RobotWorldResult.scale` is ``lambda``.
    **options
        The method's own options (:func:`axxb_cv.solvers.solve_robot_world`); e.g.
        ``pose_covariances=`` (n, 6, 6) or ``robot_rotation_noise=`` for maximum likelihood.
        An unknown one raises.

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
    if estimate_scale:
        options = dict(options, estimate_scale=True)
    try:
        X, Z, extras = solve_robot_world(A, B, name, **options)
    except DegenerateMotionError as exc:
        restricted = _restricted_result(A, B, name, Z_prior)
        if restricted is not None:
            for line in restricted.diagnostics:
                warn(line, HandEyeWarning, stacklevel=2)
            return restricted
        notes = failure_notes(A, B, "pythonic")
        if not notes:
            raise
        raise DegenerateMotionError("; ".join([str(exc)] + notes)) from exc
    if "scale" in extras:
        # The camera's lengths in the robot's unit, where X and Z are: residuals and checks
        # then see what the model fits.
        A = A.copy()
        A[:, :3, 3] /= extras["scale"]
    r, t_hat = pose_residuals(A, B, X, Z)
    if "covariance_XZ" in extras:
        cov = extras["covariance_XZ"]
    else:
        # The translation rows (Li's) weigh e_i by w / (its length unit) against the rotation
        # rows; without them the rotations come from the rotations alone.
        weight = (extras["translation_weight"] / translation_rms(A[:, :3, 3], B[:, :3, 3])
                  if "translation_weight" in extras else 0.0)
        cov = closed_form_covariance(A, B, X, Z, weight)
    notes = answer_notes(A, B, Z, name, "pythonic")
    notes += [line for line in extras.get("notes", ()) if line not in notes]
    result = RobotWorldResult(
        X=X, Z=Z, method=name, n_poses=n,
        rotation_residuals_deg=np.degrees(np.linalg.norm(r[:, :3], axis=1)),
        translation_residuals=np.linalg.norm(r[:, 3:], axis=1),
        covariance=cov, diagnostics=notes, extras=extras)
    for line in notes:
        warn(line, HandEyeWarning, stacklevel=2)
    return result


def _restricted_result(A, B, name: str, Z_prior) -> RobotWorldResult | None:
    """X and Z of a robot that rotates about one axis only or only translates, or None.

    None when the poses are of neither class (the general solvers' error then stands).
    """
    from .restricted_motions import calibrate_restricted_robot_world

    try:
        fit = calibrate_restricted_robot_world(A, B, Z_prior=Z_prior)
    except HandEyeError:
        return None
    what = "rotate about one axis only" if fit.kind == "single_axis" else "only translate"
    notes = []
    if name != "maximum_likelihood":
        notes.append(f"the robot's motions {what}, which {name!r} cannot solve: X and Z are the "
                     "maximum-likelihood estimate of what they determine (axxb_cv.restricted_motions)")
    if Z_prior is None:
        notes.append(f"the robot's motions {what}: {'; '.join(fit.undetermined)} - not "
                     f"determined by them; {fit.convention}")
    notes += list(fit.weak)
    r, _ = pose_residuals(A, B, fit.X, fit.Z)
    return RobotWorldResult(
        X=fit.X, Z=fit.Z, method=name, n_poses=len(A),
        rotation_residuals_deg=np.degrees(np.linalg.norm(r[:, :3], axis=1)),
        translation_residuals=np.linalg.norm(r[:, 3:], axis=1),
        covariance=fit.covariance, diagnostics=notes,
        extras={"restricted": fit, "motion_class": fit.kind},
        undetermined=list(fit.undetermined))
