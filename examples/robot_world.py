"""Robot-world / hand-eye calibration, A X = Z B: the target's pose in the base is wanted too.

The camera on the gripper sees a target whose place in the robot base is unknown.  From the
absolute poses, `calibrateRobotWorldHandEye` (cv2's signature) gives base2world and
gripper2cam; the pythonic entry also gives residuals and the 12x12 covariance, and
`cam2gripper` is the hand-eye answer.
"""
import json
from pathlib import Path

import numpy as np

import axxb_cv

recording = json.loads((Path(__file__).resolve().parent.parent / "sample_data" / "eye_in_hand.json").read_text())
G = np.array(recording["T_gripper2base"])      # gripper2base, metres
C = np.array(recording["T_target2cam"])        # target2cam = world2cam: the target is the world
base2gripper = np.linalg.inv(G)

# cv2's form: rotations and translations per pose; returns base2world and gripper2cam.
R_b2w, t_b2w, R_g2c, t_g2c = axxb_cv.calibrateRobotWorldHandEye(
    C[:, :3, :3], C[:, :3, 3], base2gripper[:, :3, :3], base2gripper[:, :3, 3],
    method=axxb_cv.CALIB_ROBOT_WORLD_HAND_EYE_SHAH)
print("gripper2cam (Shah):\n", np.round(np.c_[R_g2c, t_g2c], 4))

# The pythonic entry, maximum likelihood by default.
result = axxb_cv.calibrate_robot_world_hand_eye(C, base2gripper)
print(result)
X_true = np.array(recording["X_true"])         # cam2gripper
assert np.allclose(result.cam2gripper[:3, 3], X_true[:3, 3], atol=5e-3)
assert np.allclose(np.linalg.inv(result.Z)[:3, :3], X_true[:3, :3], atol=5e-3)
assert result.covariance.shape == (12, 12)
# The target in the base frame (base2world inverted) is the hand-eye problem's other transform.
hand_eye = axxb_cv.calibrate_hand_eye(G, C)
assert np.allclose(np.linalg.inv(result.X), hand_eye.Y, atol=1e-6)
