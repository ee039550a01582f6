"""Relative motions ``A_ij X = X B_ij`` of a hand-eye recording, as per-pose features.

Conventions (the README's): ``G_i`` = gripper2base, ``C_i`` = target2cam,
``A_ij = inv(G_j) G_i`` (gripper motion), ``B_ij = C_j inv(C_i)`` (camera motion), and
``X`` = cam2gripper.  :class:`PoseMotions` never forms the ``n (n - 1) / 2`` motions of an
all-pairs recording: it exposes each motion quantity as a :class:`~axxb_cv._pairs.Bilinear`
form in per-pose features, which :mod:`axxb_cv._pairs` sums over pairs in O(n) or in BLAS
blocks.

Before anything else the poses are *normalised*: positions are centred (left-multiplying
every ``G_i`` by one translation and right-multiplying every ``C_i`` by another leaves every
motion unchanged) and all lengths are divided by one scale ``length_scale``.  Results are
therefore identical, up to rounding, whether the user measured in metres or millimetres.
"""
from __future__ import annotations

import math

import numpy as np

from . import geometry as geo
from .errors import DegenerateMotionError, InvalidInputError
from ._linalg3 import eigenvalue_ratio_bounds
from ._pairs import Bilinear, DeferredBilinear, PairSet

__all__ = ["PoseMotions", "HAMILTON", "check_rotation_scatter", "translation_rms"]


def _read_only(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


def _same(x):
    """The identity map (a product's factor taken as it is)."""
    return x


def _product_tensor(multiply, left, right, size: int) -> np.ndarray:
    """The coefficients of a bilinear product of geometry's, as a read-only tensor.

    ``E[k, a, b]`` with ``multiply(left(p), right(q))_k = sum_ab E[k, a, b] p_a q_b``, where
    ``left`` and ``right`` are linear maps (a conjugation, or :func:`_same`): the product of
    the basis vectors.
    """
    e = np.eye(size)
    return _read_only(multiply(left(e)[:, None, :], right(e)[None, :, :]).transpose(2, 0, 1).copy())


# H[k, a, b]: (p q)_k = sum_ab H[k, a, b] p_a q_b for scalar-first quaternions: geometry's
# Hamilton product of the basis quaternions.
HAMILTON = _product_tensor(geo.quat_multiply, _same, _same, 4)
_I3 = np.eye(3)

# The coefficient tensors of the bilinear quantities are constants; built once here (each
# einsum costs as much as a small pair sum) and shared read-only by every PoseMotions.
_E_ROT_A = _read_only(np.einsum("ac,bd,me->abmced", _I3, _I3, _I3).reshape(9, 9, 9))
_E_ROT_B = _read_only(np.einsum("ac,bd,me->abcmde", _I3, _I3, _I3).reshape(9, 9, 9))
_E_TRANS_A = np.zeros((3, 12, 4))
_E_TRANS_A[:, :9, :3] = np.einsum("ac,me->amce", _I3, _I3).reshape(3, 9, 3)
_E_TRANS_A[:, 9:, 3] = -_I3
_read_only(_E_TRANS_A)
_E_TRANS_B = np.zeros((3, 12, 4))
_E_TRANS_B[:, :3, 0] = _I3
_E_TRANS_B[:, 3:, 1:] = -np.einsum("ac,me->acme", _I3, _I3).reshape(3, 9, 3)
_read_only(_E_TRANS_B)
# conj(q_Gj) q_Gi and q_Cj conj(q_Ci), and the dual-quaternion conj(d_Gj) d_Gi and d_Cj conj(d_Ci)
_E_QUAT_A = _product_tensor(geo.quat_multiply, geo.quat_conjugate, _same, 4)
_E_QUAT_B = _product_tensor(geo.quat_multiply, _same, geo.quat_conjugate, 4)
_E_DUAL_A = _product_tensor(geo.dualquat_multiply, geo.dualquat_conjugate, _same, 8)
_E_DUAL_B = _product_tensor(geo.dualquat_multiply, _same, geo.dualquat_conjugate, 8)
_E_ONES = _read_only(np.ones((1, 1, 1)))
# [t_G; u] (2, n, 3) to [t_G; -u]
_SIDE_SIGNS = _read_only(np.array([1.0, -1.0]).reshape(2, 1, 1))

def translation_rms(*translations: np.ndarray) -> float:
    """The length unit of a set of motions: the RMS of ``|t|`` over the rows of all arrays.

    For two equally long sets of corresponding motions this is the RMS over motions of
    ``(|t_A|^2 + |t_B|^2) / 2``, the unit :class:`PoseMotions` uses.  Squares are taken of
    lengths divided by the largest coordinate, so they cannot overflow.

    Parameters
    ----------
    *translations : ndarray, shape (m, 3)
        Translations, any length unit.

    Returns
    -------
    float
        In the input's unit; 1.0 when every translation is zero (a unit is still needed).
    """
    t = np.concatenate(translations)
    big = max(float(np.abs(t).max(initial=0.0)), 1e-300)
    rms = big * float(np.sqrt(np.mean(np.sum((t / big) ** 2, axis=1))))
    return rms if rms > 0 and np.isfinite(rms) else 1.0


class PoseMotions:
    """The motions of a recording over a set of pose pairs, normalised for units.

    Parameters
    ----------
    T_gripper2base : ndarray, shape (n, 4, 4)
        ``G_i``; validated proper rigid transforms.
    T_target2cam : ndarray, shape (n, 4, 4)
        ``C_i``.
    pairs : ndarray of int, shape (m, 2), optional
        ``(i, j)`` rows; ``None`` means all ``i < j`` (cv2's choice).

    Attributes
    ----------
    length_scale : float
        The unit the normalised translations are expressed in (same unit as the input): the
        RMS translation of the motions, so that the same motions give the same scale however
        they are presented (all pairs, a pair list, or explicit motions).
    pairs : PairSet
    RG, tG, RC, tC : ndarrays
        Normalised rotations (n, 3, 3) and translations (n, 3) of ``G_i`` and ``C_i``.
    qG, qC : ndarray, shape (n, 4)
        Unit quaternions (w, x, y, z) of ``R_Gi`` and ``R_Ci`` (signs arbitrary per pose).
    """

    def __init__(self, T_gripper2base: np.ndarray, T_target2cam: np.ndarray, pairs=None):
        G = np.asarray(T_gripper2base, dtype=float)
        C = np.asarray(T_target2cam, dtype=float)
        # Both sides' rotations in one array: one quaternion pass for the 2n rotations, and
        # RG, RC are its contiguous halves.
        self._setup(np.concatenate([G[:, :3, :3], C[:, :3, :3]]), G[:, :3, 3], C[:, :3, 3], pairs)

    @classmethod
    def from_parts(cls, R_gripper2base: np.ndarray, t_gripper2base: np.ndarray,
                   R_target2cam: np.ndarray, t_target2cam: np.ndarray,
                   pairs=None) -> "PoseMotions":
        """The motions of poses given as rotations ``(n, 3, 3)`` and translations ``(n, 3)``.

        What ``PoseMotions(make_transform(R_G, t_G), make_transform(R_C, t_C), pairs)`` gives,
        without forming the 4x4 poses (validated inputs, as for the constructor).
        """
        self = cls.__new__(cls)
        self._setup(np.concatenate([R_gripper2base, R_target2cam]).astype(float, copy=False),
                    t_gripper2base, t_target2cam, pairs)
        return self

    def _setup(self, R: np.ndarray, t_G: np.ndarray, t_C: np.ndarray, pairs,
               q: np.ndarray | None = None) -> None:
        """Everything from both sides' rotations ``R (2n, 3, 3)`` (a fresh array, kept) and
        the translations ``t_G, t_C (n, 3)``; ``q (2n, 4)`` are R's quaternions when known
        (a derived set of motions, :meth:`with_pairs` and the others, reuses them)."""
        n = len(t_G)
        self.n_poses = n
        self._R = R
        # The translations as given (input unit, not centred): the 4x4 poses and the
        # derived motion sets are built from them.
        self._t_input = (t_G, t_C)
        #: True when built by :meth:`from_motions` (no absolute poses behind it).
        self.from_relative = False
        self.pairs = PairSet(n, pairs)
        RG, RC = R[:n], R[n:]
        # [t_G, u] per pose, u = R_C^T t_C (minus the camera position): motions only see
        # differences of t_G and of u, so both are centred at once.  One (2, n, 3) array,
        # whose halves are the contiguous t_G and u.
        tu = np.empty((2, n, 3))
        tu[0] = t_G
        np.matmul(t_C[:, None, :], RC, out=tu[1][:, None, :])
        # A spread at the rounding level of the coordinates (all positions equal: rotations
        # about fixed points) carries no length information; then the coordinates' own size
        # (or 1) is the unit, so nothing is divided by a subnormal number.
        size = float(np.abs(tu).max(initial=0.0))
        mean = tu.sum(axis=1) * (1.0 / n) if n else np.zeros((2, 3))
        tu -= mean[:, None, :]
        spread = self._motion_translation_rms(tu, size)
        if math.isfinite(spread) and spread > 1e-12 * size and spread > 0:
            self.length_scale = float(spread)
        else:
            self.length_scale = size if 0 < size < np.inf else 1.0
        # The centring offsets, kept for estimators of absolute poses (whose noise model lives
        # in the input's own frames); normalised units.
        offsets = mean / self.length_scale
        self._tG_offset = offsets[0]
        self._u_offset = offsets[1]
        tu /= self.length_scale
        self.RG = RG
        self.RC = RC
        self._tu = tu
        self.tG = tu[0]
        self.u = tu[1]
        q = geo.quat_from_matrix(R) if q is None else q
        self._q = q
        self.qG = q[:n]
        self.qC = q[n:]

    # ------------------------------------------------------------ derived motion sets
    # One call turns the poses into motions once; a selection, a unit conversion or a turned
    # camera frame derives its motions from that object, reusing its rotations and
    # quaternions (only the O(n) normalisation is redone).

    def _derived(self, R, q, t_G, t_C, pairs) -> "PoseMotions":
        new = type(self).__new__(type(self))
        new._setup(R, t_G, t_C, pairs, q=q)
        new.from_relative = self.from_relative
        return new

    def _pair_rows(self):
        return None if self.pairs.dense else self.pairs.index_pairs()

    @property
    def T_gripper2base(self) -> np.ndarray:
        """The robot poses ``(n, 4, 4)`` as this object was given them (input unit)."""
        G = self.__dict__.get("_G")
        if G is None:
            G = self.__dict__["_G"] = geo.make_transform(self.RG, self._t_input[0])
        return G

    @property
    def T_target2cam(self) -> np.ndarray:
        """The camera poses ``(n, 4, 4)`` as this object was given them (input unit)."""
        C = self.__dict__.get("_C")
        if C is None:
            C = self.__dict__["_C"] = geo.make_transform(self.RC, self._t_input[1])
        return C

    @property
    def t_input(self) -> tuple[np.ndarray, np.ndarray]:
        """The robot's and the camera's translations ``(n, 3)`` as given (input unit)."""
        return self._t_input

    def with_pairs(self, pairs) -> "PoseMotions":
        """The same poses over other pairs (rows ``(i, j)``, or None for all ``i < j``)."""
        return self._derived(self._R, self._q, *self._t_input, pairs)

    def of_poses(self, used: np.ndarray, pairs) -> "PoseMotions":
        """The poses ``used`` (indices, increasing) alone, over ``pairs`` indexing them."""
        used = np.asarray(used, dtype=np.intp)
        both = np.concatenate([used, used + self.n_poses])
        return self._derived(self._R[both], self._q[both], self._t_input[0][used],
                             self._t_input[1][used], pairs)

    def with_camera_scaled(self, factor: float) -> "PoseMotions":
        """The camera's translations divided by ``factor`` (a length scale of the camera)."""
        return self._derived(self._R, self._q, self._t_input[0],
                             self._t_input[1] / float(factor), self._pair_rows())

    def with_camera_turned(self, R_turn: np.ndarray) -> "PoseMotions":
        """The camera poses ``Q^T C_i`` for the rotation ``Q = R_turn^T``: the motions
        ``Q^T B Q``, whose X is ``X Q`` (see :func:`axxb_cv._consistency.solve_in_turned_frame`)."""
        n = self.n_poses
        Qt = np.asarray(R_turn, dtype=float)          # Q^T
        R = self._R.copy()
        R[n:] = Qt @ self.RC
        q = self._q.copy()
        q[n:] = geo.quat_from_matrix(R[n:])
        return self._derived(R, q, self._t_input[0], self._t_input[1] @ Qt.T, self._pair_rows())

    @property
    def tC(self) -> np.ndarray:
        """Normalised, centred camera translations ``t_C = R_C u`` (n, 3), computed once."""
        tC = self.__dict__.get("_tC")
        if tC is None:
            tC = self.__dict__["_tC"] = np.einsum("ncm,nm->nc", self.RC, self.u)
        return tC

    def _motion_translation_rms(self, tu: np.ndarray, size: float) -> float:
        """RMS over motions of ``(|t_A|^2 + |t_B|^2) / 2``: a property of the motions alone.

        ``tu`` holds the centred ``t_G`` and ``u`` (2, n, 3): ``|t_A,ij| = |t_Gi - t_Gj|`` and
        ``|t_B,ij| = |u_j - u_i|``; over all pairs the sum of squared differences is ``n``
        times the scatter about the (zero) mean.  ``size`` bounds the uncentred coordinates.
        """
        pairs = self.pairs
        if pairs.dense and size < 1e100:
            # |tu| <= 2 size: no square can overflow (validated translations are <= 1e12)
            total = self.n_poses * float(np.vdot(tu, tu))
            return math.sqrt(total / (2.0 * max(pairs.n_pairs, 1)))
        # Scale first so that the squares cannot overflow for large coordinates.
        big = max(float(np.abs(tu).max(initial=0.0)), 1e-300)
        if pairs.dense:
            a = (tu / big).ravel()
            total = self.n_poses * float(a @ a)
        else:
            d = ((tu[:, pairs.i] - tu[:, pairs.j]) / big).ravel()
            total = float(d @ d)
        return big * float(np.sqrt(total / (2.0 * max(pairs.n_pairs, 1))))

    @classmethod
    def from_motions(cls, A: np.ndarray, B: np.ndarray) -> "PoseMotions":
        """Wrap explicit motions ``A_k X = X B_k`` as pairs ``(k, 0)`` of a virtual recording.

        With ``G_0 = C_0 = I``, ``G_k = A_k`` and ``C_k = inv(B_k)`` the pair ``(k, 0)`` has
        exactly the motions ``(A_k, B_k)``, so explicit motions share every solver kernel.
        """
        m = len(A)
        eye = np.eye(4)[None]
        G = np.concatenate([eye, A], axis=0)
        C = np.concatenate([eye, geo.se3_inverse(B)], axis=0)
        pairs = np.stack([np.arange(1, m + 1), np.zeros(m, dtype=int)], axis=1)
        motions = cls(G, C, pairs)
        motions.from_relative = True
        return motions

    def materialise(self, limit: int | None = None):
        """The motions as explicit arrays, in normalised length units.

        Returns
        -------
        A, B : ndarray, shape (m, 4, 4)
            ``A_k = inv(G_j) G_i``, ``B_k = C_j inv(C_i)`` for the pairs ``(i, j)`` in order.

        Raises
        ------
        InvalidInputError
            When there are more than ``limit`` motions.
        """
        if limit is not None and self.n_motions > limit:
            raise InvalidInputError(
                f"this method forms every motion explicitly and {self.n_motions} motions are more "
                f"than its limit of {limit}; use pairs='consecutive' (or a pair list), or one of "
                "OpenCV's five methods, which never form the motions"
            )
        ij = self.pairs.index_pairs()
        i, j = ij[:, 0], ij[:, 1]
        # One side at a time, so that only one side's blocks are held beside the results.
        A = geo.make_transform(*self.pair_motion_A(i, j))
        B = geo.make_transform(*self.pair_motion_B(i, j))
        return A, B

    def pair_motion_A(self, i, j):
        """Rotations ``(m, 3, 3)`` and translations ``(m, 3)`` of ``A = inv(G_j) G_i``.

        Parameters
        ----------
        i, j : ndarray of int, shape (m,)
            Pose indices of the pairs.

        Returns
        -------
        R_A, t_A : ndarray
            ``R_Gj^T R_Gi`` and ``R_Gj^T (t_Gi - t_Gj)``, normalised length units.
        """
        R = np.einsum("nma,nmb->nab", self.RG[j], self.RG[i])
        t = np.einsum("nma,nm->na", self.RG[j], self.tG[i] - self.tG[j])
        return R, t

    def pair_motion_B(self, i, j):
        """Rotations ``(m, 3, 3)`` and translations ``(m, 3)`` of ``B = C_j inv(C_i)``.

        Parameters
        ----------
        i, j : ndarray of int, shape (m,)
            Pose indices of the pairs.

        Returns
        -------
        R_B, t_B : ndarray
            ``R_Cj R_Ci^T`` and ``R_Cj (u_j - u_i)`` with ``u = R_C^T t_C``, normalised
            length units.
        """
        R = np.einsum("nam,nbm->nab", self.RC[j], self.RC[i])
        t = np.einsum("nam,nm->na", self.RC[j], self.u[j] - self.u[i])
        return R, t

    def poses(self, centred: bool = True):
        """The normalised absolute poses ``G (n, 4, 4)`` and ``C (n, 4, 4)``.

        Lengths are in units of ``length_scale``.  With ``centred`` (default) the positions are
        also centred: ``G'_i = T G_i`` and ``C'_i = C_i T'`` for fixed translations ``T, T'``,
        which leaves every motion, and X, unchanged.  ``centred=False`` gives the input's own
        frames (only scaled), where a camera's translation noise is what the user measured:
        what an estimator of absolute poses needs.
        """
        if centred:
            return geo.make_transform(self.RG, self.tG), geo.make_transform(self.RC, self.tC)
        tC = np.einsum("ncm,nm->nc", self.RC, self.u + self._u_offset)
        return geo.make_transform(self.RG, self.tG + self._tG_offset), geo.make_transform(self.RC, tC)

    @property
    def n_motions(self) -> int:
        return self.pairs.n_pairs

    # ------------------------------------------------------------ bilinear quantities
    # Each quantity is built once per PoseMotions (a solver and its translation step ask for
    # the same ones) and shared: Bilinear is immutable.  Over an explicit pair set (few poses,
    # :data:`axxb_cv._pairs.EXPLICIT_MAX_PAIRS`) it also carries its per-pair values, so that
    # every sum over the motions is one matrix product on values computed once.
    def _quantity(self, name: str) -> Bilinear:
        cache = self.__dict__.setdefault("_quantities", {})
        q = cache.get(name)
        if q is None:
            build = getattr(self, "_features_" + name)
            if self.pairs.explicit:
                q = DeferredBilinear(build, self.pairs, self._pair_values(name, build))
            else:
                q = Bilinear(*build())
            cache[name] = q
        return q

    def _pair_values(self, name: str, build) -> np.ndarray:
        """The values ``(m, K)`` of quantity ``name`` (features ``build()``) over the pairs."""
        if name == "ones":
            return np.ones((self.pairs.n_pairs, 1))
        m = self.pairs.n_pairs
        if name in ("rot_A", "rot_B"):
            R = self._explicit_motions()[0]
            return (R[:m] if name == "rot_A" else R[m:]).reshape(m, 9)
        if name in ("trans_A", "trans_B"):
            t = self._explicit_motions()[1]
            return t[:m] if name == "trans_A" else t[m:]
        if name in ("quat_A", "quat_B"):
            qAB = self.explicit_quaternion_pairs()
            return qAB[:, :4] if name == "quat_A" else qAB[:, 4:]
        if name in ("dualquat_A", "dualquat_B"):
            # (q, t q / 2) of each motion, from its quaternion and translation at hand: the
            # same values, and signs, as the features' products give.
            qAB = self.explicit_quaternion_pairs()
            t = self._explicit_translations()
            if name == "dualquat_A":
                return geo.dualquat_from_quat(qAB[:, :4], t[:m])
            return geo.dualquat_from_quat(qAB[:, 4:], t[m:])
        return self.pairs.evaluate(*build())

    def _stacked_sides(self) -> tuple[np.ndarray, np.ndarray]:
        """``Z = [R_G; R_C^T] (2n, 3, 3)`` and ``V = [t_G; -u] (2n, 3)``: with them both sides'
        motions are ``Z_j^T Z_i`` and ``Z_j^T (V_i - V_j)`` (:meth:`_explicit_motions`)."""
        return np.concatenate([self.RG, self.RC.transpose(0, 2, 1)]), self._stacked_positions()

    def _stacked_positions(self) -> np.ndarray:
        """``V = [t_G; -u] (2n, 3)`` of :meth:`_stacked_sides`, from the centred ``[t_G; u]``."""
        return (self._tu * _SIDE_SIGNS).reshape(2 * self.n_poses, 3)

    def _stacked_columns(self) -> np.ndarray:
        """``M (3, 6n)`` with ``M[b, 3 p + a] = Z_p[b, a]`` for ``Z`` of :meth:`_stacked_sides`:
        ``M^T M`` holds every ``Z_p^T Z_q`` and ``V M`` every ``Z_p^T V_q``, one product each."""
        return np.concatenate([self.RG.transpose(1, 0, 2), self.RC.transpose(2, 0, 1)],
                              axis=1).reshape(3, 6 * self.n_poses)

    def _explicit_motions(self):
        """Rotations ``(2m, 3, 3)`` and translations ``(2m, 3)`` of every A, then every B.

        ``R_A = R_Gj^T R_Gi``, ``t_A = R_Gj^T (t_Gi - t_Gj)`` and ``R_B = R_Cj R_Ci^T =
        (R_Cj^T)^T (R_Ci^T)``, ``t_B = R_Cj (u_j - u_i) = (R_Cj^T)^T ((-u_i) - (-u_j))``: with
        ``Z = [R_G; R_C^T]`` and ``V = [t_G; -u]`` both sides are ``Z_j^T Z_i`` and
        ``Z_j^T (V_i - V_j)``.  For all pairs of a recording, the products of every pose with
        every pose are two BLAS products, from which the pairs are gathered (cheaper than
        stacked 3x3 products, which cost a fixed overhead per matrix).
        """
        cache = self.__dict__.setdefault("_pair_cache", {})
        if "motions" not in cache:
            n = self.n_poses
            ii, jj = self.pairs.stacked_sides_indices()
            if self.pairs.dense:
                M = self._stacked_columns()             # M^T rows (p, a): Z_p[:, a]
                ZZ = M.T.dot(M).reshape(2 * n, 3, 2 * n, 3)
                # [p, a, q] = (Z_p^T V_q)_a
                ZV = M.T.dot(self._stacked_positions().T).reshape(2 * n, 3, 2 * n)
                cache["motions"] = (ZZ[jj, :, ii, :], ZV[jj, :, ii] - ZV[jj, :, jj])
            else:
                Z, V = self._stacked_sides()
                Zj = Z[jj]
                cache["motions"] = (Zj.transpose(0, 2, 1) @ Z[ii],
                                    ((V[ii] - V[jj])[:, None, :] @ Zj)[:, 0, :])
        return cache["motions"]

    def explicit_translations(self):
        """``t_A, t_B (m, 3)`` of a small (explicit) pair set, without the rotations.

        :meth:`explicit_motions`' translations (views of them when those are at hand), else
        from the products of every pose's rotation with every pose's position alone: the
        translation steps written with the motions' quaternions need no ``R_A``.
        """
        t = self._explicit_translations()
        m = self.pairs.n_pairs
        return t[:m], t[m:]

    def _explicit_translations(self) -> np.ndarray:
        """:meth:`explicit_translations` as one ``(2m, 3)`` array, every A then every B."""
        cache = self.__dict__.setdefault("_pair_cache", {})
        if "motions" in cache:
            return cache["motions"][1]
        if "translations" not in cache:
            # With Z = [R_G; R_C^T] and V = [t_G; -u] (as in _explicit_motions) the rows
            # [q, p] of W are Z_p^T V_q: t = W[i, j] - W[j, j], each side one flat take.
            n = self.n_poses
            W = self._stacked_positions().dot(self._stacked_columns()).reshape(4 * n * n, 3)
            ij, jj = self.pairs.stacked_sides_flat_indices()
            cache["translations"] = W.take(ij, axis=0) - W.take(jj, axis=0)
        return cache["translations"]

    def explicit_motions(self):
        """The motions of a small (explicit) pair set as stacked arrays, computed once.

        Returns
        -------
        R_A : ndarray, shape (m, 3, 3)
        t_A : ndarray, shape (m, 3)
        R_B : ndarray, shape (m, 3, 3)
        t_B : ndarray, shape (m, 3)
            Normalised length units; views of one cached array (do not modify).
        """
        R, t = self._explicit_motions()
        m = self.pairs.n_pairs
        return R[:m], t[:m], R[m:], t[m:]

    def explicit_quaternions(self):
        """Unit quaternions ``q_A, q_B (m, 4)`` of a small (explicit) pair set's motions.

        ``q_A = conj(q_Gj) q_Gi`` and ``q_B = q_Cj conj(q_Ci)`` (scalar first; the sign of each
        follows the poses' quaternions); views of one cached array (do not modify).
        """
        q = self.explicit_quaternion_pairs()
        return q[:, :4], q[:, 4:]

    def explicit_quaternion_pairs(self) -> np.ndarray:
        """``[q_A, q_B]`` per pair ``(m, 8)`` of a small (explicit) pair set, computed once.

        What :meth:`explicit_quaternions` gives side by side, from both sides' quaternion
        products in one evaluation (the features ``[q_G, q_C]`` with the block-diagonal
        coefficients of both products); a read-only array: copy to modify.
        """
        cache = self.__dict__.setdefault("_pair_cache", {})
        if "quaternions" not in cache:
            q = np.concatenate([self.qG, self.qC], axis=1)
            values = self.pairs.evaluate(_E_QUAT_AB, q, q, _E_QUAT_AB_LEFT)
            values.flags.writeable = False
            cache["quaternions"] = values
        return cache["quaternions"]

    def _features_ones(self):
        one = np.ones((self.n_poses, 1))
        return _E_ONES, one, one

    def _features_rot_A(self):
        RG = self.RG.reshape(self.n_poses, 9)
        return _E_ROT_A, RG, RG

    def _features_trans_A(self):
        n = self.n_poses
        L = np.empty((n, 12))
        L[:, :9] = self.RG.reshape(n, 9)
        np.einsum("nma,nm->na", self.RG, self.tG, out=L[:, 9:])
        R = np.ones((n, 4))
        R[:, :3] = self.tG
        return _E_TRANS_A, L, R

    def _features_rot_B(self):
        RC = self.RC.reshape(self.n_poses, 9)
        return _E_ROT_B, RC, RC

    def _features_trans_B(self):
        n = self.n_poses
        L = np.empty((n, 12))
        L[:, :3] = self.tC
        L[:, 3:] = self.RC.reshape(n, 9)
        R = np.ones((n, 4))
        R[:, 1:] = self.u
        return _E_TRANS_B, L, R

    def _features_quat_A(self):
        return _E_QUAT_A, self.qG, self.qG

    def _features_quat_B(self):
        return _E_QUAT_B, self.qC, self.qC

    def _features_dualquat_A(self):
        d = geo.dualquat_from_quat(self.qG, self.tG)
        return _E_DUAL_A, d, d

    def _features_dualquat_B(self):
        d = geo.dualquat_from_quat(self.qC, self.tC)
        return _E_DUAL_B, d, d

    def ones(self) -> Bilinear:
        """The constant 1 per pair: its sum counts (or weighs) the pairs."""
        return self._quantity("ones")

    def rot_A(self) -> Bilinear:
        """``vec(R_A,ij)`` (row-major, 9): ``R_Gj^T R_Gi``."""
        return self._quantity("rot_A")

    def trans_A(self) -> Bilinear:
        """``t_A,ij = R_Gj^T (t_Gi - t_Gj)`` (3), in normalised length units."""
        return self._quantity("trans_A")

    def rot_B(self) -> Bilinear:
        """``vec(R_B,ij)`` (row-major, 9): ``R_Cj R_Ci^T``."""
        return self._quantity("rot_B")

    def trans_B(self) -> Bilinear:
        """``t_B,ij = t_Cj - R_Cj u_i`` with ``u_i = R_Ci^T t_Ci`` (3), normalised units."""
        return self._quantity("trans_B")

    def quat_A(self) -> Bilinear:
        """``q_A,ij = conj(q_Gj) q_Gi`` (4); its sign follows the per-pose signs."""
        return self._quantity("quat_A")

    def quat_B(self) -> Bilinear:
        """``q_B,ij = q_Cj conj(q_Ci)`` (4)."""
        return self._quantity("quat_B")

    def dualquat_A(self) -> Bilinear:
        """Dual quaternion of ``A_ij`` (8): ``conj(d_Gj) d_Gi`` with ``d = (q, t q / 2)``."""
        return self._quantity("dualquat_A")

    def dualquat_B(self) -> Bilinear:
        """Dual quaternion of ``B_ij`` (8): ``d_Cj conj(d_Ci)``."""
        return self._quantity("dualquat_B")

    # ------------------------------------------------------------ pair weights
    def w_A(self, block) -> np.ndarray:
        """Scalar part of ``q_A,ij`` (``cos(theta_A / 2)`` up to the pose signs)."""
        if block.whole_of is not None:
            q = self.quat_A()
            if q.values_over is block.whole_of:
                return q.pair_values[:, 0]  # q_Gj . q_Gi, already at hand
        return block.gram(self.qG)

    def w_B(self, block) -> np.ndarray:
        """Scalar part of ``q_B,ij``."""
        if block.whole_of is not None:
            q = self.quat_B()
            if q.values_over is block.whole_of:
                return q.pair_values[:, 0]
        return block.gram(self.qC)

    # ------------------------------------------------------------ checks
    def axis_scatter(self):
        """Scatter ``sum sin^2(theta/2) n n^T`` of the rotation axes of A and of B (3x3 each)."""
        if self.pairs.explicit:
            S = self._explicit_axis_scatters()
            return S[0], S[1]
        qa = self.quat_A().map(np.eye(4)[1:])
        qb = self.quat_B().map(np.eye(4)[1:])
        return qa.moment(qa, self.pairs), qb.moment(qb, self.pairs)

    def _explicit_axis_gram(self) -> np.ndarray:
        """``[q_A, q_B]^T [q_A, q_B]`` (8, 8) over the per-pair quaternions: one BLAS product
        whose vector-part blocks ``[1:4, 1:4]`` and ``[5:8, 5:8]`` are both sides' axis
        scatters."""
        q = self.explicit_quaternion_pairs()
        return q.T.dot(q)

    def _explicit_axis_scatters(self) -> np.ndarray:
        """Both scatters ``(2, 3, 3)`` from the per-pair quaternions."""
        G = self._explicit_axis_gram()
        return np.stack([G[1:4, 1:4], G[5:8, 5:8]])

    def require_informative_rotations(self) -> None:
        """Raise :class:`DegenerateMotionError` when the rotations cannot determine X.

        Two motions with non-parallel rotation axes are needed (Tsai & Lenz).  The test is on
        the eigenvalues ``l1 >= l2 >= l3`` of the axis scatter of each side: ``l1`` ~ 0 means
        no motion rotates (pure translations); ``l2 / l1`` ~ 0 means all axes are parallel.
        """
        if self.pairs.explicit:
            G = self._explicit_axis_gram().tolist()
            scatters = ([row[1:4] for row in G[1:4]], [row[5:8] for row in G[5:8]])
        else:
            scatters = self.axis_scatter()
        check_rotation_scatter(scatters, self.n_motions)


def check_rotation_scatter(scatters, count, prefix: str = "", *,
                           sides: tuple[str, str] = ("gripper (A)", "camera (B)"),
                           unknown: str = "X") -> None:
    """Raise :class:`DegenerateMotionError` when rotation-axis scatters cannot determine X.

    Parameters
    ----------
    scatters : (ndarray (3, 3), ndarray (3, 3)) or ndarray (2, 3, 3)
        ``sum sin^2(theta/2) n n^T`` over the motions of the gripper (A) and the camera (B);
        nested lists serve as well as arrays.
    count : float
        Number of motions (the scatters are divided by it).
    prefix : str
        Put before each message (e.g. ``"X is undetermined: "`` for an online estimator).
    sides : (str, str), default ("gripper (A)", "camera (B)")
        The names of the two sets of motions in the messages, in the order of `scatters`
        (robot-world calibration names its own poses).
    unknown : str, default "X"
        What the rotations would determine, as the messages name it (``"X and Z"`` for
        robot-world calibration).

    Notes
    -----
    With eigenvalues ``l1 >= l2 >= l3`` of a scatter divided by ``count``: ``l1`` is the mean
    ``sin^2(theta/2)``, below 1e-14 every rotation is under ~2e-7 rad (pure translations);
    ``sqrt(l2 / l1)`` is about the angle (rad) by which the axes leave the dominant one, below
    1e-5 they are parallel.
    """
    K = max(float(count), 1.0)
    if isinstance(scatters, np.ndarray):
        rows = scatters.tolist()
    else:
        rows = [S.tolist() if isinstance(S, np.ndarray) else S for S in scatters]
    # Clear passes are certified without LAPACK (l1 >= trace / 3, and a guaranteed lower
    # bound of l2 / l1): the fixed cost of small numpy calls is what a 10-pose calibration
    # spends its time on.  Anything near either threshold gets the eigenvalues.
    if all(M[0][0] + M[1][1] + M[2][2] >= 6e-14 * K and eigenvalue_ratio_bounds(M)[0] > 4e-10
           for M in rows):
        return
    both = (np.linalg.eigvalsh(np.asarray(rows, dtype=float)) / K).tolist()
    for side, ascending in zip(sides, both):
        lam = ascending[::-1]
        if not all(math.isfinite(x) for x in lam):
            raise DegenerateMotionError(f"{prefix}the {side} motions are not finite")
        if lam[0] < 1e-14:
            raise DegenerateMotionError(
                f"{prefix}the {side} motions are (almost) pure translations (RMS rotation "
                f"{math.degrees(2 * math.asin(min(math.sqrt(max(lam[0], 0.0)), 1.0))):.2g} deg): the "
                f"rotations cannot determine {unknown}; add motions that rotate by tens of degrees"
            )
        spread = math.sqrt(max(lam[1], 0.0) / lam[0])
        if spread < 1e-5:
            raise DegenerateMotionError(
                f"{prefix}all {side} rotation axes are parallel (axis spread "
                f"{np.degrees(spread):.2g} deg): the rotation equations leave the rotation about "
                "that axis free, and nothing fixes the translation along it; add motions about an "
                "axis at least 30 deg away"
            )


# Both quaternion products at once, on the features [q_G, q_C] (8): block-diagonal
# coefficients, and their (8, 8 * 8) form that PairSet.evaluate multiplies the features by.
_E_QUAT_AB = np.zeros((8, 8, 8))
_E_QUAT_AB[:4, :4, :4] = _E_QUAT_A
_E_QUAT_AB[4:, 4:, 4:] = _E_QUAT_B
_read_only(_E_QUAT_AB)
_E_QUAT_AB_LEFT = _read_only(_E_QUAT_AB.transpose(1, 0, 2).reshape(8, 64).copy())
