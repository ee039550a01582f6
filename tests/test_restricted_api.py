"""calibrate_hand_eye for robots that cannot rotate about two axes (SCARA, gantries).

Specification: the pythonic entry recognises motions about one axis and pure translations,
solves what they determine (exact on noise-free data), takes the undetermined translation
from ``X_prior`` (or zero, with a warning), names it in ``result.undetermined`` (the gripper's
frame eye-in-hand, the base's eye-to-hand) and gives it no finite variance.  General robots
are unchanged: ``undetermined == []`` and ``X_prior`` is ignored.
"""
import warnings

import numpy as np
import pytest

import axxb_cv
from axxb_cv import geometry as geo
from axxb_cv.synthetic import parallel_axis_scene, pure_translation_scene, random_scene

SETUPS = ["eye_in_hand", "eye_to_hand"]
CLASSES = {"one_axis": parallel_axis_scene, "translations": pure_translation_scene}


def _quiet_call(*args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return axxb_cv.calibrate_hand_eye(*args, **kwargs)


@pytest.mark.parametrize("setup", SETUPS)
@pytest.mark.parametrize("kind", CLASSES)
@pytest.mark.parametrize("seed", [21, 22])
def test_noise_free_recordings_are_exact_with_a_nominal_X(kind, setup, seed):
    scene = CLASSES[kind](12, setup=setup, random_state=seed)
    result = _quiet_call(scene.T_gripper2base, scene.T_target2cam, setup=setup,
                         X_prior=scene.X_true)
    np.testing.assert_allclose(result.X, scene.X_true, atol=1e-9)
    assert result.undetermined
    assert result.Y is not None


@pytest.mark.parametrize("setup", SETUPS)
@pytest.mark.parametrize("seed", [23, 24])
def test_without_a_nominal_X_the_axis_component_is_zero_and_said(setup, seed):
    scene = parallel_axis_scene(12, setup=setup, random_state=seed)
    with pytest.warns(axxb_cv.HandEyeWarning, match="X_prior"):
        result = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam, setup=setup)
    # The robot-side axis: the rotation axis of any motion A.
    G = scene.T_gripper2base if setup == "eye_in_hand" else geo.se3_inverse(scene.T_gripper2base)
    A = geo.se3_inverse(G[1]) @ G[0]
    a = geo.so3_log(A[:3, :3])
    a /= np.linalg.norm(a)
    assert abs(a @ result.t) < 1e-9
    # Across the axis, X is right; its rotation too.
    across = np.eye(3) - np.outer(a, a)
    np.testing.assert_allclose(across @ result.t, across @ scene.X_true[:3, 3], atol=1e-9)
    np.testing.assert_allclose(result.R, scene.X_true[:3, :3], atol=1e-9)
    frame = "gripper" if setup == "eye_in_hand" else "base"
    assert "rotation axis" in result.undetermined[0] and f"{frame} frame" in result.undetermined[0]


@pytest.mark.parametrize("setup", SETUPS)
def test_a_gantry_leaves_the_translation_to_the_nominal_X(setup):
    scene = pure_translation_scene(12, setup=setup, random_state=25)
    prior = scene.X_true.copy()
    prior[:3, :3] = geo.so3_exp(np.array([0.2, -0.1, 0.3])) @ prior[:3, :3]   # rotation unused
    result = _quiet_call(scene.T_gripper2base, scene.T_target2cam, setup=setup, X_prior=prior)
    np.testing.assert_allclose(result.X, scene.X_true, atol=1e-9)
    assert any("translation" in u for u in result.undetermined)


@pytest.mark.parametrize("setup", SETUPS)
@pytest.mark.parametrize("kind", CLASSES)
def test_no_finite_variance_is_claimed_for_an_undetermined_direction(kind, setup):
    scene = CLASSES[kind](15, setup=setup, rotation_noise=1e-3, translation_noise=1e-3,
                          random_state=26)
    result = _quiet_call(scene.T_gripper2base, scene.T_target2cam, setup=setup,
                         X_prior=scene.X_true)
    fit = result.extras["restricted"]
    cov = result.covariance
    assert np.all(np.isfinite(np.diag(cov)[:3])), "the rotation is determined"
    for n in fit.null_directions:
        assert fit.variance(n) == np.inf
    for u in fit.basis.T:
        v = fit.variance(u)
        assert np.isfinite(v) and v > 0


def test_general_robots_are_unchanged_and_ignore_the_nominal_X():
    scene = random_scene(10, rotation_noise=1e-3, translation_noise=1e-3, random_state=27)
    wrong = geo.make_transform(np.eye(3)[None], np.array([[5.0, 5.0, 5.0]]))[0]
    plain = _quiet_call(scene.T_gripper2base, scene.T_target2cam)
    with_prior = _quiet_call(scene.T_gripper2base, scene.T_target2cam, X_prior=wrong)
    assert plain.undetermined == [] and with_prior.undetermined == []
    np.testing.assert_array_equal(plain.X, with_prior.X)


@pytest.mark.parametrize("bad", [np.eye(3), np.ones((4, 4)), np.full((4, 4), np.nan)])
def test_a_malformed_nominal_X_is_refused(bad):
    scene = parallel_axis_scene(8, random_state=28)
    with pytest.raises(axxb_cv.InvalidInputError, match="X_prior"):
        axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam, X_prior=bad)


def test_the_drop_in_keeps_cv2s_behaviour_and_says_where_to_go():
    scene = parallel_axis_scene(8, random_state=29)
    with pytest.raises(axxb_cv.DegenerateMotionError, match="X_prior"):
        axxb_cv.calibrateHandEye(*scene.cv2_args(), method="park")


# ------------------------------------------------------------------ robot-world (A X = Z B)
def _robot_world_of(scene):
    """world2cam A_i and base2gripper B_i of an eye-in-hand scene (target = world)."""
    return scene.T_target2cam, geo.se3_inverse(scene.T_gripper2base)


@pytest.mark.parametrize("kind", CLASSES)
def test_robot_world_entry_solves_what_the_poses_determine(kind):
    scene = CLASSES[kind](12, random_state=30)
    A, B = _robot_world_of(scene)
    Z_true = geo.se3_inverse(scene.X_true)            # gripper2cam
    X_true = geo.se3_inverse(scene.Y_true)            # base2world
    with pytest.raises(axxb_cv.DegenerateMotionError):
        axxb_cv.calibrateRobotWorldHandEye(A[:, :3, :3], A[:, :3, 3], B[:, :3, :3], B[:, :3, 3])
    with pytest.warns(axxb_cv.HandEyeWarning, match="Z_prior"):
        partial = axxb_cv.calibrate_robot_world_hand_eye(A, B)
    assert partial.undetermined
    np.testing.assert_allclose(partial.Z[:3, :3], Z_true[:3, :3], atol=1e-9)
    result = _quiet_call_rw(A, B, Z_prior=Z_true)
    np.testing.assert_allclose(result.Z, Z_true, atol=1e-9)
    np.testing.assert_allclose(result.X, X_true, atol=1e-9)
    assert result.covariance.shape == (12, 12)
    assert np.isinf(result.covariance).any() and np.isfinite(np.diag(result.covariance)[6:9]).all()


def _quiet_call_rw(*args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return axxb_cv.calibrate_robot_world_hand_eye(*args, **kwargs)
