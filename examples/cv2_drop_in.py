"""The drop-in: axxb_cv.calibrateHandEye where cv2.calibrateHandEye was.

Reads the bundled eye-in-hand recording (20 poses, metres) and calibrates it with the five
methods OpenCV ships, then checks the answer against the recording's ground truth and, when
OpenCV is installed, against cv2's own answer.
"""
import json
from pathlib import Path

import numpy as np

import axxb_cv

recording = json.loads((Path(__file__).resolve().parent.parent / "sample_data" / "eye_in_hand.json").read_text())
G = np.array(recording["T_gripper2base"])      # gripper2base, (20, 4, 4)
C = np.array(recording["T_target2cam"])        # target2cam, what cv2.solvePnP gives
X_true = np.array(recording["X_true"])         # cam2gripper

for method in (axxb_cv.CALIB_HAND_EYE_TSAI, axxb_cv.CALIB_HAND_EYE_PARK, axxb_cv.CALIB_HAND_EYE_HORAUD,
               axxb_cv.CALIB_HAND_EYE_ANDREFF, axxb_cv.CALIB_HAND_EYE_DANIILIDIS):
    # Lists of (3, 3) rotations and (3, 1) translations, exactly as OpenCV code passes them.
    R, t = axxb_cv.calibrateHandEye([g[:3, :3] for g in G], [g[:3, 3:] for g in G],
                                    [c[:3, :3] for c in C], [c[:3, 3:] for c in C], method=method)
    angle = np.degrees(np.arccos(np.clip((np.trace(R.T @ X_true[:3, :3]) - 1) / 2, -1, 1)))
    shift = np.linalg.norm(t.ravel() - X_true[:3, 3])
    print(f"{axxb_cv.METHOD_NAMES[method]:>10}: {angle:.3f} deg, {1000 * shift:.2f} mm from the truth")
    assert R.shape == (3, 3) and t.shape == (3, 1)
    assert angle < 0.5 and shift < 5e-3, (method, angle, shift)

try:
    import cv2
except ImportError:
    print("OpenCV is not installed: skipped the comparison with cv2")
else:
    args = (G[:, :3, :3], G[:, :3, 3], C[:, :3, :3], C[:, :3, 3])
    R_ours, t_ours = axxb_cv.calibrateHandEye(*args, method=axxb_cv.CALIB_HAND_EYE_PARK)
    R_cv2, t_cv2 = cv2.calibrateHandEye(*args, method=cv2.CALIB_HAND_EYE_PARK)
    assert np.allclose(R_ours, R_cv2, atol=1e-9) and np.allclose(t_ours, t_cv2, atol=1e-9)
    print("Park: the same answer as cv2.calibrateHandEye to 1e-9")
