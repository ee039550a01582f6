"""The nonlinear (Horaud-Dornaika eq. 34) and maximum-likelihood solvers.

Exact recovery through every entry point, robustness to an outlier pose, degenerate data, and
the maximum-likelihood accuracy target against cv2's five methods on OpenCV's noisy scenes.
"""
from __future__ import annotations

import cv2
import numpy as np
import pytest

import axxb_cv
from axxb_cv import geometry as geo
from axxb_cv.geometry import so3_right_jacobian, so3_right_jacobian_inverse
from axxb_cv.solvers._nonlinear import solve_nonlinear
from axxb_cv.synthetic import (opencv_scene, parallel_axis_scene, pure_translation_scene,
                               random_scene)

from axxb_testing import assert_transform_close, relative_motions, transform_errors

SETUPS = ["eye_in_hand", "eye_to_hand"]
# Exact data: the optimisers stop at rounding level; 1e-6 deg and 1e-6 relative translation
# is the contract, far above the ~1e-13 they reach and far below any noise effect.
ROT_TOL_DEG = 1e-6
TRANS_RTOL = 1e-6

EXACT = dict(rot_deg=ROT_TOL_DEG, rel_trans=TRANS_RTOL)


def _cv2_X(R, t):
    return geo.make_transform(R, np.ravel(t))


# ----------------------------------------------------------------- small Jacobians
@pytest.mark.parametrize("angle", [0.0, 1e-5, 0.3, 2.5])
def test_so3_right_jacobian_first_order_and_inverse(angle):
    rng = np.random.default_rng(4)
    axis = rng.normal(size=3)
    w = angle * axis / np.linalg.norm(axis)
    d = 1e-7 * rng.normal(size=3)
    Jr = so3_right_jacobian(w)
    # exp(w + d) = exp(w) exp(J_r d) + O(|d|^2): |d|^2 ~ 1e-14.
    np.testing.assert_allclose(geo.so3_exp(w + d), geo.so3_exp(w) @ geo.so3_exp(Jr @ d), atol=1e-13)
    np.testing.assert_allclose(Jr @ so3_right_jacobian_inverse(w), np.eye(3), atol=1e-12)


# ----------------------------------------------------------------- exact recovery
@pytest.mark.parametrize("setup", SETUPS)
@pytest.mark.parametrize("rotation_term", ["axis", "quaternion"])
def test_nonlinear_exact_through_all_entry_points(setup, rotation_term):
    scene = random_scene(10, setup=setup, max_angle_deg=40, random_state=7)
    result = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam,
                                        method="nonlinear", setup=setup,
                                        rotation_term=rotation_term)
    assert_transform_close(result.X, scene.X_true, **EXACT)
    R, t = axxb_cv.calibrateHandEye(*scene.cv2_args(), method=axxb_cv.CALIB_HAND_EYE_NONLINEAR)
    assert_transform_close(_cv2_X(R, t), scene.X_true, **EXACT)
    A, B = relative_motions(scene, "consecutive")
    X = axxb_cv.solve_axxb(A, B, method="nonlinear", rotation_term=rotation_term)
    assert_transform_close(X, scene.X_true, **EXACT)


@pytest.mark.parametrize("setup", SETUPS)
@pytest.mark.parametrize("pairs", ["all", "consecutive"])
def test_maximum_likelihood_exact(setup, pairs):
    scene = random_scene(9, setup=setup, max_angle_deg=40, random_state=8)
    result = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam,
                                        method="maximum_likelihood", setup=setup, pairs=pairs)
    assert_transform_close(result.X, scene.X_true, **EXACT)
    R, t = axxb_cv.calibrateHandEye(*scene.cv2_args(),
                                    method=axxb_cv.CALIB_HAND_EYE_MAXIMUM_LIKELIHOOD)
    assert_transform_close(_cv2_X(R, t), scene.X_true, **EXACT)
    assert result.extras["Y"].shape == (4, 4)
    assert result.extras["covariance"].shape == (6, 6)


@pytest.mark.parametrize("setup", ["eye_in_hand", "eye_to_hand"])
def test_maximum_likelihood_Y_is_the_other_fixed_transform(setup):
    # target2base eye-in-hand, target2gripper (the marker on the gripper) eye-to-hand, in
    # millimetres here: both fixed transforms come back in the input's unit.
    scene = random_scene(9, setup=setup, max_angle_deg=40, scale=1000.0, random_state=8)
    result = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam, setup=setup,
                                        method="maximum_likelihood")
    Y = result.Y
    np.testing.assert_array_equal(Y, result.extras["Y"])
    # The rotation of Y does not depend on the centring; exact data: rounding.
    assert geo.rotation_distance_deg(Y[:3, :3], scene.Y_true[:3, :3]) < 1e-9
    # Its translation is in the input's unit and frames, like X's.
    np.testing.assert_allclose(Y[:3, 3], scene.Y_true[:3, 3], atol=1e-6)
    assert axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam, setup=setup,
                                      method="park").Y is None


def test_solve_axxb_rejects_maximum_likelihood():
    scene = random_scene(6, random_state=1)
    A, B = relative_motions(scene, np.array([(0, 1), (1, 2), (2, 3)]))
    with pytest.raises(axxb_cv.InvalidInputError, match="absolute poses.*calibrate_hand_eye"):
        axxb_cv.solve_axxb(A, B, method="maximum_likelihood")


def test_units_do_not_change_the_answer():
    # Metres and millimetres: same rotation, 1000x translation; noise levels in the user's unit.
    m = random_scene(12, rotation_noise=1e-3, translation_noise=1e-3, random_state=2)
    mm = random_scene(12, rotation_noise=1e-3, translation_noise=1.0, scale=1000.0, random_state=2)
    for method, kw_m, kw_mm in [("nonlinear", {}, {}),
                                ("maximum_likelihood", {}, {}),
                                ("maximum_likelihood",
                                 dict(rotation_noise=1e-3, translation_noise=1e-3),
                                 dict(rotation_noise=1e-3, translation_noise=1.0))]:
        a = axxb_cv.calibrate_hand_eye(m.T_gripper2base, m.T_target2cam, method=method, **kw_m)
        b = axxb_cv.calibrate_hand_eye(mm.T_gripper2base, mm.T_target2cam, method=method, **kw_mm)
        # Same normalised problem up to rounding of the scaled inputs (~1e-13 relative).
        np.testing.assert_allclose(b.R, a.R, atol=1e-9)
        np.testing.assert_allclose(b.t, 1000.0 * a.t, rtol=1e-8, atol=1e-8)


def test_maximum_likelihood_estimates_the_noise():
    # 40 poses: 120 components per block, so the estimated sigma is within ~7 % (1 sd).
    scene = random_scene(40, rotation_noise=2e-3, translation_noise=2e-3, random_state=3)
    result = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam,
                                        method="maximum_likelihood")
    sig_r, sig_t = result.extras["noise"]
    assert abs(sig_r / 2e-3 - 1) < 0.2, sig_r
    assert abs(sig_t / 2e-3 - 1) < 0.2, sig_t     # in the input's unit
    assert 1 < result.extras["n_fits"] <= 8


def _park_and_nonlinear_rms_deg(seeds):
    """RMS rotation errors (deg) of cv2's Park and of eq. 34 over OpenCV's noisy scenes."""
    park, nonlinear = [], []
    for seed in seeds:
        scene = opencv_scene(10, noise=True, random_state=seed)
        R, t = cv2.calibrateHandEye(*scene.cv2_args(), method=cv2.CALIB_HAND_EYE_PARK)
        park.append(transform_errors(_cv2_X(R, t), scene.X_true)[0])
        res = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam,
                                         method="nonlinear")
        nonlinear.append(transform_errors(res.X, scene.X_true)[0])
    return np.sqrt(np.mean(np.square(park))), np.sqrt(np.mean(np.square(nonlinear)))


@pytest.mark.slow
def test_nonlinear_does_not_degrade_its_park_start():
    # On noisy data eq. 34 with its defaults is at least as accurate as Park over 40 trials;
    # 5 % slack.  Tuned on seeds 0-39 (measured RMS 0.169 vs 0.180 deg; over seeds 0-99 0.169
    # vs 0.186); runs on the held-out seeds 1000-1039 (measured 0.134 vs 0.169 deg).
    park, nonlinear = _park_and_nonlinear_rms_deg(range(1000, 1040))
    assert nonlinear < 1.05 * park, (nonlinear, park)


# ----------------------------------------------------------------- robustness
def _outlier_shifts_deg(seed):
    """How far one outlier pose moves the rotation estimate, per (method, loss), in degrees."""
    scene = random_scene(15, rotation_noise=1e-3, translation_noise=1e-3, random_state=seed)
    C = scene.T_target2cam.copy()
    # Pose 4 off by 5.7 deg and 5 cm: a mis-detected target.
    C[4, :3, :3] = geo.so3_exp(np.array([0.0, 0.1, 0.0])) @ C[4, :3, :3]
    C[4, :3, 3] += np.array([0.05, 0.0, 0.0])
    shifts = {}
    for method in ("nonlinear", "maximum_likelihood"):
        for loss in ("linear", "huber", "cauchy"):
            clean = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam,
                                               method=method, loss=loss)
            spoilt = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, C, method=method, loss=loss)
            shifts[method, loss] = transform_errors(spoilt.X, clean.X)[0]
    return shifts


# Ratio bounds of the robust losses' shift to the linear loss's.  Tuned on seeds 0-5
# (measured, nonlinear: linear 0.80-1.40 deg, huber 0.24-0.67 (ratio <= 0.66), cauchy
# 0.09-0.34 (ratio <= 0.38); maximum likelihood: linear 0.14-0.44 deg (0.85-1.67 with
# un-centred poses), huber ratio <= 0.61, cauchy <= 0.24).  With the weights of eq. 34
# estimated from the residuals, on the held-out seeds 1000-1003, measured: nonlinear linear
# 0.06-0.57 deg, huber ratio <= 0.71, cauchy <= 0.17; maximum likelihood (camera-frame
# residuals) linear 0.17-0.44 deg, huber <= 0.54, cauchy <= 0.05.
ROBUST_RATIO = {("nonlinear", "cauchy"): 0.5, ("nonlinear", "huber"): 0.8,
                ("maximum_likelihood", "cauchy"): 0.35, ("maximum_likelihood", "huber"): 0.75}


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1000, 1001, 1002, 1003])
def test_robust_loss_limits_an_outlier_pose(seed):
    shifts = _outlier_shifts_deg(seed)
    for (method, loss), bound in ROBUST_RATIO.items():
        ratio = shifts[method, loss] / shifts[method, "linear"]
        assert ratio < bound, (method, loss, ratio)


def test_invalid_options_raise():
    scene = random_scene(6, random_state=1)
    args = (scene.T_gripper2base, scene.T_target2cam)
    with pytest.raises(axxb_cv.InvalidInputError, match="loss"):
        axxb_cv.calibrate_hand_eye(*args, method="nonlinear", loss="l7")
    with pytest.raises(axxb_cv.InvalidInputError, match="rotation_noise"):
        axxb_cv.calibrate_hand_eye(*args, method="maximum_likelihood", rotation_noise=-1.0)
    with pytest.raises(axxb_cv.InvalidInputError, match="lambda"):
        axxb_cv.calibrate_hand_eye(*args, method="nonlinear", lambda1=0.0, lambda2=0.0)


# ----------------------------------------------------------------- degenerate data
@pytest.mark.parametrize("method", ["nonlinear", "maximum_likelihood"])
@pytest.mark.parametrize("make", [parallel_axis_scene, pure_translation_scene])
@pytest.mark.parametrize("setup", SETUPS)
def test_degenerate_data_is_solved_for_what_it_determines(method, make, setup):
    # The solver refuses (test_nonlinear_solver_itself_refuses_degenerate_motions);
    # calibrate_hand_eye then solves what the motions determine and names the rest.
    scene = make(10, setup=setup, random_state=1)
    with pytest.warns(axxb_cv.HandEyeWarning, match="not determined"):
        result = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam,
                                            method=method, setup=setup)
    assert result.undetermined
    np.testing.assert_allclose(result.R, scene.X_true[:3, :3], atol=1e-9)


@pytest.mark.parametrize("make", [parallel_axis_scene, pure_translation_scene])
def test_nonlinear_solver_itself_refuses_degenerate_motions(make):
    # Called directly, without the registry's pre-check.
    scene = make(10, random_state=1)
    A, B = relative_motions(scene, "consecutive")
    with pytest.raises(axxb_cv.DegenerateMotionError):
        solve_nonlinear(A, B)
    with pytest.raises(axxb_cv.DegenerateMotionError, match="at least 2"):
        solve_nonlinear(A[:1], B[:1])


# ----------------------------------------------------------------- the accuracy target
# Tuned on the scenes of seeds 0-99; the tests run on the held-out seeds 1000-1099.
ML_TUNING_SEEDS = range(100)
ML_SEEDS = range(1000, 1100)


def _rms_table(eye_to_hand, seeds=ML_SEEDS):
    """RMS rotation (deg) and translation errors over OpenCV's noisy scenes, per method."""
    errors = {m: [] for m in ["ml", 0, 1, 2, 3, 4]}
    setup = "eye_to_hand" if eye_to_hand else "eye_in_hand"
    for seed in seeds:
        scene = opencv_scene(10, eye_to_hand=eye_to_hand, noise=True, random_state=seed)
        res = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam,
                                         method="maximum_likelihood", setup=setup)
        errors["ml"].append(transform_errors(res.X, scene.X_true))
        for code in range(5):
            R, t = cv2.calibrateHandEye(*scene.cv2_args(), method=code)
            errors[code].append(transform_errors(_cv2_X(R, t), scene.X_true))
    return {m: np.sqrt(np.mean(np.square(e), axis=0)) for m, e in errors.items()}


@pytest.mark.slow
def test_maximum_likelihood_accuracy_target_eye_in_hand():
    # The target: RMS errors 1.5x (rotation) and 1.3x (translation) below the best of cv2's
    # five methods over 100 trials (camera noise 2 mrad on the rotation vector, 5 mm).
    # Measured on the tuning seeds 0-99: ML 0.0917 deg, 0.00939; best cv2 0.1785 deg
    # (Andreff), 0.01436 (Horaud): ratios 1.95 and 1.53.  On the held-out seeds 1000-1099:
    # ML 0.0832 deg, 0.00981; best cv2 0.1702 deg, 0.01522 (both Andreff): ratios 2.04 and 1.55.
    rms = _rms_table(eye_to_hand=False)
    best_rot = min(rms[c][0] for c in range(5))
    best_trans = min(rms[c][1] for c in range(5))
    assert best_rot / rms["ml"][0] >= 1.5, (best_rot, rms["ml"])
    assert best_trans / rms["ml"][1] >= 1.3, (best_trans, rms["ml"])


@pytest.mark.slow
def test_maximum_likelihood_accuracy_eye_to_hand():
    # Eye-to-hand the robot poses carry noise too (1 mrad, 1 mm), which the default trusts;
    # measured on the tuning seeds 0-99: ML 0.1088 deg, 0.01088 vs the best cv2 0.1431 deg,
    # 0.01248 (both Daniilidis): ratios 1.32 and 1.15.  On the held-out seeds 1000-1099:
    # ML 0.1032 deg, 0.01073 vs 0.1369 deg, 0.01256 (Daniilidis): ratios 1.33 and 1.17.
    # Asserted with some slack: better than every cv2 method.
    rms = _rms_table(eye_to_hand=True)
    best_rot = min(rms[c][0] for c in range(5))
    best_trans = min(rms[c][1] for c in range(5))
    assert best_rot / rms["ml"][0] >= 1.2, (best_rot, rms["ml"])
    assert best_trans / rms["ml"][1] >= 1.05, (best_trans, rms["ml"])
