"""The default estimator under the noise real rigs have (axxb_cv.synthetic.rigs).

Maximum likelihood models the camera's noise where it arises (camera frame, a full 6x6
covariance when the residuals support one) and must stay the best method on anisotropic and
PnP camera noise with flange-frame robot noise, in both setups.  The statistical tests run on
seeds 5000-5029, which were not used to tune the estimator (tuned on seeds 0-39 of
benchmarks/bench_realistic_noise.py); their bounds sit below the held-out benchmark's ratios
(benchmarks/README.md) with room for the spread of 30 scenes.
"""
from __future__ import annotations

import warnings

import numpy as np
import pytest

import axxb_cv
from axxb_cv import geometry as geo
from axxb_cv.errors import InvalidInputError
from axxb_cv.synthetic import UR5_DH, DHParameters, dh_error_modes, forward_kinematics, random_scene, rig_scene

from axxb_testing import transform_errors

HELD_OUT = range(5000, 5030)
CV2_CODES = range(5)


def _errors_table(setup, camera_noise, seeds=HELD_OUT, n=15):
    """Per method, the (rotation deg, translation mm) errors over the seeded scenes."""
    cv2 = pytest.importorskip("cv2")
    out = {"default": [], **{code: [] for code in CV2_CODES}}
    for seed in seeds:
        scene = rig_scene(n, setup=setup, camera_noise=camera_noise, robot_noise="twist",
                          random_state=seed)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            X = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam, setup=setup).X
        out["default"].append(transform_errors(X, scene.X_true))
        for code in CV2_CODES:
            R, t = cv2.calibrateHandEye(*scene.cv2_args(), method=code)
            out[code].append(transform_errors(geo.make_transform(R, t.ravel()), scene.X_true))
    return {k: np.array(v) * [1.0, 1e3] for k, v in out.items()}


@pytest.mark.slow
@pytest.mark.parametrize("setup", ["eye_in_hand", "eye_to_hand"])
@pytest.mark.parametrize("camera_noise", ["anisotropic", "pnp"])
def test_default_beats_every_cv2_method_on_realistic_noise(setup, camera_noise):
    # Median and 90th percentile, rotation and translation, no worse than the best of cv2's
    # five; in translation at the median at least 1.3x better (the required target).  Held-out
    # benchmark ratios (100 scenes, seeds 100000-100099) in these four cells: 1.41-3.32, and
    # 1.59-3.20 for the translation medians.
    E = _errors_table(setup, camera_noise)
    for q in (50, 90):
        ours = np.percentile(E["default"], q, axis=0)
        best = np.min([np.percentile(E[c], q, axis=0) for c in CV2_CODES], axis=0)
        assert np.all(ours <= best), (q, ours, best)
    median_ratio = (np.min([np.median(E[c][:, 1]) for c in CV2_CODES])
                    / np.median(E["default"][:, 1]))
    assert median_ratio >= 1.3, median_ratio


@pytest.mark.slow
def test_covariance_is_calibrated_under_anisotropic_camera_noise():
    # Predicted over empirical standard deviation of each of X's six error components,
    # over 60 held-out scenes: within 0.7-1.3 (the required band).
    xi, sd = [], []
    for seed in range(5000, 5060):
        scene = rig_scene(15, camera_noise="anisotropic", robot_noise="twist", random_state=seed)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            r = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam)
        xi.append(geo.se3_log(geo.se3_inverse(scene.X_true) @ r.X))
        sd.append(np.sqrt(np.diag(r.covariance)))
    ratio = np.sqrt(np.mean(np.square(sd), axis=0) / np.mean(np.square(xi), axis=0))
    assert np.all((ratio > 0.7) & (ratio < 1.3)), ratio


def test_the_camera_covariance_found_is_anisotropic_where_the_camera_is():
    # 60 stations, depth error 4x the lateral one (the simulator's default covariance):
    # the estimate keeps the full structure and its depth/lateral ratio.
    scene = rig_scene(60, camera_noise="anisotropic", robot_noise="none", random_state=11)
    r = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam)
    sd = np.sqrt(np.diag(r.extras["camera_covariance"]))
    true = np.sqrt(np.diag(scene.noise_model["camera_covariance"]))
    assert sd[5] / sd[3] == pytest.approx(true[5] / true[3], rel=0.35)
    np.testing.assert_allclose(sd, true, rtol=0.35)


def test_an_isotropic_camera_gets_the_isotropic_model():
    # OpenCV-style isotropic noise: the criterion picks one level per block (two numbers),
    # so the 10-pose estimate does not pay for 19 needless parameters.
    scene = random_scene(10, rotation_noise=2e-3, translation_noise=2e-3, random_state=12)
    cov = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam).extras["camera_covariance"]
    np.testing.assert_allclose(cov, np.diag(np.repeat(np.diag(cov)[[0, 3]], 3)), rtol=1e-12,
                               atol=1e-300)


@pytest.mark.parametrize("setup", ["eye_in_hand", "eye_to_hand"])
@pytest.mark.parametrize("scale", [0.01, 0.3, 7.0, 100.0])
def test_estimate_scale_recovers_a_camera_unit_exactly(setup, scale):
    # Noise-free: the camera's translations are `scale` times the robot's unit.
    scene = random_scene(12, setup=setup, random_state=3)
    C = scene.T_target2cam.copy()
    C[:, :3, 3] *= scale
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, C, setup=setup, estimate_scale=True)
    assert r.extras["scale"] == pytest.approx(scale, rel=1e-9)
    rot, trans = transform_errors(r.X, scene.X_true)
    assert rot < 1e-9 and trans < 1e-9


def test_pose_covariances_are_used_and_checked():
    scene = rig_scene(12, camera_noise="anisotropic", robot_noise="none", random_state=4)
    G, C = scene.T_gripper2base, scene.T_target2cam
    covs = np.broadcast_to(scene.noise_model["camera_covariance"], (12, 6, 6))
    given = axxb_cv.calibrate_hand_eye(G, C, pose_covariances=covs)
    fixed = axxb_cv.calibrate_hand_eye(G, C, camera_covariance=covs[0])
    # One covariance per pose, all equal, is the fixed covariance.
    np.testing.assert_allclose(given.X, fixed.X, atol=1e-12)
    assert "camera_covariance" not in given.extras
    with pytest.raises(InvalidInputError, match="shape"):
        axxb_cv.calibrate_hand_eye(G, C, pose_covariances=covs[:5])
    bad = np.array(covs)
    bad[3] = -bad[3]
    with pytest.raises(InvalidInputError, match="positive definite .pose 3."):
        axxb_cv.calibrate_hand_eye(G, C, pose_covariances=bad)
    with pytest.raises(InvalidInputError, match="one camera noise description"):
        axxb_cv.calibrate_hand_eye(G, C, pose_covariances=covs, camera_covariance=covs[0])


def _modes_of(scene):
    nm = scene.noise_model
    return dh_error_modes(nm["joint_angles"], length_sigma=nm["dh_length_sigma"],
                          angle_sigma=nm["dh_angle_sigma"], joint_offset_sigma=nm["dh_angle_sigma"])


def test_dh_error_modes_are_the_flange_twists_of_one_standard_deviation():
    q = np.random.default_rng(6).uniform(-np.pi, np.pi, (7, 6))
    modes = dh_error_modes(q, length_sigma=1e-3, angle_sigma=2e-3, joint_offset_sigma=3e-3)
    assert modes.shape == (7, 6, 24)
    for j, (field, sigma) in enumerate([("d", 1e-3)] * 6 + [("a", 1e-3)] * 6
                                       + [("alpha", 2e-3)] * 6 + [("theta_offset", 3e-3)] * 6):
        values = {k: np.array(getattr(UR5_DH, k)) for k in ("d", "a", "alpha", "theta_offset")}
        values[field][j % 6] += 1e-3 * sigma          # a thousandth of a standard deviation
        moved = forward_kinematics(q, DHParameters(**values))
        twist = geo.se3_log(geo.se3_inverse(forward_kinematics(q)) @ moved)
        np.testing.assert_allclose(twist, 1e-3 * modes[:, :, j], atol=1e-9 * sigma)


def test_robot_error_modes_are_checked_and_zero_modes_change_nothing():
    scene = rig_scene(12, robot_noise="kinematic", camera_noise="anisotropic", random_state=7)
    G, C = scene.T_gripper2base, scene.T_target2cam
    plain = axxb_cv.calibrate_hand_eye(G, C)
    zero = axxb_cv.calibrate_hand_eye(G, C, robot_error_modes=np.zeros((12, 6, 3)))
    np.testing.assert_allclose(zero.X, plain.X, atol=1e-10)
    np.testing.assert_allclose(zero.covariance, plain.covariance, rtol=1e-6)
    with pytest.raises(InvalidInputError, match="shape"):
        axxb_cv.calibrate_hand_eye(G, C, robot_error_modes=np.zeros((12, 6)))
    with pytest.raises(InvalidInputError, match="NaN"):
        axxb_cv.calibrate_hand_eye(G, C, robot_error_modes=np.full((12, 6, 2), np.nan))


@pytest.mark.slow
@pytest.mark.parametrize("setup", ["eye_in_hand", "eye_to_hand"])
def test_kinematic_model_errors_given_as_modes_make_the_covariance_honest(setup):
    # A wrong DH model moves every pose by a smooth function of its joints, which biases X
    # and which no per-pose noise describes: without the modes the covariance is two to four
    # times too small.  With them (the simulated model uncertainty, as a robot's accuracy
    # specification would give it) it is within the band, and X is no worse.  Held-out seeds.
    xi, sd, err, err_plain = [], [], [], []
    for seed in range(5000, 5040):
        scene = rig_scene(15, setup=setup, robot_noise="kinematic", camera_noise="anisotropic",
                          random_state=seed)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            r = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam, setup=setup,
                                           robot_error_modes=_modes_of(scene))
            plain = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam,
                                               setup=setup)
        xi.append(geo.se3_log(geo.se3_inverse(scene.X_true) @ r.X))
        sd.append(np.sqrt(np.diag(r.covariance)))
        err.append(transform_errors(r.X, scene.X_true))
        err_plain.append(transform_errors(plain.X, scene.X_true))
    ratio = np.sqrt(np.mean(np.square(sd), axis=0) / np.mean(np.square(xi), axis=0))
    assert np.all((ratio > 0.5) & (ratio < 1.5)), ratio
    assert np.median(np.array(err)[:, 1]) <= 1.1 * np.median(np.array(err_plain)[:, 1])


def test_starts_are_checked_and_any_one_works():
    scene = random_scene(10, rotation_noise=1e-3, translation_noise=1e-3, random_state=5)
    G, C = scene.T_gripper2base, scene.T_target2cam
    X = {s: axxb_cv.calibrate_hand_eye(G, C, starts=(s,)).X for s in ("park", "tsai", "daniilidis")}
    # Well-conditioned data: every start ends in the same minimum.
    np.testing.assert_allclose(X["tsai"], X["park"], atol=1e-9)
    np.testing.assert_allclose(X["daniilidis"], X["park"], atol=1e-9)
    for bad in ((), ("maximum_likelihood",), ("nope",)):
        with pytest.raises(InvalidInputError):
            axxb_cv.calibrate_hand_eye(G, C, starts=bad)


@pytest.mark.parametrize("camera_scale", [0.3, 3.0])
def test_refinement_does_not_lose_to_its_start_when_translations_are_poor(camera_scale):
    # Eye translations off by a common factor (a monocular scale): eq. 34 weighted by the
    # residual levels keeps the rotation that the rotations give (Park's start); with equal
    # weights the translation term drags it away.  Held-out seeds 5000-5019.
    ratios, equal = [], []
    for seed in range(5000, 5020):
        scene = random_scene(15, rotation_noise=1e-3, translation_noise=1e-3, random_state=seed)
        C = scene.T_target2cam.copy()
        C[:, :3, 3] *= camera_scale
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            park = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, C, method="park").X
            refined = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, C, method="nonlinear").X
            fixed = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, C, method="nonlinear",
                                               lambda1=1.0, lambda2=1.0).X
        start = transform_errors(park, scene.X_true)[0]
        ratios.append(transform_errors(refined, scene.X_true)[0] / start)
        equal.append(transform_errors(fixed, scene.X_true)[0] / start)
    assert np.median(ratios) < 1.1, np.median(ratios)
    assert np.median(equal) > 2.0, np.median(equal)   # what the weighting fixes


@pytest.mark.parametrize("option", ["pose_covariances", "robot_error_modes"])
def test_per_pose_options_follow_a_selection_of_the_poses(option):
    # A selector may drop poses; maximum likelihood then solves on the kept ones, and an option
    # with one entry per pose must be restricted to them (not refused for its length).
    scene = rig_scene(15, robot_noise="kinematic", camera_noise="anisotropic", random_state=8)
    G, C = scene.T_gripper2base, scene.T_target2cam
    if option == "pose_covariances":
        value = scene.noise_model["camera_covariance"] * np.linspace(0.5, 2.0, 15)[:, None, None]
    else:
        value = _modes_of(scene)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        selected = axxb_cv.calibrate_hand_eye(G, C, select="info", **{option: value})
        used = np.asarray(selected.extras["selection"]["used_poses"])
        direct = axxb_cv.calibrate_hand_eye(G[used], C[used], **{option: value[used]})
    assert len(used) < 15
    # The same problem from other closed-form starts (those of the selected pairs): the same
    # minimum, to the noise estimate's stopping tolerance (X's noise is ~1e-4 here).
    np.testing.assert_allclose(selected.X, direct.X, atol=1e-6)
    with pytest.raises(InvalidInputError, match="one entry per pose"):
        axxb_cv.calibrate_hand_eye(G, C, select="info", **{option: value[:10]})
