"""RANSAC for hand-eye calibration with the dual-quaternion method.

J. Schmidt, F. Vogt and H. Niemann, "Robust hand-eye calibration of an endoscopic surgery robot
using dual quaternions", Pattern Recognition (DAGM) 2003, pp. 548-556 (the review, section 4.1):
hypotheses of X from minimal samples of motions solved by Daniilidis' dual-quaternion method,
inconsistent samples rejected cheaply by the screw invariants, the consensus found by residuals
on SE(3), and X refitted on it.

Conventions (the README's): motions satisfy ``A_k X = X B_k``; eye-in-hand ``A_ij = inv(G_j) G_i``,
``B_ij = C_j inv(C_i)`` with ``G`` = gripper2base, ``C`` = target2cam and ``X`` = cam2gripper;
transforms are float64 ``(m, 4, 4)``; quaternions ``(w, x, y, z)``; dual quaternions
``[real, dual]`` with ``dual = 0.5 (0, t) real``.  Lengths keep the input's unit in every
public attribute; inside, they are divided by the motions' RMS translation so that thresholds
and tolerances do not depend on the unit.

The algorithm, step by step (each constant is named below with its reason):

1. Screw invariants (:mod:`axxb_cv.invariants`): every motion's angle gap
   ``|theta_A - theta_B|`` and pitch gap ``|d_A - d_B|``, zero up to noise for any X.  Their
   25th percentiles give X-free noise scales (the lower quartile still measures the inliers
   when up to ~75 % of the motions are corrupted, where the median would not).  When the
   motions' pose pairs ``(i, j)`` are known, the scales are those of each motion's *index
   gap* ``|j - i|`` (see "Drift" below); otherwise one scale holds for all motions.
2. The sampling pool: motions whose gaps are within ``_GATE_SIGMAS`` noise scales and whose
   rotation is at least ``min_rotation_deg`` away from 0 and from 180 degrees (at 0 the axis,
   at 180 the sign of the quaternion is not determined by the data, and the dual-quaternion
   equations need both).
3. Trials: ``min_samples`` distinct pool motions; a sample whose gripper axes lie within
   ``min_axis_angle_deg`` of parallel is skipped as degenerate, one whose pairwise axis angles
   differ between the gripper and the camera side (an invariant of a pair of motions: ``R_X``
   maps the camera axes onto the gripper axes) as inconsistent.  The others are solved all
   at once by a vectorised Daniilidis solve (:func:`dual_quaternion_hypotheses`), and scored
   by their consensus on *all* motions (MSAC score as tie-break).  Trials run in batches but
   are accounted one by one, so ``n_trials_`` is what a sequential loop would give.
4. Adaptive trial count (scikit-learn's ``RANSACRegressor`` formula):
   ``N = log(1 - p) / log(1 - w^s)`` with ``p = stop_probability``, ``w`` the inlier ratio of the
   best consensus within the pool and ``s = min_samples``; skipped samples count as trials.
5. Local optimisation: X is refitted on the consensus with ``final_method``; with the default
   threshold the threshold is re-estimated from the consensus residuals (per index gap when
   the pairs are known); repeat until the consensus no longer changes.

Drift.  Poses that are measured by chaining relative measurements (visual odometry, dead
reckoning) drift: the error of the motion between poses ``i`` and ``j`` grows with the number
of steps ``|j - i|`` between them (a random walk: its standard deviation with the square root
of the gap, faster for translations, whose error also takes the rotation drift times the
lever arm; :func:`axxb_cv.synthetic.drift.drifting_poses` simulates it).  One threshold for
all motions then either rejects the motions between distant poses, although no pose is an
outlier, or accepts gross errors between near ones.  So, when the pose pairs are known
(:meth:`DualQuaternionRANSAC.fit_poses`, ``fit(A, B, pairs)``, or motions recognised as all
pairs ``i < j`` of a recording in cv2's order, which is what
``calibrate_hand_eye(select="ransac")`` passes), every noise scale and threshold is a function
of the gap fitted from the data:

- the motions are binned by gap (bins growing geometrically, ``_GAP_BIN_RATIO``, with at least
  ``_MIN_BIN_MOTIONS`` motions each, so that a bin's robust statistic is stable);
- per bin the robust statistic of step 1 (X-free) or of step 5 (the consensus residuals);
- the bin values made non-decreasing in the gap by isotonic regression weighted by the bin
  counts (scikit-learn's ``isotonic_regression``): drift only adds error with the gap, and
  pooling adjacent bins that violate this damps the noise of small bins.  No growth law is
  assumed: the square root of a random walk, the faster growth of translations, and the
  flat profile of white noise alone are all fitted;
- every motion gets the value of its bin (bins without data the value of the nearest smaller
  gap);
- the caps and floors below apply per motion.  A motion whose fitted thresholds exceed the
  caps (poses so far apart that their drift is of the order of the motions themselves) is not
  judged by its residuals, which could neither tell drift from a gross error nor be trusted
  with a threshold grown that far: it is an inlier when neither of its poses is an outlier
  pose, as the judged motions tell (:func:`outlier_poses`; ``judged_mask_``).

Without drift the profile is flat up to noise and the thresholds are those of a single scale;
with only one bin (few motions, or consecutive pairs) the behaviour is exactly that of a
single scale.

The residual on SE(3) of a motion under X is the pair

- rotation: the angle between ``R_A R_X`` and ``R_X R_B`` (degrees in the attributes);
- translation: ``|R_A t_X + t_A - R_X t_B - t_X|`` (the input's length unit),

the same as :class:`axxb_cv.HandEyeResult`'s, and a motion is an inlier when both are within
its thresholds ``motion_thresholds_[k] = (rotation_deg, translation)``; ``residuals_`` is the
larger of the two ratios residual / threshold (an inlier has ``residuals_ <= 1``).
"""
from __future__ import annotations

import math
from itertools import combinations
from math import isqrt

import numpy as np
from numpy.typing import ArrayLike

from axxb_cv import geometry as geo
from axxb_cv._validation import as_pairs, as_transform_batch
from axxb_cv._api import calibrate_hand_eye
from axxb_cv.errors import DegenerateMotionError, InvalidInputError
from axxb_cv.invariants import gaps_of, screw_invariants
from axxb_cv._motions import PoseMotions, translation_rms
from axxb_cv._outliers import outlier_poses
from axxb_cv.registry import Kind, get_method, method_name
from axxb_cv.solvers import solve_full

from ._support import MotionSelector

__all__ = [
    "DualQuaternionRANSAC", "dual_quaternion_hypotheses", "dynamic_max_trials", "outlier_poses",
    "recording_pairs",
]

# --------------------------------------------------------------------------- constants
# Noise model behind the thresholds: a residual vector with independent N(0, s^2) components
# has a half-normal projection on one direction (median 0.6745 s, lower quartile 0.3186 s) and,
# in 3-D, a Maxwell-distributed norm (median 1.5382 s).  The angle and pitch gaps are (close
# to) projections, the SE(3) residuals of X are norms.
_HALF_NORMAL_Q25 = 0.3186
_MAXWELL_MEDIAN = 1.5382
#: Gate of the sampling pool and of the pair test, in X-free noise scales: generous, since a
#: good motion left out of the pool only costs sampling efficiency (it still counts in the
#: consensus), while a bad one let in costs a trial.
_GATE_SIGMAS = 5.0
#: Default threshold = this many times the median residual of the consensus.  For Maxwell
#: residuals that is 5.4 noise scales (2 inliers in 10^6 lost); for 1-D residuals 2.4 (2 %):
#: the default has to hold for both, since which one translation residuals resemble depends on
#: the lever arms of the scene.
_MEDIAN_FACTOR = 3.5
#: Minimal-sample hypotheses are noisier than the refit on the consensus (two motions instead
#: of all): the first-stage threshold is this much wider than the final one.
_MINIMAL_SAMPLE_INFLATION = 2.0
#: Thresholds are capped at this fraction of the typical motion (median gripper rotation angle;
#: RMS motion translation): a threshold of the order of the motions themselves would accept
#: motions that X does not explain, and turn "no consensus" into an arbitrary answer.
_MAX_THRESHOLD_FRACTION = 1.0 / 3.0
#: Smallest noise scale (radians; RMS motion translations): noise-free data are consistent to
#: rounding, ~1e-15, and a zero scale would reject every motion.
_SCALE_FLOOR = 1e-9
#: Default least consensus: this fraction of the motions (and min_samples + 2).
_MIN_INLIER_FRACTION = 0.1
#: Local-optimisation rounds at most (each round only moves the motions near the threshold in
#: or out of the consensus, so few are needed; the cap ends a cycle between two consensuses).
_MAX_REFITS = 20
#: Hypothesis x motion products evaluated at once (bounds memory: ~10 arrays of 9 floats each).
_EVAL_CHUNK = 1 << 17
#: First batch of trials; doubled every batch.  With the defaults (``p = 0.99``, two-motion
#: samples) the adaptive count is at most 16 once more than half of the pool are inliers.
_FIRST_BATCH = 16
#: Index-gap bins grow geometrically by this ratio: under a random walk the noise scale changes
#: by its square root, ~12 % from one bin to the next, well below the margin between a
#: threshold and the residuals it accepts.
_GAP_BIN_RATIO = 1.25
#: Least motions per gap bin: the median of 30 Maxwell-distributed residuals is within ~10 %
#: of the true one (one standard deviation), the lower quartile of 30 half-normal invariant gaps
#: within ~35 %, which the isotonic fit across bins and the wider first-stage threshold absorb.
_MIN_BIN_MOTIONS = 30
#: Motions recognised as all pairs of a recording when the composition ``A_ij = A_0j inv(A_0i)``
#: (and likewise B) holds to this (rotation entries; translations relative to the largest one):
#: rounding of products of float64 transforms is ~1e-15, while motions of different poses
#: differ in the first digits.
_COMPOSITION_TOLERANCE = 1e-9
_EPS = np.finfo(float).eps


def dynamic_max_trials(n_inliers: int, n_samples: int, min_samples: int, probability: float) -> float:
    """Trials needed to draw one all-inlier sample with the given probability.

    ``N = log(1 - p) / log(1 - w^s)`` with ``w = n_inliers / n_samples`` (Fischler & Bolles
    1981; the formula of scikit-learn's ``RANSACRegressor``).

    Parameters
    ----------
    n_inliers, n_samples : int
        Size of the best consensus so far and of the population samples are drawn from.
    min_samples : int
        Sample size ``s``.
    probability : float
        ``p`` in ``[0, 1]``.

    Returns
    -------
    float
        ``ceil(N)``; ``0`` for ``p = 0`` and ``inf`` when no sample can be all-inlier.
    """
    ratio = n_inliers / float(n_samples) if n_samples > 0 else 0.0
    nom = max(_EPS, 1.0 - probability)
    denom = max(_EPS, 1.0 - ratio ** min_samples)
    if nom == 1.0:
        return 0.0
    if denom == 1.0:
        return math.inf
    return float(abs(math.ceil(math.log(nom) / math.log(denom))))


def recording_pairs(A: np.ndarray, B: np.ndarray):
    """The pose pairs ``(i, j)`` of motions that are all pairs ``i < j`` of one recording, or None.

    ``calibrate_hand_eye`` (``pairs="all"``, its default) and cv2 form the motions of ``n``
    poses as every ``i < j`` in cv2's order (``i`` ascending, then ``j``); the first ``n - 1``
    are then ``(0, j)``, and every motion is their composition
    ``A_ij = inv(H_j) H_i = A_0j inv(A_0i)``, ``B_ij = C_j inv(C_i) = B_0j inv(B_0i)``.  This holds
    to rounding for such motions whatever the poses (outliers included), and for nothing else.

    Parameters
    ----------
    A, B : ndarray, shape (m, 4, 4)
        Validated motions, any length unit.

    Returns
    -------
    ndarray of int, shape (m, 2), or None
        The pairs when ``m = n (n - 1) / 2`` for some ``n >= 3`` and every motion is the
        composition above; None otherwise.
    """
    m = len(A)
    n = (1 + isqrt(1 + 8 * m)) // 2
    if n < 3 or n * (n - 1) // 2 != m:
        return None
    i, j = np.nonzero(np.tri(n, n, -1, dtype=bool).T)   # cv2's order, as axxb_cv._pairs
    for T in (A, B):
        P = np.concatenate([np.eye(4)[None], T[:n - 1]])  # P_k = T_0k, P_0 = I
        P_inv = geo.se3_inverse(P)
        scale = max(float(np.abs(T[:, :3, 3]).max()), _EPS)
        # In chunks, so that the memory of the check is bounded whatever the number of motions.
        for s in range(0, m, _EVAL_CHUNK):
            sl = slice(s, s + _EVAL_CHUNK)
            err = P[j[sl]] @ P_inv[i[sl]] - T[sl]
            if (np.abs(err[:, :3, :3]).max() > _COMPOSITION_TOLERANCE
                    or np.abs(err[:, :3, 3]).max() > _COMPOSITION_TOLERANCE * scale):
                return None
    return np.column_stack([i, j]).astype(np.intp)


def _gap_bins(gaps: np.ndarray):
    """Bins of index gaps: ``labels (m,)`` in order of the gap, and their number.

    Distinct gaps are grouped by ``floor(log(gap) / log(_GAP_BIN_RATIO))``; a bin is closed at a
    group boundary once it holds ``_MIN_BIN_MOTIONS`` motions, and a short last bin joins the
    one before it.
    """
    u, inverse, counts = np.unique(gaps, return_inverse=True, return_counts=True)
    group = np.floor(np.log(np.maximum(u, 1)) / np.log(_GAP_BIN_RATIO) + 1e-9).astype(np.intp)
    label = np.empty(len(u), dtype=np.intp)
    b, held = 0, 0
    for k in range(len(u)):   # a loop over the distinct gaps (at most the number of poses)
        label[k] = b
        held += counts[k]
        if held >= _MIN_BIN_MOTIONS and (k + 1 == len(u) or group[k + 1] != group[k]):
            b, held = b + 1, 0
    if held and b > 0:        # the last bin is short: it joins the one before
        label[label == b] = b - 1
    return label[inverse.ravel()], int(label.max()) + 1


def _binned_statistic(values: np.ndarray, labels: np.ndarray, n_bins: int, q: float,
                      mask: np.ndarray):
    """Per bin the ``q``-quantile (linear interpolation, as ``np.quantile``) of the masked values.

    Returns ``(stat (n_bins,), counts (n_bins,))``; ``stat`` is NaN in empty bins.  One sort of
    all values by (bin, value) instead of a quantile per bin.
    """
    sel = np.flatnonzero(mask)
    v, lab = values[sel], labels[sel]
    order = np.lexsort((v, lab))
    v = v[order]
    counts = np.bincount(lab, minlength=n_bins)
    start = np.concatenate([[0], np.cumsum(counts)[:-1]])
    last = np.maximum(counts - 1, 0)
    pos = q * last
    lo = np.floor(pos).astype(np.intp)
    hi = np.minimum(lo + 1, last)
    frac = pos - lo
    stat = np.full(n_bins, np.nan)
    ok = counts > 0
    a, b = v[start[ok] + lo[ok]], v[start[ok] + hi[ok]]
    stat[ok] = a + (b - a) * frac[ok]
    return stat, counts


def _nondecreasing(stat: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Isotonic (non-decreasing) fit of bin values weighted by their counts; empty bins filled.

    Empty bins take the fitted value of the nearest non-empty bin of a smaller gap (of the
    first non-empty bin before it).
    """
    from sklearn.isotonic import isotonic_regression

    ok = counts > 0
    out = np.full(len(stat), np.nan)
    if not ok.any():
        return out
    out[ok] = isotonic_regression(stat[ok], sample_weight=counts[ok].astype(float), increasing=True)
    idx = np.maximum.accumulate(np.where(ok, np.arange(len(stat)), -1))
    first = int(np.flatnonzero(ok)[0])
    return out[np.where(idx < 0, first, idx)]


def _span(values: np.ndarray, fmt: str = ".3g") -> str:
    """``"a"`` for equal values, ``"a-b"`` (smallest to largest) otherwise: for messages."""
    lo, hi = float(np.min(values)), float(np.max(values))
    return f"{lo:{fmt}}" if lo == hi else f"{lo:{fmt}}-{hi:{fmt}}"


# --------------------------------------------------------------------------- kernels
def dual_quaternion_hypotheses(dA: np.ndarray, dB: np.ndarray):
    """Daniilidis' dual-quaternion solution of ``A_k X = X B_k`` for many small samples at once.

    Parameters
    ----------
    dA, dB : ndarray, shape (K, s, 8)
        Unit dual quaternions ``[real, dual]`` of the ``s >= 2`` motions of each of ``K``
        samples, with the signs of A and B chosen alike (real parts ``w >= 0`` away from a
        rotation of pi, as :func:`axxb_cv.geometry.dualquat_from_transform` gives).

    Returns
    -------
    X : ndarray, shape (K, 4, 4)
        The solutions, in the length unit of the dual parts.
    ok : ndarray of bool, shape (K,)
        False where the sample does not determine X (the null space of the stacked system
        has dimension above 2: parallel axes or no rotation) or the solve was not finite;
        ``X`` is the identity there.

    Notes
    -----
    Per motion, the 6x8 block ``S_k`` of the review's eq. 26 (Daniilidis 1999, eq. 31) in the
    vector parts ``a, a'`` of ``A_k`` and ``b, b'`` of ``B_k`` annihilates ``x = (q_X, q'_X)``.
    The two eigenvectors ``v1, v2`` of the smallest eigenvalues of ``sum_k S_k^T S_k`` span the
    solutions; ``x = alpha v1 + beta v2`` must satisfy ``q . q' = 0`` (eq. 24), a quadratic form
    in ``(alpha, beta)`` whose zeros on the unit circle come from its 2x2 eigen-decomposition
    (Daniilidis' eqs. 34-35, solved without dividing by a coefficient that may vanish).  Of the
    two zeros the one with the larger real part is kept and scaled to ``|q| = 1``.  With noise
    the form can be definite (no exact zero): its eigenvector of the smallest ``|eigenvalue|``
    is used then, and the consensus judges the hypothesis.
    """
    K = dA.shape[0]
    a, ap = dA[..., 1:4], dA[..., 5:8]
    b, bp = dB[..., 1:4], dB[..., 5:8]
    S = np.zeros(dA.shape[:-1] + (6, 8))
    S[..., 0:3, 0] = a - b
    S[..., 0:3, 1:4] = geo.hat(a + b)
    S[..., 3:6, 0] = ap - bp
    S[..., 3:6, 1:4] = geo.hat(ap + bp)
    S[..., 3:6, 4] = a - b
    S[..., 3:6, 5:8] = geo.hat(a + b)
    M = np.einsum("ksri,ksrj->kij", S, S)
    lam, V = np.linalg.eigh(M)
    top = np.maximum(lam[:, -1], 1e-300)
    ok = lam[:, 2] > 1e-10 * top  # a third (near-)zero eigenvalue: X is not determined
    v1, v2 = V[:, :, 0], V[:, :, 1]
    u1, w1, u2, w2 = v1[:, :4], v1[:, 4:], v2[:, :4], v2[:, 4:]
    Q = np.empty((K, 2, 2))
    Q[:, 0, 0] = np.einsum("ka,ka->k", u1, w1)
    Q[:, 1, 1] = np.einsum("ka,ka->k", u2, w2)
    Q[:, 0, 1] = Q[:, 1, 0] = 0.5 * (np.einsum("ka,ka->k", u1, w2) + np.einsum("ka,ka->k", u2, w1))
    mu, E = np.linalg.eigh(Q)
    span = mu[:, 1] - mu[:, 0]
    indefinite = (mu[:, 0] <= 0.0) & (mu[:, 1] >= 0.0) & (span > 0.0)
    safe_span = np.where(indefinite, span, 1.0)
    c0 = np.sqrt(np.where(indefinite, mu[:, 1] / safe_span, 1.0))
    c1 = np.sqrt(np.where(indefinite, -mu[:, 0] / safe_span, 0.0))
    # Definite form (noise): the direction where it is smallest in magnitude.
    nearest = np.where(np.abs(mu[:, 0]) <= np.abs(mu[:, 1]), 0, 1)
    c0 = np.where(indefinite, c0, nearest == 0)
    c1 = np.where(indefinite, c1, nearest == 1)
    best = None
    for sign in (1.0, -1.0):
        y = c0[:, None] * E[:, :, 0] + sign * c1[:, None] * E[:, :, 1]  # (K, 2) on the circle
        x = y[:, :1] * v1 + y[:, 1:] * v2
        size = np.linalg.norm(x[:, :4], axis=1)
        if best is None:
            best, best_size = x, size
        else:
            take = size > best_size
            best = np.where(take[:, None], x, best)
            best_size = np.where(take, size, best_size)
    ok &= best_size > 1e-12
    x = best / np.where(ok, best_size, 1.0)[:, None]
    x[~ok] = np.r_[1.0, np.zeros(7)]
    X = geo.transform_from_dualquat(x)
    ok &= np.all(np.isfinite(X), axis=(1, 2))
    X[~ok] = np.eye(4)
    return X, ok


def _residual_quadratic_form(qA: np.ndarray, qB: np.ndarray) -> np.ndarray:
    """``N (16, 4 m)`` with ``conj(q_A q_X) (q_X q_B) = (q_X q_X^T).ravel() @ N`` per motion.

    The quaternion of ``(R_A R_X)^T (R_X R_B)`` is ``conj(q_X) conj(q_A) q_X q_B``: bilinear in
    ``conj(q_X)`` and ``q_X``, hence a quadratic form in ``q_X``, whose coefficients are the
    products for the basis quaternions ``e_a, e_b``.  Scoring K hypotheses on m motions is then
    one ``(K, 16) @ (16, 4 m)`` product instead of ``K m`` chains of 3x3 matrices.
    """
    m = len(qA)
    basis = np.eye(4)
    N = np.empty((4, 4, m, 4))
    left = geo.quat_multiply(geo.quat_conjugate(basis)[:, None], geo.quat_conjugate(qA)[None])  # (4, m, 4)
    right = geo.quat_multiply(basis[:, None], qB[None])  # (4, m, 4)
    for a in range(4):
        for b in range(4):
            N[a, b] = geo.quat_multiply(left[a], right[b])
    return N.reshape(16, 4 * m)


class _Motions:
    """Validated motions in normalised length units, with what every stage needs of them.

    ``pairs`` (m, 2), the pose indices ``(i, j)`` of the motions in temporal order, or None
    when unknown; ``gaps`` are then ``|j - i|``.
    """

    def __init__(self, A: np.ndarray, B: np.ndarray, pairs: np.ndarray | None = None):
        tA, tB = A[:, :3, 3], B[:, :3, 3]
        self.length_scale = translation_rms(tA, tB)     # PoseMotions' unit
        self.A_input, self.B_input = A, B
        self.RA, self.RB = A[:, :3, :3], B[:, :3, :3]
        self.tA, self.tB = tA / self.length_scale, tB / self.length_scale
        An = geo.make_transform(self.RA, self.tA)
        Bn = geo.make_transform(self.RB, self.tB)
        self.dA = geo.dualquat_from_transform(An)
        self.dB = geo.dualquat_from_transform(Bn)
        inv_A, inv_B = screw_invariants(An), screw_invariants(Bn)
        self.angle_A, self.angle_B = inv_A.angle, inv_B.angle
        self.angle_gap, self.pitch_gap = gaps_of(*inv_A, *inv_B)
        # Unit rotation axes (quaternion vector parts, w >= 0 so that theta is in [0, pi]).
        self.axis_A = self.dA[:, 1:4] / np.maximum(np.linalg.norm(self.dA[:, 1:4], axis=1), 1e-300)[:, None]
        self.axis_B = self.dB[:, 1:4] / np.maximum(np.linalg.norm(self.dB[:, 1:4], axis=1), 1e-300)[:, None]
        self._residual_form = _residual_quadratic_form(self.dA[:, :4], self.dB[:, :4])
        self._RA_minus_I = (self.RA - np.eye(3)).reshape(-1, 3)
        self.pairs = pairs
        if pairs is None:
            self.gaps = None
            self.gap_labels, self.n_bins = np.zeros(len(A), dtype=np.intp), 1
        else:
            self.gaps = np.abs(pairs[:, 1] - pairs[:, 0])
            self.gap_labels, self.n_bins = _gap_bins(self.gaps)

    def profile(self, values: np.ndarray, q: float, mask: np.ndarray) -> np.ndarray:
        """Per motion, the ``q``-quantile of ``values`` over the masked motions of its gap bin.

        The bin values are made non-decreasing in the gap (:func:`_nondecreasing`).  With one
        bin it is the plain quantile (``np.median`` for ``q = 0.5``) for every motion.

        Returns
        -------
        ndarray, shape (m,)
            NaN where no motion is masked at all.
        """
        if self.n_bins == 1:
            if not mask.any():
                return np.full(self.n, np.nan)
            v = values[mask]
            return np.full(self.n, np.median(v) if q == 0.5 else np.quantile(v, q))
        stat, counts = _binned_statistic(values, self.gap_labels, self.n_bins, q, mask)
        return _nondecreasing(stat, counts)[self.gap_labels]

    @property
    def n(self) -> int:
        return len(self.RA)

    def hypothesis_residuals(self, RX: np.ndarray, tX: np.ndarray):
        """Rotation (radians) and translation residuals of K hypotheses on all motions.

        Parameters
        ----------
        RX : ndarray, shape (K, 3, 3)
        tX : ndarray, shape (K, 3)
            Normalised length unit.

        Returns
        -------
        rot, trans : ndarray, shape (K, m)
            The angle between ``R_A R_X`` and ``R_X R_B``, and
            ``|(R_A - I) t_X + t_A - R_X t_B|`` (normalised units).
        """
        K, m = len(RX), self.n
        qX = geo.quat_from_matrix(RX)
        rot = np.empty((K, m))
        trans = np.empty((K, m))
        step = max(1, _EVAL_CHUNK // max(m, 1))
        for s in range(0, K, step):
            q = qX[s:s + step]
            k = len(q)
            # The residual quaternion is quadratic in q_X: one matrix product for all motions.
            r = (np.einsum("ka,kb->kab", q, q).reshape(k, 16) @ self._residual_form).reshape(k, m, 4)
            rot[s:s + step] = 2.0 * np.arctan2(np.linalg.norm(r[..., 1:], axis=-1), np.abs(r[..., 0]))
            t = tX[s:s + step]
            diff = ((self._RA_minus_I @ t.T).reshape(m, 3, k).transpose(2, 0, 1) + self.tA[None]
                    - self.tB[None] @ np.swapaxes(RX[s:s + step], 1, 2))
            trans[s:s + step] = np.linalg.norm(diff, axis=-1)
        return rot, trans

    def residuals(self, X: np.ndarray):
        """Rotation (rad) and normalised translation residuals of one X (input units), (m,) each."""
        rot, trans = self.hypothesis_residuals(X[None, :3, :3], X[None, :3, 3] / self.length_scale)
        return rot[0], trans[0]


# --------------------------------------------------------------------------- estimator
class DualQuaternionRANSAC(MotionSelector):
    """RANSAC hand-eye calibration: hypotheses from minimal samples by the dual-quaternion method.

    Schmidt, Vogt & Niemann (2003), the review, section 4.1; the trial loop follows scikit-learn's
    ``RANSACRegressor`` (``__init__`` only stores, ``fit`` validates and returns ``self``,
    fitted attributes end in ``_``, the number of trials adapts to the inlier ratio).  The
    module docstring describes the algorithm step by step.

    Parameters
    ----------
    residual_threshold : None or (float, float)
        ``(rotation_deg, translation)``: a motion is an inlier when its rotation residual is at
        most ``rotation_deg`` degrees and its translation residual at most ``translation`` (the
        input's length unit).  ``None`` (default) derives both from the data: first from the
        screw-invariant gaps (X-free), then ``3.5`` times the median residual of the consensus,
        re-estimated until the consensus is stable; capped at a third of the median gripper
        rotation angle and of the RMS motion translation (a larger threshold would accept
        motions that X does not explain).  With `gap_thresholds` and known pose pairs, both
        are functions of the index gap (module docstring, "Drift").
    max_trials : int, default 1000
        Most samples drawn (skipped ones included).
    min_samples : int, default 2
        Motions per sample; 2 (with non-parallel axes) is the minimum that determines X.
    stop_probability : float, default 0.99
        ``p`` of the adaptive trial count ``N = log(1 - p) / log(1 - w^s)``.
    final_method : str or int, default "park"
        Method of the refit on the consensus: any method of :func:`axxb_cv.solve_axxb` but the
        correspondence-free ``"batch"``.  ``"maximum_likelihood"`` needs the absolute poses:
        only with :meth:`fit_poses`, where the consensus search refits with Park.
    final_options : dict, optional
        Options of the final method (e.g. ``{"loss": "huber"}`` for ``"nonlinear"``).
    min_axis_angle_deg : float, default 10
        Samples whose gripper rotation axes lie within this angle of parallel are skipped:
        the two-motion solution amplifies noise by about ``1 / sin(angle)``, and the adaptive
        count presumes that an all-inlier sample finds the consensus.
    min_rotation_deg : float, default 3
        Motions rotating less than this, or within this of 180 degrees, are not sampled
        (their axis, or their quaternion's sign, is noise); they still count in the consensus.
    min_inliers : int, optional
        Least consensus; default ``max(min_samples + 2, ceil(0.1 m))`` for ``m`` motions.
    gap_thresholds : bool, default True
        With the default threshold and known pose pairs ``(i, j)`` (:meth:`fit_poses`,
        ``fit(A, B, pairs)``, or motions recognised as all pairs of a recording,
        :func:`recording_pairs`), let the noise scales and thresholds grow with the index gap
        ``|j - i|``, as the drift of poses measured by odometry makes the errors grow; the
        growth is fitted from the data (module docstring, "Drift").  False: one threshold for
        all motions.
    random_state : None, int or numpy.random.Generator
        Normalised with ``numpy.random.default_rng`` at every ``fit``.

    Attributes
    ----------
    X_ : ndarray, shape (4, 4)
        X refitted on the consensus with ``final_method`` (cam2gripper eye-in-hand), input units.
    inlier_mask_ : ndarray of bool, shape (m,)
        The consensus: ``residuals_ <= 1`` for the motions in `judged_mask_` (all, without
        drift), the verdict of their poses for the others.
    n_trials_ : int
        Samples drawn before the adaptive count (or ``max_trials``) was reached.
    n_skips_degenerate_, n_skips_inconsistent_ : int
        Of those, samples skipped for (near-)parallel axes or a failed solve, and for axis
        angles that differ between gripper and camera.
    residuals_ : ndarray, shape (m,)
        ``max(rotation / motion_thresholds_[:, 0], translation / motion_thresholds_[:, 1])``
        under ``X_``; ``inlier_mask_`` is ``residuals_ <= 1`` where `judged_mask_`.
    rotation_residuals_deg_, translation_residuals_ : ndarray, shape (m,)
        The two residuals under ``X_``, degrees and the input's length unit.
    motion_thresholds_ : ndarray, shape (m, 2)
        ``(rotation_deg, translation)`` of every motion in the consensus test; the same in
        every row unless the thresholds follow the index gap.
    judged_mask_ : ndarray of bool, shape (m,)
        Motions judged by their residuals.  All, unless the thresholds follow the index gap
        and the noise of the largest gaps exceeds the caps: motions between poses that far
        apart are inliers when neither of their poses is an outlier pose (most of its judged
        motions outliers, :func:`outlier_poses`), and their `motion_thresholds_` are the
        uncapped ones, the noise expected at their gap.
    threshold_ : ndarray, shape (2,)
        The median over the motions of `motion_thresholds_` (the threshold itself when it is
        the same for all motions).
    gaps_ : ndarray of int, shape (m,), or None
        The index gaps ``|j - i|`` the thresholds followed; None when they were not used
        (unknown pairs, ``gap_thresholds=False`` or a fixed `residual_threshold`).
    candidate_mask_ : ndarray of bool, shape (m,)
        The sampling pool: motions consistent in their screw invariants, rotating enough.
    invariant_gaps_ : ndarray, shape (m, 2)
        Angle gap (radians) and pitch gap (length unit) of every motion, as
        :func:`axxb_cv.invariants.invariant_gaps` gives them.
    pairs_, pose_inlier_mask_, outlier_poses_
        Set by :meth:`fit_poses` only: the ``(i, j)`` pose pairs of the motions, per pose
        whether it was kept, and the indices of the poses flagged as outliers.

    Raises
    ------
    DegenerateMotionError
        From ``fit`` when there is no consensus (fewer than ``min_inliers`` motions, or no
        valid sample at all), with the counts, or when the consensus cannot determine X.

    Examples
    --------
    >>> from axxb_cv.synthetic import random_scene
    >>> scene = random_scene(20, rotation_noise=1e-3, translation_noise=1e-3, random_state=0)
    >>> from axxb_cv.synthetic import corrupt_poses
    >>> C, bad = corrupt_poses(scene.T_target2cam, 0.2, random_state=0)
    >>> est = DualQuaternionRANSAC(random_state=0).fit_poses(scene.T_gripper2base, C)
    >>> bool((est.outlier_poses_ == np.flatnonzero(bad)).all())
    True
    """

    def __init__(self, *, residual_threshold=None, max_trials=1000, min_samples=2,
                 stop_probability=0.99, final_method="park", final_options=None,
                 min_axis_angle_deg=10.0, min_rotation_deg=3.0, min_inliers=None,
                 gap_thresholds=True, random_state=None):
        self.residual_threshold = residual_threshold
        self.max_trials = max_trials
        self.min_samples = min_samples
        self.stop_probability = stop_probability
        self.final_method = final_method
        self.final_options = final_options
        self.min_axis_angle_deg = min_axis_angle_deg
        self.min_rotation_deg = min_rotation_deg
        self.min_inliers = min_inliers
        self.gap_thresholds = gap_thresholds
        self.random_state = random_state

    def _get_support_mask(self):
        """The consensus (``inlier_mask_``), which ``get_support`` returns."""
        return self.inlier_mask_

    # ------------------------------------------------------------ fitting
    def fit(self, A: ArrayLike, B: ArrayLike, pairs: ArrayLike | None = None) -> "DualQuaternionRANSAC":
        """Find the consensus of corresponding motions ``A_k X = X B_k`` and X on it.

        Parameters
        ----------
        A, B : array_like, shape (m, 4, 4)
            Gripper and camera motions (eye-in-hand: ``A = inv(G_j) G_i``,
            ``B = C_j inv(C_i)``); validated with ``as_transform_batch``.
        pairs : array_like of int, shape (m, 2), optional
            The pose indices ``(i, j)`` of every motion, in temporal order of the poses: with
            `gap_thresholds`, the thresholds follow the index gap ``|j - i|``.  Without them,
            motions that are all pairs ``i < j`` of a recording in cv2's order (what
            ``calibrate_hand_eye`` forms by default) are recognised (:func:`recording_pairs`).

        Returns
        -------
        self
        """
        A = as_transform_batch(A, "A")
        B = as_transform_batch(B, "B")
        if len(A) != len(B):
            raise InvalidInputError(f"A and B must have the same number of motions; got A: {len(A)}, "
                                    f"B: {len(B)}")
        params = self._checked_params(poses=False)
        ij = None
        if pairs is not None:
            arr = np.asarray(pairs)
            if arr.shape != (len(A), 2):
                raise InvalidInputError(f"pairs has shape {arr.shape}; expected ({len(A)}, 2), the pose "
                                        "indices (i, j) of each motion")
            ij = as_pairs(arr, int(np.max(arr, initial=0)) + 1)
        elif self._gaps_used(params):
            ij = recording_pairs(A, B)
        self._forget_fit()
        self._fit_motions(_Motions(A, B, ij if self._gaps_used(params) else None), params)
        return self

    def fit_poses(self, T_gripper2base, T_target2cam, *, setup="eye_in_hand", pairs="all"):
        """RANSAC on the motions of a recording, and which poses are outliers.

        Parameters
        ----------
        T_gripper2base, T_target2cam : array_like, shape (n, 4, 4)
            ``G_i`` and ``C_i`` (always gripper2base, as :func:`axxb_cv.calibrate_hand_eye`).
        setup : {"eye_in_hand", "eye_to_hand"}
            Eye-to-hand inverts the gripper poses (OpenCV's rule) and gives cam2base.
        pairs : {"all", "consecutive"} or array_like of int, shape (m, 2)
            The motions: ``A = inv(G_j) G_i``, ``B = C_j inv(C_i)`` for rows ``(i, j)``.  With
            `gap_thresholds` the poses are taken to be in temporal order, and the thresholds
            follow the index gap ``|j - i|``.

        Returns
        -------
        self
            With ``pairs_``, ``pose_inlier_mask_`` and ``outlier_poses_`` besides the motion
            attributes; a pose is an outlier when most of its motions are (see
            :func:`outlier_poses`).  With ``final_method="maximum_likelihood"``, ``X_`` is
            estimated from the kept poses by :func:`axxb_cv.calibrate_hand_eye`, and the
            residuals and ``inlier_mask_`` are those of that X.
        """
        if setup not in ("eye_in_hand", "eye_to_hand"):
            raise InvalidInputError(f"setup={setup!r}; expected 'eye_in_hand' or 'eye_to_hand'")
        G_in = as_transform_batch(T_gripper2base, "T_gripper2base")
        C = as_transform_batch(T_target2cam, "T_target2cam")
        if len(G_in) != len(C):
            raise InvalidInputError(f"T_gripper2base and T_target2cam must have the same number of "
                                    f"poses; got T_gripper2base: {len(G_in)}, T_target2cam: {len(C)}")
        params = self._checked_params(poses=True)
        self._forget_fit()
        G = geo.se3_inverse(G_in) if setup == "eye_to_hand" else G_in
        ij = as_pairs(pairs, len(G))
        i, j = ij[:, 0], ij[:, 1]
        Ginv = geo.se3_inverse(G)
        A = Ginv[j] @ G[i]
        B = C[j] @ geo.se3_inverse(C)[i]
        motions = _Motions(A, B, ij if self._gaps_used(params) else None)
        pose_only = get_method(params["final"]).kind is Kind.POSES
        if pose_only:
            params = dict(params, final="park", final_options={})
        self._fit_motions(motions, params)
        flagged = outlier_poses(ij, self.inlier_mask_, len(G))
        self.pairs_ = ij
        self.pose_inlier_mask_ = ~flagged
        self.outlier_poses_ = np.flatnonzero(flagged)
        if pose_only:
            keep = self.pose_inlier_mask_
            if keep.sum() < 3:
                raise DegenerateMotionError(
                    f"only {int(keep.sum())} of {len(G)} poses are kept: at least 3 are needed "
                    "to refit with maximum likelihood")
            X = calibrate_hand_eye(G_in[keep], C[keep], method=self._method_name(),
                                   setup=setup, **(self.final_options or {})).X
            self._set_result(motions, X, self.motion_thresholds_, self.judged_mask_)
        return self

    # ------------------------------------------------------------ internals
    def _forget_fit(self):
        # A fit that raises must not leave the attributes of an earlier one behind.
        for name in [k for k in vars(self) if k.endswith("_") and not k.startswith("_")]:
            delattr(self, name)

    def _method_name(self):
        return method_name(self.final_method)

    def _gaps_used(self, params: dict) -> bool:
        """Whether the thresholds may follow the index gap: the default threshold, and asked for."""
        return bool(self.gap_thresholds) and params["threshold"] is None

    def _checked_params(self, poses: bool) -> dict:
        final = self._method_name()
        if get_method(final).kind is Kind.SETS:
            raise InvalidInputError(
                f"final_method={self.final_method!r} is correspondence-free; RANSAC refits on "
                "corresponding motions: use 'park', 'daniilidis', ...")
        if get_method(final).kind is Kind.POSES and not poses:
            raise InvalidInputError(
                f"final_method={self.final_method!r} estimates X from absolute poses: call "
                "fit_poses(T_gripper2base, T_target2cam), or choose a motion method such as 'park'")
        s = self.min_samples
        if isinstance(s, bool) or not isinstance(s, (int, np.integer)) or s < 2:
            raise InvalidInputError(f"min_samples={s!r}; expected an integer >= 2 (two motions "
                                    "with non-parallel axes determine X)")
        t = self.max_trials
        if isinstance(t, bool) or not isinstance(t, (int, np.integer)) or t < 1:
            raise InvalidInputError(f"max_trials={t!r}; expected an integer >= 1")
        p = self.stop_probability
        if not (isinstance(p, (int, float, np.floating)) and 0.0 <= float(p) <= 1.0):
            raise InvalidInputError(f"stop_probability={p!r}; expected a number in [0, 1]")
        for name, hi in (("min_axis_angle_deg", 90.0), ("min_rotation_deg", 90.0)):
            v = getattr(self, name)
            if not (isinstance(v, (int, float, np.floating)) and 0.0 <= float(v) < hi):
                raise InvalidInputError(f"{name}={v!r}; expected a number of degrees in [0, {hi:g})")
        threshold = self.residual_threshold
        if threshold is not None:
            try:
                threshold = np.asarray(threshold, dtype=float)
            except (TypeError, ValueError):
                threshold = np.full(1, np.nan)
            if threshold.shape != (2,) or not np.all(np.isfinite(threshold)) or np.any(threshold <= 0):
                raise InvalidInputError(
                    f"residual_threshold={self.residual_threshold!r}; expected None or "
                    "(rotation_deg, translation), two positive numbers (degrees, length unit)")
        k = self.min_inliers
        if k is not None and (isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < s):
            raise InvalidInputError(f"min_inliers={k!r}; expected None or an integer >= min_samples ({s})")
        options = self.final_options or {}
        if not isinstance(options, dict):
            raise InvalidInputError(f"final_options={options!r}; expected a dict or None")
        return {"final": final, "final_options": dict(options), "s": int(s), "max_trials": int(t),
                "p": float(p), "threshold": threshold}

    def _refit(self, motions: _Motions, mask: np.ndarray, params: dict) -> np.ndarray:
        A, B = motions.A_input[mask], motions.B_input[mask]
        try:
            return solve_full(PoseMotions.from_motions(A, B), params["final"],
                              **params["final_options"]).X
        except DegenerateMotionError as exc:
            raise DegenerateMotionError(
                f"the consensus of {int(mask.sum())} of {motions.n} motions cannot determine X "
                f"with {params['final']!r}: {exc}") from exc

    def _fit_motions(self, motions: _Motions, params: dict) -> None:
        rng = np.random.default_rng(self.random_state)
        m, s = motions.n, params["s"]
        min_inliers = self.min_inliers if self.min_inliers is not None else max(
            s + 2, math.ceil(_MIN_INLIER_FRACTION * m))
        if m < max(s + 1, min_inliers):
            raise DegenerateMotionError(
                f"{m} motions are too few for RANSAC with min_samples={s}: a consensus needs at "
                f"least {max(s + 1, min_inliers)} motions")
        L = motions.length_scale

        # 1. X-free noise scales from the screw-invariant gaps, over motions that rotate enough.
        lo = np.deg2rad(self.min_rotation_deg)
        rotating = ((motions.angle_A >= lo) & (motions.angle_A <= np.pi - lo)
                    & (motions.angle_B >= lo) & (motions.angle_B <= np.pi - lo))
        if rotating.sum() < s:
            raise DegenerateMotionError(
                f"only {int(rotating.sum())} of {m} motions rotate by between {self.min_rotation_deg:g} "
                f"and {180 - self.min_rotation_deg:g} deg on both sides; at least {s} are needed to "
                "sample hypotheses (add motions that rotate by tens of degrees)")
        # Per motion (m,): the scale of its index-gap bin, or one scale for all.
        sigma_angle = np.maximum(motions.profile(motions.angle_gap, 0.25, rotating) / _HALF_NORMAL_Q25,
                                 _SCALE_FLOOR)
        sigma_pitch = np.maximum(motions.profile(motions.pitch_gap, 0.25, rotating) / _HALF_NORMAL_Q25,
                                 _SCALE_FLOOR)
        self.gaps_ = None if motions.gaps is None else np.asarray(motions.gaps)

        # 2. The sampling pool.
        pool_mask = (rotating & (motions.angle_gap <= _GATE_SIGMAS * sigma_angle)
                     & (motions.pitch_gap <= _GATE_SIGMAS * sigma_pitch))
        pool = np.flatnonzero(pool_mask)
        self.candidate_mask_ = pool_mask
        self.invariant_gaps_ = np.column_stack([motions.angle_gap, motions.pitch_gap * L])
        if len(pool) < s:
            raise DegenerateMotionError(
                f"no consensus: only {len(pool)} of {m} motions have consistent screw invariants "
                f"(angle gap within {_span(np.degrees(_GATE_SIGMAS * sigma_angle))} deg, pitch gap within "
                f"{_span(_GATE_SIGMAS * sigma_pitch * L)}); at least {s} are needed")

        # All candidate axes within half the minimum angle of one line: every sample is degenerate.
        axes = motions.axis_A[pool]
        dominant = np.linalg.eigh(axes.T @ axes)[1][:, -1]
        off_axis = float(np.degrees(np.arcsin(np.clip(np.linalg.norm(np.cross(axes, dominant), axis=1).max(),
                                                      0.0, 1.0))))
        if 2.0 * off_axis < self.min_axis_angle_deg:
            raise DegenerateMotionError(
                f"all {len(pool)} candidate gripper rotation axes lie within {off_axis:.2g} deg of one "
                f"axis, so no two are {self.min_axis_angle_deg:g} deg apart: the rotation about that "
                "axis and the translation along it are undetermined; add motions about an axis at "
                "least 30 deg away")

        # Thresholds in internal units (radians, RMS motion translations), per motion: (2, m).
        cap = np.array([_MAX_THRESHOLD_FRACTION * float(np.median(motions.angle_A)),
                        _MAX_THRESHOLD_FRACTION])[:, None]
        floor = _MEDIAN_FACTOR * _MAXWELL_MEDIAN * _SCALE_FLOOR
        fixed = params["threshold"]
        if fixed is not None:
            tau = np.repeat(np.array([[np.deg2rad(fixed[0])], [fixed[1] / L]]), m, axis=1)
        else:
            tau = _MINIMAL_SAMPLE_INFLATION * _MEDIAN_FACTOR * _MAXWELL_MEDIAN * np.stack(
                [sigma_angle, sigma_pitch])
            tau = np.maximum(np.minimum(tau, cap), floor)

        # 3-4. Trials.
        best = self._search(motions, pool, tau, rng, params, sigma_angle)
        if best is None:
            raise DegenerateMotionError(
                f"no consensus: none of {self.n_trials_} samples of {s} motions gave a hypothesis "
                f"({self.n_skips_degenerate_} had (near-)parallel axes, {self.n_skips_inconsistent_} "
                f"inconsistent axis angles) among {len(pool)} candidate motions of {m}")
        inliers = best
        judged = np.ones(m, dtype=bool)

        # 5. Local optimisation: refit, re-estimate the threshold, until the consensus is stable.
        for _ in range(_MAX_REFITS):
            if inliers.sum() < min_inliers:
                break
            X = self._refit(motions, inliers, params)
            rot, trans = motions.residuals(X)
            if fixed is None:
                # The median of the consensus residuals of each motion's gap bin (of all).
                tau = _MEDIAN_FACTOR * np.stack([motions.profile(rot, 0.5, inliers),
                                                 motions.profile(trans, 0.5, inliers)])
                judged = self._judged(motions, tau, cap)
                tau = np.where(judged, np.maximum(np.minimum(tau, cap), floor), tau)
            new = self._verdict(motions, (rot <= tau[0]) & (trans <= tau[1]), judged)
            if np.array_equal(new, inliers):
                break
            inliers = new
        count = int(inliers.sum())
        if count < min_inliers:
            raise DegenerateMotionError(
                f"no consensus: the best of {self.n_trials_} hypotheses explains {count} of {m} motions "
                f"within {_span(np.degrees(tau[0]))} deg and {_span(tau[1] * L)} (at least {min_inliers} "
                f"needed); {len(pool)} motions had consistent screw invariants")
        self._set_result(motions, X, np.column_stack([np.degrees(tau[0]), tau[1] * L]), judged)

    @staticmethod
    def _judged(motions: _Motions, tau: np.ndarray, cap: np.ndarray) -> np.ndarray:
        """Which motions the residual test can judge: those whose gap's thresholds are within the caps.

        Between poses so far apart that the noise at their gap exceeds the caps, a residual test
        would either reject motions that only drifted or, with the threshold grown to the
        noise, accept gross errors; such motions take the verdict of their poses instead
        (:meth:`_verdict`), which the judged motions give (the nearest poses are judged first,
        and a chain of neighbours already judges every pose).  When none is judged (or the pairs
        are unknown), every motion is judged with the capped thresholds, as with one threshold
        for all.
        """
        if motions.pairs is None:
            return np.ones(motions.n, dtype=bool)
        judged = np.all(tau <= cap, axis=0)
        return judged if judged.any() else np.ones(motions.n, dtype=bool)

    @staticmethod
    def _verdict(motions: _Motions, inliers: np.ndarray, judged: np.ndarray) -> np.ndarray:
        """Inliers: judged motions within their thresholds, the others when neither pose is an outlier.

        ``inliers`` (m,) is the residual test of every motion.  A pose is an outlier when most
        of its judged motions are (:func:`outlier_poses`, which discounts the motions of the
        poses flagged before it).
        """
        if judged.all():
            return inliers
        i, j = motions.pairs[:, 0], motions.pairs[:, 1]
        flagged = outlier_poses(motions.pairs[judged], inliers[judged], int(motions.pairs.max()) + 1)
        return np.where(judged, inliers, ~(flagged[i] | flagged[j]))

    def _set_result(self, motions: _Motions, X: np.ndarray, thresholds: np.ndarray,
                    judged: np.ndarray) -> None:
        """Attributes of the fit from X, the per-motion thresholds (m, 2) in input units and
        which motions the residual test judges (m,)."""
        rot, trans = motions.residuals(X)
        tau = np.array([np.deg2rad(thresholds[:, 0]), thresholds[:, 1] / motions.length_scale])
        self.X_ = X
        self.motion_thresholds_ = thresholds
        self.threshold_ = np.median(thresholds, axis=0)
        self.judged_mask_ = judged
        self.rotation_residuals_deg_ = np.degrees(rot)
        self.translation_residuals_ = trans * motions.length_scale
        self.residuals_ = np.maximum(rot / tau[0], trans / tau[1])
        self.inlier_mask_ = self._verdict(motions, self.residuals_ <= 1.0, judged)

    def _search(self, motions: _Motions, pool: np.ndarray, tau: np.ndarray, rng, params: dict,
                sigma_angle: np.ndarray):
        """The trial loop; sets ``n_trials_`` and the skip counts, returns the best consensus.

        ``tau`` (2, m) are the thresholds and ``sigma_angle`` (m,) the angle noise scales of the
        motions (internal units).
        """
        s, max_trials, p = params["s"], params["max_trials"], params["p"]
        P = len(pool)
        in_pool = np.zeros(motions.n, dtype=bool)
        in_pool[pool] = True
        sin_min = np.sin(np.deg2rad(self.min_axis_angle_deg))
        combos = list(combinations(range(s), 2))
        best_mask, best_count, best_score, best_pool_count = None, -1, np.inf, 0
        n_trials = n_degenerate = n_inconsistent = 0
        limit = float(max_trials)
        batch = _FIRST_BATCH
        while n_trials < limit:
            b = int(min(batch, max_trials - n_trials))
            batch *= 2
            idx = _draw_samples(rng, P, s, b)
            sample = pool[idx]  # (b, s) motion indices
            nA, nB = motions.axis_A[sample], motions.axis_B[sample]
            # Axis spread: the largest pairwise sine on the gripper side must reach the minimum.
            cosA = np.stack([np.einsum("ka,ka->k", nA[:, u], nA[:, v]) for u, v in combos], axis=1)
            cosB = np.stack([np.einsum("ka,ka->k", nB[:, u], nB[:, v]) for u, v in combos], axis=1)
            spread = np.sqrt(np.maximum(1.0 - cosA * cosA, 0.0)).max(axis=1)
            degenerate = spread < sin_min
            # Pair invariant: the angle between two axes is the same on both sides.  Its noise is
            # about sigma / (2 sin(theta / 2)) per axis (the quaternion's vector part moves by
            # half the rotation noise), four axes per pair.
            half = np.sin(0.5 * motions.angle_A[sample])
            axis_noise = sigma_angle[sample] / (2.0 * np.maximum(half, 1e-12))
            gap = np.abs(np.arccos(np.clip(cosA, -1, 1)) - np.arccos(np.clip(cosB, -1, 1)))
            pair_tol = np.stack([_GATE_SIGMAS * np.sqrt(2.0 * (axis_noise[:, u] ** 2 + axis_noise[:, v] ** 2))
                                 for u, v in combos], axis=1)
            inconsistent = ~degenerate & np.any(gap > pair_tol, axis=1)
            valid = ~degenerate & ~inconsistent
            X = np.tile(np.eye(4), (b, 1, 1))
            solved = np.zeros(b, dtype=bool)
            if valid.any():
                Xv, okv = dual_quaternion_hypotheses(motions.dA[sample[valid]], motions.dB[sample[valid]])
                X[valid] = Xv
                solved[valid] = okv
            rot, trans = motions.hypothesis_residuals(X[solved, :3, :3], X[solved, :3, 3])
            r = np.maximum(rot / tau[0], trans / tau[1])
            inl = r <= 1.0
            counts = inl.sum(axis=1)
            pool_counts = inl[:, in_pool].sum(axis=1)
            scores = np.minimum(r * r, 1.0).sum(axis=1)  # MSAC: truncated quadratic
            row = np.cumsum(solved) - 1
            for k in range(b):  # account trials one by one (a loop over trials, not motions)
                n_trials += 1
                if degenerate[k] or (valid[k] and not solved[k]):
                    n_degenerate += 1
                elif inconsistent[k]:
                    n_inconsistent += 1
                else:
                    c, sc = int(counts[row[k]]), float(scores[row[k]])
                    if c > best_count or (c == best_count and sc < best_score):
                        best_count, best_score = c, sc
                        best_mask = inl[row[k]].copy()
                        best_pool_count = int(pool_counts[row[k]])
                        limit = min(float(max_trials), dynamic_max_trials(best_pool_count, P, s, p))
                if n_trials >= limit:
                    break
        self.n_trials_ = n_trials
        self.n_skips_degenerate_ = n_degenerate
        self.n_skips_inconsistent_ = n_inconsistent
        return best_mask


def _draw_samples(rng, P: int, s: int, b: int) -> np.ndarray:
    """``b`` samples of ``s`` distinct indices in ``range(P)``, ``(b, s)``.

    Rows with a repeated index are redrawn (rare when ``P >> s``); for ``s`` close to ``P``
    a permutation per row is used instead.
    """
    if P < 4 * s:
        return np.argsort(rng.random((b, P)), axis=1)[:, :s]
    idx = rng.integers(0, P, size=(b, s))
    while True:
        srt = np.sort(idx, axis=1)
        dup = np.any(srt[:, 1:] == srt[:, :-1], axis=1)
        if not dup.any():
            return idx
        idx[dup] = rng.integers(0, P, size=(int(dup.sum()), s))
