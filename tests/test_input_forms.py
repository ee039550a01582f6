"""Every input form ``cv2.calibrateHandEye`` takes gives cv2's answer, and our own float64 one.

Forms: lists, tuples and stacked arrays; rotations as 3x3 matrices or rotation vectors of
shape (3,), (3, 1), (1, 3); translations (3,), (3, 1), (1, 3); float64 and float32; items of
different shapes in one list; cv2's output arguments; methods by code or by name.  Then the
error messages of the bad cases: each names the argument, the index and the numbers.

Tolerances (with the reason at each use):

* 1e-9 between forms that hold the same float64 numbers, and against cv2 on noise-free data
  (all five methods) or noisy data (Tsai, Park, Horaud): the same closed forms, evaluated in
  a different order, agree to rounding (1e-15) times the conditioning of the scene.
* float32 input: 1e-9 against our float64 answer on the float32-rounded values (the same
  numbers), ~1e-6 against cv2 on the same float32 input, because the rounded matrices are only
  orthonormal to ~1e-7: we project them onto SO(3), cv2 uses them as they are.

cv2 5.1 misreads row-vector translations of shape (1, 3): for that form the reference is our
own answer for (3,) translations, and ``test_cv2_misreads_row_vector_translations_we_do_not``
documents the difference.
"""
from __future__ import annotations

import re

import cv2
import numpy as np
import pytest

import axxb_cv
from axxb_cv import DegenerateMotionError, HandEyeError, InvalidInputError
from axxb_cv.synthetic import opencv_scene, parallel_axis_scene, pure_translation_scene, random_scene

METHODS = {
    "tsai": cv2.CALIB_HAND_EYE_TSAI,
    "park": cv2.CALIB_HAND_EYE_PARK,
    "horaud": cv2.CALIB_HAND_EYE_HORAUD,
    "andreff": cv2.CALIB_HAND_EYE_ANDREFF,
    "daniilidis": cv2.CALIB_HAND_EYE_DANIILIDIS,
}
# Methods whose noisy answers are cv2's to 1e-9; Andreff and Daniilidis weigh their equations
# in normalised length units, so on noisy data they differ from cv2 by a fraction of the noise
# (see test_opencv_parity.py).
SAME_AS_CV2_ON_NOISE = ("tsai", "park", "horaud")

# A noise-free scene (OpenCV's test distributions): every method recovers X exactly and
# agrees with cv2, and a noisy eye-to-hand scene, where the forms must still agree.
CLEAN = opencv_scene(10, random_state=7)
NOISY = opencv_scene(10, setup="eye_to_hand", noise=True, random_state=8)
SCENES = {"clean": CLEAN, "noisy": NOISY}

TIGHT = 1e-9  # same numbers, same closed forms: rounding times the conditioning


def _rvecs(R):
    """Rotation vectors (n, 3) from cv2.Rodrigues, as a cv2 user would make them."""
    return np.stack([cv2.Rodrigues(np.ascontiguousarray(r))[0].ravel() for r in R])


ROTATION_FORMS = {
    "matrix (3,3)": lambda R: np.array(R),
    "rvec (3,)": lambda R: _rvecs(R),
    "rvec (3,1)": lambda R: _rvecs(R)[:, :, None],
    "rvec (1,3)": lambda R: _rvecs(R)[:, None, :],
}
TRANSLATION_FORMS = {
    "(3,)": lambda t: np.array(t),
    "(3,1)": lambda t: np.array(t)[:, :, None],
    "(1,3)": lambda t: np.array(t)[:, None, :],
}
CV2_READS = ("(3,)", "(3,1)")  # the translation forms cv2 5.1 reads right
CONTAINERS = {
    "list": list,
    "tuple": tuple,
    "stacked array": np.ascontiguousarray,
}


def _args(scene, rform, tform, container, dtype=np.float64):
    RG, tG, RC, tC = scene.cv2_args()
    wrap = CONTAINERS[container]
    return (
        wrap(ROTATION_FORMS[rform](RG).astype(dtype)),
        wrap(TRANSLATION_FORMS[tform](tG).astype(dtype)),
        wrap(ROTATION_FORMS[rform](RC).astype(dtype)),
        wrap(TRANSLATION_FORMS[tform](tC).astype(dtype)),
    )


_REF = {}


def _reference(scene_key, method):
    """Our answer on the canonical form: stacked float64 matrices and (3,) translations."""
    key = (scene_key, method)
    if key not in _REF:
        _REF[key] = axxb_cv.calibrateHandEye(*SCENES[scene_key].cv2_args(), method=METHODS[method])
    return _REF[key]


def _deviation(a, b):
    """Largest difference of (R, t) pairs; translations relative to their size (>= 1)."""
    (Ra, ta), (Rb, tb) = a, b
    scale = max(1.0, float(np.abs(tb).max()))
    return max(float(np.abs(Ra - Rb).max()), float(np.abs(np.ravel(ta) - np.ravel(tb)).max()) / scale)


def _assert_output_types(out):
    R, t = out
    assert isinstance(R, np.ndarray) and R.shape == (3, 3) and R.dtype == np.float64
    assert isinstance(t, np.ndarray) and t.shape == (3, 1) and t.dtype == np.float64
    # A proper rotation (the library documents 1e-12; 1e-12 leaves room for det's rounding).
    assert np.abs(R @ R.T - np.eye(3)).max() < 1e-12
    assert abs(np.linalg.det(R) - 1.0) < 1e-12


# ------------------------------------------------------------------------------ float64 forms
@pytest.mark.parametrize("method", list(METHODS))
@pytest.mark.parametrize("tform", CV2_READS)
@pytest.mark.parametrize("rform", list(ROTATION_FORMS))
@pytest.mark.parametrize("container", list(CONTAINERS))
def test_every_form_gives_cv2s_answer_on_clean_data(container, rform, tform, method):
    args = _args(CLEAN, rform, tform, container)
    ours = axxb_cv.calibrateHandEye(*args, method=METHODS[method])
    theirs = cv2.calibrateHandEye(*args, method=METHODS[method])
    _assert_output_types(ours)
    assert _deviation(ours, theirs) < TIGHT
    assert _deviation(ours, _reference("clean", method)) < TIGHT
    # Noise-free: the truth, to OpenCV's own clean-data tolerance (1e-8).
    assert _deviation(ours, (CLEAN.R_true, CLEAN.t_true)) < 1e-8


@pytest.mark.parametrize("method", list(METHODS))
@pytest.mark.parametrize("tform", list(TRANSLATION_FORMS))
@pytest.mark.parametrize("rform", list(ROTATION_FORMS))
@pytest.mark.parametrize("container", list(CONTAINERS))
def test_every_form_gives_the_same_answer_on_noisy_data(container, rform, tform, method):
    args = _args(NOISY, rform, tform, container)
    ours = axxb_cv.calibrateHandEye(*args, method=METHODS[method])
    _assert_output_types(ours)
    # The forms hold the same numbers (rotation vectors: up to the 1e-16 of a Rodrigues round
    # trip), so the answers agree to rounding whatever the noise.
    assert _deviation(ours, _reference("noisy", method)) < TIGHT
    if method in SAME_AS_CV2_ON_NOISE and tform in CV2_READS:
        theirs = cv2.calibrateHandEye(*args, method=METHODS[method])
        assert _deviation(ours, theirs) < TIGHT


@pytest.mark.parametrize("method", list(METHODS))
def test_items_of_different_shapes_in_one_list(method):
    RG, tG, RC, tC = CLEAN.cv2_args()
    rv_g, rv_c = _rvecs(RG), _rvecs(RC)
    rot_makers = [lambda R, v: R, lambda R, v: v, lambda R, v: v.reshape(3, 1), lambda R, v: v.reshape(1, 3)]
    RG_mixed = [rot_makers[i % 4](RG[i], rv_g[i]) for i in range(len(RG))]
    RC_mixed = [rot_makers[(i + 1) % 4](RC[i], rv_c[i]) for i in range(len(RC))]
    tG_mixed = [tG[i] if i % 2 else tG[i].reshape(3, 1) for i in range(len(tG))]
    tC_mixed = tuple(tC[i].reshape(3, 1) if i % 3 else tC[i] for i in range(len(tC)))
    args = (RG_mixed, tG_mixed, RC_mixed, tC_mixed)
    ours = axxb_cv.calibrateHandEye(*args, method=METHODS[method])
    theirs = cv2.calibrateHandEye(*args, method=METHODS[method])
    assert _deviation(ours, theirs) < TIGHT
    assert _deviation(ours, _reference("clean", method)) < TIGHT


@pytest.mark.parametrize("container", list(CONTAINERS))
@pytest.mark.parametrize("method", list(METHODS))
def test_cv2_misreads_row_vector_translations_we_do_not(container, method):
    args = _args(CLEAN, "matrix (3,3)", "(1,3)", container)
    ours = axxb_cv.calibrateHandEye(*args, method=METHODS[method])
    # We read (1, 3) translations as the 3-vectors they are: the (3,) answer and the truth.
    assert _deviation(ours, _reference("clean", method)) < TIGHT
    assert np.abs(ours[1].ravel() - CLEAN.t_true).max() < 1e-8
    # cv2 5.1 does not: it returns a wrong translation (Tsai, Park, Horaud), raises
    # (Andreff: "determinant(R) is null") or returns NaN (Daniilidis).
    try:
        R_cv, t_cv = cv2.calibrateHandEye(*args, method=METHODS[method])
    except cv2.error:
        return
    with np.errstate(invalid="ignore"):
        t_error = np.abs(t_cv.ravel() - CLEAN.t_true).max()
    wrong = not np.isfinite(t_error) or t_error > 1e-3
    assert wrong, (f"cv2 {cv2.__version__} now reads (1, 3) translations right "
                   f"(error {t_error:.2g}): update the notes in axxb_cv/_validation.py")


# ------------------------------------------------------------------------------ float32
F32_CASES = [(c, r, t) for c in CONTAINERS for r in ("matrix (3,3)", "rvec (3,)", "rvec (3,1)")
             for t in CV2_READS]


@pytest.mark.parametrize("method", list(METHODS))
@pytest.mark.parametrize("container, rform, tform", F32_CASES)
def test_float32_input(container, rform, tform, method):
    args32 = _args(CLEAN, rform, tform, container, dtype=np.float32)
    ours32 = axxb_cv.calibrateHandEye(*args32, method=METHODS[method])
    _assert_output_types(ours32)  # float64 answers, whatever the input dtype
    # The same numbers in float64: the same answer to rounding (both are projected onto SO(3)
    # by the same polar factor before solving).
    args64 = tuple(CONTAINERS[container](np.asarray(a, dtype=np.float64)) for a in args32)
    assert _deviation(ours32, axxb_cv.calibrateHandEye(*args64, method=METHODS[method])) < TIGHT
    # cv2 on the same float32 input: float32 rounding (6e-8) leaves the matrices orthonormal
    # only to ~1e-7; cv2 solves with them as they are, we with their nearest rotations, and the
    # answers move by that 1e-7 times the scene's conditioning (measured: <= 1e-7).
    theirs32 = cv2.calibrateHandEye(*args32, method=METHODS[method])
    assert _deviation(ours32, theirs32) < 1e-6
    # And the truth, to the float32 rounding of the input amplified likewise.
    assert _deviation(ours32, (CLEAN.R_true, CLEAN.t_true)) < 1e-6


@pytest.mark.parametrize("method", list(METHODS))
def test_float32_and_float64_items_mixed(method):
    RG, tG, RC, tC = CLEAN.cv2_args()
    args = (list(RG), list(tG.astype(np.float32)), [r.astype(np.float32) if i % 2 else r for i, r in enumerate(RC)],
            tuple(tC))
    ours = axxb_cv.calibrateHandEye(*args, method=METHODS[method])
    args64 = tuple([np.asarray(x, dtype=np.float64) for x in a] for a in args)
    assert _deviation(ours, axxb_cv.calibrateHandEye(*args64, method=METHODS[method])) < TIGHT
    # Against cv2: the float32 items are orthonormal to ~1e-7 only (see test_float32_input).
    assert _deviation(ours, cv2.calibrateHandEye(*args, method=METHODS[method])) < 1e-6


# ------------------------------------------------------------------------------ the call itself
@pytest.mark.parametrize("method", list(METHODS))
def test_method_by_code_constant_and_name(method):
    ref = _reference("clean", method)
    code = METHODS[method]
    for value in (code, np.int64(code), getattr(axxb_cv, f"CALIB_HAND_EYE_{method.upper()}"),
                  method, method.upper(), f"CALIB_HAND_EYE_{method.upper()}"):
        out = axxb_cv.calibrateHandEye(*CLEAN.cv2_args(), method=value)
        assert _deviation(out, ref) < 1e-15, value  # the same computation: bit for bit or 1 ulp


def test_default_method_is_tsai_as_in_cv2():
    ours = axxb_cv.calibrateHandEye(*NOISY.cv2_args())
    assert _deviation(ours, _reference("noisy", "tsai")) < 1e-15
    assert _deviation(ours, cv2.calibrateHandEye(*NOISY.cv2_args())) < TIGHT


@pytest.mark.parametrize("method", list(METHODS))
def test_keyword_arguments_have_cv2s_names(method):
    RG, tG, RC, tC = NOISY.cv2_args()
    kwargs = dict(R_gripper2base=list(RG), t_gripper2base=list(tG), R_target2cam=list(RC),
                  t_target2cam=list(tC), method=METHODS[method])
    ours = axxb_cv.calibrateHandEye(**kwargs)
    assert _deviation(ours, _reference("noisy", method)) < 1e-15
    if method in SAME_AS_CV2_ON_NOISE:
        assert _deviation(ours, cv2.calibrateHandEye(**kwargs)) < TIGHT


def test_output_arguments_are_filled_in_place_as_in_cv2():
    R_out = np.zeros((3, 3))
    t_out = np.zeros((3, 1))
    R, t = axxb_cv.calibrateHandEye(*CLEAN.cv2_args(), R_out, t_out, method=METHODS["park"])
    assert R is R_out and t is t_out
    assert _deviation((R_out, t_out), _reference("clean", "park")) < 1e-15
    # Arrays that cannot hold the answer (wrong shape or dtype) are left alone, like None.
    bad_R, bad_t = np.zeros((3, 3), np.float32), np.zeros(3)
    R, t = axxb_cv.calibrateHandEye(*CLEAN.cv2_args(), bad_R, bad_t, method=METHODS["park"])
    assert R is not bad_R and t is not bad_t and not bad_R.any() and not bad_t.any()
    assert _deviation((R, t), _reference("clean", "park")) < 1e-15


def test_the_inputs_are_not_modified():
    args = _args(NOISY, "matrix (3,3)", "(3,)", "stacked array")
    copies = [a.copy() for a in args]
    axxb_cv.calibrateHandEye(*args, method=METHODS["horaud"])
    for a, c in zip(args, copies):
        np.testing.assert_array_equal(a, c)


# ------------------------------------------------------------------------------ error messages
def _error(exc_type, *args, **kwargs):
    with pytest.raises(exc_type) as info:
        axxb_cv.calibrateHandEye(*args, **kwargs)
    return str(info.value)


def _clean_lists():
    return [list(np.array(a)) for a in CLEAN.cv2_args()]


@pytest.mark.parametrize("container", list(CONTAINERS))
def test_scaled_rotation_names_argument_index_and_error(container):
    RG, tG, RC, tC = (np.array(a) for a in CLEAN.cv2_args())
    RC[6] *= 1.1  # |R R^T - I| = 1.1^2 - 1 = 0.21
    wrap = CONTAINERS[container]
    msg = _error(InvalidInputError, wrap(RG), wrap(tG), wrap(RC), wrap(tC))
    assert msg.startswith("R_target2cam[6] is not a rotation: |R R^T - I| = 0.21 (expected < ")
    # the float64 default: rounded files are accepted, scaled matrices are not
    assert _expected_bound(msg) == 5e-3


def _expected_bound(msg):
    match = re.search(r"\(expected < ([0-9.e+-]+)\)$", msg)
    assert match is not None, msg
    return float(match.group(1))


@pytest.mark.parametrize("seed", range(5))
def test_perturbed_rotation_message_gives_its_measured_error(seed):
    rng = np.random.default_rng(seed)
    args = _clean_lists()
    i = int(rng.integers(0, 10))
    # Perturbations of 1e-2 to 1e-1 per entry: errors beyond what any rounding of a printed
    # rotation gives (smaller ones are projected, with a warning; see test_validation).
    R = args[0][i] + 10.0 ** rng.uniform(-2, -1) * rng.standard_normal((3, 3))
    args[0][i] = R
    err = np.abs(R @ R.T - np.eye(3)).max()
    assert err > 5e-3
    msg = _error(InvalidInputError, *args)
    assert msg.startswith(f"R_gripper2base[{i}] is not a rotation: |R R^T - I| = {err:.2g} ")
    assert _expected_bound(msg) == 5e-3


def test_float32_rotations_follow_the_float64_rule():
    args = [list(np.asarray(a, np.float32)) for a in CLEAN.cv2_args()]
    args[2][3] = args[2][3] * np.float32(1.01)  # error 0.0201
    msg = _error(InvalidInputError, *args)
    assert msg.startswith("R_target2cam[3] is not a rotation: |R R^T - I| = 0.02 (expected < ")
    # float32 follows the float64 rule: its own rounding (1e-7) is far below that of a
    # rotation printed with 4 digits (up to 1.7e-4), which must pass
    assert _expected_bound(msg) == 5e-3


def test_reflection_names_argument_index_and_determinant():
    args = _clean_lists()
    args[2][4] = -args[2][4]
    msg = _error(InvalidInputError, *args)
    assert msg == "R_target2cam[4] is a reflection, not a rotation: det(R) = -1 (expected +1)"


@pytest.mark.parametrize("n", [1, 2])
def test_fewer_than_3_poses(n):
    args = [a[:n] for a in _clean_lists()]
    msg = _error(InvalidInputError, *args)
    assert msg == f"At least 3 poses are needed; got {n}"
    # cv2 refuses too (an assertion on the size).
    with pytest.raises(cv2.error):
        cv2.calibrateHandEye(*args)


def test_no_poses_at_all():
    msg = _error(InvalidInputError, [], [], [], [])
    assert msg.startswith("R_gripper2base is empty")


def test_lists_of_different_lengths_give_each_length():
    RG, tG, RC, tC = _clean_lists()
    msg = _error(InvalidInputError, RG, tG[:9], RC, tC[:8])
    assert msg == ("R_gripper2base, t_gripper2base, R_target2cam and t_target2cam must have the "
                   "same number of poses; got R_gripper2base: 10, t_gripper2base: 9, "
                   "R_target2cam: 10, t_target2cam: 8")


@pytest.mark.parametrize("container", list(CONTAINERS))
def test_nan_and_inf_name_the_argument_and_pose(container):
    RG, tG, RC, tC = (np.array(a) for a in CLEAN.cv2_args())
    wrap = CONTAINERS[container]
    bad = RG.copy()
    bad[2, 1, 0] = np.nan
    msg = _error(InvalidInputError, wrap(bad), wrap(tG), wrap(RC), wrap(tC))
    assert msg == "R_gripper2base[2] contains NaN; expected finite numbers"
    bad = tC.copy()
    bad[5, 2] = -np.inf
    msg = _error(InvalidInputError, wrap(RG), wrap(tG), wrap(RC), wrap(bad))
    assert msg == "t_target2cam[5] contains inf; expected finite numbers"
    # In rotation-vector form too.
    rv = _rvecs(RC)
    rv[7, 0] = np.nan
    msg = _error(InvalidInputError, wrap(RG), wrap(tG), wrap(rv), wrap(tC))
    assert msg == "R_target2cam[7] contains NaN; expected finite numbers"


@pytest.mark.parametrize("method", [7, -1, 5, "foo", "PARKK", None, 2.0])
def test_unknown_method_lists_the_valid_ones(method):
    msg = _error(InvalidInputError, *CLEAN.cv2_args(), method=method)
    assert msg.startswith(f"method={method!r} is not a known hand-eye method; expected one of ")
    for name, code in METHODS.items():
        assert f"'{name}' ({code})" in msg


@pytest.mark.parametrize("which, item, expected", [
    (1, np.zeros(4), "t_gripper2base[3] has shape (4,); expected a translation of shape (3,), (3, 1) "
                     "or (1, 3) (a homogeneous vector? pass its first three entries)"),
    (0, np.eye(4), "R_gripper2base[3] has shape (4, 4); expected a 3x3 rotation matrix or a rotation "
                   "vector of shape (3,), (3, 1) or (1, 3) (a 4x4 transform? pass its rotation block "
                   "T[:3, :3])"),
    (3, np.zeros((2, 3)), "t_target2cam[3] has shape (2, 3); expected a translation of shape (3,), "
                          "(3, 1) or (1, 3)"),
])
def test_wrong_item_shape_names_index_and_shapes(which, item, expected):
    args = _clean_lists()
    args[which][3] = item
    assert _error(InvalidInputError, *args) == expected


def test_wrong_stack_shape_names_the_array_shape():
    RG, tG, RC, tC = CLEAN.cv2_args()
    homogeneous = np.hstack([tG, np.ones((10, 1))])  # cv2 would silently use the first 3
    msg = _error(InvalidInputError, RG, homogeneous, RC, tC)
    assert msg.startswith("t_gripper2base has shape (10, 4); expected (n, 3), (n, 3, 1) or (n, 1, 3) translations")


def test_huge_translation_is_rejected_with_its_magnitude():
    args = _clean_lists()
    args[3][1] = np.array([3e12, 0.0, 4e12])
    msg = _error(InvalidInputError, *args)
    assert msg.startswith("t_target2cam[1] has magnitude 5e+12, above 1e+12")


def test_complex_and_non_numeric_inputs():
    RG, tG, RC, tC = CLEAN.cv2_args()
    msg = _error(InvalidInputError, RG, tG, RC.astype(complex), tC)
    assert msg.startswith("R_target2cam has complex dtype complex128")
    msg = _error(TypeError, RG, "tG", RC, tC)
    assert msg.startswith("t_gripper2base is a str ('tG')")
    args = _clean_lists()
    args[0][5] = None
    msg = _error(TypeError, *args)
    assert msg.startswith("R_gripper2base[5] is None")


def test_errors_are_cv2_errors_and_value_errors():
    # Code written for cv2 (except cv2.error) and plain Python (except ValueError) keeps working.
    args = [a[:2] for a in _clean_lists()]
    for exc_type in (cv2.error, ValueError, HandEyeError, InvalidInputError):
        with pytest.raises(exc_type):
            axxb_cv.calibrateHandEye(*args)


# ------------------------------------------------------------------------------ degenerate data
@pytest.mark.parametrize("setup", ["eye_in_hand", "eye_to_hand"])
@pytest.mark.parametrize("method", list(METHODS))
def test_parallel_rotation_axes(setup, method):
    scene = parallel_axis_scene(10, setup=setup, random_state=5)
    msg = _error(DegenerateMotionError, *scene.cv2_args(), method=METHODS[method])
    assert "parallel" in msg
    spread = re.search(r"axis spread ([0-9.e+-]+) deg", msg)
    if spread is not None:  # the number reported: the scene has exactly one axis, so ~0
        assert float(spread.group(1)) < 1e-3, msg


@pytest.mark.parametrize("setup", ["eye_in_hand", "eye_to_hand"])
@pytest.mark.parametrize("method", list(METHODS))
def test_pure_translations(setup, method):
    scene = pure_translation_scene(10, setup=setup, random_state=6)
    msg = _error(DegenerateMotionError, *scene.cv2_args(), method=METHODS[method])
    assert "pure translations" in msg


def test_tsai_needs_informative_motions():
    scene = random_scene(6, max_angle_deg=4.0, random_state=3)
    msg = _error(DegenerateMotionError, *scene.cv2_args(), method=METHODS["tsai"])
    assert msg.startswith("Tsai's method needs at least 2 informative motions")
    assert "0 of 15 qualify" in msg  # 6 poses: 15 pairs, none rotating enough
    # What this replaces: cv2 logs an error and returns the identity and a zero translation.
    R_cv, t_cv = cv2.calibrateHandEye(*scene.cv2_args(), method=METHODS["tsai"])
    np.testing.assert_array_equal(R_cv, np.eye(3))
    np.testing.assert_array_equal(t_cv, np.zeros((3, 1)))


@pytest.mark.parametrize("method", ["park", "horaud", "andreff", "daniilidis"])
def test_small_rotations_are_enough_for_the_other_methods(method):
    # The same scene is noise-free and well posed for methods without Tsai's angle window:
    # they recover X to rounding (1e-9: the 4-8 degree motions amplify rounding ~100-fold).
    scene = random_scene(6, max_angle_deg=4.0, random_state=3)
    out = axxb_cv.calibrateHandEye(*scene.cv2_args(), method=METHODS[method])
    assert _deviation(out, (scene.R_true, scene.t_true)) < TIGHT
