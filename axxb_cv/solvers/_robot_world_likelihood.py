"""Robot-world maximum likelihood: X and Z of ``A_i X = Z B_i`` by the hand-eye maximum likelihood.

``A_i X = Z B_i`` (eq. 1 of :mod:`axxb_cv.robot_world`) is the hand-eye loop ``G_i X' C_i = Y'``
of :mod:`axxb_cv.solvers._maximum_likelihood` with ``G_i = inv(B_i)`` (gripper2base), ``C_i =
A_i`` (target2cam), ``X' = inv(Z)`` (cam2gripper) and ``Y' = inv(X)`` (target2base): X and Z
jointly from the absolute poses, each pose's residual weighted by its (given or estimated)
noise.  The hand-eye solver is the registry's (:func:`axxb_cv.solvers.solve_full`), with its
options.
"""
from __future__ import annotations

import numpy as np

from .. import geometry as geo
from ..errors import InvalidInputError
from .._motions import PoseMotions
from ..registry import get_method
from . import _keywords, solve_full

__all__ = ["solve_maximum_likelihood"]


def _options() -> tuple:
    """The hand-eye maximum likelihood's keyword options that robot-world calibration passes on."""
    allowed = _keywords(get_method("maximum_likelihood").load(), 1)[2]
    return tuple(k for k in allowed if k != "setup")


def solve_maximum_likelihood(A, B, **options):
    """Joint maximum likelihood of X and Z, by the hand-eye maximum likelihood.

    ``A_i X = Z B_i`` is ``G_i X' C_i = Y'`` with ``G_i = inv(B_i)``, ``C_i = A_i``,
    ``X' = inv(Z)`` and ``Y' = inv(X)`` (module notes), which
    :func:`axxb_cv.solvers._maximum_likelihood.solve_maximum_likelihood` solves with the noise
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
        by :func:`axxb_cv.robot_world.inverse_covariance` applied blockwise (with the
        cross-covariance).

    Raises
    ------
    InvalidInputError
        For ``setup`` (the mapping fixes it) or an option the solver does not take.
    """
    if "setup" in options:
        raise InvalidInputError(
            "setup is not an option of robot-world calibration: A_i X = Z B_i fixes it (the "
            "robot noise is a twist error of the gripper pose, gripper frame)")
    allowed = _options()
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
