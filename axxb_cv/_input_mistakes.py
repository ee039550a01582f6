"""Which common input mistake explains motions that no X can fit.

A motion and its hand-eye conjugate turn by the same angle (``A = X B X^-1``), so when most of
a recording's motions turn the gripper and the camera by different angles, no X fits: the
answer of any method is arbitrary, and the cause is in the input.  The usual ones are

- rotation vectors in degrees (cv2 wants radians);
- Euler angles (roll, pitch, yaw) passed where rotation vectors are expected;
- robot and camera poses paired out of order: one stream shifted by a pose (a frame dropped at
  the start), reversed, or shuffled;
- the two streams from different recordings.

:func:`inconsistency_note` tries the ones it can test on the rotations it was given (each is a
few batched products on ``1.5 n`` motions, run only after the angles have disagreed) and names
the one that makes the angles agree, or else lists them all.
"""
from __future__ import annotations

import numpy as np

from . import geometry as geo
from ._consistency import GAP_MAX_DEG, Fit, _check_pair_indices, rotation_fit

__all__ = ["INCONSISTENT_PREFIX", "inconsistency_note", "inconsistency_statement",
           "quaternion_order_readings", "rotation_vectors_of"]

#: How every message about motions with disagreeing angles begins.
INCONSISTENT_PREFIX = "the robot's and the camera's motions do not turn by the same angles"

#: Euler conventions tried (scipy's names: lower case extrinsic, upper case intrinsic).
EULER_SEQUENCES = ("xyz", "XYZ", "zyx", "ZYX")
#: Pose shifts between the two streams tried (robot pose i with camera pose i + k).
PAIR_SHIFTS = (1, -1, 2, -2)
#: An alternative explains the data when its gaps' upper quartile is below GAP_MAX_DEG and,
#: relative to the median gripper rotation, below both RELATIVE_GAP_MAX and this fraction of
#: the given reading's.  Relative, because a reading that shrinks every rotation (radians read
#: as degrees) shrinks the gaps with them without making them agree.
_BETTER = 0.2
RELATIVE_GAP_MAX = 0.05


def rotation_vectors_of(R_argument) -> np.ndarray | None:
    """The rotations of a cv2-style argument as an (n, 3) array when they were given as vectors.

    Parameters
    ----------
    R_argument : sequence or ndarray
        As ``cv2.calibrateHandEye`` takes it: per pose a 3x3 matrix or a rotation vector of
        shape (3,), (3, 1) or (1, 3).

    Returns
    -------
    ndarray, shape (n, 3), or None
        None when the rotations are matrices (or not one stackable array).
    """
    try:
        r = np.asarray(R_argument, dtype=float)
    except (TypeError, ValueError):
        return None
    if r.ndim == 2 and r.shape[1] == 3 and r.shape != (3, 3):
        return r
    if r.ndim == 3 and r.shape[1:] in ((3, 1), (1, 3)):
        return r.reshape(len(r), 3)
    return None


def inconsistency_statement(gap_quartile_deg: float, n_motions: int) -> str:
    """The plain statement that no X fits motions whose angle gaps' upper quartile is given."""
    return (f"{INCONSISTENT_PREFIX} (a quarter of {n_motions} motions differ by "
            f"{gap_quartile_deg:.3g} deg or more, where a motion and its hand-eye conjugate turn "
            f"alike and measurement noise gives well under {GAP_MAX_DEG:g} deg), so no X fits "
            "them and this answer is arbitrary")


def _gaps(RG: np.ndarray, RC: np.ndarray) -> tuple[float, float]:
    """The check motions' angle-gap quartile (degrees) and its ratio to their median rotation.

    X does not enter either.
    """
    fit = rotation_fit(RG, RC, np.eye(3), _check_pair_indices(len(RG)))
    return fit.gap_quartile_deg, _relative(fit)


def _relative(fit: Fit) -> float:
    return fit.gap_quartile_deg / max(fit.median_rotation_deg, 1e-9)


def _agrees(gaps, limit) -> bool:
    gap, relative = gaps
    return gap < GAP_MAX_DEG and relative < limit


def _readings(vectors: np.ndarray | None):
    """``(key, rotations)`` for each other reading of one argument's rotation vectors.

    ``key`` is ``("degrees",)`` for rotation vectors in degrees and ``("euler", seq, unit)``
    for Euler angles.
    """
    if vectors is None:
        return
    # scipy's rotations import numpy.ma: only here, after the angles have disagreed.
    from scipy.spatial.transform import Rotation

    yield ("degrees",), Rotation.from_rotvec(vectors, degrees=True).as_matrix()
    for degrees in (False, True):
        for seq in EULER_SEQUENCES:
            yield (("euler", seq, "degrees" if degrees else "radians"),
                   Rotation.from_euler(seq, vectors, degrees=degrees).as_matrix())


def _describe(keys) -> str:
    """Words for readings of one kind: ``rotation vectors in degrees``, or the Euler angles
    of every sequence that explains the data equally (the angle test cannot tell apart
    sequences whose rotations differ by a fixed change of axes)."""
    if keys[0] == ("degrees",):
        return "rotation vectors in degrees"
    seqs = " or ".join(repr(k[1]) for k in keys)
    return f"Euler angles ({seqs}, {keys[0][2]}; scipy's Rotation.from_euler)"


def _best_reading(RG, RC, vectors, limit):
    """The change of reading (of one argument or both alike) that makes the angles agree.

    Returns None, or ``(gap, sides, keys)``: ``sides`` among ``"robot"``, ``"camera"`` and
    ``"both"``, ``keys`` the readings of the best one's kind that explain the data as well
    (within a factor 3 of its relative gap).
    """
    G_readings = list(_readings(vectors[0]))
    C_readings = list(_readings(vectors[1]))
    candidates = [("robot", key, R, RC) for key, R in G_readings]
    candidates += [("camera", key, RG, R) for key, R in C_readings]
    C_by_key = dict(C_readings)
    candidates += [("both", key, R, C_by_key[key]) for key, R in G_readings if key in C_by_key]
    agreeing = []
    for sides, key, R_G, R_C in candidates:
        gaps = _gaps(R_G, R_C)
        if _agrees(gaps, limit):
            agreeing.append((gaps[1], gaps[0], sides, key))
    if not agreeing:
        return None
    agreeing.sort(key=lambda c: c[0])
    relative, gap, sides, key = agreeing[0]
    keys = [k for r, _, s, k in agreeing if s == sides and k[0] == key[0] and k[-1] == key[-1]
            and r <= 3.0 * relative + 1e-12]
    return gap, sides, keys


def _best_shift(RG, RC, limit):
    """The shift (or reversal) of the camera poses against the robot poses that makes the angles agree."""
    n = len(RG)
    best = None
    for k in PAIR_SHIFTS:
        if n - abs(k) < 5:
            continue
        R_G, R_C = (RG[:n - k], RC[k:]) if k > 0 else (RG[-k:], RC[:n + k])
        gaps = _gaps(R_G, R_C)
        if _agrees(gaps, limit) and (best is None or gaps[1] < best[2]):
            best = (gaps[0], k, gaps[1])
    gaps = _gaps(RG, RC[::-1])
    if _agrees(gaps, limit) and (best is None or gaps[1] < best[2]):
        best = (gaps[0], "reversed", gaps[1])
    return best


def inconsistency_note(RG: np.ndarray, RC: np.ndarray, fit: Fit, *, api: str = "cv2",
                       rotation_vectors=(None, None), names=("R_gripper2base", "R_target2cam"),
                       n_motions: int | None = None) -> str:
    """The warning for motions whose rotation angles disagree, naming the cause when one is found.

    Parameters
    ----------
    RG, RC : ndarray, shape (n, 3, 3)
        Rotations of the robot and camera poses as the solver took them.
    fit : Fit
        Their fit (:func:`axxb_cv._consistency.rotation_fit`); ``fit.consistent`` is False.
    api : {"cv2", "pythonic"}
        Which entry point's arguments the message names.
    rotation_vectors : pair of (ndarray (n, 3) or None)
        The robot's and the camera's rotations as the caller gave them, when given as vectors
        (the cv2 façades): then degrees and Euler angles are tried.
    names : pair of str
        The two rotation arguments' names.
    n_motions : int, optional
        Motions the median was taken over (for the message); default ``1.5 n``.

    Returns
    -------
    str
    """
    n = len(RG)
    m = n_motions if n_motions is not None else len(_check_pair_indices(n)[0])
    seen = inconsistency_statement(fit.gap_quartile_deg, m)
    limit = min(RELATIVE_GAP_MAX, _BETTER * _relative(fit))
    reading = _best_reading(RG, RC, rotation_vectors, limit)
    if reading is not None:
        gap, sides, keys = reading
        arguments = {"robot": names[0], "camera": names[1],
                     "both": f"{names[0]} and {names[1]}"}[sides]
        fix = ("convert them to rotation vectors in radians (cv2.Rodrigues takes matrices and "
               "vectors; scipy: Rotation.from_euler(seq, angles).as_rotvec())")
        if keys[0] == ("degrees",):
            fix = "convert them to radians (np.radians)"
        return (f"{seen}; read {arguments} as {_describe(keys)}, they agree (a quarter differ "
                f"by {gap:.2g} deg or more): {fix}")
    shift = _best_shift(RG, RC, limit)
    if shift is not None:
        gap, k, _ = shift
        camera = "the camera poses" if api == "pythonic" else names[1]
        if k == "reversed":
            what = f"{camera} in reverse order"
        else:
            what = (f"robot pose i paired with camera pose i{k:+d}" if k else "")
        return (f"{seen}; with {what} they agree (a quarter differ by {gap:.2g} deg or more): the two "
                "lists are paired out of order - the i-th robot pose and the i-th camera pose "
                "must be taken at the same station (a pose missing or added at one end?)")
    order = ("robot and camera poses paired out of order (the i-th of each must be taken at "
             "the same station), or poses from different recordings")
    if all(v is not None for v in rotation_vectors):
        return (f"{seen} - likely causes: {order} (read as degrees or as Euler angles they do "
                "not agree either)")
    if api == "cv2":
        causes = ("rotation vectors in degrees instead of radians, Euler angles passed as "
                  "rotation vectors, 3x3 matrices that are not the poses' rotations")
    else:
        causes = ("rotations built from degrees as if radians, Euler angles read as rotation "
                  "vectors (or a quaternion's order: scalar first vs last)")
    return f"{seen} - likely causes: {causes}; {order}"


#: The two ways a quaternion's order is mistaken, as the permutation of the library's
#: scalar-first ``(w, x, y, z)`` that undoes it: a file's scalar-first quaternions read as
#: scalar-last give ``(z, w, x, y)``, whose true order is ``q[[1, 2, 3, 0]]``; scalar-last ones
#: read as scalar-first give ``(x, y, z, w)``, undone by ``q[[3, 0, 1, 2]]``.
QUATERNION_ORDERS = (
    ("quaternions written scalar-first (w, x, y, z) and read as scalar-last (x, y, z, w)",
     np.array([1, 2, 3, 0])),
    ("quaternions written scalar-last (x, y, z, w) and read as scalar-first (w, x, y, z)",
     np.array([3, 0, 1, 2])),
)


def quaternion_order_readings(R: np.ndarray):
    """``(description, rotations)``: ``R (n, 3, 3)`` as the other quaternion orders give it.

    A permutation of a quaternion's components keeps every inner product ``|q_i . q_j|``, so
    the motions' rotation angles still agree and only the fit of X shows the mistake; it acts
    on the rotations like an inversion with fixed factors, which the translations (kept as
    they are) tell apart from really inverted poses.
    """
    q = geo.quat_from_matrix(R)
    for what, order in QUATERNION_ORDERS:
        yield what, geo.matrix_from_quat(q[:, order])
