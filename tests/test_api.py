"""The public API: calibrate_hand_eye, solve_axxb, the cv2 plugin, units and degenerate data."""
from __future__ import annotations

import cv2
import warnings

import numpy as np
import pytest

import axxb_cv
from axxb_cv import geometry as geo
from axxb_cv.synthetic import parallel_axis_scene, pure_translation_scene, random_scene

from axxb_testing import relative_motions

FIVE = ["tsai", "park", "horaud", "andreff", "daniilidis"]


# ----------------------------------------------------------------- exact recovery
@pytest.mark.parametrize("setup", ["eye_in_hand", "eye_to_hand"])
@pytest.mark.parametrize("method", FIVE)
def test_calibrate_hand_eye_recovers_X_noise_free(method, setup):
    scene = random_scene(12, setup=setup, max_angle_deg=40, random_state=3)
    result = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam, method=method,
                                        setup=setup)
    np.testing.assert_allclose(result.X, scene.X_true, atol=1e-9)
    assert result.n_motions == 12 * 11 // 2
    assert result.rotation_residuals_deg.shape == (66,)
    assert result.translation_residuals.shape == (66,)
    assert result.rms_rotation_deg < 1e-6 and result.rms_translation < 1e-9
    assert result.diagnostics == []


@pytest.mark.parametrize("method", FIVE)
def test_eye_to_hand_setup_equals_cv2_rule(method):
    # setup="eye_to_hand" does OpenCV's inversion itself: same answer as calling cv2's API
    # with base2gripper.
    scene = random_scene(10, setup="eye_to_hand", rotation_noise=1e-3, translation_noise=1e-3,
                         random_state=5)
    result = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam, method=method,
                                        setup="eye_to_hand")
    R, t = axxb_cv.calibrateHandEye(*scene.cv2_args(), method=method)
    np.testing.assert_allclose(result.X, geo.make_transform(R, t.ravel()), atol=1e-12)


def test_residuals_are_those_of_the_motions():
    scene = random_scene(8, rotation_noise=2e-3, translation_noise=2e-3, random_state=1)
    result = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam, method="park")
    A, B = relative_motions(scene, result.pairs)
    X = result.X
    lhs, rhs = A @ X, X @ B
    rot = np.degrees(geo.rotation_angle(np.swapaxes(lhs[:, :3, :3], 1, 2) @ rhs[:, :3, :3]))
    trans = np.linalg.norm(lhs[:, :3, 3] - rhs[:, :3, 3], axis=1)
    np.testing.assert_allclose(result.rotation_residuals_deg, rot, atol=1e-9)
    np.testing.assert_allclose(result.translation_residuals, trans, atol=1e-12)
    assert result.rms_rotation_deg == pytest.approx(np.sqrt(np.mean(rot ** 2)))
    # cv2's pair order: i ascending, then j.
    np.testing.assert_array_equal(result.pairs, np.stack(np.triu_indices(8, 1), axis=1))


@pytest.mark.parametrize("method", FIVE)
def test_pairs_consecutive_and_explicit_match_solve_axxb(method):
    scene = random_scene(15, rotation_noise=1e-3, translation_noise=1e-3, random_state=2)
    consecutive = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam,
                                             method=method, pairs="consecutive")
    pairs = np.stack([np.arange(14), np.arange(1, 15)], axis=1)
    explicit = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam,
                                          method=method, pairs=pairs)
    A, B = relative_motions(scene, pairs)
    X = axxb_cv.solve_axxb(A, B, method=method)
    assert consecutive.n_motions == 14
    np.testing.assert_allclose(consecutive.X, explicit.X, atol=1e-12)
    np.testing.assert_allclose(X, explicit.X, atol=1e-10)


@pytest.mark.parametrize("method", FIVE)
def test_solve_axxb_exact_on_noise_free_motions(method):
    rng = np.random.default_rng(7)
    X = geo.make_transform(geo.so3_exp(rng.normal(size=3)), rng.normal(size=3))
    B = geo.make_transform(geo.so3_exp(rng.uniform(-1, 1, size=(6, 3))), rng.normal(size=(6, 3)))
    A = X @ B @ geo.se3_inverse(X)
    np.testing.assert_allclose(axxb_cv.solve_axxb(A, B, method=method), X, atol=1e-9)


# ----------------------------------------------------------------- units
@pytest.mark.parametrize("method", FIVE)
def test_millimetres_give_same_rotation_and_1000x_translation(method):
    kw = dict(rotation_noise=2e-3, random_state=11)
    m = random_scene(10, translation_noise=2e-3, scale=1.0, **kw)
    mm = random_scene(10, translation_noise=2.0, scale=1000.0, **kw)
    R_m, t_m = axxb_cv.calibrateHandEye(*m.cv2_args(), method=method)
    R_mm, t_mm = axxb_cv.calibrateHandEye(*mm.cv2_args(), method=method)
    np.testing.assert_allclose(R_mm, R_m, atol=1e-9)
    np.testing.assert_allclose(t_mm, 1000.0 * t_m, rtol=1e-9, atol=1e-9)


# ----------------------------------------------------------------- the cv2 plugin
def test_patch_cv2_routes_unchanged_code_and_unpatch_restores():
    original = cv2.calibrateHandEye
    scene = random_scene(3, random_state=0)
    parallel = parallel_axis_scene(6, random_state=0)
    try:
        axxb_cv.patch_cv2()
        axxb_cv.patch_cv2()  # idempotent
        assert cv2.calibrateHandEye is axxb_cv.calibrateHandEye
        assert cv2.CALIB_HAND_EYE_KRONECKER == axxb_cv.CALIB_HAND_EYE_KRONECKER
        assert cv2.CALIB_HAND_EYE_PARK == 1
        R, t = cv2.calibrateHandEye(*scene.cv2_args(), method=cv2.CALIB_HAND_EYE_PARK)
        np.testing.assert_allclose(R, scene.R_true, atol=1e-9)
        with pytest.raises(cv2.error, match="parallel"):  # code that catches cv2.error still works
            cv2.calibrateHandEye(*parallel.cv2_args(), method=cv2.CALIB_HAND_EYE_PARK)
    finally:
        axxb_cv.unpatch_cv2()
    assert cv2.calibrateHandEye is original
    assert not hasattr(cv2, "CALIB_HAND_EYE_KRONECKER")
    assert cv2.CALIB_HAND_EYE_PARK == 1


def test_outputs_filled_in_place_like_cv2():
    scene = random_scene(5, random_state=4)
    R_out, t_out = np.zeros((3, 3)), np.zeros((3, 1))
    R, t = axxb_cv.calibrateHandEye(*scene.cv2_args(), R_out, t_out, axxb_cv.CALIB_HAND_EYE_HORAUD)
    assert R is R_out and t is t_out
    np.testing.assert_allclose(R_out, scene.R_true, atol=1e-9)


# ----------------------------------------------------------------- errors
def test_error_classes_catchable_as_cv2_and_value_errors():
    assert issubclass(axxb_cv.HandEyeError, cv2.error)
    assert issubclass(axxb_cv.HandEyeError, ValueError)
    assert issubclass(axxb_cv.InvalidInputError, axxb_cv.HandEyeError)
    assert issubclass(axxb_cv.DegenerateMotionError, axxb_cv.HandEyeError)


@pytest.mark.parametrize("method", [7, -1, "bogus", 2.5, None])
def test_unknown_method_raises_and_lists_valid_ones(method):
    scene = random_scene(4, random_state=0)
    with pytest.raises(axxb_cv.InvalidInputError, match="park"):
        axxb_cv.calibrateHandEye(*scene.cv2_args(), method=method)


@pytest.mark.parametrize("name", ["PARK", "park", "CALIB_HAND_EYE_PARK"])
def test_method_names_as_strings(name):
    scene = random_scene(4, random_state=0)
    R, _ = axxb_cv.calibrateHandEye(*scene.cv2_args(), method=name)
    np.testing.assert_allclose(R, scene.R_true, atol=1e-9)


@pytest.mark.parametrize("setup", ["eye_in_hand", "eye_to_hand"])
@pytest.mark.parametrize("method", FIVE)
def test_parallel_axes_raise_in_the_drop_in_and_are_solved_in_part_by_calibrate_hand_eye(method, setup):
    scene = parallel_axis_scene(8, setup=setup, random_state=1)
    with pytest.raises(axxb_cv.DegenerateMotionError, match="parallel"):
        axxb_cv.calibrateHandEye(*scene.cv2_args(), method=method)
    # A robot that rotates about one axis determines X's rotation and its translation across
    # the axis; the translation along it is named, and taken as zero with a warning.
    with pytest.warns(axxb_cv.HandEyeWarning, match="not determined"):
        result = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam,
                                            method=method, setup=setup)
    frame = "gripper" if setup == "eye_in_hand" else "base"
    assert len(result.undetermined) == 1 and f"in the {frame} frame" in result.undetermined[0]
    np.testing.assert_allclose(result.R, scene.X_true[:3, :3], atol=1e-9)
    with warnings.catch_warnings():
        warnings.simplefilter("error")   # a nominal X leaves nothing to warn about
        result = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam,
                                            method="maximum_likelihood", setup=setup,
                                            X_prior=scene.X_true)
    np.testing.assert_allclose(result.X, scene.X_true, atol=1e-9)


@pytest.mark.parametrize("method", FIVE)
def test_pure_translations_raise(method):
    scene = pure_translation_scene(8, random_state=1)
    with pytest.raises(axxb_cv.DegenerateMotionError, match="pure translations"):
        axxb_cv.calibrateHandEye(*scene.cv2_args(), method=method)


def test_tsai_without_informative_motions_raises_where_cv2_returns_identity():
    # Rotations of 5-10 deg only: OpenCV's Tsai keeps none (it needs 17-116 deg), logs an
    # error and returns the identity; we raise and say why.
    scene = random_scene(6, max_angle_deg=4.0, random_state=3)
    R_cv, t_cv = cv2.calibrateHandEye(*[list(a) for a in scene.cv2_args()], method=cv2.CALIB_HAND_EYE_TSAI)
    assert np.allclose(R_cv, np.eye(3)) and np.allclose(t_cv, 0)
    with pytest.raises(axxb_cv.DegenerateMotionError, match="informative motions"):
        axxb_cv.calibrateHandEye(*scene.cv2_args(), method="tsai")
    # The other methods still work on small rotations (noise-free here).
    R, _ = axxb_cv.calibrateHandEye(*scene.cv2_args(), method="park")
    np.testing.assert_allclose(R, scene.R_true, atol=1e-8)


@pytest.mark.parametrize("method", ["park", "daniilidis"])
def test_degenerate_data_where_cv2_is_silently_wrong(method):
    # All rotation axes parallel: X is undetermined.  cv2 still returns something (NaN for
    # Park, an arbitrary translation along the axis for Daniilidis); we raise.
    scene = parallel_axis_scene(6, random_state=2)
    code = {"park": cv2.CALIB_HAND_EYE_PARK, "daniilidis": cv2.CALIB_HAND_EYE_DANIILIDIS}[method]
    R_cv, t_cv = cv2.calibrateHandEye(*[list(a) for a in scene.cv2_args()], method=code)
    with np.errstate(invalid="ignore"):
        wrong = (not np.all(np.isfinite(R_cv)) or not np.all(np.isfinite(t_cv))
                 or np.abs(R_cv - scene.R_true).max() > 1e-3
                 or np.abs(t_cv.ravel() - scene.t_true).max() > 1e-3)
    assert wrong
    with pytest.raises(axxb_cv.DegenerateMotionError):
        axxb_cv.calibrateHandEye(*scene.cv2_args(), method=method)


def test_diagnostics_flag_small_rotations_and_units():
    scene = random_scene(10, max_angle_deg=3.0, random_state=8)
    result = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam, method="park")
    assert any(d.startswith("small rotations") for d in result.diagnostics)
    # Gripper in millimetres, camera in metres: a unit mix-up.
    G = scene.T_gripper2base.copy()
    G[:, :3, 3] *= 1000.0
    try:
        mixed = axxb_cv.calibrate_hand_eye(G, scene.T_target2cam, method="park")
    except axxb_cv.DegenerateMotionError:
        return
    assert any(d.startswith("unit mismatch") for d in mixed.diagnostics)


def test_result_reports_proper_rotation():
    scene = random_scene(6, rotation_noise=5e-3, translation_noise=5e-3, random_state=9)
    for method in FIVE:
        R, t = axxb_cv.calibrateHandEye(*scene.cv2_args(), method=method)
        assert geo.orthonormality_error(R) < 1e-12
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)


def test_tsai_on_many_explicit_motions_equals_all_pairs():
    # 44,850 explicit motions take several sparse blocks, whose sizes differ between Tsai's
    # rotation and translation passes; the pass-to-pass mask cache must not mix them up.
    scene = random_scene(300, rotation_noise=1e-3, translation_noise=1e-3, max_angle_deg=40,
                         random_state=0)
    G, C = scene.T_gripper2base, scene.T_target2cam
    i, j = np.triu_indices(300, 1)
    X = axxb_cv.solve_axxb(geo.se3_inverse(G[j]) @ G[i], C[j] @ geo.se3_inverse(C[i]), method="tsai")
    R, t = axxb_cv.calibrateHandEye(*scene.cv2_args(), method="tsai")
    np.testing.assert_allclose(X, geo.make_transform(R, t.ravel()), atol=1e-12)
