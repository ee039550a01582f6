"""Riemannian gradient descent on SE(3) for the cost ``sum ||A_i X - X B_i||_F^2``.

The machinery behind :func:`axxb_cv.solvers._gradient.solve_gradient` (Ackerman et al., ICRA
2014; the review, section 3.7, eqs. 42-46) and the gradient form of
:class:`axxb_cv.OnlineHandEye`, which share it: the running sufficient statistics of the cost
(:class:`MotionMoments`), the vectorised descent (:func:`descend`) and its default starts
(:data:`TETRAHEDRAL_STARTS`), the choice among several starts (:func:`best_of`) and the
Hessian at the result (:func:`tangent_hessian`).

The cost (the review's eq. 46) is taken with the *squared* Frobenius norm of the 4x4 difference,

    C(X) = sum_i ||A_i X - X B_i||_F^2
         = sum_i ||R_Ai R_X - R_X R_Bi||_F^2 + w ||R_Ai t_X + t_Ai - R_X t_Bi - t_X||^2,

(``w = 1`` is the plain Frobenius norm).  It is a *quadratic* in the twelve entries
``x = [vec(R_X); t_X]``: with the Kronecker rows of the review's eq. 29,
``A_i X - X B_i = 0  <=>  C_i x = d_i`` and ``||A_i X - X B_i||_F = ||C_i x - d_i||`` exactly
(``||R_A R_X - R_X R_B|| = ||R_A R_X R_B^T - R_X||`` because ``R_B`` is orthogonal).  So

    C(X) = x^T Q x - 2 q^T x + c,   Q = sum C_i^T W C_i,  q = sum C_i^T W d_i,  c = sum d_i^T W d_i,

with ``W = diag(I9, w I3)``, and the sums are *sufficient statistics*: accumulated once over
the motions (vectorised), after which every cost and gradient evaluation is O(1) in the
number of motions, and a new motion only adds its terms.

``vec`` is the column-stacking vec of the review's eq. 29 (:func:`axxb_cv.geometry.vec`),
``vec(R)[3 j + i] = R[i, j]``, under which ``vec(R_A R_X R_B^T) = (R_B (x) R_A) vec(R_X)`` and
``R_X t_B = (t_B^T (x) I3) vec(R_X)``.  Lengths are in the normalised unit of
:meth:`MotionMoments.quadratic` throughout, except inside :class:`MotionMoments` itself.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import geometry as geo
from ..errors import DegenerateMotionError, InvalidInputError
from ..geometry import unvec, vec
from .._motions import check_rotation_scatter

__all__ = [
    "MotionMoments", "DescentResult", "descend", "best_of", "tangent_hessian",
    "TETRAHEDRAL_STARTS", "check_positive_options",
]

_I3 = np.eye(3)
# Armijo's sufficient-decrease constant and the backtracking factor.
_ARMIJO_C = 1e-4
_BACKTRACK = 0.5
# Step sizes are kept in this range, far wider than the inverse Hessian eigenvalues of the
# mean cost in normalised units (a cost of order 1 per motion) on any recording that
# determines X, so the clip only acts on a degenerate Hessian.
_STEP_MIN, _STEP_MAX = 1e-12, 1e6
# Motions per chunk when accumulating moments ((chunk, 9) float64 temporaries: ~7 MB each).
_CHUNK = 100_000


class MotionMoments:
    """Running sufficient statistics of ``sum ||A_i X - X B_i||_F^2`` (the review's eq. 46).

    Everything is kept in the *input* length unit, split by the power of length each term
    carries, so that the normalised quadratic for any length scale is an exact rescaling
    (:meth:`quadratic`) and the scale can change as data arrive.

    Attributes
    ----------
    count : float
        Number of motions added.
    K : ndarray, shape (9, 9)
        ``sum R_B (x) R_A`` (rotation rows of the review's eq. 29): the rotation part of the cost
        is ``sum ||R_A R_X R_B^T - R_X||^2 = vec(R_X)^T (2 count I - K - K^T) vec(R_X)``.
    Mt : ndarray, shape (12, 12)
        ``sum P_i^T P_i`` with the translation rows ``P_i = [t_B^T (x) I3, I3 - R_A]``
        (the review's eq. 29), blocks carrying length^2 (9x9), length (9x3, 3x9) and 1 (3x3).
    bt : ndarray, shape (12,)
        ``sum P_i^T t_A`` (length^2, length).
    ct : float
        ``sum |t_A|^2`` (length^2).
    tB2 : float
        ``sum |t_B|^2`` (length^2), for the length scale.
    SA, SB : ndarray, shape (3, 3)
        Axis scatters ``sum sin^2(theta/2) n n^T`` of the A and B rotations, for the
        degeneracy test (the same quantity :class:`axxb_cv._motions.PoseMotions` tests).
    """

    def __init__(self):
        self.count = 0.0
        self.K = np.zeros((9, 9))
        self.Mt = np.zeros((12, 12))
        self.bt = np.zeros(12)
        self.ct = 0.0
        self.tB2 = 0.0
        self.SA = np.zeros((3, 3))
        self.SB = np.zeros((3, 3))

    def add(self, A: np.ndarray, B: np.ndarray) -> "MotionMoments":
        """Add motions ``A, B (m, 4, 4)`` (validated, input length unit); vectorised over m.

        Works through the motions in chunks so that the temporaries stay bounded (a few
        tens of MB) for the two million motions the registry may materialise.
        """
        for s in range(0, len(A), _CHUNK):
            self._add_chunk(A[s:s + _CHUNK], B[s:s + _CHUNK])
        return self

    def _add_chunk(self, A, B):
        m = len(A)
        RA, tA = A[:, :3, :3], A[:, :3, 3]
        RB, tB = B[:, :3, :3], B[:, :3, 3]
        self.count += float(m)
        # kron(R_B, R_A)[(3i + k), (3j + l)] = R_B[i, j] R_A[k, l], summed over motions: one
        # BLAS product of the flattened rotations, then the index shuffle.
        outer = RB.reshape(m, 9).T @ RA.reshape(m, 9)
        self.K += outer.reshape(3, 3, 3, 3).transpose(0, 2, 1, 3).reshape(9, 9)
        # Blocks of sum P^T P with P = [T, U], T = t_B^T (x) I3, U = I3 - R_A (the review's eq. 29):
        # T^T T = (t_B t_B^T) (x) I3, (T^T U)[3j + l, c] = t_B[j] U[l, c],
        # U^T U = 2 I - R_A - R_A^T.
        sum_RA = RA.sum(axis=0)
        sum_tB = tB.sum(axis=0)
        tB_RA = (tB.T @ RA.reshape(m, 9)).reshape(9, 3)
        TU = np.einsum("j,lc->jlc", sum_tB, _I3).reshape(9, 3) - tB_RA
        self.Mt[:9, :9] += np.kron(tB.T @ tB, _I3)
        self.Mt[:9, 9:] += TU
        self.Mt[9:, :9] += TU.T
        self.Mt[9:, 9:] += 2.0 * m * _I3 - sum_RA - sum_RA.T
        self.bt[:9] += (tB.T @ tA).reshape(9)
        self.bt[9:] += tA.sum(axis=0) - np.einsum("mkc,mk->c", RA, tA)
        self.ct += float(np.sum(tA * tA))
        self.tB2 += float(np.sum(tB * tB))
        # sin^2(theta/2) n n^T = ((R + R^T)/2 - cos(theta) I) / 2 is linear in R, so the
        # scatter is a function of the plain sum of the rotations (no quaternions needed).
        for S, R in ((self.SA, RA), (self.SB, RB)):
            total = R.sum(axis=0)
            S += 0.25 * (total + total.T) - 0.25 * (np.trace(total) - m) * _I3

    @classmethod
    def from_motions(cls, A, B) -> "MotionMoments":
        return cls().add(A, B)

    def merge(self, other: "MotionMoments") -> "MotionMoments":
        """Add another set's sums to these (the moments of the union of the motions)."""
        for name in ("count", "K", "Mt", "bt", "ct", "tB2", "SA", "SB"):
            setattr(self, name, getattr(self, name) + getattr(other, name))
        return self

    def length_scale(self) -> float:
        """RMS over motions of ``sqrt((|t_A|^2 + |t_B|^2) / 2)``, in the input unit.

        The same definition as :attr:`axxb_cv._motions.PoseMotions.length_scale`; 0 when no
        motion translates.
        """
        if self.count == 0:
            return 0.0
        return float(np.sqrt((self.ct + self.tB2) / (2.0 * self.count)))

    def quadratic(self, length_scale: float, translation_weight: float = 1.0):
        """The mean cost ``C(X) / count`` as ``x^T Q x - 2 q^T x + c`` in normalised units.

        Parameters
        ----------
        length_scale : float
            ``L`` (input unit): the state is ``x = [vec(R_X); t_X / L]`` and translation
            residuals are measured in units of ``L``.
        translation_weight : float
            ``w``, the weight of the translation residuals against the rotation residuals
            (both dimensionless after normalisation); 1 is the Frobenius norm of the 4x4
            difference ``A X - X B`` in normalised units.

        Returns
        -------
        Q : ndarray (12, 12), q : ndarray (12,), c : float
        """
        L = float(length_scale)
        n = max(self.count, 1.0)
        d = np.concatenate([np.ones(9), np.full(3, L)])
        Q = np.zeros((12, 12))
        Q[:9, :9] = 2.0 * self.count * np.eye(9) - self.K - self.K.T
        Q += translation_weight * (d[:, None] * self.Mt * d[None, :]) / (L * L)
        q = translation_weight * d * self.bt / (L * L)
        c = translation_weight * self.ct / (L * L)
        return Q / n, q / n, c / n

    def require_informative(self, what: str = "X") -> None:
        """Raise :class:`DegenerateMotionError` when the rotations cannot determine X.

        The test of :meth:`axxb_cv._motions.PoseMotions.require_informative_rotations`, on the
        running axis scatters: no motion yet, (almost) pure translations, or rotation axes
        all parallel.
        """
        if self.count == 0:
            raise DegenerateMotionError(f"{what} is undetermined: no motions have been given yet")
        check_rotation_scatter((self.SA, self.SB), self.count, prefix=f"{what} is undetermined: ")


def _state(X):
    """``x = [vec(R_X); t_X]`` of transforms ``(..., 4, 4) -> (..., 12)``."""
    return np.concatenate([vec(X[..., :3, :3]), X[..., :3, 3]], axis=-1)


def _cost_gradient(Q, q, X):
    """State ``x``, Euclidean gradient ``e`` of ``x^T Q x - 2 q^T x``, and the gradient of eq. 43.

    The right Lie derivative (the review's eq. 42) along ``E_k`` is the directional derivative of
    ``x(X exp(s E_k))`` at ``s = 0``: ``d R = R hat(omega)`` and ``d t = R v``.  With
    ``G_R`` the 3x3 Euclidean gradient of the rotation entries,
    ``<G_R, R hat(omega)> = omega . vee(S - S^T)`` for ``S = R^T G_R``, and the translation
    part is ``R^T g_t``: the six components of the review's eq. 43, ordered ``[omega, v]``.
    Vectorised over a leading axis of X (several descents at once).
    """
    x = _state(X)
    e = 2.0 * (x @ Q - q)  # Q is symmetric
    R = X[..., :3, :3]
    Rt = np.swapaxes(R, -1, -2)
    S = Rt @ unvec(e[..., :9])
    g = np.concatenate([
        geo.vee(S - np.swapaxes(S, -1, -2)),
        np.einsum("...ij,...j->...i", Rt, e[..., 9:]),
    ], axis=-1)
    return x, e, g


@dataclass
class DescentResult:
    """What :func:`descend` did, per start: final X (normalised units) and convergence.

    With one start (X0 of shape (4, 4)) the fields are scalars and ``X`` is (4, 4); with
    ``k`` starts they are arrays of length ``k`` and ``X`` is (k, 4, 4).
    """

    X: np.ndarray
    iterations: np.ndarray
    gradient_norm: np.ndarray
    step: np.ndarray
    converged: np.ndarray
    cost: np.ndarray


def descend(Q, q, X0, *, c=0.0, max_iterations=10_000, tolerance=1e-10, step=1.0) -> DescentResult:
    """Riemannian gradient descent on SE(3) for the quadratic cost ``x^T Q x - 2 q^T x + c``.

    The update law is the review's eqs. 44-45 with an Armijo line search whose first trial
    is the Barzilai-Borwein step (see Notes).

    Parameters
    ----------
    Q, q : ndarray (12, 12), (12,)
        The mean cost in normalised units (:meth:`MotionMoments.quadratic`).
    X0 : ndarray (4, 4) or (k, 4, 4)
        Start(s), normalised units.  Several starts descend together, vectorised: the cost
        of ``k`` starts is close to that of one.
    c : float
        The constant of the cost, only for the reported ``cost``.
    max_iterations : int
    tolerance : float
        Stop when the norm of the gradient (eq. 43, of the mean cost) is at most this.  Near
        the minimum the error of X is about ``|grad| / lambda_min`` of the Hessian.
    step : float
        First trial step.

    Returns
    -------
    DescentResult

    Notes
    -----
    The update is ``X_{s+1} = X_s exp(-alpha hat(grad f(X_s)))`` with the right-invariant
    gradient of eq. 43 (see :func:`_cost_gradient`).  The step ``alpha`` is chosen by Armijo
    backtracking; its first trial is the Barzilai-Borwein step ``s.s / s.y`` of the previous
    iteration (the secant estimate of the inverse curvature along the last step).  That
    trial follows the curvature of the cost along the path, which on recordings with small
    rotations differs by orders of magnitude between directions, so it needs far fewer
    iterations there than Armijo with a growing step alone.  It is still a pure gradient
    method: every step is along ``-grad`` and decreases the cost.

    The decrease ``f(x + dx) - f(x) = dx . (e + Q dx)`` is evaluated from the step itself,
    without forming ``f``: near a noise-free minimum ``f`` is a difference of O(1) terms that
    cancel to rounding, so comparing ``f`` values would stall the line search at ~1e-8
    (``sqrt(eps)``) relative accuracy in X, long before the gradient is small.
    """
    X = np.array(X0, dtype=float)
    single = X.ndim == 2
    X = X.reshape(-1, 4, 4)
    k = len(X)
    x, e, g = _cost_gradient(Q, q, X)
    gnorm = np.linalg.norm(g, axis=1)
    alpha = np.full(k, float(np.clip(step, _STEP_MIN, _STEP_MAX)))
    iterations = np.zeros(k, dtype=int)
    active = gnorm > tolerance
    for _ in range(int(max_iterations)):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        a, Xa, xa, ea, ga = alpha[idx], X[idx], x[idx], e[idx], g[idx]
        gg = gnorm[idx] ** 2
        Xn = np.empty_like(Xa)
        decrease = np.empty(idx.size)
        todo = np.ones(idx.size, dtype=bool)
        while todo.any():
            t = np.flatnonzero(todo)
            Xt = Xa[t] @ geo.se3_exp(-a[t, None] * ga[t])
            dx = _state(Xt) - xa[t]
            d = np.einsum("ki,ki->k", dx, ea[t] + dx @ Q)
            Xn[t], decrease[t] = Xt, d
            accept = (d <= -_ARMIJO_C * a[t] * gg[t]) | (a[t] <= _STEP_MIN)
            todo[t[accept]] = False
            a[t[~accept]] *= _BACKTRACK
        # Where even the smallest step does not descend, the gradient is rounding noise.
        moved = decrease <= 0.0
        active[idx[~moved]] = False
        idx, a, Xn, ga = idx[moved], a[moved], Xn[moved], ga[moved]
        xn, en, gn = _cost_gradient(Q, q, Xn)
        s = -a[:, None] * ga
        sy = np.einsum("ki,ki->k", s, gn - ga)
        ss = np.einsum("ki,ki->k", s, s)
        X[idx], x[idx], e[idx], g[idx] = Xn, xn, en, gn
        gnorm[idx] = np.linalg.norm(gn, axis=1)
        iterations[idx] += 1
        # Secant (Barzilai-Borwein) trial step; a non-positive curvature estimate (possible
        # far from the minimum, where the cost on SO(3) is not convex) falls back to growth.
        safe = np.where(sy > 0.0, sy, 1.0)
        alpha[idx] = np.clip(np.where(sy > 0.0, ss / safe, 2.0 * a), _STEP_MIN, _STEP_MAX)
        active[idx] = gnorm[idx] > tolerance
    # Re-orthonormalise once: products of exponentials drift by rounding only.
    X[:, :3, :3] = geo.project_to_so3(X[:, :3, :3])
    x = _state(X)
    cost = np.einsum("ki,ij,kj->k", x, Q, x) - 2.0 * x @ q + c
    out = DescentResult(X=X, iterations=iterations, gradient_norm=gnorm, step=alpha,
                        converged=gnorm <= tolerance, cost=np.maximum(cost, 0.0))
    if single:
        out = DescentResult(X=X[0], iterations=int(iterations[0]),
                            gradient_norm=float(gnorm[0]), step=float(alpha[0]),
                            converged=bool(out.converged[0]), cost=float(out.cost[0]))
    return out


def _tetrahedral_rotations() -> np.ndarray:
    """The 12 rotations of the tetrahedral group (quaternions 1, i, j, k, (1 +- i +- j +- k)/2).

    Their unit quaternions, with signs, are the 24 vertices of the 24-cell, whose deepest
    holes are 45 degrees away on the quaternion sphere: every rotation is within 90 degrees
    of one of the twelve.
    """
    q = [np.eye(4)[k] for k in range(4)]
    q += [np.array([1.0, sx, sy, sz]) / 2.0
          for sx in (1.0, -1.0) for sy in (1.0, -1.0) for sz in (1.0, -1.0)]
    return geo.matrix_from_quat(np.array(q))


#: Default starts of the descent when no X0 is given (zero translation).
TETRAHEDRAL_STARTS = geo.make_transform(_tetrahedral_rotations(), np.zeros(3))


def best_of(result: DescentResult) -> int:
    """Index of the converged start with the lowest cost (or of the lowest cost if none is)."""
    cost = np.where(result.converged, result.cost, np.inf)
    if not np.isfinite(cost).any():
        cost = result.cost
    return int(np.argmin(cost))


def tangent_hessian(Q, X) -> np.ndarray:
    """Gauss-Newton Hessian ``2 J^T Q J`` (6x6) of the mean cost at X.

    In the right-invariant coordinates ``[omega, v]``, ``J = dx / d xi`` of ``x(X exp(xi))``.
    A (near-)zero eigenvalue is a direction along which the motions do not constrain X.
    """
    R = X[:3, :3]
    J = np.zeros((12, 6))
    for k in range(3):
        J[:9, k] = vec(R @ geo.hat(_I3[k]))
    J[9:, 3:] = R
    return 2.0 * J.T @ Q @ J


def check_positive_options(**options) -> None:
    """Raise :class:`InvalidInputError` for an option that is not a positive finite number.

    Parameters
    ----------
    **options : float
        The options by name (as the caller's keywords: the name goes into the message).
        Those whose name ends in ``"iterations"`` must also be at least 1.

    Raises
    ------
    InvalidInputError
        Naming the first option that is not a finite number > 0.
    """
    for name, value in options.items():
        try:
            ok = bool(np.isfinite(value) and value > 0)
        except TypeError:
            ok = False
        if not ok or (name.endswith("iterations") and value < 1):
            raise InvalidInputError(f"{name} must be a positive finite number; got {value!r}")
