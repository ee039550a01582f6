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
"""
from __future__ import annotations

import os
from typing import Sequence

import numpy as np

from axxb_cv.errors import InvalidInputError
from axxb_cv.streams import PoseStream

from .io import PoseFileError, _read_utf8

__all__ = ["match_images", "read_image_stamps", "stamps_for_images"]


def _source(image, k: int) -> str:
    return os.fspath(image) if isinstance(image, (str, os.PathLike)) else f"images[{k}]"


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
