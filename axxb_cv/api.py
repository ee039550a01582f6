"""The pythonic entry points: :func:`calibrate_hand_eye` and :func:`solve_axxb`."""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike

from . import geometry as geo
from .validation import as_pairs, as_transform_batch, check_pose_count
from .consistency import explain_misfit, failure_hint, solve_in_turned_frame, half_turn_singularity_note
from .registry import Kind, get_method, method_name
from .diagnostics import motion_diagnostics
from .errors import DegenerateMotionError, HandEyeError, HandEyeWarning, InvalidInputError
from .motions import PoseMotions
from .outliers import outlier_poses as flag_outlier_poses
from .residuals import motion_residuals
from .selectors import make_selector, selector_label, selector_names
from .solvers import Solution, solve_full, solve_sets

__all__ = ["HandEyeResult", "calibrate_hand_eye", "solve_axxb"]

_SETUPS = ("eye_in_hand", "eye_to_hand")


@dataclass(eq=False)
class HandEyeResult:
    """The calibrated transform and how well the motions agree with it.

    Attributes
    ----------
    X : ndarray, shape (4, 4)
        cam2gripper for ``setup="eye_in_hand"``, cam2base for ``"eye_to_hand"``; translation
        in the input's length unit.
    method : str
        Lower-case method name.
    setup : str
    n_motions : int
        Number of motion pairs used.
    rotation_residuals_deg : ndarray, shape (n_motions,)
        Per motion, the angle between ``R_A R_X`` and ``R_X R_B`` in degrees.
    translation_residuals : ndarray, shape (n_motions,)
        Per motion, ``|R_A t_X + t_A - R_X t_B - t_X|`` in the input's length unit.
    rms_rotation_deg, rms_translation : float
        Their root mean squares.
    pairs : ndarray of int, shape (n_motions, 2)
        The ``(i, j)`` pose pairs of the motions (materialised on first access).
    diagnostics : list of str
        Plain-language warnings about the data (small rotations, near-parallel axes,
        suspected outliers, unit-scale hints); empty when nothing looks wrong.
    extras : dict
        What the method reported beside X (e.g. a global-optimality certificate).
    """

    X: np.ndarray
    method: str
    setup: str
    n_motions: int
    diagnostics: list = field(default_factory=list)
    extras: dict = field(default_factory=dict)
    _motions: PoseMotions | None = field(default=None, repr=False)
    _residuals: tuple | None = field(default=None, repr=False)
    _covariance: np.ndarray | None = field(default=None, repr=False)

    def _ensure_residuals(self):
        if self._residuals is None:
            self._residuals = motion_residuals(self._motions, self.X)
        return self._residuals

    @property
    def rotation_residuals_deg(self) -> np.ndarray:
        return self._ensure_residuals()[0]

    @property
    def translation_residuals(self) -> np.ndarray:
        return self._ensure_residuals()[1]

    @property
    def rms_rotation_deg(self) -> float:
        r = self.rotation_residuals_deg
        return float(np.sqrt(np.mean(r * r)))

    @property
    def rms_translation(self) -> float:
        r = self.translation_residuals
        return float(np.sqrt(np.mean(r * r)))

    @property
    def covariance(self) -> np.ndarray:
        """Covariance (6, 6) of X's right perturbation ``X exp(xi)``, ``xi = [omega, v]``.

        ``omega`` in radians, ``v`` in the input's length unit; computed on first access by
        :func:`axxb_cv.uncertainty.covariance` (see there for the model and its limits).
        """
        if self._covariance is None:
            from .uncertainty import covariance
            self._covariance = covariance(self._motions, self.X, self.method, self.extras)
        return self._covariance

    @property
    def Y(self) -> np.ndarray | None:
        """The other fixed transform (4, 4), for methods that estimate it, else None.

        target2base for ``setup="eye_in_hand"``, target2gripper (the marker on the gripper)
        for ``"eye_to_hand"``; translation in the input's length unit.  Maximum likelihood
        estimates it with X from the absolute poses.
        """
        Y = self.extras.get("Y")
        return None if Y is None else np.asarray(Y)

    @property
    def pairs(self) -> np.ndarray:
        return self._motions.pairs.index_pairs()

    @property
    def R(self) -> np.ndarray:
        """Rotation part of X, (3, 3)."""
        return self.X[:3, :3]

    @property
    def t(self) -> np.ndarray:
        """Translation part of X, (3,)."""
        return self.X[:3, 3]

    def __repr__(self) -> str:
        rv = geo.so3_log(self.R)
        return (f"HandEyeResult(method={self.method!r}, setup={self.setup!r}, "
                f"n_motions={self.n_motions}, t={np.array2string(self.t, precision=6)}, "
                f"rotvec={np.array2string(rv, precision=6)}, "
                f"rms_rotation_deg={self.rms_rotation_deg:.4g}, "
                f"rms_translation={self.rms_translation:.4g}, "
                f"diagnostics={len(self.diagnostics)})")


def calibrate_hand_eye(T_gripper2base: ArrayLike, T_target2cam: ArrayLike, *,
                       method: str | int = "maximum_likelihood",
                       setup: Literal["eye_in_hand", "eye_to_hand"] = "eye_in_hand",
                       pairs: str | ArrayLike = "all", select: str | Any | None = None,
                       random_state: int | np.random.Generator | None = None,
                       **options: Any) -> HandEyeResult:
    """Calibrate from absolute poses and report residuals and diagnostics.

    Parameters
    ----------
    T_gripper2base : array_like, shape (n, 4, 4)
        Gripper-to-base poses ``G_i`` (always gripper2base, whatever the setup).
    T_target2cam : array_like, shape (n, 4, 4)
        Target-to-camera poses ``C_i``.
    method : str or int
        A method name or constant.  The default, ``"maximum_likelihood"``, estimates X and the
        other fixed transform jointly from the absolute poses, weighting each pose's residual
        by its (estimated) noise; the absolute poses have independent errors, whereas the
        motions of all pairs reuse every pose and so have correlated ones, which the closed
        forms treat as independent (``benchmarks/bench_accuracy.py`` compares it with them
        and with OpenCV's five methods).  It uses every pose once, whatever ``pairs`` says
        (``pairs`` still selects the motions of the residuals and diagnostics).
        ``"park"``, ``"tsai"``, ... are the closed forms.
    setup : {"eye_in_hand", "eye_to_hand"}
        Eye-in-hand (camera on the gripper) returns cam2gripper.  Eye-to-hand (camera fixed,
        target on the gripper) inverts the gripper poses itself and returns cam2base.
    pairs : {"all", "consecutive"} or array_like of int, shape (m, 2)
        Which motions: all ``i < j`` (as cv2), consecutive ``(i, i + 1)`` (for long
        recordings), or explicit ``(i, j)`` rows with ``A = inv(G_j) G_i``.
    select : {None, "ransac", "vq"} or a selector instance
        Which of those motions to calibrate on.  ``None`` (default): all of them.
        ``"ransac"``: :class:`axxb_cv.selection.DualQuaternionRANSAC` (Schmidt, Vogt & Niemann 2003)
        on the motions in the input's length unit, then ``method`` on the inlier motions
        only; a pose most of whose motions are outliers is an *outlier pose* and every
        motion it takes part in is dropped too.  ``"vq"``:
        :class:`axxb_cv.selection.VectorQuantizationSelector` (Schmidt & Niemann 2008), then
        ``method`` on the selected motions.  The names are plug-ins of the entry-point group
        ``axxb_cv.selectors`` (:mod:`axxb_cv.selectors`).  An instance of either class, or any
        object with ``fit(A, B)`` and ``get_support()`` (scikit-learn's ``SelectorMixin``
        contract; with ``inlier_mask_`` its choice is an inlier verdict, and outlier poses
        are dropped as for RANSAC), is used as given, e.g.
        ``select=DualQuaternionRANSAC(random_state=0)``.  With a
        selection, ``result.pairs`` are the kept pairs, ``result.extras["selection"]`` says
        what was kept and dropped, and ``result.diagnostics`` ends with a line naming the
        dropped poses.  ``"maximum_likelihood"`` uses absolute poses: with a selection it
        uses only the poses that appear in the kept pairs (so RANSAC's outlier poses are
        left out).
    random_state : None, int or numpy.random.Generator
        Seeds the stochastic steps: the selector that ``select="ransac"`` or ``"vq"`` makes
        (give a selector instance its own).  The methods themselves are deterministic.
    **options
        The method's options (e.g. ``loss="huber"`` for ``"nonlinear"``); an unknown one raises.

    Returns
    -------
    HandEyeResult
        Every diagnostic (except the selection summary) is also issued as a
        :class:`~axxb_cv.errors.HandEyeWarning`.

    Raises
    ------
    InvalidInputError
        For malformed poses, an unknown ``setup``, ``pairs`` or ``select``.
    DegenerateMotionError
        When the (selected) motions cannot determine X.
    """
    name = method_name(method)
    if setup not in _SETUPS:
        raise InvalidInputError(f"setup={setup!r}; expected one of {_SETUPS}")
    if get_method(name).takes_setup:
        options = dict(options, setup=setup)
    G = as_transform_batch(T_gripper2base, "T_gripper2base")
    C = as_transform_batch(T_target2cam, "T_target2cam")
    check_pose_count({"T_gripper2base": len(G), "T_target2cam": len(C)}, minimum=3)
    if setup == "eye_to_hand":
        G = geo.se3_inverse(G)  # base2gripper, OpenCV's eye-to-hand rule
    pair_index = as_pairs(pairs, len(G))
    dense = isinstance(pairs, str) and pairs == "all"
    motions = PoseMotions(G, C, None if dense else pair_index)
    if select is not None:
        result = _calibrate_selected(G, C, motions, select, name, setup, options, random_state)
    else:
        try:
            solution, note = _solve_regular(motions, G, C, None if dense else pair_index, name, options)
        except DegenerateMotionError as exc:
            hint = failure_hint(G, C, api="pythonic", setup=setup)
            if hint is None:
                raise
            raise DegenerateMotionError(f"{exc}; {hint}") from exc
        result = HandEyeResult(X=solution.X, method=name, setup=setup, n_motions=motions.n_motions,
                               extras=solution.extras, _motions=motions)
        result.diagnostics = _diagnostics(result, G, C, name, setup) + ([note] if note else [])
    for line in result.diagnostics:
        if not line.startswith("selection ("):
            warnings.warn(line, HandEyeWarning, stacklevel=2)
    return result


def _solve_regular(motions: PoseMotions, G, C, pairs, name, options):
    """:func:`solve_full`, and for Tsai near its singular point a regular re-solve.

    Returns the solution and a diagnostic line (or None).  Tsai's parameterisation is
    singular when X rotates by 180 deg; there the pythonic entry re-solves Tsai's equations in
    a camera frame turned by Park's estimate (:func:`consistency.solve_in_turned_frame`), where
    X is near the identity, and keeps that answer when it fits the motions better.
    """
    if not get_method(name).singular_at_half_turn:
        return solve_full(motions, name, **options), None
    try:
        solution = solve_full(motions, name, **options)
    except DegenerateMotionError:
        # At exactly 180 deg the equations are singular; if Park says X is there, the same
        # equations in a turned frame are regular.
        start = solve_full(motions, "park").X[:3, :3]
        if half_turn_singularity_note(start, name) is None:
            raise
        X_rot = solve_in_turned_frame(G, C, pairs, start, name)
        return Solution(X_rot, {}), (
            f"{name.title()}'s method is singular here (X rotates by 180 deg, where tan(theta/2) is "
            "infinite): solved in a camera frame turned by Park's estimate instead, where it is "
            "regular; cv2.calibrateHandEye and calibrateHandEye raise")
    near = half_turn_singularity_note(solution.X[:3, :3], name)
    misfit = explain_misfit(G, C, solution.X, name) is not None
    if near is None and not misfit:
        return solution, None
    try:
        start = solve_full(motions, "park").X[:3, :3]
        X_rot = solve_in_turned_frame(G, C, pairs, start, name)
    except HandEyeError:
        return solution, near
    before = motion_residuals(motions, solution.X)[0]
    after = motion_residuals(motions, X_rot)[0]
    # On a misfit, the turned frame must explain the motions (a wrong setup fits in no frame).
    fits = explain_misfit(G, C, X_rot, name) is None
    if np.mean(after * after) >= np.mean(before * before) or (misfit and not fits):
        return solution, near
    angle = np.degrees(geo.rotation_angle(solution.X[None, :3, :3])[0])
    return Solution(X_rot, solution.extras), (
        f"{name.title()}'s method was near its singular point (X rotates by about "
        f"{np.degrees(geo.rotation_angle(X_rot[None, :3, :3])[0]):.1f} deg, where tan(theta/2) is "
        f"infinite; its direct answer rotates by {angle:.1f} deg): solved in a camera frame turned "
        "by Park's estimate instead, where it is regular; cv2.calibrateHandEye and "
        "calibrateHandEye return the direct answer")


def _diagnostics(result: HandEyeResult, G, C, name, setup) -> list[str]:
    """motion_diagnostics, with the misfit line replaced by its probable cause."""
    # The diagnostics' fit check fills the result's residual cache instead of its own copy.
    notes = motion_diagnostics(result._motions, result.X, name, residuals=result._ensure_residuals)
    for k, line in enumerate(notes):
        if line.startswith("X does not fit the motions"):
            cause = explain_misfit(G, C, result.X, name, api="pythonic", setup=setup)
            if cause is not None:
                notes[k] = cause
    # What the solver itself found worth saying (e.g. starts that end in different minima).
    return notes + [line for line in result.extras.get("notes", ()) if line not in notes]


def _calibrate_selected(G, C, motions: PoseMotions, select, name, setup, options,
                        random_state=None) -> HandEyeResult:
    """``calibrate_hand_eye(select=...)``: choose motions, then calibrate on them alone.

    ``G`` are the poses as the solvers take them (base2gripper for eye-to-hand), ``motions`` the
    candidate pairs; see :func:`calibrate_hand_eye` for what is kept and reported.
    """
    from .solvers import MAX_MATERIALISED_MOTIONS

    if isinstance(select, str):
        estimator = make_selector(select, random_state=random_state)
    elif callable(getattr(select, "fit", None)) and callable(getattr(select, "get_support", None)):
        if random_state is not None:
            raise InvalidInputError("random_state is for a named selector (select='ransac'); a "
                                    "selector instance takes its own (e.g. DualQuaternionRANSAC(random_state=0))")
        estimator = select
    else:
        raise InvalidInputError(f"select={select!r}; expected None, one of {selector_names()}, or "
                                "a selector instance with fit(A, B) and get_support() "
                                "(DualQuaternionRANSAC, VectorQuantizationSelector)")
    kind = select if isinstance(select, str) else selector_label(estimator)

    # The selectors take explicit motions in the user's length unit (so that a threshold given
    # to an instance means what the user measured): materialise and undo the normalisation.
    A, B = motions.materialise(MAX_MATERIALISED_MOTIONS)
    A[:, :3, 3] *= motions.length_scale
    B[:, :3, 3] *= motions.length_scale
    candidates = motions.pairs.index_pairs()
    m, n = len(candidates), len(G)
    estimator.fit(A, B)
    support = np.asarray(estimator.get_support(), dtype=bool).reshape(-1)
    if support.shape != (m,):
        raise InvalidInputError(f"select: get_support() has shape {support.shape}; expected ({m},), "
                                "one flag per motion given to fit")
    robust = hasattr(estimator, "inlier_mask_")
    outlier_poses = np.zeros(0, dtype=np.intp)
    if robust:
        # An inlier/outlier verdict: a bad pose spoils every motion it takes part in, so a
        # pose most of whose motions are outliers (outliers.outlier_poses, which discounts the
        # motions of poses already flagged from their partners) is dropped with all its
        # motions, chance inliers included.
        outlier_poses = np.flatnonzero(flag_outlier_poses(candidates, support, n))
        support = support & ~np.isin(candidates, outlier_poses).any(axis=1)
    chosen = candidates[support]
    if len(chosen) < 2:
        raise DegenerateMotionError(
            f"select={kind!r} kept {len(chosen)} of {m} motions; at least 2 motions with "
            "non-parallel rotation axes are needed to determine X")

    report = PoseMotions(G, C, chosen)
    used = np.unique(chosen)
    if get_method(name).kind is Kind.POSES:
        # Absolute-pose methods use every pose they are given: give them only the kept poses.
        # The pair differences are the same, so the normalised unit (and extras) are too.
        solving = PoseMotions(G[used], C[used], np.searchsorted(used, chosen))
    else:
        solving = report
    solving_G = G[used] if solving is not report else G
    solving_C = C[used] if solving is not report else C
    solving_pairs = solving.pairs.index_pairs()
    solution, note = _solve_regular(solving, solving_G, solving_C, solving_pairs, name, options)
    X = solution.X
    record = {"method": kind, "n_candidates": m, "inlier_pairs": chosen,
              "outlier_poses": [int(p) for p in outlier_poses], "used_poses": used,
              "estimator": estimator}
    if robust:
        record["n_trials"] = getattr(estimator, "n_trials_", None)
        dropped = (f"dropped poses {record['outlier_poses']}, most of whose motions are outliers"
                   if len(outlier_poses) else "no pose dropped")
        which = "the dual-quaternion RANSAC's" if kind == "ransac" else "the selector's"
        line = (f"selection ({kind}): calibrated on {len(chosen)} of {m} motions, {which} "
                f"inliers; {dropped}")
    else:
        how = "one per cluster of rotation axes, " if kind == "vq" else ""
        line = (f"selection ({kind}): calibrated on {len(chosen)} of {m} motions, {how}from "
                f"{len(used)} of {n} poses")
    extras = dict(solution.extras, selection=record)
    result = HandEyeResult(X=X, method=name, setup=setup, n_motions=len(chosen), extras=extras,
                           _motions=report)
    result.diagnostics = (_diagnostics(result, G[used], C[used], name, setup) + ([note] if note else [])
                          + [line])
    return result


def solve_axxb(A: ArrayLike, B: ArrayLike, *, method: str | int = "park", **options: Any) -> np.ndarray:
    """Solve ``A_i X = X B_i`` for X from relative motions.

    Parameters
    ----------
    A, B : array_like, shape (n, 4, 4)
        Corresponding motions (gripper and camera for eye-in-hand), at least 2 with
        non-parallel rotation axes.
    method : str or int

    Returns
    -------
    X : ndarray, shape (4, 4)
    """
    name = method_name(method)
    A = as_transform_batch(A, "A")
    B = as_transform_batch(B, "B")
    if get_method(name).kind is Kind.SETS:
        # Unordered sets: no correspondence, lengths may differ.
        _require_motions(len(A), "A", 2)
        _require_motions(len(B), "B", 2)
        return solve_sets(A, B, name, **options)
    check_pose_count({"A": len(A), "B": len(B)}, minimum=0)
    _require_motions(len(A), "A and B", 2)
    return solve_full(PoseMotions.from_motions(A, B), name, **options).X


def _require_motions(m: int, name: str, minimum: int) -> None:
    # Too few motions is data that cannot determine X, not malformed input.
    if m < minimum:
        raise DegenerateMotionError(
            f"{name}: at least {minimum} motions with non-parallel rotation axes are needed to "
            f"determine X; got {m}"
        )
