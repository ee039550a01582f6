"""What a set of motions can and cannot determine about X: :func:`diagnose`.

Given corresponding motions ``A_k X = X B_k`` (gripper and camera motions, eye-in-hand
``A_ij = inv(G_j) G_i``, ``B_ij = C_j inv(C_i)``, ``X`` = cam2gripper; the README's conventions), this module
reports, before any solver runs,

* per motion the rotation angles and translation lengths of A and B, and their screw
  invariants (rotation angle and pitch), which ``A = X B X^-1`` keeps: their gaps between A
  and B measure the data's consistency without X, so a bad motion shows whatever X is;
* how far the rotation axes spread (the principal axes of their scatter, the condition number
  of the axis matrix and, for moderate numbers of motions, the smallest and largest angle
  between two axes);
* which parts of X the data cannot determine.  With every rotation about one axis ``n``
  (gripper frame), ``Rot(n, phi)`` commutes with every ``R_A``, so the rotation equations
  ``R_A R_X = R_X R_B`` hold for ``R_X' = Rot(n, phi) R_X`` and every ``phi``, and the
  translation equations ``(R_A - I) t_X = R_X t_B - t_A`` never see ``t_X`` along ``n``
  (the non-parallelism criterion of the review's section 4.1; Chen 1991, its reference
  [17]).  Only the translations can fix ``phi``: X maps the screw axis of each ``B_k`` onto
  that of ``A_k``, parallel lines that cross the plane perpendicular to ``n`` in points, and
  a rigid map of two or more distinct points is determined; pure translations across ``n``
  do the same (Andreff et al., the review's section 3.5).  For rotations about one line (a
  spindle) ``phi`` is free too;
* the motion class of :func:`axxb_cv.restricted_motions.motion_class`: general, one rotation
  axis (a SCARA, palletising or pick-and-place robot; Ulrich & Steger 2016) or translations
  only (a Cartesian gantry), with, for the two restricted classes, what is left undetermined
  whatever the solver and the call that calibrates the rest
  (``calibrate_hand_eye(..., X_prior=...)``);
* suspected outliers, small rotations and unit mix-ups, as plain-language warnings with advice.

The thresholds are those of :mod:`axxb_cv._diagnostics`, so that :func:`diagnose` and the
warnings of :func:`axxb_cv.calibrate_hand_eye` agree.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from axxb_cv._validation import as_pairs, as_transform_batch
from axxb_cv._diagnostics import (OUTLIER_MADS, OUTLIER_MIN_DEG, PARALLEL_AXES_DEG, SMALL_ROTATION_DEG,
                                 UNIT_RATIO, axis_spread, format_axis)
from axxb_cv.errors import HandEyeError, InvalidInputError
from axxb_cv.restricted_motions import motion_class as _motion_class

from axxb_cv.invariants import gaps_of, screw_parts
from ._ransac import outlier_poses as _pose_verdict

__all__ = ["MotionDiagnosis", "diagnose"]

#: Axes of motions rotating less than this (degrees) are dominated by noise (an axis error of
#: ``sigma / theta``): they are left out of the pairwise axis angles and of the pitch gaps.
AXIS_MIN_ROTATION_DEG = 5.0
#: The pairwise axis angles (O(k^2)) are computed for at most this many motions; beyond, only
#: the principal-axis spread (O(k)) is reported.
PAIRWISE_MAX_MOTIONS = 3000
#: Floor of the pitch-gap outlier bound, as a fraction of the RMS motion translation: noise of a
#: few millimetres on motions of decimetres is not an outlier.
PITCH_OUTLIER_MIN_FRACTION = 0.02
#: A pose is suspect when the median, over its motions, of their gap / bound ratios exceeds
#: this: clean poses' medians stay near the noise median (well under half of a bound that is
#: several MADs above it), a pose off by a few noise levels lifts all of its motions.
POSE_MEDIAN_RATIO = 0.6
#: ... for poses in at least this many motions.
POSE_MEDIAN_MIN_MOTIONS = 5
#: Median angle gap (degrees) beyond which the motions as a whole do not correspond.
MISMATCH_DEG = 2.0
#: Below this axis spread (radians) the common axis is exactly degenerate, as the solvers'
#: :meth:`axxb_cv._motions.PoseMotions.require_informative_rotations` decides.
EXACT_PARALLEL_RAD = 1e-5
#: Motions rotating less than this (degrees) count as pure translations ...
PURE_TRANSLATION_DEG = 0.5
#: ... and fix the rotation about a common axis when they translate perpendicular to it by more
#: than this fraction of the RMS motion translation.
PERPENDICULAR_FRACTION = 0.1
#: The screw axes of motions about parallel axes count as distinct lines (which fix the rotation
#: of X about the axis) when they are this fraction of the RMS motion translation apart (RMS).
LINE_SPREAD_FRACTION = 0.05
#: Parallel-axis motions are planar when their RMS translation along the axis is below this
#: fraction of the RMS motion translation.
PLANAR_PITCH_FRACTION = 0.01
#: Rows of the Gram matrix of axes formed at once (memory: rows x k doubles).
_GRAM_ROWS = 1024


@dataclass(eq=False)
class MotionDiagnosis:
    """What a set of motions ``A_k X = X B_k`` says about X (returned by :func:`diagnose`).

    Angles in degrees; lengths in the unit of the motions' translations.  ``A`` is the gripper
    motion (axes in the gripper frame), ``B`` the camera motion (axes in the camera frame).

    Attributes
    ----------
    n_motions : int
    angle_A_deg, angle_B_deg : ndarray, shape (m,)
        Rotation angles of ``R_A`` and ``R_B`` in [0, 180].
    translation_A, translation_B : ndarray, shape (m,)
        ``|t_A|`` and ``|t_B|``.
    pitch_A, pitch_B : ndarray, shape (m,)
        The screw pitches ``d = n . t`` (translation along the screw axis, length unit) of
        :func:`axxb_cv.invariants.screw_invariants` (``|t|`` for pure translations).
    angle_gap_deg : ndarray, shape (m,)
        ``|angle_A - angle_B|``: zero for exact data whatever X is.
    pitch_gap : ndarray, shape (m,)
        ``|pitch_A - pitch_B|`` (zero for exact data), up to sign near 180 deg
        (:func:`axxb_cv.invariants.invariant_gaps`); 0 for motions rotating less than
        :data:`AXIS_MIN_ROTATION_DEG`, whose axes (and so pitches) are noise.
    axes_A, axes_B : ndarray, shape (m, 3)
        Unit rotation axes (zero for motions without rotation).
    axis_eigenvalues : ndarray, shape (3,)
        Eigenvalues, largest first, of the gripper axes' scatter ``sum sin^2(theta/2) n n^T``
        divided by the number of motions (the weights are those of the quaternion vector parts
        that the closed-form solvers stack).
    axis_spread_deg : float
        ``atan(sqrt(l2 / l1))``: the RMS angle of the axes from the dominant one (two equally
        weighted axes at an angle ``alpha`` give ``alpha / 2``); 0 when no motion rotates.
    principal_axis : ndarray, shape (3,)
        The dominant axis direction (gripper frame; sign with its largest component positive).
    principal_axis_B : ndarray, shape (3,)
        The same for the camera motions (camera frame).
    axis_condition : float
        Condition number ``sqrt(l1 / l3)`` of the axis matrix with rows ``sin(theta_k/2) n_k``;
        ``inf`` when the axes span a plane only.  Large values mean the axes lie near a plane:
        X is still determined by two non-parallel axes, but least-squares closed forms that
        invert ``M^T M`` (Park & Martin) lose accuracy.
    min_axis_angle_deg, max_axis_angle_deg : float or None
        Smallest and largest angle between the axes (as lines, in [0, 90]) of two motions that
        rotate at least :data:`AXIS_MIN_ROTATION_DEG`; a largest angle near 0 means parallel
        axes, a smallest angle near 0 means redundant motions.  None with fewer than two such
        motions or more than :data:`PAIRWISE_MAX_MOTIONS` of them (then use the spread).
    undetermined : list of str
        The parts of X the data cannot (or can hardly) determine, e.g.
        ``"rotation about (0.00, 0.00, 1.00) (gripper frame)"`` and ``"translation along
        (0.00, 0.00, 1.00) (gripper frame)"``; empty when X is determined.  With parallel axes
        whose screw axes are distinct lines (or with pure translations across the axis) the
        translations still fix the rotation about the axis, which is then reported as
        ``"rotation about ... from the rotations alone"``: methods that solve the rotation first
        (Tsai, Park, Horaud) cannot determine it.
    planar : bool
        Parallel axes and (almost) no translation along them: planar motion (a mobile robot,
        a SCARA arm), which never determines the translation of X along the axis.
    line_spread : float or None
        With parallel axes: the RMS distance of the motions' screw axes (parallel lines) from
        their mean line, length unit; None otherwise.
    small_rotation_mask : ndarray of bool, shape (m,)
        Motions rotating the gripper less than :data:`~axxb_cv._diagnostics.SMALL_ROTATION_DEG`.
    outlier_mask : ndarray of bool, shape (m,)
        Motions whose angle or pitch gap exceeds its robust bound (median + 5 scaled MADs).
    outlier_poses : list of int
        With ``pairs``: the poses most of whose motions are suspected outliers.
    pairs : ndarray of int, shape (m, 2), or None
        The ``(i, j)`` pose pairs of the motions, when given.
    warnings : list of str
        Plain-language warnings, each with what to do; empty when nothing looks wrong.
    advice : list of str
        The actions alone (e.g. ``"add motions about an axis at least 30 deg from
        (0.00, 0.00, 1.00) (gripper frame)"``).
    motion_class : {"general", "single_axis", "translation_only"} or None
        The class of :func:`axxb_cv.restricted_motions.motion_class`, whose thresholds follow
        the noise in the data: ``"single_axis"`` when every rotating motion turns about one
        axis, ``"translation_only"`` when none rotates beyond the noise; None when the
        motions could not be classified (rotation blocks too far from orthonormal).  For the
        two restricted classes a warning names the class and points to
        ``calibrate_hand_eye(..., X_prior=nominal_X)``.
    motion_class_axis : ndarray, shape (3,), or None
        ``"single_axis"``: the robot's rotation axis (gripper frame, the motions' robot side).
    """

    n_motions: int
    angle_A_deg: np.ndarray
    angle_B_deg: np.ndarray
    translation_A: np.ndarray
    translation_B: np.ndarray
    pitch_A: np.ndarray
    pitch_B: np.ndarray
    angle_gap_deg: np.ndarray
    pitch_gap: np.ndarray
    axes_A: np.ndarray
    axes_B: np.ndarray
    axis_eigenvalues: np.ndarray
    axis_spread_deg: float
    principal_axis: np.ndarray
    principal_axis_B: np.ndarray
    axis_condition: float
    min_axis_angle_deg: float | None
    max_axis_angle_deg: float | None
    undetermined: list = field(default_factory=list)
    planar: bool = False
    line_spread: float | None = None
    small_rotation_mask: np.ndarray | None = None
    outlier_mask: np.ndarray | None = None
    outlier_poses: list = field(default_factory=list)
    pairs: np.ndarray | None = None
    warnings: list = field(default_factory=list)
    advice: list = field(default_factory=list)
    motion_class: str | None = None
    motion_class_axis: np.ndarray | None = None

    @property
    def outliers(self) -> np.ndarray:
        """Indices of the suspected outlier motions."""
        return np.flatnonzero(self.outlier_mask)

    def __str__(self) -> str:
        m = self.n_motions
        lines = [f"motion diagnosis: {m} motion{'s' if m != 1 else ''}"]
        lines.append("  rotation angle, gripper (A): " + _summary(self.angle_A_deg, "deg")
                     + f"; {int(self.small_rotation_mask.sum())} below {SMALL_ROTATION_DEG:g} deg")
        lines.append("  rotation angle, camera (B):  " + _summary(self.angle_B_deg, "deg"))
        lines.append("  translation |t_A|: " + _summary(self.translation_A, "")
                     + ";  |t_B|: " + _summary(self.translation_B, ""))
        lines.append("  screw invariants, A vs B: angle gap " + _summary(self.angle_gap_deg, "deg")
                     + "; pitch gap " + _summary(self.pitch_gap, ""))
        lines.append(f"  rotation axes (gripper frame): spread {self.axis_spread_deg:.3g} deg about "
                     f"{format_axis(self.principal_axis)}; condition number {self.axis_condition:.3g}")
        if self.max_axis_angle_deg is not None:
            lines.append(f"    angle between two axes: smallest {self.min_axis_angle_deg:.3g} deg, "
                         f"largest {self.max_axis_angle_deg:.3g} deg")
        else:
            k = int(np.sum(self.angle_A_deg >= AXIS_MIN_ROTATION_DEG))
            why = (f"{k} motions rotate >= {AXIS_MIN_ROTATION_DEG:g} deg, more than "
                   f"{PAIRWISE_MAX_MOTIONS}: O(k^2)" if k > PAIRWISE_MAX_MOTIONS else
                   f"fewer than 2 motions rotate >= {AXIS_MIN_ROTATION_DEG:g} deg")
            lines.append(f"    angle between two axes: not computed ({why}); see the spread")
        if self.line_spread is not None:
            lines.append(f"    screw axes: parallel lines {self.line_spread:.3g} apart (RMS)"
                         + ("; planar motion" if self.planar else ""))
        lines.append("  undetermined: " + ("; ".join(self.undetermined) if self.undetermined
                                            else "nothing (rotation and translation of X determined)"))
        if self.motion_class is not None:
            lines.append(f"  motion class: {_CLASS_WORDS[self.motion_class]}")
        k = int(self.outlier_mask.sum())
        if k:
            shown = ", ".join(str(int(i)) for i in self.outliers[:10]) + (", ..." if k > 10 else "")
            text = f"  suspected outlier motions: {k} ({shown})"
            if self.outlier_poses:
                text += f"; poses {self.outlier_poses}"
            lines.append(text)
        else:
            lines.append("  suspected outlier motions: none")
        if self.warnings:
            lines.append("warnings:")
            lines.extend(f"  - {w}" for w in self.warnings)
        else:
            lines.append("warnings: none")
        return "\n".join(lines)


def _summary(x: np.ndarray, unit: str) -> str:
    if x.size == 0:
        return "-"
    u = f" {unit}" if unit else ""
    lo, med, hi = np.min(x), np.median(x), np.max(x)
    return f"min {lo:.3g}, median {med:.3g}, max {hi:.3g}{u}"


def diagnose(A: ArrayLike, B: ArrayLike, *, pairs: ArrayLike | None = None) -> MotionDiagnosis:
    """Report what the motions ``A_k X = X B_k`` can and cannot determine about X.

    Parameters
    ----------
    A : array_like, shape (m, 4, 4)
        Gripper motions (eye-in-hand ``A_ij = inv(G_j) G_i``); any length unit.
    B : array_like, shape (m, 4, 4)
        Corresponding camera motions (``B_ij = C_j inv(C_i)``), same length unit.
    pairs : array_like of int, shape (m, 2), optional
        The ``(i, j)`` pose pairs the motions come from; with them, the poses behind suspected
        outliers are named.

    Returns
    -------
    MotionDiagnosis
        Per-motion angles, translations and screw invariants, the axis spread, the parts of X
        that are undetermined, suspected outliers, warnings and advice; ``str()`` of it is a
        readable report.

    Raises
    ------
    InvalidInputError
        Malformed or empty transforms (see :func:`axxb_cv._validation.as_transform_batch`), A
        and B of different lengths, or ``pairs`` not an (m, 2) array of pose indices.

    Notes
    -----
    Everything is vectorised over the motions and O(m), except the pairwise axis angles
    (O(k^2) for the k motions rotating more than :data:`AXIS_MIN_ROTATION_DEG`, computed only
    for ``k <= PAIRWISE_MAX_MOTIONS`` in blocks of bounded memory).
    """
    A = as_transform_batch(A, "A")
    B = as_transform_batch(B, "B")
    m = len(A)
    if len(B) != m:
        raise InvalidInputError(f"A and B must have the same number of motions; got A: {m}, B: {len(B)}")
    pair_index = _check_pairs(pairs, m)

    tA, tB = A[:, :3, 3], B[:, :3, 3]
    # The pitch d = n . t (translation along the screw axis, length unit) is kept by
    # A = X B X^-1, like the angle; its gaps are compared up to sign near 180 deg, where the
    # axis sign is arbitrary (axxb_cv.invariants).
    rvA, thA, dA = screw_parts(A)
    rvB, thB, dB = screw_parts(B)
    nA, nB = _unit_axes(rvA, thA), _unit_axes(rvB, thB)
    angA, angB = np.degrees(thA), np.degrees(thB)
    transA, transB = np.linalg.norm(tA, axis=1), np.linalg.norm(tB, axis=1)
    gap_rad, dgap = gaps_of(thA, dA, thB, dB)
    angle_gap = np.degrees(gap_rad)
    # A small rotation's axis, hence its pitch, is uncertain by ~noise / theta: not compared.
    reliable = (angA >= AXIS_MIN_ROTATION_DEG) & (angB >= AXIS_MIN_ROTATION_DEG)
    pitch_gap = np.where(reliable, dgap, 0.0)

    # The weights sin^2(theta/2) are those of the quaternion vector parts v = sin(theta/2) n.
    vA = np.sin(0.5 * thA)[:, None] * nA
    vB = np.sin(0.5 * thB)[:, None] * nB
    SA, SB = vA.T @ vA, vB.T @ vB
    lam = np.clip(np.linalg.eigvalsh(SA)[::-1], 0.0, None)
    spread_rad, axis = axis_spread(SA)
    _, axis_cam = axis_spread(SB)
    # Below 1e-24 l1 the smallest eigenvalue is rounding (a condition beyond 1e12): a plane.
    condition = float(np.sqrt(lam[0] / lam[2])) if lam[2] > 1e-24 * lam[0] > 0 else float("inf")
    min_ang, max_ang = _pairwise_axis_angles(nA[angA >= AXIS_MIN_ROTATION_DEG])

    scale = float(np.sqrt(np.mean(0.5 * (transA ** 2 + transB ** 2))))
    small = angA < SMALL_ROTATION_DEG
    notes: list[str] = []
    advice: list[str] = []
    undetermined, planar, line_spread = _undetermined(angA, thA, nA, tA, dA, spread_rad, axis, scale,
                                                      notes, advice)

    largest = float(angA.max())
    if PURE_TRANSLATION_DEG <= largest < SMALL_ROTATION_DEG:   # below: "no rotation" above
        notes.append(
            f"small rotations: the largest gripper rotation is {largest:.2g} deg; the rotation of X "
            f"is poorly determined below about {SMALL_ROTATION_DEG:g} deg - rotate the gripper by "
            "30 deg or more between poses")
        advice.append("rotate the gripper by 30 deg or more between poses")

    unit_hint = _unit_notes(transA, transB, dA[reliable], dB[reliable], notes, advice)
    # A unit factor makes every translation-along-axis gap large: not outliers, one mistake.
    use_pitch = reliable & (not unit_hint)
    outlier_mask, outlier_poses = _outliers(angle_gap, pitch_gap, use_pitch, scale, pair_index,
                                            notes, advice)
    kind, kind_axis = _restricted_class(A, B, notes, advice)
    return MotionDiagnosis(
        n_motions=m, angle_A_deg=angA, angle_B_deg=angB, translation_A=transA,
        translation_B=transB, pitch_A=dA, pitch_B=dB, angle_gap_deg=angle_gap,
        pitch_gap=pitch_gap, axes_A=nA, axes_B=nB, axis_eigenvalues=lam / m,
        axis_spread_deg=float(np.degrees(spread_rad)), principal_axis=axis,
        principal_axis_B=axis_cam, axis_condition=condition, min_axis_angle_deg=min_ang,
        max_axis_angle_deg=max_ang, undetermined=undetermined, planar=planar,
        line_spread=line_spread, small_rotation_mask=small,
        outlier_mask=outlier_mask, outlier_poses=outlier_poses, pairs=pair_index,
        warnings=notes, advice=advice, motion_class=kind, motion_class_axis=kind_axis)


_CLASS_WORDS = {
    "general": "general (the rotation axes spread: the motions can determine all of X)",
    "single_axis": "one rotation axis (a SCARA, palletising or pick-and-place robot)",
    "translation_only": "translations only (a Cartesian gantry)",
}


def _restricted_class(A, B, notes, advice):
    """``(kind, axis)`` of the motions, with a warning and advice for the restricted classes.

    A robot that can turn its tool about one axis only cannot follow the advice to rotate about
    another: what is undetermined then stays so whatever the solver (the translation of X along
    the axis; all of it without rotation), and the rest is calibrated by
    ``calibrate_hand_eye(..., X_prior=nominal_X)`` (:func:`axxb_cv.restricted_motions.
    calibrate_restricted`), which takes the undetermined part from the nominal X.
    """
    try:
        mc = _motion_class(A, B)
    except HandEyeError:
        return None, None
    if mc.kind == "single_axis":
        where = f"{format_axis(mc.a)} (gripper frame)"
        notes.append(
            f"motion class: one rotation axis - every rotating motion turns about {where} "
            f"(its axes, gripper's and camera's, within {mc.axis_spread_deg:.2g} deg RMS, noise "
            "included): a SCARA, palletising or pick-and-place "
            "robot, or one joint moved.  X's rotation and its translation across the axis are "
            "determined, its translation along the axis is not, whatever the solver.  If the robot "
            "cannot rotate about another axis, calibrate with calibrate_hand_eye(..., "
            "X_prior=nominal_X): it solves the rest and takes the translation along the axis from "
            "the nominal X (e.g. its CAD value)")
        advice.append("if the robot cannot rotate about another axis: calibrate_hand_eye(..., "
                      "X_prior=nominal_X) (the translation along the axis from the nominal X)")
        return mc.kind, np.asarray(mc.a, dtype=float)
    if mc.kind == "translation_only":
        notes.append(
            f"motion class: translations only - no motion rotates beyond "
            f"{mc.rotation_threshold_deg:.2g} deg: a Cartesian gantry.  X's rotation is determined "
            "(by translations along two directions or more), its translation is not, whatever the "
            "solver.  If the robot cannot rotate, calibrate with calibrate_hand_eye(..., "
            "X_prior=nominal_X): it solves the rotation and takes the translation from the nominal "
            "X (e.g. its CAD value)")
        advice.append("if the robot cannot rotate: calibrate_hand_eye(..., X_prior=nominal_X) (the "
                      "translation of X from the nominal X)")
        return mc.kind, None
    return mc.kind, None


def _check_pairs(pairs, m: int):
    if pairs is None:
        return None
    if isinstance(pairs, str):
        raise InvalidInputError(f"pairs={pairs!r}: diagnose takes the explicit (m, 2) pose pairs of "
                                "the motions, not a pair rule")
    # The number of poses is unknown here: only the shape, integrality and i != j are checked.
    index = as_pairs(pairs, np.iinfo(np.intp).max)
    if len(index) != m:
        raise InvalidInputError(f"pairs has {len(index)} rows but A and B hold {m} motions; expected "
                                "one (i, j) pose pair per motion")
    return index


def _unit_axes(rotvec: np.ndarray, theta: np.ndarray) -> np.ndarray:
    out = np.zeros_like(rotvec)
    moving = theta > 0
    out[moving] = rotvec[moving] / theta[moving, None]
    return out


def _pairwise_axis_angles(n: np.ndarray):
    """Smallest and largest angle (degrees, lines: in [0, 90]) between two of the axes ``n``."""
    k = len(n)
    if k < 2 or k > PAIRWISE_MAX_MOTIONS:
        return None, None
    largest_cos, smallest_cos = 0.0, 1.0
    cols = np.arange(k)
    for s in range(0, k, _GRAM_ROWS):
        g = np.abs(n[s:s + _GRAM_ROWS] @ n.T)
        upper = cols[None, :] > (s + np.arange(len(g)))[:, None]   # each pair i < j once
        if not upper.any():
            continue
        vals = g[upper]
        largest_cos = max(largest_cos, float(vals.max()))
        smallest_cos = min(smallest_cos, float(vals.min()))
    # arccos(|cos|) is accurate to ~sqrt(eps) rad near 0: far below any reported digit.
    return (float(np.degrees(np.arccos(min(largest_cos, 1.0)))),
            float(np.degrees(np.arccos(min(smallest_cos, 1.0)))))


def _screw_points(nA, thA, tA, axis):
    """Where the motions' screw axes cross the plane perpendicular to ``axis`` (m, 3).

    ``t = (I - R) p + d n`` with ``p`` perpendicular to ``n`` gives
    ``p = (t_perp + cot(theta / 2) n x t) / 2`` (the closest point of the screw axis to the
    origin of the frame the motion is expressed in); projected onto the plane of ``axis``.
    """
    t_perp = tA - np.einsum("md,md->m", nA, tA)[:, None] * nA
    p = 0.5 * (t_perp + (1.0 / np.tan(0.5 * thA))[:, None] * np.cross(nA, tA))
    return p - (p @ axis)[:, None] * axis


def _undetermined(angA, thA, nA, tA, dA, spread_rad, axis, scale, notes, advice):
    """The parts of X the motions cannot determine, with warnings and advice (appended).

    Returns ``(parts, planar, line_spread)``.
    """
    where = f"{format_axis(axis)} (gripper frame)"
    if angA.max() < PURE_TRANSLATION_DEG:
        # No rotation: (R_A - I) t_X = R_X t_B - t_A loses t_X entirely; R_X t_B = t_A fixes R_X
        # only if the translations span two directions or more.
        sv = np.linalg.svd(tA, compute_uv=False) if len(tA) > 1 else np.zeros(1)
        spans_two = len(sv) > 1 and sv[1] > PERPENDICULAR_FRACTION * sv[0] > 0
        parts = ([] if spans_two else ["rotation of X"]) + ["translation of X (all three components)"]
        what = ("the translation of X cannot" if spans_two else
                "neither the rotation nor the translation of X can")
        notes.append(
            f"no rotation: the largest gripper rotation is {angA.max():.2g} deg, so the motions are "
            f"(almost) pure translations and {what} be determined - add motions that rotate "
            "the gripper by tens of degrees about at least two different axes")
        advice.append("add motions that rotate the gripper by tens of degrees about at least two "
                      "different axes")
        return parts, False, None
    if np.degrees(spread_rad) >= PARALLEL_AXES_DEG:
        return [], False, None
    # The rotation equations leave Rot(axis, phi) free.  The translations fix phi when X must
    # map distinct screw-axis lines onto each other (in the plane across the axis that is a
    # rigid map of two or more distinct points), or when pure translations run across the axis.
    pure = angA < PURE_TRANSLATION_DEG
    across = tA[pure] - np.outer(tA[pure] @ axis, axis)
    by_translation = bool(pure.any()) and \
        float(np.linalg.norm(across, axis=1).max()) > PERPENDICULAR_FRACTION * scale
    turning = angA >= AXIS_MIN_ROTATION_DEG
    line_spread = None
    if turning.sum() >= 2:
        pts = _screw_points(nA[turning], thA[turning], tA[turning], axis)
        line_spread = float(np.sqrt(np.mean(np.sum((pts - pts.mean(axis=0)) ** 2, axis=1))))
    by_lines = line_spread is not None and line_spread > LINE_SPREAD_FRACTION * scale
    # Pitches of motions that turn (a pure translation's "pitch" is its length).
    planar = bool(turning.any()) and \
        bool(np.sqrt(np.mean(dA[turning] ** 2)) < PLANAR_PITCH_FRACTION * scale)
    how = "undetermined" if spread_rad < EXACT_PARALLEL_RAD else "poorly determined"
    head = ("planar motion: every motion turns about (nearly) parallel axes and moves only across "
            "them" if planar else "near-parallel rotation axes")
    text = (f"{head}; the gripper rotation axes spread by only {np.degrees(spread_rad):.2g} deg about "
            f"{where}, so the translation of X along that axis is {how}")
    if by_translation or by_lines:
        parts = [f"translation along {where}", f"rotation about {where} from the rotations alone"]
        why = (f"the motions' screw axes, parallel lines {line_spread:.3g} apart (RMS)" if by_lines
               else "pure translations across the axis")
        text += (f"; the rotation about it is {how} by the rotations and fixed only through {why} "
                 "(methods that solve the rotation first - tsai, park, horaud - cannot use that)")
    else:
        parts = [f"rotation about {where}", f"translation along {where}"]
        text += ", and so is the rotation of X about it"
    notes.append(text + f" - add motions about an axis at least 30 deg from {format_axis(axis)}")
    advice.append(f"add motions about an axis at least 30 deg from {where}")
    return parts, planar, line_spread


def _unit_notes(transA, transB, dA, dB, notes, advice) -> bool:
    """Warn when gripper and camera translations look like different units; True if so."""
    ra, rb = np.sqrt(np.mean(transA ** 2)), np.sqrt(np.mean(transB ** 2))
    if not (ra > 0 and rb > 0):
        return False
    ratio = ra / rb
    # The translations along the screw axes are equal for consistent units (d_A = d_B): their
    # least-squares ratio is the unit factor, when it explains them far better than 1 does.
    k = float(dA @ dB / (dB @ dB)) if len(dB) and dB @ dB > 0 else 1.0
    fits = len(dB) > 1 and k > 0 and \
        np.sqrt(np.mean((dA - k * dB) ** 2)) < 0.2 * np.sqrt(np.mean((dA - dB) ** 2))
    if max(ratio, 1 / ratio) > UNIT_RATIO or (fits and max(k, 1 / k) > 2.0):
        factor = k if fits else ratio
        big, small = ("gripper", "camera") if factor >= 1 else ("camera", "gripper")
        how = "along their rotation axes " if fits else ""
        notes.append(
            f"unit mismatch? the {big} motions translate {how}{max(factor, 1 / factor):.3g} times as "
            f"far as the {small} motions; gripper and camera translations must use the same unit "
            "(metres vs millimetres is a factor of 1000)")
        advice.append("express gripper and camera translations in the same unit")
        return True
    return False


def _robust_bound(x: np.ndarray, floor: float, mads: float = OUTLIER_MADS):
    med = float(np.median(x)) if x.size else 0.0
    mad = 1.4826 * float(np.median(np.abs(x - med))) if x.size else 0.0
    return med, max(med + mads * mad, floor)


def _pitch_mads(m: int) -> float:
    """MADs of the pitch-gap bound for ``m`` motions.

    The largest of ``m`` noise-only gaps grows like ``sqrt(2 ln m)`` noise scales; pitch noise
    is far from identically distributed (the axis error ``~ noise / theta`` times the lever
    ``|t_perp|`` varies by an order of magnitude between motions), so its tail is heavier than
    a Gaussian's.  The bound is therefore ``2.5 sqrt(2 ln m)`` MADs (at least
    ``OUTLIER_MADS``): the Gaussian growth with a margin for that tail
    (``tests/test_diagnose.py`` checks that noise alone raises no outlier alarm).
    """
    return max(OUTLIER_MADS, 2.5 * float(np.sqrt(2.0 * np.log(max(m, 2)))))


def _pose_medians(pairs: np.ndarray, ratio: np.ndarray) -> np.ndarray:
    """Per pose, the median of ``ratio`` over the motions it takes part in (0 for none)."""
    n = int(pairs.max()) + 1
    owner = pairs.T.ravel()                       # every motion once for each of its poses
    value = np.concatenate([ratio, ratio])
    order = np.lexsort((value, owner))
    owner, value = owner[order], value[order]
    start = np.searchsorted(owner, np.arange(n))
    count = np.bincount(owner, minlength=n)
    lo = start + (count - 1) // 2
    hi = start + count // 2
    med = np.zeros(n)
    has = count > 0
    med[has] = 0.5 * (value[lo[has]] + value[hi[has]])
    return med


def _outliers(angle_gap, pitch_gap, use_pitch, scale, pairs, notes, advice):
    """Flag motions whose invariants disagree between A and B; name their poses if known."""
    med, bound = _robust_bound(angle_gap, OUTLIER_MIN_DEG)
    m = len(angle_gap)
    if med > MISMATCH_DEG:
        notes.append(
            f"the gripper and camera rotation angles disagree on most motions (median gap {med:.2g} "
            "deg, which no X can explain): the motions do not correspond - check the pairing of "
            "robot and camera poses (time offset, dropped frames, a shuffled list)")
        advice.append("check that robot and camera poses are paired correctly")
    # Each motion's gaps relative to their bounds: an outlier motion exceeds 1.
    ratio = angle_gap / bound
    pmed, pbound = 0.0, 0.0
    if np.any(use_pitch):
        pmed, pbound = _robust_bound(pitch_gap[use_pitch], PITCH_OUTLIER_MIN_FRACTION * scale,
                                     _pitch_mads(int(use_pitch.sum())))
        # pbound is 0 only when nothing translates (then every pitch gap is 0 as well).
        pitch_ratio = np.divide(pitch_gap, pbound, out=np.zeros_like(pitch_gap),
                                where=use_pitch & (pbound > 0))
        ratio = np.maximum(ratio, pitch_ratio)
    bad = ratio > 1.0
    poses: list[int] = []
    if pairs is not None:
        # A bad pose spoils every motion it takes part in: flag the poses most of whose motions
        # are flagged (with all pairs its n - 1 motions; with consecutive pairs both of its),
        # discounting the motions of poses already flagged, as RANSAC's pose verdict does ...
        verdict = _pose_verdict(pairs, ~bad)
        # ... and the poses whose motions are typically far off even when few of them cross
        # the bound (a translation error of a few noise levels at one station): a good pose's
        # median is not moved by the one motion it shares with a bad pose.
        # A median needs a few motions: with consecutive pairs one noisy motion would lift both
        # of its poses.
        many = np.bincount(pairs.ravel(), minlength=len(verdict)) >= POSE_MEDIAN_MIN_MOTIONS
        verdict |= many & (_pose_medians(pairs, ratio) > POSE_MEDIAN_RATIO)
        poses = [int(p) for p in np.flatnonzero(verdict)]
    if not (np.any(bad) or poses):
        return bad, []
    pitch_part = (f"; or translation-along-axis gap > {pbound:.3g}, median {pmed:.2g}"
                  if np.any(use_pitch) else "")
    bounds = (f"rotation angle gap > {bound:.2g} deg, median {med:.2g} deg{pitch_part}")
    if np.any(bad):
        where = (f"; poses {poses} stand out (most of their motions are flagged, or their motions' "
                 f"typical gap exceeds {POSE_MEDIAN_RATIO:g} of the bound)" if poses else "")
        text = (f"suspected outliers: {int(bad.sum())} of {m} motions have gripper and camera "
                f"screw invariants that disagree beyond noise ({bounds}), which no X can "
                f"explain{where}")
    else:
        text = (f"suspected outliers: the motions of poses {poses} have gripper and camera screw "
                f"invariants that typically disagree by more than {POSE_MEDIAN_RATIO:g} of the "
                f"noise bound ({bounds}), far more than the other poses' motions")
    notes.append(text + f" - check those {'poses' if poses else 'motions'} or calibrate with "
                 "select='ransac'")
    advice.append(f"check or drop {'poses ' + str(poses) if poses else 'the flagged motions'}, or "
                  "calibrate with select='ransac'")
    return bad, poses
