"""Running a registered solver: normalisation, dispatch by kind, and the check of its answer.

The solvers themselves are pure functions of the motions, one module each; which function
serves which method, and what data it needs (its :class:`~axxb_cv.registry.Kind`), is declared
in :mod:`axxb_cv.registry`.  Every solver works in the motions' *normalised* length unit
(``motions.length_scale``) and returns ``(R (3, 3), t (3,))`` or ``(R, t, extras: dict)``;
:func:`solve_full` rescales, checks the answer and passes ``extras`` (a covariance, a
certificate, ...) on.  Extras that are lengths are returned by the solver in the input's unit;
a solver that needs the scale for that (or for options that are lengths) is registered with
``takes_length_scale=True`` and is given ``length_scale=``.
"""
from __future__ import annotations

import functools
import inspect
import math
from dataclasses import dataclass

import numpy as np

from .. import geometry as geo
from ..errors import DegenerateMotionError, InvalidInputError
from ..motions import PoseMotions, translation_rms
from ..registry import Kind, Method, available_methods, get_method

__all__ = ["available_methods", "solve", "solve_full", "solve_sets", "Solution",
           "MAX_MATERIALISED_MOTIONS"]

# Explicit motions materialised at most (two (m, 4, 4) float64 arrays: 256 MB).
MAX_MATERIALISED_MOTIONS = 2_000_000


@dataclass
class Solution:
    """X in the input's length unit and what the solver reported beside it."""

    X: np.ndarray
    extras: dict


@functools.lru_cache(maxsize=None)
def _keywords(func) -> tuple[frozenset, bool, tuple]:
    """The solver's keyword names, whether it takes ``**kwargs``, and its keyword-only options.

    Cached per function: rebuilding a signature costs more than a small closed form's solve.
    """
    params = inspect.signature(func).parameters
    accepts_any = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values())
    allowed = tuple(k for k, p in params.items() if p.kind is inspect.Parameter.KEYWORD_ONLY
                    and k != "length_scale")
    return frozenset(params), accepts_any, allowed


def _call(method: Method, args, options, length_scale):
    func = method.load()
    if options:
        names, accepts_any, allowed = _keywords(func)
        # The user's options are checked against the solver's keywords (length_scale is ours).
        unknown = [k for k in options if k == "length_scale" or (k not in names and not accepts_any)]
        if unknown:
            raise InvalidInputError(
                f"unknown option(s) {sorted(unknown)} for method {method.name!r}; it takes "
                f"{list(allowed) or 'none'}"
            )
    if method.takes_length_scale:
        options = dict(options, length_scale=length_scale)
    return func(*args, **options)


def solve_full(motions: PoseMotions, method: str, **options) -> Solution:
    """Run one solver on ``motions``; X (4, 4) in the input's length unit and its extras.

    Raises :class:`DegenerateMotionError` before solving when the rotations cannot determine
    X, and after when a solver produced a non-finite or improper rotation.
    """
    spec = get_method(method)
    if spec.kind is Kind.POSES and motions.from_relative:
        raise InvalidInputError(
            f"method {method!r} estimates X from absolute poses (it also estimates the other "
            "fixed transform): call calibrate_hand_eye or calibrateHandEye, not solve_axxb"
        )
    if spec.kind is not Kind.SETS:
        motions.require_informative_rotations()
    if spec.kind in (Kind.PAIRS, Kind.POSES):
        out = _call(spec, (motions,), options, motions.length_scale)
    else:
        A, B = motions.materialise(MAX_MATERIALISED_MOTIONS)
        out = _call(spec, (A, B), options, motions.length_scale)
    R, t = out[0], out[1]
    extras = dict(out[2]) if len(out) > 2 else {}
    return Solution(_checked_transform(R, t, motions.length_scale, method), extras)


def solve_sets(A: np.ndarray, B: np.ndarray, method: str, **options) -> np.ndarray:
    """Run a correspondence-free (``"sets"``) solver on unordered motion sets.

    ``A (m, 4, 4)`` and ``B (k, 4, 4)`` are scaled to the normalised length unit (the RMS
    translation of all motions of both sets) before solving, so the answer does not depend
    on the user's unit; X (4, 4) is returned in the input's unit.
    """
    spec = get_method(method)
    if spec.kind is not Kind.SETS:
        raise InvalidInputError(f"method {method!r} needs corresponding motions")
    scale = translation_rms(A[:, :3, 3], B[:, :3, 3])
    An, Bn = A.copy(), B.copy()
    An[:, :3, 3] /= scale
    Bn[:, :3, 3] /= scale
    out = _call(spec, (An, Bn), options, scale)
    return _checked_transform(out[0], out[1], scale, method)


def solve(motions: PoseMotions, method: str, **options) -> np.ndarray:
    """:func:`solve_full`'s X alone."""
    return solve_full(motions, method, **options).X


def _checked_transform(R, t, length_scale, method) -> np.ndarray:
    # One 3x3 matrix: its checks in Python floats (numpy's per-call cost is the larger part).
    (a, b, c), (d, e, f), (g, h, i) = _float_list(R, (3, 3))
    x, y, z = (v * length_scale for v in _float_list(t, (3,)))
    # (the sum is finite iff every entry is: it could only overflow for entries beyond 1e307,
    # which are no rotation and no translation of a normalised unit)
    if not math.isfinite(a + b + c + d + e + f + g + h + i + x + y + z):
        raise DegenerateMotionError(f"the {method} solver produced a non-finite X")
    if a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g) <= 0:
        raise DegenerateMotionError(
            f"the {method} solver produced a reflection, not a rotation: the gripper and camera "
            "rotations are inconsistent (wrong frames or corrupted poses?)"
        )
    # Closed forms give rotations up to rounding; make them exact so that callers can rely
    # on orthonormality to 1e-12 (this moves the answer by the rounding error only).  Most
    # already are: the SVD then costs more than the check, max |R R^T - I|.
    error = max(abs(a * a + b * b + c * c - 1.0), abs(d * d + e * e + f * f - 1.0),
                abs(g * g + h * h + i * i - 1.0), abs(a * d + b * e + c * f),
                abs(a * g + b * h + c * i), abs(d * g + e * h + f * i))
    if error > 1e-13:
        R = np.array([[a, b, c], [d, e, f], [g, h, i]])
        (a, b, c), (d, e, f), (g, h, i) = geo.project_to_so3(R).tolist()
    return np.array([[a, b, c, x], [d, e, f, y], [g, h, i, z], [0.0, 0.0, 0.0, 1.0]])


def _float_list(value, shape):
    """``value`` (an array or nested sequence of that many numbers) as nested Python floats."""
    if type(value) is np.ndarray and value.shape == shape and value.dtype == np.float64:
        return value.tolist()
    return np.asarray(value, dtype=float).reshape(shape).tolist()
