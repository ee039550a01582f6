"""axxb_cv: hand-eye calibration (AX = XB).

A drop-in replacement for ``cv2.calibrateHandEye`` (same signature, inputs, constants and
answers; faster, being vectorised over the motions where OpenCV loops over pairs, see
``benchmarks/bench_opencv.py``; named errors instead of silent identity or NaN results), a
pythonic entry point with residuals and diagnostics, and the solvers of the literature behind
one API; and the same for robot-world/hand-eye calibration ``A_i X = Z B_i``
(``calibrateRobotWorldHandEye``, ``calibrate_robot_world_hand_eye``, :mod:`axxb_cv.robot_world`).

Conventions: ``T_gripper2base`` maps gripper coordinates to base coordinates (OpenCV's
names); motions satisfy ``A_i X = X B_i``; eye-in-hand ``A_ij = inv(G_j) G_i``,
``B_ij = C_j inv(C_i)``, ``X = cam2gripper``; quaternions are (w, x, y, z); se(3) vectors are
``[omega, v]``.

Throughout the package, "the review" is [1]_, and "the review, section N, eq. M" refers to
its sections and equations; its notation is followed where the code allows.

References
----------
.. [1] Q. Ma and G. S. Chirikjian, "Review of Methods for Solving AX=XB Sensor Calibration
   Problem", book chapter, Robot and Protein Kinematics Laboratory, The Johns Hopkins
   University (undated manuscript; its latest references are from 2015).
"""
from .constants import *  # noqa: F401,F403  (the method constants)
from .constants import METHOD_NAMES
from .errors import DegenerateMotionError, HandEyeError, HandEyeWarning, InvalidInputError
from ._opencv import calibrateHandEye, patch_cv2, unpatch_cv2
from .robot_world import (  # noqa: F401  (A X = Z B; its constants are listed below)
    CALIB_ROBOT_WORLD_HAND_EYE_DORNAIKA_HORAUD,
    CALIB_ROBOT_WORLD_HAND_EYE_LI,
    CALIB_ROBOT_WORLD_HAND_EYE_MAXIMUM_LIKELIHOOD,
    CALIB_ROBOT_WORLD_HAND_EYE_SHAH,
    ROBOT_WORLD_METHOD_NAMES,
    RobotWorldResult,
    calibrate_robot_world_hand_eye,
    calibrateRobotWorldHandEye,
)
from ._api import HandEyeResult, calibrate_hand_eye, solve_axxb
from .registry import available_methods, register_method, unregister_method
from . import metrics  # noqa: F401  (axxb_cv.metrics: the review's error metrics)
from .vision import (Board, ImageCalibrationResult, calibrate_hand_eye_from_images,
                     calibrate_robot_world_hand_eye_from_images)

__version__ = "0.1.0"


def __getattr__(name):
    # OnlineHandEye is a scikit-learn estimator: importing sklearn.base takes several times as
    # long as the rest of the package, so its module is loaded on first use.
    if name == "OnlineHandEye":
        from ._online import OnlineHandEye

        return OnlineHandEye
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

__all__ = [
    "calibrateHandEye", "patch_cv2", "unpatch_cv2",
    "calibrate_hand_eye", "solve_axxb", "HandEyeResult", "OnlineHandEye", "metrics",
    "HandEyeError", "InvalidInputError", "DegenerateMotionError", "HandEyeWarning", "METHOD_NAMES",
    "available_methods", "register_method", "unregister_method",
    "calibrateRobotWorldHandEye", "calibrate_robot_world_hand_eye", "RobotWorldResult",
    "ROBOT_WORLD_METHOD_NAMES",
    "calibrate_hand_eye_from_images", "ImageCalibrationResult", "Board",
    "calibrate_robot_world_hand_eye_from_images",
] + [name for name in dir() if name.startswith(("CALIB_HAND_EYE_", "CALIB_ROBOT_WORLD_HAND_EYE_"))]
