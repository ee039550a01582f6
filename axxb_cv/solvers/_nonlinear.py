"""Horaud & Dornaika (1995): rotation and translation of X refined simultaneously.

R. Horaud and F. Dornaika, "Hand-eye calibration", Int. J. Robotics Research 14(3), 1995;
review (Ma & Chirikjian) section 3.6.1, eq. 34.  Eq. 34 is a sum of squares over the motions
of a translation term ``R_X t_B - (R_A - I) t_X - t_A`` (weight ``lambda1``) and a rotation term
``n_A - R_X n_B`` on the rotation axes (weight ``lambda2``), plus a penalty ``lambda3 (1 -
|q_X|^2)^2`` that keeps the quaternion unit.  Here the rotation is parametrised minimally,
``R_X = R_0 exp(hat(omega))``, so the penalty is not needed: every parameter value is a rotation.

Every residual of eq. 34 is *linear* in ``z = [vec(R_X), t_X, 1]`` (13 numbers), so with the
linear loss the cost is the quadratic form ``z^T Q z / 2`` of one 13x13 matrix ``Q = sum_k
Z_k^T Z_k`` of moments of the motions (:class:`_Moments`): formed once in O(m), after which
every Gauss-Newton step costs O(1) whatever the number of motions (the motions' logarithms,
the moments and the final cost are one pass over them each), where
:func:`scipy.optimize.least_squares` would take an SVD of the (6 m x 6) Jacobian per step
(``benchmarks/README.md`` has the figures).  Robust losses weight each
residual by its size and stay with ``least_squares``.
"""
from __future__ import annotations

import numpy as np

from .. import geometry as geo
from ..errors import DegenerateMotionError, InvalidInputError
from ._common import (LOSSES, check_loss, gauss_newton_factor, gram_rows, park_rotation,
                      rank_deficient, require_full_rank, robust_scale, row_block)

__all__ = ["solve_nonlinear", "LOSSES"]

# A motion rotating less than this (rad) has no defined axis: its rotation rows get weight 0.
_AXIS_ANGLE_MIN = 1e-6

# Axes of rotations within this of pi (rad) have an arbitrary sign (n and -n are the same
# rotation); their camera axis is flipped to agree with the start value.
_NEAR_PI = np.pi - 0.2


def _rotation_features(w, kind):
    """Per motion, the vector compared by the rotation term, and whether it is defined.

    ``w (m, 3)`` are the motions' rotation vectors (``so3_log``).  ``"axis"``: the unit axis
    ``n`` (eq. 34); ``"quaternion"``: the quaternion's vector part ``sin(theta / 2) n`` (that of
    eq. 18's ``q_A q_X = q_X q_B``), whose noise does not grow as the rotation gets small,
    unlike the axis's (~ noise / theta).
    """
    theta = np.linalg.norm(w, axis=-1)
    defined = theta > _AXIS_ANGLE_MIN
    n = w / np.where(defined, theta, 1.0)[:, None]
    if kind == "axis":
        return n, defined, theta
    return np.sin(0.5 * theta)[:, None] * n, defined, theta


# Row-major positions of t in a flattened (4, 4) transform.
_T_IDX = np.array([3, 7, 11])

# Motions per block of the logarithms: so3_log's (k, 3, 3) temporaries then stay in the cache
# (measured on 499,500 motions: 100 ms in blocks of 16,384, 180 ms at once).
_LOG_BLOCK = 1 << 14


def _logs(R: np.ndarray) -> np.ndarray:
    """``so3_log`` (m, 3) of rotations ``R (m, 3, 3)``, computed block by block."""
    out = np.empty((len(R), 3))
    for s in range(0, len(R), _LOG_BLOCK):
        out[s:s + _LOG_BLOCK] = geo.so3_log(R[s:s + _LOG_BLOCK])
    return out


class _Moments:
    """Sums over the motions that eq. 34's cost and Park's translation need, by BLAS products.

    The motions enter through their flattened transforms ``A16 = A.reshape(m, 16)`` (a view):
    every moment of ``R_A``, ``t_A``, ``t_B`` is an entry of ``A16^T [t_A, t_B]`` (16, 6) or of
    ``[t_A, t_B]^T [t_A, t_B]`` (6, 6), two products over the motions without per-motion
    temporaries; the rotation features enter through ``w f_A``, ``w f_B`` (m, 3).

    Parameters
    ----------
    A, B : ndarray, shape (m, 4, 4)
    wfA, wfB : ndarray, shape (m, 3)
        The rotation features times the rotation rows' weights.
    """

    def __init__(self, A, B, wfA, wfB):
        m = len(A)
        A16 = np.ascontiguousarray(A).reshape(m, 16)
        T7 = np.empty((m, 7))
        T7[:, :3] = A[:, :3, 3]
        T7[:, 3:6] = B[:, :3, 3]
        T7[:, 6] = 1.0
        AT = gram_rows(A16, T7)                              # [16 entries of A, t_A | t_B | 1]
        TT = gram_rows(T7, T7)
        sA = AT[:, 6]                                        # sum of A
        r = np.array([[0, 1, 2], [4, 5, 6], [8, 9, 10]])   # [a, c] -> position of R[a, c]
        self.m = m
        self.sum_RA = sA[r]                                  # sum R_A
        self.sum_tA = sA[_T_IDX]
        self.sum_tB = TT[3:6, 6]
        self.tB_tB = TT[3:6, 3:6]                            # sum t_B t_B^T
        self.tA_tB = TT[:3, 3:6]                             # sum t_A t_B^T
        self.RA_tB = AT[r][:, :, 3:6]                        # [a, c, b]: sum R_A[a, c] t_B[b]
        # sum R_A^T t_A: [c] = sum_a sum_k R_A[a, c] t_A[a].
        self.RAt_tA = np.einsum("aca->c", AT[r][:, :, :3])
        self.tA2 = float(np.trace(TT[:3, :3]))               # sum |t_A|^2
        self.fB_fB = gram_rows(wfB, wfB)
        self.fA_fB = gram_rows(wfA, wfB)                     # [a, b]: sum w^2 f_A[a] f_B[b]
        self.fA2 = float(np.einsum("ka,ka->", wfA, wfA))

    def translation(self, R: np.ndarray) -> np.ndarray:
        """Least-squares ``t_X`` of ``(I - R_A) t_X = t_A - R t_B`` (review eq. 12 / 31).

        Its normal equations ``sum (2 I - R_A - R_A^T) t_X = sum (I - R_A)^T (t_A - R t_B)``,
        what :func:`~axxb_cv.solvers._common.stacked_translation_least_squares` forms motion by
        motion, from the moments.
        """
        N = 2.0 * self.m * np.eye(3) - self.sum_RA - self.sum_RA.T
        rhs = (self.sum_tA - self.RAt_tA - R @ self.sum_tB
               + np.einsum("ab,acb->c", R, self.RA_tB))
        if rank_deficient(np.linalg.eigvalsh(N)):
            raise DegenerateMotionError(
                "the translation of X is undetermined: the rotation axes of the motions do not "
                "span two directions (eq. 31 is rank deficient)"
            )
        return np.linalg.solve(N, rhs)

    def quadratic_form(self, w_trans: float) -> np.ndarray:
        """``Q (13, 13)``, ``sum_k |r_k|^2 = z^T Q z`` for ``z = [vec(R_X) (row-major), t_X, 1]``.

        The residual of motion ``k`` (:func:`solve_nonlinear`) is ``r_k = Z_k z`` with

        - rotation rows ``w_k (f_A - R_X f_B)``: ``Z[a, 3 a + b] = -w_k f_B[b]``, ``Z[a, 12] =
          w_k f_A[a]``;
        - translation rows ``s (R_X t_B - (R_A - I) t_X - t_A)``, ``s = w_trans``: ``Z[a, 3 a +
          b] = s t_B[b]``, ``Z[a, 9 + c] = -s (R_A - I)[a, c]``, ``Z[a, 12] = -s t_A[a]``;

        so ``Q = sum_k Z_k^T Z_k`` is assembled from the moments.
        """
        s2 = w_trans * w_trans
        m, I3 = self.m, np.eye(3)
        Q = np.zeros((13, 13))
        Q[:9, :9] = np.kron(I3, self.fB_fB + s2 * self.tB_tB)
        # [3 a + b, 9 + c] = -s^2 sum t_B[b] (R_A - I)[a, c]
        RI_tB = self.RA_tB - np.einsum("ac,b->acb", I3, self.sum_tB)
        Q[:9, 9:12] = -s2 * RI_tB.transpose(0, 2, 1).reshape(9, 3)     # rows 3 a + b
        Q[:9, 12] = -(self.fA_fB + s2 * self.tA_tB).reshape(9)
        Q[9:12, 9:12] = s2 * (2.0 * m * I3 - self.sum_RA - self.sum_RA.T)
        Q[9:12, 12] = s2 * (self.RAt_tA - self.sum_tA)
        Q[12, 12] = self.fA2 + s2 * self.tA2
        Q = np.triu(Q)
        return Q + np.triu(Q, 1).T


def _tangent(R: np.ndarray) -> np.ndarray:
    """``dz / d(omega, dt)`` (13, 6) at ``R_X = R``.

    For ``R_X -> R exp(hat(omega))`` and ``t_X -> t_X + dt``: the columns of ``omega`` are
    ``vec(R hat(e_c))``, those of ``dt`` the unit vectors of the ``t_X`` entries.
    """
    D = np.zeros((13, 6))
    D[:9, :3] = (R @ geo.hat(np.eye(3))).reshape(3, 9).T      # columns vec(R hat(e_c))
    D[9:12, 3:] = np.eye(3)
    return D


def _gauss_newton(Q: np.ndarray, R: np.ndarray, t: np.ndarray, max_nfev: int):
    """Minimise ``z^T Q z / 2`` over ``R_X`` in SO(3) and ``t_X`` from ``(R, t)``.

    Gauss-Newton on the manifold (``R <- R exp(hat(omega))``, ``t <- t + dt``), with the normal
    equations ``D^T Q D`` and gradient ``D^T Q z`` (:func:`_tangent`) exactly those of the
    stacked residuals; Levenberg-Marquardt damping when a step fails to lower the cost.  It
    stops when the decrease the linear model predicts for the Gauss-Newton step is below 1e-14
    of the cost (that step is taken), or a step is below 1e-15, or after ``max_nfev`` cost
    evaluations.  The quadratic form gives the cost to ~1e-10 of itself only (it is a
    difference of sums of squares), so a predicted decrease below 1e-8 of the cost is trusted
    without comparing costs.

    Returns ``R, t, nfev, status`` (status as :func:`scipy.optimize.least_squares`: 2 for the
    cost criterion, 3 for the step, 0 for ``max_nfev``).
    """
    def z_of(R, t):
        return np.concatenate([R.ravel(), t, [1.0]])

    z = z_of(R, t)
    cost = 0.5 * float(z @ Q @ z)
    lam, nfev, status = 0.0, 1, 0
    while nfev < max_nfev:
        D = _tangent(R)
        H = D.T @ Q @ D
        g = D.T @ (Q @ z)
        step = -np.linalg.solve(H + lam * np.diag(np.diag(H)), g)
        predicted = -0.5 * float(g @ step)            # linear model's decrease (GN step)
        scale = max(abs(cost), 1e-300)
        if predicted <= 1e-14 * scale or np.max(np.abs(step)) <= 1e-15:
            if lam == 0.0:
                R, t = R @ geo.so3_exp(step[:3]), t + step[3:]
            status = 2 if predicted <= 1e-14 * scale else 3
            break
        R_new, t_new = R @ geo.so3_exp(step[:3]), t + step[3:]
        z_new = z_of(R_new, t_new)
        cost_new = 0.5 * float(z_new @ Q @ z_new)
        nfev += 1
        if cost_new < cost or (lam == 0.0 and predicted <= 1e-8 * scale):
            R, t, z, cost = R_new, t_new, z_new, cost_new
            lam = 0.0 if lam <= 1e-6 else lam / 10.0
        elif lam > 1e12:
            status = 3                                # no descent at any damping: rounding
            break
        else:
            lam = 1e-3 if lam == 0.0 else lam * 10.0
    return R, t, nfev, status


def _cost(A, B, fA, fB, w_rot, w_trans, R, t) -> float:
    """``sum_k |r_k|^2 / 2`` evaluated motion by motion (exact, unlike the quadratic form).

    The translation residual ``R t_B - (R_A - I) t - t_A`` is ``B16 T_B - A16 T_A + t`` for the
    flattened motions and (16, 3) matrices ``T_B``, ``T_A`` that map them to ``R t_B`` and
    ``R_A t + t_A``: with ``f_B R^T`` three BLAS products per block of rows.
    """
    m = len(A)
    A16 = np.ascontiguousarray(A).reshape(m, 16)
    B16 = np.ascontiguousarray(B).reshape(m, 16)
    TA = np.zeros((16, 3))
    TB = np.zeros((16, 3))
    for a in range(3):
        TA[4 * a:4 * a + 3, a] = t
        TA[4 * a + 3, a] = 1.0
        TB[4 * a + 3, :] = R[:, a]
    total = 0.0
    # Row blocks small enough for single-threaded products (see _common.row_block).
    step = row_block(16 * 3)
    for s in range(0, m, step):
        sl = slice(s, s + step)
        r_rot = w_rot[sl, None] * (fA[sl] - fB[sl] @ R.T)
        r_trans = B16[sl] @ TB - A16[sl] @ TA + t
        total += (np.einsum("ka,ka->", r_rot, r_rot)
                  + w_trans ** 2 * np.einsum("ka,ka->", r_trans, r_trans))
    return 0.5 * float(total)


def solve_nonlinear(A: np.ndarray, B: np.ndarray, *, lambda1: float | None = None,
                    lambda2: float | None = None,
                    rotation_term: str = "quaternion", loss: str = "linear", f_scale=None,
                    initial: str = "park", max_nfev: int = 200, length_scale: float = 1.0):
    """Minimise the review's eq. 34 over ``(R_X, t_X)`` with :func:`scipy.optimize.least_squares`.

    For motions ``A_k X = X B_k`` (``k = 1..m``) the residual of motion ``k`` is

    - rotation (3): ``sqrt(lambda2) (n_A,k - R_X n_B,k)``, ``n`` the unit rotation axis of eq.
      34 (or the quaternion vector part, ``rotation_term="quaternion"``);
    - translation (3): ``sqrt(lambda1) (R_X t_B,k - (R_A,k - I) t_X - t_A,k)``, eq. 34's first
      term (``vec(q_X t_B conj(q_X)) = R_X t_B``).

    ``R_X = R_0 exp(hat(omega))`` with ``omega`` the rotation-vector increment from the start
    value ``R_0`` (minimal, so eq. 34's unit-norm penalty ``lambda3`` is not needed) and ``t_X``
    free.  With the linear loss the sum of squares is the quadratic form of a 13x13 matrix of
    moments of the motions (module notes) and Gauss-Newton runs on it; with a robust loss,
    :func:`scipy.optimize.least_squares` (``trf``) with residuals and the analytic Jacobian
    computed for all motions at once.  Both find the same minimiser.

    Parameters
    ----------
    A, B : ndarray, shape (m, 4, 4)
        Gripper and camera motions, translations in the normalised length unit (order 1).
    lambda1, lambda2 : float, optional
        Weights of the translation and rotation terms (eq. 34's ``lambda1``, ``lambda2``).  By
        default each term is weighted by the inverse variance of its own residual components
        (see Notes), the weighting under which the cost is the likelihood of residuals that
        are Gaussian with one level per term.  Given numbers are used as they are (in
        normalised units both terms are of order 1: translations have RMS 1, axes unit norm).
    rotation_term : {"quaternion", "axis"}, default "quaternion"
        ``"quaternion"`` compares the vector parts ``sin(theta / 2) n`` (those of eq. 18's
        ``q_A q_X = q_X q_B``), whose noise is about half the rotation noise whatever the
        angle; ``"axis"`` compares unit rotation axes, as eq. 34 does, whose noise grows as
        ``1 / (2 sin(theta / 2))`` for small rotations; motions turning less than 1e-6 rad have
        no axis and get no rotation residual.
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
        ``"initial"``: the Park start ``(4, 4)``, translation in the input's unit;
        ``"lambda1"``, ``"lambda2"``: the weights used; ``"cost"``:
        the final cost (half the weighted sum of squares, after the loss; dimensionless, on the
        normalised motions); ``"nfev"``: cost evaluations;
        ``"status"``: the optimiser's status (:func:`scipy.optimize.least_squares`' codes).

    Raises
    ------
    DegenerateMotionError
        When the residuals do not determine all six degrees of freedom of X at the solution
        (parallel axes, pure translations, too few motions), or the start is undetermined.

    Notes
    -----
    Eq. 34 with equal weights adds radians of axis error to normalised lengths of
    translation error, whatever their noise: where the translations are poor (a monocular
    camera's scale, a wrong unit, a long lever arm) the translation term drags the rotation
    away from what the rotations alone say, and the refinement ends farther from the truth
    than its start.  With the default weights the two levels are estimated from the
    residuals: at the start, ``lambda2 = 1`` and ``lambda1 = s_rot^2 / s_trans^2`` (the mean
    squares of each term's components, the median-based :func:`robust_scale` with a robust
    loss), then refit and re-estimated until the ratio changes by less than 0.1 % (at most
    ten fits).  The minimiser is then the maximum-likelihood estimate under that model.
    """
    if rotation_term not in ("axis", "quaternion"):
        raise InvalidInputError(f"rotation_term={rotation_term!r}; expected 'axis' or 'quaternion'")
    if initial != "park":
        raise InvalidInputError(f"initial={initial!r}; the only start available is 'park'")
    check_loss(loss, f_scale)
    auto = lambda1 is None and lambda2 is None
    if (lambda1 is None) != (lambda2 is None):
        raise InvalidInputError("give both lambda1 and lambda2, or neither (weights estimated "
                                "from the residuals)")
    lam_t, lam_r = (1.0, 1.0) if auto else (float(lambda1), float(lambda2))
    if not (np.isfinite(lam_t) and np.isfinite(lam_r) and lam_t >= 0 and lam_r >= 0
            and lam_t + lam_r > 0):
        raise InvalidInputError(f"lambda1, lambda2 must be finite and >= 0, not both 0; got "
                                f"{lambda1!r}, {lambda2!r}")
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    m = len(A)
    if m < 2:
        raise DegenerateMotionError(f"{m} motion(s): X needs at least 2 with non-parallel axes")

    RA, tA, RB, tB = A[:, :3, :3], A[:, :3, 3], B[:, :3, :3], B[:, :3, 3]
    log_A, log_B = _logs(RA), _logs(RB)
    # The start: Park on these motions (review eqs. 11-12; what solve_park gives on
    # PoseMotions.from_motions(A, B), to rounding, without that object's per-pair features).
    R0 = geo.project_to_so3(park_rotation(log_A, log_B))
    fA, defA, thetaA = _rotation_features(log_A, rotation_term)
    fB, defB, _ = _rotation_features(log_B, rotation_term)
    # Near pi the logarithm picks the axis sign from rounding: make B's agree with A's.
    near = np.flatnonzero(thetaA > _NEAR_PI)
    flip = near[np.einsum("ka,ab,kb->k", fA[near], R0, fB[near]) < 0]
    fB[flip] *= -1.0
    w_rot = np.sqrt(lam_r) * (defA & defB)
    moments = _Moments(A, B, w_rot[:, None] * fA, w_rot[:, None] * fB)
    t0 = moments.translation(R0)
    # Each term's sum of squares is a quadratic form of its own (Q(w) = Q_rot + w^2 Q_trans):
    # the weights' re-estimation costs O(1) per round, whatever the number of motions.
    Q_rot = moments.quadratic_form(0.0)
    Q_trans = moments.quadratic_form(1.0) - Q_rot
    n_rot = max(3 * int(np.count_nonzero(w_rot)), 1)

    def weight_ratio(R, t):
        """``s_rot^2 / s_trans^2``, the mean squares of each term's components at ``(R, t)``."""
        if loss == "linear":
            z = np.concatenate([R.ravel(), t, [1.0]])
            s_rot, s_trans = float(z @ Q_rot @ z) / n_rot, float(z @ Q_trans @ z) / (3 * m)
        else:
            defined = w_rot > 0
            s_rot = robust_scale(fA[defined] - fB[defined] @ R.T) ** 2
            s_trans = robust_scale(tB @ R.T - (RA - np.eye(3)) @ t - tA) ** 2
        # Exact data leave rounding-level residuals in both terms: any weighting works there.
        floor = 1e-30
        return max(s_rot, floor) / max(s_trans, floor)

    if auto:
        lam_t = weight_ratio(R0, t0) / lam_r
    w_trans = np.sqrt(lam_t)

    extras = {"initial": geo.make_transform(R0, np.asarray(t0) * length_scale)}
    if loss == "linear":
        R, t, nfev, status = _gauss_newton(moments.quadratic_form(w_trans), R0, t0, max_nfev)
        for _ in range(9 if auto else 0):
            new = weight_ratio(R, t)
            if abs(new / lam_t - 1.0) < 1e-3:
                break
            lam_t = new
            w_trans = np.sqrt(lam_t)
            R, t, more, status = _gauss_newton(moments.quadratic_form(w_trans), R, t, max_nfev)
            nfev += more
        Q = moments.quadratic_form(w_trans)
        # The Gauss-Newton matrix D^T Q D = J^T J, as the 6x6 factor F with F^T F = J^T J that
        # the rank test takes in place of the (6 m, 6) Jacobian.
        D = _tangent(R)
        require_full_rank(gauss_newton_factor(D.T @ Q @ D), "nonlinear (Horaud-Dornaika eq. 34)")
        extras.update(cost=_cost(A, B, fA, fB, w_rot, w_trans, R, t), nfev=int(nfev),
                      status=int(status), lambda1=lam_t, lambda2=lam_r)
        return R, t, extras

    # Robust losses: least_squares on the stacked residuals.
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

    from scipy.optimize import least_squares   # only the robust losses need it (import cost)

    def margin(p):
        if f_scale is not None:
            return float(f_scale)
        spread = robust_scale(residuals(p))
        # Noise-free data leave rounding-level residuals; any positive margin then works.
        return 3.0 * spread if spread > 1e-12 else 1.0

    p = np.concatenate([np.zeros(3), t0])
    nfev = 0
    # With estimated weights the robust fit is repeated with the weights (and the default
    # margin) of its own solution, where the outliers no longer set the levels (at most 3).
    for _ in range(3 if auto else 1):
        sol = least_squares(residuals, p, jac=jacobian, loss=loss, f_scale=margin(p),
                            method="trf", x_scale="jac", max_nfev=max_nfev,
                            xtol=1e-12, ftol=1e-12, gtol=1e-12)
        p, nfev = sol.x, nfev + int(sol.nfev)
        if not auto:
            break
        new = weight_ratio(*unpack(p)) / lam_r
        if abs(new / lam_t - 1.0) < 1e-2:
            break
        lam_t = new
        w_trans = np.sqrt(lam_t)
    require_full_rank(jacobian(sol.x), "nonlinear (Horaud-Dornaika eq. 34)")
    R, t = unpack(sol.x)
    extras.update(cost=float(sol.cost), nfev=nfev, status=int(sol.status),
                  lambda1=lam_t, lambda2=lam_r)
    return R, t, extras

