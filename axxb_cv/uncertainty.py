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
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import nnls

from . import geometry as geo
from .motions import PoseMotions
from .registry import get_method

__all__ = ["covariance", "motion_covariance", "MAX_COVARIANCE_MOTIONS"]


def _separable(method: str) -> bool:
    """The method estimates the rotation from the rotations alone, then the translation given it."""
    return get_method(method).separable

#: Motions used at most; beyond, a fixed pseudo-random subsample of this many pairs.
MAX_COVARIANCE_MOTIONS = 200_000

# Residual mean squares below this (rad^2, normalised length^2) count as noise-free data.
_TINY = 1e-30


def covariance(motions: PoseMotions, X: np.ndarray, method: str, extras: dict | None = None,
               *, noise=None, max_motions: int = MAX_COVARIANCE_MOTIONS) -> np.ndarray:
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
    max_motions : int
        Motions used at most: the motions of every pair (formed from the poses as
        :meth:`PoseMotions.materialise` does) up to this number, a fixed pseudo-random
        subsample of the pairs beyond (the information of the poses is then nearly the same,
        since each pose still enters many motions).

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


def _to_input_unit(cov: np.ndarray, s: float) -> np.ndarray:
    out = np.array(cov, dtype=float, copy=True)
    out[3:, :] *= s
    out[:, 3:] *= s
    return 0.5 * (out + out.T)


def _pairs(motions: PoseMotions, max_motions: int) -> np.ndarray:
    """The pair indices ``(i, j)`` used: all of them, or a fixed subsample."""
    n = motions.n_poses
    m = motions.n_motions
    if m <= max_motions:
        return motions.pairs.index_pairs()
    rng = np.random.default_rng(0)  # fixed: the same motions give the same covariance
    if motions.pairs.dense:
        i = rng.integers(0, n, size=max_motions)
        j = (i + rng.integers(1, n, size=max_motions)) % n
        return np.stack([np.minimum(i, j), np.maximum(i, j)], axis=1)
    keep = np.sort(rng.choice(m, size=max_motions, replace=False))
    return np.stack([motions.pairs.i[keep], motions.pairs.j[keep]], axis=1)


def _linearisation(G, C, ij, X):
    """Residuals, their Jacobian in ``xi`` and in the noise of poses i and j, per motion.

    Returns ``e (m, 6)``, ``J (m, 6, 6)``, ``Li (m, 6, 6)``, ``Lj (m, 6, 6)`` with
    ``e_k ~ e_k(0) + J_k xi + Li_k nu_i + Lj_k nu_j`` and ``nu = [w, n]`` a camera pose's noise.
    """
    i, j = ij[:, 0], ij[:, 1]
    RX, tX = X[:3, :3], X[:3, 3]
    RG, tG, RC, tC = G[:, :3, :3], G[:, :3, 3], C[:, :3, :3], C[:, :3, 3]
    RGjT = np.swapaxes(RG[j], 1, 2)
    RA = RGjT @ RG[i]
    tA = np.einsum("kab,kb->ka", RGjT, tG[i] - tG[j])
    RB = RC[j] @ np.swapaxes(RC[i], 1, 2)
    lever = np.einsum("kab,kb->ka", RB, tC[i])           # R_B t_Ci = t_Cj - t_B
    tB = tC[j] - lever
    D = RX.T @ np.swapaxes(RA, 1, 2) @ RX @ RB          # R_X^T R_A^T R_X R_B, ~ I
    e_rot = geo.so3_log(D)
    e_trans = np.einsum("kab,b->ka", RA - np.eye(3), tX) + tA - tB @ RX.T
    e = np.concatenate([e_rot, e_trans], axis=1)
    Jinv = geo.so3_right_jacobian_inverse(e_rot)
    RBt = np.swapaxes(RB, 1, 2)
    m = len(ij)
    J = np.zeros((m, 6, 6))
    # X -> X exp(xi):  D -> D exp((R_B^T - D^T) omega);  t_X -> t_X + R_X v.
    J[:, :3, :3] = Jinv @ (RBt - np.swapaxes(D, 1, 2))
    J[:, 3:, :3] = RX @ geo.hat(tB)
    J[:, 3:, 3:] = (RA - np.eye(3)) @ RX
    # R_B -> exp(hat(b)) R_B with b = w_j - R_B w_i;  t_B -> t_B + n_j - R_B n_i + hat(R_B t_Ci) b.
    H = RX @ geo.hat(lever)
    Li = np.zeros((m, 6, 6))
    Lj = np.zeros((m, 6, 6))
    Li[:, :3, :3] = -Jinv
    Li[:, 3:, :3] = H @ RB
    Li[:, 3:, 3:] = RX @ RB
    Lj[:, :3, :3] = Jinv @ RBt
    Lj[:, 3:, :3] = -H
    Lj[:, 3:, 3:] = -RX
    return e, J, Li, Lj


def _influence(e, J, separable):
    """``Phi_k`` (m, 6, 6) with ``xi_hat = sum_k Phi_k e_k`` for the idealised estimator."""
    m = len(e)
    ms_r = max(float(np.mean(e[:, :3] ** 2)), _TINY)
    ms_t = max(float(np.mean(e[:, 3:] ** 2)), _TINY)
    Jr, Jt = J[:, :3, :], J[:, 3:, :]
    Phi = np.zeros((m, 6, 6))
    if not separable:
        W = np.array([1 / ms_r] * 3 + [1 / ms_t] * 3)
        Hm = np.einsum("kai,a,kaj->ij", J, W, J)
        Phi[:] = -np.linalg.solve(Hm, np.swapaxes(J, 1, 2) * W)
        return Phi
    # Rotation from the rotation rows (translation-free), then translation given it.
    Jrw = Jr[:, :, :3]
    Jtw, Jtv = Jt[:, :, :3], Jt[:, :, 3:]
    Hrr = np.einsum("kai,kaj->ij", Jrw, Jrw)
    Hvv = np.einsum("kai,kaj->ij", Jtv, Jtv)
    Cvw = np.einsum("kai,kaj->ij", Jtv, Jtw)
    Phi_w = -np.linalg.solve(Hrr, np.swapaxes(Jrw, 1, 2))             # (m, 3, 3) on e_rot
    Phi[:, :3, :3] = Phi_w
    Phi[:, 3:, 3:] = -np.linalg.solve(Hvv, np.swapaxes(Jtv, 1, 2))    # on e_trans
    Phi[:, 3:, :3] = -np.linalg.solve(Hvv, Cvw) @ Phi_w               # rotation error carried on
    return Phi


def _per_pose_sum(idx, M, n):
    """``out[p] = sum_{k: idx[k] = p} M[k]`` for (m, 6, 6) blocks, by bincount per entry."""
    flat = M.reshape(len(M), -1)
    out = np.stack([np.bincount(idx, weights=flat[:, c], minlength=n)
                    for c in range(flat.shape[1])], axis=1)
    return out.reshape((n,) + M.shape[1:])


def motion_covariance(motions: PoseMotions, X: np.ndarray, *, separable: bool, noise=None,
                      max_motions: int = MAX_COVARIANCE_MOTIONS) -> np.ndarray:
    """Covariance (6, 6) of ``xi`` in normalised units, from the motions (module docstring).

    Parameters
    ----------
    motions : PoseMotions
    X : ndarray, shape (4, 4)
        Translation in the normalised length unit.
    separable : bool
        Rotation first then translation (True), or jointly.
    noise : tuple of float, optional
        ``(s_w (rad), s_n (normalised length))``; default estimated from the residuals.
    max_motions : int

    Returns
    -------
    ndarray, shape (6, 6)
    """
    # The input's own frames (only scaled), not the centred ones: the noise model is that of
    # the measured camera poses, whose translation error is that of the target origin.
    G, C = motions.poses(centred=False)
    n = len(G)
    ij = _pairs(motions, max_motions)
    e, J, Li, Lj = _linearisation(G, C, ij, X)
    Phi = _influence(e, J, separable)
    i, j = ij[:, 0], ij[:, 1]
    # B_p: how the estimate moves with the noise of pose p, through all its motions.
    B = _per_pose_sum(i, Phi @ Li, n) + _per_pose_sum(j, Phi @ Lj, n)
    basis = (np.diag([1.0, 1, 1, 0, 0, 0]), np.diag([0.0, 0, 0, 1, 1, 1]))
    covs = [np.einsum("pai,ij,pbj->ab", B, D, B) for D in basis]
    if noise is not None:
        var = np.array([noise[0] ** 2, noise[1] ** 2])
    else:
        var = _noise_variances(e, J, Li, Lj, B, i, j, basis, covs)
    cov = var[0] * covs[0] + var[1] * covs[1]
    return 0.5 * (cov + cov.T)


def _noise_variances(e, J, Li, Lj, B, i, j, basis, covs):
    """``(s_w^2, s_n^2)`` matching the observed residual sums of squares of each block.

    After the fit ``e_fit = (I + J Phi) e`` to first order; per block ``b`` (rotation rows,
    translation rows) its expected sum of squares is linear in the two variances:
    ``tr(S_b Sigma_e) + 2 tr(S_b J Phi Sigma_e S_b) + tr(Cov_xi J^T S_b J)``, where
    ``Phi Sigma_e`` (the covariance of the estimate with each residual) is ``sum_p B_p Sigma
    L_kp^T`` over the motion's two poses.  Non-negative least squares on the 2x2 system.
    """
    rows = (slice(0, 3), slice(3, 6))
    observed = np.array([np.sum(e[:, :3] ** 2), np.sum(e[:, 3:] ** 2)])
    M = np.zeros((2, 2))
    for d, (D, cov_xi) in enumerate(zip(basis, covs)):
        LiD = Li @ D
        LjD = Lj @ D
        cross = (B[i] @ D @ np.swapaxes(Li, 1, 2)) + (B[j] @ D @ np.swapaxes(Lj, 1, 2))  # (m, 6, 6)
        for b, r in enumerate(rows):
            own = (np.einsum("kai,kai->", LiD[:, r], Li[:, r])
                   + np.einsum("kai,kai->", LjD[:, r], Lj[:, r]))
            mixed = np.einsum("kai,kia->", J[:, r], cross[:, :, r])
            spread = np.einsum("ij,kai,kaj->", cov_xi, J[:, r], J[:, r])
            M[b, d] = own + 2.0 * mixed + spread
    if np.all(observed <= _TINY * len(e)):
        return np.zeros(2)
    var, _ = nnls(M, observed)
    return var
