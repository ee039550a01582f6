"""Daniilidis (1999): dual quaternions, as OpenCV implements it with its 2024 fix.

K. Daniilidis, "Hand-eye calibration using dual quaternions", Int. J. Robotics Research
18(3), 1999.  Review section 3.4, eqs. 21-28.

Three things here are ours, not the paper's or OpenCV's:

- **Row weights.**  The rows 0-2 of each ``S_i`` (eq. 26) are unitless, the rows 3-5 carry
  lengths; the solve is repeated (up to three passes) with the length-carrying rows
  re-weighted by :func:`~axxb_cv.solvers._common.equilibration_ratio`.  On noisy scenes this
  makes the rotation more accurate than the single solve's.
- **Two-sided translation.**  Re-weighted rows trade translation accuracy for rotation
  accuracy inside the joint null vector, so ``t_X`` is re-solved with the final rotation from
  the translation equation (review eq. 12, eq. 31) written with a fitted mixture of both
  sensors' estimates of ``R_A`` (:func:`_translation_two_sided`).  Against eq. 12 alone it
  lowers the translation error of eye-to-hand recordings and leaves eye-in-hand ones as they
  are.
- **The double root.**  The quadratic ``a s^2 + b s + c = 0`` that fixes the combination of
  the null vectors (eq. 24 on the plane of eq. 28, Daniilidis' eqs. 34-35) has real roots on
  exact data; noise can merge them and push the discriminant just below zero, where OpenCV
  returns NaN.  Its double root ``s = -b / (2 a)`` continues the real roots of data just
  short of the merge, and the answer moves like the square root of the discriminant there,
  so little is admitted: a shortfall ``-disc / (a + c)^2`` (which does not depend on the
  basis of the null plane, :func:`_null_space_solution`) up to :data:`_CLAMP_SHORTFALL` in
  the returned solve.  A solve that only sets the next one's weights may fall short by up to
  :data:`_WEIGHTING_SHORTFALL`: a poor first weighting (small rotations in the normalised
  unit) tilts the null plane a little off the constraint where the equilibrated one does
  not, while a clearly negative discriminant (tiny rotations drowned in noise) means the
  motions do not determine X, whatever a later weighting's roots say.  Beyond either,
  :class:`~axxb_cv.errors.DegenerateMotionError` is raised.
"""
from __future__ import annotations

import math

import numpy as np

from .. import geometry as geo
from ..errors import DegenerateMotionError
from .._linalg3 import solve_spd3
from .._motions import PoseMotions
from .._pairs import moments, pair_sums
from ._common import (equilibration_ratio, rank_deficient3, sign_agreement,
                      translation_normal_equations, translation_sums)

# the largest shortfalls of the quadratic's discriminant accepted (module notes)
_CLAMP_SHORTFALL = 0.01
_WEIGHTING_SHORTFALL = 0.1
# _translation_two_sided: at most so many alternations of its two closed-form steps (each
# lowers the cost, and they settle well within that), the change of w at which they stop (t
# moves by about that fraction of the two sides' disagreement, far below the noise), and the
# relative size of sum |E t|^2 below which the two sides' rotations agree to rounding.
_TWO_SIDED_ITERATIONS = 30
_TWO_SIDED_TOL = 1e-6
_EXACT_DISAGREEMENT = 1e-24
# the vector parts of the real and dual quaternions: a, a' (and b, b') of eq. 26
_SELECT = np.eye(8)[[1, 2, 3, 5, 6, 7]]
_I3 = np.eye(3)


def _system_basis() -> np.ndarray:
    """``T_k (12, 6, 8)`` with ``S = sum_k d_k T_k`` (review eq. 26) for ``d = (a, a', b, b')``."""
    basis = np.zeros((12, 6, 8))
    for k, d in enumerate(np.eye(12)):
        a, ap, b, bp = d[0:3], d[3:6], d[6:9], d[9:12]
        S = basis[k]
        S[0:3, 0] = a - b
        S[0:3, 1:4] = geo.hat(a + b)
        S[3:6, 0] = ap - bp
        S[3:6, 1:4] = geo.hat(ap + bp)
        S[3:6, 4] = a - b
        S[3:6, 5:8] = geo.hat(a + b)
    return basis


_BASIS = _system_basis()
# sum_i S_i^T S_i over either block of rows is linear in D = sum d d^T:
# D.ravel() @ map = (sum_kl D[k, l] T_k^T T_l).ravel() over the rows 0-2, or 3-5.
_ROT_ROWS = np.einsum("kpr,lps->klrs", _BASIS[:, :3], _BASIS[:, :3]).reshape(144, 64)
_DUAL_ROWS = np.einsum("kpr,lps->klrs", _BASIS[:, 3:], _BASIS[:, 3:]).reshape(144, 64)
# which entries of d carry a length (a', b'): they scale with 1 / (length unit)
_LENGTHS = np.tile(np.repeat([0.0, 1.0], 3), 2)


def solve_daniilidis(motions: PoseMotions, *, equilibrate: bool = True):
    """The dual quaternion of X from the 2-dimensional null space of ``T`` (review eqs. 25-28).

    ``T^T T = sum_i S_i^T S_i`` (eqs. 26-27) is linear in ``D = sum d d^T`` of the motions'
    ``d = (a, a', b, b')``, the vector parts of their dual quaternions: its motion-motion
    blocks are sign-free sums, the gripper-camera block carries the sign that makes both real
    parts non-negative.  The two eigenvectors of the smallest eigenvalues of ``T^T T`` play
    the role of OpenCV's last two right singular vectors ``v7, v8`` of ``T`` (eq. 28), and
    the constraint ``q . q' = 0`` (eq. 24) fixes their combination
    (:func:`_null_space_solution`).

    Parameters
    ----------
    motions : PoseMotions
    equilibrate : bool
        Re-weight the length-carrying rows (up to three passes), then re-solve the
        translation with both sensors' rotations (module notes).  ``False`` solves once in
        the normalised unit and returns the translation of that dual quaternion, as OpenCV
        does.

    Returns
    -------
    R : ndarray (3, 3)
    t : ndarray (3,)
        Normalised length unit.

    Raises
    ------
    DegenerateMotionError
        When ``T`` has more than two null directions (parallel rotation axes, no rotation),
        when the quadratic has clearly no real root (module notes: no combination of the null
        vectors is a dual quaternion, the motions fit no X), or when the translation is
        undetermined.
    """
    pairs = motions.pairs
    alpha = motions.dualquat_A().map(_SELECT)
    beta = motions.dualquat_B().map(_SELECT)

    def sign_product(block):
        return sign_agreement(motions.w_A(block), motions.w_B(block))

    # the sign-free sums in one pass, with those of the translation step (none depends on X)
    sums = pair_sums(pairs, None, [(alpha, alpha), (beta, beta)]
                     + (_two_sided_sums(motions) if equilibrate else []))
    (D_ab,) = moments(pairs, sign_product, [(alpha, beta)])
    D = np.empty((12, 12))
    D[:6, :6], D[6:, 6:] = sums[0], sums[1]
    D[:6, 6:] = D_ab
    D[6:, :6] = D_ab.T
    TT_rot = D.reshape(144).dot(_ROT_ROWS).reshape(8, 8)
    scale = 1.0
    worst_weighting = 0.0
    passes = 3 if equilibrate else 1
    for step in range(passes):
        # in the length unit `scale`, a' and b' (and q'_X) are divided by it
        k = 1.0 + (1.0 / scale - 1.0) * _LENGTHS
        TT_dual = (D * np.outer(k, k)).reshape(144).dot(_DUAL_ROWS).reshape(8, 8)
        dq, shortfall = _null_space_solution(TT_rot + TT_dual)
        if equilibrate:
            worst_weighting = max(worst_weighting, shortfall)
        if step == passes - 1:
            break  # the returned solve
        ratio = equilibration_ratio(float(dq @ TT_rot @ dq), float(dq @ TT_dual @ dq),
                                    np.trace(TT_rot), np.trace(TT_dual))
        if ratio is None:
            break
        scale *= ratio
    if worst_weighting > _WEIGHTING_SHORTFALL:
        raise DegenerateMotionError(
            f"Daniilidis' quadratic for the null-space combination has no real root (its "
            f"discriminant is {-worst_weighting:.3g} times (a + c)^2 in the normalised unit): the "
            "motions' rotations are too small or too noisy to determine X (OpenCV returns NaN "
            "here); include larger rotations, or use method='park'"
        )
    if shortfall > _CLAMP_SHORTFALL:
        raise DegenerateMotionError(
            f"Daniilidis' quadratic for the null-space combination has no real root: its "
            f"discriminant is {-shortfall:.3g} times (a + c)^2, beyond the -{_CLAMP_SHORTFALL:g} "
            "accepted as noise: no combination of the null vectors is a dual quaternion, so no "
            "X fits these motions (OpenCV returns NaN here)"
        )
    R = geo.matrix_from_quat(dq[:4])
    if not equilibrate:
        return R, _translation_of(dq[:4], dq[4:])
    return R, _translation_two_sided(sums[2:], R)


def _translation_of(q, qd) -> np.ndarray:
    """``t = 2 vec(q' conj(q))`` of the unit dual quaternion ``(q, q')``."""
    return 2.0 * geo.quat_multiply(qd, geo.quat_conjugate(q))[1:]


def _null_space_solution(TT: np.ndarray) -> tuple[np.ndarray, float]:
    """The unit dual quaternion in the span of the two smallest eigenvectors (eqs. 24, 28).

    With ``x = l1 v7 + l2 v8``, ``v7 = (u1, w1)``, ``v8 = (u2, w2)``, the constraint
    ``q . q' = 0`` is ``a l1^2 + b l1 l2 + c l2^2 = 0`` with ``a = u1 . w1``,
    ``b = u1 . w2 + u2 . w1``, ``c = u2 . w2``.  On exact data its two roots are X and the
    spurious ``(0, q_X)``; of the two, the one whose rotation part has the larger share of the
    unit combination is taken (the share of ``(0, q_X)`` is 0 in any basis).  Unlike OpenCV's
    comparison of ``|s u1 + u2|^2``, that does not depend on which basis of a (nearly)
    degenerate null plane the eigensolver returns, and the stable form of the quadratic
    formula used here never divides by ``a``.

    A negative discriminant is clamped to 0 (module notes).  ``a s^2 + b s + c`` is the form
    ``[[a, b/2], [b/2, c]]`` on the null plane, whose eigenvalues ``delta +- mu`` are ``+-mu``
    on exact data; noise moves their mean ``delta``, and ``disc < 0`` once
    ``|delta| > mu``.  ``-disc / (a + c)^2 = 1 - (mu / delta)^2`` measures how far past the
    merge, independently of the basis ``(v7, v8)``.

    Returns
    -------
    dq : ndarray (8,)
        ``(q, q')`` with ``|q| = 1`` and OpenCV's sign (``l2 >= 0``).
    shortfall : float
        0 when the quadratic has real roots; otherwise ``-disc / (a + c)^2`` in (0, 1], and
        ``dq`` is the double root.

    Raises
    ------
    DegenerateMotionError
        When ``TT`` has more than two null directions or the quadratic is not finite.
    """
    lam, V = np.linalg.eigh(TT)
    if lam[2] <= 1e-10 * max(lam[-1], 1e-300):
        raise DegenerateMotionError(
            "Daniilidis' system has a null space of dimension > 2: the motions do not determine "
            "X (parallel rotation axes or no rotation)"
        )
    basis = V[:, 1::-1].T                 # rows v7, v8 (OpenCV's v(:, 6) and v(:, 7))
    U, W = basis[:, :4], basis[:, 4:]
    (g11, g12), (_, g22) = (U @ U.T).tolist()            # u_i . u_j
    (a, h12), (h21, c) = (U @ W.T).tolist()              # u_i . w_j
    b = h12 + h21
    disc = b * b - 4.0 * a * c
    if not math.isfinite(disc):
        raise DegenerateMotionError(
            "Daniilidis' quadratic for the null-space combination is not finite; OpenCV "
            "returns NaN here"
        )
    shortfall = 0.0
    if disc < 0:
        shortfall = -disc / ((a + c) * (a + c))
        roots = [(-0.5 * b, a)]           # the double root s = l1 / l2 = -b / 2a
    else:
        h = -0.5 * (b + math.copysign(math.sqrt(disc), b))
        roots = [(h, a), (c, h)]          # (l1, l2), no division by a
    best, best_share = None, 0.0
    for l1, l2 in roots:
        size = l1 * l1 + l2 * l2
        rot = l1 * l1 * g11 + 2.0 * l1 * l2 * g12 + l2 * l2 * g22   # |l1 u1 + l2 u2|^2
        if size > 0.0 and rot > best_share * size:
            best, best_share = (l1, l2, rot), rot / size
    if best is None:
        raise DegenerateMotionError("Daniilidis' solution has a zero rotation quaternion")
    l1, l2, rot = best
    k = math.copysign(1.0 / math.sqrt(rot), l2 if l2 != 0.0 else l1)
    l = np.array([k * l1, k * l2])
    return l @ basis, shortfall


def _translation_two_sided(sums, R: np.ndarray) -> np.ndarray:
    """Least-squares ``t_X`` of ``(I - M_w) t_X = t_A - R_X t_B`` with a fitted mixture ``M_w``.

    ``M_w = (1 - w) R_A + w R_X R_B R_X^T``.  The translation equation (review eq. 12,
    eq. 31) holds with either estimate of the rotation of A, the gripper's ``R_A`` or the
    camera's ``R_X R_B R_X^T`` (eq. 21: ``a = q_X b conj(q_X)``), and so with any mixture.
    The noise of each estimate multiplies ``t_X`` and partly cancels the same sensor's noise
    in ``d = t_A - R_X t_B``: the camera's rotation noise reaches ``t_B`` with the
    camera-to-target distance as lever arm, and with the camera's coefficient that lever
    becomes the distance from the target to the origin of A's frame (the gripper eye-in-hand,
    the robot base eye-to-hand, where the camera is far away and that distance much shorter).
    Neither side is the better coefficient in general, so ``w`` in [0, 1] is fitted with
    ``t_X``: the pair minimising ``sum |(I - R_A) t - d + w E t|^2`` with
    ``E = R_A - R_X R_B R_X^T``, by alternating the two closed-form steps (for ``w``:
    ``w = -t^T (E^T (I - R_A) t - E^T d) / |E t|^2``).  On exact data ``E t = 0`` and every
    ``w`` gives the exact ``t_X``.

    Parameters
    ----------
    sums : list of ndarray
        The pair sums of :func:`_two_sided_sums`.
    R : ndarray (3, 3)
        The final rotation of X.

    Returns
    -------
    ndarray (3,)
        Normalised length unit.

    Raises
    ------
    DegenerateMotionError
        When the rotation axes do not span two directions (the translation along the common
        axis is free).
    """
    N00, N0E, NEE, b0, bE = _two_sided_blocks(sums, R)
    Q = 0.5 * (N0E + N0E.T)               # only t^T N0E t enters
    # N(w) = N00 + 2 w Q + w^2 NEE and b(w) = b0 + w bE: polynomials in w
    N_coefficients = np.stack([N00, 2.0 * Q, NEE]).reshape(3, 9)
    b_coefficients = np.stack([b0, bE])
    forms = np.stack([NEE, Q])            # t^T NEE t = sum |E t|^2 and t^T Q t
    size = np.trace(N00)

    w = 0.5
    N = np.dot([1.0, w, w * w], N_coefficients).reshape(3, 3)
    # A common rotation axis n makes every N singular alike (C0 n = 0, and E n = 0 up to
    # noise), so one test covers every w.
    if rank_deficient3(N):
        raise DegenerateMotionError(
            "the translation of X is undetermined: the rotation axes of the motions do not "
            "span two directions"
        )
    t = solve_spd3(N, np.dot([1.0, w], b_coefficients))
    for _ in range(_TWO_SIDED_ITERATIONS):
        disagreement, mixed = (forms @ t).dot(t).tolist()
        if not disagreement > _EXACT_DISAGREEMENT * size * float(t @ t):
            break  # exact rotations: every w gives this t
        w_next = min(max(-(mixed - float(bE @ t)) / disagreement, 0.0), 1.0)
        if abs(w_next - w) <= _TWO_SIDED_TOL:
            break
        w = w_next
        t = solve_spd3(np.dot([1.0, w, w * w], N_coefficients).reshape(3, 3),
                       np.dot([1.0, w], b_coefficients))
    return t


def _two_sided_sums(motions: PoseMotions) -> list:
    """The pair-sum specs of :func:`_two_sided_blocks`: review eq. 12's
    (:func:`~axxb_cv.solvers._common.translation_sums`), then ``sum R_B``,
    ``sum R_A (x) R_B``, ``sum R_B t_A^T`` and ``sum R_B t_B^T``."""
    rotA, rotB = motions.rot_A(), motions.rot_B()
    return translation_sums(motions) + [
        (rotB,), (rotA, rotB), (rotB, motions.trans_A()), (rotB, motions.trans_B())]


def _two_sided_blocks(sums, R: np.ndarray):
    """The normal blocks of :func:`_translation_two_sided`'s rows ``[C0, E]``.

    With ``C0 = I - R_A``, ``E = R_A - R R_B R^T``, ``d = t_A - R t_B`` and
    ``P = sum R_A^T R R_B R^T``: ``N00 = sum C0^T C0`` and ``b0 = sum C0^T d`` are review
    eq. 12's (:func:`~axxb_cv.solvers._common.translation_normal_equations`),
    ``N0E = sum C0^T E = sum R_A - R (sum R_B) R^T - m I + P``, ``NEE = sum E^T E =
    2 m I - P - P^T`` and ``bE = sum E^T d``.

    Parameters
    ----------
    sums : list of ndarray
        The pair sums of :func:`_two_sided_sums`.
    R : ndarray (3, 3)

    Returns
    -------
    N00, N0E, NEE : ndarray (3, 3)
    b0, bE : ndarray (3,)
    """
    N00, b0 = translation_normal_equations(sums, R)
    count, s_RA, _, _, m_RA_tA, m_RA_tB, s_RB, m_RA_RB, m_RB_tA, m_RB_tB = sums
    K = float(count[0])
    s_RA, s_RB = s_RA.reshape(3, 3), s_RB.reshape(3, 3)
    # m_RA_RB[(k, i), (l, m)] = sum R_A[k, i] R_B[l, m]: P[i, j] = sum R_A[k, i] R[k, l]
    # R_B[l, m] R[j, m], contracted over (k, l) with R first, then over m
    P = (m_RA_RB.reshape(3, 3, 3, 3).transpose(1, 3, 0, 2).reshape(9, 9).dot(R.reshape(9))
         .reshape(3, 3).dot(R.T))
    N0E = s_RA - R @ s_RB @ R.T - K * _I3 + P
    NEE = 2.0 * K * _I3 - P - P.T
    # bE = sum R_A^T t_A - sum R_A^T R t_B - R sum R_B^T R^T t_A + R sum R_B^T t_B, from
    # m_X_t[(a, b), c] = sum X[a, b] t[c] by traces over (a, c) and contractions with R
    def trace(m):
        return m.reshape(3, 3, 3).trace(axis1=0, axis2=2)

    def contract(m, M):
        return m.reshape(3, 3, 3).transpose(1, 0, 2).reshape(3, 9).dot(M.reshape(9))

    bE = (trace(m_RA_tA) - contract(m_RA_tB, R)
          - R.dot(contract(m_RB_tA, R.T)) + R.dot(trace(m_RB_tB)))
    return N00, N0E, NEE, b0, bE
