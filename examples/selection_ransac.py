"""Robust calibration: RANSAC over the dual-quaternion method drops a corrupted pose."""
import json
from pathlib import Path

import numpy as np

import axxb_cv
from axxb_cv import geometry
from axxb_cv.selection import DualQuaternionRANSAC, diagnose

recording = json.loads((Path(__file__).resolve().parent.parent / "sample_data" / "eye_in_hand.json").read_text())
G = np.array(recording["T_gripper2base"])
C = np.array(recording["T_target2cam"])
X_true = np.array(recording["X_true"])

# Corrupt pose 7 as a mis-detected target would: a 40-degree flip of the camera pose.
C_bad = C.copy()
flip = np.eye(4)
flip[:3, :3] = geometry.so3_exp(np.radians(40.0) * np.array([1.0, 0.0, 0.0]))
C_bad[7] = flip @ C_bad[7]

plain = axxb_cv.calibrate_hand_eye(G, C_bad, method="park")
robust = axxb_cv.calibrate_hand_eye(G, C_bad, method="park", select="ransac", random_state=0)
err = lambda r: np.linalg.norm(r.t - X_true[:3, 3])
print(f"plain Park: {1000 * err(plain):.1f} mm off; with RANSAC: {1000 * err(robust):.2f} mm off")
print("outlier poses:", robust.extras["selection"]["outlier_poses"])
assert robust.extras["selection"]["outlier_poses"] == [7]
assert err(robust) < 5e-3 < err(plain)

# The estimator itself, on relative motions (scikit-learn's contract: fit returns self).
A = np.linalg.inv(G[1:]) @ G[:-1]
B = C_bad[1:] @ np.linalg.inv(C_bad[:-1])
ransac = DualQuaternionRANSAC(random_state=0).fit(A, B)
assert not ransac.inlier_mask_[6] and not ransac.inlier_mask_[7]   # the two motions with pose 7
print(diagnose(A, B))
