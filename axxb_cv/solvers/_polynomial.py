"""Heller, Henrion & Pajdla: globally optimal dual-quaternion hand-eye calibration.

J. Heller, D. Henrion and T. Pajdla, "Hand-eye and robot-world calibration by global
polynomial optimization", ICRA 2014 (the review's reference [15]); and J. Heller, M. Havlena
and T. Pajdla, "Globally optimal hand-eye calibration using branch-and-bound", IEEE TPAMI
38(5), 2016.  The review, section 3.6.2, eq. 38.

Eq. 38 is a quadratically constrained quadratic programme (QCQP) in the dual quaternion
``x = (q, q')`` of X (8 unknowns)::

    minimise    f3(x) = sum_i |a_i * x - x * b_i|^2 = x^T M x
    subject to  q^T q = 1,  q^T q' = 0   (and q_1 >= 0, which only picks one of +-x)

with ``*`` the dual-quaternion product and ``a_i``, ``b_i`` the dual quaternions of the motions
``A_i``, ``B_i``.  Its first-order moment (Shor) relaxation replaces ``x x^T`` by a positive
semidefinite ``Z`` (8 x 8)::

    minimise trace(M Z)  subject to  trace(Z_qq) = 1,  trace(Z_qq') = 0,  Z >= 0,

a semidefinite programme (SDP) solved here with cvxpy (Clarabel, else SCS or ECOS, all
local: no network, no licence).

Tightness of the relaxation (it decides the design):

* **The relaxation is always exact in value.**  An SDP with two linear equality
  constraints has an optimal extreme point of rank ``r`` with ``r (r + 1) / 2 <= 2``, i.e.
  ``r = 1`` (Barvinok 1995, Pataki 1998).  A rank-1 feasible ``Z = x x^T`` is a feasible
  ``x`` of eq. 38 with the same cost, so the SDP optimum *is* the global minimum of eq. 38;
  no redundant constraint and no higher moment order (Lasserre's hierarchy, which Heller
  et al. need for their other parametrisations) can raise the bound.  We therefore solve
  order 1 only.
* **But the solver need not return the rank-1 point.**  With ``e = (0, q)`` (zero real
  part, dual part along the rotation quaternion) ``Z = x x^T + w e e^T`` satisfies both
  constraints for every ``w >= 0`` (``e`` has no real part, and ``x . e = q . q' = 0``), and
  costs ``w q^T M_q'q' q = w sum_i |a_i q - q b_i|^2`` more: zero on noise-free data, where
  the optimal face is the whole ray and an interior-point solver, which converges towards
  the centre of the optimal face, stops with ``w`` of order 1; and tiny under small noise,
  where it stops with ``w`` of order (solver tolerance / rotation residual).  Such ``Z``
  are not in the convex hull of the lifted feasible set
  (a point of that hull whose ``Z_qq`` is ``q q^T`` mixes only points ``(+-q, q')`` with
  ``q' . q = 0``, so its ``Z_q'q' q`` is 0), so they are an artefact of the relaxation,
  and moving along ``-e e^T`` keeps ``Z`` feasible and does not increase the cost: the
  certificate's ``rank`` is that of ``Z`` with the ``e`` direction projected out
  (``raw_rank`` is reported too).  No linear (order-1) constraint can exclude them: the
  only quadratic identities of the feasible set are the two constraints themselves.
* **A rank above 1 after that means several global minimisers** (e.g. rotation axes that
  are nearly parallel: a whole circle of rotations fits equally well); X is then not
  determined by the data, and the solver raises :class:`DegenerateMotionError` (or, with
  ``on_loose="warn"``, warns and returns its best extracted solution).

The answer is extracted from the blocks the artefact does not touch: ``q`` is the leading
eigenvector of ``Z_qq`` and ``q' = Z_q'q q / (q^T Z_qq q)``.  It is then polished by
Newton's method on the Lagrange (KKT) conditions of eq. 38, which makes it exact to
rounding on noise-free data (the SDP's own answer is only as accurate as the
interior-point solver's tolerance allows) and gives
the multipliers ``(nu, mu)`` of a second, solver-independent certificate:
``S = M - nu E_qq - mu E_qq'`` with ``S x = 0`` and ``S >= 0`` proves
``f3(y) = nu + y^T S y >= f3(x)`` for every feasible ``y``, i.e. that the polished ``x`` is
a global minimiser (the smallest eigenvalue of ``S`` is reported).
"""
from __future__ import annotations


import numpy as np

from .. import geometry as geo
from ..errors import DegenerateMotionError, InvalidInputError
from .._warning_context import warn
from .._motions import HAMILTON
from ._common import motion_dual_quaternions
from ._conic import import_cvxpy, solve_conic

__all__ = ["solve_polynomial", "dual_quaternion_cost_matrix"]

_ON_LOOSE = ("raise", "warn")

# x = (q, q'): E_QQ picks q^T q, E_QQD is the symmetric form of q^T q'.
_E_QQ = np.diag([1.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0])
_E_QQD = np.block([[np.zeros((4, 4)), 0.5 * np.eye(4)], [0.5 * np.eye(4), np.zeros((4, 4))]])


def _left_matrix(p):
    """``L(p)`` with ``L(p) q = p q`` (Hamilton product), ``(m, 4, 4)``."""
    return np.einsum("kab,na->nkb", HAMILTON, p)


def _right_matrix(p):
    """``R(p)`` with ``R(p) q = q p``, ``(m, 4, 4)``."""
    return np.einsum("kab,nb->nka", HAMILTON, p)


def dual_quaternion_residual_matrices(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``K_i`` with ``K_i x = a_i * x - x * b_i`` for ``x = (q, q')`` (the review's eq. 38).

    ``(a, a') (q, q') - (q, q') (b, b') = (a q - q b, a q' - q' b + a' q - q b')``, so
    ``K_i = [[D_i, 0], [D'_i, D_i]]`` with ``D = L(a) - R(b)`` and ``D' = L(a') - R(b')``.

    Returns
    -------
    ndarray, shape (m, 8, 8)
    """
    a, b = motion_dual_quaternions(A, B)
    D = _left_matrix(a[:, :4]) - _right_matrix(b[:, :4])
    Dd = _left_matrix(a[:, 4:]) - _right_matrix(b[:, 4:])
    K = np.zeros((len(a), 8, 8))
    K[:, :4, :4] = D
    K[:, 4:, :4] = Dd
    K[:, 4:, 4:] = D
    return K


def dual_quaternion_cost_matrix(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``M = sum_i K_i^T K_i`` (8 x 8, PSD): eq. 38's cost is ``f3(x) = x^T M x``.

    Parameters
    ----------
    A, B : ndarray, shape (m, 4, 4)
        Motions ``A_i X = X B_i`` (normalised length unit: the dual parts carry lengths).

    Returns
    -------
    ndarray, shape (8, 8)
        Symmetric positive semidefinite.  On noise-free data its null space contains the
        dual quaternion ``(q, q')`` of X and ``(0, q)`` (the two vectors of the review's eq. 28).
    """
    K = dual_quaternion_residual_matrices(A, B)
    M = np.einsum("nki,nkj->ij", K, K)
    return 0.5 * (M + M.T)


# ----------------------------------------------------------------------------------
# the relaxation and the extraction
# ----------------------------------------------------------------------------------
def _shor_relaxation(Mn: np.ndarray, solver):
    """Solve the first-order moment (Shor) relaxation of eq. 38 and read its dual.

    The dual SDP is ``max nu s.t. M - nu E_qq - mu (E_qq' + E_q'q) >= 0``; its objective
    ``nu`` bounds eq. 38 from below whenever the slack is PSD, whereas the primal value of
    an approximate solution errs upwards.  cvxpy's equality duals ``y`` enter its
    Lagrangian as ``+ y (g(Z) - b)``, so ``nu = -y_1`` and ``mu = -y_2``.

    Returns
    -------
    Z : ndarray (8, 8)
    primal, lower : float
        The primal value and the dual objective (``primal`` when the solver gives no dual).
    slack_min : float or None
        Smallest eigenvalue of the dual slack (>= 0 up to the solver's tolerance).
    name, status : str
    """
    cp = import_cvxpy()
    Z = cp.Variable((8, 8), PSD=True)
    constraints = [cp.trace(Z[:4, :4]) == 1.0,
                   cp.trace(Z[:4, 4:]) + cp.trace(Z[4:, :4]) == 0.0]
    problem = cp.Problem(cp.Minimize(cp.trace(Mn @ Z)), constraints)
    # 1e-10: the certificate's lower bound is only as good as the SDP optimum, and small
    # noise gives optima of order 1e-6 of |M| that the default 1e-8 would blur.
    name, status = solve_conic(problem, solver, what="the semidefinite relaxation of eq. 38",
                               tol=1e-10)
    Zv = np.asarray(Z.value, dtype=float)
    primal = float(problem.value)
    y1, y2 = constraints[0].dual_value, constraints[1].dual_value
    if y1 is None or y2 is None:
        return 0.5 * (Zv + Zv.T), primal, primal, None, name, status
    nu, mu = -float(y1), -float(y2)
    slack = Mn - nu * _E_QQ - 2.0 * mu * _E_QQD
    return 0.5 * (Zv + Zv.T), primal, nu, float(np.linalg.eigvalsh(slack)[0]), name, status


def _project_to_constraints(x: np.ndarray) -> np.ndarray:
    """Nearest-in-spirit feasible point: ``q / |q|``, then ``q'`` made orthogonal to ``q``."""
    q, qd = x[:4], x[4:]
    nq = np.linalg.norm(q)
    if not nq > 0:
        raise DegenerateMotionError(
            "the relaxation of eq. 38 gave a zero rotation quaternion: X is undetermined")
    q = q / nq
    qd = qd / nq
    qd = qd - (q @ qd) * q
    return np.concatenate([q, qd])


def _multipliers(Mn, x):
    """Least-squares ``(nu, mu)`` of the stationarity ``M x = nu E_qq x + mu E_qq' x``."""
    G = np.column_stack([_E_QQ @ x, _E_QQD @ x])
    lam, *_ = np.linalg.lstsq(G, Mn @ x, rcond=None)
    return lam


def _polish(Mn, x0, max_iter=25):
    """Newton's method on the KKT system of eq. 38, started at the extracted ``x0``.

    Unknowns ``(x, nu, mu)``; equations ``(M - nu E_qq - mu E_qq') x = 0``,
    ``(x^T E_qq x - 1) / 2 = 0``, ``x^T E_qq' x / 2 = 0``.  The Jacobian is regular at a
    strict minimiser, also on noise-free data (where ``M`` is singular), so the iteration
    converges quadratically from the SDP's answer.  The result is projected back onto the
    constraints and kept only if it costs no more than the projected starting point.
    """
    x = _project_to_constraints(x0)
    nu, mu = _multipliers(Mn, x)
    best = (float(x @ Mn @ x), x.copy(), nu, mu)
    for _ in range(max_iter):
        S = Mn - nu * _E_QQ - mu * _E_QQD
        gq, gd = _E_QQ @ x, _E_QQD @ x
        F = np.concatenate([S @ x, [0.5 * (x @ gq - 1.0), 0.5 * (x @ gd)]])
        J = np.zeros((10, 10))
        J[:8, :8] = S
        J[:8, 8] = -gq
        J[:8, 9] = -gd
        J[8, :8] = gq
        J[9, :8] = gd
        try:
            step = np.linalg.solve(J, -F)
        except np.linalg.LinAlgError:
            break
        if not np.all(np.isfinite(step)):
            break
        x = x + step[:8]
        nu, mu = nu + step[8], mu + step[9]
        if np.linalg.norm(step) <= 1e-15 * max(1.0, np.linalg.norm(x)):
            break
    x = _project_to_constraints(x)
    cost = float(x @ Mn @ x)
    # Keep the polished point only if it is at least as good as the extracted one (a
    # Newton step from a poor start can reach another stationary point).
    if cost <= best[0] + 1e-14:
        nu, mu = _multipliers(Mn, x)
        return x, cost, nu, mu
    return best[1], best[0], best[2], best[3]


def _numerical_rank(eigenvalues, tol):
    top = max(float(eigenvalues[0]), 1e-300)
    return int(np.sum(eigenvalues > tol * top))


def solve_polynomial(A, B, *, solver=None, on_loose="raise", rank_tol=1e-6, gap_tol=1e-7,
                     length_scale=1.0):
    """Globally optimal X of eq. 38 from its semidefinite relaxation, with a certificate.

    Parameters
    ----------
    A, B : ndarray, shape (m, 4, 4)
        Motions with ``A_i X = X B_i`` (gripper and camera for eye-in-hand), validated, in
        the normalised length unit (translations of order 1).
    solver : str, optional
        cvxpy solver for the SDP; default Clarabel, else SCS, else ECOS.
    on_loose : {"raise", "warn"}
        What to do when the relaxation is not tight (rank above 1 after removing the
        ``(0, q)`` artefact, or a gap above tolerance): raise
        :class:`DegenerateMotionError`, or issue a ``UserWarning`` and return the best
        extracted solution with ``tight=False`` in the certificate.
    rank_tol : float
        An eigenvalue of the purified moment matrix counts towards its rank when it exceeds
        ``rank_tol`` times the largest.  The SDP solver leaves eigenvalues of ~1e-9 in
        directions that should be 0 (its interior-point slack), so 1e-6 separates them
        from a real second solution with a 1000-fold margin.
    gap_tol : float
        Tolerated ``upper - lower`` bound gap, relative to the largest eigenvalue of ``M``
        (costs are normalised by it); the SDP is solved to ~1e-10 of that scale.
    length_scale : float
        The normalised length unit (passed by the registry), reported in the extras: the
        costs are in that unit (dimensionless rotation terms plus squared lengths).

    Returns
    -------
    R : ndarray, shape (3, 3)
        Rotation of X.
    t : ndarray, shape (3,)
        Translation of X, normalised length unit: ``(0, t) = 2 q' conj(q)`` (the review's eq. 22).
    extras : dict
        ``{"certificate": {...}, "solver": name, "status": cvxpy status,
        "length_scale": float}``, the certificate with ``rank`` (after removing the
        ``(0, q)`` artefact), ``raw_rank`` and ``eigenvalues`` of ``Z`` (descending),
        ``purified_eigenvalues``, ``artefact_weight`` (the eigenvalue along ``(0, q)``),
        ``lower_bound`` (the SDP optimum, read from the dual objective; like every number
        from the solver it is accurate to ~1e-10 of ``|M|``, so the gap can be negative by
        that much), ``upper_bound`` (eq. 38's cost at the returned X), ``gap`` (their
        difference) and ``relative_gap`` (divided by ``|M|``), ``sdp_primal_value``,
        ``sdp_dual_slack_min_eigenvalue`` (of the SDP's own dual slack, relative to
        ``|M|``), ``dual_min_eigenvalue`` (smallest eigenvalue of
        ``M - nu E_qq - mu E_qq'`` at the polished KKT point, relative to ``|M|``; >= 0 up
        to rounding proves global optimality without trusting the SDP solver), ``order``
        (1) and ``tight``.

    Raises
    ------
    DegenerateMotionError
        When the relaxation is not tight and ``on_loose="raise"`` (several global minimisers:
        the data do not determine X), or when the SDP solver fails.
    """
    if on_loose not in _ON_LOOSE:
        raise InvalidInputError(f"on_loose={on_loose!r}; expected one of {_ON_LOOSE}")
    if len(A) < 2:
        raise DegenerateMotionError(
            f"eq. 38 needs at least 2 motions with non-parallel rotation axes, got {len(A)}")
    M = dual_quaternion_cost_matrix(A, B)
    scale = float(np.linalg.eigvalsh(M)[-1])
    if not (np.isfinite(scale) and scale > 0):
        raise DegenerateMotionError(
            "eq. 38's cost matrix is zero or not finite: every motion is the identity")
    # The SDP is solved on M / |M| so that the solver's absolute tolerances mean the same
    # for every data set; bounds are reported in that normalised scale times |M|.
    Mn = M / scale
    Z, primal, lower, slack_min, name, status = _shor_relaxation(Mn, solver)
    raw_eig = np.linalg.eigvalsh(Z)[::-1]

    # Extract from Z_qq (which the (0, q) artefact does not touch), polish, then purify.
    lam_q, V_q = np.linalg.eigh(Z[:4, :4])
    q0 = V_q[:, -1]
    qd0 = Z[4:, :4] @ q0 / max(lam_q[-1], 1e-300)
    x, upper, nu, mu = _polish(Mn, np.concatenate([q0, qd0]))
    e = np.concatenate([np.zeros(4), x[:4]])
    artefact = float(e @ Z @ e)
    P = np.eye(8) - np.outer(e, e)
    pure_eig = np.linalg.eigvalsh(P @ Z @ P)[::-1]
    rank = _numerical_rank(pure_eig, rank_tol)
    dual_min = float(np.linalg.eigvalsh(Mn - nu * _E_QQ - mu * _E_QQD)[0])
    gap = upper - lower
    tight = bool(rank == 1 and gap <= gap_tol and dual_min >= -gap_tol)

    if x[0] < 0:  # q_1 >= 0 (eq. 38): pick one of the double cover
        x = -x
    certificate = {
        "rank": rank,
        "raw_rank": _numerical_rank(raw_eig, rank_tol),
        "eigenvalues": raw_eig,
        "purified_eigenvalues": pure_eig,
        "artefact_weight": artefact,
        "lower_bound": lower * scale,
        "upper_bound": upper * scale,
        "gap": gap * scale,
        "relative_gap": gap,
        "sdp_primal_value": primal * scale,
        "sdp_dual_slack_min_eigenvalue": slack_min,
        "dual_min_eigenvalue": dual_min,
        "order": 1,
        "tight": tight,
    }
    if not tight:
        shown = np.array2string(pure_eig[:3], precision=3)
        reason = (f"the semidefinite relaxation of eq. 38 is not tight: rank {rank} after "
                  f"removing the (0, q) artefact (eigenvalues {shown}, "
                  f"rank_tol {rank_tol:g}), relative gap {gap:.3g} (gap_tol {gap_tol:g}), "
                  f"dual certificate eigenvalue {dual_min:.3g}. ")
        if rank > 1:
            reason += ("Several X fit the motions equally well (nearly parallel rotation "
                       "axes or too little rotation?); higher moment orders cannot help, "
                       "since order 1 already attains the global minimum")
        else:
            reason += (f"The bounds do not meet: {name}'s answer ({status}) is too "
                       "inaccurate to certify; try solver='CLARABEL'")
        if on_loose == "raise":
            raise DegenerateMotionError(reason)
        warn(reason + "; returning the best extracted solution", UserWarning,
                      stacklevel=2)
    T = geo.transform_from_dualquat(x)
    extras = {"certificate": certificate, "solver": name, "status": status,
              "length_scale": float(length_scale)}
    return T[:3, :3], T[:3, 3], extras
