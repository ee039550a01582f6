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
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from axxb_cv.api import HandEyeResult, calibrate_hand_eye
from axxb_cv.errors import DegenerateMotionError, InvalidInputError

from .checks import stream_warnings
from axxb_cv.streams import EYE_CONVENTIONS, PoseStream, check_eye_convention, eye_to_target2cam
from .time_offset import TimeOffset, _check_stream, estimate_time_offset

__all__ = ["Realignment", "realign", "EYE_CONVENTIONS", "DEFAULT_MAX_PAIRS"]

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
    timestamps : ndarray, shape (m,)
        Eye timestamps of the kept pairs (eye clock, seconds).
    T_gripper2base : ndarray, shape (m, 4, 4)
        Hand poses interpolated at ``timestamps + delta``.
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
        What looks wrong with the streams themselves (:func:`axxb_cv.association.checks.stream_warnings`):
        timestamps that look like another unit than seconds, a hand stream much slower than
        the eye stream (probably swapped: X is then consistent but wrong).  Empty when
        nothing does.  The time offset's own warnings are in ``time_offset.warnings``.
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
        estimated (``estimate_scale=True``).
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
            }
        return out

    def __repr__(self) -> str:
        return (f"Realignment(delta={self.delta:+.6f} s, n_pairs={self.n_pairs}, n_candidates={self.n_candidates}, "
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
            max_pairs: int = DEFAULT_MAX_PAIRS, gap_margin: float | None = None, method: str = "park",
            setup: str = "eye_in_hand", pairs: str = "all", time_offset_options: dict | None = None,
            estimate_scale: bool = False, **options) -> Realignment:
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
        on it (:mod:`axxb_cv.association.invariants`); X does, and :func:`axxb_cv.association.crosscheck`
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
    method : str or int
        Passed to :func:`axxb_cv.calibrate_hand_eye`.  The default is Park's closed form
        (also ``axxb-realign``'s): one pass, whatever the data.  Maximum likelihood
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
        odometry): estimate it with X (``method="andreff"`` or ``"maximum_likelihood"``;
        another method raises :class:`~axxb_cv.errors.InvalidInputError`).  The time offset
        then uses the rotation angle alone (``channels=("angle",)``, unless
        ``time_offset_options`` says otherwise); ``Realignment.scale`` is the estimate.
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
    The streams are checked first (:func:`axxb_cv.association.checks.stream_warnings`,
    assuming both were read with ``time_scale=1``): what looks wrong goes to
    ``Realignment.warnings``, and into the notes of the exception (``add_note``) when the
    estimate of the offset or the pairing fails, since a wrong time unit is the usual
    reason streams do not overlap.
    """
    hand = _check_stream(hand, "hand")
    eye = _check_stream(eye, "eye")
    check_eye_convention(eye_convention)
    notes = stream_warnings(hand, eye)
    try:
        if estimate_scale:
            options = dict(options, estimate_scale=True)
        return _realign(hand, eye, notes, delta=delta, max_offset=max_offset, eye_convention=eye_convention,
                        subsample=subsample, max_pairs=max_pairs, gap_margin=gap_margin, method=method,
                        setup=setup, pairs=pairs, time_offset_options=time_offset_options, **options)
    except (InvalidInputError, DegenerateMotionError) as exc:
        for note in notes:
            exc.add_note(f"warning: {note}")
        raise


def _realign(hand, eye, notes, *, delta, max_offset, eye_convention, subsample, max_pairs, gap_margin, method,
             setup, pairs, time_offset_options, **options) -> Realignment:
    time_offset = None
    if delta is None:
        offset_options = dict(time_offset_options or {})
        if options.get("estimate_scale"):
            # The screw channel carries the eye's lengths, whose scale is unknown and, for
            # visual odometry, drifts; the rotation angle is the same whatever the scale.
            offset_options.setdefault("channels", ("angle",))
        time_offset = estimate_time_offset(hand, eye, max_offset=max_offset, **offset_options)
        delta = time_offset.delta
    else:
        delta = float(delta)
        if not np.isfinite(delta):
            raise InvalidInputError(f"delta={delta!r}; expected a finite number of seconds")
    margin = 2.0 * hand.period if gap_margin is None else float(gap_margin)
    if not (np.isfinite(margin) and margin >= 0):
        raise InvalidInputError(f"gap_margin={gap_margin!r}; expected a non-negative number of seconds")

    t_eye = eye.t
    ok = hand.valid_at(t_eye + delta, margin=margin)
    if len(eye.gaps):
        # Only the gaps matter here: an eye sample is itself a measurement, its stream's ends
        # need no clearance.
        near = ~eye.valid_at(t_eye, margin=margin)
        near &= (t_eye - margin >= eye.t[0]) & (t_eye + margin <= eye.t[-1])
        ok &= ~near
    candidates = np.flatnonzero(ok)
    n_candidates = len(candidates)
    if n_candidates < 3:
        raise DegenerateMotionError(
            f"only {n_candidates} eye samples have a hand pose at t + delta (delta = {delta:+.4f} s, "
            f"hand [{hand.start:.3f}, {hand.end:.3f}] s, eye [{eye.start:.3f}, {eye.end:.3f}] s, "
            f"gap_margin {margin:g} s); at least 3 pairs are needed"
        )
    index = candidates[_choose(n_candidates, subsample, max_pairs)]
    G, valid = hand.interpolate(t_eye[index] + delta, margin=margin)
    if not valid.all():  # cannot happen: the candidates were chosen valid with the same margin
        raise RuntimeError("internal error: a chosen pair has no valid hand pose")
    C = eye_to_target2cam(eye.T[index], eye_convention)
    result = calibrate_hand_eye(G, C, method=method, setup=setup, pairs=pairs, **options)
    return Realignment(delta=delta, timestamps=t_eye[index].copy(), T_gripper2base=G, T_target2cam=C,
                       result=result, time_offset=time_offset, eye_convention=eye_convention,
                       eye_index=index, n_candidates=n_candidates, n_dropped=len(t_eye) - n_candidates,
                       hand=hand, eye=eye, warnings=list(notes))
