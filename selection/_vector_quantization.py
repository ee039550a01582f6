"""Vector quantization of rotation axes: which motions of a long recording to calibrate from.

Schmidt & Niemann, "Data selection for hand-eye calibration: a vector quantization
approach", IJRR 27(9), 2008 (and Schmidt, Vogt & Niemann, VMV 2004); the review,
section 4.1.  From a continuous recording, motions between poses close in
time rotate too little and about nearly the same axis, so X from them is poor, and all
``n (n - 1) / 2`` pairs are too many to solve with every method.  Two motions determine X
when their rotation axes are not parallel (Tsai & Lenz), and the more the axes differ and
the larger the rotations, the less the noise matters.  So: quantize the rotation axes of
the candidate motions into clusters (a codebook on the sphere of axes), and keep from the
clusters the motions that make X's predicted error smallest.

The pipeline (screening, cells, pool, greedy choice) is the one
:class:`~axxb_cv.selection.InformationSelector` runs too (:mod:`axxb_cv.selection._pipeline`);
this module gives its criterion, :class:`PredictedError`.

Conventions (the README's): motions ``A_k X = X B_k``; eye-in-hand ``A_ij = inv(G_j) G_i``
(gripper), ``B_ij = C_j inv(C_i)`` (camera), ``G`` = gripper2base, ``C`` = target2cam,
``X`` = cam2gripper.  Arrays are float64, transforms ``(m, 4, 4)``; angles in radians
unless a name ends in ``_deg``; lengths in the input's unit.
"""
from __future__ import annotations

import numpy as np

from axxb_cv import geometry as geo

from ._pipeline import AxisClusterSelector, axis_embedding, candidate_motions, check_int

__all__ = ["VectorQuantizationSelector", "PredictedError", "candidate_motions", "axis_embedding"]

#: Isotropic prior added to the sums of the criterion, relative to the largest term of one
#: motion: far below any real contribution, it keeps the sums invertible before two motions
#: with non-parallel axes are chosen (the first step then takes the largest rotation).
_PRIOR = 1e-6


class PredictedError:
    """Greedy criterion: the predicted variance of X's rotation and translation, to first order.

    For Park & Martin's two stages on motions of disjoint poses (module docstring of
    :mod:`axxb_cv.selection._information` for the linearisation), with ``P_k = I - n_k n_k^T``,
    ``g_k = (theta_k / 2) / sin(theta_k / 2)`` (how much the logarithm magnifies rotation noise
    across the axis), ``D_k = R_Ak - I`` and the lever arm ``l_k = R_X t_Bk``:

    - rotation error ``e``: ``Cov(e) = s_R^2 W^-1 S W^-1`` with ``W = sum theta_k^2 P_k`` and
      ``S = sum theta_k^2 g_k^2 P_k``;
    - translation error ``d`` (R_X fixed, then its error carried over):
      ``Cov(d) = s_t^2 M^-1 + M^-1 H Cov(e) H^T M^-1`` with ``M = sum D_k^T D_k`` and
      ``H = sum D_k^T hat(l_k)``, where the lever arms carry the rotation error into the
      translation.

    A motion's score is ``-(log trace Cov(e) + log trace Cov(d))`` after adding it: large
    angles and well-spread axes lower both terms, long lever arms raise the second, and the
    product of the two traces weighs rotation against translation whatever the length unit.

    Parameters
    ----------
    angles : ndarray, shape (p,)
        Gripper rotation angles of the pool (radians, > 0).
    axes : ndarray, shape (p, 3)
        Their unit axes.
    R_A : ndarray, shape (p, 3, 3)
        Their gripper rotations.
    levers : ndarray, shape (p, 3)
        ``R_X t_B`` of each motion for an estimate of R_X (input unit).
    noise_ratio : float
        ``s_R / s_t``: rotation noise (radians) over translation noise (input unit) of a motion,
        as the screening measures them (``noise_`` of the selectors).

    Attributes
    ----------
    usable : ndarray of bool, shape (p,)
        Members the greedy choice may take (all).
    """

    def __init__(self, angles, axes, R_A, levers, noise_ratio):
        # W_k, S_k and M_k = D_k^T D_k = 2 (1 - cos theta_k) P_k are all c_k P_k: their sums
        # with one more motion are inverted by a rank-one update (_inverse_after_adding).
        self.axes = axes
        self.w = angles ** 2
        self.s = self.w * ((angles / 2.0) / np.sin(angles / 2.0)) ** 2
        self.m = 2.0 * (1.0 - np.cos(angles))
        D = R_A - np.eye(3)
        self.H_k = np.einsum("kba,kbc->kac", D, geo.hat(levers))
        self.rho2 = float(noise_ratio) ** 2
        self.W = _PRIOR * float(np.max(self.w)) * np.eye(3)
        self.S = self.W.copy()
        self.M = _PRIOR * float(np.max(self.m)) * np.eye(3)
        self.H = np.zeros((3, 3))
        self.usable = np.ones(len(angles), dtype=bool)

    def covariances(self, idx):
        """``Cov(e) / s_R^2`` and ``Cov(d) / s_t^2`` after adding each of ``idx``, (q, 3, 3) each."""
        n = self.axes[idx]
        Wi = _inverse_after_adding(self.W, self.w[idx], n)
        Sc = self.S + self.s[idx, None, None] * (np.eye(3) - n[:, :, None] * n[:, None, :])
        Q = Wi @ Sc @ Wi
        Mi = _inverse_after_adding(self.M, self.m[idx], n)
        MiH = Mi @ (self.H + self.H_k[idx])
        Cd = Mi + self.rho2 * (MiH @ Q @ np.swapaxes(MiH, 1, 2))
        return Q, Cd

    def scores(self, idx):
        """``-(log trace Cov(e) + log trace Cov(d))`` after adding each of ``idx`` (q,) to the choice."""
        Q, Cd = self.covariances(idx)
        return -(np.log(np.trace(Q, axis1=1, axis2=2)) + np.log(np.trace(Cd, axis1=1, axis2=2)))

    def add(self, k):
        """Add pool member ``k`` to the sums."""
        P = np.eye(3) - np.outer(self.axes[k], self.axes[k])
        self.W = self.W + self.w[k] * P
        self.S = self.S + self.s[k] * P
        self.M = self.M + self.m[k] * P
        self.H = self.H + self.H_k[k]

    def totals(self, order):
        """``(W, S, M, H)`` of the members ``order`` alone (no prior), each (3, 3)."""
        n = self.axes[order]
        P = np.eye(3) - n[:, :, None] * n[:, None, :]
        return (np.einsum("k,kab->ab", self.w[order], P), np.einsum("k,kab->ab", self.s[order], P),
                np.einsum("k,kab->ab", self.m[order], P), np.sum(self.H_k[order], axis=0))


def _inverse_after_adding(M, c, n):
    """``inv(M + c_k (I - n_k n_k^T))`` for every ``k``, by one eigen-decomposition of ``M``.

    In the eigenbasis ``M = V diag(lam) V^T`` (``y = V^T n``), ``M + c (I - n n^T)`` is
    ``diag(lam + c) - c y y^T``, whose inverse the Sherman-Morrison formula gives as
    ``diag(1 / d) + c u u^T / (1 - c y . u)`` with ``d = lam + c`` and ``u = y / d``; the
    denominator is ``sum_i y_i^2 lam_i / (lam_i + c) > 0`` for positive definite ``M``.

    Parameters
    ----------
    M : ndarray, shape (3, 3)
        Symmetric positive definite.
    c : ndarray, shape (q,)
        Non-negative weights.
    n : ndarray, shape (q, 3)
        Unit axes.

    Returns
    -------
    ndarray, shape (q, 3, 3)
    """
    lam, V = np.linalg.eigh(M)
    y = n @ V
    d = lam + c[:, None]
    u = y / d
    alpha = c / np.sum(y * y * (lam / d), axis=1)
    # V (diag(1 / d) + alpha u u^T) V^T = (V / d) V^T + alpha (V u)(V u)^T, in BLAS products.
    Vu = u @ V.T
    out = ((1.0 / d) @ (V.T[:, :, None] * V.T[:, None, :]).reshape(3, 9)).reshape(-1, 3, 3)
    out += alpha[:, None, None] * (Vu[:, :, None] * Vu[:, None, :])
    return out


def _rotation_estimate(A, B):
    """R_X from motions by Park's first stage: the polar factor of ``sum log(R_A) log(R_B)^T``.

    Parameters
    ----------
    A, B : ndarray, shape (p, 4, 4)
        Motions with non-parallel axes.

    Returns
    -------
    ndarray, shape (3, 3)
    """
    U, _, Vt = np.linalg.svd(geo.so3_log(A[:, :3, :3]).T @ geo.so3_log(B[:, :3, :3]))
    R = U @ Vt
    if np.linalg.det(R) < 0:
        R = (U * np.array([1.0, 1.0, -1.0])) @ Vt
    return R


class VectorQuantizationSelector(AxisClusterSelector):
    """Motions from clusters of rotation axes that make X's predicted error smallest.

    Schmidt & Niemann (2008): candidates whose gripper and camera motions agree are clustered
    by their rotation axes, each cluster offers its largest rotations, and from these the
    motions are chosen greedily by the predicted error of X (:class:`PredictedError`), at
    most `max_per_cluster` from one cluster (see Notes).

    Parameters
    ----------
    n_clusters : int, default 50
        Size of the codebook, and the largest number of motions selected (fewer when the
        pool runs out of eligible motions with unused poses or non-parallel axes).
    random_state : None, int or numpy.random.Generator
        Seeds the subsample and k-means; normalised with ``numpy.random.default_rng``.
    min_angle_deg : float, default 5.0
        Candidates rotating less than this (gripper angle) are not clustered: their axes are
        dominated by noise (axis error ~ rotation noise / angle) and they carry little
        information about X.  Their label is -1.
    max_angle_deg : float, default 150.0
        Candidates rotating more than this are clustered but never selected: near 180 deg the
        sign of the axis (and so the logarithm used by Park's and similar methods) can flip
        between ``A`` and ``B`` under noise.  Tsai's method ignores motions beyond 116.4 deg;
        pass ``max_angle_deg=116`` when calibrating with it.
    consistency_sigmas : float, default 3.0
        Half-width of the consistency test, in robust standard deviations (1.4826 times the
        median absolute deviation over the candidates).
    min_separation_deg : float, default 2.0
        Smallest angle between the axes of two selected motions.
    max_per_cluster : int, default 2
        How many motions may be chosen from one cell.  1 is Schmidt & Niemann's rule; 2 lets
        the criterion take a second motion from the cells of the largest rotations while the
        axes still cover at least ``n_clusters / 2`` cells.
    max_pose_uses : int, default 1
        How many selected motions may share one pose, when the pose pairs are known
        (see :meth:`fit`); 1: the selected motions use disjoint poses.
    max_fit_samples : int, default 5000
        k-means is fitted on at most this many eligible axes drawn at random: a codebook of a
        few dozen cells does not need all of a recording's pairs, and the subsample bounds
        the cost of the fit whatever the number of candidates.
    n_init : int, default 1
        k-means restarts (scikit-learn's ``n_init``), fixed for reproducibility; the cells
        only need to partition the directions, not to be the best partition.
    pool_per_cluster : int, default 60
        Largest rotations each cell offers to the greedy choice: enough to avoid used poses
        and to weigh axes against angles, few enough to keep the greedy steps fast.
    residual_fraction : float in (0, 1], default 0.1
        Share of the eligible candidates kept by the residual screening (Notes, step 1),
        at least ``20 n_clusters`` of them; 1 skips it.

    Attributes
    ----------
    selected_ : ndarray of int, shape (k,)
        Indices into the candidates of the selected motions, in the order chosen (the
        largest rotation first).
    labels_ : ndarray of int, shape (m,)
        Cell of every candidate's axis (an index into `cluster_centers_`); -1 for
        candidates rotating less than `min_angle_deg`, whose axes are not defined well.
    cluster_centers_ : ndarray, shape (n_clusters_, 3)
        Each cell's mean axis: a unit vector, the sign of its largest component positive.
    n_clusters_ : int
        Number of cells (`n_clusters`, or fewer when there are fewer distinct eligible axes).
    eligible_mask_ : ndarray of bool, shape (m,)
        Candidates that passed the screw-invariant test of step 1.
    consistent_mask_ : ndarray of bool, shape (m,)
        Candidates that passed the residual screening too (those clustered into the pool).
    rotation_angles_deg_ : ndarray, shape (m,)
        Gripper rotation angle of every candidate, degrees.
    separation_deg_ : ndarray, shape (k,)
        For each selected motion, the angle (degrees) between its axis and the nearest axis
        selected before it (90 for the first); all ``>= min_separation_deg``.
    pairs_ : ndarray of int, shape (m, 2), or None
        The candidates' pose pairs: given to :meth:`fit`, recognised, or None.
    noise_ : ndarray, shape (2,)
        The robust noise levels of a motion the criterion used: rotation (radians) and
        translation (input unit), from the screw-invariant gaps.
    predicted_error_ : ndarray, shape (2,)
        ``sqrt(trace Cov(e))`` (radians) and ``sqrt(trace Cov(d))`` (input unit) of the
        selection under :class:`PredictedError` with `noise_`: X's expected rotation and
        translation error, to first order, for Park's method.

    Raises
    ------
    InvalidInputError
        From :meth:`fit`, for malformed motions (shape, NaN, not rotations), unequal
        lengths, malformed pose pairs, or invalid parameters.
    DegenerateMotionError
        From :meth:`fit`, when fewer than two motions with non-parallel axes can be kept:
        fewer than two eligible candidates (e.g. all rotations below `min_angle_deg`), or
        all eligible axes within `min_separation_deg` of one line.

    Notes
    -----
    1. *Eligibility.*  A candidate is eligible when its gripper rotation is within
       [`min_angle_deg`, `max_angle_deg`] and its gripper and camera motions agree on the
       screw invariants that ``A = X B X^-1`` preserves whatever X is: the rotation angle and
       the translation along the axis (``theta_A - theta_B`` and ``n_A . t_A - n_B . t_B``
       within `consistency_sigmas` robust standard deviations of their medians).  This
       rejects outlier poses and mismatched pairs, and the candidates whose noise happens
       to be large; the spread of the same gaps gives the noise levels `noise_`.  Then X is
       estimated from all eligible candidates by Park's two closed-form stages, and only the
       `residual_fraction` of them with the smallest residuals under it are kept
       (:func:`axxb_cv.selection._pipeline.residual_screen`): the invariants see only the
       noise along a motion's axis, the residuals the rest, which is what moves X.
    2. *Vector quantization.*  The gripper rotation axes are mapped to the sign-invariant
       embedding ``n n^T`` (:func:`axis_embedding`; ``n`` and ``-n`` are the same line) and
       quantized by k-means (scikit-learn) into `n_clusters` cells of directions, fitted on
       a random subsample of at most `max_fit_samples` eligible axes; every axis is then
       assigned to its nearest centre.
    3. *Choice within and among the cells.*  Each cell offers its `pool_per_cluster` largest
       eligible rotations; the lever arms ``R_X t_B`` are taken with the R_X of step 1.  The motions are then chosen greedily, each step taking the one that
       most lowers the predicted error of X (:class:`PredictedError`): larger rotations
       (information about X grows with the angle), axes far from those already chosen (a
       motion says nothing about the rotation about its own axis), short lever arms (they
       carry the rotation error into the translation).  An axis within `min_separation_deg`
       of a chosen one is not chosen, a cell holding `max_per_cluster` chosen motions closes,
       and with the candidates' pose pairs no pose is used more than `max_pose_uses` times
       (motions sharing a pose share its noise, which then does not average out).
       ``selected_`` is in the order chosen, so every prefix is a good subset too.

    Schmidt & Niemann quantize the rotation axes of all candidate motions with a vector
    quantizer and keep a representative per codebook cell, so that the kept axes cover the
    directions present and the non-parallelism criterion of Tsai & Lenz holds globally
    (the review, section 4.1).  Here the quantizer is k-means on the antipodally invariant
    embedding (cells of lines; folding the sphere onto a hemisphere would cut the cells
    that straddle its equator), the representatives are chosen by what they do to X's
    error rather than by their angle alone, and among the candidates consistent with the
    recording as a whole.  Part of the gain over motions drawn at random is therefore
    the recording's own noise: the kept motions are those measured best in it, so an X from
    them is more accurate than the same pose pairs would give under fresh noise
    (``benchmarks/bench_selection.py`` measures both).

    See Also
    --------
    axxb_cv.selection.InformationSelector : the same pipeline, the motions chosen by the
        determinant of their information about X, any number per cell.

    Examples
    --------
    >>> A, B, pairs = candidate_motions(T_gripper2base, T_target2cam, step=4)  # doctest: +SKIP
    >>> sel = VectorQuantizationSelector(50, random_state=0).fit(A, B, pairs)  # doctest: +SKIP
    >>> X = axxb_cv.solve_axxb(A[sel.selected_], B[sel.selected_])             # doctest: +SKIP
    """

    _min_clusters = 2

    def __init__(self, n_clusters=50, *, random_state=None, min_angle_deg=5.0, max_angle_deg=150.0,
                 consistency_sigmas=3.0, min_separation_deg=2.0, max_per_cluster=2, max_pose_uses=1,
                 max_fit_samples=5000, n_init=1, pool_per_cluster=60, residual_fraction=0.1):
        self.n_clusters = n_clusters
        self.random_state = random_state
        self.min_angle_deg = min_angle_deg
        self.max_angle_deg = max_angle_deg
        self.consistency_sigmas = consistency_sigmas
        self.min_separation_deg = min_separation_deg
        self.max_per_cluster = max_per_cluster
        self.max_pose_uses = max_pose_uses
        self.max_fit_samples = max_fit_samples
        self.n_init = n_init
        self.pool_per_cluster = pool_per_cluster
        self.residual_fraction = residual_fraction

    def _counts(self):
        k = check_int("n_clusters", self.n_clusters, 2)
        return k, check_int("max_per_cluster", self.max_per_cluster, 1)

    def _criterion(self, A, B, cands, pool):
        R = cands.pilot_rotation if cands.pilot_rotation is not None else _rotation_estimate(A[pool], B[pool])
        levers = B[pool, :3, 3] @ R.T
        s_r, s_t = cands.rotation_noise, cands.translation_noise
        lever_scale = float(np.sqrt(np.mean(np.sum(levers ** 2, axis=1)))) or 1.0
        ratio = s_r / max(s_t, 1e-9 * lever_scale) if s_r > 0 else 0.0
        return PredictedError(cands.angles[pool], cands.axes[pool], A[pool, :3, :3], levers, ratio)

    def _finish(self, A, B, criterion, order, scores):
        W, S, M, H = criterion.totals(order)
        Wi = np.linalg.pinv(W)
        Q = self.noise_[0] ** 2 * (Wi @ S @ Wi)
        Mi = np.linalg.pinv(M)
        Cd = self.noise_[1] ** 2 * Mi + Mi @ H @ Q @ H.T @ Mi
        self.predicted_error_ = np.sqrt([np.trace(Q), np.trace(Cd)])
