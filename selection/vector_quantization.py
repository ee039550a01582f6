"""Vector quantization of rotation axes: which motions of a long recording to calibrate from.

Schmidt & Niemann, "Data selection for hand-eye calibration: a vector quantization
approach", IJRR 27(9), 2008 (and Schmidt, Vogt & Niemann, VMV 2004); the review,
section 4.1.  From a continuous recording, motions between poses close in
time rotate too little and about nearly the same axis, so X from them is poor, and all
``n (n - 1) / 2`` pairs are too many to solve with every method.  Two motions determine X
when their rotation axes are not parallel (Tsai & Lenz), and the more the axes differ and
the larger the rotations, the less the noise matters.  So: quantize the rotation axes of
the candidate motions into clusters (a codebook on the sphere of axes), and keep from each
cluster one large, self-consistent rotation.

Conventions (the README's): motions ``A_k X = X B_k``; eye-in-hand ``A_ij = inv(G_j) G_i``
(gripper), ``B_ij = C_j inv(C_i)`` (camera), ``G`` = gripper2base, ``C`` = target2cam,
``X`` = cam2gripper.  Arrays are float64, transforms ``(m, 4, 4)``; angles in radians
unless a name ends in ``_deg``; lengths in the input's unit.
"""
from __future__ import annotations

import numbers
import warnings

import numpy as np
from numpy.typing import ArrayLike

from axxb_cv import geometry as geo
from axxb_cv.validation import as_pairs, as_transform_batch, check_pose_count
from axxb_cv.errors import DegenerateMotionError, InvalidInputError
from axxb_cv.estimator import SelectorMixin

__all__ = ["VectorQuantizationSelector", "candidate_motions", "axis_embedding"]

# sqrt(2) on the off-diagonal entries makes the embedding an isometry of the Frobenius
# norm on the matrices n n^T (each off-diagonal entry occurs twice in the matrix).
_SQRT2 = np.sqrt(2.0)
# Each cell offers its this many largest eligible rotations to the greedy choice: enough for
# the choice to avoid used poses and to weigh axes against angles, few enough to keep the
# greedy steps (an eigen-decomposition per pool member) fast.
_POOL_PER_CELL = 30
# MAD -> standard deviation for Gaussian residuals.
_MAD_TO_SIGMA = 1.4826


def axis_embedding(axes):
    """The sign-invariant embedding of unit axes: the upper triangle of ``n n^T``.

    Rotation axes are sign-ambiguous for selection (a rotation about ``-n`` constrains X
    exactly as one about ``n``), and folding the sphere onto a hemisphere would cut the
    clusters that straddle its equator.  ``n n^T`` is the same for ``n`` and ``-n``, and
    with the off-diagonal entries scaled by ``sqrt(2)`` the Euclidean distance between
    embeddings is the Frobenius distance ``|n n^T - m m^T|_F = sqrt(2) sin(angle(n, m))``
    (the angle between the lines, in [0, 90] deg): k-means in this space quantizes lines.

    Parameters
    ----------
    axes : ndarray, shape (m, 3)
        Unit vectors.

    Returns
    -------
    ndarray, shape (m, 6)
        ``[x^2, y^2, z^2, sqrt2 xy, sqrt2 xz, sqrt2 yz]``.
    """
    x, y, z = axes[:, 0], axes[:, 1], axes[:, 2]
    return np.column_stack([x * x, y * y, z * z, _SQRT2 * x * y, _SQRT2 * x * z, _SQRT2 * y * z])


def _embedding_to_axes(E):
    """Principal axes of cluster means of :func:`axis_embedding` (k, 6) -> (k, 3), sign-canonical.

    The mean of ``n n^T`` over a cluster is a symmetric positive semi-definite matrix whose
    leading eigenvector is the line minimising the summed ``sin^2`` distance to the
    cluster's axes (the cluster's mean axis).  Its sign is fixed so that the component of
    largest magnitude is positive.
    """
    M = np.empty((len(E), 3, 3))
    M[:, 0, 0], M[:, 1, 1], M[:, 2, 2] = E[:, 0], E[:, 1], E[:, 2]
    M[:, 0, 1] = M[:, 1, 0] = E[:, 3] / _SQRT2
    M[:, 0, 2] = M[:, 2, 0] = E[:, 4] / _SQRT2
    M[:, 1, 2] = M[:, 2, 1] = E[:, 5] / _SQRT2
    axes = np.linalg.eigh(M)[1][:, :, -1]
    big = np.take_along_axis(axes, np.argmax(np.abs(axes), axis=1)[:, None], axis=1)
    return axes * np.where(big < 0, -1.0, 1.0)


def candidate_motions(T_gripper2base, T_target2cam, *, step=1, pairs="all"):
    """Relative motions of a recording, vectorised, for selection.

    Parameters
    ----------
    T_gripper2base : array_like, shape (n, 4, 4)
        Robot poses ``G_i`` (gripper2base).
    T_target2cam : array_like, shape (n, 4, 4)
        Camera measurements ``C_i`` (target2cam).
    step : int, default 1
        Use every ``step``-th pose only (poses ``0, step, 2 step, ...``): a long continuous
        recording has far more poses than its motion needs, and all pairs of every 4th of
        2,000 poses are already 124,750 motions.
    pairs : {"all", "consecutive"} or array_like of int, shape (m, 2), default "all"
        Pairs ``(i, j)`` of the subsampled poses (indices into them): all ``i < j`` in
        cv2's order, consecutive ``(i, i + 1)``, or explicit rows.

    Returns
    -------
    A, B : ndarray, shape (m, 4, 4)
        ``A_k = inv(G_j) G_i`` and ``B_k = C_j inv(C_i)`` (eye-in-hand; for eye-to-hand
        pass base2gripper as the first argument), in the input's length unit.
    pairs : ndarray of int, shape (m, 2)
        The ``(i, j)`` of each motion as indices into the *original* poses.

    Raises
    ------
    InvalidInputError
        For malformed poses (see :func:`axxb_cv.validation.as_transform_batch`), unequal
        lengths, a ``step`` that is not a positive integer, or invalid pairs.
    """
    G = as_transform_batch(T_gripper2base, "T_gripper2base")
    C = as_transform_batch(T_target2cam, "T_target2cam")
    check_pose_count({"T_gripper2base": len(G), "T_target2cam": len(C)}, minimum=2)
    if isinstance(step, bool) or not isinstance(step, numbers.Integral) or step < 1:
        raise InvalidInputError(f"step must be a positive integer, got {step!r}")
    keep = np.arange(0, len(G), int(step))
    ij = as_pairs(pairs, len(keep))
    i, j = keep[ij[:, 0]], keep[ij[:, 1]]
    RG, tG = G[:, :3, :3], G[:, :3, 3]
    RC, tC = C[:, :3, :3], C[:, :3, 3]
    A = np.zeros((len(i), 4, 4))
    # inv(G_j) G_i = [R_j^T R_i, R_j^T (t_i - t_j)]
    A[:, :3, :3] = np.einsum("kba,kbc->kac", RG[j], RG[i])
    A[:, :3, 3] = np.einsum("kba,kb->ka", RG[j], tG[i] - tG[j])
    A[:, 3, 3] = 1.0
    B = np.zeros_like(A)
    # C_j inv(C_i) = [R_j R_i^T, t_j - R_j R_i^T t_i]
    B[:, :3, :3] = np.einsum("kab,kcb->kac", RC[j], RC[i])
    B[:, :3, 3] = tC[j] - np.einsum("kab,kb->ka", B[:, :3, :3], tC[i])
    B[:, 3, 3] = 1.0
    return A, B, np.column_stack([i, j])


def _check_int(name, value, minimum):
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise InvalidInputError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def _check_float(name, value, low, high):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{name} must be a number in [{low:g}, {high:g}], got {value!r}") from None
    if not (np.isfinite(v) and low <= v <= high):
        raise InvalidInputError(f"{name} must be a number in [{low:g}, {high:g}], got {value!r}")
    return v


def _selected_mask(selector) -> np.ndarray:
    """A fitted selector's ``selected_`` motions as a mask over the candidates given to ``fit``."""
    mask = np.zeros(len(selector.eligible_mask_), dtype=bool)
    mask[selector.selected_] = True
    return mask


def _shared_params(selector, k: int):
    """The checked parameters the axis-cluster selectors share, angles in radians.

    Returns ``(min_angle, max_angle, consistency_sigmas, min_separation, max_pose_uses,
    max_fit_samples, n_init)``; ``k`` clusters bound ``max_fit_samples`` from below.
    """
    lo = _check_float("min_angle_deg", selector.min_angle_deg, 0.0, 180.0)
    hi = _check_float("max_angle_deg", selector.max_angle_deg, 0.0, 180.0)
    if not lo < hi:
        raise InvalidInputError(
            f"min_angle_deg ({lo:g}) must be below max_angle_deg ({hi:g})")
    sig = _check_float("consistency_sigmas", selector.consistency_sigmas, 0.0, np.inf)
    if sig <= 0:
        raise InvalidInputError(f"consistency_sigmas must be > 0, got {selector.consistency_sigmas!r}")
    sep = _check_float("min_separation_deg", selector.min_separation_deg, 0.0, 90.0)
    uses = _check_int("max_pose_uses", selector.max_pose_uses, 1)
    n_fit = _check_int("max_fit_samples", selector.max_fit_samples, k)
    n_init = _check_int("n_init", selector.n_init, 1)
    return np.deg2rad(lo), np.deg2rad(hi), sig, np.deg2rad(sep), uses, n_fit, n_init


def _robust_inliers(residual, tolerance_sigmas, floor):
    """``|r - median(r)| <= k * sigma_MAD + floor``: residuals consistent with Gaussian noise.

    The floor keeps exact data (MAD = 0, residuals at rounding level) from being rejected.
    """
    med = np.median(residual)
    sigma = _MAD_TO_SIGMA * np.median(np.abs(residual - med))
    return np.abs(residual - med) <= tolerance_sigmas * sigma + floor


class VectorQuantizationSelector(SelectorMixin):
    """Keep one well-conditioned motion per cluster of rotation axes (Schmidt & Niemann 2008).

    Candidates whose gripper and camera motions agree are clustered by their rotation axes,
    and one motion per cluster is chosen greedily by the information it adds about X (see
    Notes for the three steps).

    Parameters
    ----------
    n_clusters : int, default 50
        Size of the codebook.  With ``max_per_cluster=1`` at most this many motions are
        selected (fewer when cells run out of eligible motions with unused poses or
        non-parallel axes, or when fewer axes are eligible).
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
    max_per_cluster : int, default 1
        How many motions may be chosen from one cell.  1 is Schmidt & Niemann's rule; larger
        values let the greedy criterion put several motions into the cells of the largest
        rotations (still at most `n_clusters` motions in all).
    max_pose_uses : int, default 1
        With pose ``pairs`` given to :meth:`fit`: how many selected motions may share one
        pose (1: the selected motions use disjoint poses).
    max_fit_samples : int, default 5000
        k-means is fitted on at most this many eligible axes drawn at random: a codebook of a
        few dozen cells does not need all of a recording's pairs, and the subsample bounds
        the cost of the fit whatever the number of candidates (``benchmarks/bench_selection.py``
        times the selection).
    n_init : int, default 1
        k-means restarts (scikit-learn's ``n_init``), fixed for reproducibility; the cells
        only need to partition the directions, not to be the best partition.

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
        Candidates that passed step 1.
    rotation_angles_deg_ : ndarray, shape (m,)
        Gripper rotation angle of every candidate, degrees.
    separation_deg_ : ndarray, shape (k,)
        For each selected motion, the angle (degrees) between its axis and the nearest axis
        selected before it (90 for the first); all ``>= min_separation_deg``.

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
       to be large.
    2. *Vector quantization.*  The gripper rotation axes are mapped to the sign-invariant
       embedding ``n n^T`` (:func:`axis_embedding`; ``n`` and ``-n`` are the same line) and
       quantized by k-means (scikit-learn) into `n_clusters` cells of directions, fitted on
       a random subsample of at most `max_fit_samples` eligible axes; every axis is then
       assigned to its nearest centre.
    3. *One well-conditioned motion per cell.*  Each cell offers its largest eligible
       rotations, and the motions are chosen greedily, one per cell (`max_per_cluster`),
       the largest rotation first and then always the motion that most reduces the
       predicted variance of X's rotation, ``trace((sum_k theta_k^2 (I - n_k n_k^T))^-1)``
       (see :func:`_greedy_information`): large angles and axes far from parallel, weighed
       in one criterion.  An axis within `min_separation_deg` of a chosen one is not chosen,
       and with the candidates' pose ``pairs`` no pose is used more than `max_pose_uses`
       times (motions sharing a pose share its noise, which then does not average out).
       ``selected_`` is in the order chosen, so every prefix is a good subset too.

    Schmidt & Niemann quantize the rotation axes of all candidate motions with a vector
    quantizer and keep a representative per codebook cell, so that the kept axes cover the
    directions present and the non-parallelism criterion of Tsai & Lenz holds globally
    (the review, section 4.1).  Here the quantizer is k-means on the antipodally invariant
    embedding (cells of lines; folding the sphere onto a hemisphere would cut the cells
    that straddle its equator), and the representative is chosen by the information it
    adds rather than by its angle alone.

    See Also
    --------
    axxb_cv.selection.InformationSelector : the same candidates and cells, the motions chosen
        by the determinant of their information about X, any number per cell.

    Examples
    --------
    >>> A, B, pairs = candidate_motions(T_gripper2base, T_target2cam, step=4)  # doctest: +SKIP
    >>> sel = VectorQuantizationSelector(50, random_state=0).fit(A, B, pairs)  # doctest: +SKIP
    >>> X = axxb_cv.solve_axxb(A[sel.selected_], B[sel.selected_])             # doctest: +SKIP
    """

    def __init__(self, n_clusters=50, *, random_state=None, min_angle_deg=5.0, max_angle_deg=150.0,
                 consistency_sigmas=3.0, min_separation_deg=2.0, max_per_cluster=1, max_pose_uses=1,
                 max_fit_samples=5000, n_init=1):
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

    def _get_support_mask(self):
        return _selected_mask(self)

    # ------------------------------------------------------------------ parameters
    def _validated_params(self):
        k = _check_int("n_clusters", self.n_clusters, 2)
        lo, hi, sig, sep, uses, n_fit, n_init = _shared_params(self, k)
        per_cell = _check_int("max_per_cluster", self.max_per_cluster, 1)
        return k, lo, hi, sig, sep, per_cell, uses, n_fit, n_init

    # ------------------------------------------------------------------ fitting
    def fit(self, A: ArrayLike, B: ArrayLike, pairs: ArrayLike | None = None) -> "VectorQuantizationSelector":
        """Cluster the candidates' rotation axes and choose one motion per cluster.

        Parameters
        ----------
        A : array_like, shape (m, 4, 4)
            Candidate gripper motions (``inv(G_j) G_i`` eye-in-hand), any length unit.
        B : array_like, shape (m, 4, 4)
            The corresponding camera motions (``C_j inv(C_i)``), same unit.
        pairs : array_like of int, shape (m, 2), optional
            The pose indices ``(i, j)`` each candidate was formed from (the third output of
            :func:`candidate_motions`).  Recommended for motions of one recording: motions
            that share a pose share its measurement noise, which then does not average out,
            and the largest rotations of many cells tend to share the recording's extreme
            poses.  With `pairs`, no pose is used by more than `max_pose_uses` selected
            motions.

        Returns
        -------
        self
        """
        self._fit(A, B, pairs)
        return self

    def _fit(self, A, B, pairs):
        """:meth:`fit`'s work; returns the validated float64 ``A, B`` for :meth:`select`."""
        k, lo, hi, sig, sep, per_cell, max_uses, n_fit, n_init = self._validated_params()
        A = as_transform_batch(A, "A")
        B = as_transform_batch(B, "B")
        if len(A) != len(B):
            raise InvalidInputError(
                f"A and B must have the same number of motions; got A: {len(A)}, B: {len(B)}")
        pose_pairs = None
        if pairs is not None:
            pose_pairs = _pose_pairs(pairs, len(A))
        rng = np.random.default_rng(self.random_state)

        thA, nA, axis_ok, eligible = _eligibility(A, B, lo, hi, sig)
        self.rotation_angles_deg_ = np.degrees(thA)
        self.eligible_mask_ = eligible
        cand = np.flatnonzero(eligible)
        centers, labels = _codebook(nA, axis_ok, cand, k, n_fit, n_init, rng)

        # From each cell its largest eligible rotations, then the greedy information order
        # with at most max_per_cluster per cell, disjoint poses and non-parallel axes.
        pool = _largest_per_cell(cand, labels[cand], thA[cand], _POOL_PER_CELL)
        selected, separation = _greedy_information(
            nA[pool], thA[pool], labels[pool], len(centers), per_cell, sep,
            None if pose_pairs is None else pose_pairs[pool], max_uses)
        if selected.size < 2:
            raise DegenerateMotionError(self._too_few_message(nA[cand], nA[pool[selected[0]]], sep, max_uses))
        self.selected_ = pool[selected]
        self.separation_deg_ = np.degrees(separation)
        self.labels_ = labels
        self.cluster_centers_ = _embedding_to_axes(centers)
        self.n_clusters_ = len(centers)
        return A, B

    @staticmethod
    def _too_few_message(axes, first, sep, max_uses):
        """Why no second motion could be chosen: parallel axes, or the pose limit."""
        spread = float(np.degrees(np.arcsin(np.sqrt(np.max(1.0 - np.clip((axes @ first) ** 2, 0.0, 1.0))))))
        if spread < np.degrees(sep):
            return (
                f"all rotation axes of the {len(axes)} eligible candidate motions are within "
                f"{spread:.2g} deg of one line (min_separation_deg={np.degrees(sep):g}): the "
                "rotation about that axis and the translation along it are undetermined; add "
                "motions about an axis at least 30 deg away"
            )
        return (
            f"no two eligible candidate motions with axes at least {np.degrees(sep):g} deg apart "
            f"use disjoint poses (max_pose_uses={max_uses}): allow more uses of a pose, or "
            "record more poses"
        )

    def select(self, A, B, pairs=None):
        """Fit on the candidates and return the selected motions.

        Parameters
        ----------
        A, B : array_like, shape (m, 4, 4)
            Candidate motions, as for :meth:`fit`.
        pairs : array_like of int, shape (m, 2), optional
            Their pose indices, as for :meth:`fit`.

        Returns
        -------
        A_selected, B_selected : ndarray, shape (k, 4, 4)
            The validated (float64) motions ``A[selected_]``, ``B[selected_]``, in
            `selected_`'s order.
        """
        A, B = self._fit(A, B, pairs)
        return A[self.selected_], B[self.selected_]


def _eligibility(A, B, lo, hi, sig):
    """Step 1 of the selection (VectorQuantizationSelector's Notes): angles, axes, eligibility.

    Parameters
    ----------
    A, B : ndarray, shape (m, 4, 4)
        Validated candidate motions.
    lo, hi : float
        Gripper rotation range of eligible candidates (radians).
    sig : float
        Half-width of the screw-invariant consistency test, robust standard deviations.

    Returns
    -------
    angles : ndarray, shape (m,)
        Gripper rotation angles (radians).
    axes : ndarray, shape (m, 3)
        Unit gripper rotation axes (zero where the angle is below ``lo``).
    axis_ok : ndarray of bool, shape (m,)
        Angle at least ``lo``: the axis is defined well enough to be quantized.
    eligible : ndarray of bool, shape (m,)
        In range and consistent.

    Raises
    ------
    DegenerateMotionError
        With fewer than two eligible candidates.
    """
    wA, wB = geo.so3_log(A[:, :3, :3]), geo.so3_log(B[:, :3, :3])
    thA, thB = np.linalg.norm(wA, axis=1), np.linalg.norm(wB, axis=1)
    axis_ok = thA >= max(lo, 1e-12)
    nA = np.zeros_like(wA)
    nA[axis_ok] = wA[axis_ok] / thA[axis_ok, None]
    nB = np.divide(wB, thB[:, None], out=np.zeros_like(wB), where=thB[:, None] > 0)

    # Screw invariants: A = X B X^-1 keeps the angle and the translation along the axis
    # (n . t), so their differences measure noise and outliers without knowing X.
    in_range = axis_ok & (thA <= hi)
    eligible = in_range.copy()
    if np.count_nonzero(in_range) >= 2:
        scale = float(np.sqrt(np.mean(np.sum(A[in_range, :3, 3] ** 2, axis=1)))) or 1.0
        e_theta = (thA - thB)[in_range]
        pitch_A = np.einsum("ka,ka->k", nA[in_range], A[in_range, :3, 3])
        pitch_B = np.einsum("ka,ka->k", nB[in_range], B[in_range, :3, 3])
        e_pitch = pitch_A - pitch_B
        eligible[in_range] = (_robust_inliers(e_theta, sig, 1e-9)
                              & _robust_inliers(e_pitch, sig, 1e-9 * scale))
    n_eligible = int(np.count_nonzero(eligible))
    if n_eligible < 2:
        raise DegenerateMotionError(
            f"only {n_eligible} of {len(A)} candidate motions rotate between "
            f"{np.degrees(lo):g} and {np.degrees(hi):g} deg with consistent gripper and camera "
            f"motions (largest gripper rotation {np.degrees(thA.max(initial=0.0)):.3g} deg); at "
            "least 2 with non-parallel axes are needed: use pose pairs further apart in time"
        )
    return thA, nA, axis_ok, eligible


def _codebook(axes, axis_ok, cand, k, n_fit, n_init, rng):
    """Step 2: k-means cells of the axes, fitted on a subsample of the eligible ones.

    Returns ``(centers (c, 6), labels (m,))``: the cells' centres in the embedding of
    :func:`axis_embedding` (empty cells dropped) and every candidate's cell (-1 where
    ``axis_ok`` is False).
    """
    emb = axis_embedding(axes)
    fit_idx = cand if cand.size <= n_fit else rng.choice(cand, size=n_fit, replace=False)
    centers = _kmeans(emb[fit_idx], min(k, fit_idx.size), n_init, rng)
    labels = np.full(len(axes), -1, dtype=np.intp)
    labels[axis_ok] = _nearest(emb[axis_ok], centers)
    return centers, labels


def _kmeans(E, k, n_init, rng):
    """k-means centres (scikit-learn) of embeddings E (p, 6); empty cells dropped."""
    from sklearn.cluster import KMeans
    from sklearn.exceptions import ConvergenceWarning

    km = KMeans(n_clusters=k, n_init=n_init, random_state=int(rng.integers(2 ** 31 - 1)),
                max_iter=100)
    with warnings.catch_warnings():
        # Fewer distinct axes than cells (e.g. exact, repeated motions) is handled below
        # by dropping the cells that received no point.
        warnings.simplefilter("ignore", ConvergenceWarning)
        km.fit(E)
    used = np.unique(km.labels_)
    return km.cluster_centers_[used]


def _pose_pairs(pairs, m):
    """Validate the pose indices of the candidates: integers >= 0, shape (m, 2)."""
    arr = np.asarray(pairs)
    if arr.shape != (m, 2):
        raise InvalidInputError(
            f"pairs has shape {arr.shape}; expected ({m}, 2), the pose indices (i, j) of each motion")
    if arr.dtype.kind not in "iu":
        raise InvalidInputError(f"pairs has dtype {arr.dtype}; expected integer pose indices")
    bad = np.flatnonzero((arr < 0).any(axis=1))
    if bad.size:
        k = int(bad[0])
        raise InvalidInputError(f"pairs[{k}] = ({arr[k, 0]}, {arr[k, 1]}) has a negative pose index")
    return arr.astype(np.intp)


def _nearest(E, centers, chunk=32768):
    """Index of the nearest centre (Euclidean in the embedding) for every row of E.

    ``|e - c|^2 = |e|^2 - 2 e.c + |c|^2`` and ``|e|^2`` does not depend on the centre, so the
    argmin of ``|c|^2 - 2 e.c`` is the nearest centre; rows go in chunks so that the distance
    matrix stays a few MB whatever the number of candidates.
    """
    c2 = (centers * centers).sum(axis=1)
    out = np.empty(len(E), dtype=np.intp)
    for s in range(0, len(E), chunk):
        out[s:s + chunk] = np.argmin(c2[None, :] - 2.0 * (E[s:s + chunk] @ centers.T), axis=1)
    return out


def _largest_per_cell(cand, cells, angles, r):
    """The ``r`` largest rotations of every cell: indices into the candidates, cell by cell."""
    order = np.lexsort((-angles, cells))                 # by cell, then by decreasing angle
    c = cells[order]
    start = np.flatnonzero(np.r_[True, c[1:] != c[:-1]])
    rank = np.arange(len(order)) - np.repeat(start, np.diff(np.r_[start, len(order)]))
    return cand[order[rank < r]]


def _greedy_information(axes, angles, cells, n_select, per_cell, min_separation, pose_pairs, max_uses):
    """Greedy A-optimal choice of motions from the pool, under the selection's constraints.

    Linearising Park & Martin's rotation fit (the review's eq. 11) about the truth, an error
    ``R_X exp(hat(e))`` changes the residual of motion ``k`` by ``beta_k x e``
    (``beta_k = theta_k n_k``), so motion ``k`` informs ``R_X`` with the matrix
    ``theta_k^2 (I - n_k n_k^T)``: nothing about a rotation about its own axis, and the more
    the larger it turns (the translation equations ``(R_A - I) t_X = ...`` have the same
    structure, ``2 (1 - cos theta) (I - n n^T)``).  Each step adds the open motion that most
    reduces ``trace((sum_k theta_k^2 (I - n_k n_k^T))^-1)``, the summed variance of the
    rotation error: large angles and axes far from parallel weighed in one criterion, so
    that every prefix of the order is a good subset too.  The first step, where the sum
    is still singular, takes the largest rotation.

    Parameters
    ----------
    axes : ndarray, shape (p, 3)
        Unit rotation axes of the pool.
    angles : ndarray, shape (p,)
        Rotation angles (radians).
    cells : ndarray of int, shape (p,)
        Cell of each pool member.
    n_select : int
        Largest number of motions chosen.
    per_cell : int
        Largest number chosen from one cell.
    min_separation : float
        A motion whose axis is closer than this (radians) to a chosen one is not chosen.
    pose_pairs : ndarray of int, shape (p, 2) or None
        Pose indices of the pool members; None to ignore poses.
    max_uses : int
        With `pose_pairs`, how many chosen motions may share one pose.

    Returns
    -------
    order : ndarray of int, shape (k,)
        Indices into the pool, in the order chosen.
    separation : ndarray, shape (k,)
        Angle (radians) of each chosen axis to the nearest earlier one (pi / 2 for the first).
    """
    info = (angles ** 2)[:, None, None] * (np.eye(3) - axes[:, :, None] * axes[:, None, :])
    # Eigenvalue floor while the sum is rank-deficient: far below any real contribution.
    floor = 1e-12 * float(np.max(angles) ** 2)
    M = np.zeros((3, 3))
    pool = _OpenPool(axes, np.ones(len(axes), dtype=bool), min_separation, pose_pairs, max_uses)
    cell_count = np.zeros(int(cells.max()) + 1, dtype=np.intp)
    # A loop over the chosen motions (tens), each step vectorised over the pool.
    for _ in range(n_select):
        idx = pool.indices()
        if idx.size == 0:
            break
        if not pool.order:
            nxt = int(idx[np.argmax(angles[idx])])
        else:
            lam = np.linalg.eigvalsh(M + info[idx])
            nxt = int(idx[np.argmin(np.sum(1.0 / np.maximum(lam, floor), axis=1))])
        pool.take(nxt)
        M += info[nxt]
        cell_count[cells[nxt]] += 1
        if cell_count[cells[nxt]] >= per_cell:      # a full cell closes too
            pool.open &= cells != cells[nxt]
    return np.asarray(pool.order, dtype=np.intp), np.asarray(pool.separation)


class _OpenPool:
    """The pool members a greedy selection may still choose, and what it has chosen.

    Choosing a member closes it, every member whose axis lies within ``min_separation``
    (radians) of its axis, and, with ``pose_pairs``, every member of a pose used
    ``max_uses`` times.  ``order`` holds the chosen indices and ``separation`` the angle of
    each chosen axis to the nearest earlier one (pi / 2 for the first).
    """

    def __init__(self, axes, open_, min_separation, pose_pairs, max_uses):
        self.axes = axes
        self.open = open_
        self.limit = np.sin(min_separation) ** 2
        self.nearest = np.full(len(axes), 1.0)   # sin^2 of the angle to the nearest chosen axis
        self.pose_pairs = pose_pairs
        self.max_uses = max_uses
        self.uses = None if pose_pairs is None else np.zeros(int(pose_pairs.max()) + 1, dtype=np.intp)
        self.order, self.separation = [], []

    def indices(self) -> np.ndarray:
        return np.flatnonzero(self.open)

    def take(self, k: int) -> None:
        self.order.append(k)
        self.separation.append(float(np.arcsin(np.sqrt(self.nearest[k]))) if len(self.order) > 1
                               else np.pi / 2)
        sin2 = 1.0 - np.clip((self.axes @ self.axes[k]) ** 2, 0.0, 1.0)
        self.nearest = np.minimum(self.nearest, sin2)
        self.open[k] = False
        self.open &= self.nearest >= self.limit
        if self.uses is not None:
            self.uses[self.pose_pairs[k]] += 1
            full = self.uses >= self.max_uses
            self.open &= ~(full[self.pose_pairs[:, 0]] | full[self.pose_pairs[:, 1]])
