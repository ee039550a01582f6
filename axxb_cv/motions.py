"""Relative motions ``A_ij X = X B_ij`` of a hand-eye recording, as per-pose features.

Conventions (the README's): ``G_i`` = gripper2base, ``C_i`` = target2cam,
``A_ij = inv(G_j) G_i`` (gripper motion), ``B_ij = C_j inv(C_i)`` (camera motion), and
``X`` = cam2gripper.  :class:`PoseMotions` never forms the ``n (n - 1) / 2`` motions of an
all-pairs recording: it exposes each motion quantity as a :class:`~axxb_cv.pairs.Bilinear`
form in per-pose features, which :mod:`axxb_cv.pairs` sums over pairs in O(n) or in BLAS
blocks.

Before anything else the poses are *normalised*: positions are centred (left-multiplying
every ``G_i`` by one translation and right-multiplying every ``C_i`` by another leaves every
motion unchanged) and all lengths are divided by one scale ``length_scale``.  Results are
therefore identical, up to rounding, whether the user measured in metres or millimetres.
"""
from __future__ import annotations

import numpy as np

from . import geometry as geo
from .errors import DegenerateMotionError, InvalidInputError
from .pairs import Bilinear, PairSet

__all__ = ["PoseMotions", "HAMILTON", "check_rotation_scatter"]


def _hamilton_tensor() -> np.ndarray:
    # H[k, a, b]: (p q)_k = sum_ab H[k, a, b] p_a q_b for scalar-first quaternions.
    H = np.zeros((4, 4, 4))
    table = {  # (a, b) -> (k, sign)
        (0, 0): (0, 1), (1, 1): (0, -1), (2, 2): (0, -1), (3, 3): (0, -1),
        (0, 1): (1, 1), (1, 0): (1, 1), (2, 3): (1, 1), (3, 2): (1, -1),
        (0, 2): (2, 1), (2, 0): (2, 1), (3, 1): (2, 1), (1, 3): (2, -1),
        (0, 3): (3, 1), (3, 0): (3, 1), (1, 2): (3, 1), (2, 1): (3, -1),
    }
    for (a, b), (k, s) in table.items():
        H[k, a, b] = s
    return H


HAMILTON = _hamilton_tensor()
_CONJ = np.array([1.0, -1.0, -1.0, -1.0])
_I3 = np.eye(3)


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
        n = len(G)
        self.n_poses = n
        #: True when built by :meth:`from_motions` (no absolute poses behind it).
        self.from_relative = False
        self.pairs = PairSet(n, pairs)
        RG = G[:, :3, :3]
        RC = C[:, :3, :3]
        tG = G[:, :3, 3]
        u = np.einsum("nmc,nm->nc", RC, C[:, :3, 3])  # R_C^T t_C: minus the camera position
        # Centring: motions only see differences of tG and of u.
        tG_mean, u_mean = tG.mean(axis=0), u.mean(axis=0)
        tG = tG - tG_mean
        u = u - u_mean
        spread = self._motion_translation_rms(tG, u)
        # A spread at the rounding level of the coordinates (all positions equal: rotations
        # about fixed points) carries no length information; then the coordinates' own size
        # (or 1) is the unit, so nothing is divided by a subnormal number.
        size = max(float(np.abs(tG + tG_mean).max(initial=0.0)), float(np.abs(u + u_mean).max(initial=0.0)))
        if np.isfinite(spread) and spread > 1e-12 * size and spread > 0:
            self.length_scale = float(spread)
        else:
            self.length_scale = size if 0 < size < np.inf else 1.0
        # The centring offsets, kept for estimators of absolute poses (whose noise model lives
        # in the input's own frames); normalised units.
        self._tG_offset = tG_mean / self.length_scale
        self._u_offset = u_mean / self.length_scale
        tG = tG / self.length_scale
        u = u / self.length_scale
        self.RG = np.ascontiguousarray(RG)
        self.RC = np.ascontiguousarray(RC)
        self.tG = tG
        self.u = u
        self.tC = np.einsum("ncm,nm->nc", RC, u)
        self.qG = geo.quat_from_matrix(RG)
        self.qC = geo.quat_from_matrix(RC)

    def _motion_translation_rms(self, tG: np.ndarray, u: np.ndarray) -> float:
        """RMS over motions of ``(|t_A|^2 + |t_B|^2) / 2``: a property of the motions alone.

        ``|t_A,ij| = |t_Gi - t_Gj|`` and ``|t_B,ij| = |u_j - u_i|``; over all pairs the sum of
        squared differences is ``n`` times the scatter about the (zero) mean.
        """
        pairs = self.pairs
        # Scale first so that the squares cannot overflow for large coordinates.
        big = max(float(np.abs(tG).max(initial=0.0)), float(np.abs(u).max(initial=0.0)), 1e-300)
        a, b = tG / big, u / big
        if pairs.dense:
            total = self.n_poses * (np.sum(a * a) + np.sum(b * b))
        else:
            da = a[pairs.i] - a[pairs.j]
            db = b[pairs.i] - b[pairs.j]
            total = np.sum(da * da) + np.sum(db * db)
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
    def ones(self) -> Bilinear:
        """The constant 1 per pair: its sum counts (or weighs) the pairs."""
        one = np.ones((self.n_poses, 1))
        return Bilinear(np.ones((1, 1, 1)), one, one)

    def rot_A(self) -> Bilinear:
        """``vec(R_A,ij)`` (row-major, 9): ``R_Gj^T R_Gi``."""
        n = self.n_poses
        E = np.einsum("ac,bd,me->abmced", _I3, _I3, _I3).reshape(9, 9, 9)
        return Bilinear(E, self.RG.reshape(n, 9), self.RG.reshape(n, 9))

    def trans_A(self) -> Bilinear:
        """``t_A,ij = R_Gj^T (t_Gi - t_Gj)`` (3), in normalised length units."""
        n = self.n_poses
        L = np.hstack([self.RG.reshape(n, 9), np.einsum("nma,nm->na", self.RG, self.tG)])
        R = np.hstack([self.tG, np.ones((n, 1))])
        E = np.zeros((3, 12, 4))
        E[:, :9, :3] = np.einsum("ac,me->amce", _I3, _I3).reshape(3, 9, 3)
        E[:, 9:, 3] = -_I3
        return Bilinear(E, L, R)

    def rot_B(self) -> Bilinear:
        """``vec(R_B,ij)`` (row-major, 9): ``R_Cj R_Ci^T``."""
        n = self.n_poses
        E = np.einsum("ac,bd,me->abcmde", _I3, _I3, _I3).reshape(9, 9, 9)
        return Bilinear(E, self.RC.reshape(n, 9), self.RC.reshape(n, 9))

    def trans_B(self) -> Bilinear:
        """``t_B,ij = t_Cj - R_Cj u_i`` with ``u_i = R_Ci^T t_Ci`` (3), normalised units."""
        n = self.n_poses
        L = np.hstack([self.tC, self.RC.reshape(n, 9)])
        R = np.hstack([np.ones((n, 1)), self.u])
        E = np.zeros((3, 12, 4))
        E[:, :3, 0] = _I3
        E[:, 3:, 1:] = -np.einsum("ac,me->acme", _I3, _I3).reshape(3, 9, 3)
        return Bilinear(E, L, R)

    def quat_A(self) -> Bilinear:
        """``q_A,ij = conj(q_Gj) q_Gi`` (4); its sign follows the per-pose signs."""
        return Bilinear(HAMILTON * _CONJ[None, :, None], self.qG, self.qG)

    def quat_B(self) -> Bilinear:
        """``q_B,ij = q_Cj conj(q_Ci)`` (4)."""
        return Bilinear(HAMILTON * _CONJ[None, None, :], self.qC, self.qC)

    def dualquat_A(self) -> Bilinear:
        """Dual quaternion of ``A_ij`` (8): ``conj(d_Gj) d_Gi`` with ``d = (q, t q / 2)``."""
        d = geo.dualquat_from_transform(geo.make_transform(self.RG, self.tG))
        return Bilinear(_dual_hamilton(conj_left=True), d, d)

    def dualquat_B(self) -> Bilinear:
        """Dual quaternion of ``B_ij`` (8): ``d_Cj conj(d_Ci)``."""
        d = geo.dualquat_from_transform(geo.make_transform(self.RC, self.tC))
        return Bilinear(_dual_hamilton(conj_left=False), d, d)

    # ------------------------------------------------------------ pair weights
    def w_A(self, block) -> np.ndarray:
        """Scalar part of ``q_A,ij`` (``cos(theta_A / 2)`` up to the pose signs)."""
        return block.gram(self.qG)

    def w_B(self, block) -> np.ndarray:
        return block.gram(self.qC)

    # ------------------------------------------------------------ checks
    def axis_scatter(self):
        """Scatter ``sum sin^2(theta/2) n n^T`` of the rotation axes of A and of B (3x3 each)."""
        qa = self.quat_A().map(np.eye(4)[1:])
        qb = self.quat_B().map(np.eye(4)[1:])
        return qa.moment(qa, self.pairs), qb.moment(qb, self.pairs)

    def require_informative_rotations(self) -> None:
        """Raise :class:`DegenerateMotionError` when the rotations cannot determine X.

        Two motions with non-parallel rotation axes are needed (Tsai & Lenz).  The test is on
        the eigenvalues ``l1 >= l2 >= l3`` of the axis scatter of each side: ``l1`` ~ 0 means
        no motion rotates (pure translations); ``l2 / l1`` ~ 0 means all axes are parallel.
        """
        check_rotation_scatter(self.axis_scatter(), self.n_motions)


def check_rotation_scatter(scatters, count, prefix: str = "") -> None:
    """Raise :class:`DegenerateMotionError` when rotation-axis scatters cannot determine X.

    Parameters
    ----------
    scatters : (ndarray (3, 3), ndarray (3, 3))
        ``sum sin^2(theta/2) n n^T`` over the motions of the gripper (A) and the camera (B).
    count : float
        Number of motions (the scatters are divided by it).
    prefix : str
        Put before each message (e.g. ``"X is undetermined: "`` for an online estimator).

    Notes
    -----
    With eigenvalues ``l1 >= l2 >= l3`` of a scatter divided by ``count``: ``l1`` is the mean
    ``sin^2(theta/2)``, below 1e-14 every rotation is under ~2e-7 rad (pure translations);
    ``sqrt(l2 / l1)`` is about the angle (rad) by which the axes leave the dominant one, below
    1e-5 they are parallel.
    """
    K = max(float(count), 1.0)
    for side, S in zip(("gripper (A)", "camera (B)"), scatters):
        lam = np.linalg.eigvalsh(S)[::-1] / K
        if not np.all(np.isfinite(lam)):
            raise DegenerateMotionError(f"{prefix}the {side} motions are not finite")
        if lam[0] < 1e-14:
            raise DegenerateMotionError(
                f"{prefix}the {side} motions are (almost) pure translations (RMS rotation "
                f"{np.degrees(2 * np.arcsin(min(np.sqrt(max(lam[0], 0.0)), 1.0))):.2g} deg): the "
                "rotations cannot determine X; add motions that rotate by tens of degrees"
            )
        spread = np.sqrt(max(lam[1], 0.0) / lam[0])
        if spread < 1e-5:
            raise DegenerateMotionError(
                f"{prefix}all {side} rotation axes are parallel (axis spread "
                f"{np.degrees(spread):.2g} deg): the rotation about that axis and the translation "
                "along it are undetermined; add motions about an axis at least 30 deg away"
            )


def _dual_hamilton(conj_left: bool) -> np.ndarray:
    """Coefficients of the dual-quaternion product ``conj?(a) b`` or ``a conj(b)`` (8x8x8)."""
    H = HAMILTON
    E = np.zeros((8, 8, 8))
    if conj_left:
        Hc = H * _CONJ[None, :, None]
    else:
        Hc = H * _CONJ[None, None, :]
    # (p, p') (q, q') = (p q, p q' + p' q)
    E[:4, :4, :4] = Hc
    E[4:, :4, 4:] = Hc
    E[4:, 4:, :4] = Hc
    return E
