"""Reading and writing pose streams: CSV and TUM files of ``t, x, y, z, qx, qy, qz, qw``.

Formats
-------
``"csv"``
    One pose per line, ``t,x,y,z,qx,qy,qz,qw``, separated by commas with optional spaces
    (the ETH hand_eye_calibration layout is comma + space, no header), or by semicolons
    or tabs (spreadsheet exports).  An optional header line of names may come first;
    when its names are recognised (``t``/``time``/
    ``timestamp``, ``x``/``tx``/``px``/``p_x``/``position_x``, ..., ``qx``/``q_x``/
    ``quat_x``/``orientation_x``, ...) the columns may be in any order, otherwise the
    standard order is assumed.  A header of more than 8 names (exports of other tools
    that also carry joint angles, ground truth or flags) is read when each of the 8
    columns is found by name in it, and the other columns are ignored;
    ``columns=`` names (or numbers) the 8 columns when the names are not recognised.
``"tum"``
    The TUM RGB-D trajectory format: ``timestamp tx ty tz qx qy qz qw`` separated by
    whitespace, no header.
``"auto"``
    The separator of the first line that is not a comment decides: a semicolon makes a
    semicolon-separated CSV, else tabs between 8 or more fields a tab-separated one, else
    a comma a comma-separated one, else whitespace separates the fields (TUM, or a
    whitespace-separated table when that line is a header of names).  A line whose fields
    are separated by anything else (``|``, ``:``) is refused with the separator found and
    the ones accepted.  ``"csv"`` decides the same way among comma, semicolon and tab.

In all, blank lines and lines starting with ``#`` are skipped; quaternions are Hamilton,
scalar last ``(qx, qy, qz, qw)`` in the file (converted to the library's
scalar-first order at this boundary), normalised on reading with a
:class:`PoseFileWarning` when one is far from unit norm.  Semicolon-, tab- and
whitespace-separated files may write decimal commas (``0,25``, as spreadsheets in many
locales do); comma-separated ones cannot.

Time unit
---------
``time_scale`` gives the seconds per unit of the time column.  Without it the unit is
read off the stamps (:func:`guess_time_unit`): Unix epoch stamps name it by their size
(1.7e9 in seconds, 1.7e12 in milliseconds, 1.7e15 in microseconds, 1.7e18 in nanoseconds
in 2024), and since a pose stream runs at about 2-2000 Hz (:data:`POSE_RATE_HZ`), so does
the median spacing of the stamps (up to 0.5 in seconds, 0.5 to 500 in milliseconds, 500
to 5e5 in microseconds, 5e5 to 5e8 in nanoseconds).  Stamps in another unit than seconds
are converted with one :class:`TimeUnitWarning` that says which unit, the factor and the
``time_scale`` that sets it explicitly; stamps whose unit cannot be told (a spacing
within a factor 1.4 of the border between two units, not epoch time) are read as seconds
with a :class:`TimeUnitWarning` naming both candidates.

Timestamp order
---------------
Camera drivers with jitter stamp frames slightly out of order, so the rows are sorted
(stably) when every timestamp lies less than :data:`MAX_DISORDER_PERIODS` (3) median
sampling periods before the latest timestamp above it in the file, with a
:class:`PoseFileWarning` that counts them; a timestamp further back means a
concatenated or corrupted file and raises :class:`PoseFileError` at its line.  Rows
repeating a timestamp are dropped (the first in the file is kept) with a warning that
counts them and says how many carried a different pose.  :func:`order_stamps` is the
rule, shared by the bag reader (:mod:`axxb_cv.association._bags`).

Errors
------
Every problem with a file raises :class:`PoseFileError`, an
:class:`axxb_cv.errors.InvalidInputError` with ``path``, ``line`` (1-based, None for
whole-file problems) and ``rule``, and the message ``"poses.csv:17: expected 8
comma-separated numbers (t, x, y, z, qx, qy, qz, qw), got 7"``.
"""
from __future__ import annotations

import contextlib
import datetime
import difflib
import functools
import io as _io
import os
import re
import tempfile
from dataclasses import dataclass

import numpy as np

from axxb_cv import geometry as geo
from axxb_cv.errors import HandEyeWarning, InvalidInputError
from axxb_cv._warning_context import warn

from .options import FLAGS, format_value, hint, hinted
from axxb_cv.streams import PoseStream

__all__ = ["PoseFileError", "PoseFileWarning", "TimeUnitWarning", "read_poses", "write_poses", "FORMATS", "COLUMNS",
           "MAX_DISORDER_PERIODS", "StampOrder", "order_stamps", "TimeUnitGuess", "guess_time_unit", "TIME_UNITS",
           "POSE_RATE_HZ", "DELIMITERS", "column_order"]

#: File formats read and written.
FORMATS = ("csv", "tum")
COLUMNS = ("t", "x", "y", "z", "qx", "qy", "qz", "qw")
_COLUMN_TEXT = "(t, x, y, z, qx, qy, qz, qw)"
#: A quaternion whose norm differs from 1 by more than this is reported when normalised.
QUATERNION_NORM_WARNING = 1e-3
# Below this norm a quaternion is no rotation at all (numbers written with 6 decimals keep
# unit quaternions within 1e-6 of norm 1).
_QUATERNION_NORM_MIN = 1e-6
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


class TimeUnitWarning(PoseFileWarning, HandEyeWarning):
    """The time unit of a pose file was read off its stamps, or could not be.

    Its message is a :class:`~axxb_cv.association.options.HintedText` of kind
    ``"time_unit_detected"`` (the stamps were converted) or ``"time_unit_ambiguous"``
    (they were read as seconds, but may be another unit) that names the ``time_scale`` to
    pass.

    Attributes
    ----------
    path : str
        The file.
    guess : TimeUnitGuess
        What the stamps gave away: the time scale applied (``guess.time_scale``, None
        when ambiguous) and the candidates.
    """

    def __init__(self, message, path: str = "", guess: "TimeUnitGuess | None" = None):
        super().__init__(message)
        self.path = path
        self.guess = guess


# ----------------------------------------------------------------------------------
# timestamp order (shared with the bag reader)
# ----------------------------------------------------------------------------------
#: Out-of-order timestamps are sorted when each lies less than this many median sampling
#: periods before the latest timestamp above it (a driver's jitter); further back, the file
#: is refused (two recordings concatenated, a corrupted row).
MAX_DISORDER_PERIODS = 3.0


@dataclass(frozen=True, eq=False)
class StampOrder:
    """How to put a sequence of timestamps into strictly increasing order (see :func:`order_stamps`).

    Attributes
    ----------
    keep : ndarray of int, shape (m,)
        Indices into the input, by increasing timestamp, one per distinct timestamp (the
        first in input order among equal ones): ``t[keep]`` strictly increases.
    period : float
        Median difference of consecutive distinct timestamps (the input's unit; NaN when
        fewer than 2 are distinct).
    late : ndarray of int
        Indices of the timestamps that lie before an earlier one of the input (they are
        moved by the sort).
    max_lag : float
        The largest such lag behind the latest earlier timestamp (0 when in order).
    too_late : int or None
        The first index whose lag is :data:`MAX_DISORDER_PERIODS` periods or more (the
        input should then be refused), else None.
    lead : int or None
        For ``too_late``: the index of the latest timestamp before it.
    duplicates : ndarray of int
        Indices dropped because their timestamp equals that of a kept one.
    duplicate_of : ndarray of int
        For each of ``duplicates``, the index kept in its place.
    """

    keep: np.ndarray
    period: float
    late: np.ndarray
    max_lag: float
    too_late: int | None
    lead: int | None
    duplicates: np.ndarray
    duplicate_of: np.ndarray

    @property
    def in_order(self) -> bool:
        """Whether the input already strictly increases."""
        return not self.late.size and not self.duplicates.size


def order_stamps(t, max_periods: float = MAX_DISORDER_PERIODS) -> StampOrder:
    """The stable order of timestamps ``t`` and what it had to repair.

    Parameters
    ----------
    t : array_like, shape (n,)
        Timestamps in any unit (float seconds, integer nanoseconds), finite.
    max_periods : float
        A timestamp that lies this many median periods or more before the latest one
        above it makes ``too_late``.

    Returns
    -------
    StampOrder

    Notes
    -----
    The lag of a timestamp is measured against the running maximum of those above it, not
    against its neighbour: a file written backwards steps back by one period at a time
    but falls ever further behind.
    """
    t = np.asarray(t)
    n = len(t)
    empty = np.zeros(0, dtype=np.intp)
    d = np.diff(t)
    if n < 2 or bool(np.all(d > 0)):
        period = float(np.median(d)) if n >= 2 else float("nan")
        return StampOrder(np.arange(n), period, empty, 0.0, None, None, empty, empty)
    order = np.argsort(t, kind="stable")
    ts = t[order]
    dup = np.zeros(n, dtype=bool)
    dup[1:] = ts[1:] == ts[:-1]
    # The kept member of each run of equal stamps is its first (sorted) position, which the
    # stable sort makes the first in input order.
    run_start = np.maximum.accumulate(np.where(dup, 0, np.arange(n)))
    distinct = ts[~dup]
    period = float(np.median(np.diff(distinct))) if len(distinct) >= 2 else float("nan")
    lag = np.zeros(n)
    lag[1:] = (np.maximum.accumulate(t)[:-1] - t[1:]).astype(np.float64)
    late = np.flatnonzero(lag > 0)
    too = late[lag[late] >= max_periods * period] if np.isfinite(period) else empty
    too_late = int(too[0]) if too.size else None
    lead = int(np.argmax(t[:too_late])) if too_late is not None else None
    return StampOrder(order[~dup], period, late, float(lag.max()), too_late, lead, order[dup],
                      order[run_start[dup]])


def _same_poses(p1, q1, p2, q2) -> np.ndarray:
    """Whether rows of positions ``(k, 3)`` and unit quaternions ``(k, 4)`` are the same poses."""
    dq = np.minimum(np.abs(q1 - q2).max(axis=1), np.abs(q1 + q2).max(axis=1))  # q and -q: one rotation
    dp = np.abs(p1 - p2).max(axis=1)
    return (dq <= 1e-9) & (dp <= 1e-9 * (1.0 + np.abs(p1).max(axis=1)))


def disorder_message(so: StampOrder, unit: str = "s") -> str:
    """The words for what :func:`order_stamps` sorted: ``"5 timestamps out of order (...), sorted"``."""
    n = so.late.size
    return (f"{n} timestamp{'s' * (n != 1)} out of order, behind an earlier one by at most {so.max_lag:.3g} {unit} "
            f"({so.max_lag / so.period:.2g} median sample periods), sorted")


def duplicate_message(n: int, n_different: int) -> str:
    """The words for dropped repeated timestamps."""
    what = (f"{n_different} of them with a pose different from that of the first, which is kept" if n_different
            else "each with the same pose as the first")
    return f"{n} repeated timestamp{'s' * (n != 1)} dropped ({what})"


def too_late_rule(stamp, lead_stamp, lead_where: str, lag: float, period: float, unit: str = "s") -> str:
    """The rule broken by a timestamp far before an earlier one (``lead_where``: "line 12")."""
    return (f"timestamp {stamp!r} is {lag:.6g} {unit} ({lag / period:.3g} median sample periods of {period:.3g} "
            f"{unit}) before the timestamp {lead_stamp!r} of {lead_where}; out-of-order timestamps are sorted "
            f"when less than {MAX_DISORDER_PERIODS:g} periods back (jitter), more means a concatenated or "
            "corrupted recording")


# ----------------------------------------------------------------------------------
# time unit (shared with the command line)
# ----------------------------------------------------------------------------------
#: Seconds per unit -> name, for the units a time column is read in.
TIME_UNITS = {1.0: "seconds", 1e-3: "milliseconds", 1e-6: "microseconds", 1e-9: "nanoseconds"}
#: Median rates (Hz) of the pose streams of robots, cameras and trackers: from a slow
#: tracker to a fast robot controller (1 kHz robots log in milliseconds, 500 Hz ones in
#: nanoseconds).  A spacing is a rate of this band in exactly one unit (its ends are 1000
#: apart); faster than its top is still seconds (no smaller unit is read).
POSE_RATE_HZ = (2.0, 2000.0)
# A spacing within this factor of a border of the band is ambiguous between two units
# (1.4-2.8 Hz in seconds or 1.4-2.8 kHz in milliseconds).
_UNIT_MARGIN = 2.0 ** 0.5
# Fewer stamps do not show a rate (a hand-written file of a few poses): only an epoch size
# names their unit.
_MIN_STAMPS_FOR_RATE = 10
# Unix epoch seconds from 2000-01-01 to 2100-01-01: a first stamp in this range, in one of
# TIME_UNITS, is epoch time in that unit (the ranges of two units are 1000 apart, never
# overlapping).
_EPOCH_SECONDS = (946_684_800.0, 4_102_444_800.0)
# An epoch size names the unit only when its rate is one a stream could have (wider than
# POSE_RATE_HZ: epoch stamps are strong evidence).  Nanoseconds since boot reach 3.6e12 in an
# hour, which looks like epoch milliseconds, but at 1e-4 Hz.
_EPOCH_RATE_HZ = (0.01, 1e5)
# |t| beyond this (seconds, about 30,000 years) means the file holds another unit.
_IMPLAUSIBLE_SECONDS = 1e12


def _unit_name(time_scale: float) -> str:
    for value, name in TIME_UNITS.items():
        if np.isclose(time_scale, value, rtol=1e-9, atol=0.0):
            return name
    return f"units of {time_scale:g} s"


@dataclass(frozen=True)
class TimeUnitGuess:
    """What a time column's stamps say about their unit (see :func:`guess_time_unit`).

    Attributes
    ----------
    time_scale : float or None
        Seconds per unit of the stamps when their unit is clear (1.0 for seconds), None
        when it cannot be told (``candidates`` has the choices) or the stamps give nothing
        away (``candidates`` is empty).
    candidates : tuple of float
        The time scales the stamps allow, in the order of :data:`TIME_UNITS`: one when
        clear, two when ambiguous, none when no unit fits.
    spacing : float
        The median spacing of the distinct stamps, in the file's unit (NaN with fewer than
        2 distinct stamps).
    epoch_scale : float or None
        The time scale that makes the first stamp Unix epoch time between 2000 and 2100,
        if one does.
    evidence : str
        Why, in words: the rates the spacing gives in each candidate unit, the epoch date.
    """

    time_scale: float | None
    candidates: tuple
    spacing: float
    epoch_scale: float | None
    evidence: str

    @property
    def unit(self) -> str | None:
        """The name of the unit when clear (``"milliseconds"``), else None."""
        return None if self.time_scale is None else _unit_name(self.time_scale)

    @property
    def ambiguous(self) -> bool:
        """Whether two units fit the stamps equally well."""
        return self.time_scale is None and len(self.candidates) > 1


def _rate_units(spacing: float) -> tuple:
    """The time scales that give ``spacing`` a pose stream's rate (within the margin of the band)."""
    lo, hi = POSE_RATE_HZ[0] / _UNIT_MARGIN, POSE_RATE_HZ[1] * _UNIT_MARGIN
    out = []
    for scale in TIME_UNITS:
        rate = 1.0 / (spacing * scale)
        if rate >= lo and (rate <= hi or scale == 1.0):
            out.append(scale)
    return tuple(out)


def _epoch_unit(first: float):
    """The time scale that makes ``first`` Unix epoch time between 2000 and 2100, or None."""
    for scale in TIME_UNITS:
        if _EPOCH_SECONDS[0] <= abs(first) * scale <= _EPOCH_SECONDS[1]:
            return scale
    return None


def _rate_text(spacing: float, scale: float) -> str:
    return f"{1.0 / (spacing * scale):.4g} Hz in {_unit_name(scale)}"


def _epoch_text(first: float, scale: float) -> str:
    date = datetime.datetime.fromtimestamp(first * scale, tz=datetime.timezone.utc).date().isoformat()
    return f"the first stamp, {first:.4g}, is Unix epoch time in {_unit_name(scale)} ({date})"


def guess_time_unit(t) -> TimeUnitGuess:
    """The unit of a time column, from the spacing and the size of its stamps.

    Parameters
    ----------
    t : array_like, shape (n,)
        The stamps as written in the file (any order).

    Returns
    -------
    TimeUnitGuess

    Notes
    -----
    A first stamp that is Unix epoch time (2000 to 2100) in one unit names that unit, if
    the spacing (the median of the distinct stamps' differences) is then a rate a stream
    could have, 0.01 Hz to 100 kHz: nanoseconds since boot reach 3.6e12 in an hour, which
    looks like epoch milliseconds, but at 1e-4 Hz.  Otherwise the spacing names the units
    in which it is a rate of :data:`POSE_RATE_HZ`, widened by a factor 1.4 at both ends:
    one unit when it lies well inside the band of one, two near the border of two (a
    spacing of 0.5 is 2 Hz in seconds and 2 kHz in milliseconds).  Fewer than 10 stamps do
    not show a rate: only an epoch size names their unit.
    """
    t = np.asarray(t, dtype=np.float64)
    d = np.diff(np.unique(t))
    spacing = float(np.median(d)) if d.size else float("nan")
    first = float(t[0]) if t.size else float("nan")
    epoch = _epoch_unit(first) if np.isfinite(first) else None
    enough = t.size >= _MIN_STAMPS_FOR_RATE and spacing > 0
    rate_units = _rate_units(spacing) if enough else ()
    if epoch is not None and spacing > 0:
        epoch_rate = 1.0 / (spacing * epoch)
        if not _EPOCH_RATE_HZ[0] <= epoch_rate <= _EPOCH_RATE_HZ[1]:
            epoch = None  # an epoch size at a rate no stream has: not epoch time
    if epoch is not None:
        text = _epoch_text(first, epoch)
        if enough:
            text += f", and the median spacing, {spacing:.4g}, is {_rate_text(spacing, epoch)}"
        return TimeUnitGuess(epoch, (epoch,), spacing, epoch, text)
    if len(rate_units) == 1:
        (scale,) = rate_units
        text = f"the median spacing of the stamps, {spacing:.4g}, is {_rate_text(spacing, scale)}"
        if scale != 1.0:
            text += f" ({1.0 / spacing:.4g} Hz if they were seconds)"
        return TimeUnitGuess(scale, rate_units, spacing, None, text)
    if len(rate_units) > 1:
        rates = " or ".join(_rate_text(spacing, s) for s in rate_units)
        return TimeUnitGuess(None, rate_units, spacing, None,
                             f"the median spacing of the stamps, {spacing:.4g}, is {rates}, and they are not Unix "
                             "epoch time in either")
    return TimeUnitGuess(None, (), spacing, None, "")


def _time_unit_warning(path: str, guess: TimeUnitGuess):
    """The :class:`TimeUnitWarning` for a file read with ``guess``, or None when it is seconds."""
    if guess.time_scale is not None:
        if guess.time_scale == 1.0:
            return None
        factor = guess.time_scale
        return TimeUnitWarning(hinted(
            f"{path}: the timestamps are in {guess.unit}, not seconds: {guess.evidence}; converted to seconds "
            f"(times {format_value(factor)}); to set the unit yourself and silence this, pass ",
            hint("time_scale", factor),
            kind="time_unit_detected"), path, guess)
    if guess.ambiguous:
        parts = [f"{path}: the unit of the timestamps cannot be told: {guess.evidence}; read as seconds. Pass "]
        for k, scale in enumerate(guess.candidates):
            if k:
                parts.append(" or ")
            parts += [hint("time_scale", scale), f" ({_unit_name(scale)})"]
        return TimeUnitWarning(hinted(*parts, kind="time_unit_ambiguous"), path, guess)
    return None


# ----------------------------------------------------------------------------------
# reading
# ----------------------------------------------------------------------------------
#: The field separators read, by the name messages give them (None: any whitespace).
DELIMITERS = {",": "comma", ";": "semicolon", "\t": "tab", None: "whitespace"}
# Characters that separate fields in other tools' exports but not here: named when found.
_OTHER_SEPARATORS = "|:/!^~"
_DECIMAL_COMMA = re.compile(r"^[+-]?\d*,\d+([eE][+-]?\d+)?$")


def _split(line: str, delimiter):
    """The fields of ``line``: split at ``delimiter`` and stripped, or at whitespace (None)."""
    return [f.strip() for f in line.split(delimiter)] if delimiter is not None else line.split()


def _separated(delimiter) -> str:
    return f"{DELIMITERS[delimiter]}-separated"


def _choose_delimiter(line: str, fmt: str):
    """The separator of a file whose first line is ``line``, for ``format`` ``fmt``."""
    if fmt == "tum":
        return None
    if ";" in line:
        return ";"  # never inside a number, while a comma may be a decimal comma
    tab_fields = [f.strip() for f in line.split("\t")]
    if len(tab_fields) >= 8 and not any(f.startswith(",") or f.endswith(",") for f in tab_fields):
        return "\t"  # commas, if any, inside the fields: decimal commas
    if "," in line:
        return ","
    return "," if fmt == "csv" else None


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


def _key(name: str) -> str:
    """A header name as compared: no ``#``, no unit suffix (``x [m]``, ``t (s)``), lower case."""
    return re.sub(r"\s*[\[(].*?[\])]\s*$", "", name.strip().lstrip("#").strip()).strip().lower()


def _columns_hint():
    """The ``columns`` option in a message: a flag hint when the command line has one."""
    return hint("columns") if "columns" in FLAGS else "columns"


_COLUMNS_HELP = "8 header names or 0-based column numbers, in the order t, x, y, z, qx, qy, qz, qw"


def _parse_columns(columns):
    """``columns`` as a tuple of 8 ints (0-based) and str (header names), or None."""
    if columns is None:
        return None
    if isinstance(columns, str):
        # "t,x,y,z,qx,qy,qz,qw" or "0,1,2,3,7,8,9,10": the command line's spelling.  A
        # header never holds a number (that is how it is told from data), so a digit
        # token can only be a column number.
        items = [c.strip() for c in columns.split(",")]
        items = [int(c) if c.isdigit() else c for c in items]
    else:
        try:
            items = list(columns)
        except TypeError:
            raise InvalidInputError(f"columns={columns!r}; expected {_COLUMNS_HELP}") from None
    out = []
    for k, c in enumerate(items):
        if isinstance(c, (bool, np.bool_)):
            raise InvalidInputError(f"columns[{k}] is {c!r}; expected a header name or a column number")
        if isinstance(c, (int, np.integer)):
            if c < 0:
                raise InvalidInputError(f"columns[{k}] is {c}; column numbers start at 0")
            out.append(int(c))
        elif isinstance(c, str) and c.strip():
            out.append(c.strip())
        else:
            raise InvalidInputError(f"columns[{k}] is {c!r}; expected a header name or a column number")
    if len(out) != 8:
        raise InvalidInputError(f"columns has {len(out)} entries; expected {_COLUMNS_HELP}")
    return tuple(out)


def _header_order(path, lineno, fields):
    """Column permutation from a header of 8 names: ``order[k]`` = file column of ``COLUMNS[k]``."""
    keys = [_key(f) for f in fields]
    mapped = [_NAME_TO_COLUMN.get(k) for k in keys]
    if all(m is not None for m in mapped) and len(set(mapped)) == 8:
        return [mapped.index(c) for c in COLUMNS]
    # Unrecognised names: the standard order, unless a recognised name says otherwise.
    for pos, m in enumerate(mapped):
        if m is not None and m != COLUMNS[pos]:
            raise PoseFileError(
                path, lineno,
                hinted(f"header column {pos + 1} is {fields[pos].strip()!r} ({m}) but not every column could be "
                       f"named; expected the names of {_COLUMN_TEXT} in any order, or no header and the standard "
                       "order, or pass ", _columns_hint(), f" ({_COLUMNS_HELP})")
            )
    return list(range(8))


def _nearest(word: str, names, n: int = 3) -> list:
    """Up to ``n`` of ``names`` closest to ``word`` (difflib), best first."""
    return difflib.get_close_matches(word, list(names), n=n, cutoff=0.6)


def _quoted(names) -> str:
    return ", ".join(repr(n) for n in names)


def _wide_header_order(path, lineno, fields):
    """Column choice from a header of more than 8 names: each of the 8 must be found by name once."""
    keys = [_key(f) for f in fields]
    mapped = [_NAME_TO_COLUMN.get(k) for k in keys]
    found = {c: [i for i, m in enumerate(mapped) if m == c] for c in COLUMNS}
    if all(len(found[c]) == 1 for c in COLUMNS):
        return [found[c][0] for c in COLUMNS]
    problems = []
    for c in COLUMNS:
        if not found[c]:
            # The header names that come closest to any spelling of this column.
            scores = {}
            for i, k in enumerate(keys):
                if mapped[i] is not None:
                    continue  # a name that already is another column is no candidate
                best = max(difflib.SequenceMatcher(None, k, alias).ratio() for alias in _ALIASES[c])
                if best >= 0.6:
                    scores[fields[i].strip()] = max(best, scores.get(fields[i].strip(), 0.0))
            near = sorted(scores, key=scores.get, reverse=True)[:2]
            problems.append(f"no column for {c}" + (f" (nearest: {_quoted(near)})" if near else ""))
        elif len(found[c]) > 1:
            problems.append(f"{c} in columns {_quoted(fields[i].strip() for i in found[c])}")
    return PoseFileError(
        path, lineno,
        hinted(f"the header has {len(fields)} names; expected 8 {_COLUMN_TEXT}, or more among which each of them "
               f"is found by name once: {'; '.join(problems)}; pass ", _columns_hint(), f" ({_COLUMNS_HELP})")
    )


def _find_column(path, lineno, header, name, what):
    """The index of the header column called ``name`` (exact, else compared as :func:`_key`)."""
    raw = [f.strip() for f in header]
    hits = [i for i, f in enumerate(raw) if f == name]
    if not hits:
        hits = [i for i, f in enumerate(raw) if _key(f) == _key(name)]
    if len(hits) == 1:
        return hits[0]
    if hits:
        raise PoseFileError(path, lineno, f"columns names {name!r} ({what}), which is the name of header columns "
                                          f"{', '.join(str(i) for i in hits)} (0-based); pass a column number "
                                          "instead")
    near = _nearest(name, raw) or _nearest(_key(name), [_key(f) for f in raw])
    near = [raw[[_key(f) for f in raw].index(k)] if k not in raw else k for k in near]
    listing = raw if len(raw) <= 12 else raw[:12] + ["..."]
    raise PoseFileError(
        path, lineno,
        f"columns names {name!r} ({what}), but the header has no such column"
        + (f"; nearest: {_quoted(near)}" if near else f"; its names are {', '.join(listing)}")
    )


def _resolve_columns(path, lineno, header, first, wanted):
    """``(order, n_fields)``: the file column of each of ``COLUMNS``, and the fields per line.

    ``header`` is the header's fields (None without a header), ``first`` the fields of
    the first line, ``wanted`` the parsed ``columns`` argument (None: automatic).
    """
    if wanted is None:
        if header is None:
            return list(range(8)), 8
        if len(header) == 8:
            return _header_order(path, lineno, header), 8
        if len(header) < 8:
            raise PoseFileError(path, lineno, f"the header has {len(header)} names; expected 8 {_COLUMN_TEXT}")
        order = _wide_header_order(path, lineno, header)
        if isinstance(order, PoseFileError):
            raise order
        return order, len(header)
    n_fields = len(first)
    order = []
    for k, w in enumerate(wanted):
        if isinstance(w, int):
            if w >= n_fields:
                where = "the header has" if header is not None else "the first line has"
                raise PoseFileError(path, lineno, f"columns[{k}] ({COLUMNS[k]}) is column {w}, but {where} "
                                                  f"{n_fields} columns (0 to {n_fields - 1})")
            order.append(w)
        elif header is None:
            raise PoseFileError(path, lineno, f"columns names {w!r} ({COLUMNS[k]}), but the file has no header "
                                              "line (its first line holds numbers); pass 8 column numbers "
                                              "(0-based) instead")
        else:
            order.append(_find_column(path, lineno, header, w, COLUMNS[k]))
    for a in range(8):
        for b in range(a):
            if order[a] == order[b]:
                name = f" ({header[order[a]].strip()!r})" if header is not None else ""
                raise PoseFileError(path, lineno, f"columns selects column {order[a]}{name} for both "
                                                  f"{COLUMNS[b]} and {COLUMNS[a]}")
    return order, n_fields


def _diagnose(path, delimiter, lines, n_fields=8, order=tuple(range(8)), header=False, decimal_comma=False):
    """Find the first malformed data line and raise for it (the fast parser only said 'bad')."""
    sep = _separated(delimiter)
    standard = n_fields == 8
    holds = {f: k for k, f in enumerate(order)}  # file field -> index into COLUMNS
    for lineno, line in lines:  # (line number, text without comment)
        fields = _split(line, delimiter)
        if len(fields) != n_fields:
            why = ""
            if delimiter == "," and "," not in line and len(line.split()) == n_fields:
                why = hinted(" (the line is whitespace-separated: a TUM file? pass ", hint("format", "tum"), ")")
            elif delimiter is not None and delimiter not in line and len(line.split()) == n_fields:
                why = f" (the line is whitespace-separated, while the first line is {sep})"
            elif delimiter is None and "," in line:
                why = hinted(" (the line has commas: a CSV file? pass ", hint("format", "csv"), ")")
            elif delimiter == "," and len(fields) > 8 and all(f.lstrip("+-").isdigit() for f in fields):
                why = (" (if the numbers have decimal commas: they are read in files whose fields are separated "
                       "by semicolons, tabs or spaces, not by commas)")
            elif standard and not header and len(fields) > 8:
                why = hinted(" (to read 8 of its columns, pass ", _columns_hint(), f": {_COLUMNS_HELP})")
            if standard:
                what = f"expected 8 {sep} numbers {_COLUMN_TEXT}, got {len(fields)}"
            else:
                what = (f"expected {n_fields} {sep} fields, as many as the "
                        f"{'header has names' if header else 'first line has'}, got {len(fields)}")
            raise PoseFileError(path, lineno, hinted(what, why))
        for k, f in enumerate(fields):
            if k not in holds:
                continue  # a column the stream does not use: anything goes
            if f == "":
                raise PoseFileError(path, lineno, f"field {k + 1} ({COLUMNS[holds[k]]}) is empty; expected a number")
            if not _is_number(f.replace(",", ".") if decimal_comma else f):
                raise PoseFileError(path, lineno, f"field {k + 1} ({COLUMNS[holds[k]]}) is {f!r}, not a number")
    raise PoseFileError(path, None, "the file could not be parsed, but no line breaks a rule (please report)")


def _read_utf8(path: str, error, what: str) -> str:
    """The text of a UTF-8 file, without a byte-order mark (as spreadsheet programs write one).

    ``error(message)`` builds the exception raised when the ``what`` ("file", "manifest")
    cannot be read or is not UTF-8; the message says why.
    """
    try:
        with open(path, "rb") as fh:
            raw = fh.read()
    except OSError as exc:
        raise error(f"cannot read the {what} ({exc.strerror or exc})") from exc
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise error(f"not a UTF-8 text file (byte {exc.start} is 0x{raw[exc.start]:02x})") from None


@dataclass(frozen=True)
class _Layout:
    """How a pose file is laid out, from its first lines (see :func:`_layout`)."""

    delimiter: str | None    # a key of DELIMITERS
    header: list | None      # the header's fields, None without a header
    skip: int                # lines up to and including the header
    order: list              # the file column of each of COLUMNS
    n_fields: int            # fields per line
    decimal_comma: bool      # numbers written with a decimal comma
    first_lineno: int        # the line of the header or the first data line


def _non_comment_lines(text: str):
    """``(line number, text)`` of the lines of ``text`` that are not blank or comments, one at a time."""
    for k, line in enumerate(_iter_lines(text)):
        stripped = line.split("#", 1)[0].strip()
        if stripped:
            yield k + 1, stripped


def _other_separator(line: str):
    """``(character, count)`` of a separator this reader does not take that splits ``line``, or None."""
    counts = [(line.count(c), c) for c in _OTHER_SEPARATORS]
    n, c = max(counts)
    return (c, n) if n >= 7 else None  # 8 fields have 7 separators


def _layout(p: str, text: str, format: str, wanted) -> _Layout:
    """The layout of the file ``p`` (text ``text``) read as ``format`` with ``columns`` ``wanted``."""
    lines = _non_comment_lines(text)
    first_lineno, first_text = next(lines, (None, None))
    if first_text is None:
        raise PoseFileError(p, None, f"no pose lines: expected lines of 8 numbers {_COLUMN_TEXT}")
    delimiter = _choose_delimiter(first_text, format)
    first = _split(first_text, delimiter)
    if len(first) < 8:
        other = _other_separator(first_text)
        if other is not None:
            raise PoseFileError(p, first_lineno, f"the fields seem to be separated by {other[0]!r} ({other[1]} in "
                                                 "the line); accepted separators are comma, semicolon, tab and "
                                                 "whitespace")

    def number(field):
        # A decimal comma is a number where the fields are not separated by commas.
        return _is_number(field) or (delimiter != "," and bool(_DECIMAL_COMMA.match(field)))

    header = None
    skip = 0
    # A header has no number at all; a line mixing numbers and words is a bad data line,
    # reported as such below rather than skipped.
    if not any(number(f) for f in first):
        if format == "tum":
            separator = _choose_delimiter(first_text, "auto")
            why = ("" if separator is None else
                   hinted(f" (the line is {_separated(separator)}: a CSV file? pass ", hint("format", "csv"), ")"))
            raise PoseFileError(p, first_lineno, hinted("the TUM format has no header; expected 8 whitespace-separated "
                                                        f"numbers {_COLUMN_TEXT} (comment lines start with '#')", why))
        header = first
        skip = first_lineno
    data_line = first_text if header is None else next(lines, (None, ""))[1]
    decimal_comma = delimiter != "," and any(_DECIMAL_COMMA.match(f) for f in _split(data_line, delimiter))
    order, n_fields = _resolve_columns(p, first_lineno, header, first, wanted)
    return _Layout(delimiter, header, skip, order, n_fields, decimal_comma, first_lineno)


def column_order(path: str | os.PathLike, format: str = "auto", columns=None) -> tuple:
    """The 0-based file column of each of ``t, x, y, z, qx, qy, qz, qw`` as :func:`read_poses` reads them.

    Parameters
    ----------
    path, format, columns
        As for :func:`read_poses`.

    Returns
    -------
    tuple of 8 int
        Header names resolved; ``(0, 1, ..., 7)`` for the standard layout.

    Raises
    ------
    PoseFileError, InvalidInputError
        As :func:`read_poses` does for the file's first lines and for ``columns``.
    """
    p = os.fspath(path)
    text = _read_utf8(p, lambda message: PoseFileError(p, None, message), "file")
    return tuple(_layout(p, text, format, _parse_columns(columns)).order)


def _check_time_scale(time_scale):
    """``time_scale`` as a positive float, or None (read it off the stamps)."""
    if time_scale is None:
        return None
    value = float(time_scale)
    if not (np.isfinite(value) and value > 0):
        raise InvalidInputError(hinted(hint("time_scale", time_scale), "; expected a positive number of seconds "
                                       "per unit"))
    return value


def read_poses(path: str | os.PathLike, format: str = "auto", *, columns=None, max_gap: float | None = None,
               time_scale: float | None = None, name: str | None = None) -> PoseStream:
    """Read a pose stream from a CSV or TUM file.

    Parameters
    ----------
    path : str or os.PathLike
    format : {"auto", "csv", "tum"}
        See the module notes; ``"auto"`` decides from the first line that is not a
        comment.  ``"csv"`` separates the fields by commas, semicolons or tabs (the first
        line says which), ``"tum"`` by whitespace.
    columns : sequence of 8 str or int, or str, optional
        Which columns hold ``t, x, y, z, qx, qy, qz, qw``, in that order: header names
        (compared as written, else without case and unit suffix such as ``[m]``) or
        0-based column numbers, or one string of them joined by commas
        (``"stamp,px,py,pz,qx,qy,qz,qw"``, ``"0,4,5,6,7,8,9,10"``).  Names need a
        header line.  Other columns may hold anything (joint angles, flags, text).
        Default: the standard layout, or the names of the header (see the module notes).
        A file with the scalar first, ``t, x, y, z, qw, qx, qy, qz``, and no header naming
        its columns is read with ``columns="0,1,2,3,5,6,7,4"``.
    max_gap : float, optional
        Passed to :class:`PoseStream` (seconds; default 5 median periods).
    time_scale : float, optional
        Seconds per unit of the file's time column (1e-9 for nanoseconds).  Default: read
        off the stamps (module notes, :func:`guess_time_unit`), with a
        :class:`TimeUnitWarning` when they are not seconds or their unit cannot be told;
        a value given is used as it is (only stamps that as seconds would lie 30,000 years
        away are still reported).
    name : str, optional
        The stream's name in later messages; default the file name.

    Returns
    -------
    PoseStream
        ``t`` in seconds, strictly increasing (sorted; see the module notes), ``T`` the
        poses ``[[R(q), (x, y, z)], [0, 1]]`` in the file's length unit (what the
        transform maps from and to is whatever the file holds).

    Raises
    ------
    PoseFileError
        With the file, the line and the rule: unreadable or non-UTF-8 file, no data,
        fields separated by a character that is not a comma, semicolon, tab or
        whitespace, a header that is fewer than 8 names or more names without the 8
        columns among them, a ``columns`` entry not in the header (naming the nearest
        names) or beyond the last column, or naming a column of a file without header, a
        line without as many fields as the header (8 numbers without header), an empty or
        non-numeric field in a column read, a NaN or infinite value, a timestamp 3
        sample periods or more before an earlier one, a zero quaternion, fewer than 2
        distinct timestamps.
    InvalidInputError
        For arguments: an unknown ``format``, a non-positive ``time_scale``, a
        ``columns`` that is not 8 names or non-negative numbers.

    Warns
    -----
    TimeUnitWarning
        Without ``time_scale``: when the stamps are converted from another unit than
        seconds, or read as seconds though they may be another unit.
    PoseFileWarning
        When quaternions are normalised from a norm differing from 1 by more than 1e-3,
        when timestamps out of order are sorted or repeated ones dropped (with their
        counts), and when the stamps, read as seconds (``time_scale=1``, or no unit fits
        them), reach beyond 30,000 years.
    """
    p = os.fspath(path)
    if format not in ("auto",) + FORMATS:
        raise InvalidInputError(f"format={format!r}; expected 'auto', 'csv' or 'tum'")
    time_scale = _check_time_scale(time_scale)
    wanted = _parse_columns(columns)
    text = _read_utf8(p, lambda message: PoseFileError(p, None, message), "file")

    # The first lines decide the layout (separator, header, columns); the rest is parsed by
    # numpy in one pass.  Line numbers are only worked out for messages.
    lay = _layout(p, text, format, wanted)
    header, skip, order, n_fields, delimiter = lay.header, lay.skip, lay.order, lay.n_fields, lay.delimiter

    @functools.cache
    def data_lines():
        """(line number, text) of every data line after the header (split once, when first needed)."""
        return [(k + 1, t) for k, t in enumerate(ln.split("#", 1)[0].strip() for ln in text.splitlines())
                if k + 1 > skip and t]

    def diagnose(lines):
        _diagnose(p, delimiter, lines, n_fields, order, header is not None, lay.decimal_comma)

    wide = n_fields != 8
    if wide:
        # numpy reads only the chosen columns and would not notice a line that lost or
        # gained a field (shifting the columns after it), so the counts are checked first.
        counts = np.fromiter((len(_split(t, delimiter)) for _, t in data_lines()), dtype=np.int64)
        bad = np.flatnonzero(counts != n_fields)
        if bad.size:
            diagnose(data_lines()[int(bad[0]):])
    # numpy warns of a text without data (a process-wide warning filter would be needed to
    # silence it, which threads share); our message comes first instead.  Only a text whose
    # first non-blank character after the header is a comment (or nothing) is split to check.
    after = text.split("\n", skip)
    rest = after[skip] if len(after) > skip else ""
    if rest.lstrip()[:1] in ("", "#") and not data_lines():
        raise PoseFileError(p, None, "0 pose line(s); a stream needs at least 2")
    data = None
    for attempt in (0, 1):
        # First on the text as it is (fast); then, if numpy stumbled on something the format
        # allows (whitespace-only lines in a CSV), on the data lines alone; else diagnose.
        source = text if attempt == 0 else "\n".join(t for _, t in data_lines())
        if lay.decimal_comma:
            source = source.replace(",", ".")
        try:
            data = np.loadtxt(_io.StringIO(source), delimiter=delimiter, comments="#",
                              skiprows=skip if attempt == 0 else 0, ndmin=2, dtype=np.float64,
                              usecols=order if wide else None)
            if not wide and data.shape[1] != 8 and len(data):
                raise ValueError("columns")
            break
        except ValueError:
            data = None
    if data is None:
        diagnose(data_lines())
    if len(data) < 2:
        raise PoseFileError(p, None, f"{len(data)} pose line(s); a stream needs at least 2")
    if not wide:
        data = data[:, order]

    def lineno(row):
        return data_lines()[row][0]

    bad = np.flatnonzero(~np.isfinite(data).all(axis=1))
    if bad.size:
        row = int(bad[0])
        col = int(np.flatnonzero(~np.isfinite(data[row]))[0])
        raise PoseFileError(p, lineno(row), f"field {order[col] + 1} ({COLUMNS[col]}) is {data[row, col]}; "
                                            "values must be finite")
    guess = None
    if time_scale is None:
        guess = guess_time_unit(data[:, 0])
        note = _time_unit_warning(p, guess)
        if note is not None:
            warn(note, stacklevel=2)
    scale = time_scale if time_scale is not None else (guess.time_scale or 1.0)
    t = data[:, 0] * scale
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
        warn(f"{p}:{lineno(int(far[0]))}: {far.size} quaternion(s) far from unit norm (| |q| - 1 | up to "
                      f"{worst:.3g}), normalised", PoseFileWarning, stacklevel=2)
    q_wxyz = np.concatenate([q_xyzw[:, 3:], q_xyzw[:, :3]], axis=1) / norm[:, None]
    positions = data[:, 1:4]

    so = order_stamps(t)
    if not so.in_order:
        if so.too_late is not None:
            row, lead = so.too_late, so.lead
            raise PoseFileError(p, lineno(row), too_late_rule(float(data[row, 0]), float(data[lead, 0]),
                                                              f"line {lineno(lead)}", float(t[lead] - t[row]),
                                                              so.period))
        if len(so.keep) < 2:
            row, kept = int(so.duplicates[0]), int(so.duplicate_of[0])
            raise PoseFileError(p, lineno(row), f"timestamp {float(data[row, 0])!r} equals the previous one "
                                                f"{float(data[kept, 0])!r} (line {lineno(kept)}); without repeated "
                                                "timestamps 1 pose is left, and a stream needs at least 2")
        if so.late.size:
            warn(f"{p}:{lineno(int(so.late[0]))}: {disorder_message(so)}", PoseFileWarning, stacklevel=2)
        if so.duplicates.size:
            d, k = so.duplicates, so.duplicate_of
            n_diff = int(np.count_nonzero(~_same_poses(positions[d], q_wxyz[d], positions[k], q_wxyz[k])))
            warn(f"{p}:{lineno(int(d.min()))}: {duplicate_message(d.size, n_diff)}", PoseFileWarning,
                          stacklevel=2)
        t, positions, q_wxyz = t[so.keep], positions[so.keep], q_wxyz[so.keep]
    unread = time_scale == 1.0 or (guess is not None and not guess.candidates)
    if unread and np.max(np.abs(t)) > _IMPLAUSIBLE_SECONDS:
        # Seconds given (or no unit fits the stamps), and as seconds they are absurd: the
        # unit their size suggests (1.7e12 is milliseconds, 1.7e18 nanoseconds).  Kind
        # "time_unit": the command line replaces this by its comparison of both files
        # (association._checks).
        top = float(np.max(np.abs(t)))
        k = int(np.clip(np.floor((np.log10(top) - 9.0) / 3.0), 1, 3))
        suggested = 10.0 ** (-3 * k)
        warn(hinted(f"{p}: timestamps reach {top:.3g}, which as seconds is beyond 30,000 years; if they "
                             f"are {_unit_name(suggested)}, pass ", hint("time_scale", suggested), kind="time_unit"),
                      PoseFileWarning, stacklevel=2)
    return PoseStream.from_arrays(t, positions, q_wxyz, max_gap=max_gap,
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
