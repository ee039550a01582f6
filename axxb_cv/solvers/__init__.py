"""The solvers: pure functions of the motions, returning the rotation and translation of X.

Every solver is registered here with the *kind* of data it needs:

``"pairs"``
    ``func(motions: PoseMotions, **options)``; works on the pair sums of
    :mod:`axxb_cv.pairs` without forming the motions (OpenCV's five methods).
``"motions"``
    ``func(A, B, **options)`` on explicit motions ``A, B (m, 4, 4)`` with ``A_k X = X B_k``,
    materialised from the pose pairs (all pairs of 2,000 poses at most).
``"sets"``
    like ``"motions"`` but correspondence-free: ``A (m, 4, 4)`` and ``B (k, 4, 4)`` are
    unordered sets that may differ in length (the batch method).
``"poses"``
    ``func(motions: PoseMotions, **options)`` using the absolute poses (``motions.RG``,
    ``motions.tG``, ``motions.RC``, ``motions.tC``); not available from relative motions.

Every solver works in the motions' *normalised* length unit (``motions.length_scale``) and
returns ``(R (3, 3), t (3,))`` or ``(R, t, extras: dict)``; :func:`solve_full` rescales,
checks the answer and passes ``extras`` (a covariance, a certificate, ...) on.  Options
whose value is a length must be divided by ``motions.length_scale`` by the solver (it gets
``length_scale`` as a keyword when its signature has one).
"""
from __future__ import annotations

import importlib
import importlib.util
import inspect
from dataclasses import dataclass

import numpy as np

from .. import geometry as geo
from ..optional_dependencies import has_extra, require_extra
from ..errors import DegenerateMotionError, InvalidInputError
from ..motions import PoseMotions

__all__ = ["SolverSpec", "SOLVERS", "available_methods", "solve", "solve_full", "solve_sets", "Solution"]

# Explicit motions materialised at most (two (m, 4, 4) float64 arrays: 256 MB).
MAX_MATERIALISED_MOTIONS = 2_000_000


@dataclass(frozen=True)
class SolverSpec:
    """A registered solver: its name, where it lives and what data it needs."""

    name: str
    module: str
    function: str
    kind: str
    #: the extra of the distribution that the solver needs (``"convex"``), or None.
    requires: str | None = None

    def load(self):
        if self.requires is not None:
            require_extra(self.requires, f"method {self.name!r}")
        mod = importlib.import_module(f"{__name__}.{self.module}")
        return getattr(mod, self.function)

    def is_available(self) -> bool:
        """Whether the solver and the optional libraries it needs are installed."""
        if self.requires is not None and not has_extra(self.requires):
            return False
        return importlib.util.find_spec(f"{__name__}.{self.module}") is not None


_SPECS = [
    SolverSpec("tsai", "tsai", "solve_tsai", "pairs"),
    SolverSpec("park", "park", "solve_park", "pairs"),
    SolverSpec("horaud", "horaud", "solve_horaud", "pairs"),
    SolverSpec("andreff", "andreff", "solve_andreff", "pairs"),
    SolverSpec("daniilidis", "daniilidis", "solve_daniilidis", "pairs"),
    SolverSpec("shiu_ahmad", "shiu_ahmad", "solve_shiu_ahmad", "motions"),
    SolverSpec("chou_kamel", "chou_kamel", "solve_chou_kamel", "motions"),
    SolverSpec("kronecker", "kronecker", "solve_kronecker", "motions"),
    SolverSpec("nonlinear", "nonlinear", "solve_nonlinear", "motions"),
    SolverSpec("polynomial", "polynomial", "solve_polynomial", "motions", requires="convex"),
    SolverSpec("convex_kronecker", "convex", "solve_convex_kronecker", "motions", requires="convex"),
    SolverSpec("convex_dual_quaternion", "convex", "solve_convex_dual_quaternion", "motions",
               requires="convex"),
    SolverSpec("gradient", "gradient", "solve_gradient", "motions"),
    SolverSpec("batch", "batch", "solve_batch", "sets"),
    SolverSpec("maximum_likelihood", "maximum_likelihood", "solve_maximum_likelihood", "poses"),
]

#: name -> SolverSpec, for every method the library registers.
SOLVERS = {spec.name: spec for spec in _SPECS}


def available_methods() -> list[str]:
    """Names of the registered methods whose implementation is installed."""
    return [name for name, spec in SOLVERS.items() if spec.is_available()]


@dataclass
class Solution:
    """X in the input's length unit and what the solver reported beside it."""

    X: np.ndarray
    extras: dict


def _call(func, args, options, length_scale):
    params = inspect.signature(func).parameters
    accepts_any = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values())
    unknown = [k for k in options if k not in params and not accepts_any]
    if unknown:
        allowed = [k for k, p in params.items() if p.kind is inspect.Parameter.KEYWORD_ONLY
                   and k != "length_scale"]
        raise InvalidInputError(
            f"unknown option(s) {sorted(unknown)} for this method; it takes {allowed or 'none'}"
        )
    if "length_scale" in params:
        options = dict(options, length_scale=length_scale)
    return func(*args, **options)


def solve_full(motions: PoseMotions, method: str, **options) -> Solution:
    """Run one solver on ``motions``; X (4, 4) in the input's length unit and its extras.

    Raises :class:`DegenerateMotionError` before solving when the rotations cannot determine
    X, and after when a solver produced a non-finite or improper rotation.
    """
    spec = SOLVERS[method]
    if spec.kind == "poses" and motions.from_relative:
        raise InvalidInputError(
            f"method {method!r} estimates X from absolute poses (it also estimates the other "
            "fixed transform): call calibrate_hand_eye or calibrateHandEye, not solve_axxb"
        )
    if spec.kind != "sets":
        motions.require_informative_rotations()
    func = spec.load()
    if spec.kind in ("pairs", "poses"):
        out = _call(func, (motions,), options, motions.length_scale)
    else:
        A, B = motions.materialise(MAX_MATERIALISED_MOTIONS)
        out = _call(func, (A, B), options, motions.length_scale)
    R, t = out[0], out[1]
    extras = dict(out[2]) if len(out) > 2 else {}
    return Solution(_checked_transform(R, t, motions.length_scale, method), extras)


def solve_sets(A: np.ndarray, B: np.ndarray, method: str, **options) -> np.ndarray:
    """Run a correspondence-free (``"sets"``) solver on unordered motion sets.

    ``A (m, 4, 4)`` and ``B (k, 4, 4)`` are scaled to the normalised length unit (the RMS
    translation of all motions of both sets) before solving, so the answer does not depend
    on the user's unit; X (4, 4) is returned in the input's unit.
    """
    spec = SOLVERS[method]
    if spec.kind != "sets":
        raise InvalidInputError(f"method {method!r} needs corresponding motions")
    t = np.concatenate([A[:, :3, 3], B[:, :3, 3]])
    big = max(float(np.abs(t).max(initial=0.0)), 1e-300)
    scale = big * float(np.sqrt(np.mean(np.sum((t / big) ** 2, axis=1))))
    scale = scale if scale > 0 and np.isfinite(scale) else 1.0
    An, Bn = A.copy(), B.copy()
    An[:, :3, 3] /= scale
    Bn[:, :3, 3] /= scale
    out = _call(spec.load(), (An, Bn), options, scale)
    return _checked_transform(out[0], out[1], scale, method)


def solve(motions: PoseMotions, method: str, **options) -> np.ndarray:
    """:func:`solve_full`'s X alone."""
    return solve_full(motions, method, **options).X


def _checked_transform(R, t, length_scale, method) -> np.ndarray:
    R = np.asarray(R, dtype=float)
    t = np.asarray(t, dtype=float).reshape(3) * length_scale
    if not (np.all(np.isfinite(R)) and np.all(np.isfinite(t))):
        raise DegenerateMotionError(f"the {method} solver produced a non-finite X")
    if np.linalg.det(R) <= 0:
        raise DegenerateMotionError(
            f"the {method} solver produced a reflection, not a rotation: the gripper and camera "
            "rotations are inconsistent (wrong frames or corrupted poses?)"
        )
    # Closed forms give rotations up to rounding; make them exact so that callers can rely
    # on orthonormality to 1e-12 (this moves the answer by the rounding error only).
    return geo.make_transform(geo.project_to_so3(R), t)
