"""Zhao: hand-eye calibration as L-infinity (minimax) second-order cone programmes.

Z. Zhao, "Hand-eye calibration using convex optimization", IEEE ICRA 2011 (the review's
reference [33]).  The review, section 3.6.3, eqs. 39-41.

Both methods minimise the *largest* per-motion residual (eq. 39) of a linear form of
``A_i X = X B_i``, which makes the problem a second-order cone programme (SOCP): one cone
``|r_i(x)|_2 <= delta`` per motion.  They are solved with cvxpy (Clarabel, else SCS or ECOS,
all local: no network, no licence), and the cones of all motions are built as one stacked
array and one vectorised cone constraint, never per motion in Python.

``convex_kronecker``
    The Kronecker form (the review's eq. 29, Andreff et al.): ``C_i x = d_i`` with
    ``x = [vec(R_X); t_X]`` (12 unknowns, ``vec`` stacking columns),
    ``C_i = [[I_9 - R_B (x) R_A, 0], [t_B^T (x) I_3, I_3 - R_A]]``, ``d_i = [0; t_A]``,
    and eq. 40: ``min delta s.t. |C_i x - d_i| <= delta``.  The 3 x 3 block of the optimum
    is not a rotation; it is projected onto SO(3) (the review's eqs. 32-33 in their SVD form),
    and, by default, ``t_X`` is re-solved with that rotation fixed as the smaller SOCP
    ``min delta s.t. |(I - R_A) t - (t_A - R_X t_B)| <= delta`` (the L-infinity form of
    eq. 31): after the projection the translation of eq. 40 no longer matches the rotation.
``convex_dual_quaternion``
    Daniilidis' dual-quaternion form (the review's eqs. 25-26): ``S_i x = 0`` with
    ``x = (q, q')`` (8 unknowns), and eq. 41: ``min delta s.t. |S_i x| <= delta, D x >= f``.
    ``x = 0`` would solve the cones, so the linear constraint fixes the scale:
    ``q_ref^T q >= 1`` with ``q_ref`` the closed-form least-squares rotation quaternion of
    the same equations (the eigenvector of the smallest eigenvalue of
    ``sum_i S_i,q^T S_i,q``, the quaternion method of the review's eqs. 15-20).  Since shrinking
    ``x`` shrinks every residual, the optimum has ``q_ref^T q = 1``.  ``x`` is then made a
    unit dual quaternion (``q / |q|``, ``q'`` made orthogonal to ``q``), which is the
    review's remark that ``|q_X| = 1`` must hold too.
"""
from __future__ import annotations

import numpy as np

from .. import geometry as geo
from ..errors import DegenerateMotionError
from ..geometry import unvec, vec
from ._common import motion_dual_quaternions
from ._conic import import_cvxpy, solve_conic

__all__ = ["solve_convex_kronecker", "solve_convex_dual_quaternion", "kronecker_system",
           "dual_quaternion_system"]

_I3 = np.eye(3)
_I9 = np.eye(9)
# Below this ratio of an eigenvalue to the largest, the normal matrix of a stacked linear
# system is singular to double precision (its eigenvalues carry errors of ~1e-16 of the
# largest): the system does not determine x.
_SINGULAR_RATIO = 1e-12
# Under noise a degenerate rotation system is no longer singular: its would-be null
# directions fit the data as badly as the noise, like the best one.  When the second-best
# direction's eigenvalue is within this factor of the best one's, the rotation rows single
# out no rotation (the axis spread is below about sqrt(3) times the noise).  Degenerate
# scenes (parallel axes, pure translations) under noise give ratios near 1; well-posed
# ones give ratios that grow with the square of (axis spread / noise), far above 3 unless
# the noise is nearly as large as the rotations.
_NEXT_BEST_RATIO = 3.0


def kronecker_system(A: np.ndarray, B: np.ndarray):
    """``C_i`` and ``d_i`` of the Kronecker form of ``A_i X = X B_i`` (the review's eq. 29).

    ``R_A R_X R_B^T = R_X`` is ``(R_B (x) R_A) vec(R_X) = vec(R_X)``, and
    ``R_A t_X + t_A = R_X t_B + t_X`` is ``(t_B^T (x) I_3) vec(R_X) + (I_3 - R_A) t_X = t_A``,
    with ``vec`` stacking columns.

    Parameters
    ----------
    A, B : ndarray, shape (m, 4, 4)
        Motions (normalised length unit).

    Returns
    -------
    C : ndarray, shape (m, 12, 12)
    d : ndarray, shape (m, 12)
    """
    m = len(A)
    RA, RB = A[:, :3, :3], B[:, :3, :3]
    C = np.zeros((m, 12, 12))
    # kron(P, Q)[3 i + k, 3 j + l] = P[i, j] Q[k, l]
    C[:, :9, :9] = _I9 - np.einsum("nij,nkl->nikjl", RB, RA).reshape(m, 9, 9)
    C[:, 9:, :9] = np.einsum("nj,kl->nkjl", B[:, :3, 3], _I3).reshape(m, 3, 9)
    C[:, 9:, 9:] = _I3 - RA
    d = np.zeros((m, 12))
    d[:, 9:] = A[:, :3, 3]
    return C, d


def dual_quaternion_system(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Daniilidis' ``S_i`` (6 x 8) with ``S_i (q, q') = 0`` at X (the review's eqs. 25-26).

    ``S_i = [[a - b, [a + b]x, 0, 0], [a' - b', [a' + b']x, a - b, [a + b]x]]`` with
    ``a, a'`` (``b, b'``) the vector parts of the real and dual quaternions of ``A_i``
    (``B_i``), signs made consistent by :func:`motion_dual_quaternions`.

    Returns
    -------
    ndarray, shape (m, 6, 8)
    """
    qa, qb = motion_dual_quaternions(A, B)
    a, ad, b, bd = qa[:, 1:4], qa[:, 5:8], qb[:, 1:4], qb[:, 5:8]
    S = np.zeros((len(qa), 6, 8))
    S[:, :3, 0] = a - b
    S[:, :3, 1:4] = geo.hat(a + b)
    S[:, 3:, 0] = ad - bd
    S[:, 3:, 1:4] = geo.hat(ad + bd)
    S[:, 3:, 4] = a - b
    S[:, 3:, 5:8] = geo.hat(a + b)
    return S


def _require_determined(N: np.ndarray, keep: int, what: str, why: str,
                        floor: float = 0.0, next_best: bool = True) -> None:
    """Raise unless the normal matrix ``N`` has exactly ``keep`` small eigenvalues.

    ``keep`` is the dimension of the null space the method expects on noise-free data (1
    for a homogeneous rotation system, 2 for Daniilidis' system, 0 for an inhomogeneous
    one).  The next eigenvalue must be clearly non-zero (``_SINGULAR_RATIO``) and, when
    ``keep > 0`` and `next_best`, clearly above the ``keep`` small ones
    (``_NEXT_BEST_RATIO``); the largest must exceed ``floor`` (for rotation rows, whose
    entries are of the order of the rotation angles: rotations of rounding size are no
    rotations).
    """
    lam = np.linalg.eigvalsh(N)
    if not np.all(np.isfinite(lam)) or lam[-1] <= floor:
        raise DegenerateMotionError(
            f"{what}: the normal matrix is (almost) zero or not finite (largest eigenvalue "
            f"{lam[-1]:.2g}): no motion rotates")
    if lam[keep] <= _SINGULAR_RATIO * lam[-1]:
        raise DegenerateMotionError(
            f"{what}: the normal matrix is singular (eigenvalue ratio "
            f"{lam[keep] / lam[-1]:.2g}): {why}")
    if next_best and keep > 0 and lam[keep] <= _NEXT_BEST_RATIO * max(lam[keep - 1], 0.0):
        raise DegenerateMotionError(
            f"{what} single out no solution: the next-best direction fits within a factor "
            f"{lam[keep] / max(lam[keep - 1], 1e-300):.2g} of the best (expected > "
            f"{_NEXT_BEST_RATIO:g}): {why}, or noise as large as the rotations")


def _minimax(rows: np.ndarray, rhs: np.ndarray, n_unknowns: int, solver, what: str,
             extra_constraints=None):
    """``min delta s.t. |rows_i x - rhs_i|_2 <= delta`` for every motion ``i`` (eq. 39).

    ``rows (m, k, n)`` and ``rhs (m, k)`` become one stacked ``(m k, n)`` product and one
    cone constraint with ``m`` cones along the motion axis.  Returns
    ``(x, delta, solver, status)``.
    """
    cp = import_cvxpy()
    m, k, n = rows.shape
    x = cp.Variable(n_unknowns)
    delta = cp.Variable(nonneg=True)
    residual = cp.reshape(rows.reshape(m * k, n) @ x - rhs.reshape(m * k), (m, k), order="C")
    constraints = [cp.SOC(delta * np.ones(m), residual, axis=1)]
    if extra_constraints is not None:
        constraints += extra_constraints(x)
    problem = cp.Problem(cp.Minimize(delta), constraints)
    name, status = solve_conic(problem, solver, what=what)
    if x.value is None or delta.value is None:
        raise DegenerateMotionError(f"{name} returned no solution for {what} ({status})")
    xv = np.asarray(x.value, dtype=float).reshape(n_unknowns)
    if not np.all(np.isfinite(xv)):
        raise DegenerateMotionError(f"{name} returned a non-finite solution for {what}")
    return xv, float(delta.value), name, status


def _max_residual(rows, rhs, x):
    return float(np.max(np.linalg.norm(np.einsum("mkn,n->mk", rows, x) - rhs, axis=1)))


def solve_convex_kronecker(A, B, *, solver=None, refine_translation=True, length_scale=1.0):
    """X minimising the largest Kronecker residual (the review's eq. 40), then projected to SE(3).

    Parameters
    ----------
    A, B : ndarray, shape (m, 4, 4)
        Motions with ``A_i X = X B_i`` (gripper and camera for eye-in-hand), validated, in
        the normalised length unit.
    solver : str, optional
        cvxpy solver; default Clarabel, else SCS, else ECOS.
    refine_translation : bool, default True
        Re-solve ``t_X`` with the projected rotation fixed, as the SOCP
        ``min delta s.t. |(I - R_A) t - (t_A - R_X t_B)| <= delta`` (L-infinity eq. 31).
        False keeps eq. 40's own ``t_X``, which was fitted together with a rotation block
        that the projection then changed.
    length_scale : float
        The normalised length unit (passed by the registry), reported in the extras.

    Returns
    -------
    R : ndarray, shape (3, 3)
    t : ndarray, shape (3,)
        Normalised length unit.
    extras : dict
        ``max_residual``: eq. 40's optimum ``delta`` (normalised units; rotation entries
        are dimensionless, translation entries lengths over ``length_scale``); ``x``: its
        minimiser ``[vec(R); t]`` (12,) before the projection, ``t`` in the input's unit;
        ``max_residual_final``: eq. 40's largest residual at the returned X (normalised
        units); ``translation_max_residual``: the optimum of the translation SOCP, a length
        in the input's unit (None when not refined); ``solver``, ``status``,
        ``length_scale`` (the input's unit).

    Raises
    ------
    DegenerateMotionError
        When the stacked system does not determine x (too few motions, parallel axes), the
        solver fails or reports the problem infeasible or unbounded, or the rotation block
        is too far from a rotation to be projected (singular or a reflection).
    """
    if len(A) < 2:
        raise DegenerateMotionError(
            f"eq. 40 needs at least 2 motions with non-parallel rotation axes, got {len(A)}")
    C, d = kronecker_system(A, B)
    why = "the motions do not determine X (parallel rotation axes or no rotation)"
    Cr = C[:, :9, :9]
    # The level of the registry's pure-translation test (mean sin^2(theta/2) < 1e-14);
    # these rows have entries of the order of the rotation angles.
    floor = 1e-14 * len(A)
    _require_determined(np.einsum("mki,mkj->ij", Cr, Cr), 1,
                        "the rotation rows of the Kronecker system (eq. 30)", why, floor)
    _require_determined(np.einsum("mki,mkj->ij", C, C), 0, "the Kronecker system of eq. 29",
                        why)
    x, delta, name, status = _minimax(C, d, 12, solver, "the SOCP of eq. 40")
    Rraw = unvec(x[:9])
    sv = np.linalg.svd(Rraw, compute_uv=False)
    if np.linalg.det(Rraw) <= 0 or sv[-1] <= 1e-6 * sv[0]:
        raise DegenerateMotionError(
            "the rotation block of eq. 40's minimiser is not close to a rotation (singular "
            f"values {np.array2string(sv, precision=3)}, det {np.linalg.det(Rraw):.3g}): the "
            "motions are too noisy or inconsistent to determine R_X")
    R = geo.project_to_so3(Rraw)
    t = x[9:]
    t_delta = None
    if refine_translation:
        RA = A[:, :3, :3]
        rhs = A[:, :3, 3] - np.einsum("ij,mj->mi", R, B[:, :3, 3])
        t, t_delta, _, _ = _minimax(_I3 - RA, rhs, 3, name, "the translation SOCP (eq. 31)")
    final = _max_residual(C, d, np.concatenate([vec(R), t]))
    x_input = np.concatenate([x[:9], x[9:] * length_scale])
    extras = {"max_residual": delta, "x": x_input, "max_residual_final": final,
              "translation_max_residual": None if t_delta is None else t_delta * length_scale,
              "solver": name, "status": status,
              "length_scale": float(length_scale)}
    return R, t, extras


def solve_convex_dual_quaternion(A, B, *, solver=None, length_scale=1.0):
    """X minimising the largest dual-quaternion residual ``|S_i x|`` (the review's eq. 41).

    Parameters
    ----------
    A, B : ndarray, shape (m, 4, 4)
        Motions with ``A_i X = X B_i``, validated, in the normalised length unit.
    solver : str, optional
        cvxpy solver; default Clarabel, else SCS, else ECOS.
    length_scale : float
        The normalised length unit (passed by the registry), reported in the extras.

    Returns
    -------
    R : ndarray, shape (3, 3)
    t : ndarray, shape (3,)
        Normalised length unit: ``(0, t) = 2 q' conj(q)`` after normalisation (eq. 22).
    extras : dict
        ``max_residual``: eq. 41's optimum ``delta`` for the scale ``q_ref^T q = 1``;
        ``x``: its minimiser (8,) before normalisation, the dual part in the input's unit;
        ``reference_quaternion``: ``q_ref`` (4,); ``solver``, ``status``, ``length_scale``
        (the input's unit).

    Raises
    ------
    DegenerateMotionError
        When ``sum S_i^T S_i`` has a null space of dimension > 2 (parallel rotation axes,
        no rotation: the review's eq. 28 needs exactly 2), the solver fails or reports the
        problem infeasible or unbounded, or the optimum has a zero rotation quaternion.
    """
    if len(A) < 2:
        raise DegenerateMotionError(
            f"eq. 41 needs at least 2 motions with non-parallel rotation axes, got {len(A)}")
    S = dual_quaternion_system(A, B)
    why = "the motions do not determine X (parallel rotation axes or no rotation)"
    Sq = S[:, :3, :4]
    Nq = np.einsum("mki,mkj->ij", Sq, Sq)
    # The registry's pure-translation test (mean sin^2(theta/2) < 1e-14): these rows are
    # sin(theta/2) times unit-size vectors.
    _require_determined(Nq, 1, "the rotation rows of Daniilidis' system (eq. 26)", why,
                        1e-14 * len(A))
    # Only exact singularity here: the two null vectors of eq. 28 carry different noise
    # (rotation and translation), so the next-best test does not apply to the full system.
    _require_determined(np.einsum("mki,mkj->ij", S, S), 2, "Daniilidis' system (eq. 27)", why,
                        next_best=False)
    q_ref = np.linalg.eigh(Nq)[1][:, 0]
    q_ref = q_ref if q_ref[0] >= 0 else -q_ref

    def scale_constraint(x):
        return [q_ref @ x[:4] >= 1.0]

    x, delta, name, status = _minimax(S, np.zeros(S.shape[:2]), 8, solver,
                                      "the SOCP of eq. 41", scale_constraint)
    if not np.linalg.norm(x[:4]) > 0:
        raise DegenerateMotionError("eq. 41's minimiser has a zero rotation quaternion")
    T = geo.transform_from_dualquat(x)
    x_input = np.concatenate([x[:4], x[4:] * length_scale])
    extras = {"max_residual": delta, "x": x_input, "reference_quaternion": q_ref, "solver": name,
              "status": status, "length_scale": float(length_scale)}
    return T[:3, :3], T[:3, 3], extras
