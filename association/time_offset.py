"""The time offset between a hand stream and an eye stream, from motion invariants.

The hand-eye transform X is unknown, but the rotation angle and the axial translation of
a motion survive conjugation by it (:mod:`axxb_cv.association.invariants`).  So the windowed
motions of the two streams, ``inv(T(t)) T(t + w)``, carry the same two scalar signals once
the clocks are aligned: ``eye(t) = hand(t + delta)`` with the README's ``delta`` (the eye
sample stamped ``t`` was taken at hand time ``t + delta``).  :func:`estimate_time_offset`
finds the ``delta`` that best aligns them:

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

Signals: channel ``"angle"`` is the rotation angle ``theta`` of the windowed motion; channel
``"screw"`` is ``sin(theta / 2) d`` with ``d`` the translation along the screw axis (the pitch
of :func:`axxb_cv.association.screw_invariants`): the same invariant weighted so that it fades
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

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize_scalar

from axxb_cv import geometry as geo
from axxb_cv.errors import DegenerateMotionError, InvalidInputError

from .invariants import relative_invariants, windowed_invariants
from .options import FLAGS, hint, hinted, library_only
from axxb_cv.streams import PoseStream

__all__ = ["TimeOffset", "estimate_time_offset"]

#: The refinement uses at most this many eye motions (evenly spread over the recording):
#: more only sharpen the standard error, which falls as one over the square root of their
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
    score : float
        Mean over the two invariant signals of Pearson's r between hand and eye at
        ``delta`` (refined score, in [-1, 1]; 1 is a perfect match).
    offsets : ndarray, shape (k,)
        The coarse candidate offsets (seconds), ``grid_step`` apart, covering
        ``[-max_offset, max_offset]``.
    scores : ndarray, shape (k,)
        The coarse score at each offset; NaN where the two streams overlap too little to
        be scored.
    coarse_delta : float
        The coarse peak with a parabolic sub-step interpolation (seconds).
    std_error : float
        Approximate one-sigma uncertainty of ``delta`` (seconds) from the residuals and
        the slope of the hand signal with respect to ``delta`` (a sandwich estimate that
        treats the motions as independent; windows that share samples make it
        optimistic by a small factor).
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
        Plain-language reasons to doubt ``delta``; empty when nothing looks wrong.
    channels : tuple of str
        The signals used, from :data:`CHANNELS`.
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

    @property
    def reliable(self) -> bool:
        """True when no warning was raised."""
        return not self.warnings

    def __repr__(self) -> str:
        second = "None" if self.second_score is None else f"{self.second_score:.3f} at {self.second_delta:+.3f} s"
        return (f"TimeOffset(delta={self.delta:+.6f} s, std_error={self.std_error:.2g} s, score={self.score:.4f}, "
                f"second={second}, window={self.window:g} s, n_motions={self.n_motions}, "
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
    """Index pairs ``(i, j)``: sample ``j`` the first at or after ``t_i + window``, no gap between."""
    t = eye.t
    j = np.searchsorted(t, t + window, side="left")
    i = np.flatnonzero(j < len(t))
    j = j[i]
    # Gaps crossed between i and j: the count of long intervals before j minus before i.
    long_before = np.concatenate([[0], np.cumsum(np.diff(t) > eye.max_gap)])
    ok = long_before[j] == long_before[i]
    return i[ok], j[ok]


def _zscore(x):
    sd = x.std()
    return (x - x.mean()) / (sd if sd > 0 else 1.0)


def _smoothed(stream: PoseStream, sigma: float) -> PoseStream:
    """The stream's poses low-passed by a Gaussian of ``sigma`` seconds, at the same timestamps.

    Why: with linear interpolation between noisy samples, the interpolated noise changes
    at a rate ``noise / period`` as ``delta`` moves, so a fast noisy (or jittery) hand
    stream makes the score rough on the scale of its sampling period and moves its
    maximum by up to a period.  Smoothing over a fixed time scale makes that rate
    ``noise / sigma`` whatever the sampling rate.  The kernel is symmetric, so it does not
    shift the signal in time; it weighs neighbours by their actual time distance and never
    reaches across a gap.  Positions are averaged linearly and sign-continuous quaternions
    by their normalised weighted sum (the chordal mean, exact to O(angle^3) over a kernel
    spanning a few hundredths of a radian).
    """
    K = int(min(np.ceil(3.0 * sigma / stream.period), 50))
    if K < 1:
        return stream
    t, n = stream.t, len(stream.t)
    qp = np.concatenate([stream.quaternions, stream.positions], axis=1)  # (n, 7): q | p
    seg = np.concatenate([[0], np.cumsum(np.diff(t) > stream.max_gap)])  # gap-free segment id
    wsum = np.zeros(n)
    acc = np.zeros((n, 7))
    base = np.arange(n)
    for k in range(-K, K + 1):  # 2K + 1 vectorised passes over the whole stream
        idx = np.clip(base + k, 0, n - 1)
        w = np.exp(-0.5 * ((t[idx] - t) / sigma) ** 2)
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
                 smooth: float = 0.0, channels=CHANNELS):
        self.channels = tuple(channels)
        if smooth > 0:
            hand = _smoothed(hand, smooth)
        i, j = _eye_motion_pairs(eye, window)
        ti, tj = eye.t[i], eye.t[j]
        # Keep only motions whose hand ends are interpolable for every delta of the bracket,
        # so the score is a smooth function of delta (no motions appearing or vanishing).
        ok = hand.valid_at(ti + center, margin=half_width) & hand.valid_at(tj + center, margin=half_width)
        i, j, ti, tj = i[ok], j[ok], ti[ok], tj[ok]
        if len(i) > MAX_REFINE_MOTIONS:
            keep = np.linspace(0, len(i) - 1, MAX_REFINE_MOTIONS).round().astype(int)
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

    def hand_signals(self, delta):
        q1, p1, _ = self.hand._interpolate_qp(self.ti + delta)
        q2, p2, _ = self.hand._interpolate_qp(self.tj + delta)
        angle, _, s = relative_invariants(q1, p1, q2, p2)
        return _pick(angle, s, self.channels)

    def channel_scores(self, delta):
        return [float(np.mean(_zscore(a) * b)) for a, b in zip(self.hand_signals(delta), self.eye_z)]

    def score(self, delta):
        return float(np.mean(self.channel_scores(delta)))

    def std_error(self, delta, eps):
        """Sandwich standard error of delta for the least squares form of the score.

        ``1 - r = mean((z_hand - z_eye)^2) / 2``, so maximising the score is least squares
        in the z-scored residuals ``e``; with ``J = de/d delta`` (central differences),
        ``var(delta) = sum J^2 e^2 / (sum J^2)^2``.
        """
        zc = [_zscore(a) for a in self.hand_signals(delta)]
        zp = [_zscore(a) for a in self.hand_signals(delta + eps)]
        zm = [_zscore(a) for a in self.hand_signals(delta - eps)]
        num = den = 0.0
        for c, p, m, e in zip(zc, zp, zm, self.eye_z):
            J = (p - m) / (2 * eps)
            res = c - e
            num += float(np.sum(J * J * res * res))
            den += float(np.sum(J * J))
        return float(np.sqrt(num) / den) if den > 0 else float("inf")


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


def estimate_time_offset(hand: PoseStream, eye: PoseStream, *, max_offset: float = 20.0,
                         window: float | None = None, grid_step: float | None = None,
                         min_overlap: float = 0.3, xtol: float = 1e-5,
                         channels=CHANNELS) -> TimeOffset:
    """Estimate the clock offset ``delta`` between a hand stream and an eye stream.

    Parameters
    ----------
    hand : PoseStream
        The robot's poses (gripper2base or base2gripper: the invariants do not depend on
        which), hand clock.
    eye : PoseStream
        The sensor's poses (target2cam or cam2target, likewise), eye clock.
    max_offset : float
        The admissible range is ``[-max_offset, max_offset]`` seconds; the coarse search
        covers all of it.
    window : float, optional
        Window length ``w`` (seconds) of the windowed motions ``inv(T(t)) T(t + w)``.
        Default :func:`default_window`: max(0.5 s, 8 periods of the slower stream).
    grid_step : float, optional
        Step of the coarse grids (seconds).  Default: half the slower stream's median
        period (16.7 ms for a 30 Hz eye), or longer for recordings beyond
        :data:`MAX_GRID_POINTS` steps.
    min_overlap : float
        Offsets at which fewer than this fraction of the shorter signal's valid samples
        overlap the other stream are not scored (little overlap gives spurious
        correlations).
    xtol : float
        Absolute tolerance (seconds) of the refinement.
    channels : sequence of str, default ("angle", "screw")
        The invariant signals to align (module notes): ``("angle",)`` for an eye whose
        length scale is unknown or drifts, which only the screw channel sees.

    Returns
    -------
    TimeOffset

    Raises
    ------
    InvalidInputError
        Not PoseStreams, non-positive parameters, or no offset within ``max_offset``
        at which the streams overlap enough.
    DegenerateMotionError
        The invariant signals do not vary (no motion) so no offset can be told apart.

    Notes
    -----
    The coarse score is computed for every lag of the grids at once (FFT), which costs
    ``O(n log n)`` in the recording length; the refinement evaluates the continuous score
    at nine probes around the coarse peak, then in a bounded Brent search, on at most
    :data:`MAX_REFINE_MOTIONS` motions.  ``tests/test_time_offset.py`` checks the accuracy
    of ``delta`` on simulated streams with jitter, dropped samples, a gap and pose noise,
    and ``benchmarks/bench_realign.py`` measures it on an hour of streams.
    """
    hand = _check_stream(hand, "hand")
    eye = _check_stream(eye, "eye")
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
    half = 2.0 * h
    problem = _RefineProblem(hand, eye, window, coarse, half, smooth=SMOOTH_EYE_PERIODS * eye.period,
                             channels=channels)
    probe = np.linspace(coarse - half, coarse + half, 9)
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
    std_error = problem.std_error(delta, eps)

    warnings = []
    if score < _WEAK_SCORE:
        warnings.append(hinted(
            f"the hand and eye motion invariants correlate weakly at the best offset (r = {score:.2f}): "
            "the streams may not record the same motion, the eye may be very noisy, or the offset "
            f"is outside +-{max_offset:g} s (", hint("max_offset"), "); do not trust delta"
        ))
    if second_score is not None and second_score > _RIVAL_FRACTION * scores[k]:
        warnings.append(hinted(
            f"another offset, {second_delta:+.3f} s, fits almost as well (score {second_score:.3f} against "
            f"{scores[k]:.3f} at {coarse:+.3f} s): the motion may repeat; lower ", hint("max_offset"),
            " to exclude the wrong one, or give the offset (", hint("delta"), ") if it is known"
        ))
    if k <= 1 or k >= len(scores) - 2:  # the peak within a grid step of +-max_offset
        warnings.append(hinted(
            f"the best offset {coarse:+.3f} s lies at the edge of the search range +-{max_offset:g} s: "
            "the true offset may be beyond it; raise ", hint("max_offset")
        ))
    if b in (0, len(probe) - 1):
        warnings.append(
            f"the refinement ended at the edge of its bracket [{probe[0]:+.4f}, {probe[-1]:+.4f}] s: the "
            "coarse peak and the refined score disagree"
        )
    return TimeOffset(delta=delta, score=score, offsets=offsets, scores=scores, coarse_delta=coarse,
                      std_error=std_error, peak_curvature=float(curvature), second_score=second_score,
                      second_delta=second_delta, window=window, grid_step=h, n_motions=problem.n,
                      channel_scores=tuple(channel), warnings=warnings, channels=channels)


def _check_channels(channels) -> tuple:
    """``channels`` as a non-empty tuple of distinct names of :data:`CHANNELS`."""
    names = (channels,) if isinstance(channels, str) else tuple(channels)
    if not names or any(c not in CHANNELS for c in names) or len(set(names)) != len(names):
        raise InvalidInputError(f"channels={channels!r}; expected a non-empty selection of {CHANNELS}")
    return names
