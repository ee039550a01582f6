"""Robot-world/hand-eye calibration ``A_i X = Z B_i``: the cv2 façade, the pythonic entry, the methods.

``A_i`` = world2cam, ``B_i`` = base2gripper, ``X`` = base2world, ``Z`` = gripper2cam (OpenCV's
``calibrateRobotWorldHandEye`` naming, :mod:`axxb_cv.robot_world`).

What OpenCV tests (modules/calib3d/test/test_calibration_hand_eye.cpp) and what is ported here:

* ``Calib3d_CalibrateRobotWorldHandEye.regression``: the real recording of
  ``tests/data/opencv_robot_world_hand_eye`` (world2cam rotations passed as rotation
  vectors), Shah and Li, X and Z within 1 deg and 50 mm of Tabb's reference:
  :func:`test_real_recording_within_opencv_bounds`, for all four methods; the tests skip, with
  the reason, when the folder is absent.
* OpenCV has no synthetic robot-world test.  Its eye-in-hand generator (``simulateDataEyeInHand``)
  draws this problem's data, read as ``A_i = C_i``, ``B_i = inv(G_i)``, ``X = inv(target2base)``,
  ``Z = inv(cam2gripper)`` (:func:`axxb_cv.synthetic.opencv_robot_world_scene`), so its 100
  trials of 10 poses, with and without its noise, are the parity scenes here, with the
  tolerances of that test: 1e-8 against the truth on clean data, 2e-2 (rotation vector) and 5e-2
  (translation) on noisy data; against cv2, 1e-9 wherever both compute the same quantity.

Seeds: the code and the bounds were tuned on the scenes of seeds 0-99 (``TUNING_SEEDS``, also the
benchmark's); the tests run on the held-out seeds 1000-1099 (``SEEDS``).  Statistical tests are
marked ``slow``.
"""
from __future__ import annotations

import functools
import subprocess
import sys
import warnings

import cv2
import numpy as np
import pytest

import axxb_cv
from axxb_cv import geometry as geo
from axxb_cv import registry
from axxb_cv import robot_world as rw
from axxb_cv.errors import DegenerateMotionError, HandEyeWarning, InvalidInputError
from axxb_cv._motions import check_rotation_scatter
from axxb_cv.synthetic import opencv_robot_world_scene, parallel_axis_scene, pure_translation_scene
from axxb_cv._validation import as_rotation_batch

import axxb_datasets

METHODS = ("shah", "li", "dornaika_horaud", "maximum_likelihood")
CLOSED_FORMS = ("shah", "li", "dornaika_horaud")
CV2_CODES = {"shah": cv2.CALIB_ROBOT_WORLD_HAND_EYE_SHAH, "li": cv2.CALIB_ROBOT_WORLD_HAND_EYE_LI}
N_TRIALS = 100
TUNING_SEEDS = range(N_TRIALS)
SEEDS = range(1000, 1000 + N_TRIALS)
# OpenCV's noisy-data tolerances of its eye-in-hand test (largest component of the rotation-vector
# error, rad; of the translation error, scene unit), on the scenes it draws.
CV_TOL_RVEC = 2e-2
CV_TOL_T = 5e-2
# OpenCV's robot-world regression bounds on the real recording.
REAL_MAX_DEG = 1.0
REAL_MAX_MM = 50.0


def _transforms(out):
    """``(X, Z)`` (4, 4) from a cv2-style answer ``(R_X, t_X, R_Z, t_Z)``."""
    R_X, t_X, R_Z, t_Z = out
    return geo.make_transform(R_X, np.ravel(t_X)), geo.make_transform(R_Z, np.ravel(t_Z))


def _errors(X, Z, X_ref, Z_ref):
    """``(X rotation deg, X translation, Z rotation deg, Z translation)`` against references."""
    return np.array([geo.rotation_distance_deg(X[:3, :3], X_ref[:3, :3]),
                     np.linalg.norm(X[:3, 3] - X_ref[:3, 3]),
                     geo.rotation_distance_deg(Z[:3, :3], Z_ref[:3, :3]),
                     np.linalg.norm(Z[:3, 3] - Z_ref[:3, 3])])


def _deviation(out, ref):
    """Largest entry of ``|R - R_ref|`` and ``|t - t_ref| / max(1, |t_ref|)`` over both outputs."""
    worst = 0.0
    for a, b in zip(out, ref):
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        worst = max(worst, float(np.abs(a - b).max() / max(1.0, np.abs(b).max())))
    return worst


@functools.lru_cache(maxsize=None)
def _noisy_trials(robot_noise: bool = False):
    """Per held-out seed: the scene, our four answers and cv2's two (cv2-style tuples)."""
    trials = []
    for seed in SEEDS:
        scene = opencv_robot_world_scene(10, noise=True, robot_noise=robot_noise, random_state=seed)
        args = scene.cv2_args()
        ours = {m: rw.calibrateRobotWorldHandEye(*args, method=m) for m in METHODS}
        theirs = {m: cv2.calibrateRobotWorldHandEye(*args, method=c) for m, c in CV2_CODES.items()}
        trials.append((scene, ours, theirs))
    return trials


def _rms_errors(trials, pick):
    """RMS over the trials of :func:`_errors` of the answer ``pick(ours, theirs)``."""
    e = [_errors(*_transforms(pick(ours, theirs)), scene.X_true, scene.Z_true)
         for scene, ours, theirs in trials]
    return np.sqrt(np.mean(np.square(e), axis=0))


# ----------------------------------------------------------------------------- constants

def test_constants_are_cv2s_and_ours_do_not_collide():
    # cv2's two with cv2's values; ours from 100, as the hand-eye constants beyond OpenCV's.
    assert axxb_cv.CALIB_ROBOT_WORLD_HAND_EYE_SHAH == cv2.CALIB_ROBOT_WORLD_HAND_EYE_SHAH == 0
    assert axxb_cv.CALIB_ROBOT_WORLD_HAND_EYE_LI == cv2.CALIB_ROBOT_WORLD_HAND_EYE_LI == 1
    codes = list(axxb_cv.ROBOT_WORLD_METHOD_NAMES)
    assert len(set(codes)) == len(codes) == 4
    assert axxb_cv.CALIB_ROBOT_WORLD_HAND_EYE_DORNAIKA_HORAUD >= 100
    assert axxb_cv.CALIB_ROBOT_WORLD_HAND_EYE_MAXIMUM_LIKELIHOOD >= 100
    for code, name in axxb_cv.ROBOT_WORLD_METHOD_NAMES.items():
        assert rw.robot_world_method_name(code) == name
        assert rw.robot_world_method_name(name.upper()) == name
        assert rw.robot_world_method_name("CALIB_ROBOT_WORLD_HAND_EYE_" + name.upper()) == name


def test_constants_derive_from_the_registry_rows():
    # The robot-world methods are rows of the one registry, under problem="robot_world".
    rows = registry.methods("robot_world")
    assert [m.name for m in rows] == list(METHODS)
    for m in rows:
        constant = "CALIB_ROBOT_WORLD_HAND_EYE_" + m.name.upper()
        assert getattr(axxb_cv, constant) == getattr(rw, constant) == m.code
        assert axxb_cv.ROBOT_WORLD_METHOD_NAMES[m.code] == m.name
    assert rw.solve_shah is registry.get_method("shah", "robot_world").load()


def test_importing_the_package_loads_no_robot_world_solver(tmp_path):
    # As for the hand-eye methods, the registry imports a solver's module on first use.
    code = ("import sys, axxb_cv, axxb_cv.robot_world as rw; "
            "names = ('shah', 'li', 'dornaika_horaud', 'robot_world_likelihood'); "
            "loaded = [n for n in names if 'axxb_cv.solvers.' + n in sys.modules]; "
            "rw.solve_li; "
            "print(loaded, 'axxb_cv.solvers._li' in sys.modules)")
    out = subprocess.run([sys.executable, "-I", "-c", code], cwd=tmp_path, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[] True"


# ----------------------------------------------------------------------------- parity with cv2

@pytest.mark.parametrize("method", list(CV2_CODES))
def test_noise_free_equals_cv2_and_truth(method):
    # Held-out seeds: worst deviation from cv2 3.2e-13 (Shah) and 4.3e-14 (Li), measured.
    worst = worst_truth = 0.0
    for seed in SEEDS:
        scene = opencv_robot_world_scene(10, random_state=seed)
        out = rw.calibrateRobotWorldHandEye(*scene.cv2_args(), method=CV2_CODES[method])
        ref = cv2.calibrateRobotWorldHandEye(*scene.cv2_args(), method=CV2_CODES[method])
        assert [a.shape for a in out] == [(3, 3), (3, 1), (3, 3), (3, 1)]
        assert all(a.dtype == np.float64 for a in out)
        worst = max(worst, _deviation(out, ref))
        X, Z = _transforms(out)
        worst_truth = max(worst_truth, np.abs(X - scene.X_true).max(), np.abs(Z - scene.Z_true).max())
    assert worst < 1e-9, f"{method}: worst deviation from cv2 {worst:.3g}"
    assert worst_truth < 1e-8, f"{method}: worst error against the truth {worst_truth:.3g}"


@pytest.mark.parametrize("method", ["dornaika_horaud", "maximum_likelihood"])
def test_noise_free_beyond_cv2_recover_the_truth(method):
    # OpenCV's clean-data tolerance; the first 30 held-out seeds (maximum likelihood is the slow one).
    for seed in SEEDS[:30]:
        scene = opencv_robot_world_scene(10, random_state=seed)
        X, Z = _transforms(rw.calibrateRobotWorldHandEye(*scene.cv2_args(), method=method))
        assert np.abs(X - scene.X_true).max() < 1e-8
        assert np.abs(Z - scene.Z_true).max() < 1e-8


@pytest.mark.slow
def test_noisy_shah_equals_cv2():
    # Shah's equations have no unit to weigh: ours is cv2's to rounding on noisy data too
    # (held-out worst 1.7e-13, measured).
    worst = max(_deviation(ours["shah"], theirs["shah"]) for _, ours, theirs in _noisy_trials())
    assert worst < 1e-9


@pytest.mark.slow
def test_noisy_li_differs_from_cv2_by_its_weighting_and_is_more_accurate():
    # cv2 solves Li's 9 rotation and 3 translation rows per pose in the user's unit; ours weighs
    # them by their residual levels (unit-invariant), so noisy answers differ, by about the
    # noise's own error in rotation and half of it in translation (held-out RMS deviation over
    # cv2's RMS error: 0.95, 0.51, 1.01, 0.50; measured), and ours is the more accurate in all
    # four quantities (held-out RMS error, ours / cv2's: 0.76, 0.97, 0.74, 0.98 for X rotation,
    # X translation, Z rotation, Z translation; measured).
    trials = _noisy_trials()
    ours = _rms_errors(trials, lambda o, t: o["li"])
    theirs = _rms_errors(trials, lambda o, t: t["li"])
    assert np.all(ours <= theirs), (ours, theirs)
    dev = [_errors(*_transforms(o["li"]), *_transforms(t["li"])) for _, o, t in trials]
    assert np.all(np.sqrt(np.mean(np.square(dev), axis=0)) < 1.25 * theirs)


@pytest.mark.slow
@pytest.mark.parametrize("method", METHODS)
def test_noisy_within_opencv_tolerances(method):
    # Held-out worst over the closed forms: rotation vector 0.0061 (of 0.02), translation 0.0345
    # (of 0.05); measured.
    for scene, ours, _ in _noisy_trials():
        X, Z = _transforms(ours[method])
        for T, T_true in ((X, scene.X_true), (Z, scene.Z_true)):
            assert np.abs(geo.so3_log(T[:3, :3]) - geo.so3_log(T_true[:3, :3])).max() < CV_TOL_RVEC
            assert np.abs(T[:3, 3] - T_true[:3, 3]).max() < CV_TOL_T


@pytest.mark.slow
def test_maximum_likelihood_beats_shah_and_li_by_a_third():
    # The target: maximum likelihood's RMS error at most 1/1.3 of the better of Shah and Li (cv2's
    # and ours) for X and Z, rotation and translation, on OpenCV's noisy scenes.  Held-out
    # ratios to the better of cv2's: 1.86, 1.50, 2.11, 1.53; of ours: 1.43, 1.45, 1.57, 1.50
    # (measured; benchmarks/bench_robot_world.py).
    trials = _noisy_trials()
    ml = _rms_errors(trials, lambda o, t: o["maximum_likelihood"])
    for pick in (lambda o, t: t["shah"], lambda o, t: t["li"], lambda o, t: o["shah"],
                 lambda o, t: o["li"], lambda o, t: o["dornaika_horaud"]):
        assert np.all(_rms_errors(trials, pick) >= 1.3 * ml)


# ----------------------------------------------------------------------------- units

@pytest.mark.parametrize("method", METHODS)
def test_units_do_not_change_the_answer(method):
    # The same noisy scene in metres and in millimetres: the same rotations, 1000x the
    # translations, to rounding (Li included, unlike cv2's: see the next test).
    m = opencv_robot_world_scene(10, noise=True, random_state=1001)
    mm = opencv_robot_world_scene(10, noise=True, random_state=1001, scale=1000.0)
    X_m, Z_m = _transforms(rw.calibrateRobotWorldHandEye(*m.cv2_args(), method=method))
    X_mm, Z_mm = _transforms(rw.calibrateRobotWorldHandEye(*mm.cv2_args(), method=method))
    for T_m, T_mm in ((X_m, X_mm), (Z_m, Z_mm)):
        np.testing.assert_allclose(T_mm[:3, :3], T_m[:3, :3], atol=1e-9)
        np.testing.assert_allclose(T_mm[:3, 3], 1000.0 * T_m[:3, 3], rtol=1e-9, atol=1e-9)


def test_cv2_li_depends_on_the_unit():
    # Why ours differs from cv2's Li on noisy data: cv2's answer moves with the unit (0.11 deg
    # on this scene, measured).
    m = opencv_robot_world_scene(10, noise=True, random_state=1001)
    mm = opencv_robot_world_scene(10, noise=True, random_state=1001, scale=1000.0)
    R_m = cv2.calibrateRobotWorldHandEye(*m.cv2_args(), method=cv2.CALIB_ROBOT_WORLD_HAND_EYE_LI)[0]
    R_mm = cv2.calibrateRobotWorldHandEye(*mm.cv2_args(), method=cv2.CALIB_ROBOT_WORLD_HAND_EYE_LI)[0]
    assert geo.rotation_distance_deg(R_m, R_mm) > 0.01


# ----------------------------------------------------------------------------- inputs and outputs

def _forms(scene):
    """Every input form cv2 takes (and a few it does not), as ``{name: args}``."""
    A, B = scene.T_world2cam, scene.T_base2gripper
    rv = geo.so3_log(A[:, :3, :3])
    return {
        "lists of (3, 3) and (3, 1)": scene.cv2_args(),
        "rotation vectors (3, 1)": ([v.reshape(3, 1) for v in rv],) + scene.cv2_args()[1:],
        "rotation vectors (1, 3) and (3,)": ([v.reshape(1, 3) for v in rv],
                                             [t.copy() for t in A[:, :3, 3]],
                                             scene.cv2_args()[2], scene.cv2_args()[3]),
        "stacked arrays": (A[:, :3, :3].copy(), A[:, :3, 3].copy(), B[:, :3, :3].copy(),
                           B[:, :3, 3:4].copy()),
        "stacked rotation vectors": (rv, A[:, :3, 3].copy()) + scene.cv2_args()[2:],
        "tuples": tuple(tuple(x) for x in scene.cv2_args()),
    }


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("form", list(_forms(opencv_robot_world_scene(6, random_state=1002))))
def test_every_input_form_gives_the_same_answer(form, method):
    scene = opencv_robot_world_scene(6, noise=True, random_state=1002)
    ref = rw.calibrateRobotWorldHandEye(*scene.cv2_args(), method=method)
    out = rw.calibrateRobotWorldHandEye(*_forms(scene)[form], method=method)
    # Rotation vectors are converted to matrices (rounding), so the answers agree to 1e-9.
    assert _deviation(out, ref) < 1e-9


def test_float32_input_is_accepted_like_cv2():
    scene = opencv_robot_world_scene(8, noise=True, random_state=1003)
    args32 = [[np.asarray(x, dtype=np.float32) for x in arg] for arg in scene.cv2_args()]
    args64 = [[x.astype(np.float64) for x in arg] for arg in args32]
    out = rw.calibrateRobotWorldHandEye(*args32)
    # float32 matrices are rotations to ~1e-7 only: they are projected first, so compare with
    # the same numbers in float64 (projected the same way) and with cv2 to float32's precision.
    assert _deviation(out, rw.calibrateRobotWorldHandEye(*args64)) < 1e-9
    assert _deviation(out, cv2.calibrateRobotWorldHandEye(*args32)) < 1e-4


def test_outputs_filled_in_place_like_cv2():
    scene = opencv_robot_world_scene(8, noise=True, random_state=1004)
    outs = [np.zeros((3, 3)), np.zeros((3, 1)), np.zeros((3, 3)), np.zeros((3, 1))]
    got = rw.calibrateRobotWorldHandEye(*scene.cv2_args(), *outs, rw.CALIB_ROBOT_WORLD_HAND_EYE_LI)
    assert all(g is o for g, o in zip(got, outs))
    ref = cv2.calibrateRobotWorldHandEye(*scene.cv2_args(), method=cv2.CALIB_ROBOT_WORLD_HAND_EYE_SHAH)
    got = rw.calibrateRobotWorldHandEye(*scene.cv2_args(), *outs)   # default: Shah, as cv2
    assert _deviation(got, ref) < 1e-9
    # Arrays that cannot hold the answer (wrong shape or dtype) are not written: the answer is new.
    bad = np.zeros((3, 3), dtype=np.float32)
    got = rw.calibrateRobotWorldHandEye(*scene.cv2_args(), R_base2world=bad)
    assert got[0] is not bad and not bad.any()


# ----------------------------------------------------------------------------- refusals

@pytest.mark.parametrize("api", ["cv2", "pythonic"])
def test_fewer_than_three_poses_cannot_determine_x_and_z(api):
    scene = opencv_robot_world_scene(2, random_state=1005)
    with pytest.raises(DegenerateMotionError, match="at least 3 poses") as info:
        if api == "cv2":
            rw.calibrateRobotWorldHandEye(*scene.cv2_args())
        else:
            rw.calibrate_robot_world_hand_eye(scene.T_world2cam, scene.T_base2gripper)
    assert isinstance(info.value, cv2.error)     # cv2 code catching cv2.error keeps working


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("make, match", [(parallel_axis_scene, "axes are parallel"),
                                         (pure_translation_scene, "pure translations")])
def test_degenerate_poses_are_refused(make, match, method):
    # cv2's Shah returns an arbitrary rotation about the parallel axes and raises "determinant(R)
    # is null" for pure translations; every method here names the cause.  (The pythonic entry
    # then solves what such poses determine: tests/test_restricted_api.py.)
    scene = make(6, random_state=1006)
    A, B = scene.T_target2cam, geo.se3_inverse(scene.T_gripper2base)
    with pytest.raises(DegenerateMotionError, match=match):
        rw.solve_robot_world(A, B, method)


def test_refusals_name_the_robot_world_poses_and_unknowns():
    # The determinacy test is the hand-eye one on G = inv(B), C = A; its message speaks of this
    # problem's poses and of X and Z.
    parallel = parallel_axis_scene(6, random_state=1006)
    still = pure_translation_scene(6, random_state=1006)
    good = opencv_robot_world_scene(6, random_state=3)
    with pytest.raises(DegenerateMotionError) as info:
        rw.solve_robot_world(parallel.T_target2cam, geo.se3_inverse(parallel.T_gripper2base), "shah")
    assert str(info.value).startswith(
        "X (base2world) and Z (gripper2cam) are undetermined: all robot (B_i = base2gripper) "
        "rotation axes are parallel (axis spread ")
    with pytest.raises(DegenerateMotionError) as info:
        rw.solve_robot_world(still.T_target2cam, good.T_base2gripper, "li")
    message = str(info.value)
    assert message.startswith("X (base2world) and Z (gripper2cam) are undetermined: the camera "
                              "(A_i = world2cam) motions are (almost) pure translations")
    assert "the rotations cannot determine X and Z; add motions" in message


# Each degenerate recording with the side the test names first: (robot poses, camera poses).
def _degenerate_poses():
    parallel = parallel_axis_scene(6, random_state=1006)
    still = pure_translation_scene(6, random_state=1006)
    good = opencv_robot_world_scene(6, random_state=3)
    return {
        "parallel axes": (parallel.T_target2cam, geo.se3_inverse(parallel.T_gripper2base),
                          "all robot (B_i = base2gripper) rotation axes are parallel (axis spread "),
        "robot translates": (good.T_world2cam, geo.se3_inverse(still.T_gripper2base),
                             "the robot (B_i = base2gripper) motions are (almost) pure translations"),
        "camera translates": (still.T_target2cam, good.T_base2gripper,
                              "the camera (A_i = world2cam) motions are (almost) pure translations"),
    }


@pytest.mark.parametrize("case", ["parallel axes", "robot translates", "camera translates"])
@pytest.mark.parametrize("method", METHODS)
def test_degenerate_messages_name_only_robot_world_quantities(case, method):
    # The determinacy test is worded for A_i X = Z B_i where it is made, not translated from the
    # hand-eye wording: no trace of the hand-eye sides (gripper A, camera B) or of X alone.
    A, B, start = _degenerate_poses()[case]
    with pytest.raises(DegenerateMotionError) as info:
        rw.solve_robot_world(A, B, method)
    message = str(info.value)
    assert message.startswith("X (base2world) and Z (gripper2cam) are undetermined: " + start)
    for hand_eye in ("gripper (A)", "camera (B)", "determine X;"):
        assert hand_eye not in message
    if "translations" in start:
        assert "the rotations cannot determine X and Z; add motions" in message


def test_rotation_scatter_check_words_what_its_caller_names():
    still = [np.zeros((3, 3)), np.eye(3)]
    one_axis = [np.eye(3), np.diag([1.0, 0.0, 0.0])]
    with pytest.raises(DegenerateMotionError) as info:
        check_rotation_scatter(still, 5)
    assert str(info.value) == (
        "the gripper (A) motions are (almost) pure translations (RMS rotation 0 deg): the "
        "rotations cannot determine X; add motions that rotate by tens of degrees")
    with pytest.raises(DegenerateMotionError) as info:
        check_rotation_scatter(still, 5, "P: ", sides=("left", "right"), unknown="U and V")
    assert str(info.value) == (
        "P: the left motions are (almost) pure translations (RMS rotation 0 deg): the "
        "rotations cannot determine U and V; add motions that rotate by tens of degrees")
    with pytest.raises(DegenerateMotionError) as info:
        check_rotation_scatter(one_axis, 1, sides=("left", "right"), unknown="U and V")
    assert str(info.value).startswith("all right rotation axes are parallel (axis spread 0 deg)")


def test_unknown_method_is_refused_where_cv2_returns_zeros():
    scene = opencv_robot_world_scene(6, random_state=1007)
    zeros = cv2.calibrateRobotWorldHandEye(*scene.cv2_args(), method=7)
    assert not any(np.any(a) for a in zeros)
    with pytest.raises(InvalidInputError, match="not a known robot-world method"):
        rw.calibrateRobotWorldHandEye(*scene.cv2_args(), method=7)
    with pytest.raises(InvalidInputError, match="not a known robot-world method"):
        rw.calibrate_robot_world_hand_eye(scene.T_world2cam, scene.T_base2gripper, method="tsai")


def test_malformed_input_is_refused_naming_the_argument():
    scene = opencv_robot_world_scene(6, random_state=1008)
    RA, tA, RB, tB = scene.cv2_args()
    with pytest.raises(InvalidInputError, match="same number of poses"):
        rw.calibrateRobotWorldHandEye(RA, tA, RB[:5], tB[:5])
    bad = [R.copy() for R in RB]
    bad[3] = 2.0 * bad[3]
    with pytest.raises(InvalidInputError, match=r"R_base2gripper\[3\] is not a rotation"):
        rw.calibrateRobotWorldHandEye(RA, tA, bad, tB)
    nan = [t.copy() for t in tA]
    nan[2][1] = np.nan
    with pytest.raises(InvalidInputError, match=r"t_world2cam\[2\]"):
        rw.calibrateRobotWorldHandEye(RA, nan, RB, tB)
    T = scene.T_base2gripper.copy()
    T[1, 3, 0] = 1.0
    with pytest.raises(InvalidInputError, match=r"T_base2gripper\[1\] has bottom row"):
        rw.calibrate_robot_world_hand_eye(scene.T_world2cam, T)


def test_unknown_options_are_refused():
    scene = opencv_robot_world_scene(6, random_state=1009)
    A, B = scene.T_world2cam, scene.T_base2gripper
    with pytest.raises(InvalidInputError, match="unknown option"):
        rw.calibrate_robot_world_hand_eye(A, B, method="shah", equilibrate=False)
    with pytest.raises(InvalidInputError, match="unknown option"):
        rw.calibrate_robot_world_hand_eye(A, B, loss_of_nothing=1)
    # The hand-eye ML's setup is fixed by the mapping of A X = Z B onto it.
    with pytest.raises(InvalidInputError, match="setup is not an option"):
        rw.calibrate_robot_world_hand_eye(A, B, setup="eye_to_hand")


def test_inverted_robot_poses_are_named_in_a_warning():
    # gripper2base passed for base2gripper: the motions' angles still agree but no X, Z fits;
    # the answer is still returned (cv2's contract), with the probable cause.
    scene = opencv_robot_world_scene(10, noise=True, random_state=1010)
    G = geo.se3_inverse(scene.T_base2gripper)
    args = scene.cv2_args()[:2] + ([R.copy() for R in G[:, :3, :3]],
                                   [t.reshape(3, 1) for t in G[:, :3, 3]])
    with pytest.warns(HandEyeWarning, match="probably holds gripper2base"):
        rw.calibrateRobotWorldHandEye(*args)
    with pytest.warns(HandEyeWarning, match="T_base2gripper probably holds gripper2base") as record:
        result = rw.calibrate_robot_world_hand_eye(scene.T_world2cam, G, method="shah")
    assert result.diagnostics == [str(record[0].message)]
    with warnings.catch_warnings():
        warnings.simplefilter("error", HandEyeWarning)   # right inputs: nothing to say
        result = rw.calibrate_robot_world_hand_eye(scene.T_world2cam, scene.T_base2gripper)
    assert result.diagnostics == []


# ----------------------------------------------------------------------------- pythonic result

@pytest.mark.parametrize("method", METHODS)
def test_result_holds_x_z_residuals_and_covariance(method):
    scene = opencv_robot_world_scene(10, noise=True, random_state=1011)
    A, B = scene.T_world2cam, scene.T_base2gripper
    r = rw.calibrate_robot_world_hand_eye(A, B, method=method)
    assert r.method == method and r.n_poses == 10
    for T in (r.X, r.Z):
        assert T.shape == (4, 4) and np.all(np.isfinite(T))
        assert geo.orthonormality_error(T[:3, :3]) < 1e-12 and np.linalg.det(T[:3, :3]) > 0
    np.testing.assert_allclose(r.cam2gripper, geo.se3_inverse(r.Z), atol=1e-15)
    # Per pose: the angle between A_i X and Z B_i, and the camera-frame distance of the target's
    # origin from where Z B_i X^-1 puts it.
    AX, ZB = A @ r.X, r.Z @ B
    np.testing.assert_allclose(r.rotation_residuals_deg,
                               geo.rotation_distance_deg(AX[:, :3, :3], ZB[:, :3, :3]), atol=1e-9)
    predicted = r.Z @ B @ geo.se3_inverse(r.X)
    np.testing.assert_allclose(r.translation_residuals,
                               np.linalg.norm(predicted[:, :3, 3] - A[:, :3, 3], axis=1), atol=1e-12)
    assert r.rms_rotation_deg == pytest.approx(np.sqrt(np.mean(r.rotation_residuals_deg ** 2)))
    assert r.rms_translation == pytest.approx(np.sqrt(np.mean(r.translation_residuals ** 2)))
    # The camera noise is 0.002 rad and 0.005 per component: residuals of that order.
    assert 0.05 < r.rms_rotation_deg < 0.5 and 0.002 < r.rms_translation < 0.02
    C = r.covariance
    assert C.shape == (12, 12) and np.all(np.isfinite(C))
    np.testing.assert_allclose(C, C.T, atol=0)
    assert np.linalg.eigvalsh(C)[0] > 0
    assert r.standard_deviations.shape == (12,)
    assert method in repr(r)


def test_default_method_is_maximum_likelihood():
    scene = opencv_robot_world_scene(8, noise=True, random_state=1012)
    r = rw.calibrate_robot_world_hand_eye(scene.T_world2cam, scene.T_base2gripper)
    assert r.method == "maximum_likelihood"
    X, Z = _transforms(rw.calibrateRobotWorldHandEye(
        *scene.cv2_args(), method=rw.CALIB_ROBOT_WORLD_HAND_EYE_MAXIMUM_LIKELIHOOD))
    np.testing.assert_allclose(r.X, X, atol=1e-12)
    np.testing.assert_allclose(r.Z, Z, atol=1e-12)


def test_li_without_equilibration_is_exact_on_clean_data():
    scene = opencv_robot_world_scene(10, random_state=1013)
    r = rw.calibrate_robot_world_hand_eye(scene.T_world2cam, scene.T_base2gripper, method="li",
                                          equilibrate=False)
    assert np.abs(r.X - scene.X_true).max() < 1e-8 and np.abs(r.Z - scene.Z_true).max() < 1e-8
    assert r.extras["translation_weight"] == 1.0


@pytest.mark.parametrize("method", METHODS)
def test_half_turns_are_no_special_case(method):
    # X and Z rotating by 179.9 deg: Dornaika-Horaud's quaternion signs (fixed per pose from a
    # sign-free estimate) and the rotation-block normalisation of Shah and Li still recover them.
    rng = np.random.default_rng(1014)
    axis_x, axis_z = rng.standard_normal(3), rng.standard_normal(3)
    half = np.radians(179.9)
    X = geo.make_transform(geo.so3_exp(half * axis_x / np.linalg.norm(axis_x)), [0.3, -1.2, 2.0])
    Z = geo.make_transform(geo.so3_exp(half * axis_z / np.linalg.norm(axis_z)), [0.05, 0.1, -0.2])
    B = geo.make_transform(geo.so3_exp(0.6 * rng.standard_normal((8, 3))), rng.uniform(-1, 1, (8, 3)))
    A = Z @ B @ geo.se3_inverse(X)
    r = rw.calibrate_robot_world_hand_eye(A, B, method=method)
    assert np.abs(r.X - X).max() < 1e-8 and np.abs(r.Z - Z).max() < 1e-8


# ----------------------------------------------------------------------------- covariance

def test_inverse_covariance_is_the_first_order_map():
    # inv(T exp(xi)) = inv(T) exp(-Ad(T) xi) to first order, so cov -> Ad cov Ad^T.
    rng = np.random.default_rng(1015)
    T = geo.make_transform(geo.so3_exp(rng.standard_normal(3)), rng.standard_normal(3))
    xi = 1e-7 * rng.standard_normal(6)
    Ti = geo.se3_inverse(T)
    D = Ti @ geo.se3_exp(-geo.se3_adjoint(T) @ xi)
    np.testing.assert_allclose(geo.se3_inverse(T @ geo.se3_exp(xi)), D, atol=1e-13)
    cov = np.diag(rng.uniform(1, 2, 6))
    Ad = geo.se3_adjoint(T)
    np.testing.assert_allclose(rw.inverse_covariance(cov, T), Ad @ cov @ Ad.T)


def test_ml_covariance_is_the_hand_eye_covariance_in_the_output_frames():
    scene = opencv_robot_world_scene(10, noise=True, random_state=1016)
    A, B = scene.T_world2cam, scene.T_base2gripper
    r = rw.calibrate_robot_world_hand_eye(A, B)
    he = axxb_cv.calibrate_hand_eye(geo.se3_inverse(B), A)      # the same estimator: G = inv(B), C = A
    np.testing.assert_allclose(r.cam2gripper, he.X, atol=1e-10)
    np.testing.assert_allclose(geo.se3_inverse(r.X), he.Y, atol=1e-10)
    scale = np.sqrt(np.outer(np.diag(r.covariance), np.diag(r.covariance)))
    np.testing.assert_allclose(r.covariance[6:, 6:], rw.inverse_covariance(he.covariance, he.X),
                               atol=1e-8 * scale[6:, 6:].max())


def _scatter_and_prediction(method, seed, n_trials):
    """Empirical RMS of ``[xi_X, xi_Z]`` over noisy repetitions of one scene, and the mean
    predicted standard deviations (12,).  Camera noise ``exp(hat(w)) R``, ``t + v``, 2 mrad and
    5 mm per component (OpenCV's levels)."""
    base = opencv_robot_world_scene(10, random_state=seed)
    rng = np.random.default_rng(seed)
    errors, predicted = [], []
    for _ in range(n_trials):
        A = base.T_world2cam.copy()
        A[:, :3, :3] = geo.so3_exp(0.002 * rng.standard_normal((10, 3))) @ A[:, :3, :3]
        A[:, :3, 3] += 0.005 * rng.standard_normal((10, 3))
        r = rw.calibrate_robot_world_hand_eye(A, base.T_base2gripper, method=method)
        xi = []
        for T, T_true in ((r.X, base.X_true), (r.Z, base.Z_true)):
            xi += [geo.so3_log(T_true[:3, :3].T @ T[:3, :3]),
                   T_true[:3, :3].T @ (T[:3, 3] - T_true[:3, 3])]
        errors.append(np.concatenate(xi))
        predicted.append(r.covariance)
    return np.sqrt(np.mean(np.square(errors), axis=0)), np.sqrt(np.diag(np.mean(predicted, axis=0)))


@pytest.mark.slow
@pytest.mark.parametrize("method", ["maximum_likelihood", "shah", "li"])
def test_predicted_standard_deviations_match_the_scatter(method):
    # 150 repetitions of one held-out scene; predicted / empirical within 30 % for each of the 12
    # components (maximum likelihood: the inverse Fisher information mapped to base2world and
    # gripper2cam; closed forms: their sandwich covariance).  Measured: 0.85-1.07 (maximum
    # likelihood), 0.95-1.16 (Shah), 0.91-1.13 (Li) here; 0.88-1.08 for all three on the tuning
    # scene (seed 7, 200 repetitions).
    empirical, predicted = _scatter_and_prediction(method, 1017, 150)
    ratio = predicted / empirical
    assert np.all((ratio > 0.7) & (ratio < 1.3)), np.round(ratio, 2)


# ----------------------------------------------------------------------------- noise weighting

@pytest.mark.slow
def test_pose_covariances_weigh_the_poses():
    # Every third pose 5x noisier: given per-pose covariances (camera frame, [w, v]) maximum
    # likelihood weighs them down; estimated ones (one covariance for all) cannot.  Tuning runs
    # (40 scenes): RMS errors halve (ratio 2.1 X rotation, 2.1 X translation); bound 1.5.
    default, given = [], []
    for seed in SEEDS[:30]:
        scene = opencv_robot_world_scene(12, random_state=seed)
        rng = np.random.default_rng(seed)
        k = np.where(np.arange(12) % 3 == 0, 5.0, 1.0)
        sr, st = 0.002 * k, 0.005 * k
        A = scene.T_world2cam.copy()
        A[:, :3, :3] = geo.so3_exp(sr[:, None] * rng.standard_normal((12, 3))) @ A[:, :3, :3]
        A[:, :3, 3] += st[:, None] * rng.standard_normal((12, 3))
        covs = np.zeros((12, 6, 6))
        covs[:, :3, :3] = (sr ** 2)[:, None, None] * np.eye(3)
        covs[:, 3:, 3:] = (st ** 2)[:, None, None] * np.eye(3)
        for out, opts in ((default, {}), (given, {"pose_covariances": covs})):
            r = rw.calibrate_robot_world_hand_eye(A, scene.T_base2gripper, **opts)
            out.append(_errors(r.X, r.Z, scene.X_true, scene.Z_true))
    ratio = np.sqrt(np.mean(np.square(default), 0)) / np.sqrt(np.mean(np.square(given), 0))
    assert np.all(ratio > 1.5), ratio


@pytest.mark.slow
def test_robot_noise_is_weighted():
    # Robot errors as flange-frame twists of gripper2base (3 mrad, 3 mm), a precise camera (0.5
    # mrad, 1 mm): given the robot's levels, maximum likelihood weighs each pose by its lever
    # arms.  Tuning runs (40 scenes): RMS ratio default / given 1.8, 2.2, 1.5, 2.3; bound 1.3.
    default, given = [], []
    for seed in SEEDS[:30]:
        scene = opencv_robot_world_scene(12, random_state=seed)
        rng = np.random.default_rng(seed)
        G = geo.se3_inverse(scene.T_base2gripper)
        B = geo.se3_inverse(G @ geo.se3_exp(0.003 * rng.standard_normal((12, 6))))
        A = scene.T_world2cam.copy()
        A[:, :3, :3] = geo.so3_exp(0.0005 * rng.standard_normal((12, 3))) @ A[:, :3, :3]
        A[:, :3, 3] += 0.001 * rng.standard_normal((12, 3))
        for out, opts in ((default, {}), (given, {"robot_rotation_noise": 0.003,
                                                  "robot_translation_noise": 0.003})):
            r = rw.calibrate_robot_world_hand_eye(A, B, **opts)
            out.append(_errors(r.X, r.Z, scene.X_true, scene.Z_true))
    ratio = np.sqrt(np.mean(np.square(default), 0)) / np.sqrt(np.mean(np.square(given), 0))
    assert np.all(ratio > 1.3), ratio


# ----------------------------------------------------------------------------- relation to hand-eye

@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("hand_eye_method", ["park", "maximum_likelihood"])
def test_inverse_z_is_the_hand_eye_answer_on_clean_data(method, hand_eye_method):
    # A_i X = Z B_i is G_i inv(Z) C_i = inv(X) with G = inv(B), C = A: the hand-eye X is inv(Z).
    scene = opencv_robot_world_scene(10, random_state=1018)
    A, B = scene.T_world2cam, scene.T_base2gripper
    r = rw.calibrate_robot_world_hand_eye(A, B, method=method)
    he = axxb_cv.calibrate_hand_eye(geo.se3_inverse(B), A, method=hand_eye_method)
    np.testing.assert_allclose(r.cam2gripper, he.X, atol=1e-9)


# ----------------------------------------------------------------------------- the real recording

@functools.lru_cache(maxsize=None)
def _recording():
    axxb_datasets.require("opencv")
    T_base2gripper, T_world2cam, base2world, gripper2cam = axxb_datasets.load_opencv_robot_world()
    return T_world2cam, T_base2gripper, base2world, gripper2cam


def _recording_cv2_args(rotation_vectors=False):
    A, B, _, _ = _recording()
    RA = ([geo.so3_log(R).reshape(3, 1) for R in A[:, :3, :3]] if rotation_vectors
          else list(A[:, :3, :3]))
    return (RA, [t.reshape(3, 1) for t in A[:, :3, 3]], list(B[:, :3, :3]),
            [t.reshape(3, 1) for t in B[:, :3, 3]])


# EXPECTED.txt: cv2.calibrateRobotWorldHandEye (OpenCV 5.1.0) on the recording against Tabb's
# reference: X rotation (deg), X translation (mm), Z rotation, Z translation.
EXPECTED_CV2 = {"shah": (0.504, 36.3, 0.545, 34.6), "li": (0.350, 46.3, 0.300, 37.9)}


@pytest.fixture(scope="module")
def recording_results():
    A, B, _, _ = _recording()
    with warnings.catch_warnings():
        warnings.simplefilter("error", HandEyeWarning)    # the recording's inputs are right
        return {m: rw.calibrate_robot_world_hand_eye(A, B, method=m) for m in METHODS}


@pytest.mark.parametrize("method", METHODS)
def test_real_recording_within_opencv_bounds(method, recording_results):
    # OpenCV's regression: world2cam rotations as rotation vectors, X and Z within 1 deg and 50 mm
    # of Tabb's iterative answer (itself uncertain by tens of mm).  Measured (deg, mm, deg, mm):
    # Shah 0.504 36.3 0.545 34.6 (cv2's), Li 0.435 42.2 0.361 37.1, Dornaika-Horaud 0.503 36.3
    # 0.545 34.6, maximum likelihood 0.163 21.5 0.113 23.3.
    _, _, X_ref, Z_ref = _recording()
    X, Z = _transforms(rw.calibrateRobotWorldHandEye(*_recording_cv2_args(rotation_vectors=True),
                                                     method=method))
    # The same answer as from the 6-digit matrices, to their rounding (about 1e-6 rad, a few um).
    assert np.all(_errors(X, Z, recording_results[method].X, recording_results[method].Z)
                  < [1e-3, 0.01, 1e-3, 0.01])
    e = _errors(X, Z, X_ref, Z_ref)
    assert e[0] < REAL_MAX_DEG and e[2] < REAL_MAX_DEG, e
    assert e[1] < REAL_MAX_MM and e[3] < REAL_MAX_MM, e


def test_real_recording_shah_is_cv2s_answer_and_expected_txts(recording_results):
    _, _, X_ref, Z_ref = _recording()
    args = _recording_cv2_args()
    ours = rw.calibrateRobotWorldHandEye(*args)
    theirs = cv2.calibrateRobotWorldHandEye(*args)
    # cv2 uses the file's 6-digit rotations (orthonormal to 1e-6) as they are, ours projects
    # them first: the answers differ by that rounding (measured 2e-6 deg and 4e-4 mm) ...
    assert np.all(_errors(*_transforms(ours), *_transforms(theirs)) < [1e-4, 1e-2, 1e-4, 1e-2])
    # ... and given the projected rotations, cv2 computes ours to rounding.
    projected = [list(as_rotation_batch(a, "R")) if k in (0, 2) else a for k, a in enumerate(args)]
    assert _deviation(ours, cv2.calibrateRobotWorldHandEye(*projected)) < 1e-9
    e = _errors(*_transforms(ours), X_ref, Z_ref)
    # EXPECTED.txt prints 3 significant digits.
    assert np.all(np.abs(e - EXPECTED_CV2["shah"]) <= [1e-3, 0.05, 1e-3, 0.05]), e


def test_real_recording_li_is_near_cv2s_and_unit_invariant(recording_results):
    # In millimetres cv2's Li weighs the translation rows 10^6 times more than in metres; ours is
    # the same in both, between cv2's two answers' errors: within 0.1 deg and 5 mm of
    # EXPECTED.txt's figures (measured 0.085, 4.1, 0.061, 0.8).
    A, B, X_ref, Z_ref = _recording()
    e = _errors(recording_results["li"].X, recording_results["li"].Z, X_ref, Z_ref)
    assert np.all(np.abs(e - EXPECTED_CV2["li"]) < [0.1, 5.0, 0.1, 5.0]), e
    A_m, B_m = A.copy(), B.copy()
    A_m[:, :3, 3] /= 1000.0
    B_m[:, :3, 3] /= 1000.0
    r_m = rw.calibrate_robot_world_hand_eye(A_m, B_m, method="li")
    np.testing.assert_allclose(r_m.X[:3, :3], recording_results["li"].X[:3, :3], atol=1e-9)
    np.testing.assert_allclose(1000.0 * r_m.Z[:3, 3], recording_results["li"].Z[:3, 3], rtol=1e-9)


# calibrate_hand_eye's motion diagnostics flag pose 76 of the recording (a suspected outlier);
# robot-world calibration has no such check.  Not what this test is about.
@pytest.mark.filterwarnings("ignore:suspected outliers")
def test_real_recording_agrees_with_hand_eye_within_covariances(recording_results):
    # Hand-eye maximum likelihood on G = inv(B), C = A is the same estimator: inv(Z) and its
    # covariance must agree with its X, well within 3 standard deviations of the difference per
    # component (both covariances added; they differ by the rounding of the 6-digit rotations,
    # projected before or after the inversion).  The closed forms do not agree with it that
    # well here: their inv(Z) is 5.3 sigma off along the camera's optical axis (measured), as
    # the hand-eye closed forms are (Park: 5.7 sigma).
    A, B, _, _ = _recording()
    he = axxb_cv.calibrate_hand_eye(geo.se3_inverse(B), A)
    r = recording_results["maximum_likelihood"]
    X_he = r.cam2gripper
    d = np.concatenate([geo.so3_log(he.X[:3, :3].T @ X_he[:3, :3]),
                        he.X[:3, :3].T @ (X_he[:3, 3] - he.X[:3, 3])])
    cov_z = rw.inverse_covariance(r.covariance[6:, 6:], r.Z)
    sigma = np.sqrt(np.diag(cov_z + he.covariance))
    assert np.all(np.abs(d) < 3.0 * sigma), d / sigma
    assert np.all(np.abs(d) < 0.01 * sigma), d / sigma
    np.testing.assert_allclose(cov_z, he.covariance, rtol=1e-3, atol=1e-6 * np.abs(he.covariance).max())


# ----------------------------------------------------------------------------- the cv2 plugin

def test_patch_cv2_routes_robot_world_and_unpatch_restores():
    original_rw, original_he = cv2.calibrateRobotWorldHandEye, cv2.calibrateHandEye
    scene = opencv_robot_world_scene(6, noise=True, random_state=1019)
    try:
        axxb_cv.patch_cv2()
        axxb_cv.patch_cv2()  # idempotent
        assert cv2.calibrateRobotWorldHandEye is axxb_cv.calibrateRobotWorldHandEye
        assert cv2.calibrateHandEye is axxb_cv.calibrateHandEye
        assert cv2.CALIB_ROBOT_WORLD_HAND_EYE_SHAH == 0 and cv2.CALIB_ROBOT_WORLD_HAND_EYE_LI == 1
        assert (cv2.CALIB_ROBOT_WORLD_HAND_EYE_MAXIMUM_LIKELIHOOD
                == axxb_cv.CALIB_ROBOT_WORLD_HAND_EYE_MAXIMUM_LIKELIHOOD)
        out = cv2.calibrateRobotWorldHandEye(*scene.cv2_args(),
                                             method=cv2.CALIB_ROBOT_WORLD_HAND_EYE_DORNAIKA_HORAUD)
        assert all(np.all(np.isfinite(a)) for a in out)
        with pytest.raises(cv2.error, match="at least 3 poses"):
            cv2.calibrateRobotWorldHandEye(*[a[:2] for a in scene.cv2_args()])
    finally:
        axxb_cv.unpatch_cv2()
    assert cv2.calibrateRobotWorldHandEye is original_rw and cv2.calibrateHandEye is original_he
    assert not hasattr(cv2, "CALIB_ROBOT_WORLD_HAND_EYE_DORNAIKA_HORAUD")
    assert not hasattr(cv2, "CALIB_ROBOT_WORLD_HAND_EYE_MAXIMUM_LIKELIHOOD")
    assert cv2.CALIB_ROBOT_WORLD_HAND_EYE_SHAH == 0 and cv2.CALIB_ROBOT_WORLD_HAND_EYE_LI == 1


@pytest.mark.parametrize("scale", [0.01, 0.37, 100.0])
def test_estimate_scale_gives_X_and_Z_in_the_robots_unit(scale):
    # A monocular camera: its translations are `scale` times the robot's.  Noise-free: X, Z and
    # the scale exact, residuals at rounding level (measured in the robot's unit).
    scene = opencv_robot_world_scene(12, random_state=4)
    A = scene.T_world2cam.copy()
    A[:, :3, 3] *= scale
    r = axxb_cv.calibrate_robot_world_hand_eye(A, scene.T_base2gripper, estimate_scale=True)
    assert r.scale == pytest.approx(scale, rel=1e-9) and r.scale_std >= 0
    np.testing.assert_allclose(r.X, scene.X_true, atol=1e-9)
    np.testing.assert_allclose(r.Z, scene.Z_true, atol=1e-9)
    assert r.rms_translation < 1e-9
    assert axxb_cv.calibrate_robot_world_hand_eye(scene.T_world2cam, scene.T_base2gripper).scale is None
