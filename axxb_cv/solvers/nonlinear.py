"""Horaud & Dornaika (1995): rotation and translation of X refined simultaneously.

R. Horaud and F. Dornaika, "Hand-eye calibration", Int. J. Robotics Research 14(3), 1995;
review (Ma & Chirikjian) section 3.6.1, eq. 34.  Eq. 34 is a sum of squares over the motions
of a translation term ``R_X t_B - (R_A - I) t_X - t_A`` (weight ``lambda1``) and a rotation term
``n_A - R_X n_B`` on the rotation axes (weight ``lambda2``), plus a penalty ``lambda3 (1 -
|q_X|^2)^2`` that keeps the quaternion unit.  Here the rotation is parametrised minimally,
``R_X = R_0 exp(hat(omega))``, so the penalty is not needed: every parameter value is a rotation.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares

from .. import geometry as geo
from ..errors import DegenerateMotionError, InvalidInputError
from ..motions import PoseMotions
from ._common import LOSSES, check_loss, require_full_rank, robust_scale

__all__ = ["solve_nonlinear", "LOSSES"]

# A motion rotating less than this (rad) has no defined axis: its rotation rows get weight 0.
_AXIS_ANGLE_MIN = 1e-6

# Axes of rotations within this of pi (rad) have an arbitrary sign (n and -n are the same
# rotation); their camera axis is flipped to agree with the start value.
_NEAR_PI = np.pi - 0.2


def _rotation_features(R, kind):
    """Per motion, the vector compared by the rotation term, and whether it is defined.

    ``"axis"``: the unit axis ``n`` (eq. 34); ``"quaternion"``: the quaternion's vector part
    ``sin(theta / 2) n`` (that of eq. 18's ``q_A q_X = q_X q_B``), whose noise does not grow as
    the rotation gets small, unlike the axis's (~ noise / theta).
    """
    w = geo.so3_log(R)
    theta = np.linalg.norm(w, axis=-1)
    defined = theta > _AXIS_ANGLE_MIN
    n = w / np.where(defined, theta, 1.0)[:, None]
    if kind == "axis":
        return n, defined, theta
    return np.sin(0.5 * theta)[:, None] * n, defined, theta


def solve_nonlinear(A: np.ndarray, B: np.ndarray, *, lambda1: float = 1.0, lambda2: float = 1.0,
                    rotation_term: str = "axis", loss: str = "linear", f_scale=None,
                    initial: str = "park", max_nfev: int = 200, length_scale: float = 1.0):
    """Minimise the review's eq. 34 over ``(R_X, t_X)`` with :func:`scipy.optimize.least_squares`.

    For motions ``A_k X = X B_k`` (``k = 1..m``) the residual of motion ``k`` is

    - rotation (3): ``sqrt(lambda2) (n_A,k - R_X n_B,k)``, ``n`` the unit rotation axis of eq.
      34 (or the quaternion vector part, ``rotation_term="quaternion"``);
    - translation (3): ``sqrt(lambda1) (R_X t_B,k - (R_A,k - I) t_X - t_A,k)``, eq. 34's first
      term (``vec(q_X t_B conj(q_X)) = R_X t_B``).

    ``R_X = R_0 exp(hat(omega))`` with ``omega`` the rotation-vector increment from the start
    value ``R_0`` (minimal, so eq. 34's unit-norm penalty ``lambda3`` is not needed) and ``t_X``
    free.  Residuals and the analytic Jacobian are computed for all motions at once.

    Parameters
    ----------
    A, B : ndarray, shape (m, 4, 4)
        Gripper and camera motions, translations in the normalised length unit (order 1).
    lambda1, lambda2 : float, default 1.0
        Weights of the translation and rotation terms (eq. 34's ``lambda1``, ``lambda2``).  In
        normalised units both terms are of order 1 (translations have RMS 1, axes unit norm),
        so equal weights make them comparable; raise ``lambda1`` when the translations are much
        more precise than the rotations, relative to the motions' size.
    rotation_term : {"axis", "quaternion"}, default "axis"
        ``"axis"`` compares unit rotation axes, as in eq. 34; motions turning less than 1e-6
        rad have no axis and get no rotation residual.  ``"quaternion"`` compares the vector
        parts ``sin(theta / 2) n``, which down-weights small, axis-noisy rotations.
    loss : {"linear", "huber", "soft_l1", "cauchy", "arctan"}, default "linear"
        :func:`scipy.optimize.least_squares`' loss on each residual component; a robust loss
        limits the pull of outlier motions.
    f_scale : float, optional
        The loss's inlier/outlier margin, in units of the weighted residuals (normalised
        lengths times ``sqrt(lambda1)``; dimensionless times ``sqrt(lambda2)``).  Default: 3
        robust standard deviations (1.4826 MAD) of the residual components at the start value.
    initial : {"park"}, default "park"
        The closed form the optimisation starts from: Park & Martin on the same motions
        (review eqs. 11-12).
    max_nfev : int, default 200
        Most residual evaluations.

    Returns
    -------
    R : ndarray, shape (3, 3)
    t : ndarray, shape (3,)
        Normalised length unit.
    extras : dict
        ``"initial"``: the Park start ``(4, 4)``, translation in the input's unit; ``"cost"``:
        the final cost (half the weighted sum of squares, after the loss; dimensionless, on the
        normalised motions); ``"nfev"``: residual evaluations;
        ``"status"``: the optimiser's status.

    Raises
    ------
    DegenerateMotionError
        When the residuals do not determine all six degrees of freedom of X at the solution
        (parallel axes, pure translations, too few motions), or the start is undetermined.
    """
    if rotation_term not in ("axis", "quaternion"):
        raise InvalidInputError(f"rotation_term={rotation_term!r}; expected 'axis' or 'quaternion'")
    if initial != "park":
        raise InvalidInputError(f"initial={initial!r}; the only start available is 'park'")
    check_loss(loss, f_scale)
    lam_t, lam_r = float(lambda1), float(lambda2)
    if not (np.isfinite(lam_t) and np.isfinite(lam_r) and lam_t >= 0 and lam_r >= 0
            and lam_t + lam_r > 0):
        raise InvalidInputError(f"lambda1, lambda2 must be finite and >= 0, not both 0; got "
                                f"{lambda1!r}, {lambda2!r}")
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    m = len(A)
    if m < 2:
        raise DegenerateMotionError(f"{m} motion(s): X needs at least 2 with non-parallel axes")

    # Park on these motions; they are already normalised, so from_motions' scale is ~1, but
    # its answer is in that scale's unit.
    from .park import solve_park
    start = PoseMotions.from_motions(A, B)
    R0, t0 = solve_park(start)
    R0 = geo.project_to_so3(R0)
    t0 = np.asarray(t0, dtype=float) * start.length_scale

    RA, tA, RB, tB = A[:, :3, :3], A[:, :3, 3], B[:, :3, :3], B[:, :3, 3]
    fA, defA, thetaA = _rotation_features(RA, rotation_term)
    fB, defB, _ = _rotation_features(RB, rotation_term)
    # Near pi the logarithm picks the axis sign from rounding: make B's agree with A's.
    near_pi = (thetaA > _NEAR_PI) & (np.einsum("ka,ab,kb->k", fA, R0, fB) < 0)
    fB = np.where(near_pi[:, None], -fB, fB)
    w_rot = np.sqrt(lam_r) * (defA & defB)
    w_trans = np.sqrt(lam_t)
    I_minus_RA = RA - np.eye(3)

    def unpack(p):
        return R0 @ geo.so3_exp(p[:3]), p[3:]

    def residuals(p):
        R, t = unpack(p)
        r_rot = w_rot[:, None] * (fA - fB @ R.T)
        r_trans = w_trans * (tB @ R.T - I_minus_RA @ t - tA)
        return np.concatenate([r_rot.ravel(), r_trans.ravel()])

    def jacobian(p):
        R, _ = unpack(p)
        Jr = geo.so3_right_jacobian(p[:3])
        J = np.zeros((2, m, 3, 6))
        # d(R0 exp(w) f)/dw = -R hat(f) J_r(w)
        J[0, :, :, :3] = w_rot[:, None, None] * (R @ geo.hat(fB) @ Jr)
        J[1, :, :, :3] = -w_trans * (R @ geo.hat(tB) @ Jr)
        J[1, :, :, 3:] = -w_trans * I_minus_RA
        return J.reshape(6 * m, 6)

    p0 = np.concatenate([np.zeros(3), t0])
    if f_scale is None:
        spread = robust_scale(residuals(p0))
        # Noise-free data leave rounding-level residuals; any positive margin then works.
        f_scale = 3.0 * spread if spread > 1e-12 else 1.0
    sol = least_squares(residuals, p0, jac=jacobian, loss=loss, f_scale=float(f_scale),
                        method="trf", x_scale="jac", max_nfev=max_nfev,
                        xtol=1e-12, ftol=1e-12, gtol=1e-12)
    require_full_rank(jacobian(sol.x), "nonlinear (Horaud-Dornaika eq. 34)")
    R, t = unpack(sol.x)
    extras = {"initial": geo.make_transform(R0, np.asarray(t0) * length_scale), "cost": float(sol.cost),
              "nfev": int(sol.nfev), "status": int(sol.status)}
    return R, t, extras

