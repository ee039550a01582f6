"""The reprojection-error refinement: X, the target's pose, the robot poses and (optionally)
the intrinsics and the board's scale and shape, from the detected corners.

Model.  Corner ``j`` of view ``i`` is observed at

    p_ij = project(K, dist, T_i P_j) + e_ij,     e_ij ~ N(0, sigma_px^2 I_2)
    T_i  = inv(X) inv(G_i) Y      (eye-in-hand: X = cam2gripper, Y = target2base)
    T_i  = inv(X) G_i Y           (eye-to-hand: X = cam2base,    Y = target2gripper)

where ``G_i`` (gripper2base) is the true robot pose.  The robot reports ``G~_i = G_i exp(-d_i)``
with ``d_i ~ N(0, diag(s_rot^2 I_3, s_len^2 I_3))`` (``[omega, v]``); so ``G_i = G~_i exp(d_i)`` and
each view carries six nuisance parameters with that prior.  ``P_j = s [x_j, y_j, 0] +
[0, 0, sum_k c_k b_k(x_j, y_j)]`` with the board scale ``s`` (1 unless estimated) and the
shape coefficients ``c`` of :meth:`Board.shape_basis` (0 unless estimated).

The maximum-likelihood estimate minimises ``sum_ij rho(|p_ij - ^p_ij| / sigma_px) +
sum_i |d_i / s|^2 / 2`` (``rho`` Huber's loss on each corner's residual norm; quadratic up to 3
sigma, so Gaussian noise loses under 1 % of efficiency while a mis-detected corner is bounded)
by Levenberg-Marquardt with the per-view parameters eliminated by their Schur complement
(bundle adjustment's reduced camera system, here with 6 parameters per view).  The noise
levels ``sigma_px``, ``s_rot``, ``s_len`` are estimated from the residuals by variance
component estimation (Foerstner's iteration: each group's weighted square sum over its
redundancy) unless given.  The covariance of every parameter is the inverse of the (reduced)
Fisher information at the solution, with the estimated noise levels: evaluated at the true
parameters and noise levels, the same matrix is the Cramer-Rao bound of this model
(:func:`fisher_covariance`).

Jacobians are exact chain rules: the projection's derivative in the camera point (central
differences of the closed-form model, accurate to ~1e-10), then adjoints for X, Y and the
robot poses (``A exp(xi) = exp(Ad(A) xi) A``), ``T_i exp(xi)`` for a right perturbation.

Lengths are divided by the median camera-to-target distance inside, so the iteration and its
tolerances do not depend on the length unit.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import geometry as geo
from ..errors import DegenerateMotionError
from ._camera import project

__all__ = ["Refinement", "refine_reprojection", "fisher_covariance", "HUBER_K"]

#: Huber threshold in units of the pixel noise (per corner, on the residual's norm).
HUBER_K = 3.0

_ROBOT_FLOOR = 1e-9          # smallest robot noise the variance estimate may reach (normalised)


@dataclass
class _Problem:
    """What the iteration holds fixed: observations, measured robot poses, the board."""

    G_meas: np.ndarray        # (n, 4, 4) measured gripper2base, normalised lengths
    pixels: np.ndarray        # (n, N, 2)
    mask: np.ndarray          # (n, N) bool: corner observed
    P0: np.ndarray            # (N, 3) flat board points, normalised
    basis: np.ndarray         # (N, 3) shape basis b_k at the points
    setup: str
    n_dist: int               # distortion coefficients refined (with the intrinsics)
    refine_intrinsics: bool
    board_scale: bool
    board_shape: bool
    robot_free: bool          # the robot poses carry nuisance parameters

    @property
    def n_global(self) -> int:
        return (12 + (4 + self.n_dist if self.refine_intrinsics else 0)
                + int(self.board_scale) + (3 if self.board_shape else 0))


@dataclass
class _State:
    X: np.ndarray             # (4, 4)
    Y: np.ndarray             # (4, 4)
    G: np.ndarray             # (n, 4, 4) corrected robot poses
    intr: np.ndarray          # (4,) fx, fy, cx, cy
    dist: np.ndarray          # (8,)
    scale: float
    shape: np.ndarray         # (3,) normalised

    def copy(self) -> "_State":
        return _State(self.X.copy(), self.Y.copy(), self.G.copy(), self.intr.copy(),
                      self.dist.copy(), self.scale, self.shape.copy())


@dataclass
class Refinement:
    """The refined calibration and its uncertainty (lengths in the input's unit).

    Attributes
    ----------
    X, Y : ndarray, shape (4, 4)
        X (cam2gripper or cam2base) and the target's pose (target2base or target2gripper).
    T_gripper2base : ndarray, shape (n, 4, 4)
        The robot poses as the refinement estimates them (the measured ones corrected).
    T_target2cam : ndarray, shape (n, 4, 4)
        The camera's view of the target the model predicts.
    camera_matrix : ndarray, shape (3, 3); dist_coeffs : ndarray, shape (8,)
    board_scale : float
    board_shape : ndarray, shape (3,)
        Shape coefficients ``c`` of :meth:`Board.shape_basis` (input length unit).
    residuals : ndarray, shape (n, N, 2)
        Observed minus predicted pixels (NaN where a corner was not observed).
    pixel_noise : float
        The estimated corner noise ``sigma_px`` (pixels).
    robot_noise : tuple of float or None
        The estimated (or given) robot noise ``(deg, length)``; None when the poses were exact.
    covariance : ndarray, shape (6, 6)
        Of X's right perturbation ``X exp(xi)``, ``[omega (rad), v (length)]``.
    covariance_global : ndarray
        Of all the global parameters (``parameter_names``), same conventions.
    cost : float
        The final robust cost (whitened).
    iterations : int
    """

    X: np.ndarray
    Y: np.ndarray
    T_gripper2base: np.ndarray
    T_target2cam: np.ndarray
    camera_matrix: np.ndarray
    dist_coeffs: np.ndarray
    board_scale: float
    board_shape: np.ndarray
    residuals: np.ndarray
    pixel_noise: float
    robot_noise: tuple | None
    covariance: np.ndarray
    covariance_global: np.ndarray
    parameter_names: list = field(default_factory=list)
    cost: float = 0.0
    iterations: int = 0
    chi2: float = 0.0

    @property
    def per_view_rms_px(self) -> np.ndarray:
        """RMS reprojection residual of each view (pixels), shape (n,)."""
        sq = np.nansum(self.residuals ** 2, axis=(1, 2))
        count = np.sum(np.isfinite(self.residuals[..., 0]), axis=1)
        return np.sqrt(sq / np.maximum(count, 1))

    @property
    def rms_px(self) -> float:
        """RMS reprojection residual over every observed corner (pixels, per corner's norm)."""
        return float(np.sqrt(np.nanmean(np.sum(self.residuals ** 2, axis=-1))))


def _chain(problem: _Problem, state: _State) -> np.ndarray:
    """target2cam of every view, (n, 4, 4), from X, Y and the corrected robot poses."""
    M = geo.se3_inverse(state.G) if problem.setup == "eye_in_hand" else state.G
    return geo.se3_inverse(state.X) @ M @ state.Y


def _points(problem: _Problem, state: _State) -> np.ndarray:
    P = problem.P0 * state.scale
    P[:, 2] += problem.basis @ state.shape
    return P


def _predict(problem: _Problem, state: _State):
    """Predicted pixels (n, N, 2), camera-frame points (n, N, 3), poses (n, 4, 4), points (N, 3)."""
    T = _chain(problem, state)
    P = _points(problem, state)
    Pc = np.einsum("nij,mj->nmi", T[:, :3, :3], P) + T[:, None, :3, 3]
    return project(Pc, *state.intr, state.dist), Pc, T, P


def _projection_jacobians(problem: _Problem, state: _State, Pc: np.ndarray):
    """d pixel / d camera point (n, N, 2, 3) and d pixel / d intrinsics (n, N, 2, 4 + n_dist).

    Central differences of the closed-form projection: the model is smooth and cheap, and a
    step of 1e-6 of the depth gives derivatives accurate to ~1e-10 relative.
    """
    h = 1e-6 * np.median(Pc[..., 2])
    D = np.empty(Pc.shape[:2] + (2, 3))
    for k in range(3):
        step = np.zeros(3)
        step[k] = h
        D[..., k] = (project(Pc + step, *state.intr, state.dist)
                     - project(Pc - step, *state.intr, state.dist)) / (2 * h)
    if not problem.refine_intrinsics:
        return D, None
    columns = []
    for k in range(4 + problem.n_dist):
        intr, dist = state.intr.copy(), state.dist.copy()
        if k < 4:
            hk = 1e-6 * max(abs(intr[k]), 1.0)
            intr[k] += hk
            up = project(Pc, *intr, dist)
            intr[k] -= 2 * hk
            down = project(Pc, *intr, dist)
        else:
            hk = 1e-7
            dist[k - 4] += hk
            up = project(Pc, *intr, dist)
            dist[k - 4] -= 2 * hk
            down = project(Pc, *intr, dist)
        columns.append((up - down) / (2 * hk))
    return D, np.stack(columns, axis=-1)


def _jacobians(problem: _Problem, state: _State, Pc, T, P):
    """Jacobians of the pixels: global (n, N, 2, n_global) and per-view robot (n, N, 2, 6)."""
    D, D_intr = _projection_jacobians(problem, state, Pc)
    R = T[:, :3, :3]
    # Right perturbation of T: d(T exp(xi) P) = R (omega x P + v) = R [-hat(P), I] xi.
    # Stacked matmuls rather than einsum: BLAS-backed over the (view, corner) axes.
    RD = D @ R[:, None]                                             # (n, N, 2, 3): D R
    J_T = np.concatenate([-(RD @ geo.hat(P)[None]), RD], axis=-1)
    Ad_Tinv = geo.se3_adjoint(geo.se3_inverse(T))                   # (n, 6, 6)
    columns = [-(J_T @ Ad_Tinv[:, None]), J_T]                     # X, then Y
    if problem.refine_intrinsics:
        columns.append(D_intr)
    if problem.board_scale:
        columns.append(RD @ problem.P0[None, :, :, None])
    if problem.board_shape:
        # d P / d c_k = [0, 0, b_k]: the camera-frame derivative is R's third column times b_k.
        columns.append(RD[..., 2][..., None] * problem.basis[None, :, None, :])
    J_g = np.concatenate(columns, axis=-1)
    J_d = None
    if problem.robot_free:
        if problem.setup == "eye_in_hand":
            # inv(G exp(e)) = exp(-e) inv(G): T = inv(X) exp(-e) inv(G) Y = T exp(-Ad(inv(Y) G) e).
            J_d = -(J_T @ geo.se3_adjoint(geo.se3_inverse(state.Y) @ state.G)[:, None])
        else:
            # T = inv(X) G exp(e) Y = T exp(Ad(inv(Y)) e).
            J_d = J_T @ geo.se3_adjoint(geo.se3_inverse(state.Y))
    return J_g, J_d


def _apply(problem: _Problem, state: _State, dg: np.ndarray, dd: np.ndarray | None) -> _State:
    new = state.copy()
    new.X = state.X @ geo.se3_exp(dg[:6])
    new.Y = state.Y @ geo.se3_exp(dg[6:12])
    k = 12
    if problem.refine_intrinsics:
        new.intr = state.intr + dg[k:k + 4]
        new.dist[:problem.n_dist] = state.dist[:problem.n_dist] + dg[k + 4:k + 4 + problem.n_dist]
        k += 4 + problem.n_dist
    if problem.board_scale:
        new.scale = state.scale + dg[k]
        k += 1
    if problem.board_shape:
        new.shape = state.shape + dg[k:k + 3]
    if dd is not None:
        new.G = state.G @ geo.se3_exp(dd)
    return new


class _Evaluation:
    """Residuals, robust weights and cost of one state at given noise levels."""

    def __init__(self, problem: _Problem, state: _State, sigma_px: float, sigma_robot: np.ndarray):
        self.pred, self.Pc, self.T, self.P = _predict(problem, state)
        r = np.where(problem.mask[..., None], self.pred - problem.pixels, 0.0) / sigma_px
        self.r = r
        e = np.sqrt(np.sum(r * r, axis=-1))
        self.w = np.where(e <= HUBER_K, 1.0, HUBER_K / np.maximum(e, 1e-300)) * problem.mask
        rho = np.where(e <= HUBER_K, 0.5 * e * e, HUBER_K * e - 0.5 * HUBER_K ** 2) * problem.mask
        self.d = geo.se3_log(geo.se3_inverse(problem.G_meas) @ state.G) if problem.robot_free else None
        prior = 0.0 if self.d is None else 0.5 * float(np.sum((self.d / sigma_robot) ** 2))
        self.cost = float(np.sum(rho)) + prior
        self.chi2 = float(np.sum(r * r))


def _normal_equations(problem, state, ev: _Evaluation, sigma_px, sigma_robot):
    J_g, J_d = _jacobians(problem, state, ev.Pc, ev.T, ev.P)
    n, N = ev.w.shape
    # Rows (view, corner, axis) flattened so that the sums are matrix products.
    J_g = J_g.reshape(n, 2 * N, -1) / sigma_px
    w = np.repeat(ev.w, 2, axis=1)[..., None]                        # (n, 2N, 1)
    Wr = (ev.w[..., None] * ev.r).reshape(n, 2 * N, 1)
    JgW = J_g * w
    pg = J_g.shape[-1]
    Hgg = JgW.reshape(-1, pg).T @ J_g.reshape(-1, pg)
    bg = J_g.reshape(-1, pg).T @ Wr.ravel()
    if J_d is None:
        return Hgg, bg, None, None, None
    J_d = J_d.reshape(n, 2 * N, 6) / sigma_px
    Hgd = JgW.transpose(0, 2, 1) @ J_d
    Hdd = (J_d * w).transpose(0, 2, 1) @ J_d
    bd = (J_d.transpose(0, 2, 1) @ Wr)[..., 0]
    prior = 1.0 / sigma_robot ** 2
    Hdd = Hdd + np.diag(prior)
    bd = bd + ev.d * prior
    return Hgg, bg, Hgd, Hdd, bd


def _solve(Hgg, bg, Hgd, Hdd, bd, lam):
    """LM step (Marquardt's diagonal damping), the per-view blocks eliminated by Schur."""
    Hgg = Hgg + lam * np.diag(np.diag(Hgg))
    if Hgd is None:
        return np.linalg.solve(Hgg, -bg), None
    Hdd = Hdd + lam * np.einsum("nkk->nk", Hdd)[:, :, None] * np.eye(6)
    Hdd_inv = np.linalg.inv(Hdd)
    HgdHinv = Hgd @ Hdd_inv                                        # (n, pg, 6)
    S = Hgg - np.einsum("nkl,nml->km", HgdHinv, Hgd)
    rhs = -bg + np.einsum("nkl,nl->k", HgdHinv, bd)
    dg = np.linalg.solve(S, rhs)
    dd = -np.einsum("nkl,nl->nk", Hdd_inv, bd + np.einsum("nlk,l->nk", Hgd, dg))
    return dg, dd


def _covariances(Hgg, Hgd, Hdd):
    """Covariance of the global parameters and the diagonals of the per-view ones (whitened)."""
    if Hgd is None:
        return np.linalg.inv(Hgg), None
    Hdd_inv = np.linalg.inv(Hdd)
    HgdHinv = Hgd @ Hdd_inv
    S = Hgg - np.einsum("nkl,nml->km", HgdHinv, Hgd)
    cov_g = np.linalg.inv(S)
    # Cov(d_i) = Hdd^-1 + Hdd^-1 Hdg S^-1 Hgd Hdd^-1: only its diagonal is needed.
    extra = np.einsum("nkl,km,nmj->nlj", HgdHinv, cov_g, HgdHinv)
    diag_d = np.einsum("nkk->nk", Hdd_inv + extra)
    return cov_g, diag_d


def _iterate(problem, state, sigma_px, sigma_robot, max_iterations, tolerance=1e-10):
    """Levenberg-Marquardt at fixed noise levels; returns the state, its evaluation, count."""
    ev = _Evaluation(problem, state, sigma_px, sigma_robot)
    lam = 1e-4
    it = 0
    for it in range(1, max_iterations + 1):
        Hgg, bg, Hgd, Hdd, bd = _normal_equations(problem, state, ev, sigma_px, sigma_robot)
        improved = False
        for _ in range(12):
            dg, dd = _solve(Hgg, bg, Hgd, Hdd, bd, lam)
            trial = _apply(problem, state, dg, dd)
            ev_trial = _Evaluation(problem, trial, sigma_px, sigma_robot)
            if ev_trial.cost <= ev.cost:
                improved = True
                break
            lam *= 8.0
        if not improved:
            break
        decrease = ev.cost - ev_trial.cost
        state, ev = trial, ev_trial
        lam = max(lam / 4.0, 1e-9)
        step = float(np.max(np.abs(dg[:12])))
        if decrease <= tolerance * max(ev.cost, 1.0) or step < 1e-13:
            break
    return state, ev, it


def _normalised(T_gripper2base, X, Y, board, camera_matrix, dist, *, pixels, mask, setup,
                **flags) -> tuple[_Problem, _State, float]:
    """The problem and its state in normalised lengths (divided by ``L``, the median
    camera-to-target distance of the poses ``X``, ``Y``, ``T_gripper2base`` imply), and ``L``."""
    G = np.asarray(T_gripper2base, dtype=float)
    P_obj = board.object_points()
    depth = np.linalg.norm((geo.se3_inverse(X) @ (geo.se3_inverse(G) if setup == "eye_in_hand" else G)
                            @ Y)[:, :3, 3], axis=1)
    L = float(np.median(depth))
    if not np.isfinite(L) or L <= 0:
        raise DegenerateMotionError("the start poses put the target at no distance from the camera")
    Gn = G.copy()
    Gn[:, :3, 3] /= L
    Xn, Yn = np.array(X, float), np.array(Y, float)
    Xn[:3, 3] /= L
    Yn[:3, 3] /= L
    problem = _Problem(G_meas=Gn, pixels=np.asarray(pixels, float), mask=np.asarray(mask, bool),
                       P0=P_obj / L, basis=board.shape_basis(P_obj), setup=setup, **flags)
    K = np.asarray(camera_matrix, float)
    state = _State(X=Xn, Y=Yn, G=Gn.copy(), intr=np.array([K[0, 0], K[1, 1], K[0, 2], K[1, 2]]),
                   dist=np.asarray(dist, float).copy(), scale=1.0, shape=np.zeros(3))
    return problem, state, L


def refine_reprojection(T_gripper2base, pixels, mask, board, camera_matrix, dist, X0, Y0, *,
                        setup="eye_in_hand", robot_noise="auto", pixel_noise=None,
                        refine_intrinsics=False, n_dist=None, board_scale=False,
                        board_shape=False, max_iterations=100, noise_start=None) -> Refinement:
    """Minimise the reprojection error over X, Y and the nuisance parameters (module notes).

    Parameters
    ----------
    T_gripper2base : ndarray, shape (n, 4, 4)
        Measured robot poses (gripper2base, whatever the setup).
    pixels : ndarray, shape (n, N, 2)
        Detected corners (any value where ``mask`` is False).
    mask : ndarray of bool, shape (n, N)
        Which corners were observed in each view.
    board : Board
        The target; ``board.object_points()`` are the ``N`` points.
    camera_matrix : ndarray, shape (3, 3); dist : ndarray, shape (8,)
        Intrinsics (start values when ``refine_intrinsics``).
    X0, Y0 : ndarray, shape (4, 4)
        Start values (the pose-based calibration).
    setup : {"eye_in_hand", "eye_to_hand"}
    robot_noise : "auto", "exact" or (float, float)
        The robot poses' noise ``(degrees, length)`` per axis: ``"auto"`` estimates it with
        the corner noise (variance components); ``"exact"`` treats the poses as exact.
    pixel_noise : float, optional
        The corner noise (px); estimated from the residuals when None.
    refine_intrinsics : bool
        Refine fx, fy, cx, cy and the first ``n_dist`` distortion coefficients.
    board_scale, board_shape : bool
        Estimate the board's scale factor / its three shape coefficients.
    max_iterations : int
        Levenberg-Marquardt iterations per round of the noise estimate.
    noise_start : (float, (float, float)), optional
        Where the noise estimate starts: ``(pixel_noise, (degrees, length))``, e.g. another
        refinement's estimate on the same data (fewer rounds).

    Returns
    -------
    Refinement
    """
    robot_free = not (isinstance(robot_noise, str) and robot_noise == "exact")
    problem, state, L = _normalised(
        T_gripper2base, X0, Y0, board, camera_matrix, dist, pixels=pixels, mask=mask, setup=setup,
        n_dist=int(n_dist if n_dist is not None else 5), refine_intrinsics=refine_intrinsics,
        board_scale=board_scale, board_shape=board_shape, robot_free=robot_free)
    n = len(state.G)
    estimate_robot = robot_free and isinstance(robot_noise, str)
    if estimate_robot:
        # Started above typical arm repeatability (0.05 deg, 1e-3 of the working distance):
        # the variance iteration then approaches the estimate from above.
        sigma_robot = np.array([np.radians(0.05)] * 3 + [1e-3] * 3)
    elif robot_free:
        rot, length = robot_noise
        sigma_robot = np.array([np.radians(float(rot))] * 3 + [float(length) / L] * 3)
        sigma_robot = np.maximum(sigma_robot, _ROBOT_FLOOR)
    else:
        sigma_robot = np.ones(6)
    estimate_px = pixel_noise is None
    sigma_px = 1.0 if estimate_px else float(pixel_noise)
    if noise_start is not None:
        if estimate_px:
            sigma_px = float(noise_start[0])
        if estimate_robot and noise_start[1] is not None:
            rot, length = noise_start[1]
            sigma_robot = np.maximum(np.array([np.radians(rot)] * 3 + [length / L] * 3), _ROBOT_FLOOR)
    elif estimate_px:
        ev0 = _Evaluation(problem, state, 1.0, sigma_robot)
        e0 = np.sqrt(np.sum(ev0.r ** 2, axis=-1))[problem.mask]
        sigma_px = max(1.4826 * float(np.median(e0)) / 1.1774, 1e-6)  # median of a 2-d norm = 1.1774 sigma
    total_it = 0
    n_obs = 2 * int(problem.mask.sum())
    for round_ in range(30 if (estimate_px or estimate_robot) else 1):
        # After the first round the noise levels change little: a few iterations follow them,
        # and the last call below converges fully.
        state, ev, it = _iterate(problem, state, sigma_px, sigma_robot,
                                 max_iterations if round_ == 0 else 3)
        total_it += it
        if not (estimate_px or estimate_robot):
            break
        Hgg, _, Hgd, Hdd, _ = _normal_equations(problem, state, ev, sigma_px, sigma_robot)
        cov_g, diag_d = _covariances(Hgg, Hgd, Hdd)
        p_global = problem.n_global
        factors = []
        if robot_free:
            used = np.sum(diag_d / sigma_robot ** 2, axis=0)        # per component, summed over views
            prior_used = float(np.sum(used))
        else:
            prior_used = 0.0
        if estimate_px:
            redundancy = n_obs - (p_global + (6 * n if robot_free else 0) - prior_used)
            f = float(np.sum(ev.w[..., None] * ev.r ** 2)) / max(redundancy, 1.0)
            sigma_px *= np.sqrt(f)
            factors.append(f)
        if estimate_robot:
            for block in (slice(0, 3), slice(3, 6)):
                r_g = 3 * n - float(np.sum(used[block]))
                q = float(np.sum((ev.d[:, block] / sigma_robot[block]) ** 2))
                # Damped: a weakly estimable component can otherwise fall to the floor in one
                # round and stay there (its prior then pins the poses and keeps q small).
                f = min(max(q / max(r_g, 0.5), 0.25), 4.0)
                # A robot more precise than the corners can show: its posterior spread is
                # (almost) its prior, and a smaller noise level would not move X.
                settled = f < 1.0 and r_g < 0.05 * 3 * n
                if not settled:
                    sigma_robot[block] = np.maximum(sigma_robot[block] * np.sqrt(f), _ROBOT_FLOOR)
                factors.append(1.0 if settled or sigma_robot[block][0] <= _ROBOT_FLOOR else f)
        if max(abs(f - 1.0) for f in factors) < 0.01:
            break
    state, ev, it = _iterate(problem, state, sigma_px, sigma_robot, max_iterations)
    total_it += it
    Hgg, _, Hgd, Hdd, _ = _normal_equations(problem, state, ev, sigma_px, sigma_robot)
    cov_g, _ = _covariances(Hgg, Hgd, Hdd)
    # Back to the input's length unit: every length parameter times L.
    names, lengths = _parameter_names(problem)
    D = np.where(lengths, L, 1.0)
    cov_g = cov_g * D[:, None] * D
    X, Y, Gc = state.X.copy(), state.Y.copy(), state.G.copy()
    X[:3, 3] *= L
    Y[:3, 3] *= L
    Gc[:, :3, 3] *= L
    T = _chain(problem, state)
    T[:, :3, 3] *= L
    K_out = np.array([[state.intr[0], 0, state.intr[2]], [0, state.intr[1], state.intr[3]], [0, 0, 1.0]])
    residuals = np.where(problem.mask[..., None], problem.pixels - ev.pred, np.nan)
    robot = None
    if robot_free:
        robot = (float(np.degrees(np.sqrt(np.mean(sigma_robot[:3] ** 2)))),
                 float(np.sqrt(np.mean(sigma_robot[3:] ** 2)) * L))
    return Refinement(X=X, Y=Y, T_gripper2base=Gc, T_target2cam=T, camera_matrix=K_out,
                      dist_coeffs=state.dist.copy(), board_scale=float(state.scale),
                      board_shape=state.shape * L, residuals=residuals, pixel_noise=float(sigma_px),
                      robot_noise=robot, covariance=cov_g[:6, :6].copy(), covariance_global=cov_g,
                      parameter_names=names, cost=ev.cost, iterations=total_it,
                      chi2=ev.chi2 * sigma_px ** 2)


def _parameter_names(problem: _Problem):
    names = [f"X.{c}" for c in ("wx", "wy", "wz", "vx", "vy", "vz")]
    names += [f"Y.{c}" for c in ("wx", "wy", "wz", "vx", "vy", "vz")]
    lengths = [False] * 3 + [True] * 3 + [False] * 3 + [True] * 3
    if problem.refine_intrinsics:
        names += ["fx", "fy", "cx", "cy"] + ["k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6"][:problem.n_dist]
        lengths += [False] * (4 + problem.n_dist)
    if problem.board_scale:
        names.append("board_scale")
        lengths.append(False)
    if problem.board_shape:
        names += ["shape.c0", "shape.c1", "shape.c2"]
        lengths += [True] * 3
    return names, np.array(lengths)


def fisher_covariance(T_gripper2base_true, X, Y, board, camera_matrix, dist, *, setup="eye_in_hand",
                      pixel_noise, robot_noise=(0.0, 0.0), mask=None, refine_intrinsics=False,
                      n_dist=5, board_scale=False, board_shape=False) -> np.ndarray:
    """The Cramer-Rao bound of X under the reprojection model (module notes), shape (6, 6).

    The inverse Fisher information of the corners (white, ``pixel_noise`` px) and the robot
    poses (``robot_noise = (degrees, length)`` per axis; ``(0, 0)``: exact), at the true
    parameters, marginalised over the target's pose, the robot poses and whatever else the
    flags estimate.  Covariance of ``X exp(xi)``, ``[omega (rad), v (length)]``.
    """
    G = np.asarray(T_gripper2base_true, float)
    n, N = len(G), board.n_points
    mask = np.ones((n, N), bool) if mask is None else np.asarray(mask, bool)
    exact = robot_noise is None or (float(robot_noise[0]) == 0 and float(robot_noise[1]) == 0)
    problem, state, L = _normalised(
        G, X, Y, board, camera_matrix, dist, pixels=np.zeros((n, N, 2)), mask=mask, setup=setup,
        n_dist=n_dist, refine_intrinsics=refine_intrinsics, board_scale=board_scale,
        board_shape=board_shape, robot_free=not exact)
    sigma_robot = np.ones(6) if exact else np.maximum(
        np.array([np.radians(float(robot_noise[0]))] * 3 + [float(robot_noise[1]) / L] * 3), _ROBOT_FLOOR)
    ev = _Evaluation(problem, state, float(pixel_noise), sigma_robot)
    ev.w = mask.astype(float)   # the information of Gaussian noise: no robust down-weighting
    Hgg, _, Hgd, Hdd, _ = _normal_equations(problem, state, ev, float(pixel_noise), sigma_robot)
    cov, _ = _covariances(Hgg, Hgd, Hdd)
    D = np.array([1.0] * 3 + [L] * 3)
    return cov[:6, :6] * D[:, None] * D
