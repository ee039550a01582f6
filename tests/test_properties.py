"""Property tests of the contract "Errors, never silent garbage".

Whatever is passed to ``axxb_cv.calibrateHandEye``, ``axxb_cv.calibrate_hand_eye`` or
``axxb_cv.solve_axxb``, the outcome is one of:

* a valid answer: finite, float64, of the documented shapes, with a proper rotation
  (``|R R^T - I| < 1e-9`` and ``|det R - 1| < 1e-9``);
* an ``axxb_cv.HandEyeError`` (``InvalidInputError`` or ``DegenerateMotionError``);
* a ``TypeError``, only when a non-numeric object (a string, None, a dict, ...) was passed.

Never another exception, never a warning other than a ``HandEyeWarning`` (every library call
runs under ``warnings.simplefilter("error")``, so a RuntimeWarning or any other warning is an
exception the contract forbids), never NaN.  A ``HandEyeWarning`` is what the library says about
an answer it returns (the data's diagnostics, Tsai near its singular point): recorded, allowed.
(Not pytest's module-wide ``error`` filter: it would also turn the deprecation warnings of
hypothesis' own pytest plugin into failures.)  The one documented exception is the
``HandEyeWarning`` of rotations projected beyond the rounding of a printed file
(``|R R^T - I|`` between 2e-4 and 5e-3): recorded, not raised, and required exactly where the
corruption decides it, forbidden where the input is exact or rounded only as 4 digits are.

The inputs start from valid seeded scenes, to which hypothesis applies drawn corruptions
(which argument, which pose, which corruption); where the corruption alone decides the
outcome (a NaN, a reflection, a scaled matrix, a wrong length, ...) the test also asserts
which error is raised and that its message names the argument and the pose.  Fully random
arrays of random shapes and dtypes, and random numbers in valid shapes (which reach the
solvers with inconsistent data), complete the picture; valid random scenes must give valid
answers or ``DegenerateMotionError``.

Every test runs with ``derandomize=True``, no example database and no "explain" phase, so CI
is deterministic and no examples or patches are written under ``.hypothesis/``.
"""
from __future__ import annotations

import re
import warnings
from dataclasses import dataclass, field

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, assume, given, reject, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from scipy.spatial.transform import Rotation

import axxb_cv
from axxb_cv import DegenerateMotionError, HandEyeError, HandEyeWarning, InvalidInputError
from axxb_cv.solvers import available_methods
from axxb_cv.synthetic import opencv_scene, random_scene

METHODS = ("tsai", "park", "horaud", "andreff", "daniilidis")
CV2_ARGS = ("R_gripper2base", "t_gripper2base", "R_target2cam", "t_target2cam")
N = 8  # poses of the base scenes: enough for every method, small enough to be fast

# Orthonormality the answer must have.  The library documents 1e-12; 1e-9 is the contract of
# the specification and leaves room for the rounding of det() and R R^T themselves (about 1e-15).
ORTHO_TOL = 1e-9
# The library's orthonormality thresholds for float64 input (documented in
# axxb_cv._validation.as_rotation_batch): errors up to QUIET_TOL (the rounding of 4 significant
# digits) are projected quietly, up to REFUSE_TOL with a HandEyeWarning, larger ones refused.
# Perturbations are classified against them.
QUIET_TOL = 2e-4
REFUSE_TOL = 5e-3
# Largest accepted translation norm (axxb_cv._validation.MAX_TRANSLATION).
MAX_TRANSLATION = 1e12


def _settings(n):
    return settings(
        max_examples=n,
        deadline=None,
        derandomize=True,
        database=None,
        # No "explain" phase: it writes patch files under .hypothesis/ on failures.
        phases=[Phase.explicit, Phase.reuse, Phase.generate, Phase.shrink],
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                               HealthCheck.filter_too_much],
    )


# ------------------------------------------------------------------------------ base data
SCENES = (
    opencv_scene(N, random_state=11),
    opencv_scene(N, setup="eye_to_hand", noise=True, random_state=12),
    random_scene(N, rotation_noise=2e-3, translation_noise=2e-3, random_state=13),
    random_scene(N, setup="eye_to_hand", scale=1000.0, random_state=14),
)


def _scene_motions(scene):
    """Relative motions (A_k, B_k) of consecutive stations, in cv2's convention.

    ``H`` is what cv2 is given (gripper2base, or base2gripper for eye-to-hand), so that
    ``A X = X B`` holds with ``X = scene.X_true`` in both setups.
    """
    H = np.tile(np.eye(4), (scene.n_poses, 1, 1))
    H[:, :3, :3] = scene.R_gripper2base
    H[:, :3, 3] = scene.t_gripper2base
    C = scene.T_target2cam
    i = np.arange(scene.n_poses - 1)
    j = i + 1
    A = np.linalg.inv(H[j]) @ H[i]
    B = C[j] @ np.linalg.inv(C[i])
    return A, B


MOTIONS = tuple(_scene_motions(s) for s in SCENES)


def _rotvec(R):
    return Rotation.from_matrix(R).as_rotvec()


R_FORMS = {
    "matrix": lambda R: np.array(R),
    "rvec3": lambda R: _rotvec(R),
    "rvec31": lambda R: _rotvec(R).reshape(3, 1),
    "rvec13": lambda R: _rotvec(R).reshape(1, 3),
}
T_FORMS = {
    "3": lambda t: np.array(t),
    "31": lambda t: np.array(t).reshape(3, 1),
    # (1, 3) translations: cv2 misreads them, we read them right (see test_input_forms).
    "13": lambda t: np.array(t).reshape(1, 3),
}

# Item shapes that are not a rotation (matrix or vector, with OpenCV's channel variants).
BAD_ROTATION_SHAPES = [(), (0,), (1,), (2,), (4,), (6,), (9,), (1, 1), (2, 2), (4, 4), (3, 4),
                       (4, 3), (2, 3), (3, 2), (1, 9), (3, 0), (3, 3, 3), (1, 3, 3)]
# Item shapes that are not a translation ((3, 3) among them, although cv2 reads such arrays
# as if they were 3-vectors).
BAD_TRANSLATION_SHAPES = [(), (0,), (1,), (2,), (4,), (6,), (9,), (1, 1), (3, 3), (4, 4),
                          (2, 3), (3, 2), (1, 4), (4, 1), (3, 3, 1), (3, 0)]
BAD_TRANSFORM_SHAPES = [(), (0,), (4,), (16,), (3, 3), (3, 4), (4, 3), (5, 5), (4, 4, 1),
                        (4, 4, 4), (1, 4, 4), (2, 4, 4)]
NON_NUMERIC = [None, "abc", b"xyz", {"k": 1.0}, {1.0, 2.0}, object(), ["a", "b", "c"]]

# ------------------------------------------------------------------------------ outcomes


@dataclass
class Expect:
    """What a case may do.

    kind: ``"answer"`` (a valid answer is required), ``"either"`` (valid answer or
    HandEyeError), ``"invalid"`` (InvalidInputError required), ``"degenerate"``
    (DegenerateMotionError required), ``"error"`` (either HandEyeError required),
    ``"solvable"`` (valid answer or DegenerateMotionError: the input is well-formed),
    ``"type"`` (TypeError required).
    ``contains``: substrings the error message must hold.
    """

    kind: str
    contains: tuple = ()
    may_type_error: bool = False  # a non-numeric object is involved (compound cases)
    note: str = ""
    # The projection warning (rotations beyond rounding): "never", "may" or "must"; when it
    # must come, the argument it has to name.
    warn: str = "never"
    warn_name: str = ""


# The projection warnings of the latest _call, judged by the next _judge.
_PROJECTION_WARNINGS: list = []
# Start of the projection warning (axxb_cv._validation._check_rotations): "R_target2cam:
# projected 2 of 8 rotation matrices onto the nearest rotation; ...".
_PROJECTION_MESSAGE = r"[\w.\[\]]+: projected \d+ of \d+ rotation (matri|block)"


def _call(fn, *args, **kwargs):
    """Run fn with every warning turned into an error; return (result, exception).

    HandEyeWarnings are recorded instead, so that the answer they come with is checked too;
    the projection warnings among them go to ``_PROJECTION_WARNINGS``, for :func:`_judge`.
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("error")
        warnings.filterwarnings("always", category=HandEyeWarning)
        try:
            out = fn(*args, **kwargs), None
        except Exception as exc:  # noqa: BLE001 -- classified by _judge
            out = None, exc
    _PROJECTION_WARNINGS[:] = [str(w.message) for w in caught
                               if re.match(_PROJECTION_MESSAGE, str(w.message))]
    return out


def _assert_proper_rotation(R):
    assert isinstance(R, np.ndarray) and R.dtype == np.float64 and R.shape == (3, 3), (type(R), getattr(R, "shape", None))
    assert np.all(np.isfinite(R)), R
    assert np.abs(R @ R.T - np.eye(3)).max() < ORTHO_TOL, R
    assert abs(np.linalg.det(R) - 1.0) < ORTHO_TOL, np.linalg.det(R)


def _valid_rt(out):
    R, t = out
    _assert_proper_rotation(R)
    assert isinstance(t, np.ndarray) and t.dtype == np.float64 and t.shape == (3, 1), (type(t), getattr(t, "shape", None))
    assert np.all(np.isfinite(t)), t


def _valid_X(X):
    assert isinstance(X, np.ndarray) and X.dtype == np.float64 and X.shape == (4, 4)
    assert np.all(np.isfinite(X)), X
    _assert_proper_rotation(np.ascontiguousarray(X[:3, :3]))
    np.testing.assert_array_equal(X[3], [0.0, 0.0, 0.0, 1.0])


def _valid_result(res):
    assert isinstance(res, axxb_cv.HandEyeResult)
    _valid_X(res.X)
    # The residuals are part of the answer: finite too, and (computed lazily, outside _call)
    # computed without a warning.
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert np.isfinite(res.rms_rotation_deg) and np.isfinite(res.rms_translation)
        assert np.all(np.isfinite(res.rotation_residuals_deg))
        assert np.all(np.isfinite(res.translation_residuals))
    assert all(isinstance(d, str) for d in res.diagnostics)


def _judge(expect: Expect, out, exc, validate, what=""):
    """Assert that the outcome (out, exc) is allowed by `expect`, and the latest _call's warnings."""
    ctx = f"{what} expected {expect.kind} {expect.note}"
    warned = list(_PROJECTION_WARNINGS)
    if expect.warn == "never":
        assert not warned, f"{ctx}: warned {warned}"
    elif expect.warn == "must" and exc is None:
        assert any(w.startswith(f"{expect.warn_name}: projected ") for w in warned), \
            f"{ctx}: no projection warning naming {expect.warn_name!r}: {warned}"
    if exc is None:
        assert expect.kind in ("answer", "either", "solvable"), f"{ctx}: got an answer"
        validate(out)
        return
    msg = f"{type(exc).__name__}: {exc}"
    if isinstance(exc, TypeError) and not isinstance(exc, HandEyeError):
        assert expect.kind == "type" or expect.may_type_error, f"{ctx}: got {msg}"
    else:
        # Never another exception (a warning turned into an error lands here too).
        assert isinstance(exc, HandEyeError), f"{ctx}: got {msg}"
        if expect.kind == "invalid":
            assert isinstance(exc, InvalidInputError), f"{ctx}: got {msg}"
        elif expect.kind == "degenerate" or expect.kind == "solvable":
            assert isinstance(exc, DegenerateMotionError), f"{ctx}: got {msg}"
        elif expect.kind == "answer":
            raise AssertionError(f"{ctx}: got {msg}")
        # "error" and "either": any HandEyeError.
        elif expect.kind == "type":
            raise AssertionError(f"{ctx}: got {msg}")
    for s in expect.contains:
        assert s in str(exc), f"{ctx}: message {str(exc)!r} lacks {s!r}"


# ------------------------------------------------------------------------------ cv2 façade


@dataclass
class Cv2Case:
    items: dict  # argument name -> list of per-pose arrays (or a replacement object)
    containers: dict  # argument name -> "list" | "tuple" | "array"
    rforms: dict  # rotation argument name -> key of R_FORMS
    method: object
    replaced: dict = field(default_factory=dict)  # argument name -> object passed as is

    def args(self):
        out = []
        for name in CV2_ARGS:
            if name in self.replaced:
                out.append(self.replaced[name])
            else:
                out.append(_present(self.items[name], self.containers[name]))
        return out


def _present(items, container):
    """Items as a list, a tuple, or (when they share shape and dtype) a stacked array."""
    if container == "tuple":
        return tuple(items)
    if container == "array":
        if items and all(isinstance(x, np.ndarray) for x in items) \
                and len({(x.shape, x.dtype) for x in items}) == 1:
            return np.stack(items)
    return list(items)


def _draw_cv2_base(data):
    k = data.draw(st.integers(0, len(SCENES) - 1), label="scene")
    scene = SCENES[k]
    # Matrices half of the time (the matrix-only corruptions need them), else a vector form.
    rforms = {name: data.draw(st.one_of(st.just("matrix"), st.sampled_from(["rvec3", "rvec31", "rvec13"])),
                              label=f"form {name}")
              for name in CV2_ARGS[0::2]}
    tforms = {name: data.draw(st.sampled_from(sorted(T_FORMS)), label=f"form {name}")
              for name in CV2_ARGS[1::2]}
    containers = {name: data.draw(st.sampled_from(["list", "tuple", "array"]), label=f"container {name}")
                  for name in CV2_ARGS}
    raw = dict(zip(CV2_ARGS, scene.cv2_args()))
    items = {}
    for name in CV2_ARGS:
        conv = R_FORMS[rforms[name]] if name.startswith("R") else T_FORMS[tforms[name]]
        items[name] = [conv(x) for x in raw[name]]
    method = data.draw(st.sampled_from(METHODS), label="method")
    return Cv2Case(items, containers, rforms, method)


def _is_rotation(name):
    return name.startswith("R")


def _pose(data, n, label="pose"):
    """A pose index of a list of n (compound corruptions may have emptied it)."""
    assume(n > 0)
    return data.draw(st.integers(0, n - 1), label=label)


def _draw_arg_pose(data, case):
    name = data.draw(st.sampled_from(CV2_ARGS), label="argument")
    i = _pose(data, len(case.items[name]))
    return name, i


def _c_nonfinite(data, case):
    name, i = _draw_arg_pose(data, case)
    item = np.array(case.items[name][i], dtype=np.float64)
    k = data.draw(st.integers(0, item.size - 1), label="entry")
    value = data.draw(st.sampled_from([np.nan, np.inf, -np.inf]), label="value")
    item.flat[k] = value
    case.items[name][i] = item
    word = "NaN" if np.isnan(value) else "inf"
    return Expect("invalid", (f"{name}[{i}]", word, "finite"))


def _c_huge(data, case):
    name, i = _draw_arg_pose(data, case)
    item = np.array(case.items[name][i], dtype=np.float64)
    k = data.draw(st.integers(0, item.size - 1), label="entry")
    exponent = data.draw(st.floats(6.0, 300.0), label="exponent")
    sign = data.draw(st.sampled_from([1.0, -1.0]), label="sign")
    item.flat[k] = sign * 10.0 ** exponent
    case.items[name][i] = item
    if _is_rotation(name) and case.rforms[name] == "matrix":
        # An entry >= 1e6 makes |R R^T - I| >= 1e12 - 1: never a rotation.
        return Expect("invalid", (f"{name}[{i}]", "is not a rotation", "|R R^T - I|"))
    norm = float(np.linalg.norm(item.astype(np.longdouble)))
    if _is_rotation(name):
        if norm > 1e155:  # its squared norm overflows: documented as "too large"
            return Expect("invalid", (f"{name}[{i}]", "too large"))
        return Expect("either", note="huge rotation vector (a valid, if silly, angle)")
    if norm > MAX_TRANSLATION * (1 + 1e-9):
        return Expect("invalid", (f"{name}[{i}]", "magnitude"))
    return Expect("either", note="large translation below the limit")


def _draw_rotation_pose(data, case):
    name = data.draw(st.sampled_from(CV2_ARGS[0::2]), label="rotation argument")
    i = _pose(data, len(case.items[name]))
    return name, i


def _c_scaled(data, case):
    name, i = _draw_rotation_pose(data, case)
    factor = data.draw(st.one_of(st.floats(1.001, 10.0), st.floats(0.1, 0.999)), label="factor")
    everyone = data.draw(st.booleans(), label="all poses")
    poses = range(len(case.items[name])) if everyone else [i]
    for p in poses:
        case.items[name][p] = case.items[name][p] * factor
    if case.rforms[name] != "matrix":
        return Expect("either", note="a scaled rotation vector is another rotation")
    first = 0 if everyone else i
    # |R R^T - I| = |factor^2 - 1| >= 0.002: refused, or (below 5e-3) projected with a warning
    return _by_error(abs(factor * factor - 1.0), name, first)


def _orthonormality_error(R):
    return float(np.abs(R @ R.T - np.eye(3)).max())


def _by_error(err, name, i, suffix=""):
    """The outcome required for a rotation matrix of orthonormality error `err` at name[i]."""
    # Near a threshold the library's rounding and ours may disagree by ~1e-16: 1 % margins.
    label = f"{name}[{i}]{suffix}"
    if err > 1.01 * REFUSE_TOL:
        return Expect("invalid", (label, "is not a rotation", "|R R^T - I|"), note=f"err {err:.3g}")
    if 1.01 * QUIET_TOL < err < 0.99 * REFUSE_TOL:
        # Projected, with the warning naming the argument; a rotation moved by < 5e-3 rad
        # still leaves a well-posed scene.
        return Expect("answer", warn="must", warn_name=name, note=f"err {err:.3g} is projected, warned")
    if err < 0.99 * QUIET_TOL:
        return Expect("answer", note=f"err {err:.3g} is projected quietly")
    return Expect("either", warn="may", note=f"err {err:.3g} at a threshold")


def _c_perturbed(data, case):
    name, i = _draw_rotation_pose(data, case)
    seed = data.draw(st.integers(0, 2**32 - 1), label="seed")
    eps = 10.0 ** data.draw(st.floats(-15.0, 0.0), label="log10 eps")
    item = np.array(case.items[name][i], dtype=np.float64)
    item = item + eps * np.random.default_rng(seed).standard_normal(item.shape)
    case.items[name][i] = item
    if case.rforms[name] != "matrix":
        return Expect("either", note="a perturbed rotation vector is another rotation")
    return _by_error(_orthonormality_error(item), name, i)


REFLECTIONS = {
    "negate": lambda R: -R,
    "row": lambda R: R * np.array([[1.0], [-1.0], [1.0]]),
    "column": lambda R: R * np.array([[1.0, 1.0, -1.0]]),
    "swap rows": lambda R: R[[1, 0, 2]],
    "mirror": lambda R: R @ np.diag([1.0, 1.0, -1.0]),
}


def _c_reflection(data, case):
    name, i = _draw_rotation_pose(data, case)
    how = data.draw(st.sampled_from(sorted(REFLECTIONS)), label="reflection")
    item = case.items[name][i]
    if case.rforms[name] != "matrix":
        case.items[name][i] = -item
        return Expect("either", note="a negated rotation vector is the inverse rotation")
    case.items[name][i] = REFLECTIONS[how](np.array(item))
    return Expect("invalid", (f"{name}[{i}]", "reflection", "det(R) = -1"))


def _c_bad_item_shape(data, case):
    name, i = _draw_arg_pose(data, case)
    shapes = BAD_ROTATION_SHAPES if _is_rotation(name) else BAD_TRANSLATION_SHAPES
    shape = data.draw(st.sampled_from(shapes), label="shape")
    seed = data.draw(st.integers(0, 2**32 - 1), label="seed")
    case.items[name][i] = np.random.default_rng(seed).standard_normal(shape)
    if case.containers[name] == "array":
        case.containers[name] = "list"  # a stack cannot hold an item of another shape
    return Expect("invalid", (f"{name}[{i}]", "has shape", str(shape)))


def _c_bad_stack_shape(data, case):
    name = data.draw(st.sampled_from(CV2_ARGS), label="argument")
    shapes = BAD_ROTATION_SHAPES if _is_rotation(name) else BAD_TRANSLATION_SHAPES
    shape = data.draw(st.sampled_from(shapes), label="shape")
    seed = data.draw(st.integers(0, 2**32 - 1), label="seed")
    n = len(case.items[name])
    stack = np.random.default_rng(seed).standard_normal((n,) + shape)
    case.replaced[name] = stack
    return Expect("invalid", (name, "has shape", str(stack.shape)))


def _c_single_matrix(data, case):
    # A (3, 3) array is, as in cv2, three rotation vectors (or translations): 3 != N poses.
    name = data.draw(st.sampled_from(CV2_ARGS), label="argument")
    case.replaced[name] = np.array(SCENES[0].R_target2cam[0])
    return Expect("invalid", ("same number of poses", f"{name}: 3"))


DTYPES = ["int64", "int32", "uint8", "bool", "float16", "float32", "float64", "longdouble",
          "complex128", "object", "str"]


def _astype(item, dtype):
    # Quietly: after an earlier corruption the item may hold NaN, which int casts warn about.
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return np.asarray(item).astype(dtype)


def _c_dtype(data, case):
    name = data.draw(st.sampled_from(CV2_ARGS), label="argument")
    dtype = data.draw(st.sampled_from(DTYPES), label="dtype")
    whole = data.draw(st.booleans(), label="whole argument")
    n = len(case.items[name])
    i = _pose(data, n)
    poses = range(n) if whole else [i]
    for p in poses:
        case.items[name][p] = _astype(case.items[name][p], dtype)
    label = name if whole else f"{name}[{i}]"
    if dtype == "complex128":
        return Expect("invalid", (name, "complex"))
    if dtype == "str":
        return Expect("type", (name,))
    if dtype in ("float32", "float64", "longdouble", "object"):
        # The same numbers (float32 rounded to 6e-8: far below 4-digit rounding, quiet).
        return Expect("answer", note=f"{label} as {dtype}")
    # Integers and bools truncate rotation matrices (not rotations any more) and
    # translations (another scene); float16 rounds to 1e-3 (quiet as float16; a float16 item
    # stacked with float64 ones is judged as float64 and may be warned about).
    return Expect("either", warn="may", note=f"{label} as {dtype}")


def _c_non_numeric(data, case):
    name = data.draw(st.sampled_from(CV2_ARGS), label="argument")
    obj = data.draw(st.sampled_from(NON_NUMERIC), label="object")
    whole = data.draw(st.booleans(), label="whole argument")
    if whole:
        case.replaced[name] = obj
        return Expect("type", (name,))
    i = _pose(data, len(case.items[name]))
    case.items[name][i] = obj
    return Expect("type", (f"{name}[{i}]",))


def _c_scalar(data, case):
    name = data.draw(st.sampled_from(CV2_ARGS), label="argument")
    value = data.draw(st.one_of(st.floats(-1e3, 1e3), st.integers(-5, 5),
                                st.just(np.float64(1.0)), st.just(np.array(2.5))), label="scalar")
    case.replaced[name] = value
    return Expect("invalid", (name, "scalar"))


def _c_truncated(data, case):
    name = data.draw(st.sampled_from(CV2_ARGS), label="argument")
    n = len(case.items[name])
    assume(n >= 2)
    keep = data.draw(st.lists(st.booleans(), min_size=n, max_size=n).filter(
        lambda m: 0 < sum(m) < n), label="kept poses")
    longer = data.draw(st.booleans(), label="longer instead")
    if longer:  # one argument with extra poses
        extra = data.draw(st.integers(1, 3), label="extra")
        case.items[name] = case.items[name] + case.items[name][:extra]
        m = n + extra
    else:
        case.items[name] = [x for x, k in zip(case.items[name], keep) if k]
        m = sum(keep)
    others = [f"{o}: {n}" for o in CV2_ARGS if o != name]
    return Expect("invalid", ("same number of poses", f"{name}: {m}", *others))


def _c_few(data, case):
    m = data.draw(st.integers(0, 2), label="poses")
    for name in CV2_ARGS:
        case.items[name] = case.items[name][:m]
    if m == 0:
        return Expect("invalid", ("R_gripper2base", "empty"))
    return Expect("invalid", ("At least 3", f"got {m}"))


def _method_name(m):
    """Our reading of a method value: the registered name it denotes, "bool", or None.

    Ints are looked up in ``axxb_cv.METHOD_NAMES`` (cv2's codes and ours), strings are
    case-insensitive and may carry the ``CALIB_HAND_EYE_`` prefix.
    """
    if isinstance(m, bool):
        return "bool"
    if isinstance(m, (int, np.integer)):
        return axxb_cv.METHOD_NAMES.get(int(m))
    if isinstance(m, str):
        s = m.strip().lower()
        if s.startswith("calib_hand_eye_"):
            s = s[len("calib_hand_eye_"):]
        return s if s in axxb_cv.METHOD_NAMES.values() else None
    return None


def _method_expectation(m):
    name = _method_name(m)
    if name == "bool" or isinstance(m, np.ndarray):
        return Expect("either", note="bools and 0-d integer arrays are ints")
    if name in METHODS:
        return Expect("answer", note=f"method {m!r}")
    if name is not None and name in available_methods():
        # One of the review's other methods, installed while these tests were written
        # (each has its own tests; here only the contract).
        return Expect("either", note=f"method {m!r}")
    return Expect("invalid", ("not a known hand-eye method", *[repr(x) for x in METHODS]))


METHOD_VALUES = st.one_of(
    st.integers(-(2**40), 2**40),
    st.integers(-3, 120),  # cv2's codes (0..4) and ours (100..109)
    st.sampled_from(list(METHODS) + [m.upper() for m in METHODS]
                    + ["CALIB_HAND_EYE_PARK", " tsai ", "kronecker", "batch", "", "parks"]),
    st.text(max_size=12),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([None, np.int64(2), np.uint8(4), np.float64(1.0), 1.0, [1], (0,), b"park",
                     True, False, np.array(1), object()]),
)


def _c_method(data, case):
    m = data.draw(METHOD_VALUES, label="method")
    case.method = m
    return _method_expectation(m)


def _c_constant_rotations(data, case):
    # Every gripper pose with the same rotation: the gripper motions are pure translations.
    name = "R_gripper2base"
    case.items[name] = [case.items[name][0]] * len(case.items[name])
    return Expect("degenerate", ("pure translations",))


def _c_constant_poses(data, case):
    for name in CV2_ARGS:
        case.items[name] = [case.items[name][0]] * len(case.items[name])
    return Expect("degenerate", ("pure translations",))


def _c_zeros(data, case):
    name = data.draw(st.sampled_from(CV2_ARGS), label="argument")
    case.items[name] = [np.zeros_like(x) for x in case.items[name]]
    if _is_rotation(name):
        if case.rforms[name] == "matrix":
            return Expect("invalid", (f"{name}[0]", "|R R^T - I| = 1"))
        return Expect("degenerate", ("pure translations",))  # identity rotations
    return Expect("solvable", note="zero translations are numbers")


def _c_swapped(data, case):
    # Valid arrays in the wrong places (a common user mistake): an answer or an error.
    a, b = data.draw(st.sampled_from([("R_gripper2base", "R_target2cam"),
                                      ("t_gripper2base", "t_target2cam"),
                                      ("R_gripper2base", "t_gripper2base"),
                                      ("R_target2cam", "t_target2cam")]), label="swap")
    case.items[a], case.items[b] = case.items[b], case.items[a]
    case.rforms[a], case.rforms[b] = case.rforms.get(b), case.rforms.get(a)
    return Expect("either")


CV2_CORRUPTIONS = {
    "nonfinite": _c_nonfinite,
    "huge": _c_huge,
    "scaled": _c_scaled,
    "perturbed": _c_perturbed,
    "reflection": _c_reflection,
    "bad item shape": _c_bad_item_shape,
    "bad stack shape": _c_bad_stack_shape,
    "single matrix": _c_single_matrix,
    "dtype": _c_dtype,
    "non numeric": _c_non_numeric,
    "scalar": _c_scalar,
    "truncated": _c_truncated,
    "fewer than 3": _c_few,
    "method": _c_method,
    "constant rotations": _c_constant_rotations,
    "constant poses": _c_constant_poses,
    "zeros": _c_zeros,
    "swapped": _c_swapped,
}


def test_base_scenes_are_solvable_by_every_method():
    # The corruptions, not the base data, decide the outcomes asserted below.
    for scene, (A, B) in zip(SCENES, MOTIONS):
        for method in METHODS:
            out, exc = _call(axxb_cv.calibrateHandEye, *scene.cv2_args(), method=method)
            assert exc is None, exc
            _valid_rt(out)
            # Noise-free scenes are recovered exactly (1e-8: OpenCV's own test tolerance).
            if scene is SCENES[0]:
                assert np.abs(out[0] - scene.R_true).max() < 1e-8
            res, exc = _call(axxb_cv.calibrate_hand_eye, scene.T_gripper2base, scene.T_target2cam,
                             method=method, setup=scene.setup)
            assert exc is None, exc
            _valid_result(res)
            X, exc = _call(axxb_cv.solve_axxb, A, B, method=method)
            assert exc is None, exc
            _valid_X(X)


@pytest.mark.slow
@pytest.mark.parametrize("kind", sorted(CV2_CORRUPTIONS))
@_settings(60)
@given(data=st.data())
def test_one_corruption_gives_an_answer_or_the_right_error(kind, data):
    case = _draw_cv2_base(data)
    expect = CV2_CORRUPTIONS[kind](data, case)
    out, exc = _call(axxb_cv.calibrateHandEye, *case.args(), method=case.method)
    _judge(expect, out, exc, _valid_rt, what=kind)


def _apply(corruption, data, case):
    """Apply one of several corruptions; an earlier one may have left items that a later one
    cannot work on (a string where it expects numbers, an item of another shape, an integer
    array that cannot hold inf): such combinations are skipped, since the single-corruption
    tests cover each alone."""
    try:
        return corruption(data, case)
    except (TypeError, ValueError, IndexError, AttributeError, OverflowError):
        reject()


@_settings(150)
@given(data=st.data(), kinds=st.lists(st.sampled_from(sorted(CV2_CORRUPTIONS)), min_size=2, max_size=4))
def test_several_corruptions_give_an_answer_or_an_error(data, kinds):
    case = _draw_cv2_base(data)
    non_numeric = False
    for kind in kinds:
        non_numeric |= _apply(CV2_CORRUPTIONS[kind], data, case).kind == "type"
    out, exc = _call(axxb_cv.calibrateHandEye, *case.args(), method=case.method)
    _judge(Expect("either", may_type_error=non_numeric, warn="may"), out, exc, _valid_rt,
           what="+".join(kinds))


# ------------------------------------------------------------------------------ transforms
# calibrate_hand_eye takes (n, 4, 4) gripper2base and target2cam; solve_axxb (n, 4, 4) motions.


@dataclass
class TCase:
    entry: str  # "calibrate_hand_eye" or "solve_axxb"
    names: tuple
    items: dict
    containers: dict
    method: object
    setup: str = "eye_in_hand"
    options: dict = field(default_factory=dict)
    replaced: dict = field(default_factory=dict)

    @property
    def minimum(self):
        return 3 if self.entry == "calibrate_hand_eye" else 2

    def run(self):
        args = [self.replaced[n] if n in self.replaced else _present(self.items[n], self.containers[n])
                for n in self.names]
        if self.entry == "calibrate_hand_eye":
            return _call(axxb_cv.calibrate_hand_eye, *args, method=self.method, setup=self.setup,
                         **self.options)
        return _call(axxb_cv.solve_axxb, *args, method=self.method, **self.options)

    def validate(self, out):
        if self.entry == "calibrate_hand_eye":
            _valid_result(out)
        else:
            _valid_X(out)


def _draw_t_base(data, entry):
    k = data.draw(st.integers(0, len(SCENES) - 1), label="scene")
    scene = SCENES[k]
    if entry == "calibrate_hand_eye":
        names = ("T_gripper2base", "T_target2cam")
        raw = (scene.T_gripper2base, scene.T_target2cam)
    else:
        names = ("A", "B")
        raw = MOTIONS[k]
    items = {n: [np.array(T) for T in r] for n, r in zip(names, raw)}
    containers = {n: data.draw(st.sampled_from(["list", "tuple", "array"]), label=f"container {n}")
                  for n in names}
    method = data.draw(st.sampled_from(METHODS), label="method")
    return TCase(entry, names, items, containers, method, setup=scene.setup)


def _t_arg_pose(data, case):
    name = data.draw(st.sampled_from(case.names), label="argument")
    i = _pose(data, len(case.items[name]))
    return name, i


def _t_nonfinite(data, case):
    name, i = _t_arg_pose(data, case)
    r, c = data.draw(st.integers(0, 3), label="row"), data.draw(st.integers(0, 3), label="col")
    value = data.draw(st.sampled_from([np.nan, np.inf, -np.inf]), label="value")
    case.items[name][i] = case.items[name][i].copy()
    case.items[name][i][r, c] = value
    return Expect("invalid", (f"{name}[{i}]", "NaN" if np.isnan(value) else "inf"))


def _t_huge(data, case):
    name, i = _t_arg_pose(data, case)
    r, c = data.draw(st.integers(0, 3), label="row"), data.draw(st.integers(0, 3), label="col")
    value = data.draw(st.sampled_from([1.0, -1.0]), label="sign") * 10.0 ** data.draw(
        st.floats(6.0, 300.0), label="exponent")
    T = case.items[name][i].copy()
    T[r, c] = value
    case.items[name][i] = T
    if r == 3:
        return Expect("invalid", (f"{name}[{i}]", "bottom row"))
    if c < 3:
        return Expect("invalid", (f"{name}[{i}] rotation block", "|R R^T - I|"))
    if float(np.linalg.norm(T[:3, 3].astype(np.longdouble))) > MAX_TRANSLATION * (1 + 1e-9):
        return Expect("invalid", (f"{name}[{i}] translation", "magnitude"))
    return Expect("either", note="large translation below the limit")


def _t_bottom_row(data, case):
    name, i = _t_arg_pose(data, case)
    c = data.draw(st.integers(0, 3), label="col")
    delta = data.draw(st.sampled_from([1.0, -1.0]), label="sign") * 10.0 ** data.draw(
        st.floats(-14.0, 2.0), label="log10 delta")
    T = case.items[name][i].copy()
    T[3, c] += delta
    case.items[name][i] = T
    dev = abs(T[3, c] - (1.0 if c == 3 else 0.0))
    # The library cleans deviations up to 1e-9 (BOTTOM_ROW_TOL) and rejects larger ones.
    if dev > 1.01e-9:
        return Expect("invalid", (f"{name}[{i}]", "bottom row"))
    if dev < 0.99e-9:
        return Expect("answer", note=f"bottom row off by {dev:.2g} is cleaned")
    return Expect("either")


def _t_scaled(data, case):
    name, i = _t_arg_pose(data, case)
    factor = data.draw(st.one_of(st.floats(1.001, 10.0), st.floats(0.1, 0.999)), label="factor")
    T = case.items[name][i].copy()
    T[:3, :3] *= factor
    case.items[name][i] = T
    return _by_error(abs(factor * factor - 1.0), name, i, " rotation block")


def _t_perturbed(data, case):
    name, i = _t_arg_pose(data, case)
    seed = data.draw(st.integers(0, 2**32 - 1), label="seed")
    eps = 10.0 ** data.draw(st.floats(-15.0, 0.0), label="log10 eps")
    T = case.items[name][i].copy()
    T[:3, :3] += eps * np.random.default_rng(seed).standard_normal((3, 3))
    case.items[name][i] = T
    return _by_error(_orthonormality_error(T[:3, :3]), name, i, " rotation block")


def _t_reflection(data, case):
    name, i = _t_arg_pose(data, case)
    how = data.draw(st.sampled_from(sorted(REFLECTIONS)), label="reflection")
    T = case.items[name][i].copy()
    T[:3, :3] = REFLECTIONS[how](T[:3, :3])
    case.items[name][i] = T
    return Expect("invalid", (f"{name}[{i}] rotation block", "reflection"))


def _t_bad_item_shape(data, case):
    name, i = _t_arg_pose(data, case)
    shape = data.draw(st.sampled_from(BAD_TRANSFORM_SHAPES), label="shape")
    seed = data.draw(st.integers(0, 2**32 - 1), label="seed")
    case.items[name][i] = np.random.default_rng(seed).standard_normal(shape)
    if case.containers[name] == "array":
        case.containers[name] = "list"
    return Expect("invalid", (f"{name}[{i}]", "has shape"))


def _t_bad_stack_shape(data, case):
    name = data.draw(st.sampled_from(case.names), label="argument")
    n = len(case.items[name])
    shape = data.draw(st.sampled_from([(n, 3, 3), (n, 3, 4), (n, 4, 3), (n, 16), (n,), (n, 4, 4, 1),
                                       (4, 4), (n, 2, 4, 4)]), label="shape")
    seed = data.draw(st.integers(0, 2**32 - 1), label="seed")
    case.replaced[name] = np.random.default_rng(seed).standard_normal(shape)
    if shape == (4, 4):
        return Expect("invalid", (name, "[T] or T[None]"))
    return Expect("invalid", (name, "has shape", str(shape)))


def _t_dtype(data, case):
    name = data.draw(st.sampled_from(case.names), label="argument")
    dtype = data.draw(st.sampled_from(DTYPES), label="dtype")
    whole = data.draw(st.booleans(), label="whole argument")
    n = len(case.items[name])
    i = _pose(data, n)
    for p in (range(n) if whole else [i]):
        case.items[name][p] = _astype(case.items[name][p], dtype)
    if dtype == "complex128":
        return Expect("invalid", (name, "complex"))
    if dtype == "str":
        return Expect("type", (name,))
    if dtype in ("float32", "float64", "longdouble", "object"):
        # The same numbers (float32: rounded to 6e-8, far below 4-digit rounding; its
        # bottom row [0, 0, 0, 1] is exact).
        return Expect("answer", note=dtype)
    # Integers and bools truncate the rotation blocks, float16 rounds them to 1e-3 (quiet as
    # float16, maybe warned about when stacked with float64): an answer or an error.
    return Expect("either", warn="may", note=dtype)


def _t_non_numeric(data, case):
    name = data.draw(st.sampled_from(case.names), label="argument")
    obj = data.draw(st.sampled_from(NON_NUMERIC), label="object")
    if data.draw(st.booleans(), label="whole argument"):
        case.replaced[name] = obj
        return Expect("type", (name,))
    i = _pose(data, len(case.items[name]))
    case.items[name][i] = obj
    return Expect("type", (f"{name}[{i}]",))


def _t_truncated(data, case):
    name = data.draw(st.sampled_from(case.names), label="argument")
    n = len(case.items[name])
    assume(n >= 2)
    m = data.draw(st.integers(1, n - 1), label="kept")
    case.items[name] = case.items[name][:m]
    other = [o for o in case.names if o != name][0]
    if case.entry == "solve_axxb" and case.method == "batch":
        return Expect("either")
    return Expect("invalid", ("same number of poses", f"{name}: {m}", f"{other}: {n}"))


def _t_few(data, case):
    m = data.draw(st.integers(0, case.minimum - 1), label="poses")
    for name in case.names:
        case.items[name] = case.items[name][:m]
    if m == 0:
        return Expect("invalid", (case.names[0], "empty"))
    if case.entry == "solve_axxb":
        # One motion: malformed input or data that cannot determine X, depending on how one
        # looks at it (the library has said both); either error, and the count.
        return Expect("error", (f"least {case.minimum}", f"got {m}"))
    return Expect("invalid", (f"At least {case.minimum}", f"got {m}"))


def _t_method(data, case):
    m = data.draw(METHOD_VALUES, label="method")
    case.method = m
    return _method_expectation(m)


def _t_setup_or_options(data, case):
    if case.entry == "calibrate_hand_eye" and data.draw(st.booleans(), label="setup"):
        setup = data.draw(st.one_of(st.text(max_size=12), st.sampled_from(
            ["eye_in_hand", "eye_to_hand", "EYE_IN_HAND", "eye-to-hand", None, 0])), label="value")
        case.setup = setup
        if setup in ("eye_in_hand", "eye_to_hand"):
            return Expect("either", note="a valid setup (maybe not the scene's)")
        return Expect("invalid", ("setup=",))
    # OpenCV's five closed forms take no options (other methods may take some).
    key = data.draw(st.sampled_from(["not_an_option", "tolerance_typo", "Method"]), label="option")
    case.options = {key: 1}
    return Expect("invalid", ("unknown option", key))


def _t_constant(data, case):
    # Identical poses (or identity motions): no rotation at all.
    name = case.names[0]
    case.items[name] = [case.items[name][0]] * len(case.items[name])
    if case.entry == "solve_axxb":
        # Constant A with varying B: A's rotation axes are all one axis (or none).
        return Expect("degenerate")
    return Expect("degenerate", ("pure translations",))


T_CORRUPTIONS = {
    "nonfinite": _t_nonfinite,
    "huge": _t_huge,
    "bottom row": _t_bottom_row,
    "scaled": _t_scaled,
    "perturbed": _t_perturbed,
    "reflection": _t_reflection,
    "bad item shape": _t_bad_item_shape,
    "bad stack shape": _t_bad_stack_shape,
    "dtype": _t_dtype,
    "non numeric": _t_non_numeric,
    "truncated": _t_truncated,
    "too few": _t_few,
    "method": _t_method,
    "setup or options": _t_setup_or_options,
    "constant": _t_constant,
}


@pytest.mark.parametrize("kind", sorted(T_CORRUPTIONS))
@pytest.mark.parametrize("entry", ["calibrate_hand_eye", "solve_axxb"])
@_settings(40)
@given(data=st.data())
def test_one_corruption_of_transforms_gives_an_answer_or_the_right_error(entry, kind, data):
    case = _draw_t_base(data, entry)
    expect = T_CORRUPTIONS[kind](data, case)
    out, exc = case.run()
    _judge(expect, out, exc, case.validate, what=f"{entry} {kind}")


@pytest.mark.parametrize("entry", ["calibrate_hand_eye", "solve_axxb"])
@_settings(100)
@given(data=st.data(), kinds=st.lists(st.sampled_from(sorted(T_CORRUPTIONS)), min_size=2, max_size=4))
def test_several_corruptions_of_transforms_give_an_answer_or_an_error(entry, data, kinds):
    case = _draw_t_base(data, entry)
    non_numeric = False
    for kind in kinds:
        non_numeric |= _apply(T_CORRUPTIONS[kind], data, case).kind == "type"
    out, exc = case.run()
    _judge(Expect("either", may_type_error=non_numeric, warn="may"), out, exc, case.validate,
           what="+".join(kinds))


# ------------------------------------------------------------------------------ random arrays
NUMERIC_DTYPES = st.sampled_from([np.float64, np.float32, np.float16, np.int64, np.int8, np.uint8,
                                  np.bool_, np.complex128, np.longdouble])
NON_NUMERIC_DTYPES = st.sampled_from(["U3", "S2", "m8[s]", "M8[s]"])
ANY_SHAPE = hnp.array_shapes(min_dims=0, max_dims=4, min_side=0, max_side=5)


def _random_array(numeric=True):
    return hnp.arrays(dtype=NUMERIC_DTYPES if numeric else NON_NUMERIC_DTYPES, shape=ANY_SHAPE)


def _random_argument():
    """A random array, or a list of random arrays, of random shape and dtype."""
    return st.one_of(
        st.tuples(st.just(True), _random_array()),
        st.tuples(st.just(True), st.lists(_random_array(), min_size=0, max_size=5)),
        st.tuples(st.just(False), _random_array(numeric=False)),
        st.tuples(st.just(False), st.lists(st.one_of(_random_array(), _random_array(numeric=False)),
                                           min_size=1, max_size=4)),
    )


@pytest.mark.slow
@_settings(200)
@given(data=st.data(), where=st.sampled_from(["all"] + list(CV2_ARGS)), method=st.sampled_from(METHODS))
def test_random_arrays_of_random_shapes(data, where, method):
    args = [list(a) for a in SCENES[0].cv2_args()]
    numeric = True
    for k, name in enumerate(CV2_ARGS):
        if where in ("all", name):
            is_numeric, value = data.draw(_random_argument(), label=name)
            numeric &= is_numeric
            args[k] = value
    out, exc = _call(axxb_cv.calibrateHandEye, *args, method=method)
    # (random matrices close to a rotation, e.g. shrunk to [[1, 0, 0], [0, 1, 0], [0, 0, 1.001]],
    # are projected with a warning)
    _judge(Expect("either", may_type_error=not numeric, warn="may"), out, exc, _valid_rt,
           what=f"random {where}")


@pytest.mark.parametrize("entry", ["calibrate_hand_eye", "solve_axxb"])
@_settings(100)
@given(data=st.data(), where=st.sampled_from(["both", 0, 1]), method=st.sampled_from(METHODS))
def test_random_arrays_of_random_shapes_as_transforms(entry, data, where, method):
    args = list(MOTIONS[0]) if entry == "solve_axxb" else [SCENES[0].T_gripper2base, SCENES[0].T_target2cam]
    numeric = True
    for k in range(2):
        if where in ("both", k):
            is_numeric, value = data.draw(_random_argument(), label=f"arg {k}")
            numeric &= is_numeric
            args[k] = value
    fn = axxb_cv.calibrate_hand_eye if entry == "calibrate_hand_eye" else axxb_cv.solve_axxb
    out, exc = _call(fn, *args, method=method)
    validate = _valid_result if entry == "calibrate_hand_eye" else _valid_X
    _judge(Expect("either", may_type_error=not numeric, warn="may"), out, exc, validate,
           what=f"{entry} random")


# Random numbers in valid shapes: they pass validation and reach the solvers with data no
# X fits; the solvers must still give a valid answer or say the data is degenerate.
MAGNITUDES = st.one_of(
    st.floats(-4.0, 4.0),
    st.floats(-1e6, 1e6),
    st.floats(-5e11, 5e11),  # components below 5e11: norms stay under the 1e12 limit
    st.sampled_from([0.0, -0.0, 1e-300, -5e-324, 1e-8, np.pi, -np.pi]),
)


def _random_rotations(data, n, label):
    """n random rotations in a random accepted form (matrices, or any vectors: every
    finite vector of moderate norm is a rotation)."""
    form = data.draw(st.sampled_from(["uniform matrices", "vectors", "tiny vectors"]), label=f"{label} form")
    if form == "uniform matrices":
        seed = data.draw(st.integers(0, 2**32 - 1), label=f"{label} seed")
        return Rotation.random(n, random_state=seed).as_matrix()
    elements = MAGNITUDES if form == "vectors" else st.floats(-1e-6, 1e-6)
    shape = data.draw(st.sampled_from([(n, 3), (n, 3, 1), (n, 1, 3)]), label=f"{label} shape")
    return data.draw(hnp.arrays(np.float64, shape, elements=elements), label=label)


@_settings(200)
@given(data=st.data(), n=st.integers(3, 7), method=st.sampled_from(METHODS))
def test_random_numbers_in_valid_shapes_reach_the_solvers(data, n, method):
    RG = _random_rotations(data, n, "R_gripper2base")
    RC = _random_rotations(data, n, "R_target2cam")
    tG = data.draw(hnp.arrays(np.float64, (n, 3), elements=MAGNITUDES), label="t_gripper2base")
    tC = data.draw(hnp.arrays(np.float64, (n, 3), elements=MAGNITUDES), label="t_target2cam")
    out, exc = _call(axxb_cv.calibrateHandEye, RG, tG, RC, tC, method=method)
    # Well-formed input: an answer or DegenerateMotionError, never InvalidInputError.
    _judge(Expect("solvable"), out, exc, _valid_rt, what="random numbers")


def _transforms(R, t):
    T = np.tile(np.eye(4), (len(R), 1, 1))
    T[:, :3, :3] = R
    T[:, :3, 3] = t
    return T


@pytest.mark.parametrize("entry", ["calibrate_hand_eye", "solve_axxb"])
@_settings(100)
@given(data=st.data(), n=st.integers(2, 7), method=st.sampled_from(METHODS))
def test_random_transforms_reach_the_solvers(entry, data, n, method):
    if entry == "calibrate_hand_eye":
        n = max(n, 3)
    Ts = []
    for name in ("first", "second"):
        seed = data.draw(st.integers(0, 2**32 - 1), label=f"{name} seed")
        small = data.draw(st.booleans(), label=f"{name} small rotations")
        rv = Rotation.random(n, random_state=seed).as_rotvec()
        if small:
            rv *= 10.0 ** data.draw(st.floats(-9.0, -1.0), label=f"{name} angle scale")
        R = Rotation.from_rotvec(rv).as_matrix()
        t = data.draw(hnp.arrays(np.float64, (n, 3), elements=MAGNITUDES), label=f"{name} t")
        Ts.append(_transforms(R, t))
    if entry == "calibrate_hand_eye":
        setup = data.draw(st.sampled_from(["eye_in_hand", "eye_to_hand"]), label="setup")
        out, exc = _call(axxb_cv.calibrate_hand_eye, *Ts, method=method, setup=setup)
        _judge(Expect("solvable"), out, exc, _valid_result, what=entry)
    else:
        out, exc = _call(axxb_cv.solve_axxb, *Ts, method=method)
        _judge(Expect("solvable"), out, exc, _valid_X, what=entry)


# ------------------------------------------------------------------------------ length units
@_settings(150)
@given(k=st.integers(0, len(SCENES) - 1), log10_unit=st.floats(-12.0, 11.0),
       method=st.sampled_from(METHODS))
def test_huge_and_tiny_length_units_give_the_same_rotation(k, log10_unit, method):
    # Every translation multiplied by one factor (metres to millimetres, to nanometres, to
    # light years...), as long as the norms stay under the 1e12 limit.  The library normalises
    # lengths before solving, so the rotation is the same and the translation scales.
    scene = SCENES[k]
    unit = 10.0 ** log10_unit
    RG, tG, RC, tC = scene.cv2_args()
    assume(max(np.abs(tG).max(), np.abs(tC).max()) * unit < 0.5 * MAX_TRANSLATION)
    base, exc0 = _call(axxb_cv.calibrateHandEye, RG, tG, RC, tC, method=method)
    assert exc0 is None, exc0
    out, exc = _call(axxb_cv.calibrateHandEye, RG, tG * unit, RC, tC * unit, method=method)
    _judge(Expect("answer"), out, exc, _valid_rt, what=f"unit 1e{log10_unit:.1f}")
    # 1e-9: multiplying by `unit` rounds every translation (1e-16 relative), which the
    # solvers amplify by the scenes' conditioning (well below 1e6).
    assert np.abs(out[0] - base[0]).max() < 1e-9
    assert np.abs(out[1] / unit - base[1]).max() < 1e-9 * max(1.0, np.abs(base[1]).max())


# ------------------------------------------------------------------------------ valid scenes
@_settings(200)
@given(
    n=st.integers(3, 30),
    generator=st.sampled_from(["random", "opencv"]),
    setup=st.sampled_from(["eye_in_hand", "eye_to_hand"]),
    rotation_noise=st.one_of(st.just(0.0), st.floats(1e-6, 0.05)),
    translation_noise=st.one_of(st.just(0.0), st.floats(1e-6, 0.05)),
    max_angle_deg=st.floats(2.0, 90.0),
    scale=st.sampled_from([1.0, 1000.0, 1e-3]),
    seed=st.integers(0, 2**32 - 1),
    method=st.sampled_from(METHODS),
)
def test_valid_random_scenes_give_valid_answers_or_degenerate_motion(
        n, generator, setup, rotation_noise, translation_noise, max_angle_deg, scale, seed, method):
    if generator == "opencv":
        noise = rotation_noise > 0
        scene = opencv_scene(n, setup=setup, noise=noise, random_state=seed)
        exact = not noise
    else:
        scene = random_scene(n, setup=setup, rotation_noise=rotation_noise,
                             translation_noise=translation_noise * scale,
                             max_angle_deg=max_angle_deg, scale=scale, random_state=seed)
        exact = rotation_noise == 0 and translation_noise == 0
    out, exc = _call(axxb_cv.calibrateHandEye, *scene.cv2_args(), method=method)
    _judge(Expect("solvable"), out, exc, _valid_rt, what=f"{generator} n={n}")
    if exc is None and exact:
        # Noise-free data: every method recovers X to rounding (1e-6 leaves room for the
        # conditioning of 3-pose scenes with small rotations; typical errors are 1e-14).
        R, t = out
        assert np.abs(R - scene.R_true).max() < 1e-6
        assert np.abs(t.ravel() - scene.t_true).max() < 1e-6 * max(scale, np.abs(scene.t_true).max())
    # The pythonic entry on the same data (always given gripper2base) agrees in kind.
    res, exc2 = _call(axxb_cv.calibrate_hand_eye, scene.T_gripper2base, scene.T_target2cam,
                      method=method, setup=scene.setup)
    _judge(Expect("solvable"), res, exc2, _valid_result, what="calibrate_hand_eye")


# ------------------------------------------------------------------------------ other methods
# The review's other methods, as far as they are installed: the same contract, on valid scenes
# and on random numbers in valid shapes (few examples: some are iterative and slower).
OTHER_METHODS = [m for m in available_methods() if m not in METHODS]


@pytest.mark.parametrize("method", OTHER_METHODS)
@_settings(15)
@given(
    n=st.integers(3, 12),
    setup=st.sampled_from(["eye_in_hand", "eye_to_hand"]),
    noise=st.one_of(st.just(0.0), st.floats(1e-5, 0.02)),
    seed=st.integers(0, 2**32 - 1),
    random_numbers=st.booleans(),
)
@pytest.mark.slow
def test_other_methods_give_valid_answers_or_degenerate_motion(method, n, setup, noise, seed, random_numbers):
    if random_numbers:
        rng = np.random.default_rng(seed)
        RG = Rotation.random(n, random_state=rng).as_matrix()
        RC = Rotation.random(n, random_state=rng).as_matrix()
        args = (RG, rng.normal(size=(n, 3)), RC, rng.normal(size=(n, 3)))
    else:
        args = random_scene(n, setup=setup, rotation_noise=noise, translation_noise=noise,
                            random_state=seed).cv2_args()
    out, exc = _call(axxb_cv.calibrateHandEye, *args, method=method)
    _judge(Expect("solvable"), out, exc, _valid_rt, what=f"{method} random={random_numbers}")


# ------------------------------------------------------------------------------ found by the above
# Minimal cases the properties found; they fail until the library is fixed (see the messages).


def test_subnormal_translations_raise_without_a_warning():
    # All camera translations equal to the smallest subnormal: Andreff's rotation block is
    # singular, which the library reports, but np.linalg.det first warns "divide by zero
    # encountered in det" (axxb_cv/solvers/_andreff.py, the det of the rotation block).
    RG = Rotation.random(3, random_state=0).as_matrix()
    RC = Rotation.random(3, random_state=1226).as_matrix()
    tG = np.array([[2.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    tC = np.full((3, 3), 5e-324)
    out, exc = _call(axxb_cv.calibrateHandEye, RG, tG, RC, tC, method="andreff")
    _judge(Expect("solvable"), out, exc, _valid_rt, what="subnormal translations")


def test_constant_translations_give_diagnostics_without_a_warning():
    # A gripper that only rotates in place (every translation the same) and a camera at the
    # target's origin: centring leaves only the rounding of the mean (length_scale 2.5e-10),
    # the translation moments come out slightly negative, and motion_diagnostics takes their
    # square root: "invalid value encountered in sqrt" (axxb_cv/_diagnostics.py, ra and rb).
    n = 3
    R = Rotation.random(n, random_state=0).as_matrix()
    G = np.tile(np.eye(4), (n, 1, 1))
    G[:, :3, :3] = R
    G[:, :3, 3] = 819626.7371566051
    C = np.tile(np.eye(4), (n, 1, 1))
    C[:, :3, :3] = R
    out, exc = _call(axxb_cv.calibrate_hand_eye, G, C, method="park")
    _judge(Expect("solvable"), out, exc, _valid_result, what="constant translations")


@pytest.mark.parametrize("method", list(METHODS) + [m for m in ("maximum_likelihood",) if m in available_methods()])
def test_subnormal_translation_spread_gives_no_overflow(method):
    # Every gripper translation the same and the camera translations subnormal: the motions'
    # translation spread is ~5e-324, which becomes PoseMotions.length_scale, and
    # axxb_cv/_motions.py divides the centring offsets (~1) by it: "overflow encountered in
    # divide", offsets of inf; maximum_likelihood, which uses the offsets, then fails with
    # numpy's LinAlgError ("SVD did not converge") instead of a HandEyeError.
    R = Rotation.random(3, random_state=0).as_matrix()
    out, exc = _call(axxb_cv.calibrateHandEye, R, np.ones((3, 3)), R, np.full((3, 3), 5e-324),
                     method=method)
    _judge(Expect("solvable"), out, exc, _valid_rt, what="subnormal spread")
