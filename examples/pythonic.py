"""The pythonic entry: calibrate_hand_eye on 4x4 poses, with residuals, covariance and diagnostics."""
import json
from pathlib import Path

import numpy as np

import axxb_cv

recording = json.loads((Path(__file__).resolve().parent.parent / "sample_data" / "eye_in_hand.json").read_text())
T_gripper2base = np.array(recording["T_gripper2base"])
T_target2cam = np.array(recording["T_target2cam"])
X_true = np.array(recording["X_true"])

result = axxb_cv.calibrate_hand_eye(T_gripper2base, T_target2cam)    # maximum likelihood
print(result)
sigma = np.sqrt(np.diag(result.covariance))        # [omega (rad), v (m)]
print("1-sigma rotation (deg):", np.degrees(sigma[:3]).round(4), " translation (mm):", (1000 * sigma[3:]).round(3))
error_t = np.linalg.norm(result.t - X_true[:3, 3])
assert result.X.shape == (4, 4) and result.covariance.shape == (6, 6)
assert error_t < 5 * np.linalg.norm(sigma[3:]) + 1e-4, error_t
assert result.rms_rotation_deg < 1.0 and not result.diagnostics, result.diagnostics

# Every method of the library through the same call; relative motions through solve_axxb.
park = axxb_cv.calibrate_hand_eye(T_gripper2base, T_target2cam, method="park", pairs="consecutive")
A = np.linalg.inv(T_gripper2base[1:]) @ T_gripper2base[:-1]       # inv(G_j) G_i
B = T_target2cam[1:] @ np.linalg.inv(T_target2cam[:-1])           # C_j inv(C_i)
X = axxb_cv.solve_axxb(A, B, method="park")
assert np.allclose(X, park.X, atol=1e-9)
print("available methods:", ", ".join(axxb_cv.available_methods()))
