"""Unchanged OpenCV code, run through axxb_cv with patch_cv2().

The function below is what existing code looks like: it calls cv2.calibrateHandEye and
catches cv2.error.  After axxb_cv.patch_cv2() it gets axxb_cv's answers, and degenerate data
raise an error that its `except cv2.error:` still catches (OpenCV itself would return NaN or
the identity without a word).
"""
import json
from pathlib import Path

import numpy as np

try:
    import cv2
except ImportError:  # the plugin needs OpenCV: pip install "axxb-cv[opencv]"
    raise SystemExit("this example needs OpenCV (pip install \"axxb-cv[opencv]\")")

import axxb_cv


def legacy_calibration(R_g2b, t_g2b, R_t2c, t_t2c):
    """Existing code that must not be edited."""
    try:
        return cv2.calibrateHandEye(R_g2b, t_g2b, R_t2c, t_t2c, method=cv2.CALIB_HAND_EYE_PARK)
    except cv2.error as exc:
        return f"calibration failed: {exc}"


recording = json.loads((Path(__file__).resolve().parent.parent / "sample_data" / "eye_in_hand.json").read_text())
G, C = np.array(recording["T_gripper2base"]), np.array(recording["T_target2cam"])
args = (G[:, :3, :3], G[:, :3, 3], C[:, :3, :3], C[:, :3, 3])

axxb_cv.patch_cv2()
try:
    assert cv2.calibrateHandEye is axxb_cv.calibrateHandEye
    R, t = legacy_calibration(*args)
    assert np.allclose(t.ravel(), np.array(recording["X_true"])[:3, 3], atol=5e-3)

    # Motions that all rotate about one axis cannot determine X: OpenCV's Park returns NaN,
    # ours raises DegenerateMotionError, which is a cv2.error.
    axis_only = [cv2.Rodrigues(np.array([0.0, 0.0, a]))[0] for a in (0.1, 0.5, 0.9, 1.3)]
    message = legacy_calibration(axis_only, [np.zeros(3)] * 4, axis_only, [np.zeros(3)] * 4)
    assert isinstance(message, str) and "parallel" in message, message
    print(message)
    assert cv2.CALIB_HAND_EYE_KRONECKER == axxb_cv.CALIB_HAND_EYE_KRONECKER   # new constants
finally:
    axxb_cv.unpatch_cv2()
assert cv2.calibrateHandEye is not axxb_cv.calibrateHandEye
print("patch_cv2: unchanged cv2 code got axxb_cv's answers and errors; unpatch_cv2 restored OpenCV's")
