"""Tests of axxb_cv._validation: accepted input forms, conversions and error messages."""
from __future__ import annotations

import re
import warnings

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import axxb_cv
from axxb_cv import geometry as geo
from axxb_cv._validation import (
    REFUSE_TOL,
    ROUNDING_TOL,
    as_pairs,
    as_pose_arguments,
    as_rotation_batch,
    as_transform_batch,
    as_translation_batch,
    check_pose_count,
)
from axxb_cv.errors import HandEyeError, HandEyeWarning, InvalidInputError
from axxb_cv.synthetic import opencv_scene

N = 7  # poses in the small scenarios


def _rodrigues_cv2(rvecs):
    """Reference rotation matrices from cv2.Rodrigues, one vector at a time."""
    return np.stack([cv2.Rodrigues(np.asarray(v, np.float64).reshape(3, 1))[0] for v in rvecs])


def _scenario(seed=0, n=N):
    """A consistent eye-in-hand data set: gripper2base, target2cam and the true X."""
    rng = np.random.default_rng(seed)
    rv_g = rng.normal(size=(n, 3))
    rv_g *= rng.uniform(0.3, 2.5, size=(n, 1)) / np.linalg.norm(rv_g, axis=1, keepdims=True)
    G = np.tile(np.eye(4), (n, 1, 1))
    G[:, :3, :3] = _rodrigues_cv2(rv_g)
    G[:, :3, 3] = rng.normal(size=(n, 3))
    X = np.eye(4)
    X[:3, :3] = cv2.Rodrigues(np.array([[0.3], [-0.2], [0.5]]))[0]
    X[:3, 3] = [0.05, -0.1, 0.2]
    W = np.eye(4)  # target2base
    W[:3, :3] = cv2.Rodrigues(np.array([[0.1], [0.2], [-0.4]]))[0]
    W[:3, 3] = [1.0, 0.5, -0.2]
    C = np.linalg.inv(X) @ np.linalg.inv(G) @ W  # target2cam
    rv_c = np.stack([cv2.Rodrigues(c)[0].ravel() for c in C[:, :3, :3]])
    return dict(G=G, C=C, X=X, rv_g=rv_g, rv_c=rv_c)


SC = _scenario()
RG = SC["G"][:, :3, :3].copy()
TG = SC["G"][:, :3, 3].copy()
RV = SC["rv_g"]
RG_FROM_RV = _rodrigues_cv2(RV)


def _assert_cv2_accepts(R_form, t_form):
    """cv2.calibrateHandEye takes the gripper arguments in this form and recovers X."""
    R, t = cv2.calibrateHandEye(R_form, t_form, list(SC["C"][:, :3, :3]), list(SC["C"][:, :3, 3]),
                                method=cv2.CALIB_HAND_EYE_PARK)
    np.testing.assert_allclose(R, SC["X"][:3, :3], atol=1e-6)
    np.testing.assert_allclose(t.ravel(), SC["X"][:3, 3], atol=1e-6)


# ----------------------------------------------------------------------------------
# Rotations: accepted forms
# ----------------------------------------------------------------------------------

# name -> (builder, reference, accepted by cv2 5.x as well)
ROTATION_FORMS = {
    "list of 3x3": (lambda: list(RG), RG, True),
    "tuple of 3x3": (lambda: tuple(RG), RG, True),
    "stacked (n,3,3)": (lambda: RG.copy(), RG, True),
    "strided view (n,3,3)": (lambda: SC["G"][:, :3, :3], RG, True),
    "list of np.matrix": (lambda: [np.asmatrix(r) for r in RG], RG, True),
    "list of rvec (3,)": (lambda: list(RV), RG_FROM_RV, True),
    "list of rvec (3,1)": (lambda: list(RV[:, :, None]), RG_FROM_RV, True),
    "list of rvec (1,3)": (lambda: list(RV[:, None, :]), RG_FROM_RV, True),
    "stacked rvec (n,3)": (lambda: RV.copy(), RG_FROM_RV, True),
    "stacked rvec (n,3,1)": (lambda: RV[:, :, None].copy(), RG_FROM_RV, True),
    "stacked rvec (n,1,3)": (lambda: RV[:, None, :].copy(), RG_FROM_RV, True),
    "tuple of rvec tuples": (lambda: tuple(tuple(v) for v in RV.tolist()), RG_FROM_RV, True),
    "mixed item shapes": (
        lambda: [RG[0], RV[1], RV[2][:, None], RV[3][None, :], RG[4], RV[5], RG[6]],
        np.stack([RG[0], RG_FROM_RV[1], RG_FROM_RV[2], RG_FROM_RV[3], RG[4], RG_FROM_RV[5], RG[6]]),
        True,
    ),
    "channel axis (3,3,1) items": (lambda: [r[:, :, None] for r in RG], RG, True),
    "channel axis (n,3,3,1)": (lambda: RG[..., None].copy(), RG, True),
    "channel axis rvec (3,1,1)": (lambda: list(RV[:, :, None, None]), RG_FROM_RV, True),
    "channel axis rvec (1,3,1)": (lambda: list(RV[:, None, :, None]), RG_FROM_RV, True),
    "channel axis rvec (1,1,3)": (lambda: list(RV[:, None, None, :]), RG_FROM_RV, True),
    # Accepted here although cv2 rejects them (documented superset):
    "nested Python lists 3x3": (lambda: RG.tolist(), RG, False),
    "nested Python lists rvec": (lambda: RV.tolist(), RG_FROM_RV, False),
    "object array of per-pose arrays": (lambda: _object_array(list(RG)), RG, False),
}


def _object_array(items):
    out = np.empty(len(items), dtype=object)
    for i, item in enumerate(items):
        out[i] = item
    return out


@pytest.mark.filterwarnings("ignore:the matrix subclass:PendingDeprecationWarning")
@pytest.mark.parametrize("form", list(ROTATION_FORMS))
def test_rotation_forms_convert_to_the_same_float64(form):
    build, ref, cv2_accepts = ROTATION_FORMS[form]
    value = build()
    R = as_rotation_batch(value, "R_gripper2base")
    assert R.shape == (N, 3, 3) and R.dtype == np.float64 and R.flags.c_contiguous
    np.testing.assert_allclose(R, ref, rtol=0, atol=1e-15)
    if cv2_accepts:
        _assert_cv2_accepts(build(), list(TG))


def test_rotation_vectors_match_cv2_rodrigues_across_angles():
    rng = np.random.default_rng(1)
    axes = rng.normal(size=(400, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    # angles from tiny to beyond 2 pi, including exact zero and pi
    angles = np.concatenate([[0.0, 1e-300, 1e-12, 1e-8, 1e-4, np.pi, 2 * np.pi],
                             rng.uniform(0, 7, size=393)])
    rv = axes * angles[:, None]
    R = as_rotation_batch(rv, "R")
    np.testing.assert_allclose(R, _rodrigues_cv2(rv), rtol=0, atol=2e-15)
    np.testing.assert_array_equal(R[0], np.eye(3))


def test_single_3x3_array_is_three_rotation_vectors_as_in_cv2():
    R = as_rotation_batch(RV[:3].copy(), "R")
    np.testing.assert_allclose(R, RG_FROM_RV[:3], atol=1e-15)


@pytest.mark.parametrize("dtype", [np.int8, np.int32, np.int64, np.uint8, bool])
def test_integer_and_bool_rotations_are_converted(dtype):
    P = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1]])  # a rotation by 90 degrees about z
    mats = [np.eye(3, dtype=dtype), (np.abs(P) if dtype in (np.uint8, bool) else P).astype(dtype)]
    if dtype in (np.uint8, bool):
        mats = mats[:1]  # unsigned and bool matrices can only be permutations...
    R = as_rotation_batch(mats, "R")
    assert R.dtype == np.float64
    np.testing.assert_array_equal(R[0], np.eye(3))
    # integer rotation vectors (rejected by cv2) are converted too
    rv = as_rotation_batch(np.array([[0, 0, 0], [0, 0, 3]], dtype=np.int64), "R")
    np.testing.assert_allclose(rv[1], cv2.Rodrigues(np.array([[0.0], [0.0], [3.0]]))[0], atol=1e-15)


def test_float32_rotations_are_accepted_and_made_exact():
    R32 = RG.astype(np.float32)
    err32 = np.abs(R32.astype(np.float64) @ R32.astype(np.float64).transpose(0, 2, 1) - np.eye(3)).max()
    assert 1e-9 < err32 < 1e-6  # float32 rounding alone
    for value in (R32, list(R32), tuple(R32)):
        R = as_rotation_batch(value, "R")
        assert R.dtype == np.float64
        np.testing.assert_allclose(R @ R.transpose(0, 2, 1), np.broadcast_to(np.eye(3), R.shape),
                                   rtol=0, atol=1e-15)
        np.testing.assert_allclose(R, R32, atol=1e-6)
        _assert_cv2_accepts(value, list(TG))
    # float32 rotation vectors
    R = as_rotation_batch(RV.astype(np.float32), "R")
    np.testing.assert_allclose(R, _rodrigues_cv2(RV.astype(np.float32)), atol=1e-15)


def _with_error(R, size, seed=0):
    """R plus a symmetric perturbation giving about `size` orthonormality error."""
    rng = np.random.default_rng(seed)
    S = rng.normal(size=R.shape)
    S = 0.5 * (S + np.swapaxes(S, -1, -2))
    S *= size / (2 * np.abs(S).max())
    return R @ (np.eye(3) + S)


def _quietly(fn, *args, **kwargs):
    """fn(*args, **kwargs) with every warning turned into an error: it must not warn."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return fn(*args, **kwargs)


def _warned(fn, *args, **kwargs):
    """fn(*args, **kwargs) and the HandEyeWarnings it issued (any other warning is an error)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("error")
        warnings.simplefilter("always", HandEyeWarning)
        out = fn(*args, **kwargs)
    return out, [w for w in caught if issubclass(w.category, HandEyeWarning)]


def test_float32_and_float16_thresholds():
    # float32 follows the float64 rule (its own rounding, 1e-7, is far below 4-digit
    # rounding); float16, whose rounding alone reaches 8.5e-4, has its own.
    P = _with_error(RG[:3], 1e-4)  # within 4-digit rounding: quiet for every dtype
    for dtype in (np.float64, np.float32, np.float16):
        _quietly(as_rotation_batch, P.astype(dtype), "R")
    P = _with_error(RG[:3], 2e-3)  # beyond 4-digit rounding: a warning
    for dtype in (np.float64, np.float32):
        _, caught = _warned(as_rotation_batch, P.astype(dtype), "R")
        assert len(caught) == 1
    P = _with_error(RG[:3], 7e-3)  # refused, except as float16 (warned)
    for dtype in (np.float64, np.float32):
        with pytest.raises(InvalidInputError, match=r"R\[0\] is not a rotation: .*\(expected < 0.005\)"):
            as_rotation_batch(P.astype(dtype), "R")
    _, caught = _warned(as_rotation_batch, P.astype(np.float16), "R")
    assert len(caught) == 1
    assert "more than float16 rounding explains (at most 0.001)" in str(caught[0].message)
    # in a mixed list, each item is judged by its own dtype
    _warned(as_rotation_batch, [RG[0], P[1].astype(np.float16), RG[2]], "R")
    with pytest.raises(InvalidInputError, match=r"R\[1\] is not a rotation"):
        as_rotation_batch([RG[0], P[1], RG[2].astype(np.float16)], "R")
    # an explicit tol replaces the refusal threshold; below the rounding level it is the
    # quiet threshold too
    _, caught = _warned(as_rotation_batch, P, "R", tol=1e-2)
    assert len(caught) == 1
    _quietly(as_rotation_batch, _with_error(RG[:3], 1e-5), "R", tol=1e-4)
    with pytest.raises(InvalidInputError, match=r"expected < 1e-09"):
        as_rotation_batch(RG.astype(np.float32), "R", tol=1e-9)


def test_exact_rotations_are_returned_unchanged_and_copied():
    src = RG.copy()
    R = as_rotation_batch(src, "R")
    np.testing.assert_array_equal(R, RG)
    assert not np.shares_memory(R, src)
    R[0] = 0.0
    np.testing.assert_array_equal(src, RG)


@pytest.mark.parametrize("size, tol", [(1e-10, None), (5e-7, None), (1.5e-4, None), (2e-3, None),
                                       (3e-2, 0.1)])
def test_inexact_rotations_are_projected_to_the_polar_factor(size, tol):
    P = _with_error(RG, size, seed=3)
    src = P.copy()
    R, caught = _warned(as_rotation_batch, P, "R", tol=tol)
    assert len(caught) == (size > ROUNDING_TOL)
    np.testing.assert_array_equal(P, src)  # the input is left alone
    U, _, Vt = np.linalg.svd(P)
    np.testing.assert_allclose(R, U @ Vt, rtol=0, atol=1e-14)
    np.testing.assert_allclose(R @ R.transpose(0, 2, 1), np.broadcast_to(np.eye(3), R.shape),
                               rtol=0, atol=1e-15)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-14)


# ----------------------------------------------------------------------------------
# Rotations: errors
# ----------------------------------------------------------------------------------

def _replace(seq, i, item):
    seq = list(seq)
    seq[i] = item
    return seq


def _err(M):
    return np.abs(M @ M.T - np.eye(3)).max()


def test_scaled_rotation_message_is_exact():
    bad = _replace(RG, 6, 1.01 * RG[6])
    with pytest.raises(InvalidInputError) as info:
        as_rotation_batch(bad, "R_target2cam")
    assert str(info.value) == "R_target2cam[6] is not a rotation: |R R^T - I| = 0.02 (expected < 0.005)"


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_noisy_rotation_is_rejected_with_its_error(seed):
    rng = np.random.default_rng(seed)
    k = int(rng.integers(N))
    noisy = RG[k] + rng.normal(scale=1e-2, size=(3, 3))  # errors of the order of 1e-2
    assert _err(noisy) > 1.5 * REFUSE_TOL
    for value in (_replace(RG, k, noisy), np.stack(_replace(RG, k, noisy))):
        with pytest.raises(InvalidInputError) as info:
            as_rotation_batch(value, "R_target2cam")
        m = re.fullmatch(r"R_target2cam\[(\d+)\] is not a rotation: \|R R\^T - I\| = (\S+) "
                         r"\(expected < 0.005\)", str(info.value))
        assert m, str(info.value)
        assert int(m.group(1)) == k
        assert float(m.group(2)) == pytest.approx(_err(noisy), rel=0.05)


def test_reflection_has_its_own_message():
    for value in (_replace(RG, 2, -RG[2]), np.stack(_replace(RG, 2, RG[2] @ np.diag([1, 1, -1])))):
        with pytest.raises(InvalidInputError) as info:
            as_rotation_batch(value, "R_target2cam")
        assert str(info.value) == (
            "R_target2cam[2] is a reflection, not a rotation: det(R) = -1 (expected +1)")


BAD_ROTATIONS = {
    "item shape (2,3)": (
        lambda: _replace(RG, 2, np.zeros((2, 3))),
        "R_gripper2base[2] has shape (2, 3); expected a 3x3 rotation matrix or a rotation vector "
        "of shape (3,), (3, 1) or (1, 3)"),
    "item shape (4,4)": (
        lambda: _replace(RG, 5, np.eye(4)),
        r"R_gripper2base[5] has shape (4, 4); expected a 3x3 rotation matrix or a rotation vector "
        r"of shape (3,), (3, 1) or (1, 3) (a 4x4 transform? pass its rotation block T[:3, :3])"),
    "item shape (9,)": (
        lambda: _replace(RG, 1, np.arange(9.0)),
        "R_gripper2base[1] has shape (9,); expected a 3x3 rotation matrix"),
    "homogeneous list of (1,3,3)": (
        lambda: list(RG[:, None]),
        "R_gripper2base[0] has shape (1, 3, 3); expected"),
    "stacked (n,2,3)": (
        lambda: np.zeros((4, 2, 3)),
        "R_gripper2base has shape (4, 2, 3); expected (n, 3, 3) rotation matrices or (n, 3), "
        "(n, 3, 1) or (n, 1, 3) rotation vectors"),
    "stacked (n,9)": (lambda: RG.reshape(N, 9), "R_gripper2base has shape (7, 9); expected (n, 3, 3)"),
    "1-D array": (lambda: RV[0].copy(), "R_gripper2base has shape (3,); expected (n, 3, 3)"),
    "scalar": (lambda: 1.5, "R_gripper2base is a scalar (1.5); expected"),
    "empty list": (lambda: [], "R_gripper2base is empty; expected at least one pose"),
    "empty array": (lambda: np.zeros((0, 3, 3)), "R_gripper2base is empty (shape (0, 3, 3))"),
    "NaN matrix": (lambda: _replace(RG, 4, np.where(np.eye(3) > 0, np.nan, RG[4])),
                   "R_gripper2base[4] contains NaN; expected finite numbers"),
    "inf rvec": (lambda: _replace(RV, 3, np.array([0.0, np.inf, 0.0])),
                 "R_gripper2base[3] contains inf; expected finite numbers"),
    "NaN and inf stacked rvec": (lambda: np.stack(_replace(RV, 6, np.array([np.nan, -np.inf, 0.0]))),
                                 "R_gripper2base[6] contains NaN and inf"),
    "rvec norm overflows": (
        lambda: _replace(RV, 1, np.array([1e200, 1e200, 0.0])),
        "R_gripper2base[1] is a rotation vector of norm 1.41e+200 rad, too large to give a finite "
        "rotation matrix"),
    "complex": (lambda: _replace(RG, 3, RG[3].astype(complex)),
                "R_gripper2base[3] has complex dtype complex128; expected"),
    "complex stacked": (lambda: RG.astype(np.complex64),
                        "R_gripper2base has complex dtype complex64; expected"),
    "ragged item": (lambda: _replace(RV.tolist(), 2, [[1.0, 2.0], [3.0]]),
                    "R_gripper2base[2] is a ragged nested sequence"),
}


@pytest.mark.parametrize("case", list(BAD_ROTATIONS))
def test_bad_rotations_raise_invalid_input(case):
    build, message = BAD_ROTATIONS[case]
    with pytest.raises(InvalidInputError) as info:
        as_rotation_batch(build(), "R_gripper2base")
    assert str(info.value).startswith(message), str(info.value)
    assert isinstance(info.value, cv2.error) and isinstance(info.value, ValueError)
    assert isinstance(info.value, HandEyeError)


def _generator():
    yield from RG


NON_NUMERIC = {
    "None": (lambda: None, "R_gripper2base is None"),
    "str": (lambda: "identity", "R_gripper2base is a str ('identity')"),
    "bytes": (lambda: b"abc", "R_gripper2base is a bytes"),
    "dict": (lambda: {"R": RG}, "R_gripper2base is a dict"),
    "set": (lambda: {1, 2, 3}, "R_gripper2base is a set"),
    "generator": (_generator, "R_gripper2base is a generator"),
    "None item": (lambda: _replace(RG, 3, None), "R_gripper2base[3] is None"),
    "str items": (lambda: ["abc"] * N, "R_gripper2base[0] is a str ('abc'); expected a rotation"),
    "dict item": (lambda: _replace(RG, 1, {"a": 1}), "R_gripper2base[1] is a dict"),
    "string array": (lambda: np.array(["a"] * 9).reshape(3, 3), "R_gripper2base has dtype <U1"),
    "object array of str": (lambda: np.array([["a", 1, 2]] * 3, dtype=object),
                            "R_gripper2base is an object array holding a str ('a')"),
    "datetime array": (lambda: np.zeros((2, 3), dtype="datetime64[s]"),
                       "R_gripper2base has dtype datetime64[s]"),
}


@pytest.mark.parametrize("case", list(NON_NUMERIC))
def test_non_numeric_rotations_raise_type_error(case):
    build, message = NON_NUMERIC[case]
    with pytest.raises(TypeError) as info:
        as_rotation_batch(build(), "R_gripper2base")
    assert type(info.value) is TypeError
    assert str(info.value).startswith(message), str(info.value)


def test_object_arrays_of_numbers_are_accepted():
    R = as_rotation_batch(RG.astype(object), "R")
    np.testing.assert_array_equal(R, RG)


def test_checks_run_in_the_documented_order():
    nan = np.full((3, 3), np.nan)
    # shape before finiteness, even when the NaN comes first
    with pytest.raises(InvalidInputError, match=r"^R\[5\] has shape \(2, 2\)"):
        as_rotation_batch(_replace(_replace(RG, 1, nan), 5, np.eye(2)), "R")
    # finiteness before orthonormality
    with pytest.raises(InvalidInputError, match=r"^R\[4\] contains NaN"):
        as_rotation_batch(_replace(_replace(RG, 1, 2 * RG[1]), 4, nan), "R")
    # orthonormality before handedness
    with pytest.raises(InvalidInputError, match=r"^R\[3\] is not a rotation"):
        as_rotation_batch(_replace(_replace(RG, 0, -RG[0]), 3, 2 * RG[3]), "R")
    # the first bad index of several, in a list of mixed forms
    mixed = [RV[0], RG[1], 1.5 * RG[2], RV[3], 1.5 * RG[4]]
    with pytest.raises(InvalidInputError, match=r"^R\[2\] is not a rotation"):
        as_rotation_batch(mixed, "R")
    with pytest.raises(InvalidInputError, match=r"^R\[1\] contains inf"):
        as_rotation_batch([RG[0], np.array([np.inf, 0, 0]), nan], "R")


def test_tol_must_be_positive():
    for tol in (0.0, -1.0, np.nan):
        with pytest.raises(ValueError, match="tol must be a positive finite number"):
            as_rotation_batch(RG, "R", tol=tol)


# ----------------------------------------------------------------------------------
# Rotations read from rounded files
# ----------------------------------------------------------------------------------

def _round_sig(x, digits):
    """Every entry printed with ``%.{digits}g`` and read back, as a text file holds it."""
    return np.vectorize(lambda v: float(f"{v:.{digits}g}"))(np.asarray(x, dtype=np.float64))


# Uniformly distributed rotations, for the worst cases of rounding.
ROTATIONS = Rotation.random(2000, random_state=17).as_matrix()


def _h(digits):
    """Largest rounding of an entry in [-1, 1] printed with `digits` significant digits."""
    return 0.5 * 10.0 ** -digits


def test_quiet_threshold_sits_just_above_the_4_digit_rounding_bound():
    # The bound derived in _validation: max |R' R'^T - I| <= 2 sqrt(3) h + 3 h^2.
    bound = 2 * np.sqrt(3) * _h(4) + 3 * _h(4) ** 2
    assert bound < ROUNDING_TOL < 1.2 * bound
    err4 = geo.orthonormality_error(_round_sig(ROTATIONS, 4))
    assert err4.max() <= bound  # measured 1.66e-4 on these 2000 rotations
    # 3 digits: ten times more, warned for nearly all matrices, refused for none.
    err3 = geo.orthonormality_error(_round_sig(ROTATIONS, 3))
    assert np.mean(err3 > ROUNDING_TOL) > 0.99
    assert err3.max() <= 2 * np.sqrt(3) * _h(3) + 3 * _h(3) ** 2 < REFUSE_TOL


ROUNDED_FORMS = {
    "stacked": lambda R: R,
    "list": lambda R: list(R),
    "float32 stacked": lambda R: R.astype(np.float32),
    "nested lists": lambda R: R.tolist(),
}


@pytest.mark.parametrize("form", list(ROUNDED_FORMS))
@pytest.mark.parametrize("digits", [4, 5, 6])
def test_rotations_rounded_to_4_or_more_digits_are_projected_quietly(digits, form):
    rounded = _round_sig(ROTATIONS, digits)
    R = _quietly(as_rotation_batch, ROUNDED_FORMS[form](rounded), "R_gripper2base")
    # the polar factor of what was read ...
    U, _, Vt = np.linalg.svd(rounded)
    atol = 1e-14 if form != "float32 stacked" else 1e-6  # float32 rounds the input by 6e-8
    np.testing.assert_allclose(R, U @ Vt, rtol=0, atol=atol)
    np.testing.assert_allclose(R @ R.transpose(0, 2, 1), np.broadcast_to(np.eye(3), R.shape),
                               rtol=0, atol=1e-15)
    # ... which is the unrounded rotation to within the rounding (measured: 1.3 h per entry,
    # 1.5 h in angle, on these rotations)
    assert np.abs(R - ROTATIONS).max() < 2 * _h(digits) + atol
    assert np.radians(geo.rotation_distance_deg(R, ROTATIONS)).max() < 2 * _h(digits) + atol


def test_rotations_rounded_to_3_digits_warn_once_per_argument():
    rounded = _round_sig(ROTATIONS, 3)
    err = geo.orthonormality_error(rounded)
    loud = err > ROUNDING_TOL
    worst = int(np.argmax(err))
    for value in (rounded, list(rounded)):
        R, caught = _warned(as_rotation_batch, value, "R_target2cam")
        assert len(caught) == 1, [str(w.message) for w in caught]
        assert str(caught[0].message) == (
            f"R_target2cam: projected {loud.sum()} of 2000 rotation matrices onto the nearest "
            f"rotation; the largest |R R^T - I| is {err[worst]:.2g} (R_target2cam[{worst}]), more "
            f"than rounding to 4 significant digits explains (at most 0.0002): check how these "
            f"poses were produced")
        assert np.radians(geo.rotation_distance_deg(R, ROTATIONS)).max() < 2 * _h(3)
    # one matrix: singular words
    assert _err(_round_sig(RG[1], 3)) > ROUNDING_TOL
    _, caught = _warned(as_rotation_batch, [RG[0], _round_sig(RG[1], 3)], "R")
    assert str(caught[0].message).startswith("R: projected 1 of 2 rotation matrix onto")


def _shear(R, s):
    S = np.eye(3)
    S[0, 1] = s
    return R @ S


NOT_ROTATIONS = {
    # name -> (make the matrix from a rotation, expected start of the message)
    "scaled 1.01": (lambda R: 1.01 * R, "is not a rotation: |R R^T - I| = 0.02 (expected < 0.005)"),
    "scaled 0.99": (lambda R: 0.99 * R, "is not a rotation: |R R^T - I| = 0.02 (expected < 0.005)"),
    "one axis scaled 1.01": (lambda R: R @ np.diag([1.0, 1.0, 1.01]), "is not a rotation"),
    "2 % shear": (lambda R: _shear(R, 0.02), "is not a rotation"),
    "noise 1e-2": (lambda R: R + 1e-2 * np.random.default_rng(5).standard_normal((3, 3)),
                   "is not a rotation"),
    "2-digit rounding": (lambda R: _round_sig(R, 1), "is not a rotation"),
    "reflection": (lambda R: R @ np.diag([1.0, 1.0, -1.0]), "is a reflection, not a rotation"),
    "rounded reflection": (lambda R: _round_sig(-R, 4), "is a reflection, not a rotation"),
}


@pytest.mark.parametrize("case", list(NOT_ROTATIONS))
def test_matrices_that_are_not_rotations_are_refused(case):
    make, message = NOT_ROTATIONS[case]
    bad = make(RG[4])
    if "reflection" not in case:
        assert _err(bad) > REFUSE_TOL  # of the order of 1e-2
    with pytest.raises(InvalidInputError) as info:
        as_rotation_batch(_replace(RG, 4, bad), "R_target2cam")
    assert str(info.value).startswith("R_target2cam[4] " + message), str(info.value)
    T = GT.copy()
    T[4, :3, :3] = bad
    with pytest.raises(InvalidInputError) as info:
        as_transform_batch(T, "T_gripper2base")
    assert str(info.value).startswith("T_gripper2base[4] rotation block " + message), str(info.value)


@pytest.mark.parametrize("n", [5, 63, 64, 200])
@pytest.mark.parametrize("form", ["list", "stack", "transforms"])
def test_entries_whose_products_overflow_are_refused_for_any_batch_size(n, form):
    # Finite entries so large that R R^T overflows (inf - inf in its off-diagonal entries):
    # refused as no rotation, without a numpy warning, however many matrices are checked at
    # once (few: one stacked product; many: the row products).
    huge = np.array([[1e200, -1e200, 0.0], [1e200, 1e200, 0.0], [0.0, 0.0, 1.0]])
    R = Rotation.random(n, random_state=3).as_matrix()
    R[n // 2] = huge
    value = {"list": list(R), "stack": R, "transforms": geo.make_transform(R, np.zeros(3))}[form]
    check = as_transform_batch if form == "transforms" else as_rotation_batch
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(InvalidInputError, match=rf"\[{n // 2}\].* is not a rotation: "
                                                    r"\|R R\^T - I\| = inf"):
            check(value, "R")


@pytest.mark.parametrize("digits", [3, 4, 5, 6])
def test_rounded_transforms_follow_the_same_rule(digits):
    T = np.tile(np.eye(4), (len(ROTATIONS), 1, 1))
    T[:, :3, :3] = ROTATIONS
    T[:, :3, 3] = np.linspace(-500.0, 500.0, 3 * len(ROTATIONS)).reshape(-1, 3)
    rounded = _round_sig(T, digits)
    out, caught = _warned(as_transform_batch, rounded, "T_target2cam")
    assert len(caught) == (digits == 3)
    if caught:
        message = str(caught[0].message)
        assert message.startswith("T_target2cam: projected ")
        assert " rotation blocks onto the nearest rotation; the largest |R R^T - I| is " in message
    assert np.radians(geo.rotation_distance_deg(out[:, :3, :3], ROTATIONS)).max() < 2 * _h(digits)
    np.testing.assert_array_equal(out[:, :3, 3], rounded[:, :3, 3])


def test_projection_warning_words_one_and_several_rotation_blocks():
    T = GT.copy()
    T[1, :3, :3] = _round_sig(T[1, :3, :3], 3)
    assert _err(T[1, :3, :3]) > ROUNDING_TOL
    _, caught = _warned(as_transform_batch, T, "T")
    assert str(caught[0].message).startswith(f"T: projected 1 of {N} rotation block onto")
    T[4, :3, :3] = _round_sig(T[4, :3, :3], 2)
    _, caught = _warned(as_transform_batch, T, "T", tol=1e-1)
    assert str(caught[0].message).startswith(f"T: projected 2 of {N} rotation blocks onto")


# The public entry points on a scene whose rotations went through a text file.
RSCENE = opencv_scene(10, random_state=3)


# as_pose_arguments: the cv2 arguments as users pass them, lists of (3, 3) and (3, 1) arrays.
POSE_NAMES = (("R_gripper2base", "t_gripper2base"), ("R_target2cam", "t_target2cam"))


def _cv2_lists():
    R_g, t_g, R_c, t_c = RSCENE.cv2_args()
    return [[np.array(R) for R in R_g], [np.array(t).reshape(3, 1) for t in t_g],
            [np.array(R) for R in R_c], [np.array(t).reshape(3, 1) for t in t_c]]


def _pose_arguments(args):
    return as_pose_arguments((args[0], args[2]), (args[1], args[3]), POSE_NAMES)


def test_pose_arguments_are_each_arguments_own_validation():
    args = _cv2_lists()
    args[2] = [_round_sig(R, 5) for R in args[2]]  # projected quietly
    (RG_, tG_), (RC_, tC_) = _pose_arguments(args)
    checks = [as_rotation_batch, as_translation_batch] * 2
    names = [name for pair in POSE_NAMES for name in pair]
    for out, value, check, name in zip((RG_, tG_, RC_, tC_), args, checks, names):
        np.testing.assert_array_equal(out, check(value, name))
        assert out.dtype == np.float64 and out.flags.c_contiguous
        assert not any(np.shares_memory(out, item) for item in value)


# One bad item per argument and the start of its message.
BAD_POSE_ITEMS = [
    (lambda R: 2.0 * R, "R_gripper2base[3] is not a rotation: |R R^T - I| = 3"),
    (lambda t: t * np.nan, "t_gripper2base[3] contains NaN; expected finite numbers"),
    (lambda R: -R, "R_target2cam[3] is a reflection, not a rotation: det(R) = -1"),
    (lambda t: t + 1e13, "t_target2cam[3] has magnitude 1.73e+13, above 1e+12"),
]


@pytest.mark.parametrize("first", range(4))
def test_pose_arguments_refuse_the_first_bad_argument_in_argument_order(first):
    # gripper rotations, gripper translations, camera rotations, camera translations: the first
    # bad one is named, whatever the later ones hold.
    args = _cv2_lists()
    for k in range(first, 4):
        make, _ = BAD_POSE_ITEMS[k]
        args[k][3] = make(args[k][3])
    with pytest.raises(InvalidInputError) as info:
        _pose_arguments(args)
    assert str(info.value).startswith(BAD_POSE_ITEMS[first][1]), str(info.value)


def test_pose_arguments_warn_once_per_rounded_argument_at_the_callers_line():
    args = _cv2_lists()
    args[2] = [_round_sig(R, 3) for R in args[2]]
    _, caught = _warned(_pose_arguments, args)
    assert [str(w.message).split(":")[0] for w in caught] == ["R_target2cam"]
    assert caught[0].filename == __file__
    args[0] = [_round_sig(R, 3) for R in args[0]]
    _, caught = _warned(_pose_arguments, args)
    assert [str(w.message).split(":")[0] for w in caught] == ["R_gripper2base", "R_target2cam"]
OPENCV_METHODS = ["tsai", "park", "horaud", "andreff", "daniilidis"]


def _rounded_cv2_args(digits):
    RG_, tG_, RC_, tC_ = (np.asarray(a, dtype=np.float64) for a in RSCENE.cv2_args())
    return [_round_sig(RG_, digits), tG_, _round_sig(RC_, digits), tC_]


@pytest.mark.parametrize("method", OPENCV_METHODS)
@pytest.mark.parametrize("digits", [3, 4, 5, 6])
def test_calibrateHandEye_on_rounded_rotations(digits, method):
    exact = axxb_cv.calibrateHandEye(*RSCENE.cv2_args(), method=method)
    (R, t), caught = _warned(axxb_cv.calibrateHandEye, *_rounded_cv2_args(digits), method=method)
    if digits >= 4:
        assert caught == []
    else:
        # one warning per rotation argument, pointing at this call
        assert [str(w.message).split(":")[0] for w in caught] == ["R_gripper2base", "R_target2cam"]
        assert all(w.filename == __file__ for w in caught), [w.filename for w in caught]
    # The answer on the projected rotations is the exact answer to within the rounding:
    # measured over 20 such scenes and the five methods, 2.1 h in angle (radians) and
    # 9.6 h in translation (metres, lever arms of 1 to 3 m).
    h = _h(digits)
    assert np.radians(geo.rotation_distance_deg(R, exact[0])) < 10 * h
    assert np.linalg.norm(t - exact[1]) < 50 * h


@pytest.mark.parametrize("digits", [3, 4, 6])
def test_calibrate_hand_eye_and_solve_axxb_on_rounded_transforms(digits):
    G = _round_sig(RSCENE.T_gripper2base, digits)
    C = _round_sig(RSCENE.T_target2cam, digits)
    G[:, :3, 3] = RSCENE.T_gripper2base[:, :3, 3]  # rotations rounded only, as above
    C[:, :3, 3] = RSCENE.T_target2cam[:, :3, 3]
    h = _h(digits)
    exact = axxb_cv.calibrate_hand_eye(RSCENE.T_gripper2base, RSCENE.T_target2cam, method="park")
    result, caught = _warned(axxb_cv.calibrate_hand_eye, G, C, method="park")
    names = [str(w.message).split(":")[0] for w in caught]
    assert names == ([] if digits >= 4 else ["T_gripper2base", "T_target2cam"])
    assert all(w.filename == __file__ for w in caught)
    assert np.radians(geo.rotation_distance_deg(result.R, exact.R)) < 10 * h
    assert np.linalg.norm(result.t - exact.t) < 50 * h

    i, j = np.arange(9), np.arange(1, 10)
    A = _round_sig(np.linalg.inv(RSCENE.T_gripper2base[j]) @ RSCENE.T_gripper2base[i], digits)
    B = _round_sig(RSCENE.T_target2cam[j] @ np.linalg.inv(RSCENE.T_target2cam[i]), digits)
    X, caught = _warned(axxb_cv.solve_axxb, A, B, method="park")
    assert [str(w.message).split(":")[0] for w in caught] == ([] if digits >= 4 else ["A", "B"])
    assert all(w.filename == __file__ for w in caught)
    assert np.radians(geo.rotation_distance_deg(X[:3, :3], exact.R)) < 10 * h

    bad = G.copy()
    bad[2, :3, :3] *= 1.01
    with pytest.raises(InvalidInputError, match=r"^T_gripper2base\[2\] rotation block is not a rotation: "
                                                r"\|R R\^T - I\| = 0.02 \(expected < 0.005\)"):
        axxb_cv.calibrate_hand_eye(bad, C, method="park")
    with pytest.raises(InvalidInputError, match=r"^A\[2\] rotation block is not a rotation"):
        axxb_cv.solve_axxb(np.concatenate([A[:2], A[2:3] @ np.diag([1.01, 1.01, 1.01, 1.0]), A[3:]]),
                           B, method="park")


# ----------------------------------------------------------------------------------
# Translations
# ----------------------------------------------------------------------------------

TRANSLATION_FORMS = {
    "list (3,)": (lambda: list(TG), True),
    "tuple (3,)": (lambda: tuple(TG), True),
    "list (3,1)": (lambda: list(TG[:, :, None]), True),
    "list (1,3)": (lambda: list(TG[:, None, :]), False),  # cv2 5.x misreads row vectors
    "stacked (n,3)": (lambda: TG.copy(), True),
    "stacked (n,3,1)": (lambda: TG[:, :, None].copy(), True),
    "stacked (n,1,3)": (lambda: TG[:, None, :].copy(), False),
    "strided view (n,3)": (lambda: SC["G"][:, :3, 3], True),
    "tuple of tuples": (lambda: tuple(tuple(v) for v in TG.tolist()), True),
    "mixed item shapes": (lambda: [TG[0], TG[1][:, None], TG[2][None, :]] + list(TG[3:]), False),
    "channel axis (3,1,1)": (lambda: list(TG[:, :, None, None]), True),
    "channel axis (n,3,1,1)": (lambda: TG[:, :, None, None].copy(), True),
    "channel axis (1,1,3)": (lambda: list(TG[:, None, None, :]), False),
    "nested Python lists": (lambda: TG.tolist(), False),
}


@pytest.mark.parametrize("form", list(TRANSLATION_FORMS))
def test_translation_forms_convert_to_the_same_float64(form):
    build, cv2_accepts = TRANSLATION_FORMS[form]
    t = as_translation_batch(build(), "t_gripper2base")
    assert t.shape == (N, 3) and t.dtype == np.float64 and t.flags.c_contiguous
    np.testing.assert_array_equal(t, TG)
    if cv2_accepts:
        _assert_cv2_accepts(list(RG), build())


@pytest.mark.parametrize("dtype", [np.float16, np.float32, np.int32, np.int64, np.uint8, bool])
def test_translation_dtypes(dtype):
    raw = (np.arange(3 * N).reshape(N, 3) % 2).astype(dtype)
    for value in (raw, list(raw)):
        t = as_translation_batch(value, "t")
        assert t.dtype == np.float64
        np.testing.assert_array_equal(t, raw.astype(np.float64))


def test_translation_is_a_copy():
    src = TG.copy()
    t = as_translation_batch(src, "t")
    t[:] = 0
    np.testing.assert_array_equal(src, TG)


BAD_TRANSLATIONS = {
    "homogeneous (4,)": (
        lambda: _replace(TG, 2, np.r_[TG[2], 1.0]),
        "t_target2cam[2] has shape (4,); expected a translation of shape (3,), (3, 1) or (1, 3) "
        "(a homogeneous vector? pass its first three entries)"),
    "(2,)": (lambda: _replace(TG, 1, TG[1, :2]), "t_target2cam[1] has shape (2,); expected"),
    "(3,3)": (lambda: list(RG), "t_target2cam[0] has shape (3, 3); expected a translation"),
    "stacked (n,4)": (lambda: np.c_[TG, np.ones(N)],
                      "t_target2cam has shape (7, 4); expected (n, 3), (n, 3, 1) or (n, 1, 3) translations"),
    "scalars": (lambda: [1.0] * N, "t_target2cam[0] has shape (); expected"),
    "empty": (lambda: (), "t_target2cam is empty"),
    "NaN": (lambda: _replace(TG, 5, np.array([0.0, np.nan, 1.0])),
            "t_target2cam[5] contains NaN; expected finite numbers"),
    "inf stacked": (lambda: np.stack(_replace(TG, 0, np.array([np.inf, 0.0, 0.0]))),
                    "t_target2cam[0] contains inf"),
    "1e13": (lambda: _replace(TG, 3, np.array([1e13, 0.0, 0.0])),
             "t_target2cam[3] has magnitude 1e+13, above 1e+12: no unit makes such a pose "
             "meaningful, and it would overflow the solvers' squared sums"),
    "norm overflows": (lambda: _replace(TG, 4, np.array([3e200, -4e200, 0.0])),
                       "t_target2cam[4] has magnitude 5e+200, above 1e+12"),
    "complex": (lambda: _replace(TG, 0, TG[0] + 1j), "t_target2cam[0] has complex dtype"),
}


@pytest.mark.parametrize("case", list(BAD_TRANSLATIONS))
def test_bad_translations_raise_invalid_input(case):
    build, message = BAD_TRANSLATIONS[case]
    with pytest.raises(InvalidInputError) as info:
        as_translation_batch(build(), "t_target2cam")
    assert str(info.value).startswith(message), str(info.value)


def test_translation_just_below_the_limit_is_accepted():
    t = as_translation_batch([[0.6e12, 0.8e12 * (1 - 1e-15), 0.0]], "t")
    assert t[0, 0] == 0.6e12


@pytest.mark.parametrize("value, message", [
    (None, "t_target2cam is None"),
    ("1 2 3", "t_target2cam is a str"),
    ([np.zeros(3), "abc"], "t_target2cam[1] is a str"),
])
def test_non_numeric_translations_raise_type_error(value, message):
    with pytest.raises(TypeError) as info:
        as_translation_batch(value, "t_target2cam")
    assert type(info.value) is TypeError and str(info.value).startswith(message)


# ----------------------------------------------------------------------------------
# Transforms
# ----------------------------------------------------------------------------------

GT = SC["G"]


@pytest.mark.parametrize("build", [
    lambda: list(GT), lambda: tuple(GT), lambda: GT.copy(), lambda: GT.tolist(),
    lambda: GT.astype(np.float32), lambda: list(GT.astype(np.float32)),
], ids=["list", "tuple", "stacked", "nested lists", "float32 stacked", "float32 list"])
def test_transform_forms(build):
    value = build()
    T = as_transform_batch(value, "T_gripper2base")
    assert T.shape == (N, 4, 4) and T.dtype == np.float64
    exact = np.asarray(value).dtype == np.float64
    np.testing.assert_allclose(T, GT, rtol=0, atol=0 if exact else 1e-6)
    np.testing.assert_array_equal(T[:, 3], np.broadcast_to([0.0, 0.0, 0.0, 1.0], (N, 4)))
    R = T[:, :3, :3]
    np.testing.assert_allclose(R @ R.transpose(0, 2, 1), np.broadcast_to(np.eye(3), R.shape),
                               rtol=0, atol=1e-15)


def test_transform_bottom_row_is_cleaned_and_rotation_projected():
    T = GT.copy()
    T[:, 3, :3] = 1e-12
    T[:, :3, :3] = _with_error(T[:, :3, :3], 1e-8)
    src = T.copy()
    out = as_transform_batch(T, "T")
    np.testing.assert_array_equal(T, src)
    np.testing.assert_array_equal(out[:, 3], np.broadcast_to([0.0, 0.0, 0.0, 1.0], (N, 4)))
    U, _, Vt = np.linalg.svd(src[:, :3, :3])
    np.testing.assert_allclose(out[:, :3, :3], U @ Vt, rtol=0, atol=1e-14)
    np.testing.assert_array_equal(out[:, :3, 3], src[:, :3, 3])


def _tf(i, fn):
    T = GT.copy()
    fn(T[i])
    return T


BAD_TRANSFORMS = {
    "single (4,4)": (lambda: GT[0].copy(),
                     "T_gripper2base has shape (4, 4); expected (n, 4, 4) homogeneous transforms "
                     "(one transform is passed as [T] or T[None])"),
    "(3,4) item": (lambda: _replace(GT, 2, GT[2][:3]),
                   "T_gripper2base[2] has shape (3, 4); expected a 4x4 homogeneous transform "
                   "(append the row [0, 0, 0, 1] to make it homogeneous)"),
    "stacked (n,3,4)": (lambda: GT[:, :3].copy(), "T_gripper2base has shape (7, 3, 4); expected"),
    "NaN": (lambda: _tf(4, lambda T: T.__setitem__((0, 3), np.nan)), "T_gripper2base[4] contains NaN"),
    "bottom row": (lambda: _tf(3, lambda T: T.__setitem__((3, 2), 0.5)),
                   "T_gripper2base[3] has bottom row [0, 0, 0.5, 1]; expected [0, 0, 0, 1] "
                   "(to within 1e-09)"),
    "scaled rotation": (lambda: _tf(6, lambda T: T.__setitem__((slice(0, 3), slice(0, 3)), 1.01 * T[:3, :3])),
                        "T_gripper2base[6] rotation block is not a rotation: |R R^T - I| = 0.02 "
                        "(expected < 0.005)"),
    "reflection": (lambda: _tf(1, lambda T: T.__setitem__((slice(0, 3), slice(0, 3)), -T[:3, :3])),
                   "T_gripper2base[1] rotation block is a reflection, not a rotation: det(R) = -1"),
    "translation": (lambda: _tf(5, lambda T: T.__setitem__((2, 3), -2e12)),
                    "T_gripper2base[5] translation has magnitude 2e+12, above 1e+12: no unit"),
    "empty": (lambda: [], "T_gripper2base is empty"),
}


@pytest.mark.parametrize("case", list(BAD_TRANSFORMS))
def test_bad_transforms_raise_invalid_input(case):
    build, message = BAD_TRANSFORMS[case]
    with pytest.raises(InvalidInputError) as info:
        as_transform_batch(build(), "T_gripper2base")
    assert str(info.value).startswith(message), str(info.value)


def test_non_numeric_transforms_raise_type_error():
    with pytest.raises(TypeError, match=r"^T_gripper2base\[1\] is None"):
        as_transform_batch([GT[0], None], "T_gripper2base")


# ----------------------------------------------------------------------------------
# Pose counts and pairs
# ----------------------------------------------------------------------------------

def test_check_pose_count():
    assert check_pose_count({"R_gripper2base": 5, "t_gripper2base": 5}) == 5
    assert check_pose_count({"A": 2}, minimum=2) == 2
    with pytest.raises(InvalidInputError) as info:
        check_pose_count({"R_gripper2base": 10, "t_gripper2base": 9,
                          "R_target2cam": 10, "t_target2cam": 10})
    assert str(info.value) == (
        "R_gripper2base, t_gripper2base, R_target2cam and t_target2cam must have the same number "
        "of poses; got R_gripper2base: 10, t_gripper2base: 9, R_target2cam: 10, t_target2cam: 10")
    with pytest.raises(InvalidInputError) as info:
        check_pose_count({"R_gripper2base": 2, "t_gripper2base": 2})
    assert str(info.value) == "At least 3 poses are needed; got 2"
    with pytest.raises(InvalidInputError, match="At least 4 poses are needed; got 3"):
        check_pose_count({"A": 3}, minimum=4)


@pytest.mark.parametrize("n", [2, 3, 6])
def test_pairs_all_follow_cv2_order(n):
    expected = [(i, j) for i in range(n) for j in range(i + 1, n)]  # cv2's nested loops
    P = as_pairs("all", n)
    assert P.dtype == np.intp and P.shape == (n * (n - 1) // 2, 2)
    assert [tuple(p) for p in P.tolist()] == expected
    C = as_pairs("consecutive", n)
    assert C.tolist() == [[i, i + 1] for i in range(n - 1)]


@pytest.mark.parametrize("pairs", [
    [[0, 2], [3, 1], [0, 2]], np.array([[4, 0]], dtype=np.uint8), ((1, 2),), np.array([[0.0, 3.0]]),
])
def test_explicit_pairs_are_kept(pairs):
    P = as_pairs(pairs, 5)
    assert P.dtype == np.intp
    np.testing.assert_array_equal(P, np.asarray(pairs).astype(np.intp))


@pytest.mark.parametrize("pairs, message", [
    ([[0, 1], [2, 2]], "pairs[1] = (2, 2) pairs a pose with itself; expected i != j"),
    ([[0, 1], [1, 5]], "pairs[1] = (1, 5) is out of range; expected indices in 0..4"),
    ([[-1, 1]], "pairs[0] = (-1, 1) is out of range; expected indices in 0..4"),
    (np.array([[1, 2**63 + 5]], dtype=np.uint64), "pairs[0] = (1, 9223372036854775813) is out of range"),
    ([[0, 1], [1.5, 2]], "pairs[1] = (1.5, 2) is not a pair of integers"),
    ([[0, np.nan]], "pairs[0] = (0, nan) is not a pair of integers"),
    ([[0, 1e30]], "pairs[0] = (0, 1e+30) is out of range"),
    ([0, 1], "pairs has shape (2,); expected (m, 2) pose indices (i, j) (one pair is passed as [[i, j]])"),
    ([[0, 1, 2]], "pairs has shape (1, 3); expected (m, 2)"),
    (np.zeros((0, 2), dtype=int), "pairs is empty"),
    (np.array([[True, False]]), "pairs has dtype bool"),
    ("every", 'pairs must be "all", "consecutive" or an (m, 2) array of pose indices; got \'every\''),
])
def test_bad_pairs(pairs, message):
    with pytest.raises(InvalidInputError) as info:
        as_pairs(pairs, 5)
    assert str(info.value).startswith(message), str(info.value)


def test_pairs_of_too_few_poses_and_non_numbers():
    for kind in ("all", "consecutive"):
        with pytest.raises(InvalidInputError, match="gives no pairs; at least 2 poses are needed"):
            as_pairs(kind, 1)
    with pytest.raises(TypeError, match="^pairs is None"):
        as_pairs(None, 5)
    with pytest.raises(TypeError, match="^pairs has dtype <U1"):
        as_pairs(np.array([["a", "b"]]), 5)
