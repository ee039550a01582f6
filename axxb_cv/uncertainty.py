"""The covariance of a calibrated X, for every method.

Convention: the covariance is that of the *right perturbation* ``X_hat = X exp(xi)``,
``xi = [omega, v]`` (rotation first, as in the README): ``omega`` a rotation vector in radians in X's
source (camera) frame, ``v`` in the input's length unit, ``t_hat = t_X + R_X v`` to first order.

How.  The maximum-likelihood solver reports its own covariance, the inverse Fisher information
of the absolute poses (``extras["covariance"]``); it is only rescaled here.  For
every other method the covariance is the first-order (Gauss-Newton) one of the SE(3) residuals
of the motions at the solution,

``e_k = [log(R_X^T R_A^T R_X R_B), (R_A - I) t_X + t_A - R_X t_B]``,

but *not* with the motions taken as independent.  With all pairs ``i < j`` every pose enters
``n - 1`` motions, and even consecutive motions share a pose, so their errors are correlated;
``sigma^2 (J^T J)^-1`` over the pairs is then wrong (over all pairs of 20 poses it is several
times too small).  Instead the noise is put where it is made, on the measured camera poses:
``R_Ci -> exp(hat(w_i)) R_Ci``, ``t_Ci -> t_Ci + n_i`` with isotropic ``w_i ~ N(0, s_w^2 I)``,
``n_i ~ N(0, s_n^2 I)``, independent between poses; ``e_k`` depends linearly on the noise of its
two poses, and the estimate linearly on every ``e_k``, so its covariance is
``sum_i B_i Sigma B_i^T`` with ``B_i`` the influence of pose ``i`` summed over its motions.
This replaces the heuristic of an "effective number of independent motions" (``n - 1`` instead
of ``n (n - 1) / 2``), which cannot describe consecutive pairs or explicit pair lists.

Computation without the motions.  The Jacobians are taken at consistent data (``R_X^T R_A^T
R_X R_B = I``, so ``J_r^-1`` of the rotation residual is ``I``; the difference is of the order
of the residual angles: on the noisy scenes of the benchmarks the standard deviations move by
less than 0.6 %).  Then every block of ``J_k``, ``L_ik``, ``L_jk`` is a product of factors of the
motion's two poses, and all the estimator needs are sums over the pairs of products of two
blocks: the normal matrices ``sum_k J_k^T J_k`` and, per pose ``p``, ``P_p = sum_{k ni p}
J_k^T L_kp``.  Expanded, each is a sum over ``p`` of ``p``'s own factors times *partner sums*,
sums over the poses paired with ``p`` of a few per-pose features (``R_C``, ``hat(t_C) R_C``,
``R_G R_X R_C`` of the second poses of ``p``'s motions; ``u = R_C^T t_C``, ``u u^T``, ``R_G``,
``R_C``, ``R_G (x) u`` of the first poses), :func:`_pair_sums`.  Over all pairs ``i < j`` the
partner sums are prefix sums over the poses, over a pair list sparse adjacency products.  So
the cost is O(n) in the number of poses and the memory O(n), where the motions themselves take
O(n^2), plus one O(m) pass, in bounded blocks, for the sums of squared residuals
(:func:`axxb_cv._residuals.residual_blocks`), never forming the motions themselves.

The estimator is idealised by its structure: rotation from the rotation residuals alone and
then translation given the rotation, for the methods that solve in that order (Tsai, Park,
Horaud, Shiu-Ahmad, Chou-Kamel, the separable Kronecker method, the batch method), and
rotation and translation jointly (each block weighted by the inverse mean square of its
residuals) for the others.  It is not each method's exact algebra, but the closed forms are
consistent estimators whose first-order errors are close to those of these least-squares
problems.  ``s_w`` and ``s_n`` are estimated from the residuals, with the degrees of freedom the
fit takes accounted for exactly (to first order), including the correlations.

Validation (``tests/test_covariance.py``, 200 recordings of one 12-pose scene with fresh
noise): predicted / empirical standard deviations of the six components are 0.93-1.02 for
Park on all pairs, 0.91-1.05 on consecutive pairs and 0.94-1.03 for maximum likelihood, where
the independent-motion formula gives 0.33-0.40 on all pairs (0.81-0.97 with ``n - 1``
effective motions).  For the joint methods the idealisation is coarser (Horaud-Dornaika's eq.
34 with its default weights: 0.77-1.01).

Robot errors are not modelled separately: they are attributed to the camera poses (the
residuals measure their sum).  Reliable for moderate noise (first order) and well-conditioned
motions; on near-degenerate data it is as uncertain as the data.

An estimated camera scale (``estimate_scale=True``: the camera measures ``lambda`` times the
robot's lengths) is a seventh parameter of the joint estimator: with the camera's translations
divided by the estimate ``lambda_hat`` the translation residual is ``(R_A - I) t_X + t_A - mu
R_X t_B``, ``mu = lambda_hat / lambda`` (1 at the solution), whose column ``-R_X t_B`` and its
pair sums with the pose influences extend ``N`` and ``P`` (:func:`_scale_pair_sums`).  X's
covariance is then marginalised over the scale, and the scale gets a standard error that
sees the shared poses (:func:`scale_covariance`), where the least squares of independent
motions is too small on all pairs, increasingly so with more poses.
"""
from __future__ import annotations

import numpy as np

from . import geometry as geo
from ._motions import PoseMotions
from .registry import get_method
from ._residuals import residual_blocks

__all__ = ["covariance", "scale_covariance", "motion_covariance", "MAX_COVARIANCE_MOTIONS"]


def _separable(method: str) -> bool:
    """The method estimates the rotation from the rotations alone, then the translation given it."""
    return get_method(method).separable

#: The default ``max_motions``: None, every motion (their sums are formed from per-pose
#: features, module notes, so no subsample is needed to bound time or memory).
MAX_COVARIANCE_MOTIONS = None

# Residual mean squares below this (rad^2, normalised length^2) count as noise-free data.
_TINY = 1e-30


def covariance(motions: PoseMotions, X: np.ndarray, method: str, extras: dict | None = None,
               *, noise=None, max_motions: int | None = MAX_COVARIANCE_MOTIONS) -> np.ndarray:
    """Covariance (6, 6) of X's right perturbation ``xi = [omega, v]``, input length unit.

    Parameters
    ----------
    motions : PoseMotions
        The motions X was estimated from.
    X : ndarray, shape (4, 4)
        The estimate, translation in the input's length unit.
    method : str
        The lower-case method name; selects the estimator structure (module docstring).
    extras : dict, optional
        The solver's extras; a ``"covariance"`` entry (the maximum-likelihood solver's, in the
        input's unit) is used as it is.
    noise : tuple of float, optional
        ``(s_w (rad), s_n (input length unit))``, the camera noise levels, when known; default
        estimated from the residuals.
    max_motions : int, optional
        Motions used at most: None (default) uses every pair; a number below the number of
        motions uses a fixed pseudo-random subsample of that many pairs (the information of
        the poses is then nearly the same, since each pose still enters many motions).

    Returns
    -------
    ndarray, shape (6, 6)
        Symmetric positive semi-definite; rows/columns ``[omega (rad), v (length)]``.
    """
    s = motions.length_scale
    if extras and "covariance" in extras:
        # The solver's own (maximum likelihood), already in the input's unit.
        cov = np.asarray(extras["covariance"], dtype=float)
        return 0.5 * (cov + cov.T)
    else:
        Xn = np.array(X, dtype=float, copy=True)
        Xn[:3, 3] /= s
        levels = None if noise is None else (float(noise[0]), float(noise[1]) / s)
        cov = motion_covariance(motions, Xn, separable=_separable(method),
                                noise=levels, max_motions=max_motions)
    return _to_input_unit(cov, s)


def scale_covariance(motions: PoseMotions, X: np.ndarray, method: str, scale: float, *,
                     noise=None, max_motions: int | None = MAX_COVARIANCE_MOTIONS) -> np.ndarray:
    """Joint covariance (7, 7) of X's ``xi = [omega, v]`` and an estimated camera scale.

    Parameters
    ----------
    motions : PoseMotions
        The motions with the camera's translations already divided by ``scale`` (so that X
        fits them): the robot's length unit throughout.
    X : ndarray, shape (4, 4)
        The estimate, translation in the robot's length unit.
    method : str
        The lower-case method name.  The scale enters the joint estimator (module notes);
        the methods that estimate a scale (Andreff's scaled form) are joint.
    scale : float
        The estimate ``lambda_hat`` (the camera's length unit per the robot's,
        ``t_eye = lambda t_true``).
    noise : tuple of float, optional
        ``(s_w (rad), s_n (robot's length unit))``; default estimated from the residuals.
    max_motions : int, optional
        As for :func:`covariance`.

    Returns
    -------
    ndarray, shape (7, 7)
        Rows/columns ``[omega (rad), v (length), lambda (camera unit per robot unit)]``:
        ``[:6, :6]`` is X's covariance marginalised over the scale, ``[6, 6]`` the variance of
        ``lambda``.
    """
    s = motions.length_scale
    Xn = np.array(X, dtype=float, copy=True)
    Xn[:3, 3] /= s
    levels = None if noise is None else (float(noise[0]), float(noise[1]) / s)
    cov = motion_covariance(motions, Xn, separable=_separable(method), noise=levels,
                            max_motions=max_motions, scale=True)
    # The seventh parameter is mu = lambda_hat / lambda, so d lambda = -lambda_hat d mu.
    D = np.ones(7)
    D[3:6] = s
    D[6] = -float(scale)
    out = cov * D[:, None] * D[None, :]
    return 0.5 * (out + out.T)


def _to_input_unit(cov: np.ndarray, s: float) -> np.ndarray:
    out = np.array(cov, dtype=float, copy=True)
    out[3:, :] *= s
    out[:, 3:] *= s
    return 0.5 * (out + out.T)


def _pairs(motions: PoseMotions, max_motions: int | None):
    """The pair indices ``(i, j)`` used: None for all of them (``motions.pairs``), or a
    fixed subsample ``(max_motions, 2)``."""
    n = motions.n_poses
    m = motions.n_motions
    if max_motions is None or m <= max_motions:
        return None
    rng = np.random.default_rng(0)  # fixed: the same motions give the same covariance
    if motions.pairs.dense:
        i = rng.integers(0, n, size=max_motions)
        j = (i + rng.integers(1, n, size=max_motions)) % n
        return np.stack([np.minimum(i, j), np.maximum(i, j)], axis=1)
    keep = np.sort(rng.choice(m, size=max_motions, replace=False))
    return np.stack([motions.pairs.i[keep], motions.pairs.j[keep]], axis=1)


# Levi-Civita symbol: hat(u)[a, b] = -sum_c _EPS[a, b, c] u[c].
_EPS = np.zeros((3, 3, 3))
_EPS[0, 1, 2] = _EPS[1, 2, 0] = _EPS[2, 0, 1] = 1.0
_EPS[0, 2, 1] = _EPS[2, 1, 0] = _EPS[1, 0, 2] = -1.0


class _Partners:
    """Partner sums over the pairs: ``first(F)[p] = sum_{(p, j)} F[j]`` (``p`` the first pose of
    the motion, ``A = inv(G_j) G_p``) and ``second(F)[p] = sum_{(i, p)} F[i]``.

    Over all pairs ``i < j`` they are suffix and prefix sums over the poses; over a pair list,
    products with the sparse adjacency matrix (repeated pairs count repeatedly).
    """

    def __init__(self, n: int, i=None, j=None):
        self.n = n
        self.dense = i is None
        if self.dense:
            self.first_count = np.arange(n - 1, -1, -1, dtype=float)   # pairs (p, j > p)
            self.second_count = np.arange(n, dtype=float)               # pairs (i < p, p)
            self.n_pairs = n * (n - 1) // 2
        else:
            from scipy.sparse import csr_matrix
            i = np.asarray(i, dtype=np.intp)
            j = np.asarray(j, dtype=np.intp)
            self.adj = csr_matrix((np.ones(len(i)), (i, j)), shape=(n, n))   # row p: partners j
            self.adj_t = self.adj.T.tocsr()                                   # row p: partners i
            self.first_count = np.bincount(i, minlength=n).astype(float)
            self.second_count = np.bincount(j, minlength=n).astype(float)
            self.n_pairs = len(i)

    def first(self, F: np.ndarray) -> np.ndarray:
        """``out[p] = sum over the motions (p, j) of F[j]``, ``F (n, ...)``."""
        flat = F.reshape(self.n, -1)
        if self.dense:
            # sum_{j > p}: an exclusive suffix sum (a reversed prefix sum, not total - prefix,
            # which would cancel for the last poses)
            out = np.cumsum(flat[::-1], axis=0)[::-1] - flat
        else:
            out = self.adj @ flat
        return out.reshape(F.shape)

    def second(self, F: np.ndarray) -> np.ndarray:
        """``out[p] = sum over the motions (i, p) of F[i]``."""
        flat = F.reshape(self.n, -1)
        if self.dense:
            out = np.cumsum(flat, axis=0) - flat            # exclusive prefix sum
        else:
            out = self.adj_t @ flat
        return out.reshape(F.shape)


def _pair_sums(G, C, X, partners: _Partners):
    """The pair sums of the estimator: ``N (2, 6, 6)`` and ``P (n, 2, 6, 6)``.

    With the residual ``e_k = [log(R_X^T R_A^T R_X R_B), (R_A - I) t_X + t_A - R_X t_B]`` of
    the motion ``k = (i, j)`` (review eq. 3; ``R_A = R_Gj^T R_Gi``, ``R_B = R_Cj R_Ci^T``,
    ``t_B = t_Cj - R_Cj u_i``, ``u = R_C^T t_C``) and its Jacobians at consistent data
    (``J_r^-1 = I``, ``R_X^T R_A^T R_X R_B = I``)

    - in ``xi``: ``J = [[R_B^T - I, 0], [R_X hat(t_B), (R_A - I) R_X]]``,
    - in the noise ``nu_i = [w_i, n_i]`` of its first pose: ``L_i = [[-I, 0], [R_X R_B
      hat(t_Ci), R_X R_B]]``,
    - in that of its second pose: ``L_j = [[R_B^T, 0], [-R_X hat(l), -R_X]]``, ``l = R_B t_Ci =
      R_Cj u_i``,

    ``N[r] = sum_k J_k[r]^T J_k[r]`` and ``P[p, r] = sum_{k ni p} J_k[r]^T L_kp[r]`` over the
    rotation (``r = 0``) or translation (``r = 1``) rows of the blocks.  Every product is
    expanded into per-pose factors of pose ``p`` times partner sums (:class:`_Partners`) of
    per-pose features of the other pose: ``R_C``, ``hat(t_C) R_C`` and ``R_G R_X R_C`` of the
    partners ``j`` of a first pose, ``u``, ``u u^T``, ``R_G``, ``R_C`` and ``R_G (x) u`` of the
    partners ``i`` of a second pose.  The comments give each expansion.
    """
    R = X[:3, :3]
    Rt = R.T
    n = len(G)
    I3 = np.eye(3)
    RG, RC, tC = G[:, :3, :3], C[:, :3, :3], C[:, :3, 3]
    RCt = np.swapaxes(RC, 1, 2)
    RGt = np.swapaxes(RG, 1, 2)
    u = np.einsum("nab,nb->na", RCt, tC)
    M = RG @ R @ RC                                   # R_G R_X R_C per pose (the loop's rotation)
    hat_tC = geo.hat(tC)
    a = partners.first_count[:, None, None]           # motions with p first
    b = partners.second_count[:, None, None]          # motions with p second

    # Partner sums (features of the partners j of a first pose p, of the partners i of a second).
    first = partners.first(np.concatenate([RC, hat_tC @ RC, M], axis=1))       # (n, 9, 3)
    F2, F1, F3 = first[:, 0:3], first[:, 3:6], first[:, 6:9]  # sum R_Cj, hat(t_Cj) R_Cj, M_j
    second = partners.second(np.concatenate(
        [u, np.einsum("na,nb->nab", u, u).reshape(n, 9), RG.reshape(n, 9), RC.reshape(n, 9),
         np.einsum("nba,ne->nbae", RG, u).reshape(n, 27)], axis=1))
    U1 = second[:, 0:3]                                   # sum u_i
    UU = second[:, 3:12].reshape(n, 3, 3)                 # sum u_i u_i^T
    F5 = second[:, 12:21].reshape(n, 3, 3)                # sum R_Gi
    F6 = second[:, 21:30].reshape(n, 3, 3)                # sum R_Ci
    F4 = second[:, 30:57].reshape(n, 3, 3, 3)             # sum R_Gi[b, a] u_i[e]

    P = np.zeros((n, 2, 6, 6))
    # Rotation rows: J^T L = (R_B - I) (-I) = I - R_Cj R_Cp^T with p first, (R_B - I) R_B^T =
    # I - R_Ci R_Cp^T with p second.
    P[:, 0, :3, :3] = (a + b) * I3 - (F2 + F6) @ RCt

    # Translation rows, p first (partners j): L_i = R_X R_Cj K_p, K_p = R_Cp^T [hat(t_Cp), I].
    K = np.concatenate([RCt @ hat_tC, RCt], axis=2)                              # (n, 3, 6)
    # Top rows of J^T are -hat(t_B) R_X^T, so J^T L_i = -hat(t_B) R_Cj K_p, and hat(t_B) R_Cj
    # = hat(t_Cj) R_Cj - R_Cj hat(u_p) (t_B = t_Cj - R_Cj u_p): summed over j, F1 - F2 hat(u_p).
    hat_u = geo.hat(u)
    P[:, 1, :3, :] = -(F1 - F2 @ hat_u) @ K
    # Bottom rows: R_X^T (R_A^T - I) R_X R_Cj K_p with R_A^T = R_Gp^T R_Gj, summed over j
    # R_X^T (R_Gp^T F3 - R_X F2) K_p.
    P[:, 1, 3:, :] = Rt @ (RGt @ F3 - R @ F2) @ K

    # p second (partners i): L_j = -R_X [hat(l_i), I], l_i = R_Cp u_i, t_B = t_Cp - l_i.
    # Top rows: sum_i hat(t_B) [hat(l_i), I]; sum_i hat(t_Cp - l_i) hat(l_i) = hat(t_Cp)
    # hat(sum l) - sum (l l^T - |l|^2 I), with sum l = R_Cp U1 and sum l l^T = R_Cp UU R_Cp^T.
    L1 = np.einsum("nab,nb->na", RC, U1)
    hat_L1 = geo.hat(L1)
    trace_UU = np.trace(UU, axis1=1, axis2=2)[:, None, None]
    P[:, 1, :3, :3] += hat_tC @ hat_L1 - RC @ UU @ RCt + trace_UU * I3
    P[:, 1, :3, 3:] += b * hat_tC - hat_L1
    # Bottom rows: -sum_i R_X^T (R_Gi^T R_Gp - I) R_X [hat(l_i), I], with R_Gp R_X hat(l_i) =
    # M_p hat(u_i) R_Cp^T: the first block is -R_X^T Z_p R_Cp^T + hat(R_Cp U1) with Z_p = sum_i
    # R_Gi^T M_p hat(u_i), the second -R_X^T F5^T R_Gp R_X + b I.
    Z = -np.einsum("nbae,nbc,cde->nad", F4, M, _EPS)
    P[:, 1, 3:, :3] += -Rt @ Z @ RCt + hat_L1
    P[:, 1, 3:, 3:] += -Rt @ np.swapaxes(F5, 1, 2) @ RG @ R + b * I3

    m = float(partners.n_pairs)
    N = np.zeros((2, 6, 6))
    # sum_k (2 I - R_B - R_B^T), sum_k R_B = sum_p F2_p R_Cp^T.
    Q = np.einsum("nab,ncb->ac", F2, RC)
    N[0, :3, :3] = 2.0 * m * I3 - Q - Q.T
    # sum_k hat(t_B)^T hat(t_B) = tr(T2) I - T2, T2 = sum_k t_B t_B^T, over p second:
    # sum_i (t_Cp - l_i)(t_Cp - l_i)^T.
    T2 = (np.einsum("n,na,nb->ab", b[:, 0, 0], tC, tC) - np.einsum("na,nb->ab", tC, L1)
          - np.einsum("na,nb->ab", L1, tC) + np.einsum("nab,nbc,ndc->ad", RC, UU, RC))
    N[1, :3, :3] = np.trace(T2) * I3 - T2
    # sum_k hat(t_B)^T R_X^T (R_A - I) R_X = -sum_k hat(t_B) R_X^T (R_A - I) R_X, R_A = R_Gp^T
    # R_Gi over p second: sum_i = hat(t_Cp) R_X^T R_Gp^T F5 R_X - b hat(t_Cp) - R_Cp Y_p R_X +
    # hat(R_Cp U1) with Y_p = sum_i hat(u_i) M_p^T R_Gi.
    Y = -np.einsum("ace,nbc,nbde->nad", _EPS, M, F4)
    cross = (hat_tC @ Rt @ RGt @ F5 @ R - b * hat_tC - RC @ Y @ R + hat_L1).sum(axis=0)
    N[1, :3, 3:] = -cross
    N[1, 3:, :3] = -cross.T
    # R_X^T sum_k (2 I - R_A - R_A^T) R_X, sum_k R_A = sum_p R_Gp^T F5_p.
    QA = (RGt @ F5).sum(axis=0)
    N[1, 3:, 3:] = Rt @ (2.0 * m * I3 - QA - QA.T) @ R
    return N, P


def _scale_pair_sums(G, C, X, partners: _Partners):
    """The scale's rows of the estimator's pair sums: ``n (7,)`` and ``p (n, 6)``.

    The translation residual's column of ``mu`` is ``j_k = -R_X t_B`` (no rotation rows), so
    ``n[:6] = sum_k J_k^T j_k`` (only ``v``: ``hat(t_B)^T t_B = 0``), ``n[6] = sum_k |t_B|^2``,
    and ``p[p] = sum_{k ni p} j_k^T L_kp`` over the translation rows of the influences of
    :func:`_pair_sums` (whose notation this follows).

    Returns
    -------
    n : ndarray, shape (7,)
        The new column of ``N[trans]``.
    p : ndarray, shape (n, 6)
        The new row of ``P[:, trans]``.
    """
    R = X[:3, :3]
    n = len(G)
    RG, RC, tC = G[:, :3, :3], C[:, :3, :3], C[:, :3, 3]
    RCt = np.swapaxes(RC, 1, 2)
    u = np.einsum("nab,nb->na", RCt, tC)
    M = RG @ R @ RC
    a = partners.first_count[:, None]
    b = partners.second_count[:, None]
    U1f = partners.first(u)                               # sum over partners j of a first pose
    second = partners.second(np.concatenate(
        [u, np.einsum("na,nb->nab", u, u).reshape(n, 9), RG.reshape(n, 9),
         np.einsum("nba,ne->nbae", RG, u).reshape(n, 27)], axis=1))
    U1 = second[:, 0:3]                                   # sum u_i
    UU = second[:, 3:12].reshape(n, 3, 3)                 # sum u_i u_i^T
    F5 = second[:, 12:21].reshape(n, 3, 3)                # sum R_Gi
    F4 = second[:, 21:48].reshape(n, 3, 3, 3)             # sum R_Gi[b, a] u_i[e]
    L1 = np.einsum("nab,nb->na", RC, U1)                  # sum l_i = R_Cp sum u_i

    out_n = np.zeros(7)
    # Over p second (partners i): t_B = t_Cp - l_i, R_A^T = R_Gi^T R_Gp.
    #   sum t_B = b t_Cp - L1;  sum R_A^T R_X t_B = F5^T R_Gp R_X t_Cp - sum_i R_Gi^T M_p u_i.
    sum_tB = (b * tC - L1).sum(axis=0)
    RXtC = np.einsum("nab,nb->na", RG @ R, tC)
    sum_RAt = (np.einsum("nba,nb->na", F5, RXtC) - np.einsum("nbae,nbe->na", F4, M)).sum(axis=0)
    # n[3:6] = -R_X^T sum (R_A^T - I) R_X t_B
    out_n[3:6] = -R.T @ (sum_RAt - R @ sum_tB)
    trace_UU = np.trace(UU, axis1=1, axis2=2)
    out_n[6] = float(np.sum(b[:, 0] * np.einsum("na,na->n", tC, tC)) - 2.0 * np.sum(tC * L1)
                     + np.sum(trace_UU))

    # p first (partners j): j^T L_i = -t_B^T R_Cj K_p = -(u_j - u_p)^T K_p.
    K = np.concatenate([RCt @ geo.hat(tC), RCt], axis=2)                        # (n, 3, 6)
    out_p = -np.einsum("na,nab->nb", U1f - a * u, K)
    # p second (partners i): j^T L_j = t_B^T [hat(l_i), I] = [(t_Cp x l_i)^T, (t_Cp - l_i)^T].
    out_p[:, :3] += np.cross(tC, L1)
    out_p[:, 3:] += b * tC - L1
    return out_n, out_p


def _with_scale(N, P, G, C, X, partners):
    """``N (2, 7, 7)`` and ``P (n, 2, 7, 6)``: the sums of :func:`_pair_sums` with the scale's
    row and column (:func:`_scale_pair_sums`; the rotation rows do not depend on it)."""
    n_col, p_row = _scale_pair_sums(G, C, X, partners)
    N7 = np.zeros((2, 7, 7))
    N7[:, :6, :6] = N
    N7[1, :, 6] = N7[1, 6, :] = n_col
    P7 = np.zeros((P.shape[0], 2, 7, 6))
    P7[:, :, :6, :] = P
    P7[:, 1, 6, :] = p_row
    return N7, P7


def _influences(N, P, ms, separable):
    """``B (n, 6, 6)``: the estimate's first-order change with the noise ``nu_p`` of each pose.

    ``xi_hat = sum_k Phi_k e_k`` with ``e_k = L_ik nu_i + L_jk nu_j``, so ``B_p = sum_{k ni p}
    Phi_k L_kp``; ``Phi_k`` is linear in ``J_k^T``, so ``B_p`` is a product of the normal
    matrices' inverses with ``P_p``:

    - joint (Gauss-Newton, each block weighted by the inverse mean square ``ms`` of its
      residuals): ``B_p = -H^-1 (P_p[rot] / ms_r + P_p[trans] / ms_t)``, ``H = N[rot] / ms_r +
      N[trans] / ms_t``;
    - separable: ``omega`` from the rotation rows alone, ``B^w_p = -H_rr^-1 P_p[rot][:3]``,
      then ``v`` given it, ``B^v_p = -K B^w_p - H_vv^-1 P_p[trans][3:]`` with ``H_rr = N[rot][:3,
      :3]``, ``H_vv = N[trans][3:, 3:]`` and ``K = H_vv^-1 N[trans][3:, :3]`` (the rotation's
      error carried into the translation).
    """
    # The small inverses applied per pose by einsum (no (6, 6 n) BLAS product: see
    # axxb_cv.solvers._common.row_block on threaded products of thin matrices).
    if not separable:
        H_inv = np.linalg.inv(N[0] / ms[0] + N[1] / ms[1])
        return -np.einsum("ab,pbi->pai", H_inv, P[:, 0] / ms[0] + P[:, 1] / ms[1])
    Hrr, Hvv, Cvw = N[0, :3, :3], N[1, 3:, 3:], N[1, 3:, :3]
    Bw = -np.einsum("ab,pbi->pai", np.linalg.inv(Hrr), P[:, 0, :3, :])
    Bv = -np.einsum("ab,pbi->pai", np.linalg.inv(Hvv),
                    np.einsum("ab,pbi->pai", Cvw, Bw) + P[:, 1, 3:, :])
    return np.concatenate([Bw, Bv], axis=1)


def motion_covariance(motions: PoseMotions, X: np.ndarray, *, separable: bool, noise=None,
                      max_motions: int | None = MAX_COVARIANCE_MOTIONS, scale: bool = False) -> np.ndarray:
    """Covariance (6, 6) of ``xi`` in normalised units, from the motions (module docstring).

    ``cov = s_w^2 sum_p B_p D_w B_p^T + s_n^2 sum_p B_p D_n B_p^T`` (``D_w``, ``D_n`` the
    selectors of the noise's rotation and translation parts, :func:`_influences` for ``B``).

    Parameters
    ----------
    motions : PoseMotions
    X : ndarray, shape (4, 4)
        Translation in the normalised length unit.
    separable : bool
        Rotation first then translation (True), or jointly.
    noise : tuple of float, optional
        ``(s_w (rad), s_n (normalised length))``; default estimated from the residuals.
    max_motions : int, optional
        None: all motions; else at most this many (a fixed subsample, :func:`covariance`).
    scale : bool, default False
        Add the camera's scale ``mu`` as a seventh parameter of the joint estimator (module
        notes; ``motions`` then hold the camera's translations divided by its estimate).

    Returns
    -------
    ndarray, shape (6, 6), or (7, 7) with ``scale``
        The last row and column then those of ``mu`` (unitless, 1 at the estimate).
    """
    # The input's own frames (only scaled), not the centred ones: the noise model is that of
    # the measured camera poses, whose translation error is that of the target origin.
    G, C = motions.poses(centred=False)
    n = len(G)
    ij = _pairs(motions, max_motions)
    if ij is not None:
        partners, m = _Partners(n, ij[:, 0], ij[:, 1]), len(ij)
    elif motions.pairs.dense:
        partners, m = _Partners(n), motions.n_motions
    else:
        partners, m = _Partners(n, motions.pairs.i, motions.pairs.j), motions.n_motions
    # Sums of squared residuals per block (rotation rad^2, translation length^2), exact.
    # (einsum, not a BLAS dot: a threaded ddot per block costs more than the block itself.)
    observed = np.zeros(2)
    for angle, trans in residual_blocks(motions, X, ij):
        observed += (np.einsum("k,k->", angle, angle), np.einsum("k,k->", trans, trans))
    ms = np.maximum(observed / (3.0 * max(m, 1)), _TINY)
    N, P = _pair_sums(G, C, X, partners)
    if scale:
        if separable:
            raise ValueError("a scale is estimated by the joint estimator only")
        N, P = _with_scale(N, P, G, C, X, partners)
    B = _influences(N, P, ms, separable)
    covs = [np.einsum("pai,pbi->ab", B[:, :, sl], B[:, :, sl])
            for sl in (slice(0, 3), slice(3, 6))]
    if noise is not None:
        var = np.array([noise[0] ** 2, noise[1] ** 2])
    elif np.all(observed <= _TINY * m):
        var = np.zeros(2)
    else:
        # sum over the motions of |t_Ci|^2 of their first pose (the lever arm of its rotation noise)
        lever = float(np.einsum("n,nc,nc->", partners.first_count, C[:, :3, 3], C[:, :3, 3]))
        var = _noise_variances(observed, m, lever, N, P, B, covs)
    cov = var[0] * covs[0] + var[1] * covs[1]
    return 0.5 * (cov + cov.T)


def _noise_variances(observed, m, lever, N, P, B, covs):
    """``(s_w^2, s_n^2)`` matching the observed residual sums of squares of each block.

    After the fit ``e_fit = (I + J Phi) e`` to first order; per block ``b`` (rotation rows,
    translation rows) its expected sum of squares is linear in the two variances:
    ``tr(S_b Sigma_e) + 2 tr(S_b J Phi Sigma_e S_b) + tr(Cov_xi J^T S_b J)``, where
    ``Phi Sigma_e`` (the covariance of the estimate with each residual) is ``sum_p B_p Sigma
    L_kp^T`` over the motion's two poses.  Per noise part ``d`` (selector ``D_d``) the three
    terms are

    - own: ``sum_k sum_{p in k} |L_kp[b] D_d|_F^2``: 6 per motion for the blocks' own part
      (rotation rows and rotation noise, translation rows and translation noise), ``4 |t_Ci|^2``
      per motion for the lever arm of the first pose's rotation noise on the translation rows
      (``|R_X R_B hat(t_Ci)|^2 + |R_X hat(R_B t_Ci)|^2``), 0 for the rotation rows'
      translation noise; ``lever = sum_k |t_Ci|^2``;
    - mixed: ``sum_p tr(B_p D_d P_p[b]^T)``;
    - spread: ``tr(Cov_xi,d N[b])``.

    Non-negative least squares on the 2x2 system (:func:`_nnls2`).
    """
    own = np.array([[6.0 * m, 0.0], [4.0 * lever, 6.0 * m]])
    D = (slice(0, 3), slice(3, 6))
    M = np.zeros((2, 2))
    for d in range(2):
        for b in range(2):
            mixed = float(np.einsum("pai,pai->", B[:, :, D[d]], P[:, b, :, D[d]]))
            M[b, d] = own[b, d] + 2.0 * mixed + float(np.sum(covs[d] * N[b]))
    return _nnls2(M, observed)


def _nnls2(M: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``argmin |M x - b|`` over ``x >= 0`` for a (2, 2) system, exactly.

    The cost is convex, so its minimum over the quadrant is the unconstrained one when that is
    feasible, else the best of the minima on the two edges (and the corner): four candidates.
    (What :func:`scipy.optimize.nnls` finds, without importing scipy.optimize, a sixth of a
    second on the first covariance of a process.)
    """
    candidates = [np.zeros(2)]
    for k in range(2):
        col = M[:, k]
        norm = float(col @ col)
        if norm > 0:
            x = np.zeros(2)
            x[k] = max(float(col @ b) / norm, 0.0)
            candidates.append(x)
    x = np.linalg.lstsq(M, b, rcond=None)[0]
    if np.all(x >= 0):
        candidates.append(x)
    return min(candidates, key=lambda x: float(np.sum((M @ x - b) ** 2)))
