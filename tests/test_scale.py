"""An eye of unknown length scale: ``estimate_scale=True``, and the unit diagnostic without it.

A camera whose translations are ``lambda`` times the true ones (monocular visual odometry,
structure from motion, another length unit) is simulated by multiplying the eye's
translations of a scene by ``lambda`` (``C[:, :3, 3] *= lam``): ``t_eye = lambda t_true``.

- ``estimate_scale=True`` (Andreff's scaled form and maximum likelihood) recovers X in the
  robot's unit and ``lambda``: exactly on noise-free data, within 1 % on noisy 20-pose
  scenes, with a standard error that matches the spread over repeated recordings;
- the other methods refuse it, naming the two that have it;
- without it, a common factor between the two sides' lengths gives a diagnostic naming the
  factor, and correct units with realistic noise give none.

Seeds.  The code was tuned on OpenCV-style scenes of seeds 0-49 (scale accuracy), on the
scene of seed 11 with trial noise from seed 5 (standard error), and on seeds 200-259 and
300-309 (the diagnostic's thresholds); the statistical tests below (marked ``slow``) run on
held-out seeds: 1000-1049, the scene of seed 1011 with noise from seed 1005, and 2000-2029.
"""
from __future__ import annotations

import inspect
import re
import warnings

import numpy as np
import pytest

import axxb_cv
from axxb_cv import geometry as geo
from axxb_cv._api import SCALE_METHODS
from axxb_cv._diagnostics import UNIT_FACTOR, screw_scale
from axxb_cv.errors import DegenerateMotionError, HandEyeWarning, InvalidInputError
from axxb_cv._motions import PoseMotions
from axxb_cv.registry import get_method
from axxb_cv.selection import DualQuaternionRANSAC
from axxb_cv.solvers._andreff import solve_andreff
from axxb_cv.synthetic import opencv_scene, random_scene, rig_scene

import axxb_datasets
from axxb_testing import relative_motions, transform_errors

SETUPS = ("eye_in_hand", "eye_to_hand")
SCALES = (0.01, 0.1, 1.0, 10.0, 100.0)
# Noise-free data: X and lambda to rounding; 1e-9 leaves room for the conditioning of the
# linear systems (measured errors are below 1e-13).
EXACT = 1e-9


def _scaled(scene, lam):
    """The scene's target2cam with its translations multiplied by ``lam``."""
    C = scene.T_target2cam.copy()
    C[:, :3, 3] *= lam
    return C


def _quiet(**kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", HandEyeWarning)
        return axxb_cv.calibrate_hand_eye(**kwargs)


def _unit_notes(result):
    return [d for d in result.diagnostics if d.startswith("unit mismatch")]


# ----------------------------------------------------------------------------------
# exact recovery
# ----------------------------------------------------------------------------------
@pytest.mark.parametrize("method", SCALE_METHODS)
@pytest.mark.parametrize("setup", SETUPS)
@pytest.mark.parametrize("lam", SCALES)
def test_noise_free_X_and_scale_are_exact(method, setup, lam):
    scene = random_scene(12, setup=setup, random_state=3)
    with warnings.catch_warnings():
        warnings.simplefilter("error", HandEyeWarning)     # nothing to warn about
        r = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, _scaled(scene, lam), setup=setup,
                                       method=method, estimate_scale=True)
    rot, trans = transform_errors(r.X, scene.X_true, relative=True)
    assert np.radians(rot) < EXACT and trans < EXACT
    assert abs(r.scale / lam - 1.0) < EXACT
    assert r.diagnostics == []
    # The residuals are those of the eye's translations in the robot's unit: rounding.
    assert r.rms_translation < EXACT * np.linalg.norm(scene.X_true[:3, 3])
    assert r.scale_std >= 0 and r.covariance.shape == (6, 6)


@pytest.mark.parametrize("setup", SETUPS)
@pytest.mark.parametrize("lam", SCALES)
def test_noise_free_opencv_scenes_are_exact(setup, lam):
    scene = opencv_scene(10, setup=setup, random_state=4)
    for method in SCALE_METHODS:
        r = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, _scaled(scene, lam), setup=setup,
                                       method=method, estimate_scale=True)
        rot, trans = transform_errors(r.X, scene.X_true, relative=True)
        assert np.radians(rot) < EXACT and trans < EXACT, method
        assert abs(r.scale / lam - 1.0) < EXACT, method


@pytest.mark.parametrize("lam", [0.37, 1000.0])
def test_solve_axxb_returns_the_scale_on_request(lam):
    scene = random_scene(8, random_state=5)
    A, B = relative_motions(scene)
    B = B.copy()
    B[:, :3, 3] *= lam
    X, scale, std = axxb_cv.solve_axxb(A, B, method="andreff", estimate_scale=True, return_scale=True)
    rot, trans = transform_errors(X, scene.X_true, relative=True)
    assert np.radians(rot) < EXACT and trans < EXACT
    assert abs(scale / lam - 1.0) < EXACT and 0 <= std < EXACT * lam
    # Without return_scale: X alone, the same X.
    X_only = axxb_cv.solve_axxb(A, B, method="andreff", estimate_scale=True)
    np.testing.assert_array_equal(X_only, X)


def test_the_default_path_is_unchanged_and_the_scaled_one_agrees_at_scale_one():
    scene = random_scene(10, rotation_noise=2e-3, translation_noise=2e-3, random_state=6)
    motions = PoseMotions(scene.T_gripper2base, scene.T_target2cam)
    R0, t0 = solve_andreff(motions)
    R1, t1 = solve_andreff(motions, estimate_scale=False)
    np.testing.assert_array_equal(R0, R1)
    np.testing.assert_array_equal(t0, t1)
    # Noise-free at lambda = 1: the scaled form gives the same X and a scale of 1.
    exact = random_scene(10, random_state=6)
    motions = PoseMotions(exact.T_gripper2base, exact.T_target2cam)
    R, t = solve_andreff(motions)
    Rs, ts, extras = solve_andreff(motions, estimate_scale=True)
    np.testing.assert_allclose(Rs, R, atol=1e-13)
    np.testing.assert_allclose(ts, t, atol=1e-12)
    assert extras["scale"] == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("method", SCALE_METHODS)
def test_units_do_not_change_the_answer(method):
    # Noisy: robot in millimetres and eye in a unit 37 times smaller: X's translation comes
    # back 1000 times larger, lambda 37000 / 1000 times the one in metres, the rest equal (to
    # the iterative solver's tolerance).
    scene = random_scene(10, rotation_noise=2e-3, translation_noise=2e-3, random_state=7)
    G, C = scene.T_gripper2base, scene.T_target2cam
    a = axxb_cv.calibrate_hand_eye(G, C, method=method, estimate_scale=True)
    Gk, Ck = G.copy(), C.copy()
    Gk[:, :3, 3] *= 1000.0
    Ck[:, :3, 3] *= 37000.0
    b = axxb_cv.calibrate_hand_eye(Gk, Ck, method=method, estimate_scale=True)
    rtol = 1e-10 if method == "andreff" else 1e-6
    np.testing.assert_allclose(b.R, a.R, atol=rtol)
    np.testing.assert_allclose(b.t, 1000.0 * a.t, rtol=rtol)
    assert b.scale == pytest.approx(37.0 * a.scale, rel=rtol)
    assert b.scale_std == pytest.approx(37.0 * a.scale_std, rel=1e-5)
    f = np.r_[np.ones(3), np.full(3, 1000.0)]
    np.testing.assert_allclose(b.covariance, a.covariance * np.outer(f, f), rtol=1e-5,
                               atol=1e-12 * np.abs(b.covariance).max())


def test_no_scale_without_estimation():
    scene = random_scene(8, random_state=8)
    r = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam, method="andreff")
    assert r.scale is None and r.scale_std is None and "scale" not in r.extras
    # estimate_scale=False is every method's default, so any method accepts it.
    r = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam, method="park",
                                   estimate_scale=False)
    assert r.scale is None


# ----------------------------------------------------------------------------------
# refusals
# ----------------------------------------------------------------------------------
def test_methods_without_a_scale_refuse_it_naming_those_with_one():
    scene = random_scene(8, random_state=9)
    G, C = scene.T_gripper2base, scene.T_target2cam
    for method in ("park", "tsai", "daniilidis", "nonlinear"):
        with pytest.raises(InvalidInputError, match="andreff, maximum_likelihood"):
            axxb_cv.calibrate_hand_eye(G, C, method=method, estimate_scale=True)
    A, B = relative_motions(scene)
    with pytest.raises(InvalidInputError, match=r"relative motions .*: andreff$"):
        axxb_cv.solve_axxb(A, B, method="park", estimate_scale=True)
    with pytest.raises(InvalidInputError, match="estimate_scale"):
        axxb_cv.solve_axxb(A, B, method="batch", estimate_scale=True)
    with pytest.raises(InvalidInputError, match="return_scale=True needs estimate_scale=True"):
        axxb_cv.solve_axxb(A, B, method="andreff", return_scale=True)


def test_scale_methods_are_the_solvers_with_the_option():
    for name in axxb_cv.available_methods():
        params = inspect.signature(get_method(name).load()).parameters
        has = "estimate_scale" in params and params["estimate_scale"].kind is inspect.Parameter.KEYWORD_ONLY
        assert has == (name in SCALE_METHODS), name


def test_motions_about_one_point_leave_the_scale_undetermined():
    # The flange only turns about one point q (pure wrist rotations): t_A = (I - R_A) q for
    # every motion, and any lambda fits with t_X shifted along.
    rng = np.random.default_rng(10)
    R = geo.so3_exp(0.6 * rng.standard_normal((8, 3)))
    p, q = np.array([0.5, 0.1, 0.4]), np.array([0.0, 0.02, 0.15])
    G = geo.make_transform(R, p - R @ q)
    X = geo.make_transform(geo.so3_exp(np.array([0.3, -0.2, 0.5])), [0.03, -0.05, 0.08])
    Y = geo.make_transform(geo.so3_exp(np.array([2.9, 0.1, 0.2])), [0.6, 0.0, 0.0])
    C = geo.se3_inverse(X) @ geo.se3_inverse(G) @ Y
    C[:, :3, 3] *= 0.37
    with pytest.raises(DegenerateMotionError, match="scale"):
        axxb_cv.calibrate_hand_eye(G, C, method="andreff", estimate_scale=True)


# ----------------------------------------------------------------------------------
# noisy data
# ----------------------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("method", SCALE_METHODS)
@pytest.mark.parametrize("setup", SETUPS)
def test_scale_within_one_percent_on_noisy_opencv_scenes(method, setup):
    # OpenCV's noise (0.002 rad, 0.005 per component on the camera) on 20 poses, the eye's
    # lengths 0.37 times the truth.  Held-out seeds 1000-1049: the largest error measured
    # is a few tenths of a percent, so 1 % is the contract with room for other seeds.
    lam = 0.37
    worst = 0.0
    for seed in range(1000, 1050):
        scene = opencv_scene(20, setup=setup, noise=True, random_state=seed)
        r = _quiet(T_gripper2base=scene.T_gripper2base, T_target2cam=_scaled(scene, lam), setup=setup,
                   method=method, estimate_scale=True)
        worst = max(worst, abs(r.scale / lam - 1.0))
    assert worst < 0.01


@pytest.mark.slow
@pytest.mark.parametrize("method", SCALE_METHODS)
def test_scale_std_matches_the_spread_over_recordings(method):
    # One scene (held-out seed 1011), 200 recordings with fresh camera noise (2 mrad, 2 mm per
    # component, before the scale): the predicted standard error against the empirical
    # spread.  200 trials estimate a spread to ~5 % (1 sd); the contract is 30 %, as for X's
    # covariance (tests/test_covariance.py).  Andreff's own least-squares figure
    # (extras["scale_std"]), which takes the 66 motions of 12 poses as independent, is
    # checked to be too small: what the covariance model is for.
    lam, n = 0.37, 12
    scene = random_scene(n, random_state=1011)
    rng = np.random.default_rng(1005)
    scales, predicted, solver_own = [], [], []
    for _ in range(200):
        C = scene.T_target2cam.copy()
        C[:, :3, :3] = geo.so3_exp(2e-3 * rng.standard_normal((n, 3))) @ C[:, :3, :3]
        C[:, :3, 3] += 2e-3 * rng.standard_normal((n, 3))
        C[:, :3, 3] *= lam
        r = _quiet(T_gripper2base=scene.T_gripper2base, T_target2cam=C, method=method,
                   estimate_scale=True)
        scales.append(r.scale)
        predicted.append(r.scale_std)
        solver_own.append(r.extras["scale_std"])
    empirical = float(np.std(scales))
    ratio = float(np.sqrt(np.mean(np.square(predicted)))) / empirical
    assert abs(ratio - 1.0) < 0.3, ratio
    assert abs(np.mean(scales) / lam - 1.0) < 3 * empirical / lam    # no visible bias
    if method == "andreff":
        assert float(np.sqrt(np.mean(np.square(solver_own)))) < 0.7 * empirical


def test_scale_marginalises_the_covariance():
    # The scale trades off against t_X: X's covariance with the scale free is at least the one
    # with the scale known (the same data in the robot's unit), in every direction.
    scene = random_scene(12, rotation_noise=2e-3, translation_noise=2e-3, random_state=12)
    lam = 0.37
    free = _quiet(T_gripper2base=scene.T_gripper2base, T_target2cam=_scaled(scene, lam),
                  method="andreff", estimate_scale=True)
    C = _scaled(scene, lam)
    C[:, :3, 3] /= free.scale
    known = _quiet(T_gripper2base=scene.T_gripper2base, T_target2cam=C, method="andreff")
    gap = np.linalg.eigvalsh(free.covariance - known.covariance)
    assert gap.min() > -1e-9 * np.abs(free.covariance).max()
    assert np.trace(free.covariance[3:, 3:]) > np.trace(known.covariance[3:, 3:])


@pytest.mark.parametrize("method", SCALE_METHODS)
def test_ransac_with_a_scale_drops_the_outlier_pose(method):
    # The selector compares the eye's translations in the robot's unit (prescaled by the
    # screw invariants), so the scaled eye's motions are inliers and the bad pose is not.
    scene = random_scene(12, rotation_noise=1e-3, translation_noise=1e-3, random_state=3)
    C = scene.T_target2cam.copy()
    # 5.7 deg and 2 cm off: a mis-detected target at one station.
    C[5] = C[5] @ geo.make_transform(geo.so3_exp(np.array([0.08, 0.06, 0.0])), [0.02, 0.0, 0.0])
    C[:, :3, 3] *= 0.37
    r = _quiet(T_gripper2base=scene.T_gripper2base, T_target2cam=C, method=method,
               estimate_scale=True, select=DualQuaternionRANSAC(random_state=0))
    assert r.extras["selection"]["outlier_poses"] == [5]
    # 1 mm camera noise on 11 clean poses (of lengths ~0.1-0.5 m): the scale to ~0.1 %.
    assert abs(r.scale / 0.37 - 1.0) < 0.01
    assert transform_errors(r.X, scene.X_true)[0] < 0.3


# ----------------------------------------------------------------------------------
# the unit diagnostic without estimate_scale
# ----------------------------------------------------------------------------------
def _factor_named(note):
    return float(re.search(r"measures lengths (\S+) times", note).group(1))


@pytest.mark.parametrize("lam", [1000.0, 0.001, 0.37, 2.5])
@pytest.mark.parametrize("setup", SETUPS)
def test_a_common_factor_is_named_and_estimate_scale_suggested(lam, setup):
    scene = opencv_scene(12, setup=setup, noise=True, random_state=13)
    with pytest.warns(HandEyeWarning, match="unit mismatch"):
        r = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, _scaled(scene, lam), setup=setup,
                                       method="park")
    notes = _unit_notes(r)
    assert len(notes) == 1
    # OpenCV's noise on 12 poses: the factor to a few tenths of a percent; 2 % is its print.
    assert _factor_named(notes[0]) == pytest.approx(lam, rel=0.02)
    assert "estimate_scale=True" in notes[0] and "same unit" in notes[0]
    # With the scale estimated, nothing to say about units.
    fixed = _quiet(T_gripper2base=scene.T_gripper2base, T_target2cam=_scaled(scene, lam), setup=setup,
                   method="andreff", estimate_scale=True)
    assert _unit_notes(fixed) == []


def test_the_gripper_in_another_unit_is_named_too():
    scene = random_scene(10, rotation_noise=1e-3, translation_noise=1e-3, random_state=14)
    G = scene.T_gripper2base.copy()
    G[:, :3, 3] *= 1000.0                     # gripper in millimetres, camera in metres
    r = _quiet(T_gripper2base=G, T_target2cam=scene.T_target2cam, method="park")
    (note,) = _unit_notes(r)
    assert _factor_named(note) == pytest.approx(1e-3, rel=0.02)


def test_the_scale_estimate_is_robust_to_an_outlier_pose():
    scene = random_scene(12, rotation_noise=1e-3, translation_noise=1e-3, random_state=3)
    C = _scaled(scene, 0.37)
    C[5] = C[5] @ geo.make_transform(geo.so3_exp(np.array([0.3, 0.2, 0.0])), [0.2, 0.0, 0.0])
    est = screw_scale(PoseMotions(scene.T_gripper2base, C))
    # A weighted median: the 11 motions of the bad pose (of 66) do not move it beyond the noise.
    assert est.factor == pytest.approx(0.37, rel=0.01)


@pytest.mark.slow
def test_no_unit_alarm_on_correct_units_with_realistic_noise():
    # Held-out seeds 2000-2029: OpenCV's noise at 5, 10 and 20 poses, isotropic camera noise of
    # 2 mrad / 2 mm, both setups; and the UR5 rig's realistic models (anisotropic, PnP camera;
    # flange-twist, joint and kinematic-model robot errors).  On the tuning seeds the estimate
    # stayed within 5.5 % of 1 (the bound is 10 %, and a deviation must also be significant).
    for seed in range(2000, 2030):
        for setup in SETUPS:
            for n in (5, 10, 20):
                for scene in (opencv_scene(n, setup=setup, noise=True, random_state=seed),
                              random_scene(n, setup=setup, rotation_noise=2e-3, translation_noise=2e-3,
                                           random_state=seed)):
                    r = _quiet(T_gripper2base=scene.T_gripper2base, T_target2cam=scene.T_target2cam,
                               setup=setup, method="park")
                    assert _unit_notes(r) == [], (seed, setup, n)
    for seed in range(2000, 2004):
        for camera in ("anisotropic", "pnp"):
            for robot in ("twist", "joints", "kinematic"):
                for setup in SETUPS:
                    scene = rig_scene(12, setup=setup, camera_noise=camera, robot_noise=robot,
                                      random_state=seed)
                    r = _quiet(T_gripper2base=scene.T_gripper2base, T_target2cam=scene.T_target2cam,
                               setup=setup, method="park")
                    assert _unit_notes(r) == [], (seed, camera, robot, setup)


@pytest.mark.parametrize("name", ["visp", "moveit", "camodocal", "opencv"])
def test_no_unit_alarm_on_real_recordings(name):
    # Real robots and cameras in one unit (metres; OpenCV's recording in millimetres): the
    # screw-invariant scale is within 3.5 % of 1 on all four.
    axxb_datasets.require(name)
    if name == "visp":
        G, C, _ = axxb_datasets.load_visp()
        setup = "eye_in_hand"
    elif name == "moveit":
        G, C, _ = axxb_datasets.load_moveit()
        setup = "eye_to_hand"
    elif name == "camodocal":
        G, C, _ = axxb_datasets.load_camodocal()
        setup = "eye_to_hand"
    else:
        B, C, _, _ = axxb_datasets.load_opencv_robot_world()
        G, setup = np.linalg.inv(B), "eye_in_hand"
    r = _quiet(T_gripper2base=G, T_target2cam=C, setup=setup, method="park")
    assert _unit_notes(r) == []
    robot = G if setup == "eye_in_hand" else geo.se3_inverse(G)    # the solvers' form
    assert abs(screw_scale(PoseMotions(robot, C)).factor - 1.0) < 0.05


def test_a_small_scale_error_is_below_the_threshold():
    # 5 % (a slightly mis-sized target) is not a unit mix-up: below UNIT_FACTOR, no note.
    assert UNIT_FACTOR > 1.05
    scene = opencv_scene(20, noise=True, random_state=15)
    r = _quiet(T_gripper2base=scene.T_gripper2base, T_target2cam=_scaled(scene, 1.05), method="park")
    assert _unit_notes(r) == []
