"""Per-view target poses from detections: PnP, outlier views and symmetric boards.

:func:`solve_view_poses` turns the usable :class:`~axxb_cv.vision._detection.Detection` s into
``T_target2cam`` poses (``cv2.solvePnP`` with ``SOLVEPNP_IPPE``, the planar solver, refined by
``cv2.solvePnPRefineLM``), leaves out views whose reprojection error stands far above the
others', and makes the corner numbering of symmetric boards consistent across views.

Symmetric boards
----------------
A plain chessboard looks the same turned by 180 deg in its plane, and OpenCV may number its
corners from either end.  Reversing the numbering, ``k -> N - 1 - k``, maps corner ``(j, i)``
(column, row) to ``(cols - 1 - j, rows - 1 - i)``, i.e. object point ``P`` to ``T_half P`` with
``T_half`` the half-turn about the board normal through the centre ``c`` of the corner grid::

    T_half = [[-1, 0, 0, 2 c_x], [0, -1, 0, 2 c_y], [0, 0, 1, 0], [0, 0, 0, 1]]

A view numbered in reverse sees pixel ``u_k = proj(C P_k)`` labelled ``N - 1 - k``, so PnP
finds ``C'`` with ``C' T_half P_k = C P_k`` for all ``k``: ``C' = C T_half`` exactly
(``T_half`` is its own inverse), and ``C = C' T_half`` undoes it.

With robot poses the numbering is chosen so that the views agree with the robot: for every
pair of views the camera motion ``B_ij = C_j inv(C_i)`` must have the rotation angle and the
pitch (:func:`axxb_cv.invariants.screw_invariants`) of the robot's motion ``A_ij``
(eye-in-hand ``inv(G_j) G_i``, eye-to-hand ``G_j inv(G_i)``), whatever X is.  Flipping one of
the two views changes ``B_ij`` to ``C_j T_half inv(C_i)``, a different motion; flipping both
changes nothing.  So only the relative flips are observable, and they are found by a vote:
every view is tried as the reference, each other view takes the flip that its pairs with the
reference agree with, then every view in turn takes the flip with the lower median disagreement
against all the others, until nothing changes; the assignment with the lowest total
disagreement wins.  A view whose two choices fit about equally (the lower median disagreement
above half of the higher one) is left out.  On renders the two medians differ by a factor of
25 or more even with 1 deg / 1 cm robot noise.  Without robot poses (or with fewer than three
views) the numbering is chosen so that
the board's x axis points the same way in the camera frame in all views (the first corner on the
same side), against the principal direction of all views' x axes.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from .. import geometry as geo
from ..errors import InvalidInputError
from ..invariants import gaps_of, screw_invariants
from ._boards import Board, parse_board
from ._intrinsics import as_intrinsics

__all__ = ["ViewPoses", "solve_view_poses", "half_turn", "OUTLIER_FACTOR", "RMS_FLOOR_PX"]

#: A view is an outlier when its RMS exceeds the median by this many robust standard
#: deviations (1.4826 MAD) ...
OUTLIER_FACTOR = 5.0
#: ... and exceeds this floor (pixels).  The floor keeps a set of views that are all very
#: good (RMS spread of a few hundredths of a pixel, so that the MAD rule alone would flag a
#: view at 0.1 px) from losing views that are still fine; a view at 1 px or more over a
#: median of a tenth is a bad detection, a moving board or a wrong numbering.
RMS_FLOOR_PX = 1.0

#: A view's flip is ambiguous when the better choice's median disagreement is above this
#: fraction of the worse one's.
_AMBIGUITY_RATIO = 0.5
#: Without robot poses, a view's flip is ambiguous when its board x axis is more than
#: ~73 deg (cosine 0.3) from the common direction: near 90 deg the two numberings are about
#: equally far from it, and a guess would be wrong about half the time.
_MIN_AXIS_COSINE = 0.3


@dataclass
class ViewPoses:
    """The target poses of the usable views.

    Attributes
    ----------
    T_target2cam : ndarray, shape (n_ok, 4, 4)
        The poses of the views kept, in input order.
    views : ndarray, shape (n_ok,), int
        Their indices into the detections list.
    rms_px : ndarray, shape (n_ok,)
        Per-view PnP reprojection RMS, pixels.
    left_out : list of (int, str)
        ``(detection index, reason)`` for the views dropped here (views whose detection was
        already unusable are not repeated: their ``Detection.reason`` says why).
    flipped : ndarray, shape (n_ok,), bool
        Symmetric-board views whose corner numbering was reversed to agree with the others.
    detections_fixed : list of Detection
        The input detections with the numbering of flipped views reversed (``ids -> N - 1 -
        ids``, re-sorted), and the views left out here marked with their reason: what later
        stages should use.
    """

    T_target2cam: np.ndarray
    views: np.ndarray
    rms_px: np.ndarray
    left_out: list = field(default_factory=list)
    flipped: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    detections_fixed: list = field(default_factory=list)

    def __len__(self) -> int:
        return int(len(self.views))


def _cv2():
    try:
        import cv2
    except ImportError as exc:  # pragma: no cover - the vision extra is missing
        raise ImportError("axxb_cv.vision._pnp needs OpenCV; install axxb-cv[opencv]") from exc
    return cv2


def half_turn(board: Board) -> np.ndarray:
    """``T_half`` (4, 4): the half-turn about the board normal through the corner grid's centre.

    Reversing a view's corner numbering replaces its ``T_target2cam`` ``C`` by ``C @ T_half``
    (module notes).
    """
    P = board.object_points()
    c = (P.min(axis=0) + P.max(axis=0)) / 2
    T = np.diag([-1.0, -1.0, 1.0, 1.0])
    T[:2, 3] = 2 * c[:2]
    return T


def _camera(camera_matrix, dist_coeffs):
    """Validated ``(K, dist)`` (:func:`~axxb_cv.vision._intrinsics.as_intrinsics`)."""
    intr = as_intrinsics(camera_matrix, dist_coeffs)
    return intr.camera_matrix, intr.dist_coeffs


def _pnp(obj: np.ndarray, img: np.ndarray, K, d):
    """``(T_target2cam (4, 4), rms px)`` of one view, or ``(None, reason)``."""
    cv2 = _cv2()
    obj32 = obj.reshape(-1, 1, 3).astype(np.float64)
    img32 = img.reshape(-1, 1, 2).astype(np.float64)
    try:
        # IPPE returns both solutions of the planar problem: keep the one that reprojects best
        n, rvecs, tvecs, errs = cv2.solvePnPGeneric(obj32, img32, K, d, flags=cv2.SOLVEPNP_IPPE)
    except cv2.error as exc:
        return None, f"PnP failed ({str(exc).strip().splitlines()[-1][:80]})"
    if not n:
        return None, "PnP found no pose"
    best = int(np.argmin(np.asarray(errs).ravel()))
    rvec, tvec = rvecs[best].reshape(3, 1), tvecs[best].reshape(3, 1)
    rvec, tvec = cv2.solvePnPRefineLM(obj32, img32, K, d, rvec, tvec)
    proj, _ = cv2.projectPoints(obj32, rvec, tvec, K, d)
    rms = float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - img) ** 2, axis=1))))
    R, _ = cv2.Rodrigues(rvec)
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, tvec.ravel()
    if T[2, 3] <= 0:
        return None, "PnP put the board behind the camera"
    return T, rms


def _robust_outliers(rms: np.ndarray, factor: float, floor: float):
    """Mask of views whose RMS is above ``median + factor * 1.4826 MAD`` and above ``floor``."""
    med = float(np.median(rms))
    spread = 1.4826 * float(np.median(np.abs(rms - med)))
    limit = max(med + factor * spread, floor)
    return rms > limit, med, limit


def _as_robot(T_gripper2base, n: int) -> np.ndarray:
    G = np.asarray(T_gripper2base, dtype=float)
    if G.ndim != 3 or G.shape[1:] != (4, 4):
        raise InvalidInputError(f"T_gripper2base: expected shape (n, 4, 4), got {G.shape}")
    if len(G) != n:
        raise InvalidInputError(f"T_gripper2base: expected one pose per detection ({n}), got {len(G)}")
    bad = ~np.all(np.isfinite(G.reshape(len(G), -1)), axis=1)
    if bad.any():
        raise InvalidInputError(f"T_gripper2base[{int(np.flatnonzero(bad)[0])}] is not finite")
    return G


def _pair_costs(C: np.ndarray, G: np.ndarray, setup: str, Th: np.ndarray):
    """Disagreement ``(n, n, 2)`` of each view pair with the robot: [same numbering, flipped].

    The disagreement of a pair is the rotation-angle gap (radians) plus the pitch gap divided
    by the median camera-board distance, which puts a length on the scale of the angles (a
    pose's rotation noise of ``e`` radians moves its points by about ``e`` times that
    distance).
    """
    if setup == "eye_in_hand":
        A = np.einsum("jab,ibc->ijac", geo.se3_inverse(G), G)  # A_ij = inv(G_j) G_i
    else:
        Gi = geo.se3_inverse(G)
        A = np.einsum("jab,ibc->ijac", G, Gi)  # A_ij = G_j inv(G_i)
    Ci = geo.se3_inverse(C)
    B0 = np.einsum("jab,ibc->ijac", C, Ci)  # C_j inv(C_i)
    B1 = np.einsum("jab,bc,icd->ijad", C, Th, Ci)  # C_j T_half inv(C_i)
    aA, pA = screw_invariants(A)
    scale = max(float(np.median(np.linalg.norm(C[:, :3, 3], axis=1))), 1e-12)
    cost = np.empty(A.shape[:2] + (2,))
    for k, B in enumerate((B0, B1)):
        aB, pB = screw_invariants(B)
        ga, gp = gaps_of(aA, pA, aB, pB)
        cost[..., k] = ga + gp / scale
    return cost


def _vote_flips(cost: np.ndarray, max_references: int = 16):
    """Relative flips ``f (n,)`` from pair costs, and each view's ``(chosen, other)`` medians.

    ``cost[i, j, r]`` is the disagreement of views i, j when their flips differ by ``r``.  Up to
    ``max_references`` views (spread over the recording) are tried as the reference; each
    start is polished by sweeps in which every view takes its better flip against all others
    (O(n^2) per sweep).
    """
    n = cost.shape[0]
    off = ~np.eye(n, dtype=bool)
    idx = np.arange(n)

    def view_medians(f, j):
        # median over i != j of the cost of pair (i, j) with view j's flip set to 0 and to 1
        rel0 = f != 0  # relative flip of (i, j) when f_j = 0
        c0 = np.where(rel0, cost[:, j, 1], cost[:, j, 0])[off[j]]
        c1 = np.where(rel0, cost[:, j, 0], cost[:, j, 1])[off[j]]
        return np.median(c0), np.median(c1)

    best, best_total = None, np.inf
    for ref in np.unique(np.linspace(0, n - 1, min(n, max_references)).round().astype(int)):
        f = (cost[ref, :, 1] < cost[ref, :, 0]).astype(int)
        f[ref] = 0
        for _ in range(n):
            changed = False
            for j in range(n):
                m0, m1 = view_medians(f, j)
                b = int(m1 < m0)
                if b != f[j]:
                    f[j], changed = b, True
            if not changed:
                break
        rel = f[:, None] ^ f[None, :]
        total = float(np.sum(np.where(rel == 0, cost[:, :, 0], cost[:, :, 1])[off]))
        if total < best_total:
            best, best_total = f.copy(), total
    m = np.array([view_medians(best, j) for j in range(n)])  # (n, 2)
    chosen = m[idx, best]
    other = m[idx, 1 - best]
    # only relative flips are observable: keep OpenCV's numbering for most views
    if best.sum() * 2 > n:
        best = 1 - best
    return best.astype(bool), chosen, other


def _orientation_flips(C: np.ndarray):
    """Flips that point every view's board x axis (in the camera frame) the same way.

    Returns ``(flip (n,), |cos|)`` with the cosine between each view's axis and the common
    direction; a half-turn negates the board's x axis, so only its sign is chosen.  The common
    direction is the principal axis of all views' x axes, signed so that the first corner is
    on the image's left (the x axis points to +u) for most views.
    """
    x = C[:, :3, 0]
    w, V = np.linalg.eigh(x.T @ x)
    m = V[:, -1]
    if np.sum(np.sign(x @ m) * np.sign(x[:, 0] + 1e-300)) < 0:
        m = -m
    cos = x @ m
    return cos < 0, np.abs(cos)


def solve_view_poses(detections, board, camera_matrix, dist_coeffs, *, T_gripper2base=None,
                     setup="eye_in_hand", outlier_factor=OUTLIER_FACTOR,
                     rms_floor_px=RMS_FLOOR_PX) -> ViewPoses:
    """``T_target2cam`` of every usable view, with outlier views and flips handled.

    Parameters
    ----------
    detections : sequence of Detection
        From :func:`~axxb_cv.vision._detection.detect_views` (unusable ones are skipped).
    board : Board or str
    camera_matrix : array_like, shape (3, 3)
    dist_coeffs : array_like, shape (k,), k in 0, 4, 5, 8, 12, 14
    T_gripper2base : array_like, shape (len(detections), 4, 4), optional
        One robot pose per detection (the image's station).  For symmetric boards they decide
        the corner numbering of every view (module notes).
    setup : {"eye_in_hand", "eye_to_hand"}
    outlier_factor : float
        Robust standard deviations above the median RMS beyond which a view is left out.
    rms_floor_px : float
        A view is left out only if its RMS is also above this (pixels).

    Returns
    -------
    ViewPoses

    Raises
    ------
    InvalidInputError
        For a bad camera, robot poses of the wrong count or shape, or an unknown setup.
    """
    cv2 = _cv2()  # noqa: F841 - fail early without OpenCV
    board = parse_board(board)
    K, d = _camera(camera_matrix, dist_coeffs)
    detections = list(detections)
    if setup not in ("eye_in_hand", "eye_to_hand"):
        raise InvalidInputError(f"setup: expected 'eye_in_hand' or 'eye_to_hand', got {setup!r}")
    G = None if T_gripper2base is None else _as_robot(T_gripper2base, len(detections))
    if not np.isfinite(outlier_factor) or outlier_factor <= 0:
        raise InvalidInputError(f"outlier_factor: expected a positive number, got {outlier_factor}")
    P = board.object_points()
    fixed = list(detections)
    left_out: list[tuple[int, str]] = []

    def drop(k, why):
        left_out.append((k, why))
        fixed[k] = dataclasses.replace(fixed[k], reason=why)

    poses, views, rms = [], [], []
    for k, det in enumerate(detections):
        if not det.ok:
            continue
        ids = np.asarray(det.ids, dtype=int)
        if len(ids) < max(4, board.min_points):
            drop(k, f"only {len(ids)} points for PnP (needs {max(4, board.min_points)})")
            continue
        if ids.min() < 0 or ids.max() >= board.n_points:
            raise InvalidInputError(f"detections[{k}].ids: expected indices in [0, {board.n_points}), "
                                    f"got {int(ids.min())}..{int(ids.max())}")
        obj = P[ids]
        if np.linalg.matrix_rank(obj[:, :2] - obj[:, :2].mean(axis=0), tol=1e-9 * board.square) < 2:
            drop(k, f"its {len(ids)} points are collinear on the board")
            continue
        T, r = _pnp(obj, np.asarray(det.corners, dtype=float), K, d)
        if T is None:
            drop(k, r)
            continue
        poses.append(T)
        views.append(k)
        rms.append(r)
    C = np.array(poses).reshape(-1, 4, 4)
    views_a = np.array(views, dtype=int)
    rms_a = np.array(rms, dtype=float)

    if len(rms_a) >= 3:
        out, med, limit = _robust_outliers(rms_a, outlier_factor, rms_floor_px)
        for k, r in zip(views_a[out], rms_a[out]):
            drop(int(k), f"PnP reprojection RMS {r:.2f} px, far above the views' typical {med:.2f} px "
                         f"(limit {limit:.2f} px)")
        C, views_a, rms_a = C[~out], views_a[~out], rms_a[~out]

    flipped = np.zeros(len(views_a), dtype=bool)
    # Views whose numbering the board did not fix: a plain chessboard's, or a marker board's
    # whose markers were not read (their numbering is then chosen to agree with the others').
    numbered = np.array([bool(getattr(fixed[v], "numbered", True)) for v in views_a], dtype=bool)
    if (board.symmetric or not numbered.all()) and len(views_a) >= 2:
        Th = half_turn(board)
        if G is not None and len(views_a) >= 3:
            cost = _pair_costs(C, G[views_a], setup, Th)
            flipped, chosen, other = _vote_flips(cost)
            # Only relative flips are observable: keep the views the board numbered as they are.
            if numbered.any() and flipped[numbered].mean() > 0.5:
                flipped = ~flipped
            ambiguous = chosen > _AMBIGUITY_RATIO * other
            reasons = [f"its corner numbering is ambiguous: the robot motions fit both numberings "
                       f"about equally (median disagreement {c:.3g} vs {o:.3g})"
                       for c, o in zip(chosen, other)]
        else:
            flipped, cos = _orientation_flips(C)
            if numbered.any() and flipped[numbered].mean() > 0.5:
                flipped = ~flipped
            ambiguous = cos < _MIN_AXIS_COSINE
            reasons = [f"its corner numbering is ambiguous: the board's x axis is "
                       f"{np.degrees(np.arccos(c)):.0f} deg from the other views' (no robot poses "
                       f"to decide)" for c in cos]
        for v in np.flatnonzero(ambiguous):
            drop(int(views_a[v]), reasons[v])
        C[flipped] = C[flipped] @ Th
        N = board.n_points
        for v in np.flatnonzero(flipped & ~ambiguous):
            det = fixed[views_a[v]]
            ids = N - 1 - np.asarray(det.ids, dtype=int)
            order = np.argsort(ids)
            fixed[views_a[v]] = dataclasses.replace(det, ids=ids[order],
                                                   corners=np.asarray(det.corners)[order])
        keep = ~ambiguous
        C, views_a, rms_a, flipped = C[keep], views_a[keep], rms_a[keep], flipped[keep]

    left_out.sort()
    return ViewPoses(C, views_a, rms_a, left_out, flipped, fixed)
