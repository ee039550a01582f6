"""Daniilidis (1999): dual quaternions, as OpenCV implements it with its 2024 fix.

K. Daniilidis, "Hand-eye calibration using dual quaternions", Int. J. Robotics Research
18(3), 1999.  Review section 3.4, eqs. 21-28.
"""
from __future__ import annotations

import math

import numpy as np

from .. import geometry as geo
from ..errors import DegenerateMotionError
from ..linalg3 import solve_spd3_floats
from ..motions import HAMILTON, PoseMotions, matrix_of_quaternion
from ..pairs import moments, pair_sums
from ._common import equilibration_ratio, rank_deficient3, sign_agreement, translation_rows

_VEC = [1, 2, 3, 5, 6, 7]  # vector parts of the real and dual quaternions
_I3 = np.eye(3)
# Largest shortfall -disc / (a + c)^2 = 1 - (mu / delta)^2 of the returned solve's quadratic
# that is clamped to its double root (see _null_space_solution): a noise shift delta of the
# constraint form up to 0.5 % past the one that merges the two roots, where the double root
# continues the real roots of data just short of the merge.  The answer moves like the square
# root of the discriminant there, so little more is admitted; further out no combination of
# the null vectors comes close to q . q' = 0, and the motions are reported as fitting no X.
_CLAMP_SHORTFALL = 0.01
# The same for the solves that only set the rows' weights: a weighting that is poor for the
# data tilts the null plane a little off the constraint (shortfalls of a few per cent, where
# the re-weighted solve has real roots and a sound answer), while a clearly negative
# discriminant (tens of per cent: tiny rotations drowned in noise) means the motions do not
# determine X, whatever a later weighting's roots say.
_WEIGHTING_SHORTFALL = 0.1
# _translation_two_sided: at most so many alternations of its two closed-form steps (each
# lowers the cost, and they settle well within that), the change of w at which they stop (t
# moves by about that fraction of the two sides' disagreement, far below the noise), and the
# relative size of sum |E t|^2 below which the two sides' rotations agree to rounding.
_TWO_SIDED_ITERATIONS = 30
_TWO_SIDED_TOL = 1e-6
_EXACT_DISAGREEMENT = 1e-24


def _system_basis() -> np.ndarray:
    """``T_k`` with ``T = sum_k d_k T_k`` for ``d = (a, a', b, b')`` (review eq. 26)."""
    basis = np.zeros((12, 6, 8))
    for k in range(12):
        d = np.zeros(12)
        d[k] = 1.0
        a, ap, b, bp = d[0:3], d[3:6], d[6:9], d[9:12]
        T = basis[k]
        T[0:3, 0] = a - b
        T[0:3, 1:4] = geo.hat(a + b)
        T[3:6, 0] = ap - bp
        T[3:6, 1:4] = geo.hat(ap + bp)
        T[3:6, 4] = a - b
        T[3:6, 5:8] = geo.hat(a + b)
    return basis


_BASIS = _system_basis()
# sum_kl D[k, l] T_k^T T_l over the unitless rows p < 3 is TT_rot = [[A, 0], [0, 0]] and
# over the rows p >= 3 that carry lengths, in a length unit `scale` (a', b' and q'_X divide
# by it, k = 1 / scale), TT_dual = G0 + k G1 + k^2 G2 = [[k^2 B, k C], [k C^T, A]]: with
# S_i = [[M_i, 0], [M'_i, M_i]] (eq. 26), A = sum M^T M, B = sum M'^T M', C = sum M'^T M.
# _BLOCK_MAP gives [A, B, C] (flattened 4x4 each) from D (flattened) in one product, and
# _GRAM_INDEX places them (and a zero, entry 48) in the rows [TT_rot, G0, G1, G2] of
# flattened 8x8 matrices, which each pass combines.
_M, _M_DUAL = _BASIS[:, :3, :4], _BASIS[:, 3:, :4]
_BLOCK_MAP = np.concatenate([np.einsum("kpr,lps->klrs", x, y).reshape(144, 16)
                             for x, y in ((_M, _M), (_M_DUAL, _M_DUAL), (_M_DUAL, _M))], axis=1)
_BLOCK_MAP.flags.writeable = False


def _gram_index() -> np.ndarray:
    index = np.full((4, 8, 8), 48)
    block = np.arange(16).reshape(4, 4)
    index[0, :4, :4] = block             # TT_rot: A
    index[1, 4:, 4:] = block             # G0: A
    index[2, :4, 4:] = 32 + block        # G1: C ...
    index[2, 4:, :4] = 32 + block.T      # ... and C^T
    index[3, :4, :4] = 16 + block        # G2: B
    return index.reshape(4, 64)


_GRAM_INDEX = _gram_index()
_SELECT = np.eye(8)[_VEC]


def _dual_vector_map() -> np.ndarray:
    """``K (32, 12)``: ``[vec q_A, vec q_A', vec q_B, vec q_B'] = f @ K`` for the features
    ``f = [[1, t_A] (x) q_A, [1, t_B] (x) q_B]`` (two flattened 4x4 outer products), where
    ``q' = (0, t) q / 2`` is the dual part of the unit dual quaternion of ``(q, t)``."""
    K = np.zeros((2, 4, 4, 2, 6))  # [side, (1, t) index, q index, side, component]
    for side in range(2):
        for k in range(3):
            K[side, 0, 1 + k, side, k] = 1.0
        # ((0, t) q)_k = sum_ab H[k, a, b] t_a q_b over a = 1..3: its vector components
        K[side, 1:, :, side, 3:] = 0.5 * HAMILTON[1:, 1:, :].transpose(1, 2, 0)
    return K.reshape(32, 12)


_DUAL_VECTORS = _dual_vector_map()
_DUAL_VECTORS.flags.writeable = False


def _translation_of(q, qd) -> np.ndarray:
    """``t = 2 vec(q' conj(q))`` of the dual quaternion ``(q, q')`` of a unit ``q``, in floats.

    ``q' conj(q) = (w' w + v'.v, w v' - w' v - v' x v)``; what
    ``geometry.quat_multiply(qd, quat_conjugate(q))`` gives, without its fixed cost.  ``q``,
    ``qd``: 4 numbers each (arrays or sequences).
    """
    w, x, y, z = q.tolist() if isinstance(q, np.ndarray) else q
    wd, xd, yd, zd = qd.tolist() if isinstance(qd, np.ndarray) else qd
    return np.array([2.0 * (w * xd - wd * x - (yd * z - zd * y)),
                     2.0 * (w * yd - wd * y - (zd * x - xd * z)),
                     2.0 * (w * zd - wd * z - (xd * y - yd * x))])


def solve_daniilidis(motions: PoseMotions, *, equilibrate: bool = True):
    """The dual quaternion of X from the 2-dimensional null space of ``T`` (review eqs. 25-28;
    Daniilidis' eqs. 31-35 for the quadratic that fixes the combination).

    ``T^T T = sum_k,l D[k, l] T_k^T T_l`` with ``D = sum d d^T``; the motion-motion blocks of
    ``D`` are sign-free sums, the gripper-camera block carries the sign that makes both real
    parts non-negative.  The two eigenvectors of the smallest eigenvalues of ``T^T T`` play the
    role of OpenCV's last two right singular vectors of ``T``.

    OpenCV's rotation rows are unitless and its dual rows carry the user's length unit, so
    its answer changes between metres and millimetres.  Here lengths are normalised, and with
    ``equilibrate`` (default) the length unit is then chosen so that both blocks of rows leave
    residuals of the same RMS (each block weighted by an estimate of its inverse noise, which
    no unit can change); on noise-free data every weighting gives the exact X.

    Parameters
    ----------
    motions : PoseMotions
    equilibrate : bool
        Re-weight the dual rows by the residual ratio of a first solve (up to three passes),
        then re-solve the translation with the final rotation from both motions' rotations
        (:func:`_translation_two_sided`).  ``False`` solves once in the normalised unit and
        returns the translation of that dual quaternion, as OpenCV does.

    Returns
    -------
    R : ndarray (3, 3)
    t : ndarray (3,)
        Normalised length unit.

    Raises
    ------
    DegenerateMotionError
        When ``T`` has more than two null directions (parallel rotation axes, no rotation),
        when the quadratic of the returned solve has clearly no real root (no combination of
        the null vectors is a dual quaternion: the motions fit no X), or when the translation
        is undetermined.

    Notes
    -----
    The quadratic ``a s^2 + b s + c = 0`` (``s = lambda1 / lambda2``) is the constraint
    ``q . q' = 0`` (eq. 24) on the null plane.  On exact data its discriminant is positive;
    noise shifts it, and it can fall below zero when the roots have merged.  Its double root
    ``s = -b / (2 a)`` is then taken (the discriminant clamped to 0):

    - in every solve but the returned one, while ``-disc / (a + c)^2 <= 0.1``: such a solve
      only sets the weights of the next, and a poor first weighting (small rotations, in the
      normalised unit) can tilt the null plane a little off the constraint where the
      equilibrated one does not; a clearly negative discriminant there (tiny rotations in
      noise) raises, since a later weighting's real roots then give an arbitrary X;
    - in the returned solve, while ``-disc / (a + c)^2 <= 0.01`` (a measure of the shortfall
      that does not depend on the basis of the null plane, see :func:`_null_space_solution`);
      beyond it :class:`DegenerateMotionError` is raised.  OpenCV returns NaN for every
      negative discriminant.
    """
    pairs = motions.pairs
    if pairs.explicit:
        # Per-pair dual quaternions at hand: with V = [alpha, s beta] (s = +-1, the sign that
        # makes both real parts non-negative) D = V^T V is one product.
        # The vector parts of both dual quaternions (q, (0, t) q / 2) of every motion are one
        # product of the outer products [1, t] (x) q with a constant.
        qAB = motions.explicit_quaternion_pairs()
        tA, tB = motions.explicit_translations()
        m = len(qAB)
        t1 = np.ones((m, 2, 4))
        t1[:, 0, 1:] = tA
        t1[:, 1, 1:] = tB
        V = (t1[:, :, :, None] * qAB.reshape(m, 2, 1, 4)).reshape(m, 32).dot(_DUAL_VECTORS)
        # beta times the sign that makes both real parts non-negative (sign_agreement)
        np.negative(V[:, 6:], out=V[:, 6:], where=(qAB[:, 0] * qAB[:, 4] < 0.0)[:, None])
        D = V.T.dot(V)
    else:
        alpha = motions.dualquat_A().map(_SELECT)
        beta = motions.dualquat_B().map(_SELECT)

        def sign_product(block):
            return sign_agreement(motions.w_A(block), motions.w_B(block))

        (D_aa, D_bb) = moments(pairs, None, [(alpha, alpha), (beta, beta)])
        D_ab = alpha.moment(beta, pairs, sign_product)
        D = np.empty((12, 12))
        D[:6, :6] = D_aa
        D[:6, 6:] = D_ab
        D[6:, :6] = D_ab.T
        D[6:, 6:] = D_bb
    # Rows 0-2 of each S_i (eq. 26) are unitless; rows 3-5 carry lengths through a', b'.
    # sum_kl D[k, l] T_k^T T_l over either block of rows is one product with a constant, and
    # TT_dual in the length unit `scale` is G0 + G1 / scale + G2 / scale^2: the rows
    # [TT_rot, G0, G1, G2] (flattened 8x8) are one product, each pass a combination of them.
    blocks = np.zeros(49)
    np.dot(D.reshape(144), _BLOCK_MAP, out=blocks[:48])
    gram_rows = blocks.take(_GRAM_INDEX)
    flat = blocks.tolist()
    A, B, C = flat[0:16], flat[16:32], flat[32:48]
    # the sizes the equilibration compares: the traces of TT_rot (tr A) and of
    # TT_dual = G0 + k G1 + k^2 G2 (tr A + k^2 tr B: G1 has a zero diagonal)
    trace_A, trace_B = A[0] + A[5] + A[10] + A[15], B[0] + B[5] + B[10] + B[15]
    scale = 1.0
    worst_weighting = 0.0
    passes = 3 if equilibrate else 1
    for step in range(passes):
        k = 1.0 / scale
        dq, shortfall = _null_space_solution(
            np.array([1.0, 1.0, k, k * k]).dot(gram_rows).reshape(8, 8))
        if not equilibrate:
            break
        worst_weighting = max(worst_weighting, shortfall)
        if step == passes - 1:
            break  # the returned solve: no further weighting
        # dq^T [TT_rot, G0, G1, G2] dq = [u^T A u, v^T A v, 2 u^T C v, u^T B u], dq = (u, v)
        u, v = dq[:4], dq[4:]
        rot_sq = _form4(A, u, u)
        dual_sq = _form4(A, v, v) + k * 2.0 * _form4(C, u, v) + (k * k) * _form4(B, u, u)
        ratio = equilibration_ratio(rot_sq, dual_sq, trace_A, trace_A + (k * k) * trace_B)
        if ratio is None:
            break
        scale *= ratio
    # The returned solve is judged strictly; an earlier one merely sets the rows' weights, and
    # a weighting that is poor for the data (small rotations in the normalised unit) can tilt
    # its null space a little off the constraint where a better one does not: it is judged
    # by the looser _WEIGHTING_SHORTFALL.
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
    q, qd = dq[:4], dq[4:]
    R = matrix_of_quaternion(q)
    if not equilibrate:
        return R, _translation_of(q, qd)
    # Re-weighted rows trade translation accuracy for rotation accuracy inside the joint
    # null vector, so t is re-solved with the final rotation (for exact data this is the
    # same t).
    return R, _translation_two_sided(motions, R)


def _translation_two_sided(motions: PoseMotions, R: np.ndarray) -> np.ndarray:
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
    ``E = R_A - R_X R_B R_X^T``, by alternating the two closed-form steps; ``w E t`` is the part
    of the residual that follows the two rotation estimates' disagreement.  On exact data
    ``E t = 0`` and every ``w`` gives the exact ``t_X``.  (Daniilidis' own dual rows, eq. 26
    with ``q_X`` held fixed, weigh the two sides about evenly.)

    Parameters
    ----------
    motions : PoseMotions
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
    blocks = (_two_sided_blocks_explicit if motions.pairs.explicit else _two_sided_blocks)(motions, R)
    # The alternation runs on 3x3 blocks: in Python floats, where numpy's fixed cost per call
    # would be most of the time.  Only symmetric parts enter (t^T N0E t = t^T Q t), as the
    # six entries (00, 11, 22, 01, 02, 12) of each.
    P, Q, S = blocks[0:6], blocks[6:12], blocks[12:18]
    b0, bE = blocks[18:21], blocks[21:24]
    scale = P[0] + P[1] + P[2]

    w = 0.5
    rows = _normal_rows(P, Q, S, w)
    # A common rotation axis n makes every N singular alike (C0 n = 0, and E n = 0 up to
    # noise), so one test covers every w.
    if rank_deficient3(rows):
        raise DegenerateMotionError(
            "the translation of X is undetermined: the rotation axes of the motions do not "
            "span two directions"
        )
    t = solve_spd3_floats(rows, _mixed(b0, bE, w))
    for _ in range(_TWO_SIDED_ITERATIONS):
        disagreement = _form6(S, t)  # sum |E t|^2
        if not disagreement > _EXACT_DISAGREEMENT * scale * (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]):
            break  # exact rotations: every w gives this t
        w_next = min(max(-(_form6(Q, t) - (bE[0] * t[0] + bE[1] * t[1] + bE[2] * t[2]))
                         / disagreement, 0.0), 1.0)
        if abs(w_next - w) <= _TWO_SIDED_TOL:
            break
        w = w_next
        t = solve_spd3_floats(_normal_rows(P, Q, S, w), _mixed(b0, bE, w))
    return np.array(t)


def _normal_rows(P, Q, S, w) -> list:
    """``N(w) = N00 + w (N0E + N0E^T) + w^2 NEE`` as nested lists, from the six entries of
    ``N00``, ``Q = (N0E + N0E^T) / 2`` and ``NEE``."""
    ww, w2 = w * w, w + w
    n3 = P[3] + w2 * Q[3] + ww * S[3]
    n4 = P[4] + w2 * Q[4] + ww * S[4]
    n5 = P[5] + w2 * Q[5] + ww * S[5]
    return [[P[0] + w2 * Q[0] + ww * S[0], n3, n4], [n3, P[1] + w2 * Q[1] + ww * S[1], n5],
            [n4, n5, P[2] + w2 * Q[2] + ww * S[2]]]


def _mixed(b0, bE, w) -> list:
    """The right-hand side ``b0 + w bE`` of :func:`_normal_rows`' equations."""
    return [b0[0] + w * bE[0], b0[1] + w * bE[1], b0[2] + w * bE[2]]


def _form6(M, t) -> float:
    """``t^T M t`` of a symmetric 3x3 ``M`` given by its six entries (00, 11, 22, 01, 02, 12)."""
    x, y, z = t
    return (M[0] * x * x + M[1] * y * y + M[2] * z * z
            + 2.0 * (M[3] * x * y + M[4] * x * z + M[5] * y * z))


def _blocks_selection() -> np.ndarray:
    """``(33, 24)``: the flattened ``[N00, N0E, NEE, b0, bE]`` to the entries (00, 11, 22, 01,
    02, 12) of ``N00``, of ``(N0E + N0E^T) / 2`` and of ``NEE``, then ``b0`` and ``bE``."""
    L = np.zeros((33, 24))
    entries = [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)]
    for k, (a, b) in enumerate(entries):
        L[3 * a + b, k] = 1.0
        L[9 + 3 * a + b, 6 + k] += 0.5
        L[9 + 3 * b + a, 6 + k] += 0.5
        L[18 + 3 * a + b, 12 + k] = 1.0
    L[27:33, 18:24] = np.eye(6)
    return L


_BLOCKS_SELECTION = _blocks_selection()


def _rotation_form(q) -> np.ndarray:
    """The rotation matrix of a quaternion as the homogeneous quadratic it is (no
    normalisation): ``(w^2 - |v|^2) I + 2 v v^T + 2 w [v]_x``, for building constants."""
    w, v = q[0], np.asarray(q[1:], dtype=float)
    return (w * w - v @ v) * _I3 + 2.0 * np.outer(v, v) + 2.0 * w * geo.hat(v)


def _two_sided_map() -> np.ndarray:
    """``K (124, 33)`` with ``P.ravel() @ K = [N00, N0E, NEE, b0, bE]`` (flattened) of
    :func:`_two_sided_blocks_explicit`, for ``P (31, 4)`` the sums of the rows
    ``[1, q_A (x) q_A, q_B' (x) q_B', r (x) r]`` (the distinct products) times ``[d, 1]``.

    With ``Q[k, l]`` the coefficients of ``R(q) = sum_kl q_k q_l Q[k, l]``, ``R_B' = R(q_B')``,
    ``R_A^T R_B' = R(r)``; the blocks are (sums over the motions)

    - ``N00 = sum (I - R_A)^T (I - R_A) = 4 sum (|v_A|^2 I - v_A v_A^T)``,
    - ``N0E = sum (I - R_A)^T E = sum R_A - R_B' - I + R_A^T R_B'``,
    - ``NEE = sum E^T E = 4 sum (|v_r|^2 I - v_r v_r^T)``,
    - ``b0 = sum (I - R_A^T) d``, ``bE = sum (R_A - R_B')^T d``.

    The two normal blocks are written without ``I - R``, which cancels for small rotations.
    """
    Q = np.zeros((4, 4, 3, 3))
    e = np.eye(4)
    for k in range(4):
        for l in range(4):
            # the symmetric coefficient: polarisation of the quadratic form
            Q[k, l] = 0.25 * (_rotation_form(e[k] + e[l]) - _rotation_form(e[k] - e[l]))
    # 4 (|v|^2 I - v v^T) as a form in q: only the vector components (1..3) enter
    V = np.zeros((4, 4, 3, 3))
    for k in range(3):
        V[1 + k, 1 + k] += 4.0 * _I3
    for a in range(3):
        for b in range(3):
            V[1 + a, 1 + b, a, b] -= 4.0
    K = np.zeros((49, 4, 33))
    A, B, Rr = slice(1, 17), slice(17, 33), slice(33, 49)
    QK = Q.reshape(16, 3, 3)
    VK = V.reshape(16, 3, 3)
    N00, N0E, NEE = np.s_[0:9], np.s_[9:18], np.s_[18:27]
    K[A, 3, N00] = VK.reshape(16, 9)
    K[A, 3, N0E] += QK.reshape(16, 9)
    K[B, 3, N0E] -= QK.reshape(16, 9)
    K[Rr, 3, N0E] += QK.reshape(16, 9)
    K[0, 3, N0E] -= _I3.ravel()
    K[Rr, 3, NEE] = VK.reshape(16, 9)
    # b0_b = sum d_b - sum_a R_A[a, b] d_a;  bE_b = sum_a (R_A - R_B')[a, b] d_a
    for b in range(3):
        K[0, b, 27 + b] += 1.0
        for a in range(3):
            K[A, a, 27 + b] -= QK[:, a, b]
            K[A, a, 30 + b] += QK[:, a, b]
            K[B, a, 30 + b] -= QK[:, a, b]
    # The products are symmetric in each quaternion's two factors: only the 10 with k <= l
    # per quaternion are formed (k < l carrying both coefficients), and the constant 1 as the
    # product of a column of ones with itself.
    K = K.reshape(49, 4, 33)
    rows = [K[0]]
    for block in range(3):
        for k in range(4):
            for l in range(k, 4):
                row = K[1 + 16 * block + 4 * k + l]
                rows.append(row if k == l else row + K[1 + 16 * block + 4 * l + k])
    return np.stack(rows).reshape(31 * 4, 33)


def _unique_products() -> tuple[np.ndarray, np.ndarray]:
    """Column pairs of ``[q_A, q_B', r, 1] (m, 13)`` whose products are the features of
    :func:`_two_sided_map`, in its row order."""
    first, second = [12], [12]
    for block in range(3):
        for k in range(4):
            for l in range(k, 4):
                first.append(4 * block + k)
                second.append(4 * block + l)
    return np.array(first), np.array(second)


# the products' sums straight to the 24 numbers _translation_two_sided reads
_TWO_SIDED = _two_sided_map() @ _BLOCKS_SELECTION
_TWO_SIDED.flags.writeable = False
_FIRST, _SECOND = _unique_products()
# conj(a) b = (a (x) b) @ _CONJ_PRODUCT, per row, for the (16,) outer product a (x) b
_CONJ_PRODUCT = (HAMILTON * np.array([1.0, -1.0, -1.0, -1.0])[None, :, None]
                 ).transpose(1, 2, 0).reshape(16, 4).copy()


def _two_sided_blocks_explicit(motions: PoseMotions, R: np.ndarray):
    """:func:`_two_sided_blocks` from a small pair set's motion quaternions: one product.

    With ``C0 = I - R_A``, ``E = R_A - R R_B R^T`` and ``d = t_A - R t_B``, every block is a
    sum of products of the motions' quaternions (:func:`_two_sided_map`): ``R R_B R^T`` is
    the rotation of ``q_B' = (w_B, R v_B)``, ``R_A^T R R_B R^T`` that of
    ``r = conj(q_A) q_B'``.  One product of their outer products with ``[d, 1]`` and one with a
    constant give the blocks, as :func:`_two_sided_blocks` returns them.  The terms are even
    in each quaternion, so the pose signs do not matter.
    """
    qAB = motions.explicit_quaternion_pairs()
    qA, qB = qAB[:, :4], qAB[:, 4:]
    tA, tB = motions.explicit_translations()
    m = len(qA)
    q = np.empty((m, 13))                    # [q_A, q_B', r, 1]
    q[:, :4] = qA
    q[:, 4] = qB[:, 0]
    np.matmul(qB[:, 1:], R.T, out=q[:, 5:8])
    np.matmul((qA[:, :, None] * q[:, None, 4:8]).reshape(m, 16), _CONJ_PRODUCT, out=q[:, 8:12])
    q[:, 12] = 1.0
    U = q.take(_FIRST, axis=1)
    U *= q.take(_SECOND, axis=1)
    return U.T.dot(translation_rows(tA, tB, R)).reshape(124).dot(_TWO_SIDED).tolist()


def _two_sided_blocks(motions: PoseMotions, R: np.ndarray):
    """The normal blocks ``sum C0^T C0``, ``sum C0^T E``, ``sum E^T E`` and right-hand sides
    ``sum C0^T d``, ``sum E^T d`` of :func:`_translation_two_sided`, from pair sums.

    Returns
    -------
    list of 24 floats
        The entries (00, 11, 22, 01, 02, 12) of ``N00 = sum C0^T C0``, of the symmetric part
        of ``N0E = sum C0^T E`` and of ``NEE = sum E^T E``, then ``b0 = sum C0^T d`` and
        ``bE = sum E^T d`` (:func:`_blocks_selection`).
    """
    pairs = motions.pairs
    rotA, rotB = motions.rot_A(), motions.rot_B()
    transA, transB = motions.trans_A(), motions.trans_B()
    (count, s_RA, s_RB, s_tA, s_tB, m_RA_RB, m_RA_tA, m_RA_tB, m_RB_tA,
     m_RB_tB) = pair_sums(pairs, None, [
        motions.ones(), rotA, rotB, transA, transB, (rotA, rotB), (rotA, transA),
        (rotA, transB), (rotB, transA), (rotB, transB)])
    K = float(count[0])
    s_RA, s_RB = s_RA.reshape(3, 3), s_RB.reshape(3, 3)
    m_RA_tA, m_RA_tB = m_RA_tA.reshape(3, 3, 3), m_RA_tB.reshape(3, 3, 3)
    m_RB_tA, m_RB_tB = m_RB_tA.reshape(3, 3, 3), m_RB_tB.reshape(3, 3, 3)
    # P = sum R_A^T R R_B R^T from sum R_A[k, i] R_B[l, m]
    P = np.einsum("kilm,kl,jm->ij", m_RA_RB.reshape(3, 3, 3, 3), R, R)
    # Normal blocks of C0 = I - R_A and E = R_A - R R_B R^T, and their right-hand sides with d.
    N00 = 2.0 * K * _I3 - s_RA - s_RA.T
    N0E = s_RA - R @ s_RB @ R.T - K * _I3 + P
    NEE = 2.0 * K * _I3 - P - P.T
    RtA = np.einsum("aba->b", m_RA_tA)            # sum R_A^T t_A
    RtRtB = np.einsum("abc,ac->b", m_RA_tB, R)    # sum R_A^T R t_B
    b0 = s_tA - R @ s_tB - RtA + RtRtB
    bE = RtA - RtRtB - R @ np.einsum("abc,ca->b", m_RB_tA, R) + R @ np.einsum("aba->b", m_RB_tB)
    flat = np.concatenate([N00.ravel(), N0E.ravel(), NEE.ravel(), b0, bE])
    return flat.dot(_BLOCKS_SELECTION).tolist()


def _null_space_solution(TT: np.ndarray) -> tuple[list, float]:
    """The unit dual quaternion in the span of the two smallest eigenvectors (eqs. 28, 34-35).

    Of the quadratic's two roots (X and the spurious ``(0, q_X)`` on exact data) the one whose
    rotation part has the larger share of the unit combination of the eigenvectors is taken:
    unlike OpenCV's comparison of ``|s u1 + u2|^2``, this does not depend on which basis of a
    (nearly) degenerate null plane the eigensolver returns, and it has no division by ``a``.

    Returns
    -------
    dq : list of 8 floats
        ``(q, q')`` with ``|q| = 1``.
    shortfall : float
        0 when the quadratic in ``s = lambda1 / lambda2`` has real roots; otherwise how
        clearly it has none, ``-disc / (a + c)^2`` in (0, 1], and ``dq`` is its double root
        ``s = -b / (2 a)`` (the discriminant clamped to 0).
    """
    lam, V = np.linalg.eigh(TT)
    lam = lam.tolist()
    if lam[2] <= 1e-10 * max(lam[-1], 1e-300):
        raise DegenerateMotionError(
            "Daniilidis' system has a null space of dimension > 2: the motions do not determine "
            "X (parallel rotation axes or no rotation)"
        )
    # v7 = [u1, v1], v8 = [u2, v2] (OpenCV's v(:, 6) and v(:, 7)); the quadratic's
    # coefficients are inner products of their halves, in Python floats.
    v8, v7 = V[:, :2].T.tolist()
    p0, p1, p2, p3, r0, r1, r2, r3 = v7  # u1, v1
    s0, s1, s2, s3, z0, z1, z2, z3 = v8  # u2, v2
    u1u1 = p0 * p0 + p1 * p1 + p2 * p2 + p3 * p3
    u1u2 = p0 * s0 + p1 * s1 + p2 * s2 + p3 * s3
    u2u2 = s0 * s0 + s1 * s1 + s2 * s2 + s3 * s3
    a = p0 * r0 + p1 * r1 + p2 * r2 + p3 * r3                 # u1 . v1
    c = s0 * z0 + s1 * z1 + s2 * z2 + s3 * z3                 # u2 . v2
    b = p0 * z0 + p1 * z1 + p2 * z2 + p3 * z3 + r0 * s0 + r1 * s1 + r2 * s2 + r3 * s3
    disc = b * b - 4 * a * c
    if not math.isfinite(disc):
        raise DegenerateMotionError(
            "Daniilidis' quadratic for the null-space combination is not finite; OpenCV "
            "returns NaN here"
        )
    shortfall = 0.0
    if disc < 0:
        # a s^2 + b s + c is q . q' on the null plane: the form [[a, b/2], [b/2, c]], whose
        # eigenvalues delta +- mu are +-mu on exact data (delta = 0: both roots real, the
        # true X and (0, q_X), which has no rotation part); noise moves their mean
        # delta.  disc < 0 once |delta| > mu: the roots have merged into the double root
        # -b / 2a and left the real line.  -disc / (a + c)^2 = 1 - (mu / delta)^2 measures how
        # far, independently of the basis (v7, v8) the eigensolver picked - unlike
        # b^2 + 4|ac|, which equals -disc whenever that basis diagonalises the form.
        shortfall = -disc / ((a + c) * (a + c))
        disc = 0.0
    # The roots as coefficient pairs (lambda1, lambda2) of (v7, v8), by the stable form of
    # the quadratic formula, which never divides by a: a = 0 (v7 alone satisfies
    # q . q' = 0) is the root lambda2 = 0, not a division by zero.
    if shortfall > 0.0:
        roots = [(-0.5 * b, a)]  # the double root s = -b / 2a
    else:
        h = -0.5 * (b + math.copysign(math.sqrt(disc), b))
        roots = [(h, a), (c, h)]
    # On exact data the roots are X and (0, q_X); of the two, the one whose rotation part has
    # the larger share of the (unit) combination, a rule that does not depend on the basis
    # (v7, v8) the eigensolver picked: the share of (0, q_X) is 0 in any basis.  (OpenCV
    # compares |s u1 + u2|^2, which picks the same root unless both are noise.)
    best, best_share = None, 0.0
    for l1, l2 in roots:
        size = l1 * l1 + l2 * l2
        rot = l1 * l1 * u1u1 + 2.0 * l1 * l2 * u1u2 + l2 * l2 * u2u2
        if size > 0.0 and rot > best_share * size:
            best, best_share = (l1, l2, rot), rot / size
    if best is None:
        raise DegenerateMotionError("Daniilidis' solution has a zero rotation quaternion")
    l1, l2, rot = best
    # |q| = 1, with lambda2 >= 0 (OpenCV's sign; the pair (q, q') has either)
    k = math.copysign(1.0 / math.sqrt(rot), l2 if l2 != 0.0 else l1)
    lambda1, lambda2 = k * l1, k * l2
    return [lambda1 * x + lambda2 * y for x, y in zip(v7, v8)], shortfall



def _form4(M, x, y) -> float:
    """``x^T M y`` for a 4x4 ``M`` given flattened (16 floats) and 4-vectors ``x``, ``y``."""
    y0, y1, y2, y3 = y
    return (x[0] * (M[0] * y0 + M[1] * y1 + M[2] * y2 + M[3] * y3)
            + x[1] * (M[4] * y0 + M[5] * y1 + M[6] * y2 + M[7] * y3)
            + x[2] * (M[8] * y0 + M[9] * y1 + M[10] * y2 + M[11] * y3)
            + x[3] * (M[12] * y0 + M[13] * y1 + M[14] * y2 + M[15] * y3))
