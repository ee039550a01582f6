"""Robot-world residuals and covariances: eq. (1)'s per-pose residuals, the closed forms'
first-order covariance, and the covariance of an inverse transform.

The counterpart for ``A_i X = Z B_i`` (:mod:`axxb_cv.robot_world`, whose equation numbers are
used here) of :mod:`axxb_cv._residuals` and :mod:`axxb_cv.uncertainty`.  Perturbations are on
the right, ``T exp(xi)`` with ``xi = [omega (rad), v (length)]``.
"""
from __future__ import annotations

import numpy as np

from . import geometry as geo
from ._motions import translation_rms

__all__ = ["pose_residuals", "closed_form_covariance", "inverse_covariance"]

_I3 = np.eye(3)
# Floor of a noise level estimated from residuals (rad; normalised length), so that exact data
# give a tiny covariance instead of a division by zero.
_NOISE_FLOOR = 1e-12


def pose_residuals(A, B, X, Z):
    """Per-pose residuals of eq. (1) as the camera's measurement error.

    The predicted world2cam ``A_hat_i = Z B_i X^-1`` against the measured ``A_i``:
    ``r_i = [log(R_hat_i R_Ai^T), t_hat_i - t_Ai]``, the camera-frame error of the target's
    orientation and of its origin (what maximum likelihood minimises, whitened).

    Parameters
    ----------
    A, B : ndarray, shape (n, 4, 4)
        world2cam and base2gripper.
    X, Z : ndarray, shape (4, 4)
        base2world and gripper2cam.

    Returns
    -------
    r : ndarray, shape (n, 6)
        ``[rotation vector (rad), translation (length)]`` per pose.
    t_hat : ndarray, shape (n, 3)
        The predicted translations ``t_hat_i``.
    """
    A_hat = Z @ B @ geo.se3_inverse(X)
    r_rot = geo.so3_log(A_hat[:, :3, :3] @ np.swapaxes(A[:, :3, :3], 1, 2))
    t_hat = A_hat[:, :3, 3]
    return np.concatenate([r_rot, t_hat - A[:, :3, 3]], axis=1), t_hat


def closed_form_covariance(A, B, X, Z, translation_weight=0.0):
    """First-order covariance (12, 12) of a closed form's ``[xi_X, xi_Z]`` (sandwich form).

    The closed forms are, to first order, two least-squares steps on two per-pose residuals:
    the rotation residual ``rho_i = log(R_Z R_Bi R_X^T R_Ai^T)`` of eq. (2) and the translation
    residual ``e_i = R_Z t_Bi + t_Z - R_Ai t_X - t_Ai`` of eq. (3).  Step 1 fits the rotations
    to ``sum |rho_i|^2`` (Shah's eq. 4 and Dornaika-Horaud's eq. 7 are chordal forms of it),
    or for Li to ``sum |rho_i|^2 + w^2 |e_i|^2 / 2`` over all twelve parameters (eq. 5, whose
    rotation rows weigh ``|R_A R_X - R_Z R_B|_F^2 = 2 |rho|^2`` to first order); step 2 fits the
    translations to ``sum |e_i|^2`` given the rotations (eq. 6).  Each step's estimate moves
    linearly with the residuals, ``delta theta = sum_i K_i delta r_i``, and the residuals with
    the camera's measurement error ``n_i = [w_i, v_i]`` (``A_i -> exp(hat(w_i)) A_i``, ``t_Ai
    + v_i``) as ``delta r_i = M_i n_i``, ``M_i = [[-I, 0], [hat(R_Ai t_X), -I]]``.  So
    ``cov = sum_i K_i M_i Sigma_n M_i^T K_i^T``, with one rotation and one translation level
    in ``Sigma_n``, estimated from :func:`pose_residuals` (their mean squares over ``3 (n - 2)``
    components: 12 parameters from ``6 n`` residuals); the robot's noise is absorbed into them.

    Parameters
    ----------
    A, B : ndarray, shape (n, 4, 4)
        world2cam and base2gripper.
    X, Z : ndarray, shape (4, 4)
        The closed form's answer.
    translation_weight : float, default 0.0
        ``w`` of step 1 in inverse length units (0: rotations from eq. 2 alone, Shah and
        Dornaika-Horaud; Li's row weight divided by its length unit).

    Returns
    -------
    ndarray, shape (12, 12)
        Of ``[xi_X, xi_Z]`` for ``X exp(xi_X)``, ``Z exp(xi_Z)``, ``xi = [omega (rad), v
        (length)]``.
    """
    n = len(A)
    RA, tA, RB, tB = A[:, :3, :3], A[:, :3, 3], B[:, :3, :3], B[:, :3, 3]
    RX, tX, RZ = X[:3, :3], X[:3, 3], Z[:3, :3]
    r, _ = pose_residuals(A, B, X, Z)
    dof = 3.0 * max(n - 2, 1)
    scale = translation_rms(tA, tB)
    var_w = max(float(np.einsum("na,na->", r[:, :3], r[:, :3])) / dof, _NOISE_FLOOR ** 2)
    var_v = max(float(np.einsum("na,na->", r[:, 3:], r[:, 3:])) / dof, (_NOISE_FLOOR * scale) ** 2)
    # Jacobians of [rho_i; e_i] in [omega_X, v_X, omega_Z, v_Z] (right perturbations).
    J = np.zeros((n, 6, 12))
    J[:, :3, 0:3] = -RZ @ RB
    J[:, :3, 6:9] = RZ
    J[:, 3:, 3:6] = -RA @ RX
    J[:, 3:, 6:9] = -RZ @ geo.hat(tB)
    J[:, 3:, 9:12] = RZ
    M = np.zeros((n, 6, 6))
    M[:, :3, :3] = -_I3
    M[:, 3:, 3:] = -_I3
    M[:, 3:, :3] = geo.hat(np.einsum("nab,b->na", RA, tX))
    rot, trans = np.r_[0:3, 6:9], np.r_[3:6, 9:12]
    # Step 1: the rotations' influence, K_R (n, 6, 6) on delta r_i.
    K = np.zeros((n, 12, 6))
    if translation_weight > 0:
        W = np.array([1.0] * 3 + [0.5 * translation_weight ** 2] * 3)
        H = np.einsum("nki,k,nkj->ij", J, W, J)
        K1 = -np.linalg.solve(H, np.swapaxes(J * W[None, :, None], 1, 2))   # (n, 12, 6)
        K_R = K1[:, rot, :]
    else:
        Jr = J[:, :3, :][:, :, rot]                                          # (n, 3, 6)
        H = np.einsum("nki,nkj->ij", Jr, Jr)
        K_R = np.zeros((n, 6, 6))
        K_R[:, :, :3] = -np.linalg.solve(H, np.swapaxes(Jr, 1, 2))
    # Step 2: translations given the rotations,
    # delta p_t = -H_t^-1 sum J_et^T (delta e + J_eR delta p_R).
    Jet = J[:, 3:, :][:, :, trans]                                           # (n, 3, 6)
    JeR = J[:, 3:, :][:, :, rot]
    Ht = np.einsum("nki,nkj->ij", Jet, Jet)
    G = -np.linalg.solve(Ht, np.einsum("nki,nkj->ij", Jet, JeR))           # (6, 6)
    K[:, rot, :] = K_R
    K[:, trans, :] = np.einsum("ij,njk->nik", G, K_R)
    K[:, trans, 3:] += -np.linalg.solve(Ht, np.swapaxes(Jet, 1, 2))
    KM = K @ M
    cov = np.einsum("nik,k,njk->ij", KM, np.array([var_w] * 3 + [var_v] * 3), KM)
    return 0.5 * (cov + cov.T)


def inverse_covariance(cov: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Covariance (6, 6) of ``inv(T)``'s right perturbation from that of ``T``.

    ``(T exp(xi))^-1 = exp(-xi) T^-1 = T^-1 exp(-Ad(T) xi)``, so ``inv(T) exp(xi')`` with
    ``xi' = -Ad(T) xi`` and ``cov' = Ad(T) cov Ad(T)^T`` (``xi = [omega (rad), v (length)]``,
    :func:`axxb_cv.geometry.se3_adjoint`).

    Parameters
    ----------
    cov : ndarray, shape (6, 6)
        Of ``xi`` with ``T exp(xi)``.
    T : ndarray, shape (4, 4)

    Returns
    -------
    ndarray, shape (6, 6)
    """
    Ad = geo.se3_adjoint(T)
    return Ad @ cov @ Ad.T
