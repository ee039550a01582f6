"""Plain-language warnings about a calibration's data, for ``HandEyeResult.diagnostics``."""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from . import geometry as geo
from ._consistency import (FIT_MIN_DEG, FIT_RATIO, GAP_MAX_DEG, Fit, _check_pair_indices,
                          explain_misfit, rotation_fit)
from ._input_mistakes import (inconsistency_note, inconsistency_statement,
                             quaternion_order_readings, rotation_vectors_of)
from .errors import HandEyeError
from .invariants import relative_invariants
from ._motions import PoseMotions
from ._residuals import dense_row_blocks, motion_residuals
from ._robust_stats import mad_sigma, median, upper_quartile

# Thresholds of the warnings, in the units their messages use.
SMALL_ROTATION_DEG = 10.0      # largest motion rotation below this: rotation poorly determined
PARALLEL_AXES_DEG = 5.0        # axis spread below this: near-degenerate
_PARALLEL_TAN_SQ = math.tan(math.radians(PARALLEL_AXES_DEG)) ** 2
OUTLIER_MIN_DEG = 1.0          # residual must exceed this (and the robust bound) to be flagged
OUTLIER_MADS = 5.0             # robust bound: median + OUTLIER_MADS * 1.4826 * MAD
UNIT_RATIO = 30.0              # gripper vs camera translation scales differing by more
# The camera's length scale from the screw invariants (screw_scale) is reported when it
# differs from 1 by more than UNIT_FACTOR either way, and significantly: |ln lambda| beyond the
# quantile of Student's t with m - 1 degrees of freedom (m motions, whose residuals give the
# noise level, poorly when they are few) at the two-sided tail of UNIT_Z Gaussian standard
# deviations, in standard errors of ln lambda (5.0 for many motions, 12.4 for the 10 of 5
# poses).  On correct units with the noise of OpenCV's test scenes, the simulated UR5 rig and
# four real recordings the estimate stays within 5.5 % of 1; a unit mix-up is a factor of
# 1000, a monocular scale anything.
UNIT_FACTOR = 1.1
UNIT_Z = 5.0
# The cv2 façades run the unit test (the costliest check at 10 poses) only when the
# translations do not close: the RMS change of the target's position in the base frame,
# t_Y = R_G (R_X t_C + t_X) + t_G, over the check motions, beyond this fraction of the robot's
# RMS translation (translation_closure_ratio).  Measured with each method's own X: at most
# 0.06 on four real recordings in their own setup and 0.01 on 180 simulated rigs; at least
# 0.125 with the camera's lengths 1000, 100, 1/100 or 1/1000 times the robot's.  A false
# alarm only costs the unit test's time.
UNIT_SUSPECT_RATIO = 0.1
# Beyond this robust closure ratio, with no unit mismatch to explain it, X does not fit the
# motions' translations.  Measured with Park's X: at most 0.125 on the real recordings (the
# noisiest: camodocal's AR tag taken as the sensor on the gripper) and 0.013 on 60 simulated
# rigs; 0.61 to 1.23 on 10 scenes whose camera translations are the camera's position in the
# target frame (-R^T t) instead of target2cam's.
TRANSLATION_MISFIT_RATIO = 0.4
# Above this relative standard error the screw invariants do not determine the scale (no
# motion translates along its axis), and the RMS comparison of UNIT_RATIO is used instead.
_SCALE_DETERMINED = 0.25
# Motions the scale estimate uses at most (a fixed pseudo-random subsample beyond).  All
# pairs of a recording share its poses: its standard error is counted with at most
# n_poses - 1 independent motions, and 20,000 give the one of 200,000 to 1 % (1,000 poses),
# in a tenth of the time (20 ms against 200 ms).
_SCALE_MAX_MOTIONS = 20_000
# Motions within this of a half turn are left out: the sign of their pitch follows the
# arbitrary sign of the axis there, independently on the two sides.
_SCALE_NEAR_PI = np.deg2rad(10.0)
_MAX_RESIDUAL_MOTIONS = 2_000_000  # beyond this the per-motion outlier check is skipped


class ScaleEstimate(NamedTuple):
    """The camera's length scale relative to the robot's, seen in the motions' invariants.

    Attributes
    ----------
    factor : float
        ``lambda``: the camera's translations are ``lambda`` times what the robot's unit
        gives (1 for consistent units; 1000 for a camera in millimetres and a robot in
        metres).
    std : float
        Its approximate standard error, same unit.
    n_motions : int
        Motions used.
    """

    factor: float
    std: float
    n_motions: int

    @property
    def determined(self) -> bool:
        """Whether the invariants fix the scale: positive, relative standard error <= 25 %."""
        return self.factor > 0 and self.std <= _SCALE_DETERMINED * self.factor


def screw_scale(motions: PoseMotions) -> ScaleEstimate | None:
    """The camera's length scale from the screw invariants, without X: robust, closed form.

    For ``A = X B X^-1`` the translations along the screw axes agree, ``d_A = d_B``
    (:mod:`axxb_cv.invariants`), and a camera that measures ``lambda`` times the robot's lengths
    has ``d_B = lambda d_A``.  With the smooth form ``s = sin(theta / 2) d`` (the scalar dual
    part of the motion's dual quaternion, times ``-2``), which fades out where a motion hardly
    rotates and its axis is noise, ``lambda`` is the L1 regression through the origin of
    ``s_B`` on ``s_A``:

    ``lambda = argmin_l sum_k |s_B,k - l s_A,k|``,

    the median of the ratios ``s_B / s_A`` weighted by ``|s_A|``: a minority of bad poses
    cannot move it.  Its standard error is that of L1 regression with Gaussian errors,
    ``sqrt(pi / 2) sigma / sqrt(sum s_A^2)``, ``sigma`` from the median absolute residual, with
    the motions counted as ``min(m, n_poses - 1)`` independent ones (all pairs of a recording
    share their poses).  Motions within 10 deg of a half turn are left out (their pitch's
    sign is arbitrary there).

    Parameters
    ----------
    motions : PoseMotions
        Any pair set; beyond 20,000 motions a fixed pseudo-random subsample is used.

    Returns
    -------
    ScaleEstimate or None
        None when fewer than 3 motions rotate and translate along their axes.
    """
    i, j = _scale_pairs(motions)
    # A_ij = inv(G_j) G_i; B_ij = C_j inv(C_i) is conjugate to inv(C_i) C_j, so both are
    # motions inv(T1) T2 of relative_invariants.
    angle_A, _, s_A = relative_invariants(motions.qG[j], motions.tG[j], motions.qG[i], motions.tG[i])
    angle_B, _, s_B = relative_invariants(motions.qC[i], motions.tC[i], motions.qC[j], motions.tC[j])
    keep = (np.maximum(angle_A, angle_B) < np.pi - _SCALE_NEAR_PI) & (s_A != 0.0)
    s_A, s_B = s_A[keep], s_B[keep]
    m = len(s_A)
    if m < 3:
        return None
    ratio = s_B / s_A
    weight = np.abs(s_A)
    order = np.argsort(ratio)
    cumulative = np.cumsum(weight[order])
    factor = float(ratio[order][np.searchsorted(cumulative, 0.5 * cumulative[-1])])
    sigma = mad_sigma(s_B - factor * s_A)
    independent = min(m, max(motions.n_poses - 1, 1))
    std = np.sqrt(0.5 * np.pi) * sigma / np.sqrt(float(s_A @ s_A)) * np.sqrt(m / independent)
    return ScaleEstimate(factor, float(std), m)


def _critical_ratio(m: int) -> float:
    """Standard errors a deviation must exceed: Student's t quantile with ``m - 1`` degrees of
    freedom at the two-sided tail probability of :data:`UNIT_Z` Gaussian standard deviations."""
    from scipy.special import stdtrit
    tail = math.erfc(UNIT_Z / math.sqrt(2.0))
    return float(stdtrit(max(m - 1, 1), 1.0 - 0.5 * tail))


def _scale_pairs(motions: PoseMotions):
    """Pose indices ``(i, j)`` of the motions :func:`screw_scale` uses (all, or a fixed subsample)."""
    pairs = motions.pairs
    if pairs.n_pairs <= _SCALE_MAX_MOTIONS:
        ij = pairs.index_pairs()
        return ij[:, 0], ij[:, 1]
    rng = np.random.default_rng(0)      # fixed: the same motions give the same estimate
    if pairs.dense:
        n = motions.n_poses
        i = rng.integers(0, n, size=_SCALE_MAX_MOTIONS)
        j = (i + rng.integers(1, n, size=_SCALE_MAX_MOTIONS)) % n
        return np.minimum(i, j), np.maximum(i, j)
    keep = rng.choice(pairs.n_pairs, size=_SCALE_MAX_MOTIONS, replace=False)
    return pairs.i[keep], pairs.j[keep]


def _unit_notes(motions: PoseMotions, K: int) -> list[str]:
    """A unit or scale mismatch between gripper and camera translations, with the factor.

    From the screw invariants (:func:`screw_scale`) when they show a factor beyond
    :data:`UNIT_FACTOR`, significantly; else from the RMS motion translations, which differ by
    the lever arms of the rotations as well and so are only trusted beyond a factor of
    :data:`UNIT_RATIO` (what is left to say with very few motions, or none that translates
    along its axis).
    """
    estimate = screw_scale(motions)
    if estimate is not None and estimate.determined:
        lam, std = estimate.factor, estimate.std
        if max(lam, 1.0 / lam) < UNIT_FACTOR:
            return []
        # In log scale, so that a factor and its inverse are judged alike.
        if abs(math.log(lam)) < _critical_ratio(estimate.n_motions) * std / lam:
            return _rms_unit_notes(motions, K)
        return [
            f"unit mismatch? the camera measures lengths {lam:.3g} times the gripper's (+- {std:.2g}: "
            "the motions' translations along their screw axes, equal for consistent units, differ "
            f"by that factor; weighted median of {estimate.n_motions} motions): express gripper and "
            "camera translations in the same unit (metres vs millimetres is a factor of 1000), or, "
            "for a sensor whose scale is unknown (monocular visual odometry, structure from "
            "motion), pass estimate_scale=True (methods andreff, maximum_likelihood) to estimate it"
        ]
    return _rms_unit_notes(motions, K)


def _rms_unit_notes(motions: PoseMotions, K: int) -> list[str]:
    """The unit note from the RMS motion translations alone (beyond :data:`UNIT_RATIO`)."""
    # RMS motion translations: |t_A,ij| = |t_Gi - t_Gj| and |t_B,ij| = |u_j - u_i| (the
    # rotations in front keep lengths), so only per-pose positions enter.
    ra = np.sqrt(_pair_square_sum(motions, motions.tG) / K)
    rb = np.sqrt(_pair_square_sum(motions, motions.u) / K)
    if ra > 0 and rb > 0 and max(ra / rb, rb / ra) > UNIT_RATIO:
        return [
            f"unit mismatch? the gripper motions translate {ra / rb:.3g} times as far as the "
            "camera motions (RMS); gripper and camera translations must use the same unit "
            "(metres vs millimetres is a factor of 1000)"
        ]
    return []


def axis_spread(S: np.ndarray):
    """Spread of rotation axes about their dominant direction, from their scatter matrix.

    Parameters
    ----------
    S : ndarray, shape (3, 3)
        ``sum_k sin^2(theta_k / 2) n_k n_k^T`` (the scatter of the quaternion vector parts).

    Returns
    -------
    spread : float
        ``atan(sqrt(l2 / l1))`` in radians for the eigenvalues ``l1 >= l2 >= l3``: the RMS angle
        of the axes from the dominant one (two equally weighted axes at an angle ``alpha`` give
        ``alpha / 2``); 0 when nothing rotates.
    axis : ndarray, shape (3,)
        The dominant direction (unit; sign chosen with its largest component positive, so that
        the same data always names the same vector).
    """
    lam, V = np.linalg.eigh(S)
    axis = V[:, 2]
    axis = axis if axis[np.argmax(np.abs(axis))] > 0 else -axis
    if not lam[2] > 0:
        return 0.0, axis
    return float(np.arctan(np.sqrt(max(lam[1], 0.0) / lam[2]))), axis


def format_axis(axis) -> str:
    """``(0.00, 0.00, 1.00)``: a direction as the warnings print it (2 decimals, no -0.00)."""
    a = np.asarray(axis, dtype=float) + 0.0
    return "(" + ", ".join(f"{v:.2f}" if abs(v) >= 0.005 else "0.00" for v in a) + ")"


def motion_diagnostics(motions: PoseMotions, X: np.ndarray, method: str, *,
                       residuals=None) -> list[str]:
    """Warnings about small rotations, near-parallel axes, outliers and units.

    The unit note names the factor between the camera's and the gripper's lengths that the
    motions' screw invariants show (:func:`screw_scale`), when it is clearly not 1.

    Parameters
    ----------
    motions : PoseMotions
    X : ndarray, shape (4, 4)
        The calibrated transform, input length unit.
    method : str
    residuals : callable, optional
        Returns what ``motion_residuals(motions, X)`` returns
        (:func:`axxb_cv._residuals.motion_residuals`).  :func:`~axxb_cv._api.calibrate_hand_eye`
        passes its result's cached residuals, so that the per-motion residuals, the costliest
        part for millions of motions, are computed once for the fit check and the result.
        Default: computed here.

    Returns
    -------
    list of str
        Empty when nothing looks wrong.
    """
    notes: list[str] = []
    K = max(motions.n_motions, 1)
    SA, _ = motions.axis_scatter()
    check_residuals = motions.n_motions <= _MAX_RESIDUAL_MOTIONS
    if check_residuals:
        # One pass over the pairs gives the angle gaps of both residual checks (up to 2
        # million values) and, from the same inner products, the largest rotation.
        gap, smallest = _angle_gaps_deg(motions)
        largest = _rotation_deg(smallest)
    else:
        largest = _largest_rotation_deg(motions)
    notes.extend(_small_rotation_notes(largest))
    notes.extend(_parallel_axes_notes(SA))
    inconsistent = _inconsistency_notes(gap) if check_residuals else []
    if inconsistent:
        # Units, outliers and misfit mean nothing when most motions disagree.
        return notes + inconsistent
    notes.extend(_unit_notes(motions, K))
    if check_residuals:
        notes.extend(_outlier_notes(motions, gap))
        rot, _ = residuals() if residuals is not None else motion_residuals(motions, X)
        notes.extend(_fit_notes(rot, gap))
    return notes


def _small_rotation_notes(largest: float) -> list[str]:
    """The note for a largest gripper rotation (degrees) below :data:`SMALL_ROTATION_DEG`."""
    if largest >= SMALL_ROTATION_DEG:
        return []
    return [
        f"small rotations: the largest gripper rotation between poses is {largest:.2g} deg; "
        f"the rotation of X is poorly determined below about {SMALL_ROTATION_DEG:g} deg - "
        "rotate the gripper by 30 deg or more between poses"
    ]


def _parallel_axes_notes(SA: np.ndarray) -> list[str]:
    """The note for gripper rotation axes (scatter ``SA``) within :data:`PARALLEL_AXES_DEG`."""
    # Without the eigen-decomposition when the invariants already rule the note out: with
    # l1 >= l2 >= l3, the sum of the principal 2x2 minors is at most 3 l1 l2 and l1 is at most
    # the trace, so l2 / l1 >= minors / (3 trace^2).
    (a, b, c), (_, d, e), (_, _, f) = SA.tolist()
    trace, minors = a + d + f, a * d - b * b + a * f - c * c + d * f - e * e
    if trace > 0 and minors >= 3.0 * trace * trace * _PARALLEL_TAN_SQ:
        return []
    spread_rad, axis = axis_spread(SA)
    spread = np.degrees(spread_rad)
    if spread >= PARALLEL_AXES_DEG:
        return []
    where = format_axis(axis)
    return [
        f"near-parallel rotation axes: the gripper rotation axes spread by only about "
        f"{spread:.2g} deg about {where} (gripper frame), so the rotation about that axis and "
        f"the translation along it are poorly determined - add motions about an axis at "
        f"least 30 deg from {where}"
    ]


def _inconsistency_notes(gap: np.ndarray) -> list[str]:
    """The note for motions a quarter of which differ in angle by over :data:`GAP_MAX_DEG`.

    The plain statement; :func:`probable_cause` replaces it by the cause when one is found.
    """
    if gap.size == 0:
        return []
    quartile = upper_quartile(gap)
    if not quartile > GAP_MAX_DEG:
        return []
    return [
        f"{inconsistency_statement(quartile, gap.size)} - check the rotations' unit (radians) and "
        "form (not Euler angles), and that the i-th robot pose and the i-th camera pose were "
        "taken at the same station"
    ]


def probable_cause(G: np.ndarray, C: np.ndarray, X: np.ndarray, method: str, *,
                   api: str = "pythonic", setup: str = "eye_in_hand",
                   rotation_vectors=(None, None), names=("R_gripper2base", "R_target2cam"),
                   fit: Fit | None = None, misfit_note=None,
                   robot_inverted: bool = False) -> str | None:
    """What is wrong when X does not explain the motions, with its probable cause; None if it does.

    Motions whose rotation angles disagree (no X can fit them) are explained by
    :func:`axxb_cv._input_mistakes.inconsistency_note`; consistent angles that X does not fit
    by :func:`axxb_cv._consistency.explain_misfit` (inverted poses, the eye-to-hand convention,
    Tsai's singular point).

    Parameters
    ----------
    G, C : ndarray, shape (n, 4, 4)
        The poses as the solver took them.
    X : ndarray, shape (4, 4)
    method : str
    api : {"cv2", "pythonic"}
    setup : str
    rotation_vectors, names
        As :func:`~axxb_cv._input_mistakes.inconsistency_note` takes them.
    fit : Fit, optional
        ``rotation_fit`` of the check motions, when the caller has it.
    misfit_note : callable, optional
        Returns the explanation of consistent motions that X does not fit (str or None), for
        an entry point with other unknowns (robot-world's X and Z); default
        :func:`~axxb_cv._consistency.explain_misfit`.
    robot_inverted : bool, default False
        Whether the caller's robot poses are the inverse of ``G`` (the pythonic entry's
        eye-to-hand, robot-world's base2gripper), so that their quaternions are re-read there.

    Returns
    -------
    str or None
    """
    if len(G) < 3:
        return None
    if fit is None:
        fit = rotation_fit(G[:, :3, :3], C[:, :3, :3], X[:3, :3], _check_pair_indices(len(G)))
    if not fit.consistent:
        return inconsistency_note(G[:, :3, :3], C[:, :3, :3], fit, api=api,
                                  rotation_vectors=rotation_vectors, names=names)
    if fit.fits:
        return None
    order = _quaternion_order_note(G, C, fit, names, robot_inverted)
    if order is not None:
        return order
    if misfit_note is not None:
        return misfit_note()
    return explain_misfit(G, C, X, method, api=api, setup=setup)


def _quaternion_order_note(G, C, fit: Fit, names, robot_inverted: bool = False) -> str | None:
    """The misfit explained by one side's quaternions read in the wrong order, if it is.

    Each side's rotations re-read in the other orders (:func:`axxb_cv._input_mistakes.
    quaternion_order_readings`); the reading explains the data when Park's X then fits the
    rotations and the translations close (:func:`translation_closure_ratio`).
    """
    from .solvers import solve  # the solvers' registry is filled lazily

    pairs = _check_pair_indices(len(G))
    for side, name in ((0, names[0]), (1, names[1])):
        # The rotations as the caller gave them: their quaternions are the ones misread.
        inverted = side == 0 and robot_inverted
        T = (geo.se3_inverse(G) if inverted else G) if side == 0 else C
        for what, R in quaternion_order_readings(T[:, :3, :3]):
            T2 = T.copy()
            T2[:, :3, :3] = R
            if inverted:
                T2 = geo.se3_inverse(T2)
            G2, C2 = (T2, C) if side == 0 else (G, T2)
            try:
                X2 = solve(PoseMotions(G2, C2, np.stack(pairs, axis=1)), "park")
            except HandEyeError:
                continue
            alt = rotation_fit(G2[:, :3, :3], C2[:, :3, :3], X2[:3, :3], pairs)
            if not alt.fits:
                continue
            _, robust = translation_closure_ratio(G2[:, :3, :3], G2[:, :3, 3], C2[:, :3, :3],
                                                  C2[:, :3, 3], X2, pairs)
            if robust < TRANSLATION_MISFIT_RATIO:
                return (f"X does not fit the motions: RMS rotation residual "
                        f"{fit.rms_residual_deg:.3g} deg, while the motions' own angle consistency "
                        f"is {fit.angle_consistency_deg:.2g} deg RMS; with the rotations of {name} "
                        f"taken as {what} it does (RMS rotation residual "
                        f"{alt.rms_residual_deg:.2g} deg), and the translations close: reorder "
                        "those quaternions (scipy's Rotation.from_quat takes (x, y, z, w), and "
                        "(w, x, y, z) with scalar_first=True)")
    return None


def translation_closure_ratio(RG: np.ndarray, tG: np.ndarray, RC: np.ndarray, tC: np.ndarray,
                              X: np.ndarray, pairs) -> tuple[float, float]:
    """How far the target's position in the base frame moves, relative to the robot's moves.

    With ``G_i X C_i = Y`` the position ``t_Y = R_G (R_X t_C + t_X) + t_G`` is the same at
    every station.  Over the motions ``pairs``, the change of ``t_Y`` against the change of
    ``t_G``: as the ratio of their RMS, and robustly, as the square root of the ratio of the
    medians of their squares (which a bad pose or two does not move).  Noise gives a few per
    cent; lengths in different units, or translations that are not the poses' own, make it
    order one.

    Parameters
    ----------
    RG, RC : ndarray, shape (n, 3, 3)
    tG, tC : ndarray, shape (n, 3)
        The poses as the solver took them, input unit.
    X : ndarray, shape (4, 4)
    pairs : tuple of two (m,) int arrays

    Returns
    -------
    rms, robust : float
        ``inf`` when the robot does not translate.
    """
    sY, sG = _closure_squares(RG, tG, RC, tC, X, pairs)
    return _rms_ratio(sY, sG), _median_ratio(sY, sG)


def _closure_squares(RG, tG, RC, tC, X, pairs):
    """``|t_Yi - t_Yj|^2`` and ``|t_Gi - t_Gj|^2`` over the motions ``pairs`` (see above)."""
    i, j = pairs
    tY = np.matmul(RG, (tC.dot(X[:3, :3].T) + X[:3, 3])[:, :, None])[:, :, 0] + tG
    dY = tY[i] - tY[j]
    dG = tG[i] - tG[j]
    return (dY * dY).sum(axis=1), (dG * dG).sum(axis=1)


def _rms_ratio(sY: np.ndarray, sG: np.ndarray) -> float:
    moved = float(sG.sum())
    return math.sqrt(float(sY.sum()) / moved) if moved > 0 else math.inf


def _median_ratio(sY: np.ndarray, sG: np.ndarray) -> float:
    typical = median(sG)
    return math.sqrt(median(sY) / typical) if typical > 0 else math.inf


def quick_diagnostics(motions: PoseMotions, tG: np.ndarray, tC: np.ndarray, X: np.ndarray,
                      method: str, *, fit: Fit | None = None) -> list[str]:
    """The data notes of the cv2 façades: small rotations, near-parallel axes and units.

    What :func:`motion_diagnostics` says about these, at a fraction of its cost (a 10-pose
    ``calibrateHandEye`` must stay near OpenCV's time): the largest rotation from the check
    motions (confirmed over all pairs only when small), the axis spread from per-pose sums,
    and the unit test only when the translations do not close
    (:func:`translation_closure_ratio` beyond :data:`UNIT_SUSPECT_RATIO`).  The misfit and
    its cause are :func:`probable_cause`'s.

    Parameters
    ----------
    motions : PoseMotions
        The poses as the solver took them (``motions.RG``, ``motions.RC``).
    tG, tC : ndarray, shape (n, 3)
        Their translations, input unit.
    X : ndarray, shape (4, 4)
    method : str
    fit : Fit, optional
        ``rotation_fit`` of the check motions, when the caller has it.

    Returns
    -------
    list of str
    """
    n = motions.n_poses
    pairs = _check_pair_indices(n)
    if fit is None:
        fit = rotation_fit(motions.RG, motions.RC, X[:3, :3], pairs)
    notes: list[str] = []
    largest = fit.largest_rotation_deg
    if largest < SMALL_ROTATION_DEG:
        largest = _largest_rotation_deg(motions)
    notes.extend(_small_rotation_notes(largest))
    notes.extend(_parallel_axes_notes(motions.axis_scatter()[0]))
    if fit.consistent and fit.fits:
        notes.extend(translation_notes(motions, tG, tC, X))
    return notes


def translation_notes(motions: PoseMotions, tG: np.ndarray, tC: np.ndarray, X: np.ndarray, *,
                      units: bool = True) -> list[str]:
    """Notes on translations that do not close: a unit mismatch, or else a translation misfit.

    :func:`translation_closure_ratio` on the check motions; beyond :data:`UNIT_SUSPECT_RATIO`
    (RMS) the unit test (:func:`_unit_notes`) runs, and beyond :data:`TRANSLATION_MISFIT_RATIO`
    (robust) without a unit mismatch the misfit is said, with its usual causes.

    Parameters
    ----------
    motions : PoseMotions
        The poses as the solver took them.
    tG, tC : ndarray, shape (n, 3)
        Their translations, in one unit (the camera's divided by an estimated scale).
    X : ndarray, shape (4, 4)
    units : bool, default True
        False when the caller has run the unit test already.

    Returns
    -------
    list of str
    """
    sY, sG = _closure_squares(motions.RG, tG, motions.RC, tC, X,
                              _check_pair_indices(motions.n_poses))
    ratio = _rms_ratio(sY, sG)
    if not ratio > UNIT_SUSPECT_RATIO:
        return []
    robust = _median_ratio(sY, sG)
    unit = _unit_notes(motions, max(motions.n_motions, 1)) if units else []
    if unit or not robust > TRANSLATION_MISFIT_RATIO:
        return unit
    return [
        f"X does not fit the motions' translations: the target's position G_i X C_i, the same at "
        f"every station for the right X, moves by {robust:.0%} of the robot's translation "
        "between stations (median), where noise gives a few per cent - check that the camera's "
        "translation is target2cam's (the target's origin in the camera frame, not the camera's "
        "position in the target frame, -R^T t), that robot and camera translations use one "
        "unit, and that each robot pose is paired with the camera pose of its station"
    ]


def check_answer(motions: PoseMotions, tG: np.ndarray, tC: np.ndarray, X: np.ndarray,
                 method: str, *, api: str = "cv2", setup: str = "eye_in_hand",
                 rotation_arguments=(None, None), names=("R_gripper2base", "R_target2cam"),
                 data_notes: bool = True, misfit_note=None,
                 robot_inverted: bool = False) -> list[str]:
    """Everything a cv2 façade can tell is wrong with its answer X, at little cost.

    :func:`quick_diagnostics` (small rotations, near-parallel axes, units), then, when X does
    not explain the motions, :func:`probable_cause`.  The rotation-angle fit of the check
    motions is computed once for both.

    Parameters
    ----------
    motions : PoseMotions
        The poses as the solver took them.
    tG, tC : ndarray, shape (n, 3)
        Their translations, input unit.
    X : ndarray, shape (4, 4)
    method : str
    api, setup : str
        As :func:`probable_cause` takes them.
    rotation_arguments : pair
        The robot's and the camera's rotation arguments as the caller passed them: when they
        are rotation vectors and the angles disagree, degrees and Euler angles are tried
        (:func:`axxb_cv._input_mistakes.rotation_vectors_of`).
    names : pair of str
        The two rotation arguments' names, for the messages.
    data_notes : bool, default True
        False leaves out the small-rotation and parallel-axis notes (for a method that has
        raised on them already).
    misfit_note : callable, optional
    robot_inverted : bool, default False
        As :func:`probable_cause` takes them.

    Returns
    -------
    list of str
        Empty for a right call.
    """
    fit = rotation_fit(motions.RG, motions.RC, X[:3, :3], _check_pair_indices(motions.n_poses))
    notes = quick_diagnostics(motions, tG, tC, X, method, fit=fit)
    if not data_notes:
        notes = [line for line in notes if line.startswith("unit mismatch")]
    if fit.consistent and fit.fits:
        return notes
    vectors = ((rotation_vectors_of(rotation_arguments[0]), rotation_vectors_of(rotation_arguments[1]))
               if not fit.consistent else (None, None))
    G = geo.make_transform(motions.RG, tG)
    C = geo.make_transform(motions.RC, tC)
    cause = probable_cause(G, C, X, method, api=api, setup=setup, rotation_vectors=vectors,
                           names=names, fit=fit, misfit_note=misfit_note,
                           robot_inverted=robot_inverted)
    return notes + ([cause] if cause else [])


def failure_notes(motions: PoseMotions, tG: np.ndarray, tC: np.ndarray, *, api: str = "cv2",
                  setup: str = "eye_in_hand", rotation_arguments=(None, None),
                  names=("R_gripper2base", "R_target2cam")) -> list[str]:
    """:func:`check_answer` for a method that raised: judged on Park's X ([] if Park fails too).

    Only what the error cannot know is kept: units and the probable cause of a misfit.
    """
    from .solvers import solve  # the solvers' registry is filled lazily

    try:
        X = solve(motions, "park")
    except HandEyeError:
        return []
    return check_answer(motions, tG, tC, X, "park", api=api, setup=setup,
                        rotation_arguments=rotation_arguments, names=names, data_notes=False)


def _pair_square_sum(motions: PoseMotions, x: np.ndarray) -> float:
    """``sum_{(i, j)} |x_i - x_j|^2`` over the motions' pairs, for per-pose vectors ``x (n, 3)``.

    Over all pairs ``i < j`` it is ``n sum_i |x_i - mean|^2``; a pair list gathers the
    differences in chunks.
    """
    pairs = motions.pairs
    if pairs.dense:
        d = x - x.mean(axis=0)
        return float(pairs.n_poses * np.einsum("nc,nc->", d, d))
    total = 0.0
    step = 1 << 16
    for s in range(0, pairs.n_pairs, step):
        d = x[pairs.i[s:s + step]] - x[pairs.j[s:s + step]]
        total += float(np.einsum("mc,mc->", d, d))
    return total


def _half_angle_gap(wa: np.ndarray, wb: np.ndarray) -> np.ndarray:
    """``arccos(wa) - arccos(wb)`` for ``wa, wb`` in [0, 1], as one ``arcsin``.

    Both angles are in [0, pi/2], so their difference is too, where ``sin`` is invertible:
    ``sin(a - b) = wb sqrt(1 - wa^2) - wa sqrt(1 - wb^2)`` (``1 - w^2`` as ``(1 - w)(1 + w)``,
    exact near ``w = 1``).  One ``arcsin`` costs a third of two ``arccos``.
    """
    wa = np.minimum(wa, 1.0)
    wb = np.minimum(wb, 1.0)
    sa = np.sqrt((1.0 - wa) * (1.0 + wa))
    sb = np.sqrt((1.0 - wb) * (1.0 + wb))
    return np.arcsin(np.clip(wb * sa - wa * sb, -1.0, 1.0))


def _angle_gaps_deg(motions: PoseMotions):
    """``|theta_A - theta_B|`` per motion (pair order, degrees) and the smallest ``cos(theta_A / 2)``.

    ``A = X B X^-1`` keeps the rotation angle, so this residual does not depend on X (nor on
    the method): a bad pose shows even when it has pulled the solution towards itself.
    ``cos(theta / 2) = |q_j . q_i|``: for all pairs a block of Gram-matrix rows at a time
    (BLAS), for a pair list by gathering.

    Returns
    -------
    gap : ndarray, shape (n_motions,)
    smallest : float
        ``min |q_Gj . q_Gi|`` over the pairs (1 without pairs), for :func:`_rotation_deg`.
    """
    qG, qC = motions.qG, motions.qC
    if not motions.pairs.dense:
        i, j = motions.pairs.i, motions.pairs.j
        wa = np.abs(np.einsum("md,md->m", qG[j], qG[i]))
        wb = np.abs(np.einsum("md,md->m", qC[j], qC[i]))
        return np.degrees(2.0 * np.abs(_half_angle_gap(wa, wb))), float(wa.min(initial=1.0))
    out = np.empty(motions.n_motions)
    smallest, s = 1.0, 0
    for i0, i1, keep in dense_row_blocks(motions.n_poses):
        wa = np.abs(qG[i0:i1] @ qG[i0 + 1:].T)[keep]
        wb = np.abs(qC[i0:i1] @ qC[i0 + 1:].T)[keep]
        smallest = min(smallest, float(wa.min()))
        gap = out[s:s + len(wa)]
        np.abs(_half_angle_gap(wa, wb), out=gap)
        gap *= 2.0
        np.degrees(gap, out=gap)
        s += len(wa)
    return out, smallest


def _fit_notes(rot: np.ndarray, gap: np.ndarray) -> list[str]:
    """Flag an X that explains the motions far worse than their own consistency allows.

    ``rot`` are X's rotation residuals per motion (degrees).  The angle gaps measure the
    data's noise without X; rotation residuals many times larger mean X is wrong as a whole -
    typically the setup (eye-in-hand vs eye-to-hand) or an inverted pose convention, which
    leaves every rotation angle unchanged.
    """
    rms = float(np.sqrt(np.mean(rot * rot)))
    noise = float(np.sqrt(np.mean(gap * gap)))
    if rms > max(FIT_RATIO * noise, FIT_MIN_DEG):
        return [
            f"X does not fit the motions: RMS rotation residual {rms:.3g} deg, while the motions' "
            f"own angle consistency is {noise:.2g} deg RMS - check the setup (eye_in_hand vs "
            "eye_to_hand) and that the poses are gripper2base and target2cam, not their inverses"
        ]
    return []


def _outlier_notes(motions: PoseMotions, gap: np.ndarray) -> list[str]:
    """Flag motions whose gripper and camera rotation angles disagree (see _angle_gaps_deg)."""
    if gap.size == 0 or float(gap.max()) <= OUTLIER_MIN_DEG:
        return []           # the bound is at least OUTLIER_MIN_DEG: no need for the medians
    med = median(gap)
    mad = mad_sigma(gap, med)
    bound = max(med + OUTLIER_MADS * mad, OUTLIER_MIN_DEG)
    bad = gap > bound
    if not np.any(bad):
        return []
    # The pair indices only now, and only of the flagged motions' rows.
    pairs = motions.pairs.index_pairs()[bad]
    counts = np.bincount(pairs.ravel(), minlength=motions.n_poses)
    # A bad pose spoils every motion it takes part in: report poses in most flagged motions.
    order = np.argsort(counts)[::-1]
    worst = [int(p) for p in order[:3] if counts[p] >= max(2, 0.5 * counts[order[0]])]
    involved = np.flatnonzero(counts)
    if not worst and (len(involved) <= 8 or bad.sum() <= 0.05 * len(gap)):
        # A few motions (or a small share of them): name their poses.
        worst = [int(p) for p in involved[np.argsort(counts[involved])[::-1]][:8]]
    seen = (f"suspected outliers: {int(bad.sum())} of {len(gap)} motions rotate the gripper and "
            f"the camera by angles that differ by more than {bound:.2g} deg (median {med:.2g} "
            "deg), which no X can explain")
    if not worst:
        # No pose stands out: the bad motions spread over the recording.
        return [f"{seen}; no pose stands out (they involve {len(involved)} of "
                f"{motions.n_poses} poses) - check that the robot and camera poses are paired "
                "in order, one station each"]
    return [f"{seen}; poses {worst} take part in most of them - check those poses"]


def _largest_rotation_deg(motions: PoseMotions) -> float:
    """Largest gripper rotation angle over the motions, in degrees."""
    pairs = motions.pairs
    if pairs.dense:
        # The largest relative rotation: smallest |q_j . q_i| over all pairs, in blocks.
        q = motions.qG
        smallest = 1.0
        step = 2048
        for s in range(0, len(q), step):
            g = np.abs(q[s:s + step] @ q.T)
            smallest = min(smallest, float(g.min()))
    else:
        smallest = float(np.abs(np.einsum("md,md->m", motions.qG[pairs.j], motions.qG[pairs.i])).min())
    return _rotation_deg(smallest)


def _rotation_deg(smallest: float) -> float:
    """The rotation angle (degrees) of a relative quaternion with scalar part ``smallest``."""
    return float(np.degrees(2.0 * np.arccos(min(smallest, 1.0))))
