"""Information-based (D-optimal) choice of motions from a long recording.

The pipeline of :mod:`axxb_cv.selection._pipeline` (the candidates, the screw-invariant
consistency test and the k-means cells of rotation axes that
:class:`~axxb_cv.selection.VectorQuantizationSelector` uses too) with the criterion
:class:`DOptimal`: the motions are chosen by what they add to the information about X of
the linearised ``A X = X B`` equations, greedily maximising its determinant (a D-optimal
design), with any number of motions per cell.  One motion per cell (Schmidt & Niemann's
rule) spreads the axes, but it also takes a motion from every cell however little it turns;
the determinant weighs the rotation angles against the spread of the axes in one number.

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

from ._pipeline import AxisClusterSelector, check_int

__all__ = ["InformationSelector", "DOptimal", "motion_information"]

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


class DOptimal:
    """Greedy criterion: the increase of ``log det M`` by a motion, ``M = sum c_k (I - n_k n_k^T)``.

    Parameters
    ----------
    axes : ndarray, shape (p, 3)
        Unit rotation axes ``n_k`` of the pool.
    weights : ndarray, shape (p,)
        ``c_k = 2 (1 - cos theta_k)``: motion ``k`` adds ``c_k (I - n_k n_k^T)`` to ``M``.

    Attributes
    ----------
    usable : ndarray of bool, shape (p,)
        Members with a positive weight (the others add nothing).
    M : ndarray, shape (3, 3)
        The information so far, from a floor of ``1e-9`` times the largest weight.

    Notes
    -----
    With ``M = V diag(lam) V^T`` and ``y = V^T n``, the matrix determinant lemma gives

        det(M + c (I - n n^T)) / det(M) = prod_i (1 + c / lam_i) * sum_i y_i^2 lam_i / (lam_i + c),

    since ``M + c (I - n n^T)`` is ``M + c I`` minus the rank-one ``c n n^T``: one 3 x 3
    eigen-decomposition per step, and the gains of all open motions in a few vector
    operations.  ``log det`` is submodular, so the gains of the greedy steps never increase.
    """

    def __init__(self, axes, weights):
        self.axes, self.weights = axes, weights
        self.M = _SINGULAR_FLOOR * float(np.max(weights)) * np.eye(3)
        self.usable = weights > 0

    def scores(self, idx):
        """The increase of ``log det M`` by adding each of ``idx``, (q,)."""
        lam, V = np.linalg.eigh(self.M)
        c = self.weights[idx, None]
        y2 = (self.axes[idx] @ V) ** 2
        return (np.sum(np.log1p(c / lam), axis=1)
                + np.log(np.maximum(np.sum(y2 * (lam / (lam + c)), axis=1), 1e-300)))

    def add(self, k):
        """Add pool member ``k`` to ``M``."""
        n = self.axes[k]
        self.M = self.M + self.weights[k] * (np.eye(3) - np.outer(n, n))


class InformationSelector(AxisClusterSelector):
    """Choose the motions that carry the most information about X (greedy D-optimal design).

    Candidates whose gripper and camera motions agree are clustered by their rotation axes as
    by :class:`~axxb_cv.selection.VectorQuantizationSelector`; each cell offers its largest
    eligible rotations, and from this pool the motions are chosen greedily by the increase of
    ``log det`` of the information ``M = sum_k (I - R_Ak)^T (I - R_Ak)`` of the linearised
    ``A X = X B`` equations (module docstring, :class:`DOptimal`), any number per cell.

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
    residual_fraction : float in (0, 1], default 1.0
        As for :class:`~axxb_cv.selection.VectorQuantizationSelector`; by default the
        residual screening is skipped and the choice depends on the geometry alone.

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
        recording in cv2's order, :func:`axxb_cv.selection._ransac.recording_pairs`), or None.
    labels_, cluster_centers_, n_clusters_, eligible_mask_, consistent_mask_, rotation_angles_deg_,
    separation_deg_, noise_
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
                 max_pose_uses=1, max_fit_samples=5000, n_init=1, residual_fraction=1.0):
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
        self.residual_fraction = residual_fraction

    def _counts(self):
        return check_int("n_select", self.n_select, 2), None

    def _criterion(self, A, B, cands, pool):
        # The weight grows with the angle: the pool's largest rotations are the useful ones.
        return DOptimal(cands.axes[pool], 2.0 * (1.0 - np.cos(cands.angles[pool])))

    def _finish(self, A, B, criterion, order, scores):
        self.information_ = np.sum(motion_information(A[self.selected_]), axis=0)
        self.gains_ = scores
