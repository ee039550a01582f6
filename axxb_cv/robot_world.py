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

This is the hand-eye loop ``G_i X' C_i = Y'`` of :mod:`axxb_cv.solvers._maximum_likelihood` with
``G = inv(B)`` (gripper2base), ``C = A`` (target2cam), ``X' = inv(Z)`` (cam2gripper) and
``Y' = inv(X)`` (target2base): ``inv(Z)`` is the hand-eye answer.

Methods (``method=`` a constant or its name; the first two with OpenCV's values, ours from
100 as the hand-eye constants beyond OpenCV's), rows of the registry with
``problem="robot_world"`` (:mod:`axxb_cv.registry`; ``register_method(...,
problem="robot_world")`` adds one to both entry points), each solver in :mod:`axxb_cv.solvers`:

- ``CALIB_ROBOT_WORLD_HAND_EYE_SHAH`` (0, ``"shah"``), Shah 2013: the rotations from the SVD of
  ``sum_i R_Bi (x) R_Ai`` (eq. 4, :mod:`axxb_cv.solvers._shah`), then the translations by least
  squares (eq. 6, :mod:`axxb_cv.solvers._robot_world`).
- ``CALIB_ROBOT_WORLD_HAND_EYE_LI`` (1, ``"li"``), Li, Wang & Wu 2010: eqs. (2) and (3) stacked
  as one linear system in ``vec R_X, vec R_Z, t_X, t_Z`` (eq. 5, :mod:`axxb_cv.solvers._li`).
- ``CALIB_ROBOT_WORLD_HAND_EYE_DORNAIKA_HORAUD`` (100, ``"dornaika_horaud"``), Dornaika &
  Horaud 1998: the rotations as quaternions from a 4x4 SVD (eq. 7,
  :mod:`axxb_cv.solvers._dornaika_horaud`), then eq. (6).
- ``CALIB_ROBOT_WORLD_HAND_EYE_MAXIMUM_LIKELIHOOD`` (101, ``"maximum_likelihood"``): X and Z
  jointly from the absolute poses, each pose's residual weighted by its (given or estimated)
  noise: the hand-eye maximum likelihood on the mapped poses
  (:mod:`axxb_cv.solvers._robot_world_likelihood`).

Units: Shah, Dornaika-Horaud and maximum likelihood are unit-invariant by construction (lengths
enter linearly, or are normalised).  OpenCV's Li is not; ours is (:mod:`axxb_cv.solvers._li`):
identical to OpenCV's on exact data, unit-invariant on noisy data.

Where things are (the hand-eye structure): the cv2 façade :func:`calibrateRobotWorldHandEye`
in :mod:`axxb_cv._opencv`, the pythonic entry :func:`calibrate_robot_world_hand_eye` and
:class:`RobotWorldResult` in :mod:`axxb_cv._robot_world_api`, the dispatch
:func:`solve_robot_world` in :mod:`axxb_cv.solvers`, residuals and covariances in
:mod:`axxb_cv._robot_world_uncertainty`, the checks in :mod:`axxb_cv._robot_world_diagnostics`,
the constants in :mod:`axxb_cv._robot_world_constants`.  This module gathers the public names
(the solver functions ``solve_shah``, ... are read from the registry on first use).
"""
from __future__ import annotations

from ._opencv import calibrateRobotWorldHandEye
from .registry import Problem, get_method
from ._robot_world_api import RobotWorldResult, calibrate_robot_world_hand_eye
from ._robot_world_constants import (
    CALIB_ROBOT_WORLD_HAND_EYE_DORNAIKA_HORAUD,
    CALIB_ROBOT_WORLD_HAND_EYE_LI,
    CALIB_ROBOT_WORLD_HAND_EYE_MAXIMUM_LIKELIHOOD,
    CALIB_ROBOT_WORLD_HAND_EYE_SHAH,
    ROBOT_WORLD_METHOD_NAMES,
    robot_world_method_name,
)
from ._robot_world_uncertainty import closed_form_covariance, inverse_covariance, pose_residuals
from .solvers import solve_robot_world

__all__ = [
    "calibrateRobotWorldHandEye", "calibrate_robot_world_hand_eye", "RobotWorldResult",
    "solve_robot_world", "robot_world_method_name", "pose_residuals", "inverse_covariance",
    "closed_form_covariance", "solve_shah", "solve_li", "solve_dornaika_horaud",
    "solve_maximum_likelihood",
    "ROBOT_WORLD_METHOD_NAMES",
    "CALIB_ROBOT_WORLD_HAND_EYE_SHAH", "CALIB_ROBOT_WORLD_HAND_EYE_LI",
    "CALIB_ROBOT_WORLD_HAND_EYE_DORNAIKA_HORAUD", "CALIB_ROBOT_WORLD_HAND_EYE_MAXIMUM_LIKELIHOOD",
]

# The solvers' public names, loaded on first use from the registry's rows, as the entry points
# load them (``import axxb_cv`` imports no solver it does not call).
_SOLVERS = {"solve_shah": "shah", "solve_li": "li", "solve_dornaika_horaud": "dornaika_horaud",
            "solve_maximum_likelihood": "maximum_likelihood"}


def __getattr__(name: str):
    """The solver function of ``name`` (``solve_shah``, ...), from its registry row."""
    method = _SOLVERS.get(name)
    if method is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return get_method(method, Problem.ROBOT_WORLD).load()


def __dir__():
    """The module's names, the solvers' included."""
    return sorted(set(globals()) | set(_SOLVERS))
