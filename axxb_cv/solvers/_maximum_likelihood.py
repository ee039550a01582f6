"""Maximum likelihood from the absolute poses: X and the other fixed transform Y jointly.

Beyond the review.  The relative motions ``A_ij X = X B_ij`` of all pairs use every pose
``n - 1`` times, so their errors are correlated, and a solver that treats them as independent
weighs the data wrongly.  The absolute poses have independent errors: at every station ``i``
the loop ``G_i X C_i = Y`` closes (eye-in-hand: ``G`` gripper2base, ``X`` cam2gripper, ``C``
target2cam, ``Y`` target2base; eye-to-hand, where the caller passes ``G`` = base2gripper:
``X`` cam2base, ``Y`` target2gripper).  Both setups have this one form, with the camera's
measurement ``C_i`` of the target on the same side, so the noise is modelled where it arises:
on the camera's measurement, in the camera's frame, and on the robot, in the flange frame.

The residual of station ``i`` is the camera-frame error of the predicted camera pose
``C_hat_i = X^-1 G_i^-1 Y``,

``r_i = [log(R_hat_i R_Ci^T), t_hat_i - t_Ci]``   (rad, length),

which for a measurement ``R_Ci = exp(hat(w)) R_i``, ``t_Ci = t_i + v`` (the convention of
:mod:`axxb_cv.synthetic`, and of a PnP covariance in the camera frame) is ``-[w, v]`` to first
order: a camera whose error along its optical axis is several times the lateral one, with
rotation and translation errors correlated, has a 6x6 covariance that is constant in this
frame (or, per pose, the covariance its PnP solve reports).  This is the AX = YB formulation of
robot-world/hand-eye calibration (Zhuang, Roth & Sudhakar, IEEE T-RA 1994; Dornaika & Horaud,
IEEE T-RA 1998) solved as a weighted nonlinear least-squares problem on SE(3) x SE(3).
"""
from __future__ import annotations

import numpy as np

from .. import geometry as geo
from ..errors import DegenerateMotionError, HandEyeError, InvalidInputError
from .._motions import PoseMotions
from ._common import (check_loss, gauss_newton_factor, gram_rows, park_from_motions,
                      require_full_rank, robust_scale)

__all__ = ["solve_maximum_likelihood", "ml_residuals", "absolute_poses", "NOISE_MODELS"]

#: ``noise_model`` values: ``"camera"`` (a full 6x6 covariance constant in the camera frame,
#: estimated) and ``"isotropic"`` (one rotation and one translation level, estimated).
NOISE_MODELS = ("camera", "isotropic")
_SETUPS = ("eye_in_hand", "eye_to_hand")
# Noise levels are estimated from the residuals (when not given) by repeated fits; stop when
# the covariance changes by less than this fraction, or after _MAX_ROUNDS fits.
_NOISE_RTOL = 1e-3
_MAX_ROUNDS = 8
# With shared robot-model errors the update is an EM step, which converges linearly (the
# covariance changes by 10-70 % of the previous change per round): it gets more rounds.
_MAX_ROUNDS_CORRELATED = 40
# Lower bound of an estimated standard deviation (rad, normalised length): noise-free data
# leave rounding-level residuals, and a zero would make the weights infinite.
_NOISE_FLOOR = 1e-12
# The Park start uses every pose pair up to this many, beyond a fixed pseudo-random sample
# of this many pairs (at 1,000 poses each pose is then in ~4 of them): the start only has to
# lie in the basin of the minimum, and Park on all 499,500 pairs of 1,000 poses cost more
# than the whole fit.
_START_PAIRS = 2048
# Gauss-Newton stops when a step moves no parameter by more than this (rad, normalised
# length: both of order 1), i.e. at the rounding level of the solution.
_STEP_TOL = 1e-13
# Two starts that end within this distance (rad, normalised length) reached the same minimum.
_SAME_MINIMUM = 1e-6
_I3 = np.eye(3)


def absolute_poses(motions: PoseMotions):
    """The normalised poses ``G (n, 4, 4)``, ``C (n, 4, 4)`` with the input's frame origins.

    The noise model of the absolute poses refers to the frames in which they were measured:
    the camera's translation error is that of the *target origin* in the camera frame.
    :meth:`PoseMotions.poses` centres the camera positions in the target frame (harmless for
    the motions, which do not see it), which would move the point whose error the translation
    residual measures.  So the un-centred poses are used (``poses(centred=False)``; lengths
    still divided by ``length_scale``).
    """
    return motions.poses(centred=False)


def _rotation_mean(R: np.ndarray) -> np.ndarray:
    """Chordal L2 mean of rotations (the nearest rotation to their arithmetic mean)."""
    return geo.project_to_so3(R.mean(axis=0))


def ml_residuals(G, C, X, Y, scale=1.0):
    """Unwhitened camera-frame residuals ``r_i`` (module docstring) and the predicted poses.

    Parameters
    ----------
    G, C : ndarray, shape (n, 4, 4)
        Robot poses and measured camera poses (target2cam) in the solver's form.
    X, Y : ndarray, shape (4, 4)
        In the robot's length unit.
    scale : float, default 1.0
        The camera's length unit relative to the robot's: it measures ``scale * t_hat``.

    Returns
    -------
    r : ndarray, shape (n, 6)
        ``[log(R_hat R_C^T) (rad), scale t_hat - t_C (length)]`` per pose, camera frame.
    R_hat : ndarray, shape (n, 3, 3)
        Predicted target2cam rotations ``R_X^T R_G^T R_Y``.
    t_hat : ndarray, shape (n, 3)
        Predicted target2cam translations ``R_X^T (R_G^T (t_Y - t_G) - t_X)``.
    """
    RX, tX, RY, tY = X[:3, :3], X[:3, 3], Y[:3, :3], Y[:3, 3]
    RG, tG, RC, tC = G[:, :3, :3], G[:, :3, 3], C[:, :3, :3], C[:, :3, 3]
    RGt = np.swapaxes(RG, 1, 2)
    R_hat = RX.T @ RGt @ RY
    q = np.einsum("nab,nb->na", RGt, tY - tG)
    t_hat = (q - tX) @ RX
    r_rot = geo.so3_log(R_hat @ np.swapaxes(RC, 1, 2))
    return np.concatenate([r_rot, scale * t_hat - tC], axis=1), R_hat, t_hat


def _whiten(W: np.ndarray, V: np.ndarray) -> np.ndarray:
    """``W_i V_i`` for a whitening ``W`` shared (6, 6) or per pose (n, 6, 6), ``V (n, 6, ...)``;
    or ``W V`` for a whitening of all residuals at once (6 n, 6 n), when they are correlated."""
    if W.ndim == 2 and W.shape[0] != 6:
        return (W @ V.reshape(W.shape[0], -1)).reshape(V.shape)
    if W.ndim == 2:
        return np.einsum("ab,nb...->na...", W, V)
    return np.einsum("nab,nb...->na...", W, V)


class _Problem:
    """The weighted least-squares problem around a base point ``(X0, Y0)``.

    Parameters ``p = [omega_X, v_X, omega_Y, v_Y]``: ``R_X = R_X0 exp(omega_X)``, ``t_X = t_X0 +
    R_X0 v_X`` (and the same for Y).  At ``p = 0`` their derivatives are those of the right
    perturbations ``X0 exp(xi_X)``, ``Y0 exp(xi_Y)``, ``xi = [omega, v]``, so the Fisher
    information at ``p = 0`` is that of the right-perturbation coordinates.

    ``W``: the whitening, ``W_i^T W_i = Sigma_i^-1``, shared (6, 6) or per pose (n, 6, 6).
    ``base``: what :meth:`base` returned for another problem around the same ``(X0, Y0)``.
    The unwhitened residuals and Jacobian at ``p = 0`` do not depend on the whitening, so the
    noise re-estimation, the next fit and the Fisher information share one evaluation.
    """

    def __init__(self, G, C, X0, Y0, W, base=None, scale0=None):
        self.G, self.C, self.X0, self.Y0 = G, C, X0, Y0
        self._base = base
        self.W = W
        self.n = len(G)
        #: The camera's length scale at the base point, when it is a parameter (else None):
        #: the camera measures ``lambda`` times the robot's lengths, ``lambda = scale0 (1 +
        #: p[12])``.
        self.scale0 = scale0
        self.n_params = 12 if scale0 is None else 13
        self._cache = (None, None)

    def transforms(self, p):
        X = geo.make_transform(self.X0[:3, :3] @ geo.so3_exp(p[0:3]),
                               self.X0[:3, 3] + self.X0[:3, :3] @ p[3:6])
        Y = geo.make_transform(self.Y0[:3, :3] @ geo.so3_exp(p[6:9]),
                               self.Y0[:3, 3] + self.Y0[:3, :3] @ p[9:12])
        return X, Y

    def scale(self, p) -> float:
        """The camera's length scale ``lambda`` at ``p`` (1 when it is not a parameter)."""
        return 1.0 if self.scale0 is None else self.scale0 * (1.0 + float(p[12]))

    def zero(self) -> np.ndarray:
        return np.zeros(self.n_params)

    def base(self):
        """``(evaluation, raw Jacobian)`` at ``p = 0``, computed once."""
        if self._base is None:
            zero = self.zero()
            self._base = (self._evaluate(zero), self._raw_jacobian(zero))
        return self._base

    def _evaluate(self, p):
        if self._base is not None and not np.any(p):
            return self._base[0]
        # least_squares asks for the residuals and then the Jacobian at the same point.
        key, value = self._cache
        if key is None or not np.array_equal(key, p):
            X, Y = self.transforms(p)
            value = (X, Y) + ml_residuals(self.G, self.C, X, Y, self.scale(p))
            self._cache = (np.array(p, copy=True), value)
        return value

    def raw(self, p):
        return self._evaluate(p)[2]

    def residuals(self, p):
        return _whiten(self.W, self.raw(p)).ravel()

    def raw_jacobian(self, p):
        """d r_i / d p, (n, 6, n_params), analytic (derivation in :meth:`_raw_jacobian`)."""
        if not np.any(p):
            return self.base()[1]
        return self._raw_jacobian(p)

    def _raw_jacobian(self, p):
        X, Y, r, R_hat, t_hat = self._evaluate(p)
        RX, RX0, RY0 = X[:3, :3], self.X0[:3, :3], self.Y0[:3, :3]
        RGt = np.swapaxes(self.G[:, :3, :3], 1, 2)
        # d log(E) for a left increment E -> exp(c) E is J_l^-1(log E) c = J_r^-1(-log E) c.
        Jl_inv = geo.so3_right_jacobian_inverse(-r[:, :3])
        JX = geo.so3_right_jacobian(p[0:3])
        JY = geo.so3_right_jacobian(p[6:9])
        lam = self.scale(p)
        J = np.zeros((self.n, 6, self.n_params))
        # R_X -> R_X exp(a), a = J_r(omega_X) d:  R_hat R_C^T -> exp(-a) R_hat R_C^T.
        J[:, :3, 0:3] = -Jl_inv @ JX
        # R_Y -> R_Y exp(b):  R_hat -> R_hat exp(b) = exp(R_hat b) R_hat.
        J[:, :3, 6:9] = Jl_inv @ R_hat @ JY
        # t_hat = R_X^T (q - t_X) -> exp(-a) t_hat = t_hat + hat(t_hat) a; the camera
        # measures lambda t_hat.
        J[:, 3:, 0:3] = lam * (geo.hat(t_hat) @ JX)
        J[:, 3:, 3:6] = -lam * (RX.T @ RX0)
        J[:, 3:, 9:12] = lam * (RX.T @ RGt @ RY0)
        if self.scale0 is not None:
            J[:, 3:, 12] = self.scale0 * t_hat
        return J

    def jacobian(self, p):
        return _whiten(self.W, self.raw_jacobian(p)).reshape(6 * self.n, self.n_params)


def _gauss_newton(problem: _Problem, max_nfev: int) -> np.ndarray:
    """The minimiser ``p (12,)`` of ``|problem.residuals(p)|^2`` for the linear loss.

    The problem has 12 parameters and ``6 n`` residuals, so each step solves the 12x12
    normal equations ``(J^T J + lambda D) dp = -J^T r`` (``D = diag(J^T J)``), formed by BLAS
    products, where :func:`scipy.optimize.least_squares` (``trf``) takes an SVD of the
    whole ``6 n x 12`` Jacobian per step.  ``lambda = 0`` (Gauss-Newton, which converges in two
    or three steps on these small-residual problems) until a step fails to lower the cost,
    then Levenberg-Marquardt damping.

    It stops when the decrease the linearised model predicts for the Gauss-Newton step,
    ``-g . dp``, is below 1e-14 of the cost (that step is then taken: it is exact to first
    order and the remaining error is of second order), when a step is at the rounding level
    (``_STEP_TOL``), or after ``max_nfev`` residual evaluations.
    """
    p = problem.zero()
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


# ----------------------------------------------------------------------------- noise model

class _NoiseModel:
    """The covariances ``Sigma_i`` of the residuals: camera part plus the robot's share.

    ``Sigma_i = Sigma_C,i + B_i Sigma_G B_i^T``: ``Sigma_C`` constant (6, 6) or per pose
    (n, 6, 6), camera frame; ``Sigma_G`` the robot's (6, 6) in the flange frame, mapped by
    :func:`_robot_map` (``None``: the robot is trusted).  ``modes`` (n, 6, k): flange twists
    of the robot poses per unit of ``k`` shared, unit-variance model errors (None: none);
    they correlate the residuals of different poses, ``Cov(r_i, r_j) = B_i M_i M_j^T B_j^T``,
    so the covariance is then one (6 n, 6 n) matrix.  Normalised length units.
    """

    def __init__(self, camera, robot, setup, modes=None):
        self.camera = camera
        self.robot = robot
        self.setup = setup
        self.modes = modes

    @property
    def depends_on_pose(self) -> bool:
        """Whether the covariances depend on X (the robot's errors reach the residuals
        through it)."""
        return self.robot is not None or self.modes is not None

    def whitening(self, G, X, t_hat):
        """``W`` with ``W^T W = Sigma^-1``: (6, 6) when shared by every pose, (n, 6, 6) per
        pose, or (6 n, 6 n) for all residuals at once when shared model errors correlate
        the poses."""
        if not self.depends_on_pose:
            return _whitening(self.camera)
        B = _robot_map(G, X, t_hat, self.setup)
        W = _whitening(self.blocks(G, X, t_hat, B))
        if self.modes is None:
            return W
        # Sigma = D + U U^T with D = blockdiag(L_i L_i^T): Sigma = L (I + V V^T) L^T with
        # V = L^-1 U, and with the thin SVD V = Q s R^T,
        # (I + V V^T)^-1/2 = I - Q diag(1 - 1 / sqrt(1 + s^2)) Q^T: stable however small D is
        # (a camera covariance at its floor leaves Sigma nearly singular).
        V = (W @ (B @ self.modes)).reshape(6 * len(G), -1)
        Q, sv, _ = np.linalg.svd(V, full_matrices=False)
        shrink = 1.0 - 1.0 / np.sqrt(1.0 + sv * sv)
        full = _block_diagonal(W)
        return full - (Q * shrink) @ (Q.T @ full)

    def robot_share(self, G, X, t_hat):
        """The mean share of the robot's white noise in ``E[r_i r_i^T]`` (6, 6), or 0.0."""
        if self.robot is None:
            return 0.0
        B = _robot_map(G, X, t_hat, self.setup)
        return (B @ self.robot @ np.swapaxes(B, 1, 2)).mean(axis=0)

    def blocks(self, G, X, t_hat, B=None):
        """The per-pose covariances without the shared model errors, (n, 6, 6); ``B`` the
        robot map at ``(G, X, t_hat)`` when the caller has it."""
        if self.robot is None:
            return np.broadcast_to(self.camera, (len(G), 6, 6))
        if B is None:
            B = _robot_map(G, X, t_hat, self.setup)
        return self.camera + B @ self.robot @ np.swapaxes(B, 1, 2)


def _block_diagonal(blocks: np.ndarray) -> np.ndarray:
    """The (6 n, 6 n) block-diagonal matrix of ``blocks (n, 6, 6)``."""
    n = len(blocks)
    full = np.zeros((n, 6, n, 6))
    full[np.arange(n), :, np.arange(n), :] = blocks
    return full.reshape(6 * n, 6 * n)


def _robot_map(G, X, t_hat, setup):
    """``B_i`` (n, 6, 6): a flange-frame twist error of the robot pose -> the residual ``r_i``.

    Eye-in-hand (``G`` gripper2base, measured ``G exp(eta)``): ``C_hat -> exp(-Ad(X^-1) eta)
    C_hat``; eye-to-hand (``G`` base2gripper, the inverse of a measured ``G^-1 exp(eta)``):
    ``C_hat -> exp(Ad(X^-1 G^-1) eta) C_hat``.  A left increment ``exp([c, u]) C_hat`` moves the
    residual by ``[c, u - hat(t_hat) c]``.
    """
    n = len(G)
    if setup == "eye_in_hand":
        Ad = np.broadcast_to(-geo.se3_adjoint(geo.se3_inverse(X)), (n, 6, 6))
    else:
        Ad = geo.se3_adjoint(geo.se3_inverse(X) @ geo.se3_inverse(G))
    L = np.zeros((n, 6, 6))
    L[:, :3, :3] = _I3
    L[:, 3:, 3:] = _I3
    L[:, 3:, :3] = -geo.hat(t_hat)
    return L @ Ad


def _whitening(S: np.ndarray) -> np.ndarray:
    """``W = L^-1`` with ``S = L L^T`` (Cholesky), shared (6, 6) or per pose (n, 6, 6)."""
    try:
        return np.linalg.inv(np.linalg.cholesky(S))
    except np.linalg.LinAlgError as exc:
        raise InvalidInputError("a noise covariance is not positive definite") from exc


def _structured(S: np.ndarray, r: np.ndarray) -> np.ndarray:
    """The camera covariance the residuals support: isotropic, diagonal or full (6, 6).

    A 6x6 covariance from a handful of poses is noisy, and a camera whose noise is isotropic
    would pay for 19 needless parameters.  The three structures (one level per block; six
    variances; the whole matrix, its correlations shrunk towards 0 by the data-driven amount of
    Schaefer & Strimmer, Stat. Appl. Genet. Mol. Biol. 4(1), 2005, target "D") are compared by
    the Bayesian information criterion of Gaussian residuals with covariance ``S``'s structured
    version, ``n (log det Sigma + tr(Sigma^-1 S)) + k log n`` for ``k`` = 2, 6 or 21
    parameters, and the lowest wins.
    """
    n = len(r)
    diag = np.maximum(np.diag(S), _NOISE_FLOOR ** 2)
    iso = np.diag(np.repeat([diag[:3].mean(), diag[3:].mean()], 3))
    candidates = [(iso, 2), (np.diag(diag), 6)]
    if n >= 3:
        d = np.sqrt(diag)
        x = r / d
        w = x[:, :, None] * x[:, None, :]                    # (n, 6, 6)
        var_c = n / (n - 1.0) ** 3 * ((w - w.mean(axis=0)) ** 2).sum(axis=0)
        off = ~np.eye(6, dtype=bool)
        corr = S / np.outer(d, d)
        denom = float((corr[off] ** 2).sum())
        lam = 1.0 if denom <= 0 else min(1.0, float(var_c[off].sum()) / denom)
        if lam < 1.0:
            full = corr * (1.0 - lam)
            full[np.diag_indices(6)] = 1.0
            candidates.append((full * np.outer(d, d), 21))

    def bic(item):
        Sigma, k = item
        sign, logdet = np.linalg.slogdet(Sigma)
        if sign <= 0:
            return np.inf
        return n * (logdet + float(np.trace(np.linalg.solve(Sigma, S)))) + k * np.log(max(n, 2))

    return min(candidates, key=bic)[0]


def _correlated_moment(problem: _Problem, noise: _NoiseModel, r, J, t_hat) -> np.ndarray:
    """``mean_i E[c_i c_i^T | r]`` (6, 6) of the per-pose errors ``c`` when shared model
    errors correlate the residuals: the expectation-maximisation step for the per-pose
    covariance ``D`` (restricted likelihood).

    With ``Sigma = D + U U^T``, ``A = Sigma^-1`` and the fit's parameter covariance ``P``,
    ``E[c | r] = D A r`` and its uncertainty ``D - D A D + D A J P J^T A D``; without model
    errors (``A = D^-1``) this is ``r_i r_i^T + J_i P J_i^T``, the moment of the uncorrelated
    case.
    """
    n = len(r)
    W = problem.W                                         # (6 n, 6 n), W^T W = A
    A = W.T @ W
    D = _block_diagonal(noise.blocks(problem.G, problem.X0, t_hat))
    Jf = J.reshape(6 * n, problem.n_params)
    Jw = W @ Jf
    P = np.linalg.pinv(gram_rows(Jw, Jw))
    DA = D @ A
    c = DA @ r.ravel()
    DAJ = DA @ Jf
    V = D - DA @ D + DAJ @ P @ DAJ.T
    diag = V.reshape(n, 6, n, 6)[np.arange(n), :, np.arange(n), :]      # (n, 6, 6)
    cc = c.reshape(n, 6)
    return (np.einsum("na,nb->ab", cc, cc) + diag.sum(axis=0)) / n


def _camera_update(problem: _Problem, noise: _NoiseModel, model: str, loss: str, first: bool):
    """A new camera covariance (6, 6) from the residuals of the fit at the problem's base point.

    ``E[r_i r_i^T] = Sigma_i - J_i P J_i^T`` for the linearised weighted fit (``P`` the
    parameters' covariance), so ``mean_i (r_i r_i^T + J_i P J_i^T)`` estimates the mean
    ``Sigma_i``; the robot's known share is subtracted.  ``"camera"`` keeps the whole matrix
    (in the structure the residuals support, :func:`_structured`); ``"isotropic"`` keeps one level per
    block.  With a robust loss the levels come from the median absolute residual instead, so
    that outliers do not inflate them.  After the ``first`` fit, whose weights are arbitrary,
    ``P`` would be too: the 12 fitted parameters are then accounted for by dividing the sum
    of squares by ``n - 2`` instead.
    """
    (X, Y, r, R_hat, t_hat), J = problem.base()
    n = len(r)
    if first:
        S = np.einsum("na,nb->ab", r, r) / max(n - 2, 1)
    elif noise.modes is not None:
        S = _correlated_moment(problem, noise, r, J, t_hat)
    else:
        Jw = _whiten(problem.W, J).reshape(6 * n, problem.n_params)
        P = np.linalg.pinv(gram_rows(Jw, Jw))
        S = (np.einsum("na,nb->ab", r, r) + np.einsum("nai,ij,nbj->ab", J, P, J)) / n
    share = noise.robot_share(problem.G, X, t_hat)
    if not np.isscalar(share):
        S = S - share
    if loss != "linear":
        levels = np.array([robust_scale(r[:, :3]), robust_scale(r[:, 3:])]) ** 2
        if not np.isscalar(share):
            levels = levels - np.array([np.trace(share[:3, :3]), np.trace(share[3:, 3:])]) / 3.0
        return np.diag(np.repeat(np.maximum(levels, _NOISE_FLOOR ** 2), 3))
    if model == "isotropic":
        levels = np.array([np.trace(S[:3, :3]), np.trace(S[3:, 3:])]) / 3.0
        return np.diag(np.repeat(np.maximum(levels, _NOISE_FLOOR ** 2), 3))
    S = 0.5 * (S + S.T)
    # A covariance: eigenvalues clipped at a floor (the robot's share can exceed the sample).
    lam, V = np.linalg.eigh(S)
    S = (V * np.maximum(lam, max(_NOISE_FLOOR ** 2, 1e-10 * lam[-1]))) @ V.T
    return _structured(S, r)


# ----------------------------------------------------------------------------- options

def _check_noise(name, value, length_scale=1.0):
    if value is None:
        return None
    v = float(value)
    if not np.isfinite(v) or v < 0:
        raise InvalidInputError(f"{name} must be a finite number >= 0 or None, got {value!r}")
    return v / length_scale


def _length_weights(length_scale: float) -> np.ndarray:
    """``D`` with ``D Sigma D`` the covariance of ``[omega, v / length_scale]``."""
    return np.array([1.0] * 3 + [1.0 / length_scale] * 3)


def _check_covariances(name, value, shape, length_scale):
    """A user's (..., 6, 6) camera-frame covariance(s) in normalised length units."""
    if value is None:
        return None
    S = np.asarray(value, dtype=float)
    if S.shape != shape:
        raise InvalidInputError(f"{name} must have shape {shape} ([omega (rad), v (length)] in "
                                f"the camera frame), got {S.shape}")
    if not np.all(np.isfinite(S)):
        raise InvalidInputError(f"{name} holds NaN or inf")
    if not np.allclose(S, np.swapaxes(S, -1, -2), rtol=1e-8, atol=1e-300):
        raise InvalidInputError(f"{name} must be symmetric")
    lam = np.linalg.eigvalsh(S)
    if np.any(lam <= 0):
        where = "" if S.ndim == 2 else f" (pose {int(np.argmin(lam.min(axis=-1)))})"
        raise InvalidInputError(f"{name} must be positive definite{where}")
    D = _length_weights(length_scale)
    return S * D[:, None] * D[None, :]


# The covariance of correlated residuals is one (6 n, 6 n) matrix (and the camera noise's
# update takes products of them): at most this many poses, 26 MB per matrix.
MAX_POSES_WITH_MODES = 300


def _check_modes(value, n, length_scale):
    """The user's robot error modes (n, 6, k) in normalised length units, or None."""
    if value is None:
        return None
    M = np.asarray(value, dtype=float)
    if M.ndim != 3 or M.shape[:2] != (n, 6) or M.shape[2] < 1:
        raise InvalidInputError(
            f"robot_error_modes must have shape (n, 6, k) = ({n}, 6, k), k >= 1 (flange twists "
            f"[omega (rad), v (length)] per unit of k shared model errors), got {M.shape}")
    if not np.all(np.isfinite(M)):
        raise InvalidInputError("robot_error_modes holds NaN or inf")
    if n > MAX_POSES_WITH_MODES:
        raise InvalidInputError(
            f"robot_error_modes with {n} poses: at most {MAX_POSES_WITH_MODES} (their covariance "
            "is one (6 n, 6 n) matrix); select poses first")
    return M * _length_weights(length_scale)[None, :, None]


def _robot_covariance(rob_r, rob_t):
    if not (rob_r > 0 or rob_t > 0):
        return None
    return np.diag([rob_r ** 2] * 3 + [rob_t ** 2] * 3)


# ----------------------------------------------------------------------------- the solver

def solve_maximum_likelihood(motions: PoseMotions, *, noise_model: str = "camera",
                             rotation_noise=None, translation_noise=None, camera_covariance=None,
                             pose_covariances=None, robot_rotation_noise=0.0,
                             robot_translation_noise=0.0, robot_error_modes=None,
                             setup: str = "eye_in_hand",
                             starts=("park", "horaud", "daniilidis"), estimate_scale: bool = False,
                             loss: str = "linear",
                             f_scale: float = 3.0, max_nfev: int = 100,
                             length_scale: float = 1.0):
    """Joint maximum-likelihood X and Y from the absolute poses (``G_i X C_i = Y``).

    Minimises ``sum_i |W_i r_i|^2`` (module docstring) over ``X`` and ``Y`` on SE(3) x SE(3) with
    an analytic Jacobian, ``W_i^T W_i = Sigma_i^-1``.

    Parameters
    ----------
    motions : PoseMotions
        Its normalised poses (already in the solver's form, see :func:`absolute_poses`); its
        pair set is not used: every pose enters once.
    noise_model : {"camera", "isotropic"}, default "camera"
        How the camera's noise covariance is estimated when it is not given: ``"camera"``, a
        full 6x6 covariance of ``[w, v]`` constant in the camera frame (a depth error several
        times the lateral one, rotation-translation correlations), or of a simpler structure
        (diagonal, isotropic) where the residuals do not support the full one; ``"isotropic"``, one level for
        the rotation components and one for the translation components.
    rotation_noise, translation_noise : float, optional
        Standard deviation of each camera rotation component (rad) and translation component
        (input length unit); a given level fixes that block (isotropic), the other, if None, is
        estimated.
    camera_covariance : array_like, shape (6, 6), optional
        The camera's covariance of ``[w (rad), v (length)]``, camera frame, fixed.
    pose_covariances : array_like, shape (n, 6, 6), optional
        One such covariance per pose (e.g. from each ``cv2.solvePnP``'s Jacobian), fixed.
    robot_rotation_noise, robot_translation_noise : float, default 0.0
        Standard deviations of a twist error of each robot pose in the flange frame (rad,
        length); 0 trusts the robot.  Mapped into each residual by the pose (eye-in-hand:
        ``-Ad(X^-1)``; eye-to-hand: ``Ad(X^-1 G_i^-1)``), so ``Sigma_i = Sigma_C + B_i
        Sigma_G B_i^T`` (the robot poses marginalised out, exact for the linearised model).
    robot_error_modes : array_like, shape (n, 6, k), optional
        Errors of the robot poses that are shared by all of them: an imperfect kinematic
        model (link lengths, twists, joint zero offsets) moves every pose by a smooth function
        of its configuration.  Column ``j`` of pose ``i`` is the flange-frame twist
        ``[omega (rad), v (length)]`` of gripper2base that one standard deviation of model
        parameter ``j`` causes (the parameters independent, of unit variance); e.g. the
        derivative of the forward kinematics with respect to the DH parameters times their
        uncertainty (:func:`axxb_cv.synthetic.rigs.dh_error_modes`).  The residuals of
        different poses are then correlated, ``Cov(r_i, r_j) = B_i M_i M_j^T B_j^T``: the fit
        weighs the poses by the whole (6 n, 6 n) covariance (the model errors marginalised
        out) and ``covariance`` includes what they leave unresolved, which no per-pose noise
        can describe (a model error that moves every pose alike biases X).  At most
        ``MAX_POSES_WITH_MODES`` (300) poses.
    setup : {"eye_in_hand", "eye_to_hand"}
        Where the robot's flange frame is (for the robot's noise): supplied by
        :func:`axxb_cv.calibrate_hand_eye`.
    starts : sequence of str, default ("park", "horaud", "daniilidis")
        Closed forms the fit starts from (Y from the mean of ``G_i X C_i``).  The first start
        estimates the noise; every other start is refitted with that noise model and the
        lowest cost wins.  Starts that end in different minima are reported in
        ``extras["notes"]``.
    estimate_scale : bool, default False
        Estimate the camera's length unit relative to the robot's, ``lambda``, jointly with
        X and Y: the camera then measures ``lambda`` times the robot's lengths (a monocular
        sensor's unknown scale; a PnP target whose size or focal length is slightly wrong,
        which scales every depth).  X and Y stay in the robot's unit.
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
        information at the solution marginalised over Y (with a robust loss, rows weighted by
        the loss's IRLS weights).  ``"covariance_XY"``: the joint (12, 12) of ``[xi_X, xi_Y]``
        (``Y exp(xi_Y)``, same units), marginalised over the scale if estimated.  ``"Y"``: the other fixed transform (target2base eye-in-hand,
        target2gripper eye-to-hand) in the frames of :func:`absolute_poses`.
        ``"camera_covariance"``: the camera covariance (6, 6), given or estimated (absent with
        ``pose_covariances``).  ``"noise"``: ``(rotation sigma (rad), translation sigma
        (length))``, the RMS standard deviations of its blocks.  ``"initial"``: the first
        start (4, 4).  ``"n_fits"``: fits run from the first start.  With ``estimate_scale``,
        ``"scale"`` (``lambda``, unitless) and ``"scale_std"``, its standard error.  ``"notes"``: what the caller should know.

    Notes
    -----
    Noise estimation: fit, estimate the camera covariance from the residuals with the
    parameters' share added back (:func:`_camera_update`), refit, until the covariance changes
    by less than 0.1 % (at most 8 fits).  Solver: with the linear loss each fit is a
    Gauss-Newton / Levenberg-Marquardt iteration on the 12x12 normal equations
    (``_gauss_newton``); with a robust loss, :func:`scipy.optimize.least_squares` (``trf``).

    Raises
    ------
    DegenerateMotionError
        When the poses do not determine X and Y (the Fisher information is singular).
    """
    check_loss(loss, f_scale)
    if f_scale is None:
        raise InvalidInputError("f_scale must be a number of standard deviations, got None")
    if noise_model not in NOISE_MODELS:
        raise InvalidInputError(f"noise_model={noise_model!r}; expected one of {NOISE_MODELS}")
    if setup not in _SETUPS:
        raise InvalidInputError(f"setup={setup!r}; expected one of {_SETUPS}")
    starts = _check_starts(starts)
    s = float(length_scale)
    n = motions.n_poses
    sig_r = _check_noise("rotation_noise", rotation_noise)
    sig_t = _check_noise("translation_noise", translation_noise, s)
    rob_r = _check_noise("robot_rotation_noise", robot_rotation_noise) or 0.0
    rob_t = _check_noise("robot_translation_noise", robot_translation_noise, s) or 0.0
    fixed = _check_covariances("camera_covariance", camera_covariance, (6, 6), s)
    per_pose = _check_covariances("pose_covariances", pose_covariances, (n, 6, 6), s)
    given = [k for k, v in (("rotation_noise/translation_noise", sig_r if sig_t is None else sig_t),
                            ("camera_covariance", fixed), ("pose_covariances", per_pose))
             if v is not None]
    if len(given) > 1:
        raise InvalidInputError(f"give one camera noise description, not {' and '.join(given)}")
    model = "isotropic" if (sig_r is not None or sig_t is not None) else noise_model

    G, C = absolute_poses(motions)
    first, *others = _starts(motions, G, C, starts)
    X, Y = first
    if per_pose is not None or fixed is not None:
        camera, estimate = (per_pose if per_pose is not None else fixed), None
    else:
        # A first pass without known levels weighs radians and normalised lengths equally;
        # given levels stay fixed.
        camera = np.diag([1.0 if sig_r is None else max(sig_r, _NOISE_FLOOR) ** 2] * 3
                         + [1.0 if sig_t is None else max(sig_t, _NOISE_FLOOR) ** 2] * 3)
        estimate = (sig_r is None, sig_t is None)
    modes = _check_modes(robot_error_modes, n, s)
    noise = _NoiseModel(camera, _robot_covariance(rob_r, rob_t), setup, modes)

    fits = 0
    scale = 1.0 if estimate_scale else None     # the camera's length unit, robot's = 1
    base = None        # the evaluation at the current (X, Y), shared by the problems around it
    while True:
        problem, x = _fit(G, C, X, Y, noise, base, loss, f_scale, max_nfev, scale)
        fits += 1
        X, Y = problem.transforms(x)
        scale = None if scale is None else problem.scale(x)
        base = None
        rounds = _MAX_ROUNDS if noise.modes is None else _MAX_ROUNDS_CORRELATED
        if estimate is None or not any(estimate) or fits >= rounds:
            break
        around = _problem_at(G, C, X, Y, noise, None, scale)
        new = _camera_update(around, noise, model, loss, first=fits == 1)
        # A given level keeps its block.
        new[:3, :3] = new[:3, :3] if estimate[0] else noise.camera[:3, :3]
        new[3:, 3:] = new[3:, 3:] if estimate[1] else noise.camera[3:, 3:]
        if not all(estimate):
            new[:3, 3:] = new[3:, :3] = 0.0
        d = np.sqrt(np.diag(noise.camera))
        change = float(np.max(np.abs(new - noise.camera) / np.outer(d, d)))
        noise.camera = new
        base = around.base()
        if change < _NOISE_RTOL and fits > 1:
            break

    notes = []
    X, Y, base, scale = _other_starts(G, C, X, Y, base, others, noise, loss, f_scale, max_nfev,
                                      notes, scale)

    # Fisher information at the solution, in right-perturbation coordinates (p = 0).
    problem = _problem_at(G, C, X, Y, noise, base, scale)
    zero = problem.zero()
    # Whether X and Y are determined is a property of the model, not of the noise levels,
    # whose ratio can be extreme (a level at its floor on exact data): test the unwhitened one.
    raw = problem.raw_jacobian(zero).reshape(-1, problem.n_params)
    require_full_rank(gauss_newton_factor(gram_rows(raw, raw)), "maximum-likelihood")
    J = problem.jacobian(zero)
    if loss != "linear":
        w = _robust_weights(problem.residuals(zero), loss, float(f_scale))
        J = np.sqrt(w)[:, None] * J
    information_inverse = np.linalg.inv(gram_rows(J, J))
    cov = information_inverse[:6, :6]
    # Every length handed back is in the input's unit (only X itself stays normalised: the
    # registry rescales it).
    joint = information_inverse[:12, :12]
    joint = _covariance_to_input_unit(_covariance_to_input_unit(joint, s, 6), s, 0)
    extras = {"covariance": _covariance_to_input_unit(cov, s), "Y": _to_input_unit(Y, s),
              "covariance_XY": joint, "initial": _to_input_unit(first[0], s), "n_fits": fits,
              "notes": notes}
    if scale is not None:
        extras["scale"] = float(scale)
        extras["scale_std"] = float(scale * np.sqrt(information_inverse[12, 12]))
    if noise.camera.ndim == 2:
        cam = _covariance_to_input_unit(noise.camera, s)
        extras["camera_covariance"] = cam
        extras["noise"] = (float(np.sqrt(np.trace(cam[:3, :3]) / 3)),
                           float(np.sqrt(np.trace(cam[3:, 3:]) / 3)))
    return X[:3, :3], X[:3, 3], extras


def _check_starts(starts):
    """``starts`` as a tuple of method names of closed forms on corresponding motions."""
    from ..registry import Kind, get_method, method_name

    if isinstance(starts, str):
        starts = (starts,)
    try:
        names = tuple(starts)
    except TypeError:
        raise InvalidInputError(f"starts={starts!r}; expected a sequence of method names") from None
    if not names:
        raise InvalidInputError("starts must name at least one method to start from")
    out = []
    for item in names:
        name = method_name(item)            # raises InvalidInputError for an unknown name
        if get_method(name).kind not in (Kind.PAIRS, Kind.MOTIONS):
            raise InvalidInputError(f"starts: {name!r} cannot start maximum likelihood (it is not "
                                    "a method on corresponding motions)")
        out.append(name)
    return tuple(out)


def _problem_at(G, C, X, Y, noise: _NoiseModel, base=None, scale=None) -> _Problem:
    """The problem around ``(X, Y)`` (and the camera's ``scale``, None: fixed at 1) whitened by
    ``noise`` (at the predicted poses there)."""
    problem = _Problem(G, C, X, Y, np.eye(6), base, scale)
    t_hat = problem.base()[0][4] if noise.depends_on_pose else None
    problem.W = noise.whitening(G, X, t_hat)
    return problem


# With the robot's noise the weights depend on X (its share reaches each residual through
# X): the fit is repeated with the weights of its own end, at most this many times, until it
# moves by less than _SAME_MINIMUM.
_REWEIGHTS = 3


def _fit(G, C, X, Y, noise, base, loss, f_scale, max_nfev, scale=None):
    """A weighted fit from ``(X, Y)``: the problem around its start and its minimiser.

    When the weights depend on the point (the robot's noise), the fit is repeated from its
    end with that end's weights, so that different starts minimise the same cost.
    """
    for _ in range(_REWEIGHTS if noise.depends_on_pose else 1):
        problem = _problem_at(G, C, X, Y, noise, base, scale)
        x = _minimise(problem, loss, f_scale, max_nfev)
        if not noise.depends_on_pose:
            break
        X1, Y1 = problem.transforms(x)
        moved = max(_distance(X, X1), _distance(Y, Y1))
        X, Y, base = X1, Y1, None
        scale = None if scale is None else problem.scale(x)
        if moved < _SAME_MINIMUM:
            break
    return problem, x


def _minimise(problem: _Problem, loss, f_scale, max_nfev) -> np.ndarray:
    if loss == "linear":
        return _gauss_newton(problem, max_nfev)
    # scipy.optimize costs a large share of a fresh process's first call: imported only for
    # the robust losses, which need its loss functions.
    from scipy.optimize import least_squares

    return least_squares(problem.residuals, problem.zero(), jac=problem.jacobian, loss=loss,
                         f_scale=float(f_scale), method="trf", max_nfev=max_nfev,
                         xtol=1e-12, ftol=1e-12, gtol=1e-12).x


def _cost(problem: _Problem, loss, f_scale) -> float:
    f = problem.residuals(problem.zero())
    if loss == "linear":
        return float(f @ f)
    z = (f / float(f_scale)) ** 2
    rho = {"huber": lambda: np.where(z <= 1, z, 2 * np.sqrt(z) - 1),
           "soft_l1": lambda: 2 * (np.sqrt(1 + z) - 1),
           "cauchy": lambda: np.log1p(z),
           "arctan": lambda: np.arctan(z)}[loss]()
    return float(rho.sum())


def _other_starts(G, C, X, Y, base, others, noise, loss, f_scale, max_nfev, notes, scale):
    """Refit from the other starts with the final noise model; keep the lowest cost."""
    if not others:
        return X, Y, base, scale
    best = _problem_at(G, C, X, Y, noise, base, scale)
    best_cost = _cost(best, loss, f_scale)
    ends = []
    for name, (X0, Y0) in others:
        if _distance(X0, X) < _SAME_MINIMUM and _distance(Y0, Y) < _SAME_MINIMUM:
            continue
        # (from the first fit's scale: the closed forms' X has the camera's length unit)
        problem, x = _fit(G, C, X0, Y0, noise, None, loss, f_scale, max_nfev, scale)
        X1, Y1 = problem.transforms(x)
        scale1 = None if scale is None else problem.scale(x)
        at = _problem_at(G, C, X1, Y1, noise, None, scale1)
        cost = _cost(at, loss, f_scale)
        # A different minimum: elsewhere, at a clearly different cost (the first fit's end is
        # the minimum of the noise model before its last update, a hair from this one's).
        far = _distance(X1, X) > _SAME_MINIMUM and abs(cost - best_cost) > 1e-6 * best_cost
        ends.append((name, cost, far))
        if cost < best_cost * (1 - 1e-12):
            X, Y, best, best_cost, scale = X1, Y1, at, cost, scale1
    distinct = [(name, cost) for name, cost, far in ends if far]
    if distinct:
        notes.append(
            "maximum likelihood: the fit ends in different minima from different closed-form "
            "starts (" + ", ".join(f"{name}: cost {cost:.4g}" for name, cost in distinct)
            + f"; kept cost {best_cost:.4g}): the poses may not determine X well, check the "
            "rotations' spread (axxb_cv.selection.diagnose)")
    return X, Y, best.base(), scale


def _distance(T1, T2) -> float:
    """A size of ``T1^-1 T2`` (rad, normalised length): the larger of its angle and shift."""
    D = geo.se3_inverse(T1) @ T2
    return max(float(geo.rotation_angle(D[None, :3, :3])[0]), float(np.linalg.norm(D[:3, 3])))


def _to_input_unit(T: np.ndarray, s: float) -> np.ndarray:
    """A transform (4, 4) with its translation multiplied by the length scale ``s``."""
    out = np.array(T, dtype=float, copy=True)
    out[:3, 3] *= s
    return out


def _covariance_to_input_unit(cov: np.ndarray, s: float, at: int = 0) -> np.ndarray:
    """A covariance whose ``[omega, v]`` block starts at row ``at``: ``v`` normalised -> input units.

    (6, 6) for X alone; for the joint (12, 12) of ``[xi_X, xi_Y]`` applied at 0 and at 6.
    """
    out = np.array(cov, dtype=float, copy=True)
    out[at + 3:at + 6, :] *= s
    out[:, at + 3:at + 6] *= s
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


def _with_Y(G, C, X):
    """``(X, Y)`` with Y the mean of ``G_i X C_i`` (chordal mean of the rotations)."""
    loops = G @ X @ C
    return X, geo.make_transform(_rotation_mean(loops[:, :3, :3]), loops[:, :3, 3].mean(axis=0))


def _starts(motions: PoseMotions, G, C, names):
    """``[(X, Y), (name, (X, Y)), ...]``: the first start, then the others that could be solved.

    Park (the usual first) runs on the explicit motions of ``_start_pairs``; any other closed
    form on the recording's own pairs.  A start whose closed form fails on these data is
    skipped, unless it is the first.
    """
    from . import solve  # the registry loads the solvers lazily

    out = []
    for k, name in enumerate(names):
        try:
            if name == "park" and k == 0:
                i, j = _start_pairs(len(G))
                A = geo.se3_inverse(G[j]) @ G[i]
                B = C[j] @ geo.se3_inverse(C[i])
                R0, t0 = park_from_motions(A, B)
                X = geo.make_transform(geo.project_to_so3(R0), np.asarray(t0))
            else:
                X = solve(motions, name)
                X[:3, 3] /= motions.length_scale
        except (DegenerateMotionError, HandEyeError):
            if k == 0:
                raise
            continue
        start = _with_Y(G, C, X)
        out.append(start if k == 0 else (name, start))
    return out
