"""Information-based (D-optimal) choice of motions from a long recording.

Beside :mod:`axxb_cv.selection.vector_quantization`: the same candidates, the same screw-
invariant consistency test and the same k-means cells of rotation axes, but the motions are
chosen by what they add to the information about X of the linearised ``A X = X B``
equations, greedily maximising its determinant (a D-optimal design), with any number of
motions per cell.  One motion per cell (Schmidt & Niemann's rule) spreads the axes, but it
also takes a motion from every cell however little it turns; the determinant weighs the
rotation angles against the spread of the axes in one number.

Conventions (the README's): motions ``A_k X = X B_k``; eye-in-hand ``A_ij = inv(G_j) G_i``
(gripper), ``B_ij = C_j inv(C_i)`` (camera), ``G`` = gripper2base, ``C`` = target2cam,
``X`` = cam2gripper.  Arrays are float64, transforms ``(m, 4, 4)``; angles in radians
unless a name ends in ``_deg``; lengths in the input's unit.

The information, to first order about the true X (``X' = [exp(hat(e)) R_X, t_X + d]``, ``e``
and ``d`` in the gripper frame) and for noise of one size on every motion (motions of
disjoint poses):

- rotation, Park & Martin's first stage (the review's eq. 11): ``R_A R_X' = R_X' R_B`` leaves
  the residual ``log(R_A R_X' R_B^T R_X'^T) = (R_A - I) e``, so motion ``k`` adds
  ``(I - R_Ak)^T (I - R_Ak) / s_R^2`` to the information about ``e`` (``s_R`` the rotation
  noise of a motion);
- translation, the second stage with R_X fixed (eqs. 12 and 31):
  ``(R_A - I) t_X = R_X t_B - t_A`` adds ``(I - R_Ak)^T (I - R_Ak) / s_t^2`` about ``d``.  The
  error of the first stage reaches the translation through the lever arms ``R_X t_B``:
  ``d = M^-1 H e + ...`` with ``H = sum_k (I - R_Ak)^T hat(R_X t_Bk)``, a shear of the joint
  covariance of ``(e, d)``, which changes the translation's marginal but not the determinant.

``(I - R_A)^T (I - R_A) = 2 (1 - cos theta) (I - n n^T)``: nothing about a rotation about the
motion's own axis, and the more about the other two the more it turns (up to 4 at 180 deg).  The determinant of the
joint covariance of the two stages is therefore ``s_R^6 s_t^6 / det(M)^2`` with
``M = sum_k (I - R_Ak)^T (I - R_Ak)`` (3 x 3), and the D-optimal choice maximises ``det(M)``,
for the rotation and the translation of X alike.  (Park's rotation stage fits rotation vectors
and weighs a motion by ``theta^2`` where the linearised equations weigh it by
``4 sin^2(theta / 2)``: the same structure, weights within a factor 1.84 of each other up to
the default 150 deg.)
"""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from axxb_cv.validation import as_transform_batch
from axxb_cv.errors import DegenerateMotionError, InvalidInputError
from axxb_cv.estimator import SelectorMixin

from .ransac import recording_pairs
from .vector_quantization import (
    _OpenPool, _check_int, _codebook, _eligibility, _embedding_to_axes, _largest_per_cell, _pose_pairs,
    _selected_mask, _shared_params,
)

__all__ = ["InformationSelector", "motion_information"]

#: Eigenvalue floor of the information while it is singular (before the second motion),
#: relative to the largest weight: far below any real contribution, so that the first steps
#: take the largest rotation and then the one that best fills the missing directions.
_SINGULAR_FLOOR = 1e-9


def motion_information(A: ArrayLike) -> np.ndarray:
    """``(I - R_A)^T (I - R_A)`` of every motion: its information about X (module docstring).

    Parameters
    ----------
    A : array_like, shape (m, 4, 4) or (m, 3, 3)
        Motions (or their rotations).

    Returns
    -------
    ndarray, shape (m, 3, 3)
        ``2 (1 - cos theta) (I - n n^T)`` for a rotation by ``theta`` about ``n``: positive
        semi-definite of rank 2 (0 for the identity).  Summed over a set of motions it is the
        ``M`` whose determinant the :class:`InformationSelector` maximises.
    """
    R = np.asarray(A, dtype=float)[..., :3, :3]
    D = np.eye(3) - R
    return np.einsum("kba,kbc->kac", D, D)


def _greedy_d_optimal(axes, weights, n_select, min_separation, pose_pairs, max_uses):
    """Greedy D-optimal order: each step adds the open motion that most increases ``log det M``.

    Parameters
    ----------
    axes : ndarray, shape (p, 3)
        Unit rotation axes ``n_k`` of the pool.
    weights : ndarray, shape (p,)
        ``c_k = 2 (1 - cos theta_k)``: motion ``k`` adds ``c_k (I - n_k n_k^T)`` to ``M``.
    n_select : int
        Largest number of motions chosen.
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
    gains : ndarray, shape (k,)
        The increase of ``log det M`` at each step (the first against the floor).

    Notes
    -----
    With ``M = V diag(lam) V^T`` and ``y = V^T n``, the matrix determinant lemma gives

        det(M + c (I - n n^T)) / det(M) = prod_i (1 + c / lam_i) * sum_i y_i^2 lam_i / (lam_i + c),

    since ``M + c (I - n n^T)`` is ``M + c I`` minus the rank-one ``c n n^T``: one 3 x 3
    eigen-decomposition per step, and the gains of all open motions in a few vector
    operations.
    """
    M = _SINGULAR_FLOOR * float(np.max(weights)) * np.eye(3)
    pool = _OpenPool(axes, weights > 0, min_separation, pose_pairs, max_uses)
    gains = []
    # A loop over the chosen motions (tens), each step vectorised over the pool.
    for _ in range(n_select):
        idx = pool.indices()
        if idx.size == 0:
            break
        lam, V = np.linalg.eigh(M)
        c = weights[idx, None]
        y2 = (axes[idx] @ V) ** 2
        gain = (np.sum(np.log1p(c / lam), axis=1)
                + np.log(np.maximum(np.sum(y2 * (lam / (lam + c)), axis=1), 1e-300)))
        best = int(np.argmax(gain))
        nxt = int(idx[best])
        gains.append(float(gain[best]))
        pool.take(nxt)
        n = axes[nxt]
        M = M + weights[nxt] * (np.eye(3) - np.outer(n, n))
    return np.asarray(pool.order, dtype=np.intp), np.asarray(pool.separation), np.asarray(gains)


class InformationSelector(SelectorMixin):
    """Choose the motions that carry the most information about X (greedy D-optimal design).

    Candidates whose gripper and camera motions agree are clustered by their rotation axes as
    by :class:`~axxb_cv.selection.VectorQuantizationSelector`; each cell offers its largest
    eligible rotations, and from this pool the motions are chosen greedily by the increase of
    ``log det`` of the information ``M = sum_k (I - R_Ak)^T (I - R_Ak)`` of the linearised
    ``A X = X B`` equations (module docstring), any number per cell.

    Parameters
    ----------
    n_select : int, default 50
        Largest number of motions selected (fewer when the pool runs out of motions with
        unused poses and non-parallel axes).
    random_state : None, int or numpy.random.Generator
        Seeds the subsample and k-means; normalised with ``numpy.random.default_rng``.
    n_clusters : int, default 50
        Cells of rotation axes that make up the pool: each offers its `pool_per_cluster`
        largest eligible rotations, so that the pool covers every direction present and not
        only the recording's largest turns.
    pool_per_cluster : int, default 200
        Pool members per cell.  The greedy step is linear in the pool, so a few thousand
        motions in all keep the selection fast whatever the number of candidates.
    min_angle_deg, max_angle_deg, consistency_sigmas, min_separation_deg, max_pose_uses,
    max_fit_samples, n_init
        As for :class:`~axxb_cv.selection.VectorQuantizationSelector`.

    Attributes
    ----------
    selected_ : ndarray of int, shape (k,)
        Indices into the candidates of the selected motions, in the order chosen.
    information_ : ndarray, shape (3, 3)
        ``M`` of the selection, ``sum (I - R_A)^T (I - R_A)`` (dimensionless).
    gains_ : ndarray, shape (k,)
        The increase of ``log det M`` by each selected motion, in order.
    pairs_ : ndarray of int, shape (m, 2), or None
        The candidates' pose pairs: given to :meth:`fit`, recognised (all pairs of a
        recording in cv2's order, :func:`axxb_cv.selection.ransac.recording_pairs`), or None.
    labels_, cluster_centers_, n_clusters_, eligible_mask_, rotation_angles_deg_, separation_deg_
        As for :class:`~axxb_cv.selection.VectorQuantizationSelector`.

    Raises
    ------
    InvalidInputError
        From :meth:`fit`, for malformed motions or pairs, or invalid parameters.
    DegenerateMotionError
        From :meth:`fit`, when fewer than two motions with non-parallel axes can be kept.

    Notes
    -----
    The pose pairs matter: motions that share a pose share its noise, which then does not
    average out, and the largest rotations tend to share the recording's extreme poses; with
    them no pose is used by more than `max_pose_uses` selected motions.  When ``fit`` is not
    given them (as ``calibrate_hand_eye(select=...)`` calls it), motions that are all pairs of
    a recording are recognised by their composition.

    Examples
    --------
    >>> A, B, pairs = candidate_motions(T_gripper2base, T_target2cam, step=4)  # doctest: +SKIP
    >>> sel = InformationSelector(50, random_state=0).fit(A, B, pairs)        # doctest: +SKIP
    >>> X = axxb_cv.solve_axxb(A[sel.selected_], B[sel.selected_])            # doctest: +SKIP
    """

    def __init__(self, n_select=50, *, random_state=None, n_clusters=50, pool_per_cluster=200,
                 min_angle_deg=5.0, max_angle_deg=150.0, consistency_sigmas=3.0, min_separation_deg=2.0,
                 max_pose_uses=1, max_fit_samples=5000, n_init=1):
        self.n_select = n_select
        self.random_state = random_state
        self.n_clusters = n_clusters
        self.pool_per_cluster = pool_per_cluster
        self.min_angle_deg = min_angle_deg
        self.max_angle_deg = max_angle_deg
        self.consistency_sigmas = consistency_sigmas
        self.min_separation_deg = min_separation_deg
        self.max_pose_uses = max_pose_uses
        self.max_fit_samples = max_fit_samples
        self.n_init = n_init

    def _get_support_mask(self):
        return _selected_mask(self)

    def _validated_params(self):
        n_select = _check_int("n_select", self.n_select, 2)
        k = _check_int("n_clusters", self.n_clusters, 1)
        per_cell = _check_int("pool_per_cluster", self.pool_per_cluster, 1)
        lo, hi, sig, sep, uses, n_fit, n_init = _shared_params(self, k)
        return n_select, k, per_cell, lo, hi, sig, sep, uses, n_fit, n_init

    def fit(self, A: ArrayLike, B: ArrayLike, pairs: ArrayLike | None = None) -> "InformationSelector":
        """Choose the motions of the candidates that carry the most information about X.

        Parameters
        ----------
        A : array_like, shape (m, 4, 4)
            Candidate gripper motions (``inv(G_j) G_i`` eye-in-hand), any length unit.
        B : array_like, shape (m, 4, 4)
            The corresponding camera motions (``C_j inv(C_i)``), same unit.
        pairs : array_like of int, shape (m, 2), optional
            The pose indices ``(i, j)`` of every candidate (the third output of
            :func:`~axxb_cv.selection.vector_quantization.candidate_motions`); see Notes.

        Returns
        -------
        self
        """
        self._fit(A, B, pairs)
        return self

    def select(self, A, B, pairs=None):
        """Fit on the candidates and return the selected motions ``A[selected_], B[selected_]``."""
        A, B = self._fit(A, B, pairs)
        return A[self.selected_], B[self.selected_]

    def _fit(self, A, B, pairs):
        n_select, k, per_cell, lo, hi, sig, sep, max_uses, n_fit, n_init = self._validated_params()
        A = as_transform_batch(A, "A")
        B = as_transform_batch(B, "B")
        if len(A) != len(B):
            raise InvalidInputError(
                f"A and B must have the same number of motions; got A: {len(A)}, B: {len(B)}")
        pose_pairs = _pose_pairs(pairs, len(A)) if pairs is not None else recording_pairs(A, B)
        rng = np.random.default_rng(self.random_state)

        angles, axes, axis_ok, eligible = _eligibility(A, B, lo, hi, sig)
        cand = np.flatnonzero(eligible)
        centers, labels = _codebook(axes, axis_ok, cand, k, n_fit, n_init, rng)

        # The pool: every cell's largest eligible rotations (the weight grows with the angle).
        pool = _largest_per_cell(cand, labels[cand], angles[cand], per_cell)
        weights = 2.0 * (1.0 - np.cos(angles[pool]))
        order, separation, gains = _greedy_d_optimal(
            axes[pool], weights, n_select, sep, None if pose_pairs is None else pose_pairs[pool], max_uses)
        if order.size < 2:
            raise DegenerateMotionError(
                f"only {order.size} of the {cand.size} eligible candidate motions could be selected: "
                f"no second one has an axis at least {np.degrees(sep):g} deg from the first and poses "
                f"used fewer than max_pose_uses={max_uses} times; add motions about an axis at least "
                "30 deg away, or allow more uses of a pose")
        self.selected_ = pool[order]
        self.information_ = np.sum(motion_information(A[self.selected_]), axis=0)
        self.gains_ = gains
        self.separation_deg_ = np.degrees(separation)
        self.pairs_ = pose_pairs
        self.labels_ = labels
        self.cluster_centers_ = _embedding_to_axes(centers)
        self.n_clusters_ = len(centers)
        self.eligible_mask_ = eligible
        self.rotation_angles_deg_ = np.degrees(angles)
        return A, B
