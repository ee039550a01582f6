"""The selection pipeline of the axis-cluster selectors: candidates, cells, greedy choice.

:class:`~axxb_cv.selection.VectorQuantizationSelector` and
:class:`~axxb_cv.selection.InformationSelector` run the same four steps on the candidate
motions of a long recording and differ only by the criterion of the last one:

1. *Screening* (:func:`screen`): candidates rotating between ``min_angle_deg`` and
   ``max_angle_deg`` whose gripper and camera motions agree in their screw invariants (angle
   and pitch, which ``A = X B X^-1`` keeps) are eligible; the spread of the invariants' gaps
   also measures the noise of a motion, in rotation and in translation.
   *Residuals* (:func:`residual_screen`, when ``residual_fraction < 1``): X from all
   eligible candidates by Park's two closed-form stages (a few sums over the candidates, and
   far more accurate than X from any few dozen motions), and only the fraction ``residual_fraction`` of
   the candidates with the smallest residuals under it kept: the motions whose noise is
   smallest in this recording.
2. *Cells* (:func:`codebook`): k-means on the sign-invariant embedding of the rotation axes
   (:func:`axis_embedding`), fitted on a subsample.
3. *Pool* (:func:`largest_per_cell`): each cell offers its largest eligible rotations.
4. *Greedy choice* (:func:`greedy`): each step takes the open pool member that scores best
   under the criterion; a choice closes the members whose axis is within
   ``min_separation_deg`` of it, the members of poses used ``max_pose_uses`` times, and a cell
   that holds ``max_per_cluster`` choices (:class:`OpenPool`).

A criterion is an object with ``scores(idx) -> (len(idx),)`` (larger is better; the open
pool members ``idx``), ``add(k)`` (member ``k`` was chosen) and ``usable`` (bool ``(p,)``, the
members it may choose at all).

Conventions (the README's): motions ``A_k X = X B_k``; eye-in-hand ``A_ij = inv(G_j) G_i``
(gripper), ``B_ij = C_j inv(C_i)`` (camera), ``G`` = gripper2base, ``C`` = target2cam,
``X`` = cam2gripper.  Arrays are float64, transforms ``(m, 4, 4)``; angles in radians
unless a name ends in ``_deg``; lengths in the input's unit.
"""
from __future__ import annotations

import numbers
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from axxb_cv import geometry as geo
from axxb_cv.errors import DegenerateMotionError, InvalidInputError
from axxb_cv._validation import as_pairs, as_transform_batch, check_pose_count

from ._support import MotionSelector
from ._ransac import recording_pairs

__all__ = ["candidate_motions", "axis_embedding", "AxisClusterSelector"]

# sqrt(2) on the off-diagonal entries makes the embedding an isometry of the Frobenius
# norm on the matrices n n^T (each off-diagonal entry occurs twice in the matrix).
_SQRT2 = np.sqrt(2.0)
# MAD -> standard deviation for Gaussian residuals.
_MAD_TO_SIGMA = 1.4826
# The residual screening keeps at least this many candidates per motion to select, so that
# short recordings keep all of theirs.
_KEEP_PER_SELECTED = 20


# --------------------------------------------------------------------------- candidates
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
        For malformed poses (see :func:`axxb_cv._validation.as_transform_batch`), unequal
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


def embedding_to_axes(E):
    """Principal axes of cluster means of :func:`axis_embedding`, sign-canonical.

    The mean of ``n n^T`` over a cluster is a symmetric positive semi-definite matrix whose
    leading eigenvector is the line minimising the summed ``sin^2`` distance to the
    cluster's axes (the cluster's mean axis).  Its sign is fixed so that the component of
    largest magnitude is positive.

    Parameters
    ----------
    E : ndarray, shape (k, 6)
        Cluster means in the embedding.

    Returns
    -------
    ndarray, shape (k, 3)
        Unit mean axes.
    """
    M = np.empty((len(E), 3, 3))
    M[:, 0, 0], M[:, 1, 1], M[:, 2, 2] = E[:, 0], E[:, 1], E[:, 2]
    M[:, 0, 1] = M[:, 1, 0] = E[:, 3] / _SQRT2
    M[:, 0, 2] = M[:, 2, 0] = E[:, 4] / _SQRT2
    M[:, 1, 2] = M[:, 2, 1] = E[:, 5] / _SQRT2
    axes = np.linalg.eigh(M)[1][:, :, -1]
    big = np.take_along_axis(axes, np.argmax(np.abs(axes), axis=1)[:, None], axis=1)
    return axes * np.where(big < 0, -1.0, 1.0)


# --------------------------------------------------------------------------- parameter checks
def check_int(name, value, minimum):
    """``value`` as an int ``>= minimum`` (bools refused), else :class:`InvalidInputError`."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise InvalidInputError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def check_float(name, value, low, high):
    """``value`` as a finite float in ``[low, high]``, else :class:`InvalidInputError`."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{name} must be a number in [{low:g}, {high:g}], got {value!r}") from None
    if not (np.isfinite(v) and low <= v <= high):
        raise InvalidInputError(f"{name} must be a number in [{low:g}, {high:g}], got {value!r}")
    return v


def _check_fraction(name, value):
    """``value`` as a float in (0, 1], else :class:`InvalidInputError`."""
    v = check_float(name, value, 0.0, 1.0)
    if v <= 0:
        raise InvalidInputError(f"{name} must be a number in (0, 1], got {value!r}")
    return v


def pose_pairs(pairs, m):
    """Validate the pose indices of the candidates: integers >= 0, shape (m, 2) -> intp."""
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


# --------------------------------------------------------------------------- step 1: screening
@dataclass
class Candidates:
    """What screening knows of the candidates (step 1 of the module docstring).

    Attributes
    ----------
    angles : ndarray, shape (m,)
        Gripper rotation angles (radians).
    axes : ndarray, shape (m, 3)
        Unit gripper rotation axes (zero where the angle is below ``min_angle``).
    axis_ok : ndarray of bool, shape (m,)
        Angle at least ``min_angle``: the axis is defined well enough to be quantized.
    eligible : ndarray of bool, shape (m,)
        In range and consistent.
    rotvec_A, rotvec_B : ndarray, shape (m, 3)
        Rotation vectors (radians) of the gripper and camera motions.
    rotation_noise : float
        Robust standard deviation (radians) of a motion's rotation noise about its axis, from
        the angle gaps ``theta_A - theta_B`` of the eligible candidates (0 for exact data).
    translation_noise : float
        Robust standard deviation (input unit) of a motion's translation noise along its axis,
        from the pitch gaps ``n_A . t_A - n_B . t_B`` of the eligible candidates turning more
        than their median (whose axes, and so pitches, are defined best).
    pilot_rotation : ndarray, shape (3, 3), or None
        R_X of the residual screening (:func:`residual_screen`), when it ran.
    """

    angles: np.ndarray
    axes: np.ndarray
    axis_ok: np.ndarray
    eligible: np.ndarray
    rotvec_A: np.ndarray
    rotvec_B: np.ndarray
    rotation_noise: float
    translation_noise: float
    pilot_rotation: np.ndarray | None = None


def _robust_sigma(residual):
    """``(median, 1.4826 MAD)`` of residuals: their centre and Gaussian-equivalent spread."""
    med = np.median(residual)
    return med, _MAD_TO_SIGMA * np.median(np.abs(residual - med))


def screen(A, B, lo, hi, sig) -> Candidates:
    """Step 1: angles, axes and eligibility of the candidates, and their noise levels.

    Parameters
    ----------
    A, B : ndarray, shape (m, 4, 4)
        Validated candidate motions.
    lo, hi : float
        Gripper rotation range of eligible candidates (radians).
    sig : float
        Half-width of the screw-invariant consistency test, robust standard deviations: a
        candidate is consistent when ``|gap - median| <= sig * sigma_MAD + floor`` for its
        angle gap and its pitch gap (the floor keeps exact data, MAD = 0, from being
        rejected).

    Returns
    -------
    Candidates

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
    # (n . t), so their gaps measure noise and outliers without knowing X.
    in_range = axis_ok & (thA <= hi)
    eligible = in_range.copy()
    rot_noise = trans_noise = 0.0
    if np.count_nonzero(in_range) >= 2:
        k = np.flatnonzero(in_range)
        scale = float(np.sqrt(np.mean(np.sum(A[k, :3, 3] ** 2, axis=1)))) or 1.0
        e_theta = thA[k] - thB[k]
        e_pitch = np.einsum("ka,ka->k", nA[k], A[k, :3, 3]) - np.einsum("ka,ka->k", nB[k], B[k, :3, 3])
        (m_t, s_t), (m_p, s_p) = _robust_sigma(e_theta), _robust_sigma(e_pitch)
        ok = (np.abs(e_theta - m_t) <= sig * s_t + 1e-9) & (np.abs(e_pitch - m_p) <= sig * s_p + 1e-9 * scale)
        eligible[k] = ok
        if np.count_nonzero(ok) >= 2:
            rot_noise = float(_robust_sigma(e_theta[ok])[1])
            big = ok & (thA[k] >= np.median(thA[k][ok]))
            trans_noise = float(_robust_sigma(e_pitch[big])[1])
    n_eligible = int(np.count_nonzero(eligible))
    if n_eligible < 2:
        raise DegenerateMotionError(
            f"only {n_eligible} of {len(A)} candidate motions rotate between "
            f"{np.degrees(lo):g} and {np.degrees(hi):g} deg with consistent gripper and camera "
            f"motions (largest gripper rotation {np.degrees(thA.max(initial=0.0)):.3g} deg); at "
            "least 2 with non-parallel axes are needed: use pose pairs further apart in time"
        )
    return Candidates(thA, nA, axis_ok, eligible, wA, wB, rot_noise, trans_noise)


def pilot_x(A, B, wA, wB):
    """X by Park & Martin's two closed-form stages, or None when the motions do not determine it.

    Parameters
    ----------
    A, B : ndarray, shape (p, 4, 4)
        Motions.
    wA, wB : ndarray, shape (p, 3)
        Their rotation vectors (radians).

    Returns
    -------
    (R, t) or None
        ``R (3, 3)``: the polar factor of ``sum log(R_A) log(R_B)^T``; ``t (3,)``: the
        least-squares solution of ``(R_A - I) t = R t_B - t_A`` (input unit).  None when the
        rotation vectors span fewer than two directions or the translation system is singular
        (all axes parallel).
    """
    U, S, Vt = np.linalg.svd(wA.T @ wB)
    if not S[1] > 1e-12 * S[0]:
        return None
    R = U @ Vt
    if np.linalg.det(R) < 0:
        R = (U * np.array([1.0, 1.0, -1.0])) @ Vt
    D = A[:, :3, :3] - np.eye(3)
    N = np.einsum("kba,kbc->ac", D, D)
    lam = np.linalg.eigvalsh(N)
    if not lam[0] > 1e-9 * lam[-1]:
        return None
    h = np.einsum("kba,kb->a", D, B[:, :3, 3] @ R.T - A[:, :3, 3])
    return R, np.linalg.solve(N, h)


def residual_screen(A, B, cands: Candidates, cand, fraction, minimum):
    """Step 1b: the candidates most consistent with X from all of them.

    Parameters
    ----------
    A, B : ndarray, shape (m, 4, 4)
        Validated candidate motions.
    cands : Candidates
        Step 1's result; its ``pilot_rotation`` is set when the screening runs.
    cand : ndarray of int, shape (e,)
        The eligible candidates.
    fraction : float
        Share of them kept, in (0, 1].
    minimum : int
        Keep at least this many (all of them when there are fewer).

    Returns
    -------
    ndarray of int, shape (e',)
        The kept candidates, increasing.  All of ``cand`` when ``fraction`` is 1 or the
        candidates do not determine X (:func:`pilot_x`).

    Notes
    -----
    Under the pilot ``(R, t)`` a candidate's residuals are ``r_R = log(R_A) - R log(R_B)``
    (radians) and ``r_t = (R_A - I) t - R t_B + t_A`` (input unit); each norm is divided by
    its median over the candidates, and the candidates with the smallest sum of the two
    squares are kept.  The pilot's error is shared by all candidates, so the ranking is by
    each candidate's own noise: an estimate from the kept motions lies closer to the pilot,
    which uses every pair of the recording, than one from motions chosen by geometry alone.
    """
    n_keep = max(int(np.ceil(fraction * cand.size)), min(cand.size, minimum))
    if n_keep >= cand.size:
        return cand
    pilot = pilot_x(A[cand], B[cand], cands.rotvec_A[cand], cands.rotvec_B[cand])
    if pilot is None:
        return cand
    R, t = pilot
    cands.pilot_rotation = R
    r_rot = np.linalg.norm(cands.rotvec_A[cand] - cands.rotvec_B[cand] @ R.T, axis=1)
    D = A[cand, :3, :3] - np.eye(3)
    r_tr = np.linalg.norm(D @ t - B[cand, :3, 3] @ R.T + A[cand, :3, 3], axis=1)
    z = ((r_rot / max(float(np.median(r_rot)), 1e-300)) ** 2
         + (r_tr / max(float(np.median(r_tr)), 1e-300)) ** 2)
    return np.sort(cand[np.argpartition(z, n_keep - 1)[:n_keep]])


# --------------------------------------------------------------------------- steps 2 and 3
def codebook(axes, axis_ok, cand, k, n_fit, n_init, rng):
    """Step 2: k-means cells of the axes, fitted on a subsample of the eligible ones.

    Parameters
    ----------
    axes : ndarray, shape (m, 3)
        Unit rotation axes of all candidates.
    axis_ok : ndarray of bool, shape (m,)
        Candidates whose axis is defined (they get a cell).
    cand : ndarray of int, shape (e,)
        The eligible candidates, on a subsample of which the cells are fitted.
    k, n_fit, n_init : int
        Cells, largest subsample, k-means restarts.
    rng : numpy.random.Generator
        Draws the subsample and seeds k-means.

    Returns
    -------
    centers : ndarray, shape (c, 6)
        The cells' centres in the embedding of :func:`axis_embedding` (empty cells dropped).
    labels : ndarray of int, shape (m,)
        Every candidate's cell; -1 where ``axis_ok`` is False.
    """
    emb = axis_embedding(axes)
    fit_idx = cand if cand.size <= n_fit else rng.choice(cand, size=n_fit, replace=False)
    centers = _kmeans(emb[fit_idx], min(k, fit_idx.size), n_init, rng)
    labels = np.full(len(axes), -1, dtype=np.intp)
    labels[axis_ok] = _nearest(emb[axis_ok], centers)
    return centers, labels


def _kmeans(E, k, n_init, rng):
    """k-means centres (scikit-learn) of embeddings ``E (p, 6)``; empty cells dropped."""
    from sklearn.cluster import KMeans

    # No more cells than distinct axes (exact, repeated motions): scikit-learn would warn,
    # and silencing it takes the process's warning filters, which threads share.
    k = min(k, len(np.unique(E, axis=0)))
    km = KMeans(n_clusters=k, n_init=n_init, random_state=int(rng.integers(2 ** 31 - 1)),
                max_iter=100)
    km.fit(E)
    used = np.unique(km.labels_)
    return km.cluster_centers_[used]


def _nearest(E, centers, chunk=32768):
    """Index of the nearest centre (Euclidean in the embedding) for every row of ``E``.

    ``|e - c|^2 = |e|^2 - 2 e.c + |c|^2`` and ``|e|^2`` does not depend on the centre, so the
    argmin of ``|c|^2 - 2 e.c`` is the nearest centre; rows go in chunks so that the distance
    matrix stays a few MB whatever the number of candidates.
    """
    c2 = (centers * centers).sum(axis=1)
    out = np.empty(len(E), dtype=np.intp)
    for s in range(0, len(E), chunk):
        out[s:s + chunk] = np.argmin(c2[None, :] - 2.0 * (E[s:s + chunk] @ centers.T), axis=1)
    return out


def largest_per_cell(cand, cells, angles, r):
    """Step 3: the ``r`` largest rotations of every cell.

    Parameters
    ----------
    cand : ndarray of int, shape (e,)
        Candidate indices.
    cells, angles : ndarray, shape (e,)
        Their cells and rotation angles.
    r : int
        Members per cell.

    Returns
    -------
    ndarray of int, shape (p,)
        Indices into the candidates, cell by cell, each cell's by decreasing angle.
    """
    order = np.lexsort((-angles, cells))                 # by cell, then by decreasing angle
    c = cells[order]
    start = np.flatnonzero(np.r_[True, c[1:] != c[:-1]])
    rank = np.arange(len(order)) - np.repeat(start, np.diff(np.r_[start, len(order)]))
    return cand[order[rank < r]]


# --------------------------------------------------------------------------- step 4
class OpenPool:
    """The pool members a greedy selection may still choose, and what it has chosen.

    Choosing a member closes it, every member whose axis lies within ``min_separation``
    (radians) of its axis, with ``pose_pairs`` every member of a pose used ``max_uses``
    times, and with ``cells`` every member of a cell that holds ``per_cell`` choices.
    ``order`` holds the chosen indices and ``separation`` the angle of each chosen axis to
    the nearest earlier one (pi / 2 for the first).
    """

    def __init__(self, axes, open_, min_separation, pose_pairs, max_uses, cells=None, per_cell=None):
        self.axes = axes
        self.open = open_
        self.limit = np.sin(min_separation) ** 2
        self.nearest = np.full(len(axes), 1.0)   # sin^2 of the angle to the nearest chosen axis
        self.pose_pairs = pose_pairs
        self.max_uses = max_uses
        self.uses = None if pose_pairs is None else np.zeros(int(pose_pairs.max()) + 1, dtype=np.intp)
        self.cells, self.per_cell = cells, per_cell
        self.cell_count = None if cells is None else np.zeros(int(cells.max()) + 1, dtype=np.intp)
        self.order, self.separation = [], []

    def indices(self) -> np.ndarray:
        """The open members, ``(q,)`` indices into the pool."""
        return np.flatnonzero(self.open)

    def take(self, k: int) -> None:
        """Choose member ``k`` and close what it excludes."""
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
        if self.cells is not None:
            c = self.cells[k]
            self.cell_count[c] += 1
            if self.cell_count[c] >= self.per_cell:
                self.open &= self.cells != c


def greedy(criterion, pool: OpenPool, n_select: int):
    """Step 4: up to ``n_select`` greedy steps, each taking the best-scoring open member.

    Parameters
    ----------
    criterion
        ``scores(idx)`` of the open members ``idx`` (larger is better), ``add(k)``.
    pool : OpenPool
        The open members; updated in place.
    n_select : int
        Largest number of members chosen.

    Returns
    -------
    order : ndarray of int, shape (k,)
        Indices into the pool, in the order chosen.
    separation : ndarray, shape (k,)
        Angle (radians) of each chosen axis to the nearest earlier one (pi / 2 for the first).
    scores : ndarray, shape (k,)
        The winning score of each step.
    """
    scores = []
    # A loop over the chosen motions (tens), each step vectorised over the pool.
    for _ in range(n_select):
        idx = pool.indices()
        if idx.size == 0:
            break
        s = criterion.scores(idx)
        best = int(np.argmax(s))
        nxt = int(idx[best])
        scores.append(float(s[best]))
        criterion.add(nxt)
        pool.take(nxt)
    return np.asarray(pool.order, dtype=np.intp), np.asarray(pool.separation), np.asarray(scores)


# --------------------------------------------------------------------------- estimators
class AxisClusterSelector(MotionSelector):
    """The pipeline of the module docstring, as an estimator; subclasses give the criterion.

    Subclasses set the parameters ``random_state``, ``min_angle_deg``, ``max_angle_deg``,
    ``consistency_sigmas``, ``min_separation_deg``, ``max_pose_uses``, ``max_fit_samples``,
    ``n_init``, ``n_clusters``, ``pool_per_cluster`` and ``residual_fraction`` in
    ``__init__``, and implement
    ``_counts()`` -> ``(n_select, per_cell)`` (checked; ``per_cell`` None for no limit) and
    ``_criterion(A, B, candidates, pool)`` -> criterion over the pool members.  ``fit`` sets
    the attributes the subclasses document (``selected_``, ``labels_``, ...) and calls
    ``_finish(A, B, criterion, order, scores)`` for their own.
    """

    _min_clusters = 1

    def _get_support_mask(self):
        mask = np.zeros(len(self.eligible_mask_), dtype=bool)
        mask[self.selected_] = True
        return mask

    def _shared_params(self):
        """The checked shared parameters, angles in radians."""
        k = check_int("n_clusters", self.n_clusters, self._min_clusters)
        lo = check_float("min_angle_deg", self.min_angle_deg, 0.0, 180.0)
        hi = check_float("max_angle_deg", self.max_angle_deg, 0.0, 180.0)
        if not lo < hi:
            raise InvalidInputError(f"min_angle_deg ({lo:g}) must be below max_angle_deg ({hi:g})")
        sig = check_float("consistency_sigmas", self.consistency_sigmas, 0.0, np.inf)
        if sig <= 0:
            raise InvalidInputError(f"consistency_sigmas must be > 0, got {self.consistency_sigmas!r}")
        sep = check_float("min_separation_deg", self.min_separation_deg, 0.0, 90.0)
        return {
            "k": k, "lo": np.deg2rad(lo), "hi": np.deg2rad(hi), "sig": sig, "sep": np.deg2rad(sep),
            "uses": check_int("max_pose_uses", self.max_pose_uses, 1),
            "n_fit": check_int("max_fit_samples", self.max_fit_samples, k),
            "n_init": check_int("n_init", self.n_init, 1),
            "per_pool": check_int("pool_per_cluster", self.pool_per_cluster, 1),
            "fraction": _check_fraction("residual_fraction", self.residual_fraction),
        }

    def fit(self, A: ArrayLike, B: ArrayLike, pairs: ArrayLike | None = None):
        """Screen the candidates, cluster their rotation axes and choose motions greedily.

        Parameters
        ----------
        A : array_like, shape (m, 4, 4)
            Candidate gripper motions (``inv(G_j) G_i`` eye-in-hand), any length unit.
        B : array_like, shape (m, 4, 4)
            The corresponding camera motions (``C_j inv(C_i)``), same unit.
        pairs : array_like of int, shape (m, 2), optional
            The pose indices ``(i, j)`` each candidate was formed from (the third output of
            :func:`candidate_motions`).  Motions that share a pose share its measurement
            noise, which then does not average out, and the largest rotations of many cells
            tend to share the recording's extreme poses: with the pairs, no pose is used by
            more than ``max_pose_uses`` selected motions.  Without them, motions that are all
            pairs of a recording in cv2's order (as ``calibrate_hand_eye(select=...)`` forms
            them) are recognised (:func:`axxb_cv.selection._ransac.recording_pairs`).

        Returns
        -------
        self
        """
        self._fit(A, B, pairs)
        return self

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

    def _fit(self, A, B, pairs):
        """:meth:`fit`'s work; returns the validated float64 ``A, B``."""
        n_select, per_cell = self._counts()
        p = self._shared_params()
        A = as_transform_batch(A, "A")
        B = as_transform_batch(B, "B")
        if len(A) != len(B):
            raise InvalidInputError(
                f"A and B must have the same number of motions; got A: {len(A)}, B: {len(B)}")
        pp = pose_pairs(pairs, len(A)) if pairs is not None else recording_pairs(A, B)
        rng = np.random.default_rng(self.random_state)

        cands = screen(A, B, p["lo"], p["hi"], p["sig"])
        cand = residual_screen(A, B, cands, np.flatnonzero(cands.eligible), p["fraction"],
                               _KEEP_PER_SELECTED * n_select)
        centers, labels = codebook(cands.axes, cands.axis_ok, cand, p["k"], p["n_fit"], p["n_init"], rng)
        pool = largest_per_cell(cand, labels[cand], cands.angles[cand], p["per_pool"])
        criterion = self._criterion(A, B, cands, pool)
        open_pool = OpenPool(cands.axes[pool], criterion.usable.copy(), p["sep"],
                             None if pp is None else pp[pool], p["uses"],
                             None if per_cell is None else labels[pool], per_cell)
        order, separation, scores = greedy(criterion, open_pool, n_select)
        if order.size < 2:
            raise DegenerateMotionError(self._too_few_message(
                cands.axes[cand], cands.axes[pool[order[0]]] if order.size else None, p["sep"], p["uses"]))
        self.selected_ = pool[order]
        self.separation_deg_ = np.degrees(separation)
        self.pairs_ = pp
        self.labels_ = labels
        self.cluster_centers_ = embedding_to_axes(centers)
        self.n_clusters_ = len(centers)
        self.eligible_mask_ = cands.eligible
        self.consistent_mask_ = np.zeros(len(A), dtype=bool)
        self.consistent_mask_[cand] = True
        self.rotation_angles_deg_ = np.degrees(cands.angles)
        self.noise_ = np.array([cands.rotation_noise, cands.translation_noise])
        self._finish(A, B, criterion, order, scores)
        return A, B

    def _finish(self, A, B, criterion, order, scores):
        """Set the subclass's own fitted attributes from the criterion, the pool members
        chosen (``order``, indices into the criterion's arrays) and their scores."""

    @staticmethod
    def _too_few_message(axes, first, sep, max_uses):
        """Why no second motion could be chosen: parallel axes, or the pose limit."""
        if first is not None:
            spread = float(np.degrees(np.arcsin(np.sqrt(np.max(1.0 - np.clip((axes @ first) ** 2, 0.0, 1.0))))))
            if spread < np.degrees(sep):
                return (
                    f"all rotation axes of the {len(axes)} eligible candidate motions are within "
                    f"{spread:.2g} deg of one line (min_separation_deg={np.degrees(sep):g}): the "
                    "rotation about that axis and the translation along it are undetermined; no "
                    "second one can be selected; add motions about an axis at least 30 deg away"
                )
        return (
            f"no two eligible candidate motions with axes at least {np.degrees(sep):g} deg apart "
            f"use disjoint poses (max_pose_uses={max_uses}): no second one can be selected; "
            "allow more uses of a pose, or record more poses"
        )
