"""Maximum likelihood from the absolute poses: X and the other fixed transform Y jointly.

Beyond the review.  The relative motions ``A_ij X = X B_ij`` of all pairs use every pose
``n - 1`` times, so their errors are correlated, and a solver that treats them as independent
weighs the data wrongly.  The absolute poses have independent errors: at every station ``i``
the loop ``G_i X C_i = Y`` closes (eye-in-hand: ``G`` gripper2base, ``X`` cam2gripper, ``C``
target2cam, ``Y`` target2base; eye-to-hand, where the caller passes ``G`` = base2gripper:
``X`` cam2base, ``Y`` target2gripper).  With Gaussian errors on the measured camera poses,
the maximum-likelihood ``(X, Y)`` minimise the whitened camera-pose residuals

``r_i = [log(R_Ci^T R_hat_i), R_Ci^T (t_hat_i - t_Ci)]``,   ``C_hat_i = X^-1 G_i^-1 Y``,

an se(3) vector ``[omega, v]`` that equals ``se3_log(C_i^-1 C_hat_i)`` to first order (its
translation part skips the factor ``V^-1 = I - hat(omega) / 2 + ...``, so that it is exactly
the camera-frame translation error rotated into the target frame: additive translation noise
stays additive).  This is the AX = YB formulation of robot-world/hand-eye calibration (Zhuang,
Roth & Sudhakar, IEEE T-RA 1994; Dornaika & Horaud, IEEE T-RA 1998) solved as a weighted
nonlinear least-squares problem on SE(3) x SE(3).
"""
from __future__ import annotations

import numpy as np

from .. import geometry as geo
from ..errors import InvalidInputError
from ..motions import PoseMotions
from ._common import (check_loss, gauss_newton_factor, gram_rows, park_from_motions,
                      require_full_rank, robust_scale)

__all__ = ["solve_maximum_likelihood", "ml_residuals", "absolute_poses"]

# Noise levels are estimated from the residuals (when not given) by repeated fits; stop when
# they change by less than this fraction, or after _MAX_ROUNDS fits.
_NOISE_RTOL = 1e-3
_MAX_ROUNDS = 8
# Lower bound of an estimated noise level (rad, normalised length): noise-free data leave
# rounding-level residuals, and a zero would make the weights infinite.
_NOISE_FLOOR = 1e-12
# The Park start uses every pose pair up to this many, beyond a fixed pseudo-random sample
# of this many pairs (at 1,000 poses each pose is then in ~4 of them): the start only has to
# lie in the basin of the minimum (the fits converge to the same answer, to ~1e-10, from
# either start), and Park on all 499,500 pairs of 1,000 poses cost more than the whole fit.
_START_PAIRS = 2048
# Gauss-Newton stops when a step moves no parameter by more than this (rad, normalised
# length: both of order 1), i.e. at the rounding level of the solution.
_STEP_TOL = 1e-13


def absolute_poses(motions: PoseMotions):
    """The normalised poses ``G (n, 4, 4)``, ``C (n, 4, 4)`` with the input's frame origins.

    The noise model of the absolute poses refers to the frames in which they were measured:
    the camera's translation error is that of the *target origin* in the camera frame.
    :meth:`PoseMotions.poses` centres the camera positions in the target frame (harmless for
    the motions, which do not see it), and that moves the point whose error the translation
    residual measures by the mean camera-target distance, mixing the rotation noise, times
    that lever arm, into it.  So the un-centred poses are used (``poses(centred=False)``;
    lengths still divided by ``length_scale``).
    """
    return motions.poses(centred=False)


def _rotation_mean(R: np.ndarray) -> np.ndarray:
    """Chordal L2 mean of rotations (the nearest rotation to their arithmetic mean)."""
    return geo.project_to_so3(R.mean(axis=0))


def ml_residuals(G, C, X, Y):
    """Unwhitened camera-pose residuals ``r_i`` (module docstring) and the predicted poses.

    Parameters
    ----------
    G, C : ndarray, shape (n, 4, 4)
        Robot poses and measured camera poses (target2cam) in the solver's form.
    X, Y : ndarray, shape (4, 4)

    Returns
    -------
    r : ndarray, shape (n, 6)
        ``[omega (rad), v (length)]`` per pose.
    R_hat : ndarray, shape (n, 3, 3)
        Predicted target2cam rotations ``R_X^T R_G^T R_Y``.
    t_hat : ndarray, shape (n, 3)
        Predicted target2cam translations.
    """
    RX, tX, RY, tY = X[:3, :3], X[:3, 3], Y[:3, :3], Y[:3, 3]
    RG, tG, RC, tC = G[:, :3, :3], G[:, :3, 3], C[:, :3, :3], C[:, :3, 3]
    RGt = np.swapaxes(RG, 1, 2)
    R_hat = RX.T @ RGt @ RY
    q = np.einsum("nab,nb->na", RGt, tY - tG)
    t_hat = (q - tX) @ RX
    r_rot = geo.so3_log(np.swapaxes(RC, 1, 2) @ R_hat)
    r_trans = np.einsum("nba,nb->na", RC, t_hat - tC)
    return np.concatenate([r_rot, r_trans], axis=1), R_hat, t_hat


class _Problem:
    """The weighted least-squares problem around a base point ``(X0, Y0)``.

    Parameters ``p = [omega_X, v_X, omega_Y, v_Y]``: ``R_X = R_X0 exp(omega_X)``, ``t_X = t_X0 +
    R_X0 v_X`` (and the same for Y).  At ``p = 0`` their derivatives are those of the right
    perturbations ``X0 exp(xi_X)``, ``Y0 exp(xi_Y)``, ``xi = [omega, v]``, so the Fisher
    information at ``p = 0`` is that of the right-perturbation coordinates.

    ``base``: what :meth:`base` returned for another problem around the same ``(X0, Y0)``.
    The unwhitened residuals and Jacobian at ``p = 0`` do not depend on the whitening, so the
    noise re-estimation, the next fit and the Fisher information share one evaluation.
    """

    def __init__(self, G, C, X0, Y0, W, base=None):
        self.G, self.C, self.X0, self.Y0 = G, C, X0, Y0
        self._base = base
        # Whitening W_i^T W_i = Sigma_i^-1: (n, 6, 6), or (6,) for the diagonal shared by every
        # pose when the robot is trusted (then a scaling of the rows, not a product per pose).
        self.W = W
        self.n = len(G)
        self._cache = (None, None)

    def transforms(self, p):
        X = geo.make_transform(self.X0[:3, :3] @ geo.so3_exp(p[0:3]),
                               self.X0[:3, 3] + self.X0[:3, :3] @ p[3:6])
        Y = geo.make_transform(self.Y0[:3, :3] @ geo.so3_exp(p[6:9]),
                               self.Y0[:3, 3] + self.Y0[:3, :3] @ p[9:12])
        return X, Y

    def base(self):
        """``(evaluation, raw Jacobian)`` at ``p = 0``, computed once."""
        if self._base is None:
            zero = np.zeros(12)
            self._base = (self._evaluate(zero), self._raw_jacobian(zero))
        return self._base

    def _evaluate(self, p):
        if self._base is not None and not np.any(p):
            return self._base[0]
        # least_squares asks for the residuals and then the Jacobian at the same point.
        key, value = self._cache
        if key is None or not np.array_equal(key, p):
            X, Y = self.transforms(p)
            value = (X, Y) + ml_residuals(self.G, self.C, X, Y)
            self._cache = (np.array(p, copy=True), value)
        return value

    def raw(self, p):
        return self._evaluate(p)[2]

    def residuals(self, p):
        if self.W.ndim == 1:
            return (self.raw(p) * self.W).ravel()
        return np.einsum("nab,nb->na", self.W, self.raw(p)).ravel()

    def raw_jacobian(self, p):
        """d r_i / d p, (n, 6, 12), analytic (derivation in :meth:`_raw_jacobian`)."""
        if not np.any(p):
            return self.base()[1]
        return self._raw_jacobian(p)

    def _raw_jacobian(self, p):
        X, Y, r, R_hat, t_hat = self._evaluate(p)
        RC = self.C[:, :3, :3]
        RCt = np.swapaxes(RC, 1, 2)
        RX, RX0, RY0 = X[:3, :3], self.X0[:3, :3], self.Y0[:3, :3]
        RGt = np.swapaxes(self.G[:, :3, :3], 1, 2)
        Jinv = geo.so3_right_jacobian_inverse(r[:, :3])
        JX = geo.so3_right_jacobian(p[0:3])
        JY = geo.so3_right_jacobian(p[6:9])
        J = np.zeros((self.n, 6, 12))
        # R_X -> R_X exp(a), a = J_r(omega_X) d:  R_C^T R_hat -> (R_C^T R_hat) exp(-R_hat^T a).
        J[:, :3, 0:3] = -Jinv @ np.swapaxes(R_hat, 1, 2) @ JX
        # R_Y -> R_Y exp(b):  R_C^T R_hat -> (R_C^T R_hat) exp(b).
        J[:, :3, 6:9] = Jinv @ JY
        # t_hat = R_X^T (q - t_X):  d t_hat = hat(t_hat) a  for the rotation increment a.
        J[:, 3:, 0:3] = RCt @ geo.hat(t_hat) @ JX
        J[:, 3:, 3:6] = -(RCt @ (RX.T @ RX0))
        J[:, 3:, 9:12] = RCt @ (RX.T @ RGt @ RY0)
        return J

    def jacobian(self, p):
        if self.W.ndim == 1:
            return (self.raw_jacobian(p) * self.W[:, None]).reshape(6 * self.n, 12)
        return (self.W @ self.raw_jacobian(p)).reshape(6 * self.n, 12)


def _gauss_newton(problem: _Problem, max_nfev: int) -> np.ndarray:
    """The minimiser ``p (12,)`` of ``|problem.residuals(p)|^2`` for the linear loss.

    The problem has 12 parameters and ``6 n`` residuals, so each step solves the 12x12
    normal equations ``(J^T J + lambda D) dp = -J^T r`` (``D = diag(J^T J)``), formed by BLAS
    products, where :func:`scipy.optimize.least_squares` (``trf``) takes an SVD of the
    whole ``6 n x 12`` Jacobian per step.  ``lambda = 0`` (Gauss-Newton, which converges in two
    or three steps on these small-residual problems) until a step fails to lower the cost,
    then Levenberg-Marquardt damping.

    It stops at the minimiser ``least_squares`` finds (to ~1e-12 relative): when the decrease
    the linearised model predicts for the Gauss-Newton step, ``-g . dp``, is below 1e-14 of
    the cost (that step is then taken: it is exact to first order and the remaining error is
    of second order), when a step is at the rounding level (``_STEP_TOL``), or after
    ``max_nfev`` residual evaluations.
    """
    p = np.zeros(12)
    r = problem.residuals(p)
    cost = float(np.einsum("k,k->", r, r))      # (not a threaded BLAS dot, _common.row_block)
    lam = 0.0
    nfev = 1
    while nfev < max_nfev:
        J = problem.jacobian(p)
        # (6 n, 12) products in row blocks: single-threaded BLAS (see _common.row_block).
        H = gram_rows(J, J)
        g = gram_rows(J, r[:, None])[:, 0]
        try:
            step = -np.linalg.solve(H + lam * np.diag(np.diag(H)), g)
        except np.linalg.LinAlgError:
            break               # singular: the caller's rank test reports it
        if not np.all(np.isfinite(step)):
            break
        small = np.max(np.abs(step)) <= _STEP_TOL
        if -(g @ step) <= 1e-14 * cost or small:
            if lam == 0.0:
                p = p + step
            break
        p_new = p + step
        r_new = problem.residuals(p_new)
        nfev += 1
        cost_new = float(np.einsum("k,k->", r_new, r_new))
        if cost_new < cost:
            p, r, cost = p_new, r_new, cost_new
            lam = 0.0 if lam <= 1e-6 else lam / 10.0
        elif lam > 1e12:
            break               # no descent at any damping: rounding level
        else:
            lam = 1e-3 if lam == 0.0 else lam * 10.0
    return p


def _robust_weights(f, loss, f_scale):
    """IRLS weights ``rho'(z)``, ``z = (f / f_scale)^2``, of least_squares' losses."""
    z = (f / f_scale) ** 2
    if loss == "linear":
        return np.ones_like(z)
    if loss == "huber":
        return np.where(z <= 1.0, 1.0, 1.0 / np.sqrt(np.maximum(z, 1.0)))
    if loss == "soft_l1":
        return 1.0 / np.sqrt(1.0 + z)
    if loss == "cauchy":
        return 1.0 / (1.0 + z)
    return 1.0 / (1.0 + z * z)  # arctan


def _check_noise(name, value, length_scale=1.0):
    if value is None:
        return None
    v = float(value)
    if not np.isfinite(v) or v < 0:
        raise InvalidInputError(f"{name} must be a finite number >= 0 or None, got {value!r}")
    return v / length_scale


def solve_maximum_likelihood(motions: PoseMotions, *, rotation_noise=None, translation_noise=None,
                             robot_rotation_noise=0.0, robot_translation_noise=0.0,
                             loss: str = "linear", f_scale: float = 3.0, max_nfev: int = 100,
                             length_scale: float = 1.0):
    """Joint maximum-likelihood X and Y from the absolute poses (``G_i X C_i = Y``).

    Minimises ``sum_i |W_i r_i|^2`` (module docstring) over ``X`` and ``Y`` on SE(3) x SE(3) with
    an analytic Jacobian, ``W_i^T W_i = Sigma_i^-1``.

    Noise model.  Each measured camera pose carries independent Gaussian errors: a rotation
    ``exp(hat(w)) R_C`` with ``w ~ N(0, rotation_noise^2 I3)`` and an additive translation error
    ``N(0, translation_noise^2 I3)`` (camera frame); both are isotropic, so in the residual's
    target frame ``Sigma_C = diag(rotation_noise^2 I3, translation_noise^2 I3)``.  Optionally the
    robot poses carry the same kind of errors, ``G_i exp(eta)`` with ``eta ~ N(0,
    diag(robot_rotation_noise^2 I3, robot_translation_noise^2 I3))``; to first order they enter
    the residual as ``-Ad(Y^-1 G_i) eta``, so ``Sigma_i = Sigma_C + Ad Sigma_G Ad^T`` (the robot
    poses are then effectively marginalised out, exact for the linearised model).

    Noise levels left at None are estimated: fit, set each level so that its block of whitened
    residuals has the expected sum of squares (``3 n`` minus that block's share of the 12
    fitted parameters, the trace of the hat matrix over the block), refit, until the levels
    change by less than 0.1 % (at most 8 fits).  With a robust loss the levels come from the
    median absolute residual instead, so outliers do not inflate them.

    Start: Park & Martin on the pose pairs (review eqs. 11-12; all pairs up to 2,048 of them,
    beyond a fixed pseudo-random sample of 2,048 pairs), then ``Y`` as the mean of ``G_i X
    C_i`` (chordal mean of the rotations, arithmetic mean of the translations).

    Solver.  With the linear loss each fit is a Gauss-Newton / Levenberg-Marquardt iteration
    on the 12x12 normal equations (``_gauss_newton``); with a robust loss it is
    :func:`scipy.optimize.least_squares` (``trf``), whose losses are used as they are.

    Parameters
    ----------
    motions : PoseMotions
        Its normalised poses (already in the eye-in-hand form, see :func:`absolute_poses`);
        its pair set is not used: every pose enters once.
    rotation_noise : float, optional
        Standard deviation (rad) of each component of the camera rotation error; None:
        estimated.
    translation_noise : float, optional
        Standard deviation of each camera translation component, in the input's length unit;
        None: estimated.
    robot_rotation_noise, robot_translation_noise : float, default 0.0
        The same for the robot poses (as the solver receives them: base2gripper for
        eye-to-hand); 0 trusts the robot.
    loss : {"linear", "huber", "soft_l1", "cauchy", "arctan"}, default "linear"
        :func:`scipy.optimize.least_squares`' loss on the whitened residual components.
    f_scale : float, default 3.0
        The robust loss's margin, in standard deviations (the residuals are whitened).
    max_nfev : int, default 100
        Most residual evaluations per fit.
    length_scale : float
        Supplied by the registry: the unit of the normalised poses.

    Returns
    -------
    R : ndarray, shape (3, 3)
    t : ndarray, shape (3,)
        Normalised length unit.
    extras : dict
        Every length in the input's unit.  ``"covariance"``: (6, 6) covariance of X's right
        perturbation ``X exp(xi)``, ``xi = [omega (rad), v (length)]``, the inverse Fisher
        information ``(J^T W J)^-1`` at the solution marginalised over Y (with a robust loss,
        rows weighted by the loss's IRLS weights).  ``"Y"``: the other fixed transform
        (target2base eye-in-hand, target2gripper eye-to-hand) in the frames of
        :func:`absolute_poses` (the input's, when :class:`PoseMotions` provides un-centred
        poses).  ``"noise"``: ``(rotation sigma (rad), translation sigma (length))``, given or
        estimated, at the solution.  ``"initial"``: the Park start (4, 4).  ``"n_fits"``: fits
        run.

    Raises
    ------
    DegenerateMotionError
        When the poses do not determine X and Y (the Fisher information is singular).
    """
    check_loss(loss, f_scale)
    if f_scale is None:
        raise InvalidInputError("f_scale must be a number of standard deviations, got None")
    sig_r = _check_noise("rotation_noise", rotation_noise)
    sig_t = _check_noise("translation_noise", translation_noise, length_scale)
    rob_r = _check_noise("robot_rotation_noise", robot_rotation_noise) or 0.0
    rob_t = _check_noise("robot_translation_noise", robot_translation_noise, length_scale) or 0.0
    estimate_r, estimate_t = sig_r is None, sig_t is None

    G, C = absolute_poses(motions)
    X, Y = _initial(G, C)
    X_start = X
    # A first pass without known levels weighs radians and normalised lengths equally.
    sig_r = 1.0 if estimate_r else max(sig_r, _NOISE_FLOOR)
    sig_t = 1.0 if estimate_t else max(sig_t, _NOISE_FLOOR)

    fits = 0
    base = None        # the evaluation at the current (X, Y), shared by the problems around it
    while True:
        W = _whitening(G, C, X, Y, sig_r, sig_t, rob_r, rob_t)
        problem = _Problem(G, C, X, Y, W, base)
        if loss == "linear":
            x = _gauss_newton(problem, max_nfev)
        else:
            # scipy.optimize costs a large share of a fresh process's first call: imported
            # only for the robust losses, which need its loss functions.
            from scipy.optimize import least_squares

            x = least_squares(problem.residuals, np.zeros(12), jac=problem.jacobian, loss=loss,
                              f_scale=float(f_scale), method="trf", max_nfev=max_nfev,
                              xtol=1e-12, ftol=1e-12, gtol=1e-12).x
        fits += 1
        X, Y = problem.transforms(x)
        base = None
        if not (estimate_r or estimate_t) or fits >= _MAX_ROUNDS:
            break
        new_r, new_t, base = _update_noise(G, C, X, Y, sig_r, sig_t, rob_r, rob_t, loss,
                                           estimate_r, estimate_t)
        change = max(abs(new_r - sig_r) / sig_r, abs(new_t - sig_t) / sig_t)
        sig_r, sig_t = new_r, new_t
        if change < _NOISE_RTOL and fits > 1:
            break

    # Fisher information at the solution, in right-perturbation coordinates (p = 0).
    W = _whitening(G, C, X, Y, sig_r, sig_t, rob_r, rob_t)
    problem = _Problem(G, C, X, Y, W, base)
    # Whether X and Y are determined is a property of the model, not of the noise levels,
    # whose ratio can be extreme (a level at its floor on exact data): test the unwhitened one.
    raw = problem.raw_jacobian(np.zeros(12)).reshape(-1, 12)
    require_full_rank(gauss_newton_factor(gram_rows(raw, raw)), "maximum-likelihood")
    J = problem.jacobian(np.zeros(12))
    if loss != "linear":
        w = _robust_weights(problem.residuals(np.zeros(12)), loss, float(f_scale))
        J = np.sqrt(w)[:, None] * J
    cov = np.linalg.inv(gram_rows(J, J))[:6, :6]
    # Every length handed back is in the input's unit (only X itself stays normalised: the
    # registry rescales it).
    s = float(length_scale)
    extras = {"covariance": _covariance_to_input_unit(cov, s), "Y": _to_input_unit(Y, s),
              "noise": (float(sig_r), float(sig_t) * s), "initial": _to_input_unit(X_start, s),
              "n_fits": fits}
    return X[:3, :3], X[:3, 3], extras


def _to_input_unit(T: np.ndarray, s: float) -> np.ndarray:
    """A transform (4, 4) with its translation multiplied by the length scale ``s``."""
    out = np.array(T, dtype=float, copy=True)
    out[:3, 3] *= s
    return out


def _covariance_to_input_unit(cov: np.ndarray, s: float) -> np.ndarray:
    """A (6, 6) ``[omega, v]`` covariance with ``v`` in normalised units -> input units."""
    out = np.array(cov, dtype=float, copy=True)
    out[3:, :] *= s
    out[:, 3:] *= s
    return 0.5 * (out + out.T)


def _start_pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    """The pose pairs ``(i, j)`` of the Park start: all ``i < j`` up to ``_START_PAIRS``,
    else that many fixed pseudo-random pairs (the same poses give the same start)."""
    if n * (n - 1) // 2 <= _START_PAIRS:
        return np.triu_indices(n, 1)
    rng = np.random.default_rng(0)
    i = rng.integers(0, n, size=_START_PAIRS)
    j = (i + rng.integers(1, n, size=_START_PAIRS)) % n
    return np.minimum(i, j), np.maximum(i, j)


def _initial(G, C):
    """Park & Martin on pairs of the poses (``_start_pairs``), then Y as the mean of ``G_i X C_i``.

    The motions ``A = inv(G_j) G_i``, ``B = C_j inv(C_i)`` of those pairs are formed
    explicitly (at most ``_START_PAIRS``) for :func:`park_from_motions`.
    """
    i, j = _start_pairs(len(G))
    Ginv = geo.se3_inverse(G[j])
    A = Ginv @ G[i]
    B = C[j] @ geo.se3_inverse(C[i])
    R0, t0 = park_from_motions(A, B)
    X = geo.make_transform(geo.project_to_so3(R0), np.asarray(t0))
    loops = G @ X @ C
    Y = geo.make_transform(_rotation_mean(loops[:, :3, :3]), loops[:, :3, 3].mean(axis=0))
    return X, Y


def _pose_covariances(G, Y, sig_r, sig_t, rob_r, rob_t):
    """``Sigma_i = Sigma_C + Ad(Y^-1 G_i) Sigma_G Ad(Y^-1 G_i)^T``, (n, 6, 6)."""
    n = len(G)
    S = np.zeros((n, 6, 6))
    S[:, :3, :3] = sig_r ** 2 * np.eye(3)
    S[:, 3:, 3:] = sig_t ** 2 * np.eye(3)
    if rob_r > 0 or rob_t > 0:
        Ad = geo.se3_adjoint(geo.se3_inverse(Y) @ G)
        SG = np.diag([rob_r ** 2] * 3 + [rob_t ** 2] * 3)
        S = S + Ad @ SG @ np.swapaxes(Ad, 1, 2)
    return S


def _whitening(G, C, X, Y, sig_r, sig_t, rob_r, rob_t):
    """``W_i = L_i^-1`` with ``Sigma_i = L_i L_i^T`` (Cholesky), so ``W_i^T W_i = Sigma_i^-1``.

    Returns (n, 6, 6); or, when the robot is trusted (``Sigma_i = Sigma_C`` for every pose),
    the (6,) diagonal ``[1 / s_r] * 3 + [1 / s_t] * 3`` that :class:`_Problem` applies as a row
    scaling.
    """
    if not (rob_r > 0 or rob_t > 0):
        return np.array([1.0 / sig_r] * 3 + [1.0 / sig_t] * 3)
    S = _pose_covariances(G, Y, sig_r, sig_t, rob_r, rob_t)
    L = np.linalg.cholesky(S)
    return np.linalg.inv(L)


def _update_noise(G, C, X, Y, sig_r, sig_t, rob_r, rob_t, loss, estimate_r, estimate_t):
    """New camera noise levels from the residuals of the fit at ``(X, Y)``.

    Each block (rotation, translation) of the whitened residuals should have the expected sum
    of squares ``3 n - h`` where ``h`` is that block's part of the trace of the hat matrix
    ``J (J^T J)^-1 J^T`` (the degrees of freedom the fit took from it).  Its observed sum,
    rescaled, gives the variance of that block; the robot's known share is subtracted.

    Returns the new levels and the problem's evaluation at ``(X, Y)`` (:meth:`_Problem.base`).
    """
    n = len(G)
    W = _whitening(G, C, X, Y, sig_r, sig_t, rob_r, rob_t)
    problem = _Problem(G, C, X, Y, W)
    J = problem.jacobian(np.zeros(12)).reshape(n, 6, 12)
    raw = problem.raw(np.zeros(12))
    H = np.einsum("nai,naj->ij", J, J)
    Hinv = np.linalg.pinv(H)
    leverage = np.einsum("nai,ij,naj->a", J, Hinv, J)       # per residual row type (6)
    dof = np.array([3 * n - leverage[:3].sum(), 3 * n - leverage[3:].sum()])
    dof = np.maximum(dof, 1.0)
    if loss == "linear":
        ss = np.array([np.sum(raw[:, :3] ** 2), np.sum(raw[:, 3:] ** 2)])
    else:
        # 1.4826 MAD per block, as a sum of squares over 3 n components.
        ss = 3 * n * np.array([robust_scale(raw[:, :3]), robust_scale(raw[:, 3:])]) ** 2
    var = ss / dof
    if rob_r > 0 or rob_t > 0:
        robot = _pose_covariances(G, Y, 0.0, 0.0, rob_r, rob_t)
        share = np.array([np.trace(robot[:, :3, :3], axis1=1, axis2=2).mean(),
                          np.trace(robot[:, 3:, 3:], axis1=1, axis2=2).mean()]) / 3.0
        var = var - share
    new = np.sqrt(np.maximum(var, _NOISE_FLOOR ** 2))
    return (new[0] if estimate_r else sig_r), (new[1] if estimate_t else sig_t), problem.base()
