"""Eye-to-hand (camera fixed, target on the gripper): OpenCV's rule and the pythonic setup=.

With cv2.calibrateHandEye (and its drop-in), pass base2gripper -- the inverse of the robot
poses -- in the gripper2base slots, and read the result as cam2base.  Passing gripper2base
instead is the most common mistake: the answer is far off, and axxb_cv says so.
"""
import json
import warnings
from pathlib import Path

import numpy as np

import axxb_cv
from axxb_cv import geometry

recording = json.loads((Path(__file__).resolve().parent.parent / "sample_data" / "eye_to_hand.json").read_text())
T_gripper2base = np.array(recording["T_gripper2base"])
T_target2cam = np.array(recording["T_target2cam"])
cam2base = np.array(recording["X_true"])

T_base2gripper = geometry.se3_inverse(T_gripper2base)
R, t = axxb_cv.calibrateHandEye(T_base2gripper[:, :3, :3], T_base2gripper[:, :3, 3],
                                T_target2cam[:, :3, :3], T_target2cam[:, :3, 3], method="park")
assert np.linalg.norm(t.ravel() - cam2base[:3, 3]) < 5e-3

result = axxb_cv.calibrate_hand_eye(T_gripper2base, T_target2cam, setup="eye_to_hand")
assert np.linalg.norm(result.t - cam2base[:3, 3]) < 5e-3
print("cam2base:\n", result.X.round(4))

# The mistake: gripper2base where base2gripper belongs.  The façade keeps cv2's answer but warns.
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    axxb_cv.calibrateHandEye(T_gripper2base[:, :3, :3], T_gripper2base[:, :3, 3],
                             T_target2cam[:, :3, :3], T_target2cam[:, :3, 3], method="park")
notes = [str(w.message) for w in caught if issubclass(w.category, axxb_cv.HandEyeWarning)]
assert notes and "base2gripper" in notes[0], notes
print("the mix-up is reported:", notes[0][:120], "...")
