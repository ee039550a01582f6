"""The silent wrong answers that remain are no longer silent.

- The most common eye-to-hand mistake (gripper2base passed where cv2 wants base2gripper)
  keeps cv2's answer through the façade but issues a HandEyeWarning naming the cause and the
  fix; ``calibrate_hand_eye`` with the wrong ``setup`` says the same through ``warnings``.
- Tsai's parameterisation is singular when X rotates by 180 deg: the façade keeps cv2's answer
  and warns; the pythonic entry re-solves in a turned frame and is accurate.
- Correct data give no warning.
"""
from __future__ import annotations

import warnings

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import axxb_cv
from axxb_cv import geometry as geo
from axxb_cv.errors import DegenerateMotionError, HandEyeWarning
from axxb_cv.synthetic import random_scene

OPENCV_METHODS = ["tsai", "park", "horaud", "andreff", "daniilidis"]


def _cv2_args(G, C):
    return G[:, :3, :3], G[:, :3, 3], C[:, :3, :3], C[:, :3, 3]


def _noisy(setup="eye_in_hand", seed=1, n=10):
    return random_scene(n, setup=setup, rotation_noise=1e-3, translation_noise=1e-3,
                        max_angle_deg=40, random_state=seed)


def _messages(record):
    return [str(w.message) for w in record if issubclass(w.category, HandEyeWarning)]


# --------------------------------------------------------------- the eye-to-hand mix-up
@pytest.mark.parametrize("method", OPENCV_METHODS)
@pytest.mark.parametrize("seed", [1, 2])
def test_facade_warns_on_gripper2base_given_for_eye_to_hand(method, seed):
    scene = _noisy("eye_to_hand", seed)
    args = _cv2_args(scene.T_gripper2base, scene.T_target2cam)   # the mistake: not inverted
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        try:
            R, t = axxb_cv.calibrateHandEye(*args, method=method)
        except DegenerateMotionError as exc:
            # A closed form that breaks on the inconsistent motions (cv2: NaN) says why.
            assert "base2gripper" in str(exc)
            return
    notes = _messages(record)
    assert len(notes) == 1, notes
    assert "base2gripper" in notes[0] and "cam2base" in notes[0]
    assert record[0].filename == __file__          # points at the caller's line
    # The façade keeps cv2's answer (Andreff and Daniilidis are unit-normalised and may
    # differ from cv2 on inconsistent data), except where cv2 returns a reflection: Park's
    # (M^T M)^-1/2 M^T has det -1 when det M < 0, and ours is the nearest proper rotation.
    if method in ("tsai", "park", "horaud"):
        R_cv, t_cv = cv2.calibrateHandEye(*args, method=getattr(cv2, f"CALIB_HAND_EYE_{method.upper()}"))
        if np.linalg.det(R_cv) > 0:
            np.testing.assert_allclose(R, R_cv, atol=1e-9)
            np.testing.assert_allclose(t, t_cv, atol=1e-9)
        else:
            assert method == "park" and np.linalg.det(R) > 0


@pytest.mark.parametrize("method", OPENCV_METHODS)
@pytest.mark.parametrize("setup", ["eye_in_hand", "eye_to_hand"])
def test_facade_is_silent_on_correct_input(method, setup):
    scene = _noisy(setup, 3)
    with warnings.catch_warnings():
        warnings.simplefilter("error", HandEyeWarning)
        R, _ = axxb_cv.calibrateHandEye(*scene.cv2_args(), method=method)
    assert geo.rotation_distance_deg(R, scene.R_true) < 1.0


@pytest.mark.parametrize("setup,wrong", [("eye_to_hand", "eye_in_hand"), ("eye_in_hand", "eye_to_hand")])
def test_calibrate_hand_eye_warns_on_the_wrong_setup(setup, wrong):
    scene = _noisy(setup, 4)
    with pytest.warns(HandEyeWarning, match=f"setup='{setup}'") as record:
        result = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam, setup=wrong,
                                            method="park")
    assert any(f"setup='{setup}'" in line for line in result.diagnostics)
    assert record[0].filename == __file__
    right = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam, setup=setup,
                                       method="park")
    assert not right.diagnostics


def test_inverted_camera_poses_are_named():
    # The motions cannot tell inverted camera poses from inverted robot poses (module
    # consistency), so the one warning names both.
    scene = _noisy("eye_in_hand", 5)
    C_inv = geo.se3_inverse(scene.T_target2cam)                 # cam2target given
    with pytest.warns(HandEyeWarning, match="R_target2cam/t_target2cam holds cam2target"):
        axxb_cv.calibrateHandEye(*_cv2_args(scene.T_gripper2base, C_inv), method="park")
    with pytest.warns(HandEyeWarning, match="T_target2cam holds cam2target"):
        axxb_cv.calibrate_hand_eye(scene.T_gripper2base, C_inv, method="park")


# --------------------------------------------------------------- Tsai's singular point
def _rotated_by(scene, theta_deg, axis=(0.3, -0.5, 0.8)):
    """The scene with the camera frame turned so that X rotates by ``theta_deg``."""
    axis = np.asarray(axis) / np.linalg.norm(axis)
    target = Rotation.from_rotvec(np.radians(theta_deg) * axis).as_matrix()
    Q = np.eye(4)
    Q[:3, :3] = scene.X_true[:3, :3].T @ target
    C = np.einsum("ba,nbc->nac", Q, scene.T_target2cam)          # Q^T C_i: B' = Q^T B Q
    return scene.T_gripper2base, C, scene.X_true @ Q


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_tsai_near_180_deg_warns_and_the_pythonic_entry_does_better(seed):
    scene = random_scene(10, rotation_noise=2e-3, translation_noise=2e-3, max_angle_deg=40,
                         random_state=seed)
    G, C, X = _rotated_by(scene, 179.9)
    with pytest.warns(HandEyeWarning, match="singular point"):
        R, t = axxb_cv.calibrateHandEye(*_cv2_args(G, C), method="tsai")
    R_cv, t_cv = cv2.calibrateHandEye(*_cv2_args(G, C), method=cv2.CALIB_HAND_EYE_TSAI)
    np.testing.assert_allclose(R, R_cv, atol=1e-9)            # cv2's answer, kept
    with pytest.warns(HandEyeWarning, match="singular point"):
        result = axxb_cv.calibrate_hand_eye(G, C, method="tsai")
    park = axxb_cv.calibrate_hand_eye(G, C, method="park")
    # Measured on these seeds: direct Tsai 0.65-3.0 deg off, turned-frame Tsai 0.15-0.19 deg,
    # Park 0.15-0.20 deg.  The bound allows Tsai's own noise sensitivity (1.5x Park's).
    err = geo.rotation_distance_deg(result.R, X[:3, :3])
    assert err < 1.5 * geo.rotation_distance_deg(park.R, X[:3, :3]) + 0.05
    assert err < geo.rotation_distance_deg(R, X[:3, :3])


def test_tsai_at_exactly_180_deg():
    scene = random_scene(10, max_angle_deg=40, random_state=3)
    G, C, X = _rotated_by(scene, 180.0, axis=(0.6, 0.0, 0.8))
    with pytest.raises(DegenerateMotionError, match="180 deg"):
        axxb_cv.calibrateHandEye(*_cv2_args(G, C), method="tsai")
    with pytest.warns(HandEyeWarning, match="singular"):
        result = axxb_cv.calibrate_hand_eye(G, C, method="tsai")
    assert geo.rotation_distance_deg(result.R, X[:3, :3]) < 1e-9


def test_tsai_far_from_180_deg_is_silent():
    scene = random_scene(10, rotation_noise=2e-3, translation_noise=2e-3, max_angle_deg=40,
                         random_state=7)
    G, C, _ = _rotated_by(scene, 150.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error", HandEyeWarning)
        axxb_cv.calibrateHandEye(*_cv2_args(G, C), method="tsai")
        axxb_cv.calibrate_hand_eye(G, C, method="tsai")


# --------------------------------------------------------------- diagnostics reach warnings
def test_every_diagnostic_is_also_a_warning():
    scene = _noisy("eye_in_hand", 6)
    G = scene.T_gripper2base.copy()
    G[:, :3, 3] *= 1000.0                       # gripper in mm, camera in m
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        result = axxb_cv.calibrate_hand_eye(G, scene.T_target2cam, method="park")
    assert result.diagnostics
    assert _messages(record) == result.diagnostics


def test_random_state_reaches_the_selector():
    scene = _noisy("eye_in_hand", 8, n=14)
    a = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam, method="park",
                                   select="ransac", random_state=0)
    b = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam, method="park",
                                   select="ransac", random_state=0)
    np.testing.assert_array_equal(a.X, b.X)
    assert a.extras["selection"]["estimator"].random_state == 0


@pytest.mark.parametrize("n", [10, 64, 65, 300])
def test_the_consistency_fit_is_that_of_the_formed_motions(n):
    # pose_fit works on per-pose matrices (one product below 65 poses, gathers above); it
    # must give the RMS residual angle and angle gap of the motions themselves.
    from axxb_cv._consistency import check_pairs, pose_fit

    scene = _noisy(n=n, seed=3)
    G, C, X = scene.T_gripper2base, scene.T_target2cam, scene.X_true
    pairs = check_pairs(n)
    fit = pose_fit(G, C, X, pairs)
    i, j = pairs[:, 0], pairs[:, 1]
    A = geo.se3_inverse(G[j]) @ G[i]
    B = C[j] @ geo.se3_inverse(C[i])
    residual = geo.rotation_angle(np.swapaxes(A[:, :3, :3] @ X[:3, :3], 1, 2) @ X[:3, :3] @ B[:, :3, :3])
    gap = geo.rotation_angle(A[:, :3, :3]) - geo.rotation_angle(B[:, :3, :3])
    assert fit.rms_residual_deg == pytest.approx(np.degrees(np.sqrt(np.mean(residual ** 2))), rel=1e-9)
    assert fit.angle_consistency_deg == pytest.approx(np.degrees(np.sqrt(np.mean(gap ** 2))), rel=1e-7)
