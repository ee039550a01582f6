"""From images to X: calibration targets, detection, per-view PnP and the reprojection-error
refinement (:func:`calibrate_hand_eye_from_images`).

Detection and PnP need OpenCV (the ``[vision]`` extra; an environment's own ``cv2`` with
its ``aruco`` module is used as it is).
"""
from ._boards import Board, parse_board
from ._calibrate import (ImageCalibrationResult, calibrate_hand_eye_from_images,
                        calibrate_robot_world_hand_eye_from_images)
from ._detection import Detection, detect_views
from ._intrinsics import Intrinsics, estimate_intrinsics, read_intrinsics

__all__ = ["Board", "parse_board", "calibrate_hand_eye_from_images", "ImageCalibrationResult",
           "calibrate_robot_world_hand_eye_from_images",
           "Detection", "detect_views", "Intrinsics", "read_intrinsics", "estimate_intrinsics"]
