"""Pieces shared by the solvers: pair weights, the translation step (review eq. 12), Park's
rotation (eq. 11), the rank and equilibration tests of their normal equations, the robust-loss
options of the least-squares refiners, and the sign-consistent dual quaternions of the motions.
"""
from __future__ import annotations

import math

import numpy as np

from .. import geometry as geo
from ..errors import DegenerateMotionError, InvalidInputError
from .._linalg3 import eigenvalue_ratio_bounds, solve_spd3
from .._robust_stats import mad_sigma
from .._motions import PoseMotions
from .._pairs import pair_sums

#: The robust losses of :func:`scipy.optimize.least_squares`.
LOSSES = ("linear", "huber", "soft_l1", "cauchy", "arctan")

# Relative eigenvalue below which a direction of a normal matrix counts as undetermined:
# rounding leaves eigenvalues of ~1e-16 * largest, while any informative motion set (axes
# more than ~1e-5 rad apart, the registry's own threshold) gives more than ~1e-10.
RANK_TOL = 1e-12
_I3 = np.eye(3)

# Relative residual below which the data count as exact and equilibration stops.
_EXACT = 1e-14

# Smallest relative eigenvalue of J^T J at a least-squares solution below which some direction
# of X is not determined by the residuals (the relative rounding level of a Gauss-Newton
# solve, looser than RANK_TOL because J^T J squares J's condition number).
GAUSS_NEWTON_RANK_TOL = 1e-10


def rank_deficient(lam: np.ndarray, nullity: int = 0, tol: float = RANK_TOL) -> bool:
    """Whether a normal matrix has more than ``nullity`` undetermined directions.

    Parameters
    ----------
    lam : ndarray
        Its eigenvalues in ascending order (as :func:`numpy.linalg.eigvalsh` returns them).
    nullity : int
        Null directions the system has by construction (0 for an inhomogeneous system, 1
        for a homogeneous one).
    tol : float
        Relative to the largest eigenvalue.

    Returns
    -------
    bool
        True when an eigenvalue is not finite or ``lam[nullity] <= tol * lam[-1]``.
    """
    return not np.all(np.isfinite(lam)) or lam[nullity] <= tol * max(lam[-1], 1e-300)


def rank_deficient3(S, tol: float = RANK_TOL) -> bool:
    """:func:`rank_deficient` of the eigenvalues of a symmetric 3x3 normal matrix ``S``.

    A matrix whose certified eigenvalue-ratio bound
    (:func:`axxb_cv._linalg3.eigenvalue_ratio_bounds`) clears ``4 tol`` is full rank without
    asking LAPACK (the factor covers LAPACK's own rounding of the small eigenvalue); every
    other matrix gets the LAPACK test, so the answer is the same either way.

    Parameters
    ----------
    S : ndarray, shape (3, 3), or nested sequence
    tol : float
        Relative to the largest eigenvalue.

    Returns
    -------
    bool
    """
    if eigenvalue_ratio_bounds(S)[1] > 4.0 * tol:
        return False
    return rank_deficient(np.linalg.eigvalsh(np.asarray(S, dtype=float)), tol=tol)


def require_full_rank(J: np.ndarray, what: str, tol: float = GAUSS_NEWTON_RANK_TOL) -> None:
    """Raise when ``J^T J`` is singular: some combination of X's parameters is free.

    The test is on the correlation form ``D H D``, ``H = J^T J``, ``D = diag(H)^-1/2``, so that
    the units of the parameters (radians, lengths) do not enter it.

    Parameters
    ----------
    J : ndarray, shape (k, p)
        Jacobian of the residuals in the parameters at the solution.
    what : str
        How error messages name the cost.
    tol : float
        Relative eigenvalue of ``D H D`` at or below which a direction counts as undetermined.

    Raises
    ------
    DegenerateMotionError
        When a parameter does not enter the residuals, or ``D H D`` is singular to ``tol``.
    """
    H = J.T @ J
    d = np.sqrt(np.diag(H))
    if not np.all(np.isfinite(d)) or np.any(d <= 0):
        raise DegenerateMotionError(
            f"the {what} cost does not depend on some parameter of X: the motions' rotation "
            "axes must span two directions (and not all rotations may be zero)"
        )
    lam = np.linalg.eigvalsh(H / np.outer(d, d))
    if rank_deficient(lam, tol=tol):
        raise DegenerateMotionError(
            f"the {what} cost does not determine X: its Gauss-Newton matrix is singular "
            f"(eigenvalue ratio {lam[0] / max(lam[-1], 1e-300):.2g}); the motions' rotation "
            "axes must span two directions (and not all rotations may be zero)"
        )


def check_loss(loss, f_scale) -> None:
    """Validate a robust-loss option pair of the least-squares refiners.

    Parameters
    ----------
    loss : str
        One of :data:`LOSSES`.
    f_scale : float or None
        The loss's margin: None (the solver's default) or a finite number > 0.

    Raises
    ------
    InvalidInputError
        For an unknown loss or a non-positive or non-finite ``f_scale``.
    """
    if loss not in LOSSES:
        raise InvalidInputError(f"loss={loss!r}; expected one of {LOSSES}")
    if f_scale is not None:
        f = float(f_scale)
        if not np.isfinite(f) or f <= 0:
            raise InvalidInputError(f"f_scale must be a finite number > 0, got {f_scale!r}")


def robust_scale(r: np.ndarray) -> float:
    """Standard deviation of residual components from their median absolute value.

    Parameters
    ----------
    r : ndarray, any shape
        Residual components, assumed centred on 0 (in their own unit).

    Returns
    -------
    float
        ``1.4826 median(|r|)`` (the Gaussian-consistent MAD), 0 for no residuals.  Unlike the
        RMS, a minority of outliers does not inflate it.
    """
    return mad_sigma(r)


def motion_dual_quaternions(A: np.ndarray, B: np.ndarray):
    """Unit dual quaternions of the motions with consistent signs (review eqs. 21-23).

    Parameters
    ----------
    A, B : ndarray, shape (m, 4, 4)
        Motions with ``A_i X = X B_i`` (normalised length unit).

    Returns
    -------
    a, b : ndarray, shape (m, 8)
        ``[real (w, x, y, z), dual (w, x, y, z)]``.  ``a`` has ``a_w >= 0``.  ``b`` and
        ``-b`` are the same motion, but ``a * x - x * b`` (review eq. 38) is only zero at X
        for the sign with ``a = x b conj(x)``, whose scalar parts (real ``cos(theta/2)`` and
        dual ``-d/2 sin(theta/2)``) equal those of ``a``, since conjugation keeps them.  The
        sign of ``b`` is therefore the one that makes ``a_w b_w + a'_w b'_w`` non-negative:
        the review's "real parts non-negative" rule, with the dual scalar (the pitch)
        deciding near ``theta = pi``, where both real parts vanish.
    """
    a = geo.dualquat_from_transform(A)
    b = geo.dualquat_from_transform(B)
    agree = a[:, 0] * b[:, 0] + a[:, 4] * b[:, 4]
    b = b * np.where(agree < 0.0, -1.0, 1.0)[:, None]
    return a, b


def equilibration_ratio(rot_sq: float, other_sq: float, rot_size: float, other_size: float):
    """The factor to change the length unit by, or None when row equilibration is done.

    Andreff's and Daniilidis' joint systems mix unitless rotation rows with rows carrying
    lengths, so OpenCV's answers change between metres and millimetres.  Ours normalise the
    lengths, then repeat each solve in a length unit scaled by this factor, so that both
    blocks of rows end up with residuals of the same RMS: each block weighted by an estimate
    of its inverse noise, which no unit can change.  On noise-free data every weighting gives
    the exact X.

    Parameters
    ----------
    rot_sq, other_sq : float
        Squared residuals of the rotation rows and of the length-carrying rows at the last
        solve.
    rot_size, other_size : float
        The scales they are compared with (traces of the blocks' normal matrices).

    Returns
    -------
    float or None
        ``sqrt(other_sq / rot_sq)`` clipped to [1e-3, 1e3]; None when either residual is at
        rounding level (exact data: every weighting gives the same X) or the ratio is within
        1e-3 of 1.
    """
    if rot_sq <= _EXACT * rot_size or other_sq <= _EXACT * other_size:
        return None
    ratio = min(max(math.sqrt(other_sq / rot_sq), 1e-3), 1e3)
    if abs(ratio - 1.0) < 1e-3:
        return None
    return ratio


def canonical_sign(w: np.ndarray) -> np.ndarray:
    """+1 / -1 making a quaternion's scalar part non-negative (0 counts as positive).

    OpenCV's Horaud and Daniilidis methods flip each relative (dual) quaternion to a
    non-negative real part; per pair this is the sign of ``q_j . q_i``.
    """
    return np.where(w < 0, -1.0, 1.0)


def sign_agreement(wa: np.ndarray, wb: np.ndarray) -> np.ndarray:
    """``canonical_sign(wa) * canonical_sign(wb)``, in one comparison.

    (They differ only where ``wa`` or ``wb`` is exactly 0, a rotation of exactly pi, where
    either sign is as good.)
    """
    return np.where(wa * wb < 0.0, -1.0, 1.0)


def half_angle_log_factor(w: np.ndarray) -> np.ndarray:
    """``g(w)`` with ``log(R) = g(w) v`` for the unit quaternion ``(w, v)`` of ``R``.

    ``g(w) = 2 sign(w) arccos|w| / sqrt(1 - w^2)``.  ``1 - w^2`` is formed as
    ``(1 - |w|)(1 + |w|)`` because ``1 - |w|`` is exact near ``|w| = 1`` (small rotations)
    where ``1 - w*w`` would lose half the digits; the series ``1 + (1 - x) / 3`` takes over
    where the ratio is 1 to machine precision anyway.  (Evaluated in place: over all pairs of
    a large recording it is most of Park's time.)
    """
    w = np.asarray(w, dtype=float)
    x = np.minimum(np.abs(w), 1.0)
    d = 1.0 - x
    small = d < 1e-10
    root = 1.0 + x
    root *= d
    np.sqrt(root, out=root)
    g = np.arccos(x, out=x)
    np.divide(g, root, out=g, where=~small)
    if small.any():
        g[small] = 1.0 + d[small] / 3.0
    g *= 2.0
    np.negative(g, out=g, where=w < 0)   # canonical_sign(w): 0 counts as positive
    return g


def translation_sums(motions: PoseMotions, k=None) -> list:
    """The pair-sum specs of the normal equations of review eq. 12 (:func:`translation_from_sums`).

    ``sum 1``, ``sum R_A``, ``sum t_A``, ``sum t_B``, ``sum R_A t_A^T`` and ``sum R_A t_B^T``:
    none depends on ``R_X``, so they can be summed in the same pass as a rotation step's sums.

    Parameters
    ----------
    motions : PoseMotions
    k : int, optional
        Index of the pair weight to use, for a weight function returning a tuple
        (:func:`axxb_cv._pairs.pair_sums`).

    Returns
    -------
    list
        Specs for :func:`axxb_cv._pairs.pair_sums`.
    """
    rotA, transA, transB = motions.rot_A(), motions.trans_A(), motions.trans_B()
    specs = [(motions.ones(),), (rotA,), (transA,), (transB,), (rotA, transA), (rotA, transB)]
    return specs if k is None else [spec + (k,) for spec in specs]


def translation_normal_equations(sums, R: np.ndarray):
    """``C^T C`` and ``C^T d`` of review eq. 12 from the sums of :func:`translation_sums`.

    ``C^T C = sum (I - R_A)^T (I - R_A) = 2 K I - sum R_A - sum R_A^T`` for rotations, and
    ``C^T d = sum (I - R_A^T)(t_A - R_X t_B) = sum t_A - R_X sum t_B - sum R_A^T t_A
    + sum R_A^T R_X t_B``.

    Returns
    -------
    N : ndarray (3, 3)
    rhs : ndarray (3,)
    """
    count, s_RA, s_tA, s_tB, m_RA_tA, m_RA_tB = sums[:6]
    s_RA = s_RA.reshape(3, 3)
    N = 2.0 * float(count[0]) * _I3 - s_RA - s_RA.T
    # m_RA_t[(a, b), c] = sum R_A[a, b] t[c]: sum R_A^T t_A is its trace over (a, c), and
    # sum R_A^T R t_B its contraction with R[a, c]
    rhs = (s_tA - R.dot(s_tB) - m_RA_tA.reshape(3, 3, 3).trace(axis1=0, axis2=2)
           + m_RA_tB.reshape(3, 3, 3).transpose(1, 0, 2).reshape(3, 9).dot(R.reshape(9)))
    return N, rhs


def translation_from_sums(sums, R: np.ndarray) -> np.ndarray:
    """``t_X`` of review eq. 12 from the sums of :func:`translation_sums` and ``R_X``.

    Raises
    ------
    DegenerateMotionError
        When ``C^T C`` is singular: the rotation axes do not span two directions.
    """
    return _solve_translation(*translation_normal_equations(sums, R), "")


def translation_least_squares(motions: PoseMotions, R: np.ndarray, weight=None) -> np.ndarray:
    """Least-squares ``t_X`` of ``(I - R_A) t_X = t_A - R_X t_B`` over the (weighted) pairs.

    Review eq. 12 (Tsai & Lenz's eq. 15), the translation step of Tsai, Park and Horaud as
    OpenCV implements them, solved through its 3x3 normal equations, whose sums are pair sums
    (:func:`translation_sums`, :func:`translation_from_sums`).

    Returns the translation in the normalised length unit of ``motions``.
    """
    return translation_from_sums(pair_sums(motions.pairs, weight, translation_sums(motions)), R)


def _stacked_translation(RA, tA, tB, R, w=None, equation="") -> np.ndarray:
    """``t_X`` from stacked motions ``R_A (m, 3, 3)``, ``t_A, t_B (m, 3)``, optional weights ``w (m,)``.

    The normal equations ``sum w (I - R_A)^T (I - R_A) t_X = sum w (I - R_A)^T (t_A - R_X t_B)``
    as two products over the ``3 m`` stacked rows.
    """
    m = len(RA)
    C = (_I3 - RA).reshape(3 * m, 3)
    d = (tA - tB @ R.T).reshape(3 * m)
    Cw = C if w is None else C * np.repeat(w, 3)[:, None]
    return _solve_translation(Cw.T @ C, d @ Cw, equation)


def _solve_translation(N, rhs, equation) -> np.ndarray:
    if rank_deficient3(N):
        raise DegenerateMotionError(
            "the translation of X is undetermined: the rotation axes of the motions do not "
            f"span two directions{equation}"
        )
    return solve_spd3(N, rhs)


def stacked_translation_least_squares(A, B, R):
    """Least-squares ``t_X`` of ``(I - R_A,i) t_X = t_A,i - R_X t_B,i`` over all motions.

    The translation step shared by the separable methods on explicit motions (the pair-sum
    form is :func:`translation_least_squares`): the review's eq. 31 (= eq. 12, and Shiu &
    Ahmad's eq. 9 with ``n`` motions instead of two), solved through its 3x3 normal
    equations ``sum (I - R_A)^T (I - R_A) t_X = sum (I - R_A)^T (t_A - R_X t_B)``.

    Parameters
    ----------
    A, B : ndarray, shape (m, 4, 4)
        Motions with ``A_i X = X B_i``.
    R : ndarray, shape (3, 3)
        The rotation of X already estimated.

    Returns
    -------
    ndarray, shape (3,)
        ``t_X`` in the motions' length unit.

    Raises
    ------
    DegenerateMotionError
        When the normal matrix is singular: the rotation axes of A do not span two
        directions, so the translation along the common axis is free.
    """
    return _stacked_translation(A[:, :3, :3], A[:, :3, 3], B[:, :3, 3], R,
                                equation=" (eq. 31 is rank deficient)")


# OpenBLAS runs a matrix product on several threads only when M N K >= 2^18, and a threaded
# product of tall, thin matrices stalls whenever another process holds one of the cores
# (tens of times the single-threaded time on 2 shared cores).  The helpers below split such
# products into row blocks under that size: single-threaded, and memory-bound anyway, they
# run as fast on an idle machine.
_SINGLE_THREAD_PRODUCT = 1 << 18


def row_block(width: int) -> int:
    """Rows per block of a tall product whose two other dimensions multiply to ``width``."""
    return max(1, (_SINGLE_THREAD_PRODUCT - 1) // max(1, int(width)))


def gram_rows(X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """``X^T Y`` (p, q) of tall ``X (m, p)``, ``Y (m, q)``, summed over row blocks (notes above).

    Parameters
    ----------
    X, Y : ndarray, shapes (m, p) and (m, q)

    Returns
    -------
    ndarray, shape (p, q)
    """
    X = np.asarray(X, dtype=float)
    Y = np.asarray(Y, dtype=float)
    out = np.zeros((X.shape[1], Y.shape[1]))
    step = row_block(X.shape[1] * Y.shape[1])
    for s in range(0, len(X), step):
        out += X[s:s + step].T @ Y[s:s + step]
    return out


def gauss_newton_factor(H: np.ndarray) -> np.ndarray:
    """A square ``F`` with ``F^T F = H`` for a symmetric PSD normal matrix ``H = J^T J``.

    What :func:`require_full_rank` needs of a tall Jacobian ``J`` is ``J^T J``: given ``F``
    (``sqrt(max(lambda, 0)) V^T`` from ``H = V diag(lambda) V^T``) it tests the same matrix
    (to rounding) without the tall product.
    """
    lam, V = np.linalg.eigh(0.5 * (H + H.T))
    return np.sqrt(np.maximum(lam, 0.0))[:, None] * V.T


def park_rotation_from_moment(M: np.ndarray) -> np.ndarray:
    """Park & Martin's ``R_X = (M^T M)^{-1/2} M^T`` (review eq. 11) for ``M = sum beta alpha^T``.

    ``(M^T M)^{-1/2} M^T`` is the orthogonal polar factor of ``M^T``; taken as the nearest
    rotation (:func:`axxb_cv.geometry.project_to_so3`) it stays defined when ``M`` has rank 2
    (two motions, or all axes in one plane), where the unique rotation is
    ``U diag(1, 1, det(U V^T)) V^T``; for rank 3 and ``det > 0`` it is eq. 11 exactly.

    Parameters
    ----------
    M : ndarray, shape (3, 3)
        ``sum_k beta_k alpha_k^T`` of the rotation vectors ``alpha = log R_A``,
        ``beta = log R_B`` (weighted sums too).

    Returns
    -------
    ndarray, shape (3, 3)

    Raises
    ------
    DegenerateMotionError
        When ``M`` has rank < 2 (parallel axes, no rotation).
    """
    S = np.linalg.svd(M, compute_uv=False)
    if not np.all(np.isfinite(S)) or S[1] <= 1e-12 * max(S[0], 1e-300):
        raise DegenerateMotionError(
            "Park's rotation is undetermined: M has rank < 2 (parallel rotation axes or no "
            "rotation); OpenCV returns NaN here"
        )
    return geo.project_to_so3(M.T)


def park_rotation(alpha: np.ndarray, beta: np.ndarray) -> np.ndarray:
    """:func:`park_rotation_from_moment` from the motions' rotation vectors.

    Parameters
    ----------
    alpha, beta : ndarray, shape (m, 3)
        Rotation vectors (rad) of the motions ``A_k``, ``B_k``.

    Returns
    -------
    ndarray, shape (3, 3)

    Raises
    ------
    DegenerateMotionError
        When ``M`` has rank < 2 (parallel axes, no rotation).
    """
    return park_rotation_from_moment(gram_rows(beta, alpha))


def park_from_motions(A: np.ndarray, B: np.ndarray):
    """Park & Martin (review eqs. 11-12) on explicit motions, for the refiners' start values.

    What :func:`axxb_cv.solvers._park.solve_park` computes on
    ``PoseMotions.from_motions(A, B)``, to rounding, without building that object (whose
    per-pair features cost far more than the motions themselves for large ``m``): the rotation
    vectors ``g(w) v`` of the motions' unit quaternions ``(w, v)`` (:func:`half_angle_log_factor`)
    into :func:`park_rotation`, then the least-squares translation of eq. 12
    (:func:`stacked_translation_least_squares`).

    Parameters
    ----------
    A, B : ndarray, shape (m, 4, 4)
        Motions with ``A_k X = X B_k``.

    Returns
    -------
    R : ndarray, shape (3, 3)
    t : ndarray, shape (3,)
        In the motions' length unit.

    Raises
    ------
    DegenerateMotionError
        When ``M`` has rank < 2 (parallel axes, no rotation) or the translation is undetermined.
    """
    qA = geo.quat_from_matrix(A[:, :3, :3])
    qB = geo.quat_from_matrix(B[:, :3, :3])
    alpha = half_angle_log_factor(qA[:, 0])[:, None] * qA[:, 1:]
    beta = half_angle_log_factor(qB[:, 0])[:, None] * qB[:, 1:]
    R = park_rotation(alpha, beta)
    return R, stacked_translation_least_squares(A, B, R)
