"""A SCARA robot and a gantry: calibrating what their motions determine.

A SCARA arm turns its tool about one (vertical) axis only: X's rotation and its translation
across that axis follow from the motions, its translation along the axis does not.  A gantry
only translates: X's rotation follows, its translation does not.  cv2.calibrateHandEye (and
its drop-in) cannot return a partial X, so they refuse; calibrate_hand_eye solves the
determined part, takes the rest from a nominal X (CAD, a ruler) and says what it took.
"""
import warnings

import numpy as np

import axxb_cv
from axxb_cv import geometry
from axxb_cv.synthetic import parallel_axis_scene, pure_translation_scene

z = np.array([0.0, 0.0, 1.0])
scara = parallel_axis_scene(20, axis=z, max_angle_deg=60, rotation_noise=1e-3,
                            translation_noise=1e-3, random_state=12)   # 1 mrad, 1 mm camera noise
X_true = scara.X_true

# The drop-in keeps cv2's behaviour -- no answer -- and its error says where to go.
try:
    axxb_cv.calibrateHandEye(*scara.cv2_args())
except axxb_cv.DegenerateMotionError as exc:
    assert "X_prior" in str(exc)
    print("calibrateHandEye:", str(exc)[:110], "...")

# A nominal X from CAD: right to a few millimetres, and its rotation is not even used.
X_cad = X_true.copy()
X_cad[:3, 3] += [0.004, -0.003, 0.005]
X_cad[:3, :3] = geometry.so3_exp(np.array([0.01, 0.0, -0.02])) @ X_cad[:3, :3]
with warnings.catch_warnings():
    warnings.simplefilter("error")          # nothing is left to warn about
    result = axxb_cv.calibrate_hand_eye(scara.T_gripper2base, scara.T_target2cam, X_prior=X_cad)
print("undetermined:", result.undetermined)
angle = np.degrees(np.linalg.norm(geometry.so3_log(result.R.T @ X_true[:3, :3])))
error = result.t - X_true[:3, 3]
across = error - (error @ z) * z
assert angle < 0.3, angle                                  # the rotation: determined (~4 sd)
assert np.linalg.norm(across) < 2e-3, across               # across the axis too (~4 sd)
assert abs(result.t @ z - X_cad[:3, 3] @ z) < 1e-9         # along the axis: the CAD value
assert len(result.undetermined) == 1 and "rotation axis" in result.undetermined[0]
fit = result.extras["restricted"]
std_across = [1e3 * fit.std(u) for u in fit.basis.T[3:]]
print(f"rotation error {angle:.3f} deg, translation error across the axis "
      f"{1e3 * np.linalg.norm(across):.2f} mm (standard deviations {np.round(std_across, 2)} mm), "
      f"along it: the CAD value")

# A gantry: X's rotation from the translations alone; all of its translation from the prior.
gantry = pure_translation_scene(15, rotation_noise=1e-3, translation_noise=1e-3, random_state=8)
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    result = axxb_cv.calibrate_hand_eye(gantry.T_gripper2base, gantry.T_target2cam)
said = [str(w.message) for w in caught if issubclass(w.category, axxb_cv.HandEyeWarning)]
assert any("X_prior" in line for line in said), said   # without a prior: zero, and said so
angle = np.degrees(np.linalg.norm(geometry.so3_log(result.R.T @ gantry.X_true[:3, :3])))
assert angle < 0.5, angle
assert np.allclose(result.t, 0.0)
print(f"gantry: rotation error {angle:.3f} deg; undetermined: {result.undetermined}")
