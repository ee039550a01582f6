"""Per-motion residuals of ``A X = X B`` without materialising the motions.

Both residuals of a motion ``(i, j)`` (``A = inv(G_j) G_i``, ``B = C_j inv(C_i)``) are
functions of two per-pose quantities, the loops ``Y_p = G_p X C_p`` (the other fixed transform
as each pose sees it):

- rotation: the angle between ``R_A R_X`` and ``R_X R_B`` is that of ``R_X^T R_A^T R_X R_B``,
  conjugate (by ``R_Ci``) to ``R_Yi^T R_Yj``; with unit quaternions ``y_p`` of ``R_Yp`` it is
  ``2 atan2(|vec(conj(y_i) y_j)|, |y_i . y_j|)``, whose four components are bilinear in
  ``(y_i, y_j)``;
- translation: ``R_A t_X + t_A - R_X t_B - t_X = R_Gj^T e_ij`` with
  ``e_ij = a_i - t_Yj + R_Yj u_i``, ``a_p = R_Gp t_X + t_Gp`` (where X's origin is in the base
  frame), ``t_Yp = a_p + R_Yp u_p`` and ``u_p = R_Cp^T t_Cp``: its norm is ``|e_ij|``.

For all pairs ``i < j`` the components are evaluated a block of rows ``i`` at a time against
every ``j`` with one matrix product each (BLAS), instead of forming ``A``, ``B`` and their 3x3
products per motion; explicit pair lists gather the per-pose quantities.  Memory stays bounded
by the block size whatever the number of motions (except the returned arrays themselves).
"""
from __future__ import annotations

import numpy as np

from . import geometry as geo
from ._motions import HAMILTON, PoseMotions

__all__ = ["motion_residuals", "residual_blocks", "dense_row_blocks", "ResidualSummary"]

# Pair entries per block: 128 kB per float64 temporary, so that a block's dozen temporaries
# stay in the cache (measured at 1,000 poses: 30 ms for 2^14 or 2^15 entries, 60 ms for 2^18),
# and the block's widest product, (4 b, 4) @ (4, k), stays below OpenBLAS's threading
# threshold (M N K < 2^18), whose threads stall when another process holds a core.
_BLOCK_ENTRIES = 1 << 14

# conj(p) q = sum_ab _CONJ_LEFT[k, a, b] p_a q_b (scalar-first Hamilton product).
_CONJ_LEFT = HAMILTON * np.array([1.0, -1.0, -1.0, -1.0])[None, :, None]


def _quaternion_angle(w: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotation angle ``2 atan2(v, w)`` (rad) of quaternions with ``|w| = w``, ``|vec| = v``.

    As ``2 arcsin`` of the smaller part over the norm (``pi - 2 arcsin`` of the larger when
    ``v > w``), accurate to rounding like ``atan2`` (the argument never exceeds ``1 / sqrt 2``,
    where ``arcsin`` is well conditioned) and cheaper than numpy's ``arctan2``.
    """
    norm = np.sqrt(w * w + v * v)
    small = v <= w
    half = np.arcsin(np.where(small, v, w) / np.where(norm > 0, norm, 1.0))
    return 2.0 * np.where(small, half, 0.5 * np.pi - half)


class _Loops:
    """The per-pose quantities of the residuals (module notes), normalised length unit."""

    def __init__(self, motions: PoseMotions, RX: np.ndarray, tX: np.ndarray):
        RY = motions.RG @ RX @ motions.RC                        # (n, 3, 3)
        self.y = geo.quat_from_matrix(RY)                          # (n, 4), signs irrelevant
        # yT[i, k] = y_i @ _CONJ_LEFT[k]: then yT[i, k] . y_j is component k of conj(y_i) y_j.
        self.yT = np.einsum("ia,kab->ikb", self.y, _CONJ_LEFT)     # (n, 4, 4)
        self.u = motions.u                                         # (n, 3)
        self.a = motions.tG + motions.RG @ tX                      # (n, 3)
        self.tY = self.a + np.einsum("nab,nb->na", RY, self.u)     # (n, 3)
        self.RY = RY

    def dense_block(self, i0: int, i1: int, j0: int):
        """Angles (rad) and translation residuals of rows ``i0..i1-1`` against ``j >= j0``.

        Returns two arrays of shape ``(i1 - i0, n - j0)``.
        """
        b = i1 - i0
        yT = self.yT[i0:i1].reshape(4 * b, 4)
        q = (yT @ self.y[j0:].T).reshape(b, 4, -1)                 # conj(y_i) y_j, per pair
        vec = np.sqrt(np.einsum("bck,bck->bk", q[:, 1:], q[:, 1:]))
        angle = _quaternion_angle(np.abs(q[:, 0]), vec)
        k = self.RY.shape[0] - j0
        # (u_i @ R_Yj^T)_c for every pair: one product with the (3, 3 k) stack of R_Yj rows.
        ru = (self.u[i0:i1] @ self.RY[j0:].transpose(2, 1, 0).reshape(3, 3 * k)).reshape(b, 3, k)
        ru += self.a[i0:i1, :, None]
        ru -= self.tY[j0:].T[None]
        trans = np.sqrt(np.einsum("bck,bck->bk", ru, ru))
        return angle, trans

    def pairs(self, i: np.ndarray, j: np.ndarray):
        """Angles (rad) and translation residuals of the pairs ``(i[k], j[k])``, shape (m,)."""
        q = np.einsum("mkb,mb->mk", self.yT[i], self.y[j])
        angle = _quaternion_angle(np.abs(q[:, 0]), np.linalg.norm(q[:, 1:], axis=1))
        e = self.a[i] - self.tY[j] + np.einsum("mcb,mb->mc", self.RY[j], self.u[i])
        return angle, np.linalg.norm(e, axis=1)


def residual_blocks(motions: PoseMotions, X: np.ndarray, pairs=None):
    """Residuals of the motions block by block, in pair order.

    Parameters
    ----------
    motions : PoseMotions
    X : ndarray, shape (4, 4)
        Translation in the *normalised* length unit of ``motions``.
    pairs : ndarray of int, shape (m, 2), optional
        Explicit ``(i, j)`` rows to evaluate instead of ``motions.pairs``.

    Yields
    ------
    angle : ndarray, shape (k,)
        Rotation residual (rad) of each motion of the block: the angle between ``R_A R_X`` and
        ``R_X R_B``, which is also ``|log(R_X^T R_A^T R_X R_B)|``.
    translation : ndarray, shape (k,)
        ``|R_A t_X + t_A - R_X t_B - t_X|``, normalised length unit.
    """
    loops = _Loops(motions, np.asarray(X[:3, :3], dtype=float), np.asarray(X[:3, 3], dtype=float))
    if pairs is not None or not motions.pairs.dense:
        if pairs is None:
            i, j = motions.pairs.i, motions.pairs.j
        else:
            pairs = np.asarray(pairs, dtype=np.intp).reshape(-1, 2)
            i, j = pairs[:, 0], pairs[:, 1]
        step = _BLOCK_ENTRIES // 2        # pairs per chunk (16 gathered floats each)
        for s in range(0, len(i), step):
            yield loops.pairs(i[s:s + step], j[s:s + step])
        return
    for i0, i1, keep in dense_row_blocks(motions.n_poses):
        angle, trans = loops.dense_block(i0, i1, i0 + 1)
        yield angle[keep], trans[keep]


def dense_row_blocks(n: int, entries: int = _BLOCK_ENTRIES):
    """Row blocks of the pairs ``i < j`` of ``n`` poses, for per-pair values computed by BLAS.

    Block ``(i0, i1, keep)`` covers the rows ``i = i0 .. i1 - 1`` against the columns
    ``j = i0 + 1 .. n - 1`` (at most about ``entries`` values); ``keep (i1 - i0, n - 1 - i0)``
    marks ``j > i``.  ``values[keep]`` of consecutive blocks concatenate to cv2's pair order
    (``i`` ascending, then ``j``).

    Yields
    ------
    i0, i1 : int
    keep : ndarray of bool
    """
    i0 = 0
    while i0 < n - 1:
        width = n - 1 - i0
        rows = max(1, min(width, entries // width))
        # Column c is pose i0 + 1 + c: row r keeps c >= r.
        yield i0, i0 + rows, ~np.tri(rows, width, -1, dtype=bool)
        i0 += rows


def motion_residuals(motions: PoseMotions, X: np.ndarray):
    """Rotation (degrees) and translation (input unit) residuals of every motion.

    Parameters
    ----------
    motions : PoseMotions
    X : ndarray, shape (4, 4)
        In the input's length unit.

    Returns
    -------
    rotation_deg : ndarray, shape (n_motions,)
        Angle between ``R_A R_X`` and ``R_X R_B``.
    translation : ndarray, shape (n_motions,)
        ``|R_A t_X + t_A - R_X t_B - t_X|``.
    """
    Xn = np.array(X, dtype=float, copy=True)
    Xn[:3, 3] /= motions.length_scale
    # Filled block by block (no list of blocks to concatenate: one pass over the output).
    rot = np.empty(motions.n_motions)
    trans = np.empty(motions.n_motions)
    s = 0
    for angle, t in residual_blocks(motions, Xn):
        e = s + len(angle)
        np.degrees(angle, out=rot[s:e])
        np.multiply(t, motions.length_scale, out=trans[s:e])
        s = e
    return rot, trans


class ResidualSummary:
    """The RMS properties of a result with ``rotation_residuals_deg`` and
    ``translation_residuals`` (per motion or per station): shared by the result classes."""

    @property
    def rms_rotation_deg(self) -> float:
        """RMS of ``rotation_residuals_deg`` (degrees)."""
        r = self.rotation_residuals_deg
        return float(np.sqrt(np.mean(r * r)))

    @property
    def rms_translation(self) -> float:
        """RMS of ``translation_residuals`` (input length unit)."""
        r = self.translation_residuals
        return float(np.sqrt(np.mean(r * r)))
