"""Reading and writing pose streams: CSV and TUM files of ``t, x, y, z, qx, qy, qz, qw``.

Formats
-------
``"csv"``
    One pose per line, ``t,x,y,z,qx,qy,qz,qw``, separated by commas with optional spaces
    (the ETH hand_eye_calibration layout is comma + space, no header).  An optional
    header line of 8 names may come first; when its names are recognised (``t``/``time``/
    ``timestamp``, ``x``/``tx``/``px``/``p_x``/``position_x``, ..., ``qx``/``q_x``/
    ``quat_x``/``orientation_x``, ...) the columns may be in any order, otherwise the
    standard order is assumed.
``"tum"``
    The TUM RGB-D trajectory format: ``timestamp tx ty tz qx qy qz qw`` separated by
    whitespace, no header.
``"auto"``
    TUM when the first data line has no comma, CSV otherwise.

In both, blank lines and lines starting with ``#`` are skipped; quaternions are Hamilton,
scalar last ``(qx, qy, qz, qw)`` in the file (converted to the library's
scalar-first order at this boundary), normalised on reading with a
:class:`PoseFileWarning` when one is far from unit norm.  Timestamps are seconds
(``time_scale`` converts other units) and must strictly increase.

Errors
------
Every problem with a file raises :class:`PoseFileError`, an
:class:`axxb_cv.errors.InvalidInputError` with ``path``, ``line`` (1-based, None for
whole-file problems) and ``rule``, and the message ``"poses.csv:17: expected 8
comma-separated numbers (t, x, y, z, qx, qy, qz, qw), got 7"``.
"""
from __future__ import annotations

import contextlib
import functools
import io as _io
import os
import re
import tempfile
import warnings

import numpy as np

from axxb_cv import geometry as geo
from axxb_cv.errors import InvalidInputError

from .options import hint, hinted
from axxb_cv.streams import PoseStream

__all__ = ["PoseFileError", "PoseFileWarning", "read_poses", "write_poses", "FORMATS"]

#: File formats read and written.
FORMATS = ("csv", "tum")
COLUMNS = ("t", "x", "y", "z", "qx", "qy", "qz", "qw")
_COLUMN_TEXT = "(t, x, y, z, qx, qy, qz, qw)"
#: A quaternion whose norm differs from 1 by more than this is reported when normalised.
QUATERNION_NORM_WARNING = 1e-3
# Below this norm a quaternion is no rotation at all (numbers written with 6 decimals keep
# unit quaternions within 1e-6 of norm 1).
_QUATERNION_NORM_MIN = 1e-6
# |t| beyond this (seconds, about 30,000 years) means the file holds another unit.
_IMPLAUSIBLE_SECONDS = 1e12

_ALIASES = {
    "t": ("t", "time", "timestamp", "stamp", "times", "sec", "secs", "seconds", "time_s", "timestamp_s"),
    "x": ("x", "tx", "px", "p_x", "pos_x", "position_x", "t_x", "trans_x"),
    "y": ("y", "ty", "py", "p_y", "pos_y", "position_y", "t_y", "trans_y"),
    "z": ("z", "tz", "pz", "p_z", "pos_z", "position_z", "t_z", "trans_z"),
    "qx": ("qx", "q_x", "quat_x", "orientation_x", "rot_x", "q_i"),
    "qy": ("qy", "q_y", "quat_y", "orientation_y", "rot_y", "q_j"),
    "qz": ("qz", "q_z", "quat_z", "orientation_z", "rot_z", "q_k"),
    "qw": ("qw", "q_w", "quat_w", "orientation_w", "rot_w", "w"),
}
_NAME_TO_COLUMN = {alias: col for col, names in _ALIASES.items() for alias in names}


class PoseFileError(InvalidInputError):
    """A pose file that cannot be read: which file, which line, which rule.

    Attributes
    ----------
    path : str
        The file as given.
    line : int or None
        1-based line number, None when the problem is the whole file.
    rule : str
        What was expected and what came (a :class:`~axxb_cv.association.options.HintedText`
        when it suggests an option, so the command line can name its flag).
    """

    def __init__(self, path, line, rule):
        self.path = os.fspath(path)
        self.line = line
        self.rule = rule
        where = self.path if line is None else f"{self.path}:{line}"
        super().__init__(hinted(f"{where}: ", rule))


class PoseFileWarning(UserWarning):
    """Something in a pose file was repaired on reading (e.g. non-unit quaternions)."""


# ----------------------------------------------------------------------------------
# reading
# ----------------------------------------------------------------------------------
def _split(line: str, fmt: str):
    return [f.strip() for f in line.split(",")] if fmt == "csv" else line.split()


def _iter_lines(text: str):
    """The lines of ``text`` one at a time (without splitting the whole file)."""
    start = 0
    while start < len(text):
        end = text.find("\n", start)
        if end < 0:
            end = len(text)
        yield text[start:end]
        start = end + 1


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _header_order(path, lineno, fields):
    """Column permutation from a header's names: ``order[k]`` = file column of ``COLUMNS[k]``."""
    if len(fields) != 8:
        raise PoseFileError(path, lineno, f"the header has {len(fields)} names; expected 8 {_COLUMN_TEXT}")
    keys = [re.sub(r"\s*[\[(].*?[\])]\s*$", "", f.strip().lstrip("#").strip()).strip().lower() for f in fields]
    mapped = [_NAME_TO_COLUMN.get(k) for k in keys]
    if all(m is not None for m in mapped) and len(set(mapped)) == 8:
        return [mapped.index(c) for c in COLUMNS]
    # Unrecognised names: the standard order, unless a recognised name says otherwise.
    for pos, m in enumerate(mapped):
        if m is not None and m != COLUMNS[pos]:
            raise PoseFileError(
                path, lineno,
                f"header column {pos + 1} is {fields[pos].strip()!r} ({m}) but not every column could be named; "
                f"expected the names of {_COLUMN_TEXT} in any order, or no header and the standard order"
            )
    return list(range(8))


def _diagnose(path, fmt, lines):
    """Find the first malformed data line and raise for it (the fast parser only said 'bad')."""
    sep = "comma-separated" if fmt == "csv" else "whitespace-separated"
    for lineno, line in lines:  # (line number, text without comment)
        fields = _split(line, fmt)
        if len(fields) != 8:
            why = ""
            if fmt == "csv" and "," not in line and len(line.split()) == 8:
                why = hinted(" (the line is whitespace-separated: a TUM file? pass ", hint("format", "tum"), ")")
            elif fmt == "tum" and "," in line:
                why = hinted(" (the line has commas: a CSV file? pass ", hint("format", "csv"), ")")
            raise PoseFileError(path, lineno, hinted(f"expected 8 {sep} numbers {_COLUMN_TEXT}, got {len(fields)}",
                                                     why))
        for k, f in enumerate(fields):
            if f == "":
                raise PoseFileError(path, lineno, f"field {k + 1} ({COLUMNS[k]}) is empty; expected a number")
            if not _is_number(f):
                raise PoseFileError(path, lineno, f"field {k + 1} ({COLUMNS[k]}) is {f!r}, not a number")
    raise PoseFileError(path, None, "the file could not be parsed, but no line breaks a rule (please report)")


def read_poses(path: str | os.PathLike, format: str = "auto", *, max_gap: float | None = None,
               time_scale: float = 1.0, name: str | None = None) -> PoseStream:
    """Read a pose stream from a CSV or TUM file.

    Parameters
    ----------
    path : str or os.PathLike
    format : {"auto", "csv", "tum"}
        See the module notes; ``"auto"`` decides from the first data line.
    max_gap : float, optional
        Passed to :class:`PoseStream` (seconds; default 5 median periods).
    time_scale : float
        Seconds per unit of the file's time column (1e-9 for nanoseconds).
    name : str, optional
        The stream's name in later messages; default the file name.

    Returns
    -------
    PoseStream
        ``t`` in seconds, ``T`` the poses ``[[R(q), (x, y, z)], [0, 1]]`` in the file's
        length unit (what the transform maps from and to is whatever the file holds).

    Raises
    ------
    PoseFileError
        With the file, the line and the rule: unreadable or non-UTF-8 file, no data,
        a header that is not 8 names, a line without exactly 8 numbers, an empty or
        non-numeric field, a NaN or infinite value, a timestamp not after the previous
        one, a zero quaternion, fewer than 2 poses.

    Warns
    -----
    PoseFileWarning
        When quaternions are normalised from a norm differing from 1 by more than 1e-3,
        and when the timestamps look like they are not seconds.
    """
    p = os.fspath(path)
    if format not in ("auto",) + FORMATS:
        raise InvalidInputError(f"format={format!r}; expected 'auto', 'csv' or 'tum'")
    time_scale = float(time_scale)
    if not (np.isfinite(time_scale) and time_scale > 0):
        raise InvalidInputError(hinted(hint("time_scale", time_scale), "; expected a positive number of seconds "
                                       "per unit"))
    try:
        with open(p, "rb") as fh:
            raw = fh.read()
    except OSError as exc:
        raise PoseFileError(p, None, f"cannot read the file ({exc.strerror or exc})") from exc
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise PoseFileError(p, None, f"not a UTF-8 text file (byte {exc.start} is 0x{raw[exc.start]:02x})") from None

    # The first line that carries data or a header decides the format and the header; the
    # rest is parsed by numpy in one pass.  Line numbers are only worked out for messages.
    first_lineno, first_text = None, None
    for k, line in enumerate(_iter_lines(text)):
        stripped = line.strip()
        if stripped and not stripped.startswith("#"):
            first_lineno, first_text = k + 1, stripped
            break
    if first_text is None:
        raise PoseFileError(p, None, f"no pose lines: expected lines of 8 numbers {_COLUMN_TEXT}")
    fmt = format if format != "auto" else ("csv" if "," in first_text else "tum")
    order = list(range(8))
    first = _split(first_text, fmt)
    skip = 0
    # A header has no number at all; a line mixing numbers and words is a bad data line,
    # reported as such below rather than skipped.
    if not any(_is_number(f) for f in first):
        if fmt == "tum":
            raise PoseFileError(p, first_lineno, "the TUM format has no header; expected 8 whitespace-separated "
                                                 f"numbers {_COLUMN_TEXT} (comment lines start with '#')")
        order = _header_order(p, first_lineno, first)
        skip = first_lineno

    @functools.cache
    def data_lines():
        """(line number, text) of every data line after the header (split once, when first needed)."""
        return [(k + 1, t) for k, t in enumerate(ln.split("#", 1)[0].strip() for ln in text.splitlines())
                if k + 1 > skip and t]

    delimiter = "," if fmt == "csv" else None
    data = None
    for attempt in (0, 1):
        # First on the text as it is (fast); then, if numpy stumbled on something the format
        # allows (whitespace-only lines in a CSV), on the data lines alone; else diagnose.
        source = text if attempt == 0 else "\n".join(t for _, t in data_lines())
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # numpy's messages are replaced by ours
                data = np.loadtxt(_io.StringIO(source), delimiter=delimiter, comments="#",
                                  skiprows=skip if attempt == 0 else 0, ndmin=2, dtype=np.float64)
            if data.shape[1] != 8 and len(data):
                raise ValueError("columns")
            break
        except ValueError:
            data = None
    if data is None:
        _diagnose(p, fmt, data_lines())
    if len(data) < 2:
        raise PoseFileError(p, None, f"{len(data)} pose line(s); a stream needs at least 2")
    data = data[:, order]

    def lineno(row):
        return data_lines()[row][0]

    bad = np.flatnonzero(~np.isfinite(data).all(axis=1))
    if bad.size:
        row = int(bad[0])
        col = int(np.flatnonzero(~np.isfinite(data[row]))[0])
        raise PoseFileError(p, lineno(row), f"field {order[col] + 1} ({COLUMNS[col]}) is {data[row, col]}; "
                                            "values must be finite")
    t = data[:, 0] * time_scale
    dt = np.diff(t)
    bad = np.flatnonzero(dt <= 0)
    if bad.size:
        row = int(bad[0]) + 1
        what = "equals" if dt[row - 1] == 0 else "is before"
        raise PoseFileError(p, lineno(row), f"timestamp {float(data[row, 0])!r} {what} the previous one "
                                            f"{float(data[row - 1, 0])!r} (line {lineno(row - 1)}); timestamps "
                                            "must strictly increase")
    q_xyzw = data[:, 4:8]
    norm = np.linalg.norm(q_xyzw, axis=1)
    bad = np.flatnonzero(norm < _QUATERNION_NORM_MIN)
    if bad.size:
        row = int(bad[0])
        raise PoseFileError(p, lineno(row), f"the quaternion (qx, qy, qz, qw) has norm {norm[row]:.3g}; "
                                                 "it is not a rotation")
    far = np.flatnonzero(np.abs(norm - 1.0) > QUATERNION_NORM_WARNING)
    if far.size:
        worst = float(np.max(np.abs(norm[far] - 1.0)))
        warnings.warn(f"{p}:{lineno(int(far[0]))}: {far.size} quaternion(s) far from unit norm (| |q| - 1 | up to "
                      f"{worst:.3g}), normalised", PoseFileWarning, stacklevel=2)
    if time_scale == 1.0 and np.max(np.abs(t)) > _IMPLAUSIBLE_SECONDS:
        # kind "time_unit": the command line replaces this by its comparison of both files
        # (association.checks), which can also say which file is the odd one.
        warnings.warn(hinted(f"{p}: timestamps reach {np.max(np.abs(t)):.3g}, which as seconds is beyond 30,000 "
                             "years; if they are nanoseconds, pass ", hint("time_scale", 1e-9), kind="time_unit"),
                      PoseFileWarning, stacklevel=2)
    q_wxyz = np.concatenate([q_xyzw[:, 3:], q_xyzw[:, :3]], axis=1) / norm[:, None]
    return PoseStream.from_arrays(t, data[:, 1:4], q_wxyz, max_gap=max_gap,
                                  name=name if name is not None else os.path.basename(p))


# ----------------------------------------------------------------------------------
# writing
# ----------------------------------------------------------------------------------
def _current_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _temp_file_beside(target: str, suffix: str):
    """``(fd, path)`` of a new temporary file ``.<name>.<random><suffix>`` in ``target``'s folder.

    The same folder means the same file system, so :func:`os.replace` onto ``target`` is atomic.
    """
    folder = os.path.dirname(os.path.abspath(target))
    return tempfile.mkstemp(prefix="." + os.path.basename(target) + ".", suffix=suffix, dir=folder)


def _publish(tmp: str, target: str, umask: int) -> None:
    """Move the finished temporary file ``tmp`` over ``target``."""
    # mkstemp creates the file readable by its owner only; give it the usual mode.
    os.chmod(tmp, 0o666 & ~umask)
    os.replace(tmp, target)


def write_poses(path: str | os.PathLike, stream: PoseStream, format: str = "csv", *,
                header: bool = True, separator: str = ",") -> None:
    """Write a pose stream to a CSV or TUM file, atomically.

    Parameters
    ----------
    path : str or os.PathLike
    stream : PoseStream
    format : {"csv", "tum"}
    header : bool
        CSV only: write ``t,x,y,z,qx,qy,qz,qw`` (joined by ``separator``) first.  TUM files
        get a ``#`` comment line naming the columns instead.
    separator : str
        CSV only: ``","`` (default) or ``", "`` (the ETH layout).

    Notes
    -----
    The file is written to a temporary file in the same folder and moved over ``path``
    with :func:`os.replace`, so readers never see a half-written file and a failure
    leaves any previous file untouched.  Numbers are written with 17 significant digits
    (``%.17g``), which float64 reads back exactly; quaternions as ``qx, qy, qz, qw`` with
    ``qw >= 0``.
    """
    if not isinstance(stream, PoseStream):
        raise InvalidInputError(f"stream is a {type(stream).__name__}; expected a PoseStream")
    if format not in FORMATS:
        raise InvalidInputError(f"format={format!r}; expected 'csv' or 'tum'")
    if format == "csv" and separator.strip() != ",":
        raise InvalidInputError(f"separator={separator!r}; CSV files use ',' or ', '")
    sep = separator if format == "csv" else " "
    q = geo.quat_from_matrix(stream.T[:, :3, :3])  # (w, x, y, z), w >= 0
    data = np.column_stack([stream.t, stream.positions, q[:, 1:], q[:, :1]])
    head = sep.join(COLUMNS) if (format == "csv" and header) else \
        ("# timestamp tx ty tz qx qy qz qw" if format == "tum" else None)

    p = os.fspath(path)
    fd, tmp = _temp_file_beside(p, ".tmp")
    try:
        with os.fdopen(fd, "w", newline="\n") as fh:
            if head is not None:
                fh.write(head + "\n")
            np.savetxt(fh, data, fmt="%.17g", delimiter=sep)
            fh.flush()
            os.fsync(fh.fileno())
        _publish(tmp, p, _current_umask())
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
