"""Validation and conversion of user input at the public boundary.

Every public entry point of axxb_cv passes its pose arguments through the functions
of this module once; the solvers behind them then trust the arrays they receive:
float64, C-contiguous, finite, of the documented shape, and with rotations that are
exact to machine precision (see :func:`as_rotation_batch`).

Conventions
-----------
* A batch of rotations is ``(n, 3, 3)``, of translations ``(n, 3)``, of homogeneous
  transforms ``(n, 4, 4)``; all float64.
* Rotation vectors are Rodrigues vectors (axis times angle, in radians), as in
  ``cv2.Rodrigues``.
* Errors: :class:`~axxb_cv.errors.InvalidInputError` (a ``cv2.error`` and a
  ``ValueError``) for shapes, lengths, non-finite values and matrices that are not
  rotations; a plain :class:`TypeError` for objects that are not numbers at all
  (strings, ``None``, dicts, object arrays of non-numbers). Messages name the
  argument, the index of the first bad element, what was expected and what came.
* Rotation matrices read from files are orthonormal only to the digits they were
  printed with (6 significant digits, the default of C++ streams, give errors of
  1e-6 to 2e-6). They are projected onto the nearest rotation: quietly up to the
  rounding of 4 significant digits (:data:`ROUNDING_TOL`), with one
  :class:`~axxb_cv.errors.HandEyeWarning` per argument up to :data:`REFUSE_TOL`, and
  refused beyond (see :func:`as_rotation_batch`).

Accepted forms (those of ``cv2.calibrateHandEye``)
--------------------------------------------------
A list or tuple with one item per pose, or a stacked array with the pose axis first.
A rotation item is a 3x3 matrix or a rotation vector of shape ``(3,)``, ``(3, 1)``
or ``(1, 3)``; a translation item has shape ``(3,)``, ``(3, 1)`` or ``(1, 3)``.
As in OpenCV, where numpy's last axis may be an image channel axis, the same shapes
with one more trailing axis of length 1 (``(3, 3, 1)``, ``(3, 1, 1)``, ``(1, 3, 1)``)
and the one-pixel three-channel vector ``(1, 1, 3)`` are accepted too. Items of one
list may have different shapes. Beyond what cv2 accepts, this module also takes
nested Python lists, integer or float16 rotation vectors, long doubles and object
arrays of numbers; they are converted to float64.

Notes on cv2 5.x, whose behaviour these functions replace with clear messages: cv2
accepts NaN, scaled matrices and reflections without a word, reads translations of
shape ``(4,)``, ``(2,)`` or ``(3, 3)`` as if they were 3-vectors, and returns a wrong
translation for row-vector translations ``(1, 3)``; this module rejects the former
and reads the latter correctly.
"""
from __future__ import annotations

import math
import numbers
import sys
from collections.abc import Mapping

import numpy as np

from . import geometry as geo
from .errors import HandEyeWarning, InvalidInputError
from ._warning_context import warn

__all__ = [
    "as_rotation_batch",
    "as_translation_batch",
    "as_pose_arguments",
    "as_transform_batch",
    "check_pose_count",
    "as_pairs",
]

#: Largest translation norm accepted, in any unit.
MAX_TRANSLATION = 1e12
#: Orthonormality errors up to this are left alone; larger ones are projected.
PROJECTION_THRESHOLD = 1e-12
#: Orthonormality errors ``max |R R^T - I|`` up to this are projected without a word
#: (float64, float32, integer input): they are what rounding every entry of a rotation to
#: 4 significant digits can give.  Rounding to d significant digits moves an entry of
#: magnitude below 1 by at most h = 0.5e-d (an entry that rounds to 1.000 moves by less
#: too).  With R' = R + D, (R' R'^T - I)_ij = r_i.d_j + d_i.r_j + d_i.d_j for the rows
#: r_i of R and d_i of D, and |r_i.d_j| <= |r_i|_1 h <= sqrt(3) h for a unit row, so
#: max |R' R'^T - I| <= 2 sqrt(3) h + 3 h^2.  For 4 digits (h = 5e-5): 1.7321e-4
#: (measured on 200,000 random rotations: 1.66e-4); the threshold sits just above it.
#: Rounding to 3 digits can give ten times more (bound 1.73e-3, median 8.1e-4; 99.9 % of
#: such matrices exceed 2e-4) and is warned about; float32's own rounding (at most
#: 2 sqrt(3) 2^-25 = 1e-7) is far below it, so float32 input follows the float64 rule.
ROUNDING_TOL = 2e-4
#: Largest orthonormality error accepted (projected, with a HandEyeWarning); larger errors
#: are refused as "not a rotation".  About three times the 3-digit rounding bound (1.73e-3),
#: so that any rotation printed with 3 or more digits is still accepted, and half the
#: error of a 0.5 % scale (1.005^2 - 1 = 1e-2): scaled or sheared matrices and errors of
#: the order of 1e-2 are not rotations a measurement pipeline produces.
REFUSE_TOL = 5e-3
#: float16 input: its 11-bit significand rounds entries in [0.5, 1) by up to 2^-12, an
#: error of up to 2 sqrt(3) 2^-12 + 3 2^-24 = 8.5e-4, projected quietly below 1e-3;
#: float16 arithmetic accumulates several such roundings, accepted up to 1e-2.
FLOAT16_ROUNDING_TOL = 1e-3
FLOAT16_REFUSE_TOL = 1e-2
#: Largest deviation of a transform's bottom row from ``[0, 0, 0, 1]``.
BOTTOM_ROW_TOL = 1e-9
# Newton-Schulz iterations are used for projections of errors up to this value,
# where three iterations reach machine precision; larger errors go through an SVD.
_NEWTON_MAX_ERROR = 1e-3
_ONE_AND_A_HALF_I = 1.5 * np.eye(3)

_MATRIX_SHAPES = frozenset({(3, 3), (3, 3, 1)})
_VECTOR_SHAPES = frozenset({(3,), (3, 1), (1, 3), (3, 1, 1), (1, 3, 1), (1, 1, 3)})
_TRANSFORM_SHAPES = frozenset({(4, 4)})

_ROTATION_ITEM = "a 3x3 rotation matrix or a rotation vector of shape (3,), (3, 1) or (1, 3)"
_ROTATION_STACK = "(n, 3, 3) rotation matrices or (n, 3), (n, 3, 1) or (n, 1, 3) rotation vectors"
_TRANSLATION_ITEM = "a translation of shape (3,), (3, 1) or (1, 3)"
_TRANSLATION_STACK = "(n, 3), (n, 3, 1) or (n, 1, 3) translations"
_TRANSFORM_ITEM = "a 4x4 homogeneous transform"
_TRANSFORM_STACK = "(n, 4, 4) homogeneous transforms"

_NON_ARRAY_TYPES = (str, bytes, bytearray, Mapping, set, frozenset)


# ----------------------------------------------------------------------------------
# Turning arbitrary objects into numeric arrays
# ----------------------------------------------------------------------------------

def _describe(obj) -> str:
    """Short description of a non-numeric object for an error message."""
    if obj is None:
        return "None"
    text = repr(obj)
    if len(text) > 40:
        text = text[:37] + "..."
    return f"a {type(obj).__name__} ({text})"


def _item_dtype(item):
    """The numpy dtype of a list item, or None for Python numbers and lists."""
    dt = getattr(item, "dtype", None)
    if dt is None or isinstance(dt, np.dtype):
        return dt
    try:
        return np.dtype(dt)
    except TypeError:  # array types with their own dtype objects (e.g. torch)
        return np.asarray(item).dtype


def _default_limits(dtype) -> tuple[float, float]:
    """Default ``(quiet, refuse)`` orthonormality thresholds for `dtype` (None: Python numbers).

    See :data:`ROUNDING_TOL` and :data:`REFUSE_TOL`: every dtype but float16 holds a
    printed 4-digit rotation exactly enough for the float64 rule to apply.
    """
    if dtype is not None and np.dtype(dtype) == np.float16:
        return FLOAT16_ROUNDING_TOL, FLOAT16_REFUSE_TOL
    return ROUNDING_TOL, REFUSE_TOL


def _real_array(obj, label: str, expected: str) -> np.ndarray:
    """``np.asarray(obj)`` if it holds real numbers (bool, int, uint, float).

    Raises TypeError for non-numbers and InvalidInputError for complex numbers.
    Object arrays are accepted when every element is a real number.
    """
    if obj is None or isinstance(obj, _NON_ARRAY_TYPES):
        raise TypeError(f"{label} is {_describe(obj)}; expected {expected} made of real numbers")
    try:
        arr = np.asarray(obj)
    except (ValueError, TypeError):  # ragged nested sequences
        raise InvalidInputError(
            f"{label} is a ragged nested sequence (rows of different lengths); "
            f"expected {expected}"
        ) from None
    kind = arr.dtype.kind
    if kind in "biuf":
        return arr
    if kind == "c":
        raise InvalidInputError(
            f"{label} has complex dtype {arr.dtype}; expected {expected} made of real numbers"
        )
    if kind == "O":
        flat = arr.ravel()
        bad = next((x for x in flat if not isinstance(x, numbers.Real)), None)
        if bad is None:
            try:
                return arr.astype(np.float64)
            except OverflowError:  # Python ints beyond float64
                raise InvalidInputError(
                    f"{label} holds a number too large for float64; expected {expected}"
                ) from None
        if arr.ndim == 0:
            raise TypeError(f"{label} is {_describe(arr.item())}; expected {expected} made of real numbers")
        raise TypeError(
            f"{label} is an object array holding {_describe(bad)}; "
            f"expected {expected} made of real numbers"
        )
    raise TypeError(f"{label} has dtype {arr.dtype}; expected {expected} made of real numbers")


class _Batch:
    """The raw content of a batch argument, before shape interpretation.

    Attributes
    ----------
    stack : ndarray or None
        The whole input as one numeric array with the pose axis first, when the
        input was an array or a list whose items share a shape.
    items : list of ndarray or None
        One numeric array per pose, for lists whose items differ in shape.
    from_list : bool
        Whether the input was a list or tuple (messages then name the item).
    dtypes : list or None
        The dtype of each list item (None for Python numbers), to choose per-item
        default thresholds; None when the input was an array.  For a list whose items
        stacked, read from the items when first asked for (translations never need it).
    """

    __slots__ = ("stack", "items", "from_list", "_dtypes", "_source", "n")

    def __init__(self, stack, items, from_list, dtypes=None, source=None):
        self.stack = stack
        self.items = items
        self.from_list = from_list
        self._dtypes = dtypes
        self._source = source
        self.n = len(stack) if stack is not None else len(items)

    @property
    def dtypes(self):
        if self._dtypes is None and self._source is not None:
            self._dtypes = [_item_dtype(v) for v in self._source]
        return self._dtypes

    def default_limits(self):
        """Default ``(quiet, refuse)`` thresholds: scalars, or per-pose arrays for mixed-dtype lists."""
        if self._dtypes is None and self._source is not None:
            # (the common list of numpy arrays of one dtype, without the per-item list)
            kinds = {getattr(v, "dtype", None) for v in self._source}
            if len(kinds) == 1:
                kind = next(iter(kinds))
                if kind is None or isinstance(kind, np.dtype):
                    return _default_limits(kind)
        dtypes = self.dtypes
        if dtypes is None:
            return _default_limits(self.stack.dtype)
        kinds = set(dtypes)
        if len(kinds) == 1:
            return _default_limits(next(iter(kinds)))
        table = {d: _default_limits(d) for d in kinds}
        quiet = np.fromiter((table[d][0] for d in dtypes), np.float64, self.n)
        refuse = np.fromiter((table[d][1] for d in dtypes), np.float64, self.n)
        return quiet, refuse


def _gather(value, name: str, item_what: str) -> _Batch:
    """Collect a list, tuple or stacked array of poses into a :class:`_Batch`."""
    if value is None or isinstance(value, _NON_ARRAY_TYPES):
        raise TypeError(
            f"{name} is {_describe(value)}; expected a list, tuple or array of {item_what}s"
        )
    if isinstance(value, np.ndarray) and value.dtype == object and value.ndim == 1:
        if not all(isinstance(x, numbers.Real) for x in value):
            value = list(value)  # an object array of per-pose arrays: treat as a list
    if isinstance(value, (list, tuple)):
        if len(value) == 0:
            raise InvalidInputError(f"{name} is empty; expected at least one pose")
        try:
            stack = np.asarray(value)
        except (ValueError, TypeError, OverflowError):  # items of different shapes
            stack = None
        if stack is not None and stack.dtype.kind in "biuf":
            return _Batch(stack, None, True, source=value)
        items = [_real_array(v, f"{name}[{i}]", f"a {item_what}") for i, v in enumerate(value)]
        return _Batch(None, items, True, dtypes=[a.dtype for a in items])
    stack = _real_array(value, name, f"a list, tuple or array of {item_what}s")
    if stack.ndim == 0:
        raise InvalidInputError(
            f"{name} is a scalar ({stack.item()!r}); expected a list, tuple or array of {item_what}s"
        )
    if len(stack) == 0:
        raise InvalidInputError(f"{name} is empty (shape {stack.shape}); expected at least one pose")
    return _Batch(stack, None, False)


def _shape_error(name, batch: _Batch, index, shape, item_what, stack_what, hint=""):
    """InvalidInputError for a bad item `shape`: names the item for lists, the array otherwise."""
    if batch.from_list:
        msg = f"{name}[{index}] has shape {tuple(shape)}; expected {item_what}"
    else:
        msg = f"{name} has shape {batch.stack.shape}; expected {stack_what}"
    return InvalidInputError(msg + hint)


def _group_items(batch: _Batch, groups: dict, name, item_what, stack_what, hint_for):
    """Split a batch into float64 arrays by item shape.

    Parameters
    ----------
    groups : dict
        Maps a group label to ``(allowed_shapes, canonical_shape)``.
    hint_for : callable
        ``hint_for(shape) -> str`` appended to shape errors.

    Returns
    -------
    dict
        Maps each label to ``(indices or None, array)``: ``indices`` are the pose
        indices of the group (None meaning all poses, in order), ``array`` the items
        reshaped to ``(k, *canonical_shape)`` as a fresh float64 array.
    """
    if batch.stack is not None:
        shape = batch.stack.shape[1:]
        for label, (allowed, canonical) in groups.items():
            if shape in allowed:
                arr = batch.stack
                # (a list's stack is already a new array; an array argument is copied)
                if not (batch.from_list and arr.dtype == np.float64 and arr.flags.c_contiguous):
                    arr = np.array(arr, dtype=np.float64, order="C")
                return {label: (None, arr.reshape((batch.n,) + canonical))}
        raise _shape_error(name, batch, 0, shape, item_what, stack_what, hint_for(shape))
    members = {label: [] for label in groups}
    for i, item in enumerate(batch.items):
        for label, (allowed, _) in groups.items():
            if item.shape in allowed:
                members[label].append(i)
                break
        else:
            raise _shape_error(name, batch, i, item.shape, item_what, stack_what, hint_for(item.shape))
    out = {}
    for label, idx in members.items():
        if idx:
            canonical = groups[label][1]
            arr = np.array([batch.items[i].reshape(canonical) for i in idx], dtype=np.float64)
            out[label] = (np.asarray(idx, dtype=np.intp), arr)
    return out


def _first_bad(parts):
    """Smallest pose index flagged in ``(indices, bad_mask, payload)`` triples.

    ``indices`` are the (ascending) pose indices of a group, or None for all poses.
    Returns ``(pose_index, index_within_group, payload)``, or None if nothing is bad.
    """
    best = None
    for idx, bad, payload in parts:
        hits = np.flatnonzero(bad)
        if hits.size:
            local = int(hits[0])
            g = local if idx is None else int(idx[local])
            if best is None or g < best[0]:
                best = (g, local, payload)
    return best


def _check_finite(name, grouped: dict):
    """Raise for the first pose (over all groups) holding NaN or inf."""
    if all(np.isfinite(arr).all() for _, arr in grouped.values()):
        return
    parts = []
    for idx, arr in grouped.values():
        finite = np.isfinite(arr.reshape(len(arr), -1))
        parts.append((idx, ~finite.all(axis=1), arr))
    hit = _first_bad(parts)
    if hit is not None:
        g, local, arr = hit
        values = arr[local]
        what = []
        if np.isnan(values).any():
            what.append("NaN")
        if np.isinf(values).any():
            what.append("inf")
        raise InvalidInputError(
            f"{name}[{g}] contains {' and '.join(what)}; expected finite numbers"
        )


def _scaled_norm(v) -> float:
    """Euclidean norm of one vector without overflow, for messages."""
    v = np.asarray(v, dtype=np.float64).ravel()
    m = np.max(np.abs(v))
    if m == 0 or not np.isfinite(m):
        return float(m)
    return float(m * np.sqrt(np.sum((v / m) ** 2)))


# ----------------------------------------------------------------------------------
# Determinants and the projection onto SO(3) of many nearly orthonormal matrices
# ----------------------------------------------------------------------------------

# Below this many matrices LAPACK's stacked determinant is cheaper than the cofactor
# expansion's dozen array operations; above it the expansion is.
_STACKED_DET_BELOW = 64


def _det3(R: np.ndarray) -> np.ndarray:
    """Determinants of ``(k, 3, 3)`` matrices (by the cofactor expansion for many)."""
    if len(R) < _STACKED_DET_BELOW:
        return np.linalg.det(R)
    return (R[:, 0, 0] * (R[:, 1, 1] * R[:, 2, 2] - R[:, 1, 2] * R[:, 2, 1])
            - R[:, 0, 1] * (R[:, 1, 0] * R[:, 2, 2] - R[:, 1, 2] * R[:, 2, 0])
            + R[:, 0, 2] * (R[:, 1, 0] * R[:, 2, 1] - R[:, 1, 1] * R[:, 2, 0]))


def _nearest_rotation(R: np.ndarray, err: np.ndarray) -> np.ndarray:
    """Orthogonal polar factor of each ``(k, 3, 3)`` matrix (the nearest rotation).

    The polar factor ``U V^T`` of the SVD ``R = U S V^T`` is the rotation nearest to
    `R` in the Frobenius norm: :func:`axxb_cv.geometry.project_to_so3` computes it.
    Matrices close to orthonormal (``err`` up to 1e-3: float32 rounding and printed
    files of 3 or more digits, nearly every matrix projected here) reach the same
    factor with the Newton-Schulz iteration ``R <- R (3 I - R^T R) / 2``, which
    squares the error at each step and needs no SVD: several times cheaper than the
    stacked SVD on many matrices, which keeps the validation of large recordings
    fast.  The number of steps is chosen from the largest
    error so that the bound on the final error is below 1e-16.  The caller has
    already rejected reflections, so the factor has determinant +1.
    """
    near = err <= _NEWTON_MAX_ERROR
    all_near = bool(near.all())
    out = None if all_near else np.empty_like(R)
    if near.any():
        X = R if all_near else R[near]
        # One step maps an error e to at most about 7 e^2 (singular values
        # 1 + d -> 1 - 1.5 d^2, and max|R R^T - I| bounds |d| within a factor 3).
        worst = float(err[near].max())
        steps = 0
        while worst > 1e-16:
            worst = 7.0 * worst * worst
            steps += 1
        for _ in range(steps):
            X = _newton_schulz_step(X)
        if all_near:
            return X
        out[near] = X
    far = ~near
    if far.any():
        # One Newton-Schulz step removes the SVD's own rounding (about 3e-15).
        out[far] = _newton_schulz_step(geo.project_to_so3(R[far]))
    return out


def _newton_schulz_step(X: np.ndarray) -> np.ndarray:
    """``X (3 I - X^T X) / 2`` for ``(k, 3, 3)`` `X`: one step towards the polar factor."""
    # (a contiguous transpose makes the stacked matmul twice as fast, and updating G in
    # place saves two (k, 3, 3) temporaries: 15 % of the step on 10,000 matrices)
    G = np.ascontiguousarray(X.transpose(0, 2, 1)) @ X
    G *= -0.5
    G += _ONE_AND_A_HALF_I
    return X @ G


def _user_stacklevel() -> int:
    """``stacklevel`` for the ``warnings.warn`` of the function calling this one: the user's call.

    The public functions reach the checks through different depths (``calibrateHandEye``
    directly, ``calibrate_hand_eye`` and the selection and association packages through
    :func:`as_transform_batch`), so the level is counted: the first frame outside the
    ``axxb_cv`` package (``axxb_cv.selection`` and ``axxb_cv.association`` included) is
    the user's call.
    """
    level = 2  # 1 is the warnings.warn line in our caller; 2 its caller
    frame = sys._getframe(2)
    while frame is not None:
        module = frame.f_globals.get("__name__", "")
        if module != "axxb_cv" and not module.startswith("axxb_cv."):
            break
        frame = frame.f_back
        level += 1
    return level


def _check_rotations(name, idx, R, limits, suffix="", *, quiet_only=False) -> bool:
    """Check orthonormality then handedness of ``(k, 3, 3)`` float64 `R`; project in place.

    `name` is the argument (messages name its pose ``name[i]``); `suffix` follows the
    pose (``" rotation block"`` for transforms).  `limits` is ``(quiet, refuse)``, each
    a scalar or a per-pose array (indexed by pose, not by group member): errors above
    ``refuse`` raise, errors above ``quiet`` are projected with one HandEyeWarning for
    the whole argument, smaller ones quietly.  With `quiet_only` nothing is raised or
    warned: False is returned (and `R` left alone) unless every matrix passes quietly.
    Returns True when `R` passed (and was projected).
    """
    quiet, refuse = limits
    if isinstance(quiet, np.ndarray) and idx is not None:
        quiet = quiet[idx]
    if isinstance(refuse, np.ndarray) and idx is not None:
        refuse = refuse[idx]
    err = geo.orthonormality_error(R)
    # One comparison with the smallest limit passes the common case; NaN fails it (entries so
    # large that R R^T overflows give NaN as well as inf).  The determinant comes second: it
    # would overflow for such entries.
    worst = float(err.max())
    det = _det3(R) if worst <= _smallest(refuse) else None
    if det is not None and det.min() > 0 and worst <= _smallest(quiet):
        pass  # every matrix is a rotation to within the quiet level
    elif quiet_only:
        return False
    else:
        hit = _first_bad([(idx, ~(err <= refuse), None)])
        if hit is not None:
            g, local, _ = hit
            t = refuse[local] if isinstance(refuse, np.ndarray) else refuse
            shown = err[local] if err[local] == err[local] else math.inf
            raise InvalidInputError(
                f"{name}[{g}]{suffix} is not a rotation: |R R^T - I| = {shown:.2g} "
                f"(expected < {t:g})"
            )
        det = _det3(R) if det is None else det
        hit = _first_bad([(idx, det < 0, None)])
        if hit is not None:
            g, local, _ = hit
            raise InvalidInputError(
                f"{name}[{g}]{suffix} is a reflection, not a rotation: det(R) = "
                f"{det[local]:.3g} (expected +1)"
            )
        _warn_projected(name, idx, err, quiet, suffix)
    if worst > PROJECTION_THRESHOLD:
        _project_inexact(R, err)
    return True


def _smallest(limit) -> float:
    """The smallest of a scalar or per-pose limit."""
    return float(limit.min()) if isinstance(limit, np.ndarray) else limit


def _warn_projected(name, idx, err, quiet, suffix):
    """The one HandEyeWarning of :func:`_check_rotations` when errors `err` exceed `quiet`."""
    loud = err > quiet
    if not loud.any():
        return
    label = name + "[{}]"
    k = int(np.count_nonzero(loud))
    worst = int(np.argmax(np.where(loud, err, -1.0)))
    pose = worst if idx is None else int(idx[worst])
    if suffix:
        what = "rotation block" if k == 1 else "rotation blocks"
    else:
        what = "rotation matrix" if k == 1 else "rotation matrices"
    # (an explicit tol below the quiet level leaves no warning band: quiet = refuse)
    q = float(quiet[worst] if isinstance(quiet, np.ndarray) else quiet)
    source = "float16 rounding" if q == FLOAT16_ROUNDING_TOL else "rounding to 4 significant digits"
    level = f"more than {source} explains (at most {q:g})"
    warn(
        f"{name}: projected {k} of {len(err)} {what} onto the nearest rotation; the largest "
        f"|R R^T - I| is {err[worst]:.2g} ({label.format(pose)}), {level}: check how these "
        f"poses were produced",
        HandEyeWarning, stacklevel=_user_stacklevel(),
    )


def _project_inexact(R, err):
    """Replace, in place, the matrices of `R` with an error `err` above 1e-12 by their polar factor."""
    fix = err > PROJECTION_THRESHOLD
    if fix.all():
        R[...] = _nearest_rotation(R, err)
    elif fix.any():
        R[fix] = _nearest_rotation(R[fix], err[fix])


def _resolve_limits(tol, batch: _Batch):
    """``(quiet, refuse)`` thresholds: the per-dtype defaults, or ``tol`` as the refusal one.

    An explicit `tol` replaces the refusal threshold; the quiet one stays the dtype's
    rounding level, lowered to `tol` when `tol` is smaller.
    """
    quiet, refuse = batch.default_limits()
    if tol is None:
        return quiet, refuse
    tol = float(tol)
    if not (tol > 0 and np.isfinite(tol)):
        raise ValueError(f"tol must be a positive finite number; got {tol!r}")
    return np.minimum(quiet, tol), tol


def _check_translation_norms(label, t, suffix="", *, quiet_only=False) -> bool:
    """Reject translations ``(n, 3)`` whose norm exceeds :data:`MAX_TRANSLATION`.

    `label` is the argument's name with ``{}`` for the pose index.  With `quiet_only`
    nothing is raised: False is returned unless every norm is finite and in range.
    """
    sq = np.einsum("ij,ij->i", t, t)
    if sq.max() <= MAX_TRANSLATION ** 2:  # (NaN fails)
        return True
    if quiet_only:
        return False
    i = int(np.flatnonzero(~(sq <= MAX_TRANSLATION ** 2))[0])
    raise InvalidInputError(
        f"{label.format(i)}{suffix} has magnitude {_scaled_norm(t[i]):.3g}, above "
        f"{MAX_TRANSLATION:g}: no unit makes such a pose meaningful, and it would "
        f"overflow the solvers' squared sums"
    )


# ----------------------------------------------------------------------------------
# Several arguments at once: the cv2 entry points' common form
# ----------------------------------------------------------------------------------
# Nearly every cv2-style call passes lists of (3, 3) and (3, 1) float64 arrays (or stacked
# arrays) that pass every check quietly.  Checked argument by argument, the four arguments of
# a small calibration pay the fixed cost of every small numpy call four times, most of their
# validation's time; :func:`as_pose_arguments` therefore first stacks all rotations and all
# translations and runs the checks above once on each stack (``quiet_only``).  Anything else
# (another form or dtype, a check that fails or would warn) goes argument by argument, which
# raises or warns with the usual message.  The thresholds are float64's, the strictest of every
# dtype's (float16's are looser), so what passes here passes each item's own rule quietly too.

_JOINT_DTYPES = frozenset({np.dtype(np.float64), np.dtype(np.float32)})
_JOINT_MATRIX_SHAPES = frozenset({(3, 3)})
_JOINT_VECTOR_SHAPES = frozenset({(3,), (3, 1), (1, 3)})


def _joint_stack(values, item_shapes, shape):
    """The arguments `values` as one fresh float64 array ``(total, *shape)`` and their ends in
    it, or ``(None, None)``.

    Each argument must be a non-empty list or tuple of arrays that stack, or an ndarray, of
    float64 or float32 items whose shape is in `item_shapes`.
    """
    parts, ends, total = [], [], 0
    for value in values:
        kind = type(value)
        if kind is list or kind is tuple:
            if not value:
                return None, None
            try:
                part = np.asarray(value)
            except (ValueError, TypeError, OverflowError):  # items of different shapes
                return None, None
        elif kind is np.ndarray:
            part = value
        else:
            return None, None
        if part.ndim < 2 or not len(part) or part.shape[1:] not in item_shapes \
                or part.dtype not in _JOINT_DTYPES:
            return None, None
        parts.append(part.reshape((len(part),) + shape))
        total += len(part)
        ends.append(total)
    # (concatenate copies, so that no result shares memory with an argument)
    return np.concatenate(parts, axis=0, dtype=np.float64), ends


def _joint_pose_arguments(rotations, translations):
    """:func:`as_pose_arguments` of arguments in the common form that all pass quietly, or None."""
    R, r_ends = _joint_stack(rotations, _JOINT_MATRIX_SHAPES, (3, 3))
    if R is None:
        return None
    t, t_ends = _joint_stack(translations, _JOINT_VECTOR_SHAPES, (3,))
    if t is None:
        return None
    # (NaN and inf fail both checks, so they also check finiteness)
    if not (_check_translation_norms("", t, quiet_only=True)
            and _check_rotations("", None, R, (ROUNDING_TOL, REFUSE_TOL), quiet_only=True)):
        return None
    return list(zip(_split(R, r_ends), _split(t, t_ends)))


def _split(a, ends):
    """``a`` cut at the arguments' ends (views)."""
    start, out = 0, []
    for end in ends:
        out.append(a[start:end])
        start = end
    return out


# ----------------------------------------------------------------------------------
# Public functions of this module
# ----------------------------------------------------------------------------------

def _rotation_hint(shape) -> str:
    if tuple(shape) == (4, 4):
        return " (a 4x4 transform? pass its rotation block T[:3, :3])"
    return ""


def _translation_hint(shape) -> str:
    if tuple(shape) in {(4,), (4, 1), (1, 4)}:
        return " (a homogeneous vector? pass its first three entries)"
    if tuple(shape) == (4, 4):
        return " (a 4x4 transform? pass its translation column T[:3, 3])"
    return ""


def as_rotation_batch(value, name, *, tol=None):
    """Validate a batch of rotations and return them as ``(n, 3, 3)`` float64 matrices.

    Parameters
    ----------
    value : list, tuple or ndarray
        One rotation per pose, in the forms ``cv2.calibrateHandEye`` accepts: a list
        or tuple whose items are 3x3 rotation matrices or rotation vectors of shape
        ``(3,)``, ``(3, 1)`` or ``(1, 3)`` (Rodrigues vectors, axis times angle in
        radians; the items may differ in shape), or a stacked array ``(n, 3, 3)``
        of matrices or ``(n, 3)``, ``(n, 3, 1)``, ``(n, 1, 3)`` of rotation vectors.
        OpenCV's channel-axis variants (a trailing axis of length 1, and ``(1, 1, 3)``
        vectors) are accepted too. Any real dtype: float16/32/64, long double,
        integers and bools (cv2 rejects integer rotation vectors; here they are
        simply converted). Note that a ``(3, 3)`` array is, as in cv2, a stack of
        three rotation vectors; pass one matrix as ``[R]`` or ``R[None]``.
    name : str
        The argument's name, used in error messages.
    tol : float, optional
        Largest accepted orthonormality error ``max |R R^T - I|``. By default
        :data:`REFUSE_TOL` (5e-3) for float64, float32 and integer input and 1e-2 for
        float16. In a list mixing dtypes, each item gets its own default.

    Returns
    -------
    ndarray, shape (n, 3, 3), float64
        A new array (never a view of `value`). Matrices whose orthonormality error
        exceeds 1e-12 are replaced by their orthogonal polar factor, the nearest
        rotation in the Frobenius norm, so that solvers can rely on exact rotations;
        matrices already exact to 1e-12 are returned unchanged. Rotation vectors are
        converted with the Rodrigues formula (:func:`axxb_cv.geometry.so3_exp`).

    Warns
    -----
    HandEyeWarning
        Once per call, when matrices with an orthonormality error above
        :data:`ROUNDING_TOL` (2e-4, the most that rounding a rotation to 4 significant
        digits gives; 1e-3 for float16) were projected: the message names the
        argument, how many were projected and the largest error.
        Files printed with 4 or more digits (6 is the default of C++ streams) are
        projected quietly.

    Raises
    ------
    TypeError
        If `value` or an item is not made of numbers (a string, None, a dict, an
        object array of non-numbers).
    InvalidInputError
        Checked in this order, naming the first bad index: a wrong shape or empty
        input; complex numbers; NaN or inf; a rotation vector so large that its
        matrix is not finite; a matrix with orthonormality error above `tol` (a scaled
        or sheared matrix, not a rounded rotation); a matrix with negative
        determinant (a reflection).

    Examples
    --------
    >>> as_rotation_batch([[0.0, 0.0, 0.0]], "R").shape
    (1, 3, 3)
    """
    batch = _gather(value, name, "rotation")
    limits = _resolve_limits(tol, batch)
    grouped = _group_items(
        batch,
        {"matrix": (_MATRIX_SHAPES, (3, 3)), "vector": (_VECTOR_SHAPES, (3,))},
        name, _ROTATION_ITEM, _ROTATION_STACK, _rotation_hint,
    )
    _check_finite(name, grouped)

    label = name + "[{}]"
    if "vector" in grouped:
        vidx, vecs = grouped["vector"]
        # (a norm whose square overflows gives NaN entries, reported below)
        with np.errstate(over="ignore", invalid="ignore"):
            mats = geo.so3_exp(vecs)
        bad = ~np.isfinite(mats.reshape(len(mats), 9)).all(axis=1)
        hit = _first_bad([(vidx, bad, None)])
        if hit is not None:
            g, local, _ = hit
            raise InvalidInputError(
                f"{label.format(g)} is a rotation vector of norm {_scaled_norm(vecs[local]):.3g} rad, "
                f"too large to give a finite rotation matrix; expected an angle in radians"
            )
        grouped["vector"] = (vidx, mats)
    if "matrix" in grouped:
        midx, mats = grouped["matrix"]
        _check_rotations(name, midx, mats, limits)

    if len(grouped) == 1:
        return next(iter(grouped.values()))[1]
    out = np.empty((batch.n, 3, 3))
    for idx, mats in grouped.values():
        out[idx] = mats
    return out


def as_translation_batch(value, name):
    """Validate a batch of translations and return them as ``(n, 3)`` float64.

    Parameters
    ----------
    value : list, tuple or ndarray
        One translation per pose: a list or tuple of items of shape ``(3,)``,
        ``(3, 1)`` or ``(1, 3)`` (they may differ), or a stacked array ``(n, 3)``,
        ``(n, 3, 1)`` or ``(n, 1, 3)``; OpenCV's channel-axis variants ``(3, 1, 1)``,
        ``(1, 3, 1)``, ``(1, 1, 3)`` too. Any real dtype. Unlike cv2, translations of
        other sizes (e.g. homogeneous 4-vectors) are rejected rather than truncated.
    name : str
        The argument's name, used in error messages.

    Returns
    -------
    ndarray, shape (n, 3), float64
        A new array, in the units of the input.

    Raises
    ------
    TypeError
        If `value` or an item is not made of numbers.
    InvalidInputError
        Checked in this order, naming the first bad index: a wrong shape or empty
        input; complex numbers; NaN or inf; a norm above 1e12 (no unit makes such a
        pose meaningful, and it would overflow the solvers' squared sums).
    """
    batch = _gather(value, name, "translation")
    grouped = _group_items(
        batch, {"vector": (_VECTOR_SHAPES, (3,))},
        name, _TRANSLATION_ITEM, _TRANSLATION_STACK, _translation_hint,
    )
    _check_finite(name, grouped)
    t = grouped["vector"][1]
    _check_translation_norms(name + "[{}]", t)
    return t


def as_transform_batch(value, name, *, tol=None):
    """Validate a batch of homogeneous transforms and return them as ``(n, 4, 4)`` float64.

    Parameters
    ----------
    value : list, tuple or ndarray
        One 4x4 homogeneous transform per pose, as a list or tuple of ``(4, 4)``
        arrays or a stacked ``(n, 4, 4)`` array; any real dtype. One transform is
        passed as ``[T]`` or ``T[None]``.
    name : str
        The argument's name, used in error messages.
    tol : float, optional
        Largest accepted orthonormality error of the rotation blocks, as in
        :func:`as_rotation_batch` (default 5e-3; 1e-2 for float16).

    Returns
    -------
    ndarray, shape (n, 4, 4), float64
        A new array whose bottom rows are exactly ``[0, 0, 0, 1]`` and whose rotation
        blocks are projected onto SO(3) when their orthonormality error exceeds 1e-12.

    Warns
    -----
    HandEyeWarning
        Once per call, when rotation blocks with an orthonormality error above 2e-4
        (more than rounding to 4 significant digits gives) were projected, as in
        :func:`as_rotation_batch`.

    Raises
    ------
    TypeError
        If `value` or an item is not made of numbers.
    InvalidInputError
        Checked in this order, naming the first bad index: a wrong shape or empty
        input; complex numbers; NaN or inf; a bottom row differing from
        ``[0, 0, 0, 1]`` by more than 1e-9; a rotation block that is not orthonormal
        to `tol` or is a reflection; a translation norm above 1e12.
    """
    batch = _gather(value, name, "transform")
    limits = _resolve_limits(tol, batch)
    if not batch.from_list and batch.stack.shape == (4, 4):
        raise InvalidInputError(
            f"{name} has shape (4, 4); expected {_TRANSFORM_STACK} "
            f"(one transform is passed as [T] or T[None])"
        )

    def hint(shape):
        if tuple(shape) in {(3, 4), (4, 3)}:
            return " (append the row [0, 0, 0, 1] to make it homogeneous)"
        return ""

    grouped = _group_items(
        batch, {"transform": (_TRANSFORM_SHAPES, (4, 4))},
        name, _TRANSFORM_ITEM, _TRANSFORM_STACK, hint,
    )
    _check_finite(name, grouped)
    T = grouped["transform"][1]

    bottom = np.array([0.0, 0.0, 0.0, 1.0])
    dev = np.abs(T[:, 3, :] - bottom).max(axis=1)
    bad = np.flatnonzero(dev > BOTTOM_ROW_TOL)
    if bad.size:
        i = int(bad[0])
        row = ", ".join(f"{x:.6g}" for x in T[i, 3])
        raise InvalidInputError(
            f"{name}[{i}] has bottom row [{row}]; expected [0, 0, 0, 1] "
            f"(to within {BOTTOM_ROW_TOL:g})"
        )
    T[:, 3, :] = bottom

    label = name + "[{}]"
    R = np.ascontiguousarray(T[:, :3, :3])
    _check_rotations(name, None, R, limits, suffix=" rotation block")
    T[:, :3, :3] = R
    _check_translation_norms(label, np.ascontiguousarray(T[:, :3, 3]), suffix=" translation")
    return T


def as_pose_arguments(rotations, translations, names):
    """Validate cv2-style pose arguments: rotations and translations of several pose sets.

    The result is what :func:`as_rotation_batch` and :func:`as_translation_batch` give for each
    argument, checked in the order ``rotations[0], translations[0], rotations[1], ...`` (which
    decides which error is raised first).  When every argument is a list (or tuple) of float
    matrices or vectors, or such a stacked array, and all pass quietly, all rotations are
    checked as one batch and all translations as another: the same checks, one numpy call
    each instead of one per argument.

    Parameters
    ----------
    rotations, translations : sequence of list, tuple or ndarray
        One per pose set (e.g. gripper2base and target2cam).
    names : sequence of (str, str)
        The rotation's and the translation's argument names of each pose set.

    Returns
    -------
    list of (ndarray (n_k, 3, 3), ndarray (n_k, 3))
    """
    joint = _joint_pose_arguments(rotations, translations)
    if joint is not None:
        return joint
    return [(as_rotation_batch(r, rn), as_translation_batch(v, tn))
            for r, v, (rn, tn) in zip(rotations, translations, names)]


def check_pose_count(n_by_name, minimum=3):
    """Check that pose arguments have one common length of at least `minimum`.

    Parameters
    ----------
    n_by_name : dict of str to int
        The number of poses of each argument, e.g. ``{"R_gripper2base": 10, ...}``.
    minimum : int, default 3
        The smallest number of poses accepted (cv2 needs 3).

    Returns
    -------
    int
        The common number of poses (0 for an empty dict).

    Raises
    ------
    InvalidInputError
        If the lengths differ (the message lists each argument's length) or are
        below `minimum`.
    """
    if not n_by_name:
        return 0
    lengths = {name: int(n) for name, n in n_by_name.items()}
    values = list(lengths.values())
    if len(set(values)) > 1:
        names = list(lengths)
        joined = ", ".join(names[:-1]) + " and " + names[-1]
        listing = ", ".join(f"{k}: {v}" for k, v in lengths.items())
        raise InvalidInputError(
            f"{joined} must have the same number of poses; got {listing}"
        )
    n = values[0]
    if n < minimum:
        raise InvalidInputError(f"At least {minimum} poses are needed; got {n}")
    return n


def as_pairs(pairs, n):
    """Validate or build the index pairs ``(i, j)`` of the poses that form motions.

    Parameters
    ----------
    pairs : {"all", "consecutive"} or array_like of shape (m, 2)
        ``"all"``: every ``i < j``, in cv2's order (``i`` ascending, then ``j``
        ascending); ``"consecutive"``: ``(i, i + 1)``; or explicit integer indices
        (integral floats are accepted), with ``i != j`` and ``0 <= i, j < n``. Order
        and repetitions of explicit pairs are kept.
    n : int
        The number of poses.

    Returns
    -------
    ndarray, shape (m, 2), intp
        A new array of pose indices, ``m >= 1``.

    Raises
    ------
    TypeError
        If `pairs` is neither a string nor made of numbers.
    InvalidInputError
        For an unknown string, a wrong shape, no pairs, non-integer values, an index
        out of range, or a pose paired with itself (naming the first bad pair).
    """
    n = int(n)
    if isinstance(pairs, str):
        if pairs == "all":
            i, j = np.triu_indices(n, k=1)
        elif pairs == "consecutive":
            i = np.arange(max(n - 1, 0))
            j = i + 1
        else:
            raise InvalidInputError(
                f'pairs must be "all", "consecutive" or an (m, 2) array of pose indices; '
                f"got {pairs!r}"
            )
        if i.size == 0:
            raise InvalidInputError(
                f"pairs={pairs!r} with {n} pose(s) gives no pairs; at least 2 poses are needed"
            )
        return np.stack([i, j], axis=1).astype(np.intp)

    arr = _real_array(pairs, "pairs", '"all", "consecutive" or an (m, 2) array of pose indices')
    if arr.ndim != 2 or arr.shape[1] != 2:
        hint = " (one pair is passed as [[i, j]])" if arr.shape == (2,) else ""
        raise InvalidInputError(
            f"pairs has shape {arr.shape}; expected (m, 2) pose indices (i, j){hint}"
        )
    if arr.shape[0] == 0:
        raise InvalidInputError("pairs is empty; expected at least one pair (i, j)")
    if arr.dtype.kind == "b":
        raise InvalidInputError("pairs has dtype bool; expected integer pose indices")
    if arr.dtype.kind == "f":
        bad = np.flatnonzero(~(np.isfinite(arr) & (arr == np.round(arr))).all(axis=1))
        if bad.size:
            k = int(bad[0])
            raise InvalidInputError(
                f"pairs[{k}] = ({arr[k, 0]:g}, {arr[k, 1]:g}) is not a pair of integers; "
                f"expected integer pose indices"
            )
    # Range check in the input dtype, before any cast could wrap around.
    bad = np.flatnonzero(((arr < 0) | (arr >= n)).any(axis=1))
    if bad.size:
        k = int(bad[0])
        i, j = (f"{x:g}" if arr.dtype.kind == "f" else f"{x}" for x in arr[k])
        raise InvalidInputError(
            f"pairs[{k}] = ({i}, {j}) is out of range; expected indices in 0..{n - 1}"
        )
    idx = arr.astype(np.intp)
    same = np.flatnonzero(idx[:, 0] == idx[:, 1])
    if same.size:
        k = int(same[0])
        raise InvalidInputError(
            f"pairs[{k}] = ({idx[k, 0]}, {idx[k, 1]}) pairs a pose with itself; expected i != j"
        )
    return np.ascontiguousarray(idx)
