"""Running a registered solver: normalisation, dispatch by kind, and the check of its answer.

The solvers themselves are pure functions of the motions (or, for robot-world calibration, of
the poses), one module each; which function serves which method, and what data it needs (its
:class:`~axxb_cv.registry.Kind`), is declared in :mod:`axxb_cv.registry`.  Every hand-eye
solver works in the motions' *normalised* length unit (``motions.length_scale``) and returns
``(R (3, 3), t (3,))`` or ``(R, t, extras: dict)``; :func:`solve_full` rescales, checks the
answer and passes ``extras`` (a covariance, a certificate, ...) on.  Extras that are lengths are
returned by the solver in the input's unit; a solver that needs the scale for that (or for
options that are lengths) is registered with ``takes_length_scale=True`` and is given
``length_scale=``.

Robot-world solvers (``A_i X = Z B_i``, :mod:`axxb_cv.robot_world`) are run by
:func:`solve_robot_world`, after the test that the poses determine X and Z: they take the
poses in the input's unit and return ``(X, Z)`` or ``(X, Z, extras)`` in it.  Both dispatchers
check the user's options against the solver's signature in one place (:func:`_call`).
"""
from __future__ import annotations

import functools
import inspect
import math
from dataclasses import dataclass

import numpy as np

from .. import geometry as geo
from ..errors import DegenerateMotionError, InvalidInputError
from .._motions import PoseMotions, check_rotation_scatter, translation_rms
from ..registry import Kind, Method, Problem, available_methods, get_method, method_name

__all__ = ["available_methods", "solve", "solve_full", "solve_sets", "solve_robot_world",
           "Solution", "MAX_MATERIALISED_MOTIONS"]

_BY_KEYWORD = (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)

# Explicit motions materialised at most (two (m, 4, 4) float64 arrays: 256 MB).
MAX_MATERIALISED_MOTIONS = 2_000_000


@dataclass
class Solution:
    """X in the input's length unit and what the solver reported beside it."""

    X: np.ndarray
    extras: dict


@functools.lru_cache(maxsize=None)
def _keywords(func, n_data: int) -> tuple[frozenset, bool, tuple]:
    """The solver's option names, whether it takes ``**kwargs``, and its keyword-only options.

    The options are the parameters after the ``n_data`` data arguments that can be passed by
    keyword.  Cached per function: rebuilding a signature costs more than a small closed
    form's solve.
    """
    params = list(inspect.signature(func).parameters.values())
    accepts_any = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params)
    names = frozenset(p.name for p in params[n_data:] if p.kind in _BY_KEYWORD)
    allowed = tuple(p.name for p in params if p.kind is inspect.Parameter.KEYWORD_ONLY
                    and p.name != "length_scale")
    return names, accepts_any, allowed


def _call(method: Method, args, options, length_scale=None):
    """``method``'s solver on the data ``args`` and the user's ``options``, checked first.

    An option the solver does not take raises :class:`InvalidInputError` naming those it does
    (a solver taking ``**options`` checks them itself); ``length_scale`` is ours whenever the
    registry passes it (``takes_length_scale``).
    """
    func = method.load()
    if options:
        names, accepts_any, allowed = _keywords(func, len(args))
        unknown = [k for k in options
                   if (k == "length_scale" and (method.takes_length_scale or not accepts_any))
                   or (k not in names and not accepts_any)]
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


def solve_robot_world(A, B, method: str | int = "maximum_likelihood", **options):
    """Solve ``A_i X = Z B_i`` with one method, after checking that the poses determine X and Z.

    Parameters
    ----------
    A : ndarray, shape (n, 4, 4)
        world2cam, validated rigid transforms.
    B : ndarray, shape (n, 4, 4)
        base2gripper, same length unit.
    method : str or int
        A name or constant (:data:`axxb_cv.registry.ROBOT_WORLD_METHOD_NAMES`).
    **options
        The method's options (``equilibrate`` for Li; maximum likelihood's, see
        :func:`axxb_cv.solvers._robot_world_likelihood.solve_maximum_likelihood`); Shah and
        Dornaika-Horaud take none.

    Returns
    -------
    X, Z : ndarray, shape (4, 4)
        base2world and gripper2cam, input unit; ``R`` proper rotations.
    extras : dict

    Raises
    ------
    DegenerateMotionError
        Fewer than 3 poses, pure translations, parallel rotation axes, or a linear system that
        breaks down (never an identity or NaN).
    InvalidInputError
        An unknown method or option.
    """
    name = method_name(method, Problem.ROBOT_WORLD)
    spec = get_method(name, Problem.ROBOT_WORLD)
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    _require_determined(A, B)
    if spec.kind is Kind.POSES:
        out = _call(spec, (A, B), options)
    else:
        out = _call(spec, (A[:, :3, :3], A[:, :3, 3], B[:, :3, :3], B[:, :3, 3]), options)
    X, Z = out[0], out[1]
    extras = dict(out[2]) if len(out) > 2 else {}
    for T, what in ((X, "X"), (Z, "Z")):
        if not np.all(np.isfinite(T)):
            raise DegenerateMotionError(f"the {name} method produced a non-finite {what}")
    return X, Z, extras


# How the determinacy test names robot-world poses and unknowns: the robot's motions are
# those of inv(B_i), the camera's those of A_i (:func:`_require_determined`).
_ROBOT_WORLD_UNDETERMINED = "X (base2world) and Z (gripper2cam) are undetermined: "
_ROBOT_WORLD_SIDES = ("robot (B_i = base2gripper)", "camera (A_i = world2cam)")


def _require_determined(A, B) -> None:
    """Raise :class:`DegenerateMotionError` when robot-world poses cannot determine X and Z.

    X and Z are determined exactly when the hand-eye X of the same poses is (``A_i X = Z B_i``
    is the hand-eye loop with ``G_i = inv(B_i)``, ``C_i = A_i``, :mod:`axxb_cv.robot_world`):
    at least 3 poses whose relative motions rotate about two different axes.  The test is the
    hand-eye one (:func:`axxb_cv._motions.check_rotation_scatter`), worded for this problem's
    poses and unknowns.
    """
    n = len(A)
    if n < 3:
        raise DegenerateMotionError(
            f"at least 3 poses are needed to determine X and Z (two relative motions about "
            f"different axes); got {n}")
    motions = PoseMotions(geo.se3_inverse(B), A)
    check_rotation_scatter(motions.axis_scatter(), motions.n_motions,
                           prefix=_ROBOT_WORLD_UNDETERMINED, sides=_ROBOT_WORLD_SIDES,
                           unknown="X and Z")


def _checked_transform(R, t, length_scale, method) -> np.ndarray:
    # One 3x3 matrix: finiteness and handedness in Python floats (numpy's per-call cost is the
    # larger part), orthonormality by geometry's measure.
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
    # already are: the SVD then costs more than the check.
    R = np.array([[a, b, c], [d, e, f], [g, h, i]])
    if geo.orthonormality_error(R) > 1e-13:
        (a, b, c), (d, e, f), (g, h, i) = geo.project_to_so3(R).tolist()
    return np.array([[a, b, c, x], [d, e, f, y], [g, h, i, z], [0.0, 0.0, 0.0, 1.0]])


def _float_list(value, shape):
    """``value`` (an array or nested sequence of that many numbers) as nested Python floats."""
    if type(value) is np.ndarray and value.shape == shape and value.dtype == np.float64:
        return value.tolist()
    return np.asarray(value, dtype=float).reshape(shape).tolist()
