"""OpenCV's calibrateHandEye tests, ported (modules/calib3d/test/test_calibration_hand_eye.cpp).

Which OpenCV TEST each test here ports:

* ``Calib3d_CalibrateHandEye.regression``, ``.regression_eye_in_hand`` and
  ``.regression_eye_to_hand`` (100 synthetic trials of 10 poses, with and without noise): ported
  in ``tests/test_opencv_parity.py``, not repeated here.
* ``Calib3d_CalibrateHandEye.regression_17986`` (the real recording of
  ``tests/data/opencv_robot_world_hand_eye``, base2gripper passed as gripper2base, all
  five methods, outputs finite): :func:`test_regression_17986_outputs_are_finite`, OpenCV's
  own check; then, on the same recording with the right inputs (gripper2base), what a drop-in
  must give: :func:`test_recording_is_what_format_txt_says`,
  :func:`test_cv2_gives_expected_txt_figures`,
  :func:`test_facade_equals_cv2_where_cv2_is_right`,
  :func:`test_facade_andreff_within_bounds_beside_cv2`,
  :func:`test_facade_daniilidis_is_right_where_cv2_is_not`,
  :func:`test_every_method_answers_on_the_6_digit_files` and
  :func:`test_every_method_is_within_the_bounds`.
* ``Calib3d_CalibrateHandEye.regression_24871`` (four exact poses, X recovered to 1e-12 by
  the five methods): :func:`test_regression_24871_four_exact_poses`, and
  :func:`test_regression_24871_every_method` for the other methods.
* ``Calib3d_CalibrateRobotWorldHandEye.regression`` tests ``calibrateRobotWorldHandEye``, not
  ``calibrateHandEye``: not ported here.

Bounds on the real recording (against EXPECTED.txt's reference cam2gripper = inv(Z), Tabb's
iterative answer, whose translation is itself uncertain by tens of mm): rotation within 1 deg,
OpenCV's own bound (cv2's right answers are 0.24 to 0.63 deg off); translation within 70 mm,
1.5 times the largest error of cv2's right answers in EXPECTED.txt (Tsai, 45.8 mm), because
OpenCV's 50 mm is not met by cv2's own right Daniilidis answer either (given the data in
metres, which EXPECTED.txt calls right, cv2's Daniilidis is 51.4 mm off; measured).

The recording is read from ``tests/data`` (the repository carries it); the tests skip, with
the reason, when it is absent.  Every method runs once per module (cached); the slowest,
convex_kronecker on all 3828 pairs, takes 2.4 to 2.8 s (measured), so all pairs are used for
every method (with consecutive pairs convex_kronecker takes 0.04 s but is 335 mm off: not a
substitute).  The whole file runs in about 7 s.
"""
from __future__ import annotations

import functools
import time
import warnings

import cv2
import numpy as np
import pytest

import axxb_cv
from axxb_cv import geometry as geo
from axxb_cv.errors import HandEyeWarning

import axxb_datasets
from axxb_testing import assert_transform_close, transform_errors

OPENCV_METHODS = {
    "tsai": cv2.CALIB_HAND_EYE_TSAI,
    "park": cv2.CALIB_HAND_EYE_PARK,
    "horaud": cv2.CALIB_HAND_EYE_HORAUD,
    "andreff": cv2.CALIB_HAND_EYE_ANDREFF,
    "daniilidis": cv2.CALIB_HAND_EYE_DANIILIDIS,
}

# EXPECTED.txt: cv2.calibrateHandEye (OpenCV 5.1.0) on gripper2base = inv(robot_cali) and
# target2cam, against cam2gripper = inv(Z): rotation error (deg), translation error (mm).
EXPECTED_CV2 = {
    "tsai": (0.625, 45.8),
    "park": (0.545, 43.4),
    "horaud": (0.545, 43.4),
    "andreff": (0.240, 40.8),
    "daniilidis": (27.25, 2280.0),  # wrong: cv2's Daniilidis depends on the length unit
}
# The bounds of the module docstring.
MAX_ROTATION_DEG = 1.0
MAX_TRANSLATION_MM = 1.5 * EXPECTED_CV2["tsai"][1]

# Methods that fall outside the bounds on this recording (measured, all pairs); the reason
# is in the fit to the data itself, not in the reference: their RMS translation residual over
# the 3828 motions is 32 to 33 mm (convex) and 28 mm (batch) where the methods within the
# bounds fit to 18 to 20 mm.  Kept as strict expected failures so that a fix shows.
OUTSIDE_THE_BOUNDS = {
    "convex_kronecker": "1.29 deg, 104 mm off (RMS fit 32.3 mm): the relaxation's answer fits the "
                        "motions worse than the closed forms",
    "convex_dual_quaternion": "2.61 deg, 105 mm off (RMS fit 33.0 mm): the relaxation's answer fits "
                              "the motions worse than the closed forms",
    "batch": "0.80 deg, 117 mm off (RMS fit 27.7 mm): the correspondence-free method uses only the "
             "poses' distributions, not which gripper pose goes with which camera pose",
}

# A projection warning (axxb_cv._validation) starts "<argument>: projected <k> of <n> rotation".
_PROJECTION = "projected "


def _X(R, t):
    """The 4x4 transform of an (R, t) answer (t of shape (3,) or (3, 1))."""
    return geo.make_transform(np.asarray(R, dtype=float), np.ravel(np.asarray(t, dtype=float)))


def _recorded(fn, *args, **kwargs):
    """fn(*args, **kwargs) and the HandEyeWarnings it issued; any other warning is an error."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("error")
        warnings.simplefilter("always", HandEyeWarning)
        out = fn(*args, **kwargs)
    return out, [str(w.message) for w in caught]


def _projection_warnings(messages):
    return [m for m in messages if m.split(": ", 1)[-1].startswith(_PROJECTION)]


# ------------------------------------------------------------------------------ the recording

@functools.lru_cache(maxsize=None)
def _load():
    B, C, base2world, gripper2cam = axxb_datasets.load_opencv_robot_world()
    G = np.linalg.inv(B)  # gripper2base, as EXPECTED.txt's cv2 figures were computed
    ref = np.linalg.inv(gripper2cam)  # the hand-eye reference cam2gripper
    return B, G, C, ref


@pytest.fixture(scope="module")
def recording():
    axxb_datasets.require("opencv")
    return _load()


def _cv2_lists(G, C, unit=1.0):
    return (list(G[:, :3, :3]), list(G[:, :3, 3] * unit), list(C[:, :3, :3]), list(C[:, :3, 3] * unit))


@functools.lru_cache(maxsize=None)
def _pythonic(method):
    """calibrate_hand_eye on the recording, once per method: (result, warnings, seconds)."""
    _, G, C, _ = _load()
    start = time.perf_counter()
    result, messages = _recorded(axxb_cv.calibrate_hand_eye, G, C, method=method)
    return result, messages, time.perf_counter() - start


@functools.lru_cache(maxsize=None)
def _facade(method):
    """axxb_cv.calibrateHandEye on the recording (gripper2base): ((R, t), warnings)."""
    _, G, C, _ = _load()
    return _recorded(axxb_cv.calibrateHandEye, *_cv2_lists(G, C), method=OPENCV_METHODS[method])


@functools.lru_cache(maxsize=None)
def _cv2(method, unit=1.0):
    """cv2.calibrateHandEye on the recording, with translations multiplied by `unit`."""
    _, G, C, _ = _load()
    return cv2.calibrateHandEye(*_cv2_lists(G, C, unit), method=OPENCV_METHODS[method])


def test_recording_is_what_format_txt_says(recording):
    B, G, C, ref = recording
    assert B.shape == C.shape == (88, 4, 4)
    np.testing.assert_array_equal(B[:, 3], np.broadcast_to([0.0, 0.0, 0.0, 1.0], (88, 4)))
    # 6 significant digits: orthonormal only to ~1e-6 (FORMAT.txt: up to 1.2e-6), which the
    # former 1e-6 tolerance refused ("R_gripper2base[0] is not a rotation: ... = 1e-06").
    for R in (B[:, :3, :3], C[:, :3, :3]):
        err = geo.orthonormality_error(R)
        assert 1e-6 < err.max() < 1.3e-6 and np.all(np.linalg.det(R) > 0)
    assert geo.orthonormality_error(ref[:3, :3]) < 1e-5  # the reference, printed as 6 digits too
    # The target is ~2 m in front of the camera (mm): the unit is millimetres.
    assert 1500 < np.median(np.linalg.norm(C[:, :3, 3], axis=1)) < 2500


# ------------------------------------------------------------------------------ regression_17986

@pytest.mark.parametrize("method", list(OPENCV_METHODS))
def test_regression_17986_outputs_are_finite(recording, method):
    # OpenCV's test passes robot_cali.txt (base2gripper) as R/t_gripper2base and checks only
    # that the outputs are finite.  These are not eye-in-hand inputs (the answer is
    # meaningless), and our library may say so with a HandEyeWarning; it must not raise.
    B, _, C, _ = recording
    (R, t), messages = _recorded(axxb_cv.calibrateHandEye, *_cv2_lists(B, C), method=OPENCV_METHODS[method])
    assert R.shape == (3, 3) and t.shape == (3, 1)
    assert np.all(np.isfinite(R)) and np.all(np.isfinite(t))  # OpenCV's checkRange
    assert geo.orthonormality_error(R) < 1e-12 and np.linalg.det(R) > 0
    assert not _projection_warnings(messages), messages  # 6 digits: projected quietly
    R_cv, t_cv = cv2.calibrateHandEye(*_cv2_lists(B, C), method=OPENCV_METHODS[method])
    assert np.all(np.isfinite(R_cv)) and np.all(np.isfinite(t_cv))  # cv2 passes its own test
    if method in ("tsai", "park", "horaud"):
        # The drop-in gives cv2's numbers; they differ only by our projecting the inputs'
        # 1e-6 orthonormality errors, which cv2 uses as they are (measured: 1e-5 deg and
        # 1e-3 mm on answers 2.4 m long).
        assert_transform_close(_X(R, t), _X(R_cv, t_cv), rot_deg=1e-4, trans=1e-2)


# ------------------------------------------------------------------------------ the right inputs

@pytest.mark.parametrize("method", list(OPENCV_METHODS))
def test_cv2_gives_expected_txt_figures(recording, method):
    # Pins the conventions (gripper2base = inv(robot_cali), target2cam, cam2gripper = inv(Z)):
    # cv2 itself reproduces EXPECTED.txt, to the digits printed there.
    _, _, _, ref = recording
    R_cv, t_cv = _cv2(method)
    rot, trans = EXPECTED_CV2[method]
    rot_err, trans_err = transform_errors(_X(R_cv, t_cv), ref)
    assert rot_err == pytest.approx(rot, abs=5e-4 if rot < 1 else 5e-3)
    assert trans_err == pytest.approx(trans, abs=0.05 if trans < 100 else 0.5)


@pytest.mark.parametrize("method", ["tsai", "park", "horaud"])
def test_facade_equals_cv2_where_cv2_is_right(recording, method):
    _, _, _, ref = recording
    (R, t), messages = _facade(method)
    R_cv, t_cv = _cv2(method)
    assert not _projection_warnings(messages), messages  # 6-digit rotations: quiet
    # Side by side with cv2: the same closed forms; the difference is our projecting the
    # 1e-6 orthonormality errors of the file, which cv2 uses as they are (measured: at most
    # 6e-6 deg and 2e-4 mm).
    assert_transform_close(_X(R, t), _X(R_cv, t_cv), rot_deg=1e-4, trans=1e-2)
    rot, trans = EXPECTED_CV2[method]
    rot_err, trans_err = transform_errors(_X(R, t), ref)
    assert rot_err == pytest.approx(rot, abs=1e-3)
    assert trans_err == pytest.approx(trans, abs=0.1)
    assert_transform_close(_X(R, t), ref, rot_deg=MAX_ROTATION_DEG, trans=MAX_TRANSLATION_MM)


def test_facade_andreff_within_bounds_beside_cv2(recording):
    # Our Andreff weighs its equations in normalised length units and re-solves t with its
    # final rotation, so it is not cv2's number: 0.251 deg, 49.4 mm off where cv2's is
    # 0.240 deg, 40.8 mm (measured).  Both are right within the bounds.  They are 0.14 deg and
    # 35 mm apart (measured): with motions of at most 33 deg the translation is poorly
    # determined, and the two weightings settle tens of mm apart, as far as the reference's
    # own uncertainty.
    _, _, _, ref = recording
    (R, t), messages = _facade("andreff")
    R_cv, t_cv = _cv2("andreff")
    assert not _projection_warnings(messages), messages
    for R_, t_ in ((R, t), (R_cv, t_cv)):
        assert_transform_close(_X(R_, t_), ref, rot_deg=MAX_ROTATION_DEG, trans=MAX_TRANSLATION_MM)
    assert_transform_close(_X(R, t), _X(R_cv, t_cv), rot_deg=0.3, trans=50.0)


def test_facade_daniilidis_is_right_where_cv2_is_not(recording):
    _, _, _, ref = recording
    (R, t), messages = _facade("daniilidis")
    assert not _projection_warnings(messages), messages
    R_cv, t_cv = _cv2("daniilidis")
    # cv2 is 27 deg and 2.3 m off in millimetres (EXPECTED.txt) ...
    rot_cv, trans_cv = transform_errors(_X(R_cv, t_cv), ref)
    assert rot_cv > 20 and trans_cv > 1000
    # ... ours is right: measured 0.389 deg, 52.1 mm
    assert_transform_close(_X(R, t), ref, rot_deg=MAX_ROTATION_DEG, trans=MAX_TRANSLATION_MM)
    # and close to cv2's own answer when cv2 is given metres, where EXPECTED.txt says it is
    # right (measured 0.21 deg and 3.4 mm apart: ours normalises lengths its own way)
    R_m, t_m = _cv2("daniilidis", 1e-3)
    assert_transform_close(_X(R, t), _X(R_m, 1e3 * t_m), rot_deg=0.5, trans=10.0)


@pytest.mark.parametrize("method", axxb_cv.available_methods())
def test_every_method_answers_on_the_6_digit_files(recording, method):
    # No exception; warnings about the data are fine (pose 76 is flagged as an outlier), but
    # not about the rotations: 6 digits are projected quietly.
    result, messages, seconds = _pythonic(method)
    assert not _projection_warnings(messages), messages
    X = result.X
    assert X.shape == (4, 4) and np.all(np.isfinite(X))
    assert geo.orthonormality_error(X[:3, :3]) < 1e-12 and np.linalg.det(X[:3, :3]) > 0
    assert seconds < 10, f"{method} took {seconds:.1f} s on 88 poses"  # measured at most 2.8 s


@pytest.mark.parametrize("method", [
    pytest.param(m, marks=pytest.mark.xfail(strict=True, reason=OUTSIDE_THE_BOUNDS[m]))
    if m in OUTSIDE_THE_BOUNDS else m
    for m in axxb_cv.available_methods()
])
def test_every_method_is_within_the_bounds(recording, method):
    # Measured (rotation deg, translation mm): tsai 0.625 45.8, park and horaud 0.545 43.4,
    # andreff 0.251 49.4, daniilidis 0.389 52.1, shiu_ahmad 0.558 42.8, chou_kamel 0.562
    # 38.4, kronecker 0.545 43.4, nonlinear 0.358 45.6, polynomial 0.577 56.3, gradient
    # 0.433 57.9, maximum_likelihood 0.158 23.4.
    _, _, _, ref = recording
    result, _, _ = _pythonic(method)
    assert_transform_close(result.X, ref, rot_deg=MAX_ROTATION_DEG, trans=MAX_TRANSLATION_MM)


def test_facade_and_pythonic_entry_agree(recording):
    # The five through calibrateHandEye are the same solvers as through calibrate_hand_eye.
    for method in OPENCV_METHODS:
        (R, t), _ = _facade(method)
        result, _, _ = _pythonic(method)
        assert_transform_close(_X(R, t), result.X, rot_deg=1e-9, trans=1e-6, msg=method)


# ------------------------------------------------------------------------------ regression_24871
# Four stations, exact to double precision, whose cam2gripper turns by 120 deg about
# (-1, -1, 1)/sqrt(3): OpenCV checks that every method recovers it to 1e-12.

X_24871 = np.array([[0.0, 0.0, -1.0, 0.1],
                    [1.0, 0.0, 0.0, 0.2],
                    [0.0, -1.0, 0.0, 0.3],
                    [0.0, 0.0, 0.0, 1.0]])
R_TARGET2CAM_24871 = np.array([
    [[0.04964505493834381, 0.5136826827431226, 0.8565427426404346],
     [-0.3923117691818854, 0.7987004864191318, -0.4562554205214679],
     [-0.9184916136152514, -0.3133809733274676, 0.2411752915926112]],
    [[-0.3048000068139332, 0.6971848192711539, 0.6488684640388026],
     [-0.9377589344241749, -0.3387497187353627, -0.07652979135179161],
     [0.1664486009369332, -0.6318084803439735, 0.7570422097951847]],
    [[-0.590234879685801, -0.7051138289845309, -0.3929850823848928],
     [0.6017371069678565, -0.7088332765096816, 0.3680595606834615],
     [-0.5380847896941907, -0.01923211603859842, 0.8426712792141644]],
    [[0.7643667483125168, -0.08523002870239212, 0.63912386614923],
     [-0.2583463792779588, 0.8676987164647345, 0.424683512464778],
     [-0.5907627462764713, -0.489729292214425, 0.6412211770980741]],
])
T_TARGET2CAM_24871 = np.array([
    [-1.588728904724121, 0.07843752950429916, -1.002813339233398],
    [-1.906493663787842, -0.07281044125556946, 0.6088893413543701],
    [-0.9809040427207947, -0.2707894444465637, -0.2577074766159058],
    [-1.58987033367157, -1.924914002418518, -0.3109001517295837],
])
R_GRIPPER2BASE_24871 = np.array([
    [[-0.4143743581399177, -0.6105088815982459, -0.6749613298595637],
     [-0.1598851232573451, -0.6812625208693498, 0.71436554019614],
     [-0.895952364066927, 0.4039310376145889, 0.1846864320259794]],
    [[0.7262439860936567, -0.201662933718935, -0.6571923111439066],
     [-0.4640017362244384, -0.8491808316335328, -0.2521791108852766],
     [-0.5072199339965884, 0.4880819361030014, -0.7102844234575628]],
    [[0.2541996332132083, 0.6186461729765909, 0.7434106934499181],
     [0.2194912986375709, 0.711701808961156, -0.6673111005698995],
     [-0.9419161938817396, 0.3328024155303503, 0.04512688689130734]],
    [[0.116348305340805, -0.9917998080681939, 0.0528792261688552],
     [-0.2760629007224059, 0.01884966191381591, 0.9609547154213178],
     [-0.9540714578526358, -0.1264034452126562, -0.2716060057313114]],
])
T_GRIPPER2BASE_24871 = np.array([
    [-1.249274406461827, -1.916570771580279, 2.005069553422765],
    [-0.7375172846804027, -2.579760910816792, 1.336561572270101],
    [-1.040123533893404, -0.1303773962721222, 1.068029475621886],
    [-2.551899142554571, -2.986937398237611, 1.317613923218308],
])


def _args_24871():
    # As OpenCV's test builds them: one (3, 3) matrix and one (3, 1) vector per pose.
    return ([R for R in R_GRIPPER2BASE_24871], [t.reshape(3, 1) for t in T_GRIPPER2BASE_24871],
            [R for R in R_TARGET2CAM_24871], [t.reshape(3, 1) for t in T_TARGET2CAM_24871])


def test_regression_24871_data_are_consistent():
    # The transcribed numbers: rotations exact, and one target2base for all four stations.
    assert geo.orthonormality_error(R_GRIPPER2BASE_24871).max() < 1e-15
    assert geo.orthonormality_error(R_TARGET2CAM_24871).max() < 1e-15
    G = geo.make_transform(R_GRIPPER2BASE_24871, T_GRIPPER2BASE_24871)
    C = geo.make_transform(R_TARGET2CAM_24871, T_TARGET2CAM_24871)
    W = G @ X_24871 @ C
    assert np.abs(W - W[0]).max() < 1e-14


@pytest.mark.parametrize("method", list(OPENCV_METHODS))
def test_regression_24871_four_exact_poses(method):
    R, t = axxb_cv.calibrateHandEye(*_args_24871(), method=OPENCV_METHODS[method])
    # OpenCV's bounds: Frobenius norm of the differences below 1e-12 (measured: 2e-15).
    assert np.linalg.norm(R - X_24871[:3, :3]) < 1e-12
    assert np.linalg.norm(t - X_24871[:3, 3:]) < 1e-12
    R_cv, t_cv = cv2.calibrateHandEye(*_args_24871(), method=OPENCV_METHODS[method])
    assert np.linalg.norm(R_cv - X_24871[:3, :3]) < 1e-12  # and cv2 passes it too
    assert np.linalg.norm(t_cv - X_24871[:3, 3:]) < 1e-12


@pytest.mark.parametrize("method", axxb_cv.available_methods())
def test_regression_24871_every_method(method):
    G = geo.make_transform(R_GRIPPER2BASE_24871, T_GRIPPER2BASE_24871)
    C = geo.make_transform(R_TARGET2CAM_24871, T_TARGET2CAM_24871)
    result, messages = _recorded(axxb_cv.calibrate_hand_eye, G, C, method=method)
    assert messages == []  # exact data: nothing to warn about
    # 1e-12 as OpenCV for the closed forms (measured at most 6e-15); the iterative gradient
    # method stops at its own convergence tolerance (measured 3e-11), hence 1e-9.
    tol = 1e-9 if method == "gradient" else 1e-12
    assert np.linalg.norm(result.R - X_24871[:3, :3]) < tol
    assert np.linalg.norm(result.t - X_24871[:3, 3]) < tol
