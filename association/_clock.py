"""Clocks that drift: the offset between the hand and eye clocks as a line in time.

Two free-running clocks differ by an offset and by a rate: quartz oscillators are off by
tens of parts per million, and 50 ppm is 180 ms an hour.  With the README's sign (the eye
sample stamped ``t`` was taken at hand time ``t + delta``) the offset of a drifting pair
of clocks is

    delta(t) = delta_0 + rate (t - t_0),

``t`` on the eye clock (seconds), ``rate`` a fraction (1e-4 is 100 ppm: the hand clock
gains 100 us per second of the eye clock), ``t_0`` the middle of the eye stream, where
``delta_0`` is measured best, so that ``delta_0`` and ``rate`` are nearly uncorrelated.

:func:`fit_clock_drift` estimates the line from a single-offset estimate
(:func:`axxb_cv.association.estimate_time_offset`) of the whole recording:

1. **Segment offsets.**  The eye stream is cut into consecutive segments of about
   :data:`SEGMENT_SECONDS` (at least 3), and the offset of each is estimated within
   :data:`SEGMENT_SEARCH` seconds of the whole recording's.  Each segment's offset is
   placed at its information-weighted time (``TimeOffset.t_center``): to first order, the
   single-offset estimate of a segment whose offset changes linearly is the line at that
   time.
2. **Robust weighted line fit.**  Weights ``1 / std_error^2``; segments whose estimate
   warns (weak correlation, a rival peak, an edge) are left out, and so are outliers
   more than :data:`REJECT_SIGMAS` robust sigmas off the line, iteratively.
3. **Second pass.**  The segment offsets again, on the eye stamps warped by the first
   line (``t -> t + rate (t - t_0)``), each searched around the line: a drift inside a
   segment counts as misfit in its standard error, the warped segments have none left,
   so their standard errors are their noise's; the line is fitted again to them.  The
   standard errors of ``delta_0`` and ``rate`` are those of weighted least squares, scaled
   up by the Birge ratio when the segments scatter more than their standard errors say.
4. **Refinement of delta_0.**  The eye stamps are warped by the final line, which leaves a
   single offset ``delta_0``; it is refined on the whole warped stream.

:func:`check_drift` is the test for drift that a clock model ignores: it estimates the
offsets of the first and the last segment of the recording and compares their
difference with the model's; more than :data:`DRIFT_SIGMAS` sigmas and more than
:data:`DRIFT_MIN_SECONDS` gives a warning (for the single-offset model: "the clocks drift
by about N ppm", and the option to use).  :func:`axxb_cv.association.crosscheck` runs it.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from axxb_cv.errors import DegenerateMotionError, InvalidInputError, HandEyeError
from axxb_cv.streams import PoseStream

from .options import hint, hinted
from ._offset_search import (CHANNELS, TimeOffset, _check_channels, _estimate_offset, _refine_at,
                            _refinement_warnings, default_window)

__all__ = ["ClockModel", "DriftCheck", "fit_clock_drift", "segment_offsets", "check_drift", "warp_eye_times",
           "SEGMENT_SECONDS", "SEGMENT_SEARCH", "MIN_SEGMENTS", "REJECT_SIGMAS", "DRIFT_SIGMAS",
           "DRIFT_MIN_SECONDS"]

#: Seconds of eye stream per segment (the recording is cut into ``max(3, round(duration /
#: SEGMENT_SECONDS))`` equal segments): a few minutes hold thousands of windows, so a
#: segment's offset is known to a fraction of a millisecond, while a drift of 100 ppm
#: moves it by only 15 ms from a segment's middle to its ends.
SEGMENT_SECONDS = 300.0
#: Segments are searched within this many seconds of the offset they are expected at:
#: the whole recording's (a drifting offset still peaks near its mean) or the line's.
SEGMENT_SEARCH = 1.0
#: Eye motions per segment at most, in the first pass (which only places the line well
#: enough for the second to search near it) and in the second: a segment's standard error
#: falls as one over the square root of its motions, its cost grows with them.
FIRST_PASS_MOTIONS = 1500
SEGMENT_MOTIONS = 5000
#: At least this many segments, and this many with an offset, for a line that can be
#: checked (two points always lie on a line).
MIN_SEGMENTS = 3
#: Shortest segment (seconds): shorter ones hold too few windows for an offset.
MIN_SEGMENT_SECONDS = 10.0
#: A segment this many robust sigmas off the line is left out of the fit.
REJECT_SIGMAS = 4.0
#: :func:`check_drift` warns when the first and last segments' offsets differ from the
#: model's by more than this many sigmas ...
DRIFT_SIGMAS = 5.0
#: ... and by more than this many seconds (smaller errors matter little to X).
DRIFT_MIN_SECONDS = 2e-3
# The kinds of a segment estimate's warnings that make its offset unusable.
_BAD_SEGMENT = ("weak_correlation", "rival_offset", "range_edge", "bracket_edge")


@dataclass(eq=False)
class ClockModel:
    """A clock offset that drifts linearly: ``delta(t) = delta_0 + rate (t - t_0)``.

    Attributes
    ----------
    delta_0 : float
        Seconds: the offset at eye time ``t_0`` (the eye sample stamped ``t_0`` was taken at
        hand time ``t_0 + delta_0``).
    rate : float
        The drift, a fraction (dimensionless: seconds of offset per second of eye clock;
        1e-4 is 100 ppm).  Positive: the hand clock runs faster than the eye clock.
    t_0 : float
        Eye-clock time (seconds) of ``delta_0``: the middle of the eye stream.
    delta_0_std, rate_std : float
        One-sigma standard errors of ``delta_0`` (seconds) and ``rate`` (fraction).
    segment_bounds : ndarray, shape (k, 2)
        Eye-clock ``[start, stop]`` of each segment (seconds).
    segment_times : ndarray, shape (k,)
        Eye-clock time of each segment's offset (its information-weighted time; NaN for a
        segment without an estimate).
    segment_offsets, segment_std_errors : ndarray, shape (k,)
        Each segment's offset and its standard error (seconds; NaN without an estimate).
    segment_used : ndarray of bool, shape (k,)
        The segments the line rests on.
    birge_ratio : float
        ``sqrt(chi^2 / dof)`` of the used segments about the line (1 expected; the
        standard errors are scaled by it when it is larger).
    warnings : list of str
        What the fit gives away (few usable segments, a scatter beyond the segments'
        standard errors).
    """

    delta_0: float
    rate: float
    t_0: float
    delta_0_std: float
    rate_std: float
    segment_bounds: np.ndarray
    segment_times: np.ndarray
    segment_offsets: np.ndarray
    segment_std_errors: np.ndarray
    segment_used: np.ndarray
    birge_ratio: float = 1.0
    warnings: list = field(default_factory=list)

    @property
    def rate_ppm(self) -> float:
        """``rate`` in parts per million."""
        return 1e6 * self.rate

    @property
    def rate_std_ppm(self) -> float:
        """``rate_std`` in parts per million."""
        return 1e6 * self.rate_std

    def delta_at(self, t) -> np.ndarray:
        """The offset (seconds) at eye-clock times ``t`` (seconds)."""
        t = np.asarray(t, dtype=float)
        return self.delta_0 + self.rate * (t - self.t_0)

    def delta_std_at(self, t) -> np.ndarray:
        """One-sigma standard error (seconds) of :meth:`delta_at` (``delta_0`` and ``rate`` independent)."""
        t = np.asarray(t, dtype=float)
        return np.sqrt(self.delta_0_std ** 2 + (self.rate_std * (t - self.t_0)) ** 2)

    def to_dict(self) -> dict:
        """JSON-ready: ``model``, ``delta_0_s``, ``delta_0_std_s``, ``rate_ppm``, ``rate_std_ppm``, ``t_0_s``, segments."""
        def fl(x):
            return None if not np.isfinite(x) else float(x)
        return {
            "model": "offset+drift",
            "delta_0_s": float(self.delta_0), "delta_0_std_s": fl(self.delta_0_std),
            "rate_ppm": float(self.rate_ppm), "rate_std_ppm": fl(self.rate_std_ppm),
            "t_0_s": float(self.t_0), "birge_ratio": fl(self.birge_ratio),
            "segments": [
                {"start_s": float(a), "stop_s": float(b), "t_s": fl(t), "delta_s": fl(d), "std_error_s": fl(s),
                 "used": bool(u)}
                for (a, b), t, d, s, u in zip(self.segment_bounds, self.segment_times, self.segment_offsets,
                                              self.segment_std_errors, self.segment_used)
            ],
        }

    def __repr__(self) -> str:
        return (f"ClockModel(delta_0={self.delta_0:+.6f} s +- {self.delta_0_std:.2g} s, rate={self.rate_ppm:+.3f} "
                f"+- {self.rate_std_ppm:.2g} ppm, t_0={self.t_0:.3f} s, segments={int(self.segment_used.sum())}/"
                f"{len(self.segment_used)})")


def warp_eye_times(eye: PoseStream, rate: float, t_0: float) -> PoseStream:
    """``eye`` with its stamps ``t -> t + rate (t - t_0)``: a drift of ``rate`` about ``t_0`` removed.

    The hand time of the warped stamp ``t'`` is then ``t' + delta_0`` for every sample.
    """
    return eye._derived(t=eye.t + float(rate) * (eye.t - float(t_0)))


# ----------------------------------------------------------------------------------
# segment offsets
# ----------------------------------------------------------------------------------
def _segment_bounds(eye: PoseStream, segment_seconds: float, n_min: int = MIN_SEGMENTS) -> np.ndarray:
    n = max(n_min, int(round(eye.duration / segment_seconds)))
    if eye.duration / n < MIN_SEGMENT_SECONDS:
        raise InvalidInputError(hinted(
            f"the eye stream lasts {eye.duration:.3g} s: too short for a drift model, which needs at least "
            f"{n_min} segments of {MIN_SEGMENT_SECONDS:g} s; use the single-offset model (",
            hint("clock_model", "offset"), ")"))
    edges = np.linspace(eye.start, eye.end, n + 1)
    return np.stack([edges[:-1], edges[1:]], axis=1)


def _one_segment(hand, eye, lo, hi, center, search, window, h, xtol, channels, max_motions):
    """``(t, delta, std_error, usable)`` of the eye samples in ``[lo, hi]``, searched within ``center +- search``."""
    try:
        seg = eye.slice(lo, hi)
        reach = search + window + 4.0 * h
        part = hand.slice(max(hand.start, lo + center - reach), min(hand.end, hi + center + reach))
        # Shifted by the expected offset, the segment's own offset is within +-search of zero.
        est = _estimate_offset(part, seg.shifted(center), max_offset=search, window=window, grid_step=h,
                               min_overlap=0.3, xtol=xtol, channels=channels, max_motions=max_motions)
    except HandEyeError:  # InvalidInputError, DegenerateMotionError: no offset from this one
        return np.nan, np.nan, np.nan, False
    usable = not any(getattr(w, "kind", None) in _BAD_SEGMENT for w in est.warnings)
    usable = usable and np.isfinite(est.std_error) and est.std_error > 0
    return est.t_center - center, center + est.delta, est.std_error, usable


def segment_offsets(hand: PoseStream, eye: PoseStream, expected, *, window: float | None = None,
                    grid_step: float | None = None, channels=CHANNELS, segment_seconds: float = SEGMENT_SECONDS,
                    search: float = SEGMENT_SEARCH, xtol: float = 1e-5, bounds=None,
                    max_motions: int = SEGMENT_MOTIONS):
    """The clock offset of consecutive eye segments.

    Parameters
    ----------
    hand, eye : PoseStream
        The two streams (see :func:`axxb_cv.association.estimate_time_offset`).
    expected : float or callable
        Where each segment's offset is searched: within ``search`` seconds of this offset
        (seconds), or of ``expected(t)`` at the segment's middle ``t`` (eye clock).
    window, grid_step, channels, xtol
        As for :func:`axxb_cv.association.estimate_time_offset`.
    segment_seconds : float
        Seconds of eye stream per segment (:data:`SEGMENT_SECONDS`); at least
        :data:`MIN_SEGMENTS` segments.
    search : float
        Half-width (seconds) of each segment's search (:data:`SEGMENT_SEARCH`).
    bounds : array_like, shape (k, 2), optional
        Eye-clock ``[start, stop]`` of the segments instead of the even split.
    max_motions : int
        Eye motions per segment at most (evenly spread).

    Returns
    -------
    bounds : ndarray, shape (k, 2)
    times, offsets, std_errors : ndarray, shape (k,)
        Each segment's information-weighted eye time, offset and standard error
        (seconds); NaN where no offset could be estimated.
    usable : ndarray of bool, shape (k,)
        False where there is no estimate or the estimate warns of a weak correlation, a
        rival peak or an edge.
    """
    window = default_window(hand, eye) if window is None else float(window)
    h = 0.5 * max(hand.period, eye.period) if grid_step is None else float(grid_step)
    channels = _check_channels(channels)
    bounds = _segment_bounds(eye, segment_seconds) if bounds is None else np.asarray(bounds, dtype=float)
    centre = expected if callable(expected) else (lambda t, c=float(expected): c)
    rows = [_one_segment(hand, eye, lo, hi, float(centre(0.5 * (lo + hi))), search, window, h, xtol, channels,
                         int(max_motions)) for lo, hi in bounds]
    times, offsets, errors, usable = (np.array(c) for c in zip(*rows))
    return bounds, times, offsets, errors, usable.astype(bool)


# ----------------------------------------------------------------------------------
# the line
# ----------------------------------------------------------------------------------
def _fit_line(t, y, s, t_0, usable):
    """Robust weighted fit of ``y = a + b (t - t_0)``: ``(a, b, cov, used, birge)``.

    Weighted least squares on the usable points; points more than :data:`REJECT_SIGMAS`
    robust sigmas (the larger of 1 and 1.4826 times the median absolute normalised
    residual) off the line are left out and the fit repeated until nothing changes.
    """
    used = usable.copy()
    x = t - t_0
    for _ in range(len(t)):
        if used.sum() < 2:
            raise DegenerateMotionError(
                f"only {int(used.sum())} of {len(t)} segments gave a clock offset: no drift can be fitted "
                "(too little motion, or streams that do not overlap along the recording)")
        w = 1.0 / s[used] ** 2
        A = np.stack([np.ones(used.sum()), x[used]], axis=1)
        N = A.T @ (w[:, None] * A)
        cov = np.linalg.inv(N)
        a, b = cov @ (A.T @ (w * y[used]))
        z = np.full(len(t), np.inf)
        ok = np.isfinite(y) & np.isfinite(s)
        z[ok] = (y[ok] - a - b * x[ok]) / s[ok]
        scale = max(1.0, 1.4826 * float(np.median(np.abs(z[used])))) if used.sum() > 2 else 1.0
        keep = usable & (np.abs(z) <= REJECT_SIGMAS * scale)
        if keep.sum() < 2 or np.array_equal(keep, used):
            break
        used = keep
    dof = int(used.sum()) - 2
    birge = float(np.sqrt(np.sum(z[used] ** 2) / dof)) if dof > 0 else 1.0
    return float(a), float(b), cov * max(1.0, birge) ** 2, used, birge


def fit_clock_drift(hand: PoseStream, eye: PoseStream, offset: TimeOffset, *, xtol: float = 1e-5,
                    segment_seconds: float = SEGMENT_SECONDS, search: float = SEGMENT_SEARCH) -> TimeOffset:
    """The drift model from a single-offset estimate of the same streams (module notes).

    Parameters
    ----------
    hand, eye : PoseStream
        The streams ``offset`` was estimated on.
    offset : TimeOffset
        :func:`axxb_cv.association.estimate_time_offset` with ``model="offset"``: the centre
        of the segments' searches, and the window, grid step and channels they use.
    xtol : float
        Tolerance (seconds) of the refinements.
    segment_seconds, search : float
        As for :func:`segment_offsets`.

    Returns
    -------
    TimeOffset
        ``model="offset+drift"``: ``delta`` is ``delta_0`` (at ``clock.t_0``), refined on the
        warped eye stream with its score and standard error (which includes the rate's
        share where the stream's information is off-centre); ``clock`` is the
        :class:`ClockModel`; the coarse search is ``offset``'s.  The warnings are the
        coarse search's (rival, edge of the range), the final refinement's and the fit's.

    Raises
    ------
    InvalidInputError
        The eye stream is too short for :data:`MIN_SEGMENTS` segments of
        :data:`MIN_SEGMENT_SECONDS`.
    DegenerateMotionError
        Fewer than :data:`MIN_SEGMENTS` segments give an offset.
    """
    t_0 = 0.5 * (eye.start + eye.end)
    kw = dict(window=offset.window, grid_step=offset.grid_step, channels=offset.channels,
              segment_seconds=segment_seconds, search=search, xtol=xtol)
    bounds, times, offsets, errors, usable = segment_offsets(hand, eye, offset.delta, max_motions=FIRST_PASS_MOTIONS,
                                                             **kw)
    if usable.sum() < 2:
        raise DegenerateMotionError(
            f"only {int(usable.sum())} of {len(usable)} segments of the eye stream gave a clock offset within "
            f"{search:g} s of {offset.delta:+.3f} s; a drift model needs {MIN_SEGMENTS}")
    a1, b1, _, _, _ = _fit_line(times, offsets, errors, t_0, usable)
    # Second pass, on the stamps warped by the first line: what is left in each segment is a
    # small constant, so its standard error is the noise's alone (a drift inside a segment
    # would count as misfit and inflate it), and segments the first pass missed are searched
    # where the line puts them.
    warped = warp_eye_times(eye, b1, t_0)
    _, t_w, residual, errors, usable = segment_offsets(hand, warped, a1, bounds=t_0 + (1.0 + b1) * (bounds - t_0),
                                                       **kw)
    times = t_0 + (t_w - t_0) / (1.0 + b1)                    # back on the eye clock
    offsets = residual + b1 * (times - t_0)                    # delta(t) = residual + b1 (t - t_0)
    if usable.sum() < MIN_SEGMENTS:
        raise DegenerateMotionError(
            f"only {int(usable.sum())} of {len(usable)} segments of the eye stream gave a clock offset near the "
            f"drift line; a drift model needs {MIN_SEGMENTS}")
    a2, c, cov, used, birge = _fit_line(times, residual, errors, t_0, usable)
    b = b1 + c

    warnings = []
    if used.sum() < MIN_SEGMENTS:
        warnings.append(hinted(
            f"the clock drift rests on {int(used.sum())} of {len(used)} segments of the eye stream: a line "
            "through two points cannot be checked", kind="clock_fit"))
    if birge > 2.0 and used.sum() > 2:
        warnings.append(hinted(
            f"the segments' clock offsets scatter about the drift line {birge:.1f} times more than their "
            "standard errors allow: the drift may not be linear (a clock that was set, or a rate that "
            "changes with temperature); the standard errors are scaled up accordingly", kind="clock_fit"))

    # Refine delta_0 on the whole stream with the drift taken out.
    warped = warp_eye_times(eye, b, t_0)
    ref = _refine_at(hand, warped, a2, offset.window, offset.grid_step, xtol, offset.channels)
    rate_std = float(np.sqrt(cov[1, 1]))
    # A rate error eps leaves eps (t - t_0) in the warped stream, which moves the refined
    # delta_0 by eps (t_center - t_0).
    delta_0_std = float(np.hypot(ref.std_error, rate_std * (ref.t_center - t_0)))
    clock = ClockModel(delta_0=ref.delta, rate=b, t_0=t_0, delta_0_std=delta_0_std, rate_std=rate_std,
                       segment_bounds=bounds, segment_times=times, segment_offsets=offsets,
                       segment_std_errors=errors, segment_used=used, birge_ratio=birge, warnings=list(warnings))
    coarse = [w for w in offset.warnings if getattr(w, "kind", None) in ("rival_offset", "range_edge")]
    return replace(offset, delta=ref.delta, score=ref.score, std_error=delta_0_std, peak_curvature=ref.curvature,
                   n_motions=ref.n, channel_scores=ref.channel_scores, broad_curvature=ref.broad_curvature,
                   t_center=t_0, effective_windows=ref.effective_windows,
                   warnings=coarse + _refinement_warnings(ref, offset.max_offset) + warnings,
                   model="offset+drift", clock=clock)


def _ms(seconds: float) -> str:
    """Milliseconds as one reads them: ``135``, ``2.5``."""
    ms = abs(seconds) * 1e3
    return f"{ms:.0f}" if ms >= 10 else f"{ms:.2g}"


# ----------------------------------------------------------------------------------
# drift that a model ignores
# ----------------------------------------------------------------------------------
@dataclass(eq=False)
class DriftCheck:
    """The offsets at the start and the end of a recording against a clock model.

    Attributes
    ----------
    model : {"offset", "offset+drift"}
        The clock model checked.
    times : ndarray, shape (2,)
        Eye-clock times (seconds) of the first and the last segment's offsets.
    offsets, std_errors : ndarray, shape (2,)
        Their offsets and standard errors (seconds).
    predicted : ndarray, shape (2,)
        The model's offsets at ``times`` (seconds).
    excess : float
        Seconds: ``(offsets[1] - offsets[0]) - (predicted[1] - predicted[0])``, the change of
        the offset along the recording that the model does not account for.
    sigmas : float
        ``|excess|`` in units of its standard error.
    rate_ppm : float
        The drift rate the two offsets show, in ppm (``1e6 (offsets[1] - offsets[0]) /
        (times[1] - times[0])``).
    significant : bool
        ``sigmas > DRIFT_SIGMAS`` and ``|excess| > DRIFT_MIN_SECONDS``.
    warning : str or None
        The warning when ``significant``.
    """

    model: str
    times: np.ndarray
    offsets: np.ndarray
    std_errors: np.ndarray
    predicted: np.ndarray
    excess: float
    sigmas: float
    rate_ppm: float
    significant: bool
    warning: str | None = None

    def to_dict(self) -> dict:
        return {"model": self.model, "times_s": self.times.tolist(), "offsets_s": self.offsets.tolist(),
                "std_errors_s": self.std_errors.tolist(), "predicted_s": self.predicted.tolist(),
                "excess_s": float(self.excess), "sigmas": float(self.sigmas), "rate_ppm": float(self.rate_ppm),
                "significant": bool(self.significant), "warning": None if self.warning is None else str(self.warning)}


def check_drift(hand: PoseStream, eye: PoseStream, delta_at, *, model: str = "offset", window: float | None = None,
                channels=CHANNELS, segment_seconds: float = SEGMENT_SECONDS,
                search: float = SEGMENT_SEARCH) -> DriftCheck | None:
    """Does the clock offset change along the recording more than the model says?

    Parameters
    ----------
    hand, eye : PoseStream
        The streams.
    delta_at : callable
        The model's offset (seconds) at eye-clock times (seconds), e.g.
        ``Realignment.delta_at``.
    model : {"offset", "offset+drift"}
        Which model ``delta_at`` is (it words the warning).
    window, channels
        As for :func:`axxb_cv.association.estimate_time_offset`.
    segment_seconds, search : float
        The first and the last segment last ``min(segment_seconds, duration / 3)``; each is
        searched within ``search`` seconds of the model.

    Returns
    -------
    DriftCheck or None
        None when the recording is too short for two segments of
        :data:`MIN_SEGMENT_SECONDS` a segment apart, or a segment gives no usable offset.
    """
    length = min(float(segment_seconds), eye.duration / MIN_SEGMENTS)
    if length < MIN_SEGMENT_SECONDS:
        return None
    bounds = np.array([[eye.start, eye.start + length], [eye.end - length, eye.end]])
    _, times, offsets, errors, usable = segment_offsets(
        hand, eye, lambda t: float(np.asarray(delta_at(t))), window=window, channels=channels,
        search=search, bounds=bounds)
    if not usable.all():
        return None
    predicted = np.asarray(delta_at(times), dtype=float).reshape(2)
    excess = float((offsets[1] - offsets[0]) - (predicted[1] - predicted[0]))
    sigma = float(np.hypot(errors[0], errors[1]))
    sigmas = abs(excess) / sigma if sigma > 0 else float("inf")
    rate_ppm = float(1e6 * (offsets[1] - offsets[0]) / (times[1] - times[0]))
    significant = bool(sigmas > DRIFT_SIGMAS and abs(excess) > DRIFT_MIN_SECONDS)
    warning = None
    if significant:
        minutes = length / 60.0
        span = f"{minutes:.3g} min" if minutes >= 1 else f"{length:.3g} s"
        # The model's error grows linearly; from the middle to the ends of the recording it
        # reaches half of the excess per second times the duration.
        at_ends = 0.5 * abs(excess) / (times[1] - times[0]) * eye.duration
        if model == "offset":
            warning = hinted(
                f"the clocks drift by about {rate_ppm:+.3g} ppm: the clock offsets of the first and the last "
                f"{span} of the recording differ by {excess * 1e3:+.4g} ms ({sigmas:.0f} sigma), so the pairs of "
                f"a single offset are off by up to about {_ms(at_ends)} ms at the ends; use ",
                hint("clock_model", "offset+drift"), kind="clock_drift")
        else:
            warning = hinted(
                f"the clock offsets of the first and the last {span} of the recording differ from the drift "
                f"line by {excess * 1e3:+.3g} ms ({sigmas:.0f} sigma): the drift is not linear (a clock that "
                f"was set, or a rate that changes along the recording); the pairs are off by up to about "
                f"{_ms(at_ends)} ms at the ends", kind="clock_drift")
    return DriftCheck(model=model, times=times, offsets=offsets, std_errors=errors, predicted=predicted,
                      excess=excess, sigmas=float(sigmas), rate_ppm=rate_ppm, significant=significant,
                      warning=warning)
