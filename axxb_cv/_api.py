"""The pythonic entry points: :func:`calibrate_hand_eye` and :func:`solve_axxb`."""
from __future__ import annotations

import inspect
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike

from . import geometry as geo
from ._validation import as_pairs, as_transform_batch, check_pose_count
from ._consistency import explain_misfit, solve_in_turned_frame, half_turn_singularity_note
from .registry import Kind, get_method, method_name
from ._diagnostics import failure_notes, motion_diagnostics, probable_cause, translation_notes
from ._input_mistakes import INCONSISTENT_PREFIX
from .errors import DegenerateMotionError, HandEyeError, HandEyeWarning, InvalidInputError
from ._warning_context import warn
from ._motions import PoseMotions
from ._outliers import outlier_poses as flag_outlier_poses
from ._residuals import ResidualSummary, motion_residuals
from .selectors import make_selector, selector_label, selector_names
from .solvers import Solution, solve_full, solve_sets

__all__ = ["HandEyeResult", "calibrate_hand_eye", "solve_axxb", "SCALE_METHODS"]

_SETUPS = ("eye_in_hand", "eye_to_hand")
#: The methods that estimate the camera's length scale with X (``estimate_scale=True``):
#: Andreff's scaled linear form, and maximum likelihood (which needs absolute poses).
SCALE_METHODS = ("andreff", "maximum_likelihood")


@dataclass(eq=False)
class HandEyeResult(ResidualSummary):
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
    scale, scale_std : float or None
        With ``estimate_scale=True``: the camera's length scale and its standard error (see
        the properties); None otherwise.
    undetermined : list of str
        What the motions did not determine, in plain words, e.g. "translation along the
        gripper's z axis (the robot's rotation axis)"; ``[]`` for a general robot.  For a
        robot that rotates about one axis only or only translates, those components of X come
        from ``X_prior`` (or a stated convention) and :attr:`covariance` gives them infinite
        variance; ``extras["restricted"]`` holds the
        :class:`~axxb_cv.restricted_motions.RestrictedCalibration`.

    Notes
    -----
    With an estimated scale the residuals, diagnostics and covariance are those of the
    camera's translations divided by ``scale``: the robot's length unit throughout.
    """

    X: np.ndarray
    method: str
    setup: str
    n_motions: int
    diagnostics: list = field(default_factory=list)
    extras: dict = field(default_factory=dict)
    undetermined: list = field(default_factory=list)
    _motions: PoseMotions | None = field(default=None, repr=False)
    _residuals: tuple | None = field(default=None, repr=False)
    _covariance: np.ndarray | None = field(default=None, repr=False)
    _scale_std: float | None = field(default=None, repr=False)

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
    def covariance(self) -> np.ndarray:
        """Covariance (6, 6) of X's right perturbation ``X exp(xi)``, ``xi = [omega, v]``.

        ``omega`` in radians, ``v`` in the input's length unit; computed on first access by
        :func:`axxb_cv.uncertainty.covariance` (see there for the model and its limits).
        """
        if self._covariance is None:
            if self.scale is not None and "covariance" not in self.extras:
                self._scale_uncertainty()
            else:
                from .uncertainty import covariance
                self._covariance = covariance(self._motions, self.X, self.method, self.extras)
        return self._covariance

    @property
    def scale(self) -> float | None:
        """The camera's length scale ``lambda`` estimated with X (``estimate_scale=True``), else None.

        The camera's length unit per the robot's: the camera measures ``t_eye = lambda t``
        for a length ``t`` in the robot's unit (1000 for a camera in millimetres and a robot in
        metres; a monocular sensor's arbitrary scale).  X is in the robot's unit.
        """
        value = self.extras.get("scale")
        return None if value is None else float(value)

    @property
    def scale_std(self) -> float | None:
        """Standard error of :attr:`scale` (same unit), or None without a scale.

        Maximum likelihood: from its Fisher information (``extras["scale_std"]``).  Andreff:
        from the covariance model of :mod:`axxb_cv.uncertainty` with the scale as a seventh
        parameter, which counts each pose's noise once however many motions share it
        (``extras["scale_std"]`` is the solver's own figure, which treats the motions as
        independent and so is too small on all pairs of a recording, increasingly so with
        more poses).
        """
        if self.scale is None:
            return None
        if "covariance" in self.extras:
            return float(self.extras["scale_std"])
        if self._scale_std is None:
            self._scale_uncertainty()
        return self._scale_std

    def _scale_uncertainty(self) -> None:
        """X's covariance marginalised over the scale, and the scale's standard error."""
        from .uncertainty import scale_covariance
        joint = scale_covariance(self._motions, self.X, self.method, self.scale)
        self._covariance = joint[:6, :6].copy()
        self._scale_std = float(np.sqrt(max(joint[6, 6], 0.0)))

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
                + ("" if self.scale is None else f"scale={self.scale:.6g}, ")
                + f"diagnostics={len(self.diagnostics)})")


def calibrate_hand_eye(T_gripper2base: ArrayLike, T_target2cam: ArrayLike, *,
                       method: str | int = "maximum_likelihood",
                       setup: Literal["eye_in_hand", "eye_to_hand"] = "eye_in_hand",
                       pairs: str | ArrayLike = "all", select: str | Any | None = None,
                       random_state: int | np.random.Generator | None = None,
                       estimate_scale: bool = False, X_prior: ArrayLike | None = None,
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
    estimate_scale : bool, default False
        True (methods :data:`SCALE_METHODS`: ``"andreff"``, ``"maximum_likelihood"``)
        estimates the camera's length scale with X, for a sensor whose translations are known
        only up to a factor (monocular visual odometry, structure from motion:
        ``t_eye = lambda t_true``); X is then in the robot's unit and ``result.scale``,
        ``result.scale_std`` give ``lambda``.
    X_prior : array_like, shape (4, 4), optional
        A nominal X (from CAD or a ruler), used only where the motions cannot determine X.  A
        robot that rotates its tool about one axis only (SCARA, palletising and pick-and-place
        arms) leaves X's translation along that axis undetermined, a gantry that only
        translates all of X's translation: for such motions the general methods cannot
        solve, and X's determined components are estimated by maximum likelihood on the
        absolute poses (:func:`axxb_cv.restricted_motions.calibrate_restricted`), the
        undetermined translation taken from ``X_prior`` (its rotation is not used), and
        ``result.undetermined`` names what was not determined.  Without ``X_prior`` the
        undetermined translation is zero, which a warning states.  General motions ignore it.
    **options
        The method's own options (e.g. ``loss="huber"`` for ``"nonlinear"``); an unknown one
        raises.

    Returns
    -------
    HandEyeResult
        Every diagnostic (except the selection summary) is also issued as a
        :class:`~axxb_cv.errors.HandEyeWarning`: gripper and camera lengths in different
        units (with the factor), small rotations, near-parallel axes, motions whose rotation
        angles disagree so that no X fits (rotations built from degrees or Euler angles, poses
        paired out of order or shifted, different recordings), outlier poses, and an X that
        does not fit consistent angles (the setup, inverted poses); each names its probable
        causes.  A right call gives none.

    Raises
    ------
    InvalidInputError
        For malformed poses, an unknown ``setup``, ``pairs`` or ``select``, or
        ``estimate_scale=True`` with a method that cannot estimate a scale.
    DegenerateMotionError
        When the (selected) motions cannot determine X (or, with ``estimate_scale``, the
        scale: e.g. motions that all rotate about one point).

    Notes
    -----
    With ``select`` and ``estimate_scale``, the selector sees the camera's translations
    divided by the scale the motions' screw invariants give
    (:func:`axxb_cv._diagnostics.screw_scale`), so that its thresholds compare like with like;
    the method then estimates the scale on the kept motions.
    """
    name = method_name(method)
    options = _scale_option(name, dict(options, estimate_scale=True) if estimate_scale else options,
                            poses=True)
    if setup not in _SETUPS:
        raise InvalidInputError(f"setup={setup!r}; expected one of {_SETUPS}")
    if get_method(name).takes_setup:
        options = dict(options, setup=setup)
    G = G_input = as_transform_batch(T_gripper2base, "T_gripper2base")
    C = as_transform_batch(T_target2cam, "T_target2cam")
    check_pose_count({"T_gripper2base": len(G), "T_target2cam": len(C)}, minimum=3)
    if X_prior is not None:
        X_prior = _as_single_transform(X_prior, "X_prior")
    if setup == "eye_to_hand":
        G = geo.se3_inverse(G)  # base2gripper, OpenCV's eye-to-hand rule
    pair_index = as_pairs(pairs, len(G))
    dense = isinstance(pairs, str) and pairs == "all"
    # The poses become motions once: the selection, the solve, the unit conversion and the
    # diagnostics take this object or one derived from it (PoseMotions.with_pairs, ...).
    motions = PoseMotions(G, C, None if dense else pair_index)
    if select is not None:
        result = _calibrate_selected(motions, select, name, setup, options, random_state)
    else:
        try:
            solution, note = _solve_regular(motions, name, options)
        except DegenerateMotionError as exc:
            restricted = _restricted_result(G_input, C, motions, pairs, name, setup, X_prior)
            if restricted is not None:
                for line in restricted.diagnostics:
                    warn(line, HandEyeWarning, stacklevel=2)
                return restricted
            notes = failure_notes(motions, *motions.t_input, api="pythonic", setup=setup,
                                  names=("T_gripper2base", "T_target2cam"))
            if not notes:
                raise
            raise DegenerateMotionError("; ".join([str(exc)] + notes)) from exc
        motions = _in_robot_unit(motions, solution.extras)
        result = HandEyeResult(X=solution.X, method=name, setup=setup, n_motions=motions.n_motions,
                               extras=solution.extras, _motions=motions)
        result.diagnostics = _diagnostics(result, motions, name, setup) + ([note] if note else [])
    for line in result.diagnostics:
        if not line.startswith("selection ("):
            warn(line, HandEyeWarning, stacklevel=2)
    return result


def _as_single_transform(T, name: str) -> np.ndarray:
    """One validated (4, 4) rigid transform."""
    T = np.asarray(T, dtype=float)
    if T.shape != (4, 4):
        raise InvalidInputError(f"{name} has shape {T.shape}; expected one (4, 4) transform")
    return as_transform_batch(T[None], name)[0]


def _restricted_result(G, C, motions: PoseMotions, pairs, name: str, setup: str,
                       X_prior) -> HandEyeResult | None:
    """X from a robot that rotates about one axis only or only translates, or None.

    None when the motions are of neither class (the general solvers' error then stands).
    ``G`` are the gripper2base poses as given, ``motions`` those the general solver refused.
    """
    from .restricted_motions import calibrate_restricted

    try:
        fit = calibrate_restricted(G, C, setup=setup, X_prior=X_prior, pairs=pairs)
    except HandEyeError:
        return None
    what = "rotate about one axis only" if fit.kind == "single_axis" else "only translate"
    notes = []
    if name != "maximum_likelihood":
        notes.append(f"the robot's motions {what}, which {name!r} cannot solve: X is the maximum-"
                     "likelihood estimate of what they determine (axxb_cv.restricted_motions)")
    if X_prior is None:
        notes.append(f"the robot's motions {what}: {'; '.join(fit.undetermined)} "
                     f"{'is' if len(fit.undetermined) == 1 else 'are'} not determined by them - "
                     f"{fit.convention}; pass X_prior=... (a nominal X from CAD or a ruler) to "
                     "take it from there")
    notes += list(fit.weak)
    extras = {"Y": fit.Y, "restricted": fit, "motion_class": fit.kind,
              "null_directions": fit.null_directions}
    result = HandEyeResult(X=fit.X, method=name, setup=setup, n_motions=motions.n_motions,
                           extras=extras, undetermined=list(fit.undetermined), _motions=motions,
                           _covariance=fit.covariance)
    result.diagnostics = notes
    return result


def _scale_option(name: str, options: dict, poses: bool) -> dict:
    """``options`` checked for ``estimate_scale``: refused, with the methods that have it, for a
    method that cannot estimate a scale; dropped when False for such a method (the default
    of every method)."""
    if "estimate_scale" not in options:
        return options
    spec = get_method(name)
    parameter = inspect.signature(spec.load()).parameters.get("estimate_scale")
    supported = (spec.kind is not Kind.SETS and parameter is not None
                 and parameter.kind is inspect.Parameter.KEYWORD_ONLY)
    if supported:
        return options
    if not options["estimate_scale"]:
        return {k: v for k, v in options.items() if k != "estimate_scale"}
    able = [m for m in SCALE_METHODS if poses or get_method(m).kind is not Kind.POSES]
    where = "" if poses else " from relative motions (maximum_likelihood needs absolute poses: calibrate_hand_eye)"
    raise InvalidInputError(
        f"estimate_scale=True: method {name!r} cannot estimate the camera's length scale; the "
        f"methods that can{where}: {', '.join(able)}")


# Options and extras of the scale methods that are lengths of the camera (its noise), which
# :func:`_solve_scaled` converts between the camera's unit and the prescaled one.
_EYE_LENGTH_OPTIONS = ("translation_noise",)
_EYE_COVARIANCE_OPTIONS = ("camera_covariance", "pose_covariances")


def _solve_scaled(motions: PoseMotions, name, options) -> Solution:
    """:func:`solve_full` with ``estimate_scale=True``, on the camera's translations prescaled.

    The camera's translations are first divided by the scale the motions show
    (:func:`_screw_prescale`), so that the solver starts from (nearly) consistent units:
    maximum likelihood starts from closed forms, which assume them, and one of its starts far
    from the right scale can end in another minimum.  The solver then estimates the remaining
    factor; it is multiplied back, and so are the camera's noise lengths among the options
    (given in the camera's unit) and the extras.  Noise-free data give the same answer either
    way.
    """
    lam0 = _screw_prescale(motions)
    opts = dict(options)
    for key in _EYE_LENGTH_OPTIONS:
        if opts.get(key) is not None:
            opts[key] = float(opts[key]) / lam0
    D = np.array([1.0] * 3 + [1.0 / lam0] * 3)
    for key in _EYE_COVARIANCE_OPTIONS:
        if opts.get(key) is not None:
            opts[key] = np.asarray(opts[key], dtype=float) * D[:, None] * D
    solution = solve_full(motions.with_camera_scaled(lam0), name, **opts)
    extras = dict(solution.extras)
    for key in ("scale", "scale_std"):
        if key in extras:
            extras[key] = float(extras[key]) * lam0
    if "camera_covariance" in extras:
        extras["camera_covariance"] = np.asarray(extras["camera_covariance"]) / D[:, None] / D
    if "noise" in extras:
        rot, trans = extras["noise"]
        extras["noise"] = (rot, float(trans) * lam0)
    return Solution(solution.X, extras)


def _screw_prescale(motions: PoseMotions) -> float:
    """The camera's scale seen in the motions, to bring its translations to the robot's unit
    before a selector compares them or a scale method starts (:func:`_solve_scaled`).

    From the screw invariants when they determine it (:func:`axxb_cv._diagnostics.screw_scale`:
    robust to a minority of bad poses); else the ratio of the RMS position changes between
    consecutive poses, ``|u_(i+1) - u_i|`` over ``|t_G,(i+1) - t_G,i|`` (the motions'
    translation lengths); 1 when a side does not move.
    """
    from ._diagnostics import screw_scale
    estimate = screw_scale(motions)
    if estimate is not None and estimate.determined:
        return estimate.factor
    ra = float(np.sqrt(np.mean(np.sum(np.diff(motions.tG, axis=0) ** 2, axis=1))))
    rb = float(np.sqrt(np.mean(np.sum(np.diff(motions.u, axis=0) ** 2, axis=1))))
    return rb / ra if ra > 0 and rb > 0 else 1.0


def _in_robot_unit(motions: PoseMotions, extras: dict) -> PoseMotions:
    """The motions with the camera's translations divided by an estimated scale
    (``extras["scale"]``), so that X fits them; unchanged without one."""
    scale = extras.get("scale")
    return motions if scale is None else motions.with_camera_scaled(scale)


# Options with one entry per pose (first axis), which follow a selection of the poses.
_PER_POSE_OPTIONS = ("pose_covariances", "robot_error_modes")


def _options_of_poses(options: dict, used: np.ndarray, n: int) -> dict:
    """``options`` with the per-pose ones restricted to the poses ``used`` of ``n``."""
    out = dict(options)
    for key in _PER_POSE_OPTIONS:
        if out.get(key) is None:
            continue
        value = np.asarray(out[key], dtype=float)
        if value.ndim == 0 or value.shape[0] != n:
            raise InvalidInputError(f"{key} must have one entry per pose ({n} on the first axis), "
                                    f"got shape {value.shape}")
        out[key] = value[used]
    return out


def _solve_regular(motions: PoseMotions, name, options):
    """:func:`solve_full`, and for Tsai near its singular point a regular re-solve.

    Returns the solution and a diagnostic line (or None).  Tsai's parameterisation is
    singular when X rotates by 180 deg; there the pythonic entry re-solves Tsai's equations in
    a camera frame turned by Park's estimate (:func:`consistency.solve_in_turned_frame`), where
    X is near the identity, and keeps that answer when it fits the motions better.
    """
    if options.get("estimate_scale"):
        return _solve_scaled(motions, name, options), None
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
        X_rot = solve_in_turned_frame(motions, start, name)
        return Solution(X_rot, {}), (
            f"{name.title()}'s method is singular here (X rotates by 180 deg, where tan(theta/2) is "
            "infinite): solved in a camera frame turned by Park's estimate instead, where it is "
            "regular; cv2.calibrateHandEye and calibrateHandEye raise")
    near = half_turn_singularity_note(solution.X[:3, :3], name)
    G, C = motions.T_gripper2base, motions.T_target2cam
    misfit = explain_misfit(G, C, solution.X, name) is not None
    if near is None and not misfit:
        return solution, None
    try:
        start = solve_full(motions, "park").X[:3, :3]
        X_rot = solve_in_turned_frame(motions, start, name)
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


def _diagnostics(result: HandEyeResult, poses: PoseMotions, name, setup) -> list[str]:
    """motion_diagnostics, with the misfit line replaced by its probable cause.

    ``poses`` are the motions of the poses the solve used (the camera's translations in the
    robot's unit), over any pairs: the translation and cause checks pick their own pairs.
    """
    G, C = poses.T_gripper2base, poses.T_target2cam
    # The diagnostics' fit check fills the result's residual cache instead of its own copy.
    notes = motion_diagnostics(result._motions, result.X, name, residuals=result._ensure_residuals)
    if not any(line.startswith(("unit mismatch", "X does not fit", INCONSISTENT_PREFIX))
               for line in notes):
        # Rotations that fit, units that agree: do the translations close? (motion_diagnostics
        # has run the unit test.)
        notes += translation_notes(poses, *poses.t_input, result.X, units=False)
    for k, line in enumerate(notes):
        if line.startswith(("X does not fit the motions:", INCONSISTENT_PREFIX)):
            cause = probable_cause(G, C, result.X, name, api="pythonic", setup=setup,
                                   names=("T_gripper2base", "T_target2cam"),
                                   robot_inverted=setup == "eye_to_hand")
            if cause is not None:
                notes[k] = cause
    # What the solver itself found worth saying (e.g. starts that end in different minima).
    return notes + [line for line in result.extras.get("notes", ()) if line not in notes]


def _calibrate_selected(motions: PoseMotions, select, name, setup, options,
                        random_state=None) -> HandEyeResult:
    """``calibrate_hand_eye(select=...)``: choose motions, then calibrate on them alone.

    ``motions`` are the candidate pairs of the poses as the solvers take them (base2gripper
    for eye-to-hand); see :func:`calibrate_hand_eye` for what is kept and reported.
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
    if options.get("estimate_scale"):
        # The selector's translation thresholds must compare like with like: the camera's
        # translations in the robot's unit, by the scale of the screw invariants (robust to
        # the outliers the selector is there to find).
        B[:, :3, 3] /= _screw_prescale(motions)
    candidates = motions.pairs.index_pairs()
    m, n = len(candidates), motions.n_poses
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

    report = motions.with_pairs(chosen)
    used = np.unique(chosen)
    # The kept poses alone, over the kept pairs: the pair differences are those of `report`,
    # so the normalised unit (and extras) are too.
    kept = motions.of_poses(used, np.searchsorted(used, chosen))
    if get_method(name).kind is Kind.POSES:
        # Absolute-pose methods use every pose they are given: give them only the kept poses.
        solving = kept
        options = _options_of_poses(options, used, n)
    else:
        solving = report
    solution, note = _solve_regular(solving, name, options)
    report = _in_robot_unit(report, solution.extras)
    kept = _in_robot_unit(kept, solution.extras)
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
    result.diagnostics = (_diagnostics(result, kept, name, setup) + ([note] if note else [])
                          + [line])
    return result


def solve_axxb(A: ArrayLike, B: ArrayLike, *, method: str | int = "park",
               estimate_scale: bool = False, return_scale: bool = False, **options: Any):
    """Solve ``A_i X = X B_i`` for X from relative motions.

    Parameters
    ----------
    A, B : array_like, shape (n, 4, 4)
        Corresponding motions (gripper and camera for eye-in-hand), at least 2 with
        non-parallel rotation axes.
    method : str or int
    estimate_scale : bool, default False
        True (``method="andreff"``, Andreff's scaled form; the other method that has it,
        maximum likelihood, needs absolute poses) treats B's translations as ``lambda`` times
        what the unit of A gives (a monocular sensor): X is then in A's unit, and ``lambda``
        is what ``return_scale=True`` returns.
    return_scale : bool, default False
        With ``estimate_scale=True``: return ``(X, scale, scale_std)`` instead of X alone.
    **options
        The method's own options.

    Returns
    -------
    X : ndarray, shape (4, 4)
    scale : float
        Only with ``return_scale``: ``lambda``, B's length unit per A's (``t_B = lambda
        t_true``).
    scale_std : float
        Only with ``return_scale``: its standard error from the residual variance of the
        translation equations, the motions taken as independent (right for independent
        motions; for the motions of all pairs of a recording, which share poses, use
        ``calibrate_hand_eye(..., estimate_scale=True).scale_std``).

    Raises
    ------
    InvalidInputError
        For malformed motions, ``estimate_scale=True`` with a method that cannot estimate a
        scale, or ``return_scale`` without ``estimate_scale=True``.
    DegenerateMotionError
        When the motions cannot determine X (or the scale).
    """
    name = method_name(method)
    options = _scale_option(name, dict(options, estimate_scale=True) if estimate_scale else options,
                            poses=False)
    if return_scale and not options.get("estimate_scale"):
        raise InvalidInputError("return_scale=True needs estimate_scale=True (there is no scale to "
                                "return otherwise)")
    A = as_transform_batch(A, "A")
    B = as_transform_batch(B, "B")
    if get_method(name).kind is Kind.SETS:
        # Unordered sets: no correspondence, lengths may differ.
        _require_motions(len(A), "A", 2)
        _require_motions(len(B), "B", 2)
        return solve_sets(A, B, name, **options)
    check_pose_count({"A": len(A), "B": len(B)}, minimum=0)
    _require_motions(len(A), "A and B", 2)
    solution = solve_full(PoseMotions.from_motions(A, B), name, **options)
    if return_scale:
        return solution.X, float(solution.extras["scale"]), float(solution.extras["scale_std"])
    return solution.X


def _require_motions(m: int, name: str, minimum: int) -> None:
    # Too few motions is data that cannot determine X, not malformed input.
    if m < minimum:
        raise DegenerateMotionError(
            f"{name}: at least {minimum} motions with non-parallel rotation axes are needed to "
            f"determine X; got {m}"
        )
