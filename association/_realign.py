"""Pairs from asynchronous streams, then the calibration on them.

:func:`realign` turns a hand stream and an eye stream into the synchronous pose pairs that
every hand-eye solver needs: at each eye timestamp ``t`` (a real measurement, never
interpolated) the hand pose is interpolated at ``t + delta`` (SLERP + linear, no
extrapolation), with ``delta`` estimated by :func:`axxb_cv.association.estimate_time_offset`
unless given.  Pairs whose hand time falls outside the hand stream, inside a gap of it or
within ``gap_margin`` of one are dropped, and so are eye samples within ``gap_margin`` of
an eye gap (trackers often report wrong poses just before losing and just after
regaining a target).  The pairs are then thinned to at most ``max_pairs`` spread evenly
over the recording and calibrated with :func:`axxb_cv.calibrate_hand_eye`.

An eye of unknown length scale (monocular visual odometry: translations ``lambda`` times the
true ones) is calibrated with ``estimate_scale=True`` (method ``"andreff"`` or
``"maximum_likelihood"``): the time offset then rests on the rotation angles alone, which no
scale (constant or drifting) reaches, and the calibration estimates ``lambda`` with X.

Clocks that drift (``clock_model="offset+drift"``): the offset is the line
``delta(t) = delta_0 + rate (t - t_0)`` of :mod:`axxb_cv.association._clock`, and each eye
sample stamped ``t`` is paired with the hand pose at ``t + delta(t)``.

A far peak is confirmed before it is taken: when another offset scores almost as well as
the best one (:attr:`TimeOffset.second_delta`), X is calibrated on the pairs of each and
the offset whose X fits its pairs better (the smaller RMS rotation residual) is kept, with
a warning that says so.  At large offsets the streams overlap little, and the correlation
of a short overlap can come out high by chance; the X of a wrong offset does not fit its
pairs, since they pair unrelated motions.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from axxb_cv._api import HandEyeResult, calibrate_hand_eye
from axxb_cv.errors import DegenerateMotionError, InvalidInputError
from axxb_cv._warning_context import ignored_warnings

from ._checks import stream_warnings
from ._clock import fit_clock_drift
from .options import hint, hinted
from axxb_cv.streams import EYE_CONVENTIONS, PoseStream, check_eye_convention, eye_to_target2cam
from ._offset_search import _RIVAL_FRACTION, TimeOffset, _check_stream, refine_near
from ._time_offset import check_clock_model, estimate_time_offset

__all__ = ["Realignment", "realign", "EYE_CONVENTIONS", "DEFAULT_MAX_PAIRS", "DEFAULT_METHOD",
           "DEFAULT_SCALE_METHOD", "default_method"]

#: The method of :func:`realign` (and ``axxb-realign``) when none is given: Park's closed form
#: (``realign``'s ``method`` says why) ...
DEFAULT_METHOD = "park"
#: ... and with ``estimate_scale``, the closed form that estimates the eye's length scale.
DEFAULT_SCALE_METHOD = "andreff"


def default_method(estimate_scale: bool) -> str:
    """:data:`DEFAULT_SCALE_METHOD` with ``estimate_scale``, else :data:`DEFAULT_METHOD`."""
    return DEFAULT_SCALE_METHOD if estimate_scale else DEFAULT_METHOD


#: Pairs calibrated at most by default: once the pairs are many and spread over the
#: recording, X improves only as one over the square root of their number, while the
#: residuals and diagnostics of all ``n (n - 1) / 2`` motions cost in proportion to their
#: count (``benchmarks/bench_realign.py`` measures the time and the error of X on an hour
#: of simulated streams).
DEFAULT_MAX_PAIRS = 1000


@dataclass(eq=False)
class Realignment:
    """Synchronised pose pairs from two streams and the calibration on them.

    Attributes
    ----------
    delta : float
        Seconds; the eye sample stamped ``t`` was paired with the hand pose at ``t + delta``.
        With a drifting clock (``clock`` not None), ``delta_0``: the offset at eye time
        ``clock.t_0``; the pairs use :meth:`delta_at`.
    timestamps : ndarray, shape (m,)
        Eye timestamps of the kept pairs (eye clock, seconds).
    T_gripper2base : ndarray, shape (m, 4, 4)
        Hand poses interpolated at :attr:`hand_timestamps` (``timestamps + delta``, or
        ``timestamps + delta_at(timestamps)`` with a drifting clock).
    T_target2cam : ndarray, shape (m, 4, 4)
        Eye poses at ``timestamps``, converted to target2cam (``eye_convention``).
    result : HandEyeResult
        :func:`axxb_cv.calibrate_hand_eye` on the pairs; ``result.X`` is cam2gripper
        (eye-in-hand) or cam2base (eye-to-hand).
    time_offset : TimeOffset or None
        The estimate behind ``delta``; None when ``delta`` was given.
    eye_convention : str
        ``"target2cam"`` or ``"cam2target"``: what the eye stream holds.
    eye_index : ndarray of int, shape (m,)
        Index of each pair's eye sample in the eye stream.
    n_candidates : int
        Eye samples that could be paired (before thinning to ``max_pairs``).
    n_dropped : int
        Eye samples dropped for lack of a trustworthy hand pose (outside the hand stream,
        in or near a gap) or near an eye gap.
    hand, eye : PoseStream
        The input streams (kept for :func:`axxb_cv.association.crosscheck`).
    warnings : list of str
        What looks wrong with the streams themselves (:func:`axxb_cv.association._checks.stream_warnings`):
        timestamps that look like another unit than seconds, a hand stream much slower than
        the eye stream (probably swapped: X is then consistent but wrong), then every
        warning of the time offset (``time_offset.warnings``, each prefixed
        ``"time offset: "``, whose ``kind`` is one of
        :data:`axxb_cv.association._time_offset.WARNING_KINDS`).  The latter also end
        ``result.diagnostics``.  Empty when nothing looks wrong.
    clock : ClockModel or None
        The drift model (``clock_model="offset+drift"``): ``delta_0``, ``rate``, ``t_0``
        and their standard errors (:class:`axxb_cv.association._clock.ClockModel`); None
        for a single offset.
    """

    delta: float
    timestamps: np.ndarray
    T_gripper2base: np.ndarray
    T_target2cam: np.ndarray
    result: HandEyeResult
    time_offset: TimeOffset | None
    eye_convention: str
    eye_index: np.ndarray
    n_candidates: int
    n_dropped: int
    hand: PoseStream = field(repr=False)
    eye: PoseStream = field(repr=False)
    warnings: list = field(default_factory=list)
    clock: object = None

    @property
    def clock_model(self) -> str:
        """``"offset"`` or ``"offset+drift"``."""
        return "offset" if self.clock is None else "offset+drift"

    def delta_at(self, t) -> np.ndarray:
        """The offset (seconds) the pairs use at eye-clock times ``t`` (seconds)."""
        t = np.asarray(t, dtype=float)
        if self.clock is None:
            return np.full(t.shape, float(self.delta))
        return self.clock.delta_at(t)

    @property
    def hand_timestamps(self) -> np.ndarray:
        """The pairs' times on the hand clock (seconds): ``timestamps + delta_at(timestamps)``."""
        return self.timestamps + self.delta_at(self.timestamps)

    @property
    def X(self) -> np.ndarray:
        """``result.X``, (4, 4)."""
        return self.result.X

    @property
    def n_pairs(self) -> int:
        return len(self.timestamps)

    @property
    def setup(self) -> str:
        return self.result.setup

    @property
    def scale(self) -> float | None:
        """The eye's length scale estimated with X (``estimate_scale=True``), else None:
        ``result.scale``, the eye's length unit per the hand's."""
        return self.result.scale

    def to_dict(self) -> dict:
        """A JSON-ready summary: ``time_offset_s``, ``n_pairs``, ``X`` (nested lists), ``method``, ...

        The keys the CLI's JSON promises are there (``crosscheck`` is added by
        the caller from :meth:`CrossCheck.to_dict`); the time-offset block is None when
        ``delta`` was given; ``scale`` and ``scale_std`` are None unless the eye's scale was
        estimated (``estimate_scale=True``).  ``clock_model`` is the clock model:
        ``model``, ``delta_0_s`` (``time_offset_s``), ``delta_0_std_s``, ``rate_ppm``,
        ``rate_std_ppm`` and ``t_0_s`` (eye clock; the drift model's segments too), with
        ``rate_ppm`` 0 and no standard error or ``t_0_s`` for a single offset.
        """
        r = self.result
        out = {
            "time_offset_s": float(self.delta),
            "n_pairs": int(self.n_pairs),
            "X": self.X.tolist(),
            "method": r.method,
            "setup": r.setup,
            "eye_convention": self.eye_convention,
            "n_candidates": int(self.n_candidates),
            "n_dropped": int(self.n_dropped),
            "rms_rotation_deg": float(r.rms_rotation_deg),
            "rms_translation": float(r.rms_translation),
            "scale": r.scale,
            "scale_std": r.scale_std,
            "diagnostics": list(r.diagnostics),
            "warnings": list(self.warnings),
            "time_offset": None,
        }
        to = self.time_offset
        if to is not None:
            out["time_offset"] = {
                "delta_s": float(to.delta), "std_error_s": float(to.std_error), "score": float(to.score),
                "second_score": to.second_score, "second_delta_s": to.second_delta,
                "window_s": float(to.window), "channels": list(to.channels), "warnings": list(to.warnings),
                "model": to.model, "effective_windows": float(to.effective_windows),
            }
        if self.clock is not None:
            out["clock_model"] = self.clock.to_dict()
        else:
            out["clock_model"] = {"model": "offset", "delta_0_s": float(self.delta),
                                  "delta_0_std_s": None if to is None else float(to.std_error),
                                  "rate_ppm": 0.0, "rate_std_ppm": None, "t_0_s": None}
        return out

    def __repr__(self) -> str:
        drift = "" if self.clock is None else f", rate={self.clock.rate_ppm:+.3f} ppm"
        return (f"Realignment(delta={self.delta:+.6f} s{drift}, n_pairs={self.n_pairs}, n_candidates={self.n_candidates}, "
                f"n_dropped={self.n_dropped}, eye_convention={self.eye_convention!r}, result={self.result!r})")


def _choose(n: int, subsample, max_pairs) -> np.ndarray:
    """Indices into ``n`` candidates: every ``subsample``-th, then at most ``max_pairs`` evenly spread."""
    idx = np.arange(n)
    if subsample is not None:
        if isinstance(subsample, bool) or not isinstance(subsample, (int, np.integer)) or subsample < 1:
            raise InvalidInputError(f"subsample={subsample!r}; expected None or a positive int step")
        idx = idx[::int(subsample)]
    if max_pairs is not None:
        if isinstance(max_pairs, bool) or not isinstance(max_pairs, (int, np.integer)) or max_pairs < 3:
            raise InvalidInputError(f"max_pairs={max_pairs!r}; expected None or an int >= 3")
        if len(idx) > max_pairs:
            # Evenly spread over the candidates (hence over the recording's time), ends included.
            idx = idx[np.linspace(0, len(idx) - 1, int(max_pairs)).round().astype(int)]
    return idx


def realign(hand: PoseStream, eye: PoseStream, *, delta: float | None = None, max_offset: float = 20.0,
            eye_convention: str = "target2cam", subsample: int | None = None,
            max_pairs: int = DEFAULT_MAX_PAIRS, gap_margin: float | None = None, method: str | int | None = None,
            setup: str = "eye_in_hand", pairs: str = "all", time_offset_options: dict | None = None,
            estimate_scale: bool = False, clock_model: str = "offset", **options) -> Realignment:
    """Pair two asynchronous pose streams and calibrate X on the pairs.

    Parameters
    ----------
    hand : PoseStream
        gripper2base on the hand clock (always gripper2base, whatever ``setup``).
    eye : PoseStream
        The sensor's poses on the eye clock, in ``eye_convention``.
    delta : float, optional
        Clock offset in seconds (the eye sample stamped ``t`` was taken at hand time
        ``t + delta``).  None (default): estimated by
        :func:`axxb_cv.association.estimate_time_offset` over ``[-max_offset, max_offset]``.
    max_offset : float
        Admissible offsets for the estimate, seconds.
    eye_convention : {"target2cam", "cam2target"}
        What the eye stream holds: OpenCV's target2cam (the target's pose in the camera
        frame, e.g. from ``cv2.solvePnP``) or cam2target (the camera's pose in the target
        frame, e.g. the ETH hand_eye_calibration files).  The time offset does not depend
        on it (:mod:`axxb_cv.association._invariants`); X does, and :func:`axxb_cv.association.crosscheck`
        detects the wrong choice.
    subsample : int, optional
        Keep every ``subsample``-th candidate pair before the ``max_pairs`` cap.
    max_pairs : int or None
        At most this many pairs, spread evenly over the candidates (default 1,000); None
        keeps them all.
    gap_margin : float, optional
        Seconds of clearance required from gaps: a pair is dropped when its hand time is
        within ``gap_margin`` of a hand gap or of the hand stream's ends, or its eye time
        within ``gap_margin`` of an eye gap.  Default: 2 hand periods.
    method : str or int, optional
        Passed to :func:`axxb_cv.calibrate_hand_eye`.  The default (None) is Park's closed
        form, ``"andreff"`` with ``estimate_scale`` (the closed form that estimates a scale),
        as for ``axxb-realign``: one pass, whatever the data.  Maximum likelihood
        (``"maximum_likelihood"``, ``calibrate_hand_eye``'s own default) is about as accurate
        on realigned streams, whose many pairs average the noise out, but it iterates, and
        on inconsistent pairs (the wrong eye convention, which
        :func:`axxb_cv.association.crosscheck` exists to catch) it iterates for long, since
        no X fits them (``benchmarks/bench_realign.py`` times the steps).
    setup : {"eye_in_hand", "eye_to_hand"}
        Passed to :func:`axxb_cv.calibrate_hand_eye`.
    pairs : {"all", "consecutive"} or array_like
        Motions of the calibration (``calibrate_hand_eye``'s ``pairs``; for maximum
        likelihood only the residuals and diagnostics use them).  With ``max_pairs`` =
        1,000, "all" is 499,500 motions.
    time_offset_options : dict, optional
        Keyword arguments for :func:`axxb_cv.association.estimate_time_offset` (``window``,
        ``grid_step``, ...).
    estimate_scale : bool, default False
        The eye's translations are known only up to a factor ``lambda`` (monocular visual
        odometry): estimate it with X (``method="andreff"``, the default then, or
        ``"maximum_likelihood"``; another method raises
        :class:`~axxb_cv.errors.InvalidInputError`).  The time offset then uses the rotation
        angle alone (``channels=("angle",)``, unless
        ``time_offset_options`` says otherwise); ``Realignment.scale`` is the estimate.
    clock_model : {"offset", "offset+drift"}
        ``"offset"``: one offset for the recording.  ``"offset+drift"``: clocks that also
        run at different rates (:mod:`axxb_cv.association._clock`): the eye sample stamped
        ``t`` is paired with the hand pose at ``t + delta_0 + rate (t - t_0)``, ``t_0`` the
        middle of the eye stream; ``Realignment.clock`` holds the fit and ``delta`` is
        ``delta_0``.  Needs the offset estimated (``delta`` None).
    **options
        Passed to the solver.

    Returns
    -------
    Realignment

    Raises
    ------
    InvalidInputError
        Bad arguments, or streams that do not overlap.
    DegenerateMotionError
        Fewer than 3 pairs survive, or the motions cannot determine X.

    Notes
    -----
    The streams are checked first (:func:`axxb_cv.association._checks.stream_warnings`,
    assuming both were read with ``time_scale=1``): what looks wrong goes to
    ``Realignment.warnings``, and into the notes of the exception (``add_note``) when the
    estimate of the offset or the pairing fails, since a wrong time unit is the usual
    reason streams do not overlap.

    When the estimate has a rival peak that scores almost as well (more than 0.85 of the
    best coarse score), the rival is refined and X calibrated at both offsets; the one whose
    X fits its pairs with the smaller RMS rotation residual is kept, and a warning of kind
    ``"confirmed_offset"`` (in ``time_offset.warnings`` and so in ``Realignment.warnings``)
    gives both residuals.
    """
    hand = _check_stream(hand, "hand")
    eye = _check_stream(eye, "eye")
    check_eye_convention(eye_convention)
    check_clock_model(clock_model)
    if clock_model != "offset" and delta is not None:
        raise InvalidInputError(hinted(
            f"delta={delta!r} is given, but the drift model estimates its delta_0 and rate itself: give "
            "no delta, or use a single offset (", hint("clock_model", "offset"), ")"))
    if time_offset_options and "model" in time_offset_options:
        raise InvalidInputError("time_offset_options has 'model'; pass clock_model= to realign instead")
    notes = stream_warnings(hand, eye)
    if method is None:
        method = default_method(estimate_scale)
    try:
        if estimate_scale:
            options = dict(options, estimate_scale=True)
        return _realign(hand, eye, notes, delta=delta, max_offset=max_offset, eye_convention=eye_convention,
                        subsample=subsample, max_pairs=max_pairs, gap_margin=gap_margin, method=method,
                        setup=setup, pairs=pairs, time_offset_options=time_offset_options,
                        clock_model=clock_model, **options)
    except (InvalidInputError, DegenerateMotionError) as exc:
        for note in notes:
            exc.add_note(f"warning: {note}")
        raise


def _pairs(hand, eye, offsets_at, margin, subsample, max_pairs):
    """``(index, n_candidates, G)``: the chosen eye samples and their hand poses at ``t + offsets_at(t)``."""
    t_eye = eye.t
    t_hand = t_eye + offsets_at(t_eye)
    ok = hand.valid_at(t_hand, margin=margin)
    if len(eye.gaps):
        # Only the gaps matter here: an eye sample is itself a measurement, its stream's ends
        # need no clearance.
        near = ~eye.valid_at(t_eye, margin=margin)
        near &= (t_eye - margin >= eye.t[0]) & (t_eye + margin <= eye.t[-1])
        ok &= ~near
    candidates = np.flatnonzero(ok)
    n_candidates = len(candidates)
    if n_candidates < 3:
        shown = float(np.median(offsets_at(t_eye)))
        raise DegenerateMotionError(
            f"only {n_candidates} eye samples have a hand pose at t + delta (delta = {shown:+.4f} s, "
            f"hand [{hand.start:.3f}, {hand.end:.3f}] s, eye [{eye.start:.3f}, {eye.end:.3f}] s, "
            f"gap_margin {margin:g} s); at least 3 pairs are needed"
        )
    index = candidates[_choose(n_candidates, subsample, max_pairs)]
    G, valid = hand.interpolate(t_hand[index], margin=margin)
    if not valid.all():  # cannot happen: the candidates were chosen valid with the same margin
        raise RuntimeError("internal error: a chosen pair has no valid hand pose")
    return index, n_candidates, G


def _constant(delta):
    return lambda t: np.full(np.shape(t), delta)


def _confirm(hand, eye, offset: TimeOffset, fit) -> TimeOffset:
    """``offset`` or its refined rival, whichever X fits its own pairs better (module notes).

    ``fit(delta)`` is the RMS rotation residual (degrees) of X calibrated on the pairs at
    ``delta``, or None when there are none.
    """
    try:
        rival = refine_near(hand, eye, offset, offset.second_delta)
    except (InvalidInputError, DegenerateMotionError):
        return offset  # the rival cannot even be refined: nothing to weigh against
    rms_best, rms_rival = fit(offset.delta), fit(rival.delta)
    if rms_rival is None or rms_best is None:
        return offset
    if rms_rival < rms_best:
        kept, other = rival, offset
        text = (f"the best-scoring offset {offset.delta:+.4f} s was not confirmed: X calibrated on its pairs fits "
                f"them with an RMS rotation residual of {rms_best:.3g} deg, against {rms_rival:.3g} deg at the rival "
                f"offset {rival.delta:+.4f} s (score {rival.score:.3f} against {offset.score:.3f}), which is kept; "
                "a far peak with little overlap can score high by chance. Give the offset (")
    else:
        kept, other = offset, rival
        text = (f"the best offset {offset.delta:+.4f} s has a rival at {rival.delta:+.4f} s that scores almost as "
                f"well ({rival.score:.3f} against {offset.score:.3f}); X calibrated at each fits its pairs with an "
                f"RMS rotation residual of {rms_best:.3g} deg at the best against {rms_rival:.3g} deg at the rival, "
                "so the best is kept. Give the offset (")
    note = hinted(text, hint("delta"), ") if it is known", kind="confirmed_offset")
    # The rival keeps the coarse search's warnings; its refinement's are its own.
    coarse = [w for w in offset.warnings if getattr(w, "kind", None) in ("rival_offset", "range_edge")]
    others = coarse if kept is rival else []
    return replace(kept, second_delta=other.delta, second_score=other.score,
                   warnings=others + list(kept.warnings) + [note])


def _realign(hand, eye, notes, *, delta, max_offset, eye_convention, subsample, max_pairs, gap_margin, method,
             setup, pairs, time_offset_options, clock_model="offset", **options) -> Realignment:
    margin = 2.0 * hand.period if gap_margin is None else float(gap_margin)
    if not (np.isfinite(margin) and margin >= 0):
        raise InvalidInputError(f"gap_margin={gap_margin!r}; expected a non-negative number of seconds")

    def calibrate(offsets_at):
        index, n_candidates, G = _pairs(hand, eye, offsets_at, margin, subsample, max_pairs)
        C = eye_to_target2cam(eye.T[index], eye_convention)
        return index, n_candidates, G, C, calibrate_hand_eye(G, C, method=method, setup=setup, pairs=pairs,
                                                             **options)

    def fit(candidate):
        # The candidate that loses would warn of a bad fit: the comparison is silent.
        with ignored_warnings():
            try:
                return float(calibrate(_constant(candidate))[4].rms_rotation_deg)
            except (InvalidInputError, DegenerateMotionError):
                return None

    time_offset = clock = None
    if delta is None:
        offset_options = dict(time_offset_options or {})
        if options.get("estimate_scale"):
            # The screw channel carries the eye's lengths, whose scale is unknown and, for
            # visual odometry, drifts; the rotation angle is the same whatever the scale.
            offset_options.setdefault("channels", ("angle",))
        time_offset = estimate_time_offset(hand, eye, max_offset=max_offset, **offset_options)
        best = np.nanmax(time_offset.scores)
        if time_offset.second_score is not None and time_offset.second_score > _RIVAL_FRACTION * best:
            time_offset = _confirm(hand, eye, time_offset, fit)
        if clock_model == "offset+drift":
            confirmed = [w for w in time_offset.warnings if getattr(w, "kind", None) == "confirmed_offset"]
            time_offset = fit_clock_drift(hand, eye, time_offset, xtol=offset_options.get("xtol", 1e-5))
            time_offset.warnings[:0] = confirmed
            clock = time_offset.clock
        delta = time_offset.delta
    else:
        delta = float(delta)
        if not np.isfinite(delta):
            raise InvalidInputError(f"delta={delta!r}; expected a finite number of seconds")

    offsets_at = _constant(delta) if clock is None else clock.delta_at
    index, n_candidates, G, C, result = calibrate(offsets_at)
    t_eye = eye.t
    offset_notes = [] if time_offset is None else [hinted("time offset: ", w, kind=getattr(w, "kind", None))
                                                   for w in time_offset.warnings]
    result.diagnostics = list(result.diagnostics) + offset_notes
    return Realignment(delta=delta, timestamps=t_eye[index].copy(), T_gripper2base=G, T_target2cam=C,
                       result=result, time_offset=time_offset, eye_convention=eye_convention,
                       eye_index=index, n_candidates=n_candidates, n_dropped=len(t_eye) - n_candidates,
                       hand=hand, eye=eye, warnings=list(notes) + offset_notes, clock=clock)
