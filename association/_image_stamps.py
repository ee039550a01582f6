"""Images with time stamps, paired with a robot pose stream: :func:`match_images`.

A camera that is triggered by the robot gives one image per robot station, in order; a
free-running one gives images at its own times, and the robot logs its pose at its own rate.
Then each image needs the robot pose *at its time*: the robot stream interpolated there
(SLERP for the rotation, linear for the translation: :meth:`PoseStream.interpolate`, which
never extrapolates and leaves the stream's gaps as gaps).

The two clocks may differ by a fixed offset.  The convention is
:func:`axxb_cv.association.realign`'s ``delta``: the image stamped ``t`` was taken at robot
time ``t + time_offset``.

Stamps files (:func:`read_image_stamps`), one line per image, comma-separated, with or
without a header line, ``#`` comments and blank lines ignored:

- ``filename,t``: the image's file name (its base name is compared) and its time;
- ``t``: the time alone, one line per image in the images' order.

When the offset is not known, :func:`estimate_image_time_offset` estimates it "as for
streams": the board poses of the views (PnP, no robot poses needed) form an eye stream at
the image stamps, and :func:`axxb_cv.association.estimate_time_offset` aligns the screw
invariants of its motions (rotation angle, pitch) with the robot's, which do not depend on
X.  That needs a camera that runs freely while the robot moves (a video, 10-30 Hz): a set of
stills taken at robot stations, the robot at rest at each image, carries no timing at all
(every offset that keeps each image inside its station's rest fits equally), and is refused.
"""
from __future__ import annotations

import os
from typing import Sequence

import numpy as np

from axxb_cv import geometry as geo
from axxb_cv.errors import DegenerateMotionError, InvalidInputError
from axxb_cv.streams import PoseStream

from ._io import PoseFileError, _read_utf8
from .options import cli_only, hinted, library_only, message_of
from ._time_offset import TimeOffset, estimate_time_offset

__all__ = ["match_images", "read_image_stamps", "stamps_for_images", "estimate_image_time_offset",
           "MIN_OFFSET_VIEWS"]

#: Fewer usable views than this give no offset: the refinement of
#: :func:`~axxb_cv.association.estimate_time_offset` needs at least 10 eye motions, and a
#: window spans 8 eye periods, so a few dozen frames are the least a recording can have.
MIN_OFFSET_VIEWS = 30
#: A robot stream sampled more sparsely than this (median period, seconds) is poses at
#: stations, not a log of the motion: the frames' motions cannot be timed against it (its
#: interpolation between stations is no motion the robot made).  Robot logs run at 50 Hz or more.
_MAX_ROBOT_PERIOD = 0.2
#: Half the span (seconds) over which the robot's motion around each image is measured to
#: tell a still (robot at rest) from a frame of a moving robot: short against a station's
#: rest (about a second or more), long against the robot's sampling period.
_REST_HALF_SPAN = 0.1
#: The robot is taken to be at rest at an image when its motion over the span is below this
#: fraction of its typical motion over such spans while it moves (the 90th percentile over
#: the stream): stills show the robot's noise there, video frames its motion.
_REST_FRACTION = 0.1
#: What every refusal of :func:`estimate_image_time_offset` ends with.
_PASS_OFFSET = hinted("; the offset between the image and robot clocks cannot be estimated from such data: "
                      "give it instead (", cli_only("--time-offset SECONDS"),
                      library_only("the time_offset of match_images"), ")")


def _refusal(*parts) -> DegenerateMotionError:
    return DegenerateMotionError(hinted(*parts, _PASS_OFFSET))


def _source(image, k: int) -> str:
    if isinstance(image, (str, os.PathLike)):
        return os.fspath(image)
    # A Detection names its image: the pairing's reasons then name the file, not a position.
    source = getattr(image, "source", None)
    return source if isinstance(source, str) else f"images[{k}]"


def match_images(image_paths: Sequence, image_times, robot_stream: PoseStream,
                 time_offset: float = 0.0):
    """Pair each image with the robot pose interpolated at its time.

    Parameters
    ----------
    image_paths : sequence
        The images (paths, or anything :func:`axxb_cv.vision.calibrate_hand_eye_from_images`
        takes as one image), ``m`` of them.
    image_times : array_like, shape (m,)
        Each image's time stamp, seconds on the image clock.
    robot_stream : PoseStream
        gripper2base poses on the robot clock (:func:`axxb_cv.association.read_poses`).
    time_offset : float
        The image stamped ``t`` was taken at robot time ``t + time_offset`` (seconds).

    Returns
    -------
    paths : list
        The images that could be paired, in the input order.
    T_gripper2base : ndarray, shape (len(paths), 4, 4)
        Their robot poses.
    left_out : list of dict
        ``{"index", "source", "reason"}`` for each image whose time (plus the offset) falls
        outside the robot stream or in one of its gaps: extrapolating a robot pose would
        pair the image with a pose the robot may never have had.

    Raises
    ------
    InvalidInputError
        When the counts differ, a time or the offset is not finite.
    """
    images = list(image_paths)
    t = np.asarray(image_times, dtype=float)
    if t.ndim != 1 or len(t) != len(images):
        raise InvalidInputError(f"match_images: {len(images)} images but image_times has shape "
                                f"{t.shape}; expected one time per image")
    bad = np.flatnonzero(~np.isfinite(t))
    if len(bad):
        raise InvalidInputError(f"match_images: the time of image {bad[0]} "
                                f"({_source(images[bad[0]], bad[0])}) is {t[bad[0]]}")
    time_offset = float(time_offset)
    if not np.isfinite(time_offset):
        raise InvalidInputError(f"match_images: time_offset={time_offset!r}; expected a finite number of seconds")
    robot_t = t + time_offset
    T, valid = robot_stream.interpolate(robot_t)
    left_out = []
    for k in np.flatnonzero(~valid):
        where = ("outside the robot stream" if not robot_stream.start <= robot_t[k] <= robot_stream.end
                 else "in a gap of the robot stream")
        left_out.append({
            "index": int(k), "source": _source(images[k], k),
            "reason": (f"its time {t[k]:.6f} s is robot time {robot_t[k]:.6f} s, {where} "
                       f"({robot_stream.start:.6f} to {robot_stream.end:.6f} s)"),
        })
    keep = np.flatnonzero(valid)
    return [images[k] for k in keep], T[keep], left_out


def estimate_image_time_offset(detections, image_times, robot_stream: PoseStream, board, camera_matrix,
                               dist_coeffs, *, setup: str = "eye_in_hand", max_offset: float = 5.0,
                               **kwargs) -> TimeOffset:
    """The offset between the image clock and the robot clock, from the views' motions.

    Each usable view's board pose (``T_target2cam`` by PnP,
    :func:`axxb_cv.vision._pnp.solve_view_poses` without robot poses) at its stamp makes an
    eye :class:`~axxb_cv.streams.PoseStream`, and
    :func:`~axxb_cv.association.estimate_time_offset` aligns the rotation angles and pitches
    of its windowed motions with the robot stream's: invariants of a motion under
    conjugation, so X is not needed.

    Parameters
    ----------
    detections : sequence of Detection
        The views (:func:`axxb_cv.vision.detect_views`), ``m`` of them; unusable ones are
        skipped.
    image_times : array_like, shape (m,)
        Each view's stamp, seconds on the image clock.
    robot_stream : PoseStream
        gripper2base on the robot clock, sampled faster than the images (a robot log,
        50-1000 Hz).
    board : Board or str
    camera_matrix : array_like, shape (3, 3)
    dist_coeffs : array_like
        The intrinsics for the PnP (given, or :func:`axxb_cv.vision.estimate_intrinsics` on
        the same detections).
    setup : {"eye_in_hand", "eye_to_hand"}
        Checked only: a motion's invariants are those of its conjugate, so the board moving
        in front of a fixed camera aligns exactly as the camera moving in front of a board.
    max_offset : float
        The offset is searched within ``[-max_offset, max_offset]`` seconds.  Default 5 s:
        the clocks of one session rarely differ more; a wider range only admits more
        chance peaks of a short recording.
    **kwargs
        Passed on to :func:`~axxb_cv.association.estimate_time_offset` (``window``,
        ``grid_step``, ``min_overlap``, ``xtol``, ``channels``, ``model``).  Its defaults
        fit a free-running camera: windows of ``max(0.5 s, 8 frame periods)`` (0.5-0.8 s at
        10-30 Hz), coarse steps of half a frame period, the robot low-passed over half a
        frame period so that its rate and noise do not roughen the score.

    Returns
    -------
    TimeOffset
        ``delta``: the image stamped ``t`` was taken at robot time ``t + delta`` (the
        ``time_offset`` of :func:`match_images`), with ``std_error`` and ``warnings``.

    Raises
    ------
    DegenerateMotionError
        When the data carry no timing: fewer than :data:`MIN_OFFSET_VIEWS` usable views, a
        robot stream of poses at stations (sampled more sparsely than 5 Hz), views too
        sparse in time for the windowed motions, no motion, or a robot at rest at the
        images' times (stills taken at stations); the message says to give the offset
        instead.
    InvalidInputError
        Counts that differ, stamps that are not finite or repeat, an unknown setup, no
        offset within ``max_offset`` at which the streams overlap.

    Notes
    -----
    A robot at rest at every image leaves the offset undetermined within the rests, yet
    the score is perfect there and its curvature follows the motions between stations, so
    ``std_error`` cannot reveal it.  It is detected directly: at the estimated offset the
    robot's motion over +-0.1 s around each image is compared with its typical motion over
    such spans; when it is below a tenth of it at most images, the views are stills.
    """
    from axxb_cv.vision._pnp import solve_view_poses

    if setup not in ("eye_in_hand", "eye_to_hand"):
        raise InvalidInputError(f"setup={setup!r}; expected 'eye_in_hand' or 'eye_to_hand'")
    if not isinstance(robot_stream, PoseStream):
        raise InvalidInputError(f"robot_stream is a {type(robot_stream).__name__}; expected a PoseStream")
    detections = list(detections)
    t = np.asarray(image_times, dtype=float)
    if t.ndim != 1 or len(t) != len(detections):
        raise InvalidInputError(f"estimate_image_time_offset: {len(detections)} detections but image_times has "
                                f"shape {t.shape}; expected one time per view")
    if not np.all(np.isfinite(t)):
        k = int(np.flatnonzero(~np.isfinite(t))[0])
        raise InvalidInputError(f"estimate_image_time_offset: the time of view {k} "
                                f"({_source(detections[k], k)}) is {t[k]}")
    n_ok = sum(1 for d in detections if d.ok)
    if n_ok < MIN_OFFSET_VIEWS:
        raise _refusal(f"only {n_ok} usable views (at least {MIN_OFFSET_VIEWS} frames of a moving robot are "
                       "needed to time its motions)")
    if robot_stream.period > _MAX_ROBOT_PERIOD:
        raise _refusal(f"the robot stream has one pose every {robot_stream.period:.3g} s (median): poses at "
                       "stations, not a log of the robot's motion (5 Hz or more) to time the frames against")
    poses = solve_view_poses(detections, board, camera_matrix, dist_coeffs)
    views = np.asarray(poses.views, dtype=int)
    if len(views) < MIN_OFFSET_VIEWS:
        raise _refusal(f"only {len(views)} views have a board pose (at least {MIN_OFFSET_VIEWS} are needed)")
    stamps = t[views]
    order = np.argsort(stamps, kind="stable")
    stamps, T = stamps[order], np.asarray(poses.T_target2cam)[order]
    same = np.flatnonzero(np.diff(stamps) <= 0)
    if len(same):
        a, b = views[order[same[0]]], views[order[same[0] + 1]]
        raise InvalidInputError(f"views {a} ({_source(detections[a], a)}) and {b} ({_source(detections[b], b)}) "
                                f"have the same time {stamps[same[0]]:.6f} s: one stamp per frame is needed")
    eye = PoseStream(stamps, T, name="images")
    try:
        offset = estimate_time_offset(robot_stream, eye, max_offset=max_offset, **kwargs)
    except DegenerateMotionError as exc:
        # No motion, or too few motions for the window: either way the frames do not time it.
        raise _refusal(message_of(exc)) from exc
    except InvalidInputError as exc:
        if "not longer than the window" in str(exc) or "fewer than 3 valid windowed" in str(exc):
            raise _refusal("the views are too sparse in time for windowed motions (", message_of(exc),
                           "); stills taken at robot stations carry no timing") from exc
        raise
    at_rest = _robot_at_rest(robot_stream, stamps + offset.delta)
    if at_rest is not None and at_rest > 0.5:
        raise _refusal(
            f"the robot is at rest at {at_rest:.0%} of the {len(stamps)} image times (its motion within "
            f"+-{_REST_HALF_SPAN:g} s of them is below {_REST_FRACTION:.0%} of its typical motion): these are "
            "stills taken at robot stations, which any offset keeping each image within its station's rest "
            f"fits equally (the estimate {offset.delta:+.3f} s is one of them)")
    if not np.isfinite(offset.std_error):
        raise _refusal(f"the offset score has no peak at {offset.delta:+.3f} s (no finite standard error)")
    return offset


def _robot_at_rest(robot: PoseStream, robot_t: np.ndarray):
    """The fraction of ``robot_t`` at which the robot is at rest (see the notes), or None.

    None when it cannot be told: no interpolable span around the times, or a robot that
    never moves at all (then :func:`estimate_time_offset` has failed already).
    """
    h = _REST_HALF_SPAN

    def motion(t0):
        a, va = robot.interpolate(t0 - h)
        b, vb = robot.interpolate(t0 + h)
        ok = va & vb
        M = geo.se3_inverse(a[ok]) @ b[ok]
        cos = np.clip((np.trace(M[:, :3, :3], axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
        return np.arccos(cos), np.linalg.norm(M[:, :3, 3], axis=1)

    grid = np.arange(robot.start + h, robot.end - h, h)
    typical_rot, typical_len = motion(grid)
    rot, length = motion(np.asarray(robot_t, dtype=float))
    if len(rot) == 0 or len(typical_rot) == 0:
        return None
    ref_rot, ref_len = np.percentile(typical_rot, 90), np.percentile(typical_len, 90)
    if ref_rot <= 0 and ref_len <= 0:
        return None
    # At rest only if neither the rotation nor the translation shows motion.
    moving = (rot > _REST_FRACTION * ref_rot) | (length > _REST_FRACTION * ref_len)
    return float(np.mean(~moving))


def read_image_stamps(path, *, time_scale: float = 1.0):
    """Read a stamps file (see the module notes).

    Parameters
    ----------
    path : str or os.PathLike
    time_scale : float
        Seconds per unit of the time column (``1e-9`` for nanoseconds).

    Returns
    -------
    names : list of str or None
        The file names of the ``filename,t`` layout (base names), None for the ``t`` layout.
    times : ndarray, shape (m,)
        Seconds.

    Raises
    ------
    PoseFileError
        Naming the file and the line: unreadable, no stamps, a line with another number of
        fields than the first, a time that is not a finite number, a file name twice.
    """
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise PoseFileError(path, None, "no such file (expected the image stamps: 'filename,t' or 't' per line)")
    text = _read_utf8(path, lambda why: PoseFileError(path, None, why), "image stamps file")
    rows = []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if line:
            rows.append((lineno, [f.strip() for f in line.split(",")]))
    if rows and not _is_number(rows[0][1][-1]):
        rows = rows[1:]  # a header: its time field is a name, not a number
    if not rows:
        raise PoseFileError(path, None, "no stamps (expected 'filename,t' or 't' per line)")
    width = len(rows[0][1])
    if width not in (1, 2):
        raise PoseFileError(path, rows[0][0], f"{width} fields; expected 'filename,t' or 't'")
    names, times = [], []
    for lineno, fields in rows:
        if len(fields) != width:
            raise PoseFileError(path, lineno, f"{len(fields)} fields, but the first line has {width}")
        if not _is_number(fields[-1]):
            raise PoseFileError(path, lineno, f"the time {fields[-1]!r} is not a finite number")
        times.append(float(fields[-1]) * time_scale)
        if width == 2:
            name = os.path.basename(fields[0])
            if name in names:
                raise PoseFileError(path, lineno, f"{name!r} has a stamp already")
            names.append(name)
    return (names if width == 2 else None), np.asarray(times, dtype=float)


def stamps_for_images(image_paths: Sequence[str], names, times, stamps_path: str = "stamps"):
    """Each image's time from a stamps file's ``(names, times)`` (:func:`read_image_stamps`).

    Returns
    -------
    paths : list of str
        The images that have a stamp, in the input order.
    times : ndarray
        Their times.
    unstamped : list of dict
        ``{"index", "source", "reason"}`` for images the file names no time for.

    Raises
    ------
    InvalidInputError
        ``t`` layout with another count than the images; a name that is no image's.
    """
    images = list(image_paths)
    if names is None:
        if len(times) != len(images):
            raise InvalidInputError(f"{stamps_path}: {len(times)} stamps but {len(images)} images; "
                                    "one stamp per image, in the images' order (or 'filename,t' lines)")
        return images, np.asarray(times, float), []
    base = {os.path.basename(p): k for k, p in enumerate(images)}
    unknown = [n for n in names if n not in base]
    if unknown:
        raise InvalidInputError(f"{stamps_path}: {len(unknown)} stamped file name(s) are not among the "
                                f"images: {', '.join(unknown[:5])}" + (", ..." if len(unknown) > 5 else ""))
    stamp = dict(zip(names, times))
    paths, out, unstamped = [], [], []
    for k, p in enumerate(images):
        name = os.path.basename(p)
        if name in stamp:
            paths.append(p)
            out.append(stamp[name])
        else:
            unstamped.append({"index": k, "source": p, "reason": f"no stamp in {stamps_path}"})
    return paths, np.asarray(out, float), unstamped


def _is_number(text: str) -> bool:
    try:
        return bool(np.isfinite(float(text)))
    except ValueError:
        return False
