"""Cross-check: X from realigned pairs against X from the correspondence-free batch method.

The realigned pairs rest on three assumptions that nothing inside a solver can test: the
time offset, the eye convention (target2cam or cam2target) and the data itself.  The batch
method of Ackerman & Chirikjian (the review, section 3.8, eqs. 47-66; ``axxb_cv.solve_axxb(A, B,
method="batch")``) needs none of the pairing: it compares the *distributions* of the hand's
motions and of the eye's motions, ``{A} = X {B} X^-1`` as sets, through their means and
covariances on SE(3).  When the two answers agree, the pairing is consistent with the raw
streams; when they disagree, something in the pairing is wrong, and :func:`crosscheck` says
so loudly and names the likely causes.

The batch side's motion sets
----------------------------
Each stream on its own is resampled on a uniform grid of its own clock (its own step, its
own phase: no sample of one stream is related to a sample of the other), and gives its
windowed motions over ``window`` seconds: ``A(t) = inv(G(t + w)) G(t)`` from the hand
(gripper2base; base2gripper for eye-to-hand) and ``B(t) = C(t + w) inv(C(t))`` from the eye
(target2cam), the motions ``A_ij = inv(G_j) G_i``, ``B_ij = C_j inv(C_i)``.  The
uniform grids make each set an equal-weight quadrature of the same stretch of motion, which
is what the batch equations need: sampled at the raw timestamps, randomly dropped samples
would weigh the stretches around them less in one set than in the other, and the
covariances' eigenvectors, hence the batch rotation, follow that weighting.  The offset
``delta`` is used only to restrict both sets to the time span both streams cover and to
remove the other stream's gaps from each, never to pair motions: an error of ``e`` seconds
in ``delta`` changes each set by a fraction ``e / span``.  The batch method then sees two
unordered sets of different sizes.

Agreement
---------
``agree`` is True when all three hold:

1. the batch method found X (it raises on sets that are too symmetric, too noisy or not
   related by conjugation, e.g. with the wrong eye convention);
2. the two X are within ``rotation_tolerance_deg`` and ``translation_tolerance``; by default
   ``clip(3 * rms, 2 deg, 5 deg)`` in rotation and ``3 * rms`` in translation, with ``rms``
   the pairs' RMS residuals on the check motions (below).  The floor of 2 deg allows for the
   batch method's own error on real data, which is far larger than the pairs' (it rests on
   the sets' means and covariances, which a tracker's noise and the window's length bias);
   the cap of 5 deg keeps a bad fit from loosening the test;
3. the pairs are self-consistent: their rotation angles correlate (Pearson r >= 0.9; the
   angles of ``A`` and ``B`` must agree whatever X is and whatever the eye convention, so
   a low r means the pairing in time is wrong), and X fits them to within ``FIT_RATIO``
   times their angle mismatch (when the angles agree and X still does not fit, the poses
   are in the wrong convention or setup).

What it does not catch: an offset error of a few tens of milliseconds, small enough for the
paired motions to still correspond, biases X (by about the angle the streams turn in that
time) while every criterion still holds; the time offset's own ``std_error`` and ``score``
are the check for that.

The check motions are the pairs' own windowed motions: each pair with the first pair at
least ``window`` seconds later.

An eye whose length scale was estimated with X (``estimate_scale=True``: its translations are
``scale`` times the hand's unit) is checked with its translations divided by that scale, on
both sides: X is in the hand's unit, and so are then the batch method's motions, the check
motions and the translation tolerance.

Clock drift
-----------
The check also asks whether the clocks drift more than the pairs' clock model says
(:func:`axxb_cv.association._clock.check_drift`: the offsets of the first and the last
segment of the recording, against the model's): a drift that a single offset ignores
leaves the middle of the recording well paired and its ends off by up to half the drift,
which the criteria above, dominated by the well-paired majority, can miss.  It does not
change ``agree``; it adds a warning to ``warnings`` ("the clocks drift by about N ppm",
and the option of the drift model) and its figures to ``drift``.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from axxb_cv import geometry as geo
from axxb_cv._api import solve_axxb
from axxb_cv.errors import DegenerateMotionError, InvalidInputError

from axxb_cv.invariants import screw_invariants
from .options import hint, hinted, library_only
from axxb_cv.streams import PoseStream, check_eye_convention, eye_to_target2cam

from ._clock import DriftCheck, check_drift
from ._realign import Realignment
from ._time_offset import CHANNELS, _check_stream

__all__ = ["CrossCheck", "crosscheck", "crosscheck_streams", "DEFAULT_WINDOW", "MAX_BATCH_MOTIONS", "FIT_RATIO"]

#: Window (seconds) of the batch side's motions: short windows give motions that a noisy
#: tracker's noise swamps (the batch method needs motions well above the noise), long ones
#: spread the sets too far for the SE(3) mean; one second sits between the two.
DEFAULT_WINDOW = 1.0
#: Motions per set at most (the grid step grows beyond a stream's period to respect it).
MAX_BATCH_MOTIONS = 20_000
#: X "does not fit" the pairs when their RMS rotation residual exceeds this many times the
#: RMS mismatch of their rotation angles (and 2 deg); the rule of axxb_cv's diagnostics.
FIT_RATIO = 10.0
_FIT_MIN_DEG = 2.0
_ROT_TOL_FLOOR_DEG, _ROT_TOL_CAP_DEG = 2.0, 5.0
_TOL_FACTOR = 3.0
# Pearson r of the paired motions' angles below this: the pairing itself is suspect.
_ANGLE_CORRELATION_MIN = 0.9


@dataclass(eq=False)
class CrossCheck:
    """X from the pairs against X from the batch method on the unpaired streams.

    Attributes
    ----------
    X_pairs : ndarray, shape (4, 4)
        X from the realigned pairs.
    X_batch : ndarray, shape (4, 4) or None
        X from the batch method on the unpaired streams; None when it failed.
    rotation_deviation_deg : float or None
        Angle of ``R_pairs^T R_batch`` in degrees (None when the batch method failed).
    translation_deviation : float or None
        ``|t_pairs - t_batch|`` in the streams' length unit.
    rotation_tolerance_deg, translation_tolerance : float
        The tolerances of ``agree`` (see the module notes).
    agree : bool
        True when the batch method succeeded, the deviations are within the tolerances
        and the pairs are self-consistent.
    verdict : str
        One plain-language paragraph; when ``agree`` is False it starts with
        "DISAGREE" or "CANNOT CROSS-CHECK" and names the likely causes.
    likely_causes : list of str
        Ordered, most likely first, from ``"eye_convention"``, ``"time_offset"``,
        ``"data"``; empty when the check agrees.
    batch_error : str or None
        Why the batch method failed, if it did.
    pairs_consistent : bool
        The paired angles correlate and X fits the paired motions (criterion 3 of the
        module notes).
    pair_angle_rms_deg : float
        RMS of ``theta_A - theta_B`` over the check motions: X-free, noise plus pairing error.
    pair_angle_correlation : float
        Pearson r of ``theta_A`` and ``theta_B`` over the check motions.
    pair_fit_rms_deg, pair_fit_rms_translation : float
        RMS rotation and translation residuals of ``X_pairs`` on the check motions.
    n_hand_motions, n_eye_motions : int
        Sizes of the batch method's two sets.
    window : float
        Window of the batch side's motions (seconds).
    drift : DriftCheck or None
        The offsets at the start and the end of the recording against the pairs' clock
        model (module notes); None when not checked, or the recording is too short.
    warnings : list of str
        What the check found beside the verdict: drift that the clock model ignores.
    """

    X_pairs: np.ndarray
    X_batch: np.ndarray | None
    rotation_deviation_deg: float | None
    translation_deviation: float | None
    rotation_tolerance_deg: float
    translation_tolerance: float
    agree: bool
    verdict: str
    likely_causes: list = field(default_factory=list)
    batch_error: str | None = None
    pairs_consistent: bool = True
    pair_angle_rms_deg: float = float("nan")
    pair_angle_correlation: float = float("nan")
    pair_fit_rms_deg: float = float("nan")
    pair_fit_rms_translation: float = float("nan")
    n_hand_motions: int = 0
    n_eye_motions: int = 0
    window: float = DEFAULT_WINDOW
    drift: DriftCheck | None = None
    warnings: list = field(default_factory=list)

    def to_dict(self) -> dict:
        """The JSON-ready summary (``X`` as nested lists; None for what is missing)."""
        def fl(x):
            return None if x is None else float(x)
        return {
            "agree": bool(self.agree),
            "rotation_deviation_deg": fl(self.rotation_deviation_deg),
            "translation_deviation": fl(self.translation_deviation),
            "rotation_tolerance_deg": float(self.rotation_tolerance_deg),
            "translation_tolerance": float(self.translation_tolerance),
            "verdict": self.verdict,
            "likely_causes": list(self.likely_causes),
            "batch_error": self.batch_error,
            "pairs_consistent": bool(self.pairs_consistent),
            "pair_angle_rms_deg": float(self.pair_angle_rms_deg),
            "pair_angle_correlation": float(self.pair_angle_correlation),
            "pair_fit_rms_deg": float(self.pair_fit_rms_deg),
            "X_pairs": self.X_pairs.tolist(),
            "X_batch": None if self.X_batch is None else self.X_batch.tolist(),
            "n_hand_motions": int(self.n_hand_motions),
            "n_eye_motions": int(self.n_eye_motions),
            "window_s": float(self.window),
            "drift": None if self.drift is None else self.drift.to_dict(),
            "warnings": [str(w) for w in self.warnings],
        }

    def figures(self) -> str:
        """The check's numbers in one line, without the verdict's explanation.

        For a report that gives the verdict's figures where the verdict itself is printed
        elsewhere (``axxb-realign`` prints a disagreement once, as a warning on stderr, and
        these figures in its summary on stdout).

        Returns
        -------
        str
            ``"X from the pairs and from the batch method 0.572 deg and 0.000431 apart
            (tolerances 2 deg, 0.00786); paired angles r = 1.000, 0.18 deg RMS apart, X
            residual 0.31 deg RMS"``, or ``"the batch method found no X; paired angles ..."``
            when it failed.
        """
        if self.X_batch is None:
            batch = "the batch method found no X"
        else:
            batch = (f"X from the pairs and from the batch method {self.rotation_deviation_deg:.3g} deg and "
                     f"{_fmt_len(self.translation_deviation)} apart (tolerances {self.rotation_tolerance_deg:.3g} "
                     f"deg, {_fmt_len(self.translation_tolerance)})")
        return (f"{batch}; paired angles r = {self.pair_angle_correlation:.3f}, {self.pair_angle_rms_deg:.2g} deg "
                f"RMS apart, X residual {self.pair_fit_rms_deg:.2g} deg RMS")

    def __repr__(self) -> str:
        dev = ("batch failed" if self.X_batch is None else
               f"{self.rotation_deviation_deg:.3g} deg / {self.translation_deviation:.3g}")
        return f"CrossCheck(agree={self.agree}, deviation={dev}, causes={self.likely_causes})"


# ----------------------------------------------------------------------------------
# the batch side
# ----------------------------------------------------------------------------------
def _grid_motion_ends(stream: PoseStream, other: PoseStream, to_other: float, window: float, max_motions: int):
    """Poses at ``t`` and ``t + window`` on ``stream``'s own uniform grid.

    The grid covers the part of ``stream`` that ``other`` also covers (``other``'s time is
    ``t + to_other``), and windows where either stream is in a gap are left out.
    """
    lo = max(stream.start, other.start - to_other)
    hi = min(stream.end, other.end - to_other) - window
    if not hi > lo:
        return np.zeros((0, 4, 4)), np.zeros((0, 4, 4))
    step = max(stream.period, (hi - lo) / max_motions)
    t = lo + step * np.arange(int(np.floor((hi - lo) / step)) + 1)
    T1, v1 = stream.interpolate(t)
    T2, v2 = stream.interpolate(t + window)
    ok = v1 & v2 & other.valid_at(t + to_other) & other.valid_at(t + window + to_other)
    return T1[ok], T2[ok]


def batch_motion_sets(hand: PoseStream, eye: PoseStream, delta: float, *, eye_convention="target2cam",
                      setup="eye_in_hand", window=DEFAULT_WINDOW, max_motions=MAX_BATCH_MOTIONS):
    """The unpaired motion sets of the batch side (see the module notes).

    Returns
    -------
    A : ndarray, shape (m, 4, 4)
        Hand motions ``inv(G(t + w)) G(t)`` (with base2gripper in place of G for
        eye-to-hand).
    B : ndarray, shape (k, 4, 4)
        Eye motions ``C(t + w) inv(C(t))``, C target2cam; ``k != m`` in general.
    """
    G1, G2 = _grid_motion_ends(hand, eye, -delta, window, max_motions)
    E1, E2 = _grid_motion_ends(eye, hand, delta, window, max_motions)
    if setup == "eye_to_hand":
        G1, G2 = geo.se3_inverse(G1), geo.se3_inverse(G2)
    C1 = eye_to_target2cam(E1, eye_convention)
    C2 = eye_to_target2cam(E2, eye_convention)
    return geo.se3_inverse(G2) @ G1, C2 @ geo.se3_inverse(C1)


# ----------------------------------------------------------------------------------
# the pairs' own consistency
# ----------------------------------------------------------------------------------
def _check_motions(times, G, C, window):
    """Motions between each pair and the first pair at least ``window`` later: A (m,4,4), B."""
    j = np.searchsorted(times, times + window, side="left")
    i = np.flatnonzero(j < len(times))
    j = j[i]
    A = geo.se3_inverse(G[j]) @ G[i]
    B = C[j] @ geo.se3_inverse(C[i])
    return A, B


def _pair_consistency(A, B, X):
    theta_A, _ = screw_invariants(A)
    theta_B, _ = screw_invariants(B)
    diff = np.degrees(theta_A - theta_B)
    angle_rms = float(np.sqrt(np.mean(diff * diff)))
    if np.std(theta_A) > 0 and np.std(theta_B) > 0:
        corr = float(np.corrcoef(theta_A, theta_B)[0, 1])
    else:
        corr = float("nan")
    RX, tX = X[:3, :3], X[:3, 3]
    lhs = A[:, :3, :3] @ RX
    rhs = RX @ B[:, :3, :3]
    rot = geo.rotation_distance_deg(lhs, rhs)
    trans = np.linalg.norm(A[:, :3, :3] @ tX + A[:, :3, 3] - B[:, :3, 3] @ RX.T - tX, axis=1)
    return angle_rms, corr, float(np.sqrt(np.mean(rot * rot))), float(np.sqrt(np.mean(trans * trans)))


# ----------------------------------------------------------------------------------
# public entry
# ----------------------------------------------------------------------------------
def _fmt_len(x):
    return f"{x:.3g}"


def crosscheck(realignment: Realignment, *, window: float = DEFAULT_WINDOW,
               max_motions: int = MAX_BATCH_MOTIONS, rotation_tolerance_deg: float | None = None,
               translation_tolerance: float | None = None, drift: bool = True) -> CrossCheck:
    """Compare X from realigned pairs with X from the batch method on the unpaired streams.

    Parameters
    ----------
    realignment : Realignment
        The result of :func:`axxb_cv.association.realign`: its streams, offset, convention,
        setup, pairs and X.
    window : float
        Seconds; the window of the batch side's motions (:data:`DEFAULT_WINDOW`).
    max_motions : int
        At most this many motions per batch set.
    rotation_tolerance_deg, translation_tolerance : float, optional
        Override the tolerances of ``agree`` (module notes for the defaults).
    drift : bool, default True
        Check the clock model against the offsets at the start and the end of the
        recording (module notes); ``CrossCheck.drift`` and ``warnings``.

    Returns
    -------
    CrossCheck

    See Also
    --------
    crosscheck_streams : the same check for two streams and an X obtained elsewhere.
    """
    if not isinstance(realignment, Realignment):
        raise InvalidInputError(
            f"crosscheck takes a Realignment (from realign), got {type(realignment).__name__}; "
            "for two streams and an X use crosscheck_streams(hand, eye, X, delta=...)")
    r = realignment
    out = _crosscheck(r.hand, r.eye, r.X, r.delta, r.eye_convention, r.setup, r.timestamps,
                      r.T_gripper2base, r.T_target2cam, window, max_motions,
                      rotation_tolerance_deg, translation_tolerance, r.scale)
    if drift:
        to = r.time_offset
        channels = to.channels if to is not None else (("angle",) if r.scale is not None else CHANNELS)
        _add_drift(out, r.hand, r.eye, r.delta_at, r.clock_model, None if to is None else to.window, channels)
    return out


def _add_drift(out: CrossCheck, hand, eye, delta_at, model, window, channels):
    """``out`` with :func:`check_drift`'s result and its warning, if any."""
    out.drift = check_drift(hand, eye, delta_at, model=model, window=window, channels=channels)
    if out.drift is not None and out.drift.warning is not None:
        out.warnings.append(out.drift.warning)


def crosscheck_streams(hand, eye, X, *, delta: float = 0.0, eye_convention: str = "target2cam",
                       setup: str = "eye_in_hand", window: float = DEFAULT_WINDOW,
                       max_motions: int = MAX_BATCH_MOTIONS, rotation_tolerance_deg: float | None = None,
                       translation_tolerance: float | None = None, scale: float | None = None,
                       drift: bool = True) -> CrossCheck:
    """:func:`crosscheck` for two streams and an X that came from elsewhere.

    Parameters
    ----------
    hand, eye : PoseStream
        The hand stream (gripper2base) and the eye stream (``eye_convention``).
    X : array_like, shape (4, 4)
        The X to check (cam2gripper for eye-in-hand, cam2base for eye-to-hand).
    delta : float
        The clock offset the pairs use (the eye sample stamped ``t`` was taken at hand time
        ``t + delta``).  Used to cut both streams to their common time span, to remove each
        other's gaps, and to build the pairs' own check motions.
    eye_convention : {"target2cam", "cam2target"}
    setup : {"eye_in_hand", "eye_to_hand"}
    window, max_motions, rotation_tolerance_deg, translation_tolerance
        As for :func:`crosscheck`.
    scale : float, optional
        The eye's length scale, when X was calibrated with it (the eye's translations are
        ``scale`` times the hand's unit; ``Realignment.scale``): the eye's translations are
        divided by it.  None: the same unit.
    drift : bool, default True
        Check the single offset ``delta`` against the offsets at the start and the end of
        the recording (module notes).

    Returns
    -------
    CrossCheck
    """
    hand = _check_stream(hand, "hand")
    eye = _check_stream(eye, "eye")
    X = np.asarray(X, dtype=float)
    if X.shape != (4, 4) or not np.all(np.isfinite(X)):
        raise InvalidInputError(f"X has shape {X.shape}; expected a finite (4, 4) transform")
    delta = float(delta)
    check_eye_convention(eye_convention)
    ok = hand.valid_at(eye.t + delta)
    times = eye.t[ok]
    G, _ = hand.interpolate(times + delta)
    C = eye_to_target2cam(eye.T[ok], eye_convention)
    out = _crosscheck(hand, eye, X, delta, eye_convention, setup, times, G, C, window,
                      max_motions, rotation_tolerance_deg, translation_tolerance, scale)
    if drift:
        _add_drift(out, hand, eye, lambda t: np.full(np.shape(t), delta), "offset", None,
                   ("angle",) if scale is not None else CHANNELS)
    return out


def _crosscheck(hand, eye, X, delta, eye_convention, setup, times, G, C, window, max_motions,
                rotation_tolerance_deg, translation_tolerance, scale=None) -> CrossCheck:
    """The check itself, on the streams and the pairs ``(times, G, C)`` X came from; ``scale``:
    the eye's estimated length scale (None: the hand's unit)."""
    if setup not in ("eye_in_hand", "eye_to_hand"):
        raise InvalidInputError(f"setup={setup!r}; expected 'eye_in_hand' or 'eye_to_hand'")
    window = float(window)
    if not (np.isfinite(window) and window > 0):
        raise InvalidInputError(f"window={window!r}; expected a positive number of seconds")
    if scale is not None:
        scale = float(scale)
        if not (np.isfinite(scale) and scale > 0):
            raise InvalidInputError(f"scale={scale!r}; expected a positive number (the eye's length "
                                    "unit per the hand's)")
        C = C.copy()
        C[:, :3, 3] /= scale        # the eye's translations in the hand's unit, as X is

    # --- the pairs' own consistency (X-free angles against X's residuals)
    Gp = geo.se3_inverse(G) if setup == "eye_to_hand" else G
    A_chk, B_chk = _check_motions(times, Gp, C, window)
    if len(A_chk) < 2:
        raise InvalidInputError(hinted(f"the pairs span less than the check window of {window:g} s",
                                       library_only(" (window)"), ": nothing to check; ",
                                       library_only("lower window or "), "give pairs over a longer recording"))
    angle_rms, angle_corr, fit_rms, fit_trans = _pair_consistency(A_chk, B_chk, X)
    pairs_aligned = bool(np.isfinite(angle_corr) and angle_corr >= _ANGLE_CORRELATION_MIN)
    pairs_fit = fit_rms <= max(FIT_RATIO * angle_rms, _FIT_MIN_DEG)
    pairs_consistent = pairs_aligned and pairs_fit

    # --- tolerances
    rot_tol = (float(np.clip(_TOL_FACTOR * fit_rms, _ROT_TOL_FLOOR_DEG, _ROT_TOL_CAP_DEG))
               if rotation_tolerance_deg is None else float(rotation_tolerance_deg))
    trans_tol = _TOL_FACTOR * fit_trans if translation_tolerance is None else float(translation_tolerance)

    # --- the batch side
    A, B = batch_motion_sets(hand, eye, delta, eye_convention=eye_convention, setup=setup, window=window,
                             max_motions=max_motions)
    if scale is not None:
        B[:, :3, 3] /= scale
    X_batch = rot_dev = trans_dev = batch_error = None
    try:
        if len(A) < 10 or len(B) < 10:
            raise DegenerateMotionError(f"too few motions for the batch method ({len(A)} hand, {len(B)} eye) "
                                        "in the span both streams cover")
        X_batch = solve_axxb(A, B, method="batch")
        rot_dev = float(geo.rotation_distance_deg(X[:3, :3], X_batch[:3, :3]))
        trans_dev = float(np.linalg.norm(X[:3, 3] - X_batch[:3, 3]))
    except DegenerateMotionError as exc:
        batch_error = str(exc)

    close = X_batch is not None and rot_dev <= rot_tol and trans_dev <= trans_tol
    agree = bool(close and pairs_consistent)

    # --- verdict: the X-free angle check separates the causes.  Angles that disagree mean
    # the pairing in time is wrong (the eye convention cannot change them); angles that agree
    # with an X that does not fit mean the poses are in the wrong convention or setup;
    # consistent pairs that the batch method contradicts point at a slightly wrong offset
    # (which biases X without spoiling the fit) or at data the batch method cannot use.
    other = "cam2target" if eye_convention == "target2cam" else "target2cam"
    other_setup = "eye_to_hand" if setup == "eye_in_hand" else "eye_in_hand"
    evidence = {
        "time_offset": hinted(
            f"wrong time offset: the rotation angles of the paired motions disagree (r = {angle_corr:.3f}, "
            f"{angle_rms:.2g} deg RMS apart), which no X and no eye convention can cause; delta = {delta:+.4f} s "
            "does not align the streams - re-estimate it, or widen ", hint("max_offset")),
        "eye_convention": hinted(
            f"wrong eye convention (or setup): the paired motions rotate by matching angles ({angle_rms:.2g} deg "
            f"RMS apart, r = {angle_corr:.3f}) but no X fits them (residual {fit_rms:.3g} deg RMS); the eye "
            f"poses are probably {other}, not {eye_convention} - try ", hint("eye_convention", other),
            " (or check the setup: ", hint("setup", other_setup), ")"),
        "data": (
            "bad data: outliers, a tracker losing the target, too little or too symmetric motion for the "
            "batch method, or streams that do not record the same session"),
        "small_offset": (
            f"a slightly wrong time offset: the paired angles agree to {angle_rms:.2g} deg RMS (r = "
            f"{angle_corr:.3f}), but an offset error of tens of milliseconds biases X without spoiling the fit"),
    }
    causes = []
    if not agree:
        if not pairs_aligned:
            causes = ["time_offset", "data"]
        elif not pairs_fit:
            causes = ["eye_convention", "data"]
        elif X_batch is None:
            causes = ["data"]
        else:
            causes = ["small_offset", "data"]
    dev_text = ("" if X_batch is None else
                f"{rot_dev:.3g} deg and {_fmt_len(trans_dev)} length units apart (tolerances {rot_tol:.3g} deg, "
                f"{_fmt_len(trans_tol)})")
    if agree:
        verdict = (f"AGREE: X from the {len(times)} realigned pairs and X from the batch method on the unpaired "
                   f"streams are {dev_text}; the time offset, the eye convention and the data are consistent.")
    else:
        ranked = []  # parts, not one joined str, so the option hints survive (association.options)
        for k, c in enumerate(causes):
            ranked += ["; " * bool(k), f"({k + 1}) ", evidence[c]]
        causes = ["time_offset" if c == "small_offset" else c for c in causes]
        pairs_text = (f"the realigned pairs are inconsistent (paired angles r = {angle_corr:.3f}, "
                      f"{angle_rms:.2g} deg RMS apart; X residual {fit_rms:.3g} deg RMS)")
        if X_batch is None:
            head = (f"CANNOT CROSS-CHECK: the batch method found no X on the unpaired streams ({batch_error}). "
                    if pairs_consistent else
                    f"DISAGREE: {pairs_text}, and the batch method found no X on the unpaired streams "
                    f"({batch_error}). ")
        elif not pairs_consistent:
            head = f"DISAGREE: {pairs_text}, and the batch method's X is {dev_text}. "
        else:
            head = f"DISAGREE: X from the pairs and X from the batch method are {dev_text}. "
        verdict = hinted(head, "Do not trust X. Likely causes, most likely first: ", *ranked, ".")
    return CrossCheck(X_pairs=np.array(X, dtype=float), X_batch=X_batch, rotation_deviation_deg=rot_dev,
                      translation_deviation=trans_dev, rotation_tolerance_deg=rot_tol, translation_tolerance=trans_tol,
                      agree=agree, verdict=verdict, likely_causes=causes if not agree else [],
                      batch_error=batch_error, pairs_consistent=bool(pairs_consistent),
                      pair_angle_rms_deg=angle_rms, pair_angle_correlation=angle_corr, pair_fit_rms_deg=fit_rms,
                      pair_fit_rms_translation=fit_trans, n_hand_motions=len(A), n_eye_motions=len(B), window=window)
