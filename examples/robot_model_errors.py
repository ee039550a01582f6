"""A robot whose kinematic model is slightly wrong: tell maximum likelihood how wrong.

An arm's reported poses come from its nominal DH model; the real arm differs by fractions of a
millimetre and hundredths of a degree per link.  Those errors are not noise: every pose moves
by a smooth function of its joints, and X comes out biased by more than its covariance says.
Given the model's uncertainty (`robot_error_modes`, here from the joint angles and DH
tolerances with `dh_error_modes`), maximum likelihood weighs the poses by their correlated
errors: X improves and its covariance covers the error.

Simulated UR5 recordings of 15 stations with a perturbed DH model (0.5 mm, 0.05 deg) and
anisotropic camera noise; the truth is known, so the error can be compared with the predicted
standard deviation.
"""
import warnings

import numpy as np

import axxb_cv
from axxb_cv import geometry
from axxb_cv.synthetic import dh_error_modes, rig_scene

errors = {"default": [], "with robot_error_modes": []}
z_scores = {"default": [], "with robot_error_modes": []}
for seed in range(20):
    scene = rig_scene(15, robot_noise="kinematic", camera_noise="anisotropic", random_state=seed)
    info = scene.noise_model
    modes = dh_error_modes(info["joint_angles"], length_sigma=info["dh_length_sigma"],
                           angle_sigma=info["dh_angle_sigma"],
                           joint_offset_sigma=info["dh_angle_sigma"])
    for name, options in (("default", {}), ("with robot_error_modes", {"robot_error_modes": modes})):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam, **options)
        xi = geometry.se3_log(geometry.se3_inverse(scene.X_true) @ result.X)   # X's error
        errors[name].append(1e3 * np.linalg.norm(xi[3:]))
        z_scores[name].append(xi / np.sqrt(np.diag(result.covariance)))

for name in errors:
    rms_z = np.sqrt(np.mean(np.square(z_scores[name])))
    print(f"{name:24s} median translation error {np.median(errors[name]):.2f} mm, "
          f"error / predicted std (RMS over the six components) {rms_z:.2f}")
# The covariance that knows the model's uncertainty is honest (about 1); the default is not.
assert np.sqrt(np.mean(np.square(z_scores["with robot_error_modes"]))) < 1.6
assert np.sqrt(np.mean(np.square(z_scores["default"]))) > 1.6
assert np.median(errors["with robot_error_modes"]) < np.median(errors["default"])
