"""One clock offset between a hand stream and an eye stream, from motion invariants.

The hand-eye transform X is unknown, but the rotation angle and the axial translation of
a motion survive conjugation by it (:mod:`axxb_cv.association._invariants`).  So the windowed
motions of the two streams, ``inv(T(t)) T(t + w)``, carry the same two scalar signals once
the clocks are aligned: ``eye(t) = hand(t + delta)`` with the README's ``delta`` (the eye
sample stamped ``t`` was taken at hand time ``t + delta``).  The search of this module
finds the ``delta`` that best aligns them (:func:`axxb_cv.association.estimate_time_offset`
with ``model="offset"``):

1. **Coarse search** over the whole admissible range ``[-max_offset, max_offset]``: both
   streams are resampled on uniform grids of step ``grid_step`` (SLERP + linear, no
   extrapolation; windows touching a gap are masked out), and the masked normalised
   cross-correlation of each signal is computed for every lag at once with FFTs.  The
   correlation at a lag is Pearson's r over the samples valid in both streams at that
   lag (the overlap), so gaps, dropped frames and different stream lengths do not bias
   it; lags whose overlap is below ``min_overlap`` are not scored.
2. **Refinement** to well below the sampling periods: the eye's windowed motions are taken
   between its own samples (no eye interpolation), the hand's are interpolated at the
   eye timestamps shifted by a continuous ``delta`` (from the hand stream low-passed over
   half an eye period, which keeps the score smooth in ``delta`` however fast and noisy
   the hand stream is; see :func:`_smoothed`), and the same correlation score is
   maximised by a bounded Brent search around the coarse peak.

The score's trust indicators are reported beside the answer: the peak correlation, the
best score outside the main lobe (repeated motions give several equal peaks), the
curvature of the refined peak and an approximate standard error, and plain-language
warnings.

Precision: the standard error is the sandwich of the score's least-squares form, with the
correlation of windows that share samples counted (a window's motion and the next one's
share an eye sample, and the smoothed hand correlates neighbouring ones) and with the
curvature of the peak taken over the refinement's bracket, about an eye period each way:
pose noise makes the score ripple on the time scale of the hand smoothing, and the
curvature at the top of a ripple is sharper than the peak's.  When the two curvatures
differ by more than a factor 2, or the refinement holds fewer than 20 independent
windows, a warning says that the data cannot back the precision.

Clocks that also run at different rates (``model="offset+drift"``) are the subject of
:mod:`axxb_cv.association._clock`, which runs this search on segments of the recording;
:mod:`axxb_cv.association._time_offset` offers both models.

Signals: channel ``"angle"`` is the rotation angle ``theta`` of the windowed motion; channel
``"screw"`` is ``sin(theta / 2) d`` with ``d`` the translation along the screw axis (the pitch
of :func:`axxb_cv.invariants.screw_invariants`): the same invariant weighted so that it fades
out smoothly where the window hardly rotates (``d`` itself rests on an axis that is pure noise
there and would dominate the correlation).  It is ``-2`` times the scalar dual part of the
motion's dual quaternion (Daniilidis' screw congruence).  Pearson's r does not see one
constant scale, so the two streams may even use different length units.  A sensor whose
scale is unknown (monocular visual odometry) usually has a scale that drifts over the
recording, which distorts the screw channel; ``channels=("angle",)`` uses the rotation angle
alone, which no scale reaches (what :func:`axxb_cv.association.realign` does with
``estimate_scale=True``).
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from scipy.optimize import minimize_scalar

from axxb_cv import geometry as geo
from axxb_cv.errors import DegenerateMotionError, InvalidInputError

from axxb_cv.invariants import relative_invariants
from ._invariants import windowed_invariants
from .options import FLAGS, hint, hinted, library_only
from axxb_cv.streams import PoseStream

__all__ = ["TimeOffset", "refine_near", "default_window", "CHANNELS", "WARNING_KINDS",
           "MAX_REFINE_MOTIONS", "SMOOTH_EYE_PERIODS", "MAX_GRID_POINTS"]

#: The refinement uses at most about this many eye motions (every few eye samples over the
#: recording): more only sharpen the standard error, which falls as one over the square root of their
#: number, while every evaluation of the score costs in proportion to it.
MAX_REFINE_MOTIONS = 20_000

#: The refinement low-passes the hand stream with a Gaussian of this many eye periods
#: (see :func:`_smoothed` for why): it removes the hand's noise and jitter on time scales the
#: eye cannot resolve anyway, without blurring the motion the eye sees, so the score is
#: smooth in delta and ``std_error`` reflects the real spread of delta
#: (``benchmarks/bench_realign.py`` reports the error of delta against the truth).
SMOOTH_EYE_PERIODS = 0.5
#: The coarse grids hold at most this many points per stream (the step grows beyond its
#: default for recordings longer than about 4.6 hours at a 30 Hz eye), which bounds the
#: FFTs' memory to about 100 MB.
MAX_GRID_POINTS = 1_000_000
# A coarse peak correlation below this is reported as weak.
_WEAK_SCORE = 0.5
# Another peak scoring above this fraction of the best is reported as a rival offset.
_RIVAL_FRACTION = 0.85
# The score "ripples" when the curvature of its parabola over the bracket is below this
# fraction of the curvature at the peak (the peak then sits on a ripple of the noise).
_ROUGH_RATIO = 0.5
# Fewer independent windows than this: the spread of the gradient, hence std_error, is
# estimated from too few of them to be more than a rough guide (its relative error is
# about one over the square root of twice their number).
_MIN_EFFECTIVE_WINDOWS = 20
#: The ``kind`` of every warning of a :class:`TimeOffset`: a weak correlation, a rival
#: offset, a peak at the edge of the search range or of the refinement's bracket, a
#: precision the data cannot back, a far peak confirmed (or replaced) by calibrating at
#: both candidates, and the drift model's own (its fit, or drift the chosen model ignores).
WARNING_KINDS = ("weak_correlation", "rival_offset", "range_edge", "bracket_edge", "imprecise",
                 "confirmed_offset", "clock_fit", "clock_drift")
#: The invariant signals (module notes): the rotation angle of the windowed motions, and their
#: translation along the screw axis weighted by ``sin(theta / 2)``.
CHANNELS = ("angle", "screw")


@dataclass(eq=False)
class TimeOffset:
    """The estimated clock offset between two streams and how far it can be trusted.

    Attributes
    ----------
    delta : float
        Seconds; the eye sample stamped ``t`` was taken at hand time ``t + delta``
        (the README's convention), so the hand pose of an eye sample is ``hand.interpolate(t + delta)``.
        With ``model="offset+drift"`` it is ``delta_0``, the offset at the eye time
        ``clock.t_0`` (the middle of the eye stream), and the offset at eye time ``t`` is
        :meth:`delta_at`.
    score : float
        Mean over the invariant signals of Pearson's r between hand and eye at ``delta``
        (with the drift model, on the eye stamps corrected for the drift; refined score,
        in [-1, 1]; 1 is a perfect match).
    offsets : ndarray, shape (k,)
        The coarse candidate offsets (seconds), ``grid_step`` apart, covering
        ``[-max_offset, max_offset]``.
    scores : ndarray, shape (k,)
        The coarse score at each offset; NaN where the two streams overlap too little to
        be scored.
    coarse_delta : float
        The coarse peak with a parabolic sub-step interpolation (seconds).
    std_error : float
        Approximate one-sigma uncertainty of ``delta`` (seconds): a sandwich estimate of
        the least-squares form of the score that counts the correlation of windows sharing
        samples and takes the curvature of the peak over about an eye period each way
        (module notes).
    peak_curvature : float
        ``-d^2 score / d delta^2`` at ``delta`` (1/s^2): how sharp the refined peak is.
    second_score : float or None
        The best coarse score outside the main lobe around the peak (None when the lobe
        covers every scored offset); close to ``score`` means another offset fits almost
        as well.
    second_delta : float or None
        Where that rival peak is (seconds).
    window : float
        Window length of the windowed motions (seconds).
    grid_step : float
        Step of the coarse grids (seconds).
    n_motions : int
        Eye motions used by the refinement.
    channel_scores : tuple of float
        Refined Pearson r of each signal of ``channels``.
    warnings : list of str
        Plain-language reasons to doubt ``delta``; empty when nothing looks wrong.  Each is a
        :class:`~axxb_cv.association.options.HintedText` whose ``kind`` is one of
        :data:`WARNING_KINDS`.
    channels : tuple of str
        The signals used, from :data:`CHANNELS`.
    broad_curvature : float
        ``-d^2 score / d delta^2`` of the parabola fitted to the score over the refinement's
        bracket (1/s^2).  Much below ``peak_curvature`` means the score ripples with the
        noise near its peak.
    t_center : float
        Eye-clock time (seconds) at which ``delta`` applies best when the offset varies
        along the recording: the mean time of the refinement's motions, each weighted by
        how much it constrains ``delta``.
    effective_windows : float
        About how many statistically independent windows the refinement's motions make
        (their span over the correlation reach).
    max_offset : float
        The half-width of the coarse search (seconds).
    model : {"offset", "offset+drift"}
        The clock model of the estimate.
    clock : ClockModel or None
        With ``model="offset+drift"``, the drift fit (:class:`axxb_cv.association._clock.ClockModel`:
        ``delta_0``, ``rate``, ``t_0``, their standard errors, the segment offsets); else None.
    """

    delta: float
    score: float
    offsets: np.ndarray
    scores: np.ndarray
    coarse_delta: float
    std_error: float
    peak_curvature: float
    second_score: float | None
    second_delta: float | None
    window: float
    grid_step: float
    n_motions: int
    channel_scores: tuple
    warnings: list = field(default_factory=list)
    channels: tuple = CHANNELS
    broad_curvature: float = float("nan")
    t_center: float = float("nan")
    effective_windows: float = float("nan")
    max_offset: float = float("nan")
    model: str = "offset"
    clock: object = None

    @property
    def reliable(self) -> bool:
        """True when no warning was raised."""
        return not self.warnings

    @property
    def rate(self) -> float:
        """The clock rate (a fraction: 1e-4 is 100 ppm); 0 for ``model="offset"``."""
        return 0.0 if self.clock is None else float(self.clock.rate)

    def delta_at(self, t) -> np.ndarray:
        """The offset (seconds) at eye-clock times ``t``: ``delta``, or the drift model's line."""
        t = np.asarray(t, dtype=float)
        if self.clock is None:
            return np.full(t.shape, float(self.delta))
        return self.clock.delta_at(t)

    def __repr__(self) -> str:
        second = "None" if self.second_score is None else f"{self.second_score:.3f} at {self.second_delta:+.3f} s"
        drift = "" if self.clock is None else f", rate={self.clock.rate * 1e6:+.3f} ppm"
        return (f"TimeOffset(delta={self.delta:+.6f} s{drift}, std_error={self.std_error:.2g} s, "
                f"score={self.score:.4f}, second={second}, window={self.window:g} s, n_motions={self.n_motions}, "
                f"warnings={len(self.warnings)})")


# ----------------------------------------------------------------------------------
# coarse search
# ----------------------------------------------------------------------------------
def _pick(angle, s, channels):
    """The signals of ``channels`` (names of :data:`CHANNELS`), in that order."""
    by_name = {"angle": angle, "screw": s}
    return [by_name[c] for c in channels]


def _grid_signals(stream: PoseStream, h: float, window: float, channels=CHANNELS):
    """Windowed invariants on ``stream``'s uniform grid ``start + k h``; zero where invalid."""
    n = int(np.floor((stream.duration - window) / h)) + 1
    if n < 2:
        return stream.start, np.zeros((len(channels), 0)), np.zeros(0, dtype=bool)
    grid = stream.start + h * np.arange(n)
    angle, _, s, valid = windowed_invariants(stream, grid, window)
    signals = np.stack(_pick(angle, s, channels))
    signals[:, ~valid] = 0.0
    return float(grid[0]), signals, valid


def _masked_correlation(f, mf, g, mg):
    """Pearson r of ``f`` (eye) against ``g`` (hand) at every lag, over the valid overlap.

    Parameters
    ----------
    f : ndarray, shape (c, M); mf : ndarray of bool, shape (M,)
    g : ndarray, shape (c, K); mg : ndarray of bool, shape (K,)

    Returns
    -------
    lags : ndarray of int, shape (M + K - 1,)
        ``L`` such that eye sample ``m`` is compared with hand sample ``m + L``.
    r : ndarray, shape (c, M + K - 1)
        Pearson's r per channel (NaN where a variance vanishes).
    count : ndarray, shape (M + K - 1,)
        Number of samples valid in both at each lag.

    Notes
    -----
    Every sum over the overlap, ``sum_m a[m] b[m + L]``, is a cross-correlation of two
    masked arrays, so all of them come from FFT products (Padfield's masked normalised
    cross-correlation).  Each channel is centred on its own valid mean first so that the
    variance differences do not cancel digits.
    """
    M, K = f.shape[1], g.shape[1]
    n = 1 << int(np.ceil(np.log2(M + K - 1)))
    mf_, mg_ = mf.astype(float), mg.astype(float)
    f = (f - (f @ mf_ / max(mf_.sum(), 1.0))[:, None]) * mf_
    g = (g - (g @ mg_ / max(mg_.sum(), 1.0))[:, None]) * mg_
    # corr(a, b)[L] = sum_m a[m] b[m + L] = irfft(conj(F(a)) F(b)): the eye side conjugated.
    Ff = np.fft.rfft(np.vstack([mf_[None], f, f * f]), n)
    Fg = np.fft.rfft(np.vstack([mg_[None], g, g * g]), n)
    c = f.shape[0]

    def corr(i, j):
        return np.fft.irfft(np.conj(Ff[i]) * Fg[j], n)

    count = corr(0, 0)
    sum_f = np.stack([corr(1 + k, 0) for k in range(c)])
    sum_g = np.stack([corr(0, 1 + k) for k in range(c)])
    sum_ff = np.stack([corr(1 + c + k, 0) for k in range(c)])
    sum_gg = np.stack([corr(0, 1 + c + k) for k in range(c)])
    sum_fg = np.stack([corr(1 + k, 1 + k) for k in range(c)])
    # Circular index -> lag: 0..K-1 are lags 0..K-1, n-(M-1)..n-1 are lags -(M-1)..-1.
    idx = np.concatenate([np.arange(n - (M - 1), n), np.arange(K)])
    lags = np.concatenate([np.arange(-(M - 1), 0), np.arange(K)])
    count = np.rint(count[idx])
    N = np.maximum(count, 1.0)
    sf, sg, sff, sgg, sfg = (a[:, idx] for a in (sum_f, sum_g, sum_ff, sum_gg, sum_fg))
    cov = sfg - sf * sg / N
    vf = sff - sf * sf / N
    vg = sgg - sg * sg / N
    # FFT rounding is ~1e-13 of the total sums; variances below that are no variance.
    tiny_f = 1e-10 * np.maximum(np.sum(f * f, axis=1), 1e-300)[:, None]
    tiny_g = 1e-10 * np.maximum(np.sum(g * g, axis=1), 1e-300)[:, None]
    ok = (vf > tiny_f) & (vg > tiny_g) & (count[None] >= 3)
    with np.errstate(invalid="ignore", divide="ignore"):
        r = np.where(ok, cov / np.sqrt(np.where(ok, vf * vg, 1.0)), np.nan)
    return lags, np.clip(r, -1.0, 1.0), count


def _main_lobe(scores: np.ndarray, k: int) -> tuple[int, int]:
    """Indices ``[lo, hi]`` of the contiguous run around ``k`` with score above half the peak."""
    level = 0.5 * scores[k]
    above = np.nan_to_num(scores, nan=-np.inf) > level
    lo = k
    while lo > 0 and above[lo - 1]:
        lo -= 1
    hi = k
    while hi < len(scores) - 1 and above[hi + 1]:
        hi += 1
    return lo, hi


# ----------------------------------------------------------------------------------
# refinement
# ----------------------------------------------------------------------------------
def _eye_motion_pairs(eye: PoseStream, window: float):
    """Index pairs ``(i, j)`` of the refinement's eye motions, no gap between them.

    ``j`` is the first sample at or after ``t_i + (k - 1/2) P``, with ``P`` the eye's median
    period and ``k`` the window in whole periods: ``window / P`` rounded up, unless it
    exceeds a whole number by less than a quarter.  Why: a threshold of exactly
    ``t_i + window`` falls on a sample whenever the window is a whole number of periods
    (0.5 s at 30 Hz is 15), and the timestamps' last digits, their jitter or their rounding
    then decide motion by motion between ``k`` and ``k + 1`` periods; the threshold half a
    period from every nominal sample time leaves no such choice.  Likewise the count
    itself: rounding ``window / P = 15`` up would flip to 16 when a rounding of the stamps
    lengthens the median period by a microsecond, and rounding to the nearest would flip
    at 12.5 (0.5 s at 25 Hz); a quarter past a whole number is a ratio no usual rate and
    window give.  Each choice moves the estimate by a fraction of its standard error.
    """
    t = eye.t
    k = max(1, int(np.ceil(window / eye.period - 0.25)))
    j = np.searchsorted(t, t + (k - 0.5) * eye.period, side="left")
    i = np.flatnonzero(j < len(t))
    j = j[i]
    # Gaps crossed between i and j: the count of long intervals before j minus before i.
    long_before = np.concatenate([[0], np.cumsum(np.diff(t) > eye.max_gap)])
    ok = long_before[j] == long_before[i]
    return i[ok], j[ok]


def _zscore(x):
    sd = x.std()
    return (x - x.mean()) / (sd if sd > 0 else 1.0)


# The smoothing kernel ends at this many standard deviations (see _smoothed).
_KERNEL_CUT = 3.0


def _smoothed(stream: PoseStream, sigma: float) -> PoseStream:
    """The stream's poses low-passed by a Gaussian of ``sigma`` seconds, at the same timestamps.

    Why: with linear interpolation between noisy samples, the interpolated noise changes
    at a rate ``noise / period`` as ``delta`` moves, so a fast noisy (or jittery) hand
    stream makes the score rough on the scale of its sampling period and moves its
    maximum by up to a period.  Smoothing over a fixed time scale makes that rate
    ``noise / sigma`` whatever the sampling rate.  The kernel is symmetric, so it does not
    shift the signal in time; it weighs neighbours by their actual time distance and never
    reaches across a gap.  It is the Gaussian minus its value at ``3 sigma``, zero beyond:
    a weight that falls continuously to zero, so that which neighbours take part never
    depends on a count of samples (``3 sigma`` is exactly 5 periods of a 100 Hz hand
    against a 30 Hz eye, where a hard cut would include or drop the fifth neighbour on the
    last digit of the median period).  Positions are averaged linearly and
    sign-continuous quaternions by their normalised weighted sum (the chordal mean, exact
    to O(angle^3) over a kernel spanning a few hundredths of a radian).
    """
    cut = _KERNEL_CUT * sigma
    # +1: jitter (up to a period between two samples) can bring the neighbour one index
    # further than cut / period inside the cut.
    K = int(min(np.ceil(cut / stream.period) + 1, 50))
    if sigma <= 0 or cut < 0.5 * stream.period:
        return stream
    t, n = stream.t, len(stream.t)
    qp = np.concatenate([stream.quaternions, stream.positions], axis=1)  # (n, 7): q | p
    seg = np.concatenate([[0], np.cumsum(np.diff(t) > stream.max_gap)])  # gap-free segment id
    floor = np.exp(-0.5 * _KERNEL_CUT ** 2)
    wsum = np.zeros(n)
    acc = np.zeros((n, 7))
    base = np.arange(n)
    for k in range(-K, K + 1):  # 2K + 1 vectorised passes over the whole stream
        idx = np.clip(base + k, 0, n - 1)
        w = np.maximum(np.exp(-0.5 * ((t[idx] - t) / sigma) ** 2) - floor, 0.0)
        w[(seg[idx] != seg) | (idx != base + k)] = 0.0  # across a gap, or beyond an end
        wsum += w
        acc += w[:, None] * qp[idx]
    qm = acc[:, :4] / np.linalg.norm(acc[:, :4], axis=1, keepdims=True)
    pm = acc[:, 4:] / wsum[:, None]
    return PoseStream._trusted(t, geo.make_transform(geo.matrix_from_quat(qm), pm), max_gap=stream.max_gap,
                               name=stream.name, quaternions=qm)


class _RefineProblem:
    """The continuous score of ``delta`` on fixed eye motions (hand interpolated)."""

    def __init__(self, hand: PoseStream, eye: PoseStream, window: float, center: float, half_width: float,
                 smooth: float = 0.0, channels=CHANNELS, max_motions: int = MAX_REFINE_MOTIONS):
        self.channels = tuple(channels)
        if smooth > 0:
            hand = _smoothed(hand, smooth)
        self.smooth = float(smooth)
        i, j = _eye_motion_pairs(eye, window)
        ti, tj = eye.t[i], eye.t[j]
        # Keep only motions whose hand ends are interpolable for every delta of the bracket,
        # so the score is a smooth function of delta (no motions appearing or vanishing).
        ok = hand.valid_at(ti + center, margin=half_width) & hand.valid_at(tj + center, margin=half_width)
        i, j, ti, tj = i[ok], j[ok], ti[ok], tj[ok]
        stride = -(-len(eye.t) // max_motions)  # ceil: from the stream's length alone
        if stride > 1:
            # Every stride-th eye sample by index, not evenly spread over the motions kept:
            # a motion gained or lost at an edge (a stamp rounded) then leaves the others as
            # they are, instead of shifting the whole selection.
            keep = (i % stride) == 0
            i, j, ti, tj = i[keep], j[keep], ti[keep], tj[keep]
        self.n = len(i)
        if self.n < 10:
            raise DegenerateMotionError(
                f"only {self.n} eye motions of window {window:g} s overlap the hand stream near "
                f"delta = {center:+.4f} s; the time offset cannot be refined (the streams barely overlap)"
            )
        q, p = eye.quaternions, eye.positions
        angle, _, s = relative_invariants(q[i], p[i], q[j], p[j])
        self.eye_signals = _pick(angle, s, self.channels)
        self.eye_z = [_zscore(x) for x in self.eye_signals]
        self.hand, self.ti, self.tj = hand, ti, tj
        self.span = float(np.median(tj - ti))

    def hand_signals(self, delta):
        q1, p1, _ = self.hand._interpolate_qp(self.ti + delta)
        q2, p2, _ = self.hand._interpolate_qp(self.tj + delta)
        angle, _, s = relative_invariants(q1, p1, q2, p2)
        return _pick(angle, s, self.channels)

    def channel_scores(self, delta):
        return [float(np.mean(_zscore(a) * b)) for a, b in zip(self.hand_signals(delta), self.eye_z)]

    def score(self, delta):
        return float(np.mean(self.channel_scores(delta)))

    def gradient_terms(self, delta, eps):
        """Per motion, ``g_k = sum_c J_ck e_ck`` and ``sum_c J_ck^2`` at ``delta``.

        ``1 - r = mean((z_hand - z_eye)^2) / 2``, so maximising the score is least squares
        in the z-scored residuals ``e = z_hand - z_eye``, whose derivative in delta ``J`` is
        taken by central differences of step ``eps`` seconds; ``sum_k g_k`` is the
        derivative of the least-squares objective.
        """
        zc = [_zscore(a) for a in self.hand_signals(delta)]
        zp = [_zscore(a) for a in self.hand_signals(delta + eps)]
        zm = [_zscore(a) for a in self.hand_signals(delta - eps)]
        g = np.zeros(self.n)
        jj = np.zeros(self.n)
        for c, p, m, e in zip(zc, zp, zm, self.eye_z):
            J = (p - m) / (2 * eps)
            g += J * (c - e)
            jj += J * J
        return g, jj


def _pair_sum(g, tm, span):
    """``sum_k sum_l g_k g_l`` over the pairs with ``|tm_k - tm_l| <= span`` (``tm`` sorted)."""
    v = float(np.sum(g * g))
    for m in range(1, len(g)):  # one vectorised pass per lag in motion index
        close = (tm[m:] - tm[:-m]) <= span
        if not close.any():
            break
        v += 2.0 * float(np.sum(g[m:] * g[:-m] * close))
    return v


@dataclass
class _Refined:
    """What :func:`_refine` found (private: :class:`TimeOffset` carries it to the caller)."""

    delta: float
    score: float
    channel_scores: tuple
    curvature: float
    broad_curvature: float
    std_error: float
    n: int
    t_center: float
    at_edge: bool
    bracket: tuple
    effective_windows: float


def _refine(problem: _RefineProblem, center: float, h: float, xtol: float, hand_period: float,
            eye_period: float) -> _Refined:
    """The maximum of ``problem``'s score within ``center +- 2 h`` (seconds), and its precision.

    Nine probes spaced ``h / 2`` locate the peak, a bounded Brent search refines it.

    The standard error is a sandwich ``sqrt(V) / H`` of the least-squares form of the score
    (:meth:`_RefineProblem.gradient_terms`), with two corrections to treating the motions as
    independent measurements:

    - ``V``, the variance of the objective's derivative ``sum_k g_k``, counts the products
      ``g_k g_l`` of every two motions whose poses are correlated: motions less than one
      window plus the hand smoothing's reach (and an eye period for jitter) apart share an
      eye sample or hand samples (a truncated, flat-kernel HAC estimate).
    - ``H``, the curvature of the objective, is that of the least-squares parabola through
      the nine probes (``+-2 h``, about an eye period each way) rather than the second
      derivative at the peak or the Gauss-Newton ``sum J^2``.  Noise in the hand stream
      makes the score ripple on the time scale of the smoothing; an estimate at the top of
      a ripple sees the ripple's curvature, which is sharper than the peak's and would
      make the standard error too small by the ratio of the two.

    ``effective_windows`` is the span of the motions over the correlation reach: roughly
    the number of independent windows behind ``V``.
    """
    half = 2.0 * h
    probe = np.linspace(center - half, center + half, 9)
    values = np.array([problem.score(d) for d in probe])
    b = int(np.argmax(values))
    step = probe[1] - probe[0]
    lo_b, hi_b = probe[max(b - 1, 0)], probe[min(b + 1, len(probe) - 1)]
    res = minimize_scalar(lambda d: -problem.score(d), bounds=(lo_b, hi_b), method="bounded",
                          options={"xatol": float(xtol)})
    delta = float(res.x) if -res.fun >= values[b] else float(probe[b])
    channel = problem.channel_scores(delta)
    score = float(np.mean(channel))
    eps = min(1e-3, 0.25 * step)
    curvature = -(problem.score(delta + eps) - 2 * score + problem.score(delta - eps)) / eps ** 2
    # Least-squares parabola through the probes, in units of the bracket (conditioning).
    u = (probe - center) / half
    a2 = np.polyfit(u, values, 2)[0]
    broad = float(-2.0 * a2 / half ** 2)

    g, jj = problem.gradient_terms(delta, eps)
    tm = 0.5 * (problem.ti + problem.tj)
    t_center = float(np.sum(jj * tm) / np.sum(jj)) if np.sum(jj) > 0 else float(np.mean(tm))
    reach = problem.span + 2.0 * (_KERNEL_CUT * problem.smooth + hand_period) + eye_period
    v_independent = float(np.sum(g * g))
    # A flat kernel can come out below the independent sum (neighbouring windows that share
    # a sample are anti-correlated); it cannot be below zero.
    v = max(_pair_sum(g, tm, reach), 0.1 * v_independent)
    # Objective = n * (number of channels) * (1 - score): its curvature from the score's.
    H = problem.n * len(problem.channels) * broad
    std_error = float(np.sqrt(v) / H) if H > 0 else float("inf")
    return _Refined(delta=delta, score=score, channel_scores=tuple(channel), curvature=float(curvature),
                    broad_curvature=broad, std_error=std_error, n=problem.n, t_center=t_center,
                    at_edge=b in (0, len(probe) - 1), bracket=(float(probe[0]), float(probe[-1])),
                    effective_windows=float((tm[-1] - tm[0]) / reach))


# ----------------------------------------------------------------------------------
# public entry
# ----------------------------------------------------------------------------------
def _check_stream(x, name):
    if not isinstance(x, PoseStream):
        raise InvalidInputError(f"{name} is a {type(x).__name__}; expected a PoseStream "
                                "(read_poses(path) or PoseStream(t, T))")
    return x


def _positive(name, value):
    v = float(value)
    if not (np.isfinite(v) and v > 0):
        what = hint(name, value) if name in FLAGS else f"{name}={value!r}"
        raise InvalidInputError(hinted(what, "; expected a positive number of seconds"))
    return v


def default_window(hand: PoseStream, eye: PoseStream) -> float:
    """The default window: 0.5 s, or 8 periods of the slower stream if that is longer.

    Long enough that the windowed rotation is well above the pose noise (the rotation over a
    window grows with its length, the noise of its two end poses does not), short enough to
    keep the motion's variations in time.
    """
    return max(0.5, 8.0 * max(hand.period, eye.period))


def _estimate_offset(hand, eye, *, max_offset, window, grid_step, min_overlap, xtol, channels,
                     max_motions=MAX_REFINE_MOTIONS) -> TimeOffset:
    """:func:`axxb_cv.association.estimate_time_offset` with ``model="offset"`` on checked streams."""
    max_offset = _positive("max_offset", max_offset)
    window = default_window(hand, eye) if window is None else _positive("window", window)
    if grid_step is None:
        h = max(0.5 * max(hand.period, eye.period), max(hand.duration, eye.duration) / MAX_GRID_POINTS)
    else:
        h = _positive("grid_step", grid_step)
    channels = _check_channels(channels)
    min_overlap = float(min_overlap)
    if not 0.0 < min_overlap <= 1.0:
        raise InvalidInputError(f"min_overlap={min_overlap!r}; expected a fraction in (0, 1]")
    for s in (hand, eye):
        if s.duration <= window + 2 * h:
            raise InvalidInputError(f"the {s.name} stream lasts {s.duration:.3g} s, not longer than the "
                                    f"window {window:g} s: no windowed motions to compare")

    # --- coarse: every lag of the two grids at once
    a_h, g, mg = _grid_signals(hand, h, window, channels)
    a_e, f, mf = _grid_signals(eye, h, window, channels)
    if mg.sum() < 3 or mf.sum() < 3:
        raise InvalidInputError("fewer than 3 valid windowed motions in a stream (gaps everywhere?)")
    lags, r, count = _masked_correlation(f, mf, g, mg)
    offsets_all = a_h - a_e + lags * h
    keep = np.abs(offsets_all) <= max_offset
    if not keep.any():
        raise InvalidInputError(hinted(
            "no offset within ", hint("max_offset", max_offset), " s makes the streams overlap: the hand "
            f"stream spans [{hand.start:.3f}, {hand.end:.3f}] s and the eye [{eye.start:.3f}, {eye.end:.3f}] s; "
            "are they from the same session, with timestamps in the same unit? raise ", hint("max_offset"),
            " if the clocks differ more"
        ))
    offsets = offsets_all[keep]
    count = count[keep]
    r = r[:, keep]
    enough = count >= min_overlap * min(mf.sum(), mg.sum())
    n_ok = np.sum(np.isfinite(r), axis=0)
    scores = np.where(enough & (n_ok > 0), np.nansum(r, axis=0) / np.maximum(n_ok, 1), np.nan)
    if not np.any(np.isfinite(scores)):
        if not enough.any():
            raise InvalidInputError(hinted(
                f"at no offset within +-{max_offset:g} s (", hint("max_offset"), ") do the streams overlap by "
                f"{min_overlap:.0%}", library_only(f" (min_overlap={min_overlap:g})"), " of the shorter one (hand "
                f"[{hand.start:.3f}, {hand.end:.3f}] s, eye [{eye.start:.3f}, {eye.end:.3f}] s)"
            ))
        raise DegenerateMotionError(
            "the windowed-motion invariants do not vary in one of the streams (no motion, or "
            "constant motion): no time offset can be told apart"
        )
    k = int(np.nanargmax(scores))
    coarse = float(offsets[k])
    if 0 < k < len(scores) - 1 and np.isfinite(scores[k - 1]) and np.isfinite(scores[k + 1]):
        y0, y1, y2 = scores[k - 1], scores[k], scores[k + 1]
        denom = y0 - 2 * y1 + y2
        if denom < 0:
            coarse += float(np.clip(0.5 * (y0 - y2) / denom, -0.5, 0.5)) * h
    lo, hi = _main_lobe(scores, k)
    outside = np.ones(len(scores), dtype=bool)
    outside[lo:hi + 1] = False
    outside &= np.isfinite(scores)
    second_score = second_delta = None
    if outside.any():
        k2 = int(np.flatnonzero(outside)[np.argmax(scores[outside])])
        second_score, second_delta = float(scores[k2]), float(offsets[k2])

    # --- refinement: continuous delta, eye motions between its own samples
    ref = _refine_at(hand, eye, coarse, window, h, xtol, channels, max_motions)

    warnings = []
    if second_score is not None and second_score > _RIVAL_FRACTION * scores[k]:
        warnings.append(hinted(
            f"another offset, {second_delta:+.3f} s, fits almost as well (score {second_score:.3f} against "
            f"{scores[k]:.3f} at {coarse:+.3f} s): the motion may repeat; lower ", hint("max_offset"),
            " to exclude the wrong one, or give the offset (", hint("delta"), ") if it is known",
            kind="rival_offset"))
    beyond = abs(ref.delta) > max_offset
    if k <= 1 or k >= len(scores) - 2 or beyond:  # within a grid step of +-max_offset, or refined past it
        warnings.append(_range_edge_warning(ref.delta, coarse, max_offset, h, len(scores)))
    warnings += _refinement_warnings(ref, max_offset)
    return TimeOffset(delta=ref.delta, score=ref.score, offsets=offsets, scores=scores, coarse_delta=coarse,
                      std_error=ref.std_error, peak_curvature=ref.curvature, second_score=second_score,
                      second_delta=second_delta, window=window, grid_step=h, n_motions=ref.n,
                      channel_scores=ref.channel_scores, warnings=warnings, channels=channels,
                      broad_curvature=ref.broad_curvature, t_center=ref.t_center,
                      effective_windows=ref.effective_windows, max_offset=max_offset)


def _range_edge_warning(delta, coarse, max_offset, h, n_offsets):
    """The warning for a peak at (or refined beyond) the edge of ``[-max_offset, max_offset]``.

    It names ``delta``, the offset returned (the refined one), so that it agrees with what
    is printed beside it; the coarse peak, when the refinement moved by more than half a
    grid step, and a grid too coarse for the range (a stream at a tenth of a hertz or
    slower: stamps in another unit than seconds) are said too.
    """
    where = "beyond" if abs(delta) > max_offset else "at"
    text = f"the best offset {delta:+.3f} s lies {where} the edge of the search range +-{max_offset:g} s"
    if abs(delta - coarse) > 0.5 * h:
        text += f" (refined from the coarse peak at {coarse:+.3f} s)"
    coarse_grid = ""
    if n_offsets < 10:
        coarse_grid = (f"; but the coarse search had only {n_offsets} candidate offsets, {h:.3g} s apart (half the "
                       "slower stream's sample period): are the timestamps in seconds?")
    return hinted(text, ": the true offset may be beyond it; raise ", hint("max_offset"), coarse_grid,
                  kind="range_edge")


def _refine_at(hand, eye, center, window, h, xtol, channels, max_motions=MAX_REFINE_MOTIONS) -> _Refined:
    """The refinement around ``center`` (seconds), the hand low-passed over half an eye period."""
    # The motions must stay interpolable over the bracket (+-2 h) and the finite differences
    # taken at its ends (at most 1 ms beyond it).
    problem = _RefineProblem(hand, eye, window, center, 2.0 * h + 2e-3, smooth=SMOOTH_EYE_PERIODS * eye.period,
                             channels=channels, max_motions=max_motions)
    return _refine(problem, center, h, xtol, hand.period, eye.period)


def _refinement_warnings(ref: _Refined, max_offset) -> list:
    """What the refined peak itself gives away: a weak match, an edge, a precision it cannot back."""
    out = []
    if ref.score < _WEAK_SCORE:
        out.append(hinted(
            f"the hand and eye motion invariants correlate weakly at the best offset (r = {ref.score:.2f}): "
            "the streams may not record the same motion, the eye may be very noisy, or the offset "
            f"is outside +-{max_offset:g} s (", hint("max_offset"), "); do not trust delta", kind="weak_correlation"))
    if ref.at_edge:
        out.append(hinted(
            f"the refinement ended at the edge of its bracket [{ref.bracket[0]:+.4f}, {ref.bracket[1]:+.4f}] s: the "
            "coarse peak and the refined score disagree", kind="bracket_edge"))
    if ref.curvature > 0 and ref.broad_curvature < _ROUGH_RATIO * ref.curvature:
        out.append(hinted(
            f"the offset score ripples near its peak (curvature over the bracket "
            f"{ref.broad_curvature / ref.curvature:.2f} times the one at delta): pose noise dominates the "
            f"motion of a window, so delta may sit on a ripple of the noise rather than at the peak; "
            f"std_error ({ref.std_error * 1e3:.2g} ms) allows for that, but is itself rough: a recording with "
            "more motion, or a longer window", library_only(" (window)"), ", gives a sharper offset",
            kind="imprecise"))
    if ref.effective_windows < _MIN_EFFECTIVE_WINDOWS:
        out.append(hinted(
            f"the refinement rests on about {ref.effective_windows:.0f} independent windows: too few to "
            f"tell the precision of delta; std_error ({ref.std_error * 1e3:.2g} ms) may be off by half or more",
            kind="imprecise"))
    return out


def refine_near(hand: PoseStream, eye: PoseStream, offset: TimeOffset, center: float) -> TimeOffset:
    """``offset`` refined at another candidate ``center`` (seconds), e.g. its rival peak.

    The coarse search of ``offset`` is kept (offsets, scores, window, grid step, channels);
    the refinement, its score and its precision are those around ``center``, and the
    rival is then ``offset``'s own refined peak.  Used by :func:`axxb_cv.association.realign`
    to confirm a far peak against a close rival.
    """
    hand = _check_stream(hand, "hand")
    eye = _check_stream(eye, "eye")
    ref = _refine_at(hand, eye, float(center), offset.window, offset.grid_step, 1e-5, offset.channels)
    return replace(offset, delta=ref.delta, score=ref.score, coarse_delta=float(center), std_error=ref.std_error,
                   peak_curvature=ref.curvature, second_score=offset.score, second_delta=offset.delta,
                   n_motions=ref.n, channel_scores=ref.channel_scores, broad_curvature=ref.broad_curvature,
                   t_center=ref.t_center, effective_windows=ref.effective_windows,
                   warnings=_refinement_warnings(ref, offset.max_offset), model="offset", clock=None)


def _check_channels(channels) -> tuple:
    """``channels`` as a non-empty tuple of distinct names of :data:`CHANNELS`."""
    names = (channels,) if isinstance(channels, str) else tuple(channels)
    if not names or any(c not in CHANNELS for c in names) or len(set(names)) != len(names):
        raise InvalidInputError(f"channels={channels!r}; expected a non-empty selection of {CHANNELS}")
    return names
