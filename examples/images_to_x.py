"""From images to X: detect the board, PnP per view, refine on the reprojection error.

The bundled sample (sample_data/images, written by sample_data/make_images.py): 16 views of a
9x6 marker chessboard with 20 mm squares, seen by a camera on the gripper, with the robot's
gripper2base poses in mm and the camera's intrinsics in an OpenCV FileStorage file.
"""
import json
from pathlib import Path

import numpy as np

import axxb_cv
from axxb_cv import geometry
from axxb_cv.association import read_poses
from axxb_cv.vision import read_intrinsics

folder = Path(__file__).resolve().parent.parent / "sample_data" / "images"
truth = json.loads((folder / "truth.json").read_text())
robot = read_poses(folder / "robot.csv")              # gripper2base, mm
camera = read_intrinsics(folder / "intrinsics.yaml")   # camera_matrix, distortion_coefficients

result = axxb_cv.calibrate_hand_eye_from_images(
    folder, robot.T, "chessboard:9x6:20:markers",
    camera_matrix=camera.camera_matrix, dist_coeffs=camera.dist_coeffs, workers=0)
print(result)
print("cam2gripper:\n", result.X.round(4))
print(f"reprojection RMS {result.reprojection_rms_px:.3f} px over {len(result.views_used)} views;",
      f"expected error at {result.expected_error['distance']:.0f} mm:",
      f"{result.expected_error['translation']:.3f} mm, {result.expected_error['rotation_deg']:.4f} deg")

# Against the generator's truth: the error is within a few standard errors of the result's own.
error = geometry.se3_log(geometry.se3_inverse(np.array(truth["X"])) @ result.X)
rotation_deg, translation_mm = np.degrees(np.linalg.norm(error[:3])), np.linalg.norm(error[3:])
print(f"error against the truth: {rotation_deg:.4f} deg, {translation_mm:.3f} mm")
assert rotation_deg < 0.1 and translation_mm < 1.0, (rotation_deg, translation_mm)
assert len(result.views_used) == 16 and result.reprojection_rms_px < 0.2
