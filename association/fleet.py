"""A fleet of recordings: realign and calibrate each one, in parallel, with one summary.

:func:`run_batch` takes a manifest of recordings (a robot "hand" stream and a sensor "eye"
stream each), runs every recording through the ``axxb-realign`` code path on its own, and
writes one JSON per recording and one summary CSV.  It runs on the local machine by default
and on an existing Dask cluster when given its address (``scheduler="tcp://host:8786"``).

Manifests
---------
A CSV file
    A header line, then one recording per line.  Required columns: ``hand`` and ``eye`` (the
    two pose files, as ``axxb-realign HAND EYE`` takes them; a relative path is relative to
    the manifest's folder; an empty ``eye`` cell when ``hand`` is a ROS bag that holds both
    streams, whose ``hand_topic`` or ``hand_frames`` and ``eye_topic`` or ``eye_frames``
    cells then tell the streams apart).  An optional ``name`` column names the recordings (also the stems of their
    JSON files: no path separators, not starting with a dot, unique ignoring case); without
    it, the names come from the hand files (:func:`derive_names`):

    1. the hand file's stem (``runs/arm_01.csv`` is ``arm_01``; a ROS 2 bag folder's name);
    2. where two recordings' stems are equal ignoring case, each of them takes instead the
       name of the folder that holds its hand file (``day1/hand.csv`` and ``day2/hand.csv``
       are ``day1`` and ``day2``);
    3. where a name is still not unique, the recordings concerned take the stem followed by
       ``_line`` and their line in the manifest (``hand_line4``), which no other recording
       can have.

    Optional columns set
    an option of ``axxb-realign`` for that recording, named by its keyword
    (:data:`RECORDING_OPTIONS`: ``method``, ``max_offset``, ``eye_convention``,
    ``hand_time_scale``, ``estimate_scale``, ``clock_model`` (``--clock-drift``),
    ``hand_frames`` and ``hand_topic`` for bags, ``strict``, ...) and holding what the flag
    would take (``cam2target``, ``20``, ``1e-9``, ``"base_link,tool0"``; ``true`` /
    ``false`` for the switches).  An empty
    cell leaves the option at the batch's default.  Blank lines and lines whose first cell
    starts with ``#`` are skipped.
A folder
    Every subfolder not starting with a dot is a recording named after it, holding
    ``hand.csv`` (or ``hand.tum``, ``hand.txt``) and ``eye.csv`` (or ``eye.tum``,
    ``eye.txt``): :data:`FOLDER_FILES`.  A subfolder without one of them, or with two
    candidates for one, is a recording that fails with that message.  The output folder
    is skipped when it lies inside.  Options come from the batch's defaults only.

Every option value is checked by the command's own parser before anything runs: a bad
manifest (a missing column, an unknown option, a duplicate name, a value the flag refuses)
raises a :class:`ManifestError` naming the manifest line, and no recording runs.

What runs
---------
Each recording is one task, :func:`run_recording`: the library calls of ``axxb-realign HAND
EYE [options] --json OUTPUT_DIR/NAME.json`` (:mod:`axxb_cv.association.recording`:
:func:`~axxb_cv.association.recording.realign_recording`, then
:func:`~axxb_cv.association.recording.write_outputs`), with the options of its manifest
line read by the command's own parser.  Its JSON is therefore the one ``axxb-realign``
writes for that recording alone, byte for byte apart from the paths (the inputs are given
as absolute paths), and complete or absent (written to a temporary file and renamed into
place).  The task returns a :class:`RecordingResult`: the status, the JSON's document (from
memory, not read back), every warning as a :class:`~axxb_cv.association.recording.Note`,
the error as a :class:`~axxb_cv.association.recording.RunError` (type, message, exit
code), the time of each step.  A recording that fails leaves no JSON: a file of that name
from an earlier batch is removed, so that the output folder always matches the summary.

A task carries only the recording's paths and option strings (:class:`Recording`) and the
path of its JSON; it reads its own files.  The inputs and the output folder must therefore
be visible to the workers under the same paths (the local machine, or a shared file system
for a cluster), and the workers need ``axxb-cv`` installed.

A recording runs with numpy's BLAS on one thread: the parallelism is across recordings, and
a recording then computes the same numbers wherever it runs.  A recording records the
library's warnings through Python's warning filters, which belong to the whole process, so
recordings in threads of one process take turns: on an existing cluster, workers with one
thread each (``dask worker --nthreads 1 --nworkers N``) use every core; more threads wait.

dask starts the workers of a nanny with ``MALLOC_TRIM_THRESHOLD_`` set low, which makes
the C library hand freed memory back to the system at once; a recording allocates and
frees large arrays throughout and becomes several times slower.  The batch's own
``LocalCluster`` starts its workers without that setting; for an existing cluster, give its
workers ``distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_: null`` in their dask
configuration.

Where it runs (``scheduler`` and ``workers``)
---------------------------------------------
``scheduler=None, workers=N`` (default)
    On this machine, in ``N`` worker processes (default: the CPUs this process may use, at
    most one per recording): a ``distributed.LocalCluster`` listening on the loopback
    interface only, with one thread per worker, when the ``[dask]`` extra is installed;
    otherwise a :class:`concurrent.futures.ProcessPoolExecutor`.  Both start their workers
    with the ``spawn`` method, so a script that calls :func:`run_batch` needs the usual
    ``if __name__ == "__main__":`` guard.
``workers=0``
    In this process, one recording after the other (no extra needed; for debugging and
    small batches).
``scheduler="tcp://host:8786"`` (or a ``distributed.Client``)
    On that Dask cluster, whose workers are its own (``workers`` must then be None).

Exit codes
----------
:attr:`BatchReport.exit_code` is 0 when every recording succeeded and 1 when some failed;
one failing recording never stops the others.  A bad manifest raises
:class:`ManifestError` before any work, which the command reports with exit 2 (the rule of
``axxb-realign``: :mod:`axxb_cv.association._cli`).

Example::

    from axxb_cv.association.fleet import run_batch
    report = run_batch("fleet.csv", output_dir="results", workers=4, method="park")
    report.exit_code, [r.name for r in report.failed]
    [(r.name, r.error.type, r.error.exit_code, str(r.error)) for r in report.failed]
    ok = report.ok[0]
    ok.delta_s, ok.document["crosscheck"]["verdict"], [str(w) for w in ok.warnings], ok.timings
"""
from __future__ import annotations

import contextlib
import csv
import io
import logging
import math
import numbers
import os
import sys
import time
import uuid
from dataclasses import dataclass, field

from axxb_cv.errors import InvalidInputError
from axxb_cv.exit_codes import EXIT_BAD_INPUT
from axxb_cv._optional_dependencies import has_extra, require_extra

from ._bags import BAG_FLAGS, bag_flag, is_bag
from ._io import _current_umask, _publish, _read_utf8, _temp_file_beside
from .options import FLAGS, STREAM_FLAGS, SWITCHES, hinted
from .recording import (EXIT_INTERRUPTED, OptionsError, RecordingOptions, RunError, check_outputs,
                        options_from_flags, realign_recording, write_outputs)

__all__ = [
    "run_batch", "read_manifest", "run_recording", "write_summary", "default_output_dir", "option_flag",
    "Recording", "RecordingResult", "BatchReport",
    "ManifestError", "MissingColumnError", "UnknownOptionError", "DuplicateNameError", "derive_names",
    "RECORDING_OPTIONS", "SWITCH_OPTIONS", "REQUIRED_COLUMNS", "NAME_COLUMN", "SUMMARY_COLUMNS", "SUMMARY_NAME",
    "FOLDER_FILES",
]

#: The manifest's required columns.
REQUIRED_COLUMNS = ("hand", "eye")
#: The optional column that names the recordings; without it, :func:`derive_names` does.
NAME_COLUMN = "name"
#: The options of ``axxb-realign`` a manifest column (or a default of :func:`run_batch`) may
#: set, by keyword, in the order they are passed to the command.  The outputs (``--json``,
#: ``-o``, ``--plot``) and ``--progress`` are the batch's own.
RECORDING_OPTIONS = ("format", "eye_convention", "setup", "method", "max_offset", "delta", "subsample",
                     "max_pairs", "time_scale", "hand_time_scale", "eye_time_scale", "estimate_scale",
                     "clock_model", "columns", "hand_columns", "eye_columns", "hand_topic", "eye_topic",
                     "hand_frames", "eye_frames", "receive_time", "strict")
#: The options of :data:`RECORDING_OPTIONS` that are switches (``true`` / ``false`` cells;
#: ``clock_model`` is ``--clock-drift``).  ``strict`` and ``receive_time`` are switches of the
#: command without a library keyword, so FLAGS does not list them.
SWITCH_OPTIONS = frozenset(SWITCHES) | {"strict", "receive_time"}
# The command's flags for bags (a topic, or "PARENT,CHILD" tf frames: quote the cell), from
# the bag reader's table, and the switches above.
_EXTRA_FLAGS = {"strict": "--strict", "receive_time": BAG_FLAGS["use_receive_time"],
                **{f"{stream}_{keyword}": bag_flag(keyword, stream)
                   for stream in ("hand", "eye") for keyword in ("topic", "frames")}}
#: The summary CSV written to the output folder.
SUMMARY_NAME = "summary.csv"
#: Columns of the summary CSV.  ``tx, ty, tz`` is X's translation (the input length unit),
#: ``rx_rad, ry_rad, rz_rad`` its rotation vector; ``exit_code`` is the recording's own
#: (0 ok, 1 calibration failure, 2 bad input); ``json`` the file name of its JSON in the
#: output folder; ``warnings`` every warning of the run joined by `` | ``.
SUMMARY_COLUMNS = ("name", "status", "exit_code", "delta_s", "n_pairs", "method",
                   "tx", "ty", "tz", "rx_rad", "ry_rad", "rz_rad", "rms_rotation_deg", "rms_translation",
                   "scale", "crosscheck_agree", "crosscheck_verdict", "json", "warnings", "error")
#: The file names a recording's subfolder is searched for, by role (folder manifests).
FOLDER_FILES = {"hand": ("hand.csv", "hand.tum", "hand.txt"), "eye": ("eye.csv", "eye.tum", "eye.txt")}
_TRUE = frozenset({"1", "true", "yes", "on"})
_FALSE = frozenset({"0", "false", "no", "off"})


# ----------------------------------------------------------------------------------
# errors
# ----------------------------------------------------------------------------------
class ManifestError(InvalidInputError):
    """A manifest that cannot be used: which file, which line, which rule.

    Raised before any recording runs.  Also raised, with ``path`` None, for a default
    option of :func:`run_batch` that is unknown or has a value the command refuses.

    Attributes
    ----------
    path : str or None
        The manifest as given.
    line : int or None
        1-based line number; None when the problem is the whole manifest.
    rule : str
        What was expected and what came.
    """

    def __init__(self, path, line, rule):
        self.path = None if path is None else os.fspath(path)
        self.line = line
        self.rule = rule
        where = self.path if line is None or self.path is None else f"{self.path}:{line}"
        super().__init__(hinted(f"{where}: ", rule) if where else hinted(rule))


class MissingColumnError(ManifestError):
    """The manifest's header lacks one of :data:`REQUIRED_COLUMNS`, or a required cell is empty."""


class UnknownOptionError(ManifestError):
    """A column (or a default of :func:`run_batch`) that is not one of :data:`RECORDING_OPTIONS`."""


class DuplicateNameError(ManifestError):
    """Two recordings with the same name (ignoring case: their JSON files would collide)."""


# ----------------------------------------------------------------------------------
# recordings and results
# ----------------------------------------------------------------------------------
def option_flag(keyword: str) -> str:
    """The ``axxb-realign`` flag of the option ``keyword`` of :data:`RECORDING_OPTIONS`."""
    for stream in ("hand", "eye"):
        for name in ("time_scale", "columns"):
            if keyword == f"{stream}_{name}":
                return STREAM_FLAGS[(name, stream)]
    return FLAGS.get(keyword) or _EXTRA_FLAGS[keyword]


@dataclass(frozen=True)
class Recording:
    """One recording of a manifest, ready to run: only paths and option strings.

    Attributes
    ----------
    name : str
        The recording's name (the stem of its JSON).
    hand, eye : str
        Absolute paths of the pose files.
    options : tuple of (str, str)
        ``(keyword, value)`` in :data:`RECORDING_OPTIONS` order, each value as the flag
        takes it; a switch is listed (value ``"true"``) only when on.
    source : str or None
        Where the recording was defined (``"fleet.csv:4"``, a subfolder), for messages.
    problem : str or None
        Why the recording cannot run (a folder without its eye file): it then fails with
        this message.
    """

    name: str
    hand: str
    eye: str
    options: tuple = ()
    source: str | None = None
    problem: str | None = None

    def flags(self) -> list:
        """The ``axxb-realign`` flags of this recording's options (``["--method=tsai", "--strict"]``)."""
        # ``--flag=value``: a value starting with "-" (a negative delta) stays a value.
        return [option_flag(k) if k in SWITCH_OPTIONS else f"{option_flag(k)}={v}" for k, v in self.options]

    def argv(self, json_path: str) -> list:
        """The ``axxb-realign`` command line of this recording alone, writing its JSON to ``json_path``."""
        return [self.hand, self.eye, *self.flags(), "--json", json_path, "--no-progress"]

    def realign_options(self) -> RecordingOptions:
        """The options of :func:`~axxb_cv.association.recording.realign_recording` for this
        recording, read from :meth:`flags` by the command's parser.

        Raises :class:`~axxb_cv.association.recording.OptionsError` for a value the command
        refuses (not for the recordings of :func:`read_manifest`, which checked them all).
        """
        return options_from_flags(self.flags())


@dataclass(frozen=True)
class RecordingResult:
    """What one recording gave: its status, its error or its JSON's document, its warnings.

    Attributes
    ----------
    name : str
    status : {"ok", "failed"}
        ``"ok"`` when the recording succeeded, as ``axxb-realign`` exits 0 (a cross-check
        that disagrees is a result, reported in ``crosscheck_agree``; ``strict`` makes it a
        failure).
    exit_code : int or None
        The recording's exit code (0, 1, 2; 130 interrupted); None when the run itself broke
        (an internal error, a worker lost).
    error : RunError or None
        Why the recording failed (:class:`~axxb_cv.association.recording.RunError`: the
        exception's type, its message, the exit code; ``str(error)`` is the command's error
        message without the ``axxb-realign: error:`` prefix), else None.
    json : str or None
        Path of the recording's JSON; None when it failed.
    document : dict or None
        What the JSON holds (:meth:`axxb_cv.association.recording.RecordingRun.to_dict`):
        the realignment, X, the residuals, the cross-check, the clock model, the inputs and
        the warnings; None when the recording failed.
    warnings : tuple of Note
        Every warning of the run (:class:`~axxb_cv.association.recording.Note`; ``str(note)``
        is the command's spelling, with flags), also of a run that failed.
    seconds : float
        Wall-clock time of the recording's task, where it ran.
    timings : dict
        Seconds per step of the run (:data:`axxb_cv.association.recording.STEPS`), and
        ``"write outputs"``.
    source : str or None
        Where the recording was defined (:attr:`Recording.source`).

    The document's figures are also attributes, None when the recording failed:
    ``delta_s`` (``time_offset_s``), ``n_pairs``, ``method``, ``X`` (4 rows of 4 numbers),
    ``translation``, ``rotation_vector_rad``, ``rms_rotation_deg``, ``rms_translation``,
    ``scale``, ``crosscheck_agree`` and ``crosscheck_verdict``.
    """

    name: str
    status: str
    exit_code: int | None = None
    error: RunError | None = None
    json: str | None = None
    document: dict | None = field(default=None, repr=False, hash=False)
    warnings: tuple = ()
    seconds: float = 0.0
    timings: dict = field(default_factory=dict, repr=False, compare=False)
    source: str | None = None

    delta_s = property(lambda self: self._field("time_offset_s"))
    n_pairs = property(lambda self: self._field("n_pairs"))
    method = property(lambda self: self._field("method"))
    X = property(lambda self: None if self._field("X") is None else tuple(_floats(row) for row in self._field("X")))
    translation = property(lambda self: _floats(self._field("translation")))
    rotation_vector_rad = property(lambda self: _floats(self._field("rotation_vector_rad")))
    rms_rotation_deg = property(lambda self: self._field("rms_rotation_deg"))
    rms_translation = property(lambda self: self._field("rms_translation"))
    scale = property(lambda self: self._field("scale"))
    crosscheck_agree = property(lambda self: (self._field("crosscheck") or {}).get("agree"))
    crosscheck_verdict = property(lambda self: (self._field("crosscheck") or {}).get("verdict"))

    def _field(self, key):
        return None if self.document is None else self.document.get(key)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def summary_row(self) -> dict:
        """The row of this recording in the summary CSV, by :data:`SUMMARY_COLUMNS` (text cells)."""
        t = self.translation or (None, None, None)
        r = self.rotation_vector_rad or (None, None, None)
        values = {
            "name": self.name, "status": self.status, "exit_code": self.exit_code, "delta_s": self.delta_s,
            "n_pairs": self.n_pairs, "method": self.method, "tx": t[0], "ty": t[1], "tz": t[2],
            "rx_rad": r[0], "ry_rad": r[1], "rz_rad": r[2], "rms_rotation_deg": self.rms_rotation_deg,
            "rms_translation": self.rms_translation, "scale": self.scale,
            "crosscheck_agree": self.crosscheck_agree, "crosscheck_verdict": self.crosscheck_verdict,
            "json": os.path.basename(self.json) if self.json else None,
            "warnings": " | ".join(str(w) for w in self.warnings), "error": self.error,
        }
        return {k: _cell(values[k]) for k in SUMMARY_COLUMNS}


@dataclass(frozen=True)
class BatchReport:
    """The outcome of :func:`run_batch`.

    Attributes
    ----------
    results : tuple of RecordingResult
        In manifest order.
    output_dir : str
    summary : str
        Path of the summary CSV.
    where : str
        Where the recordings ran (``"this process"``, ``"2 local worker processes (dask)"``,
        a scheduler address).
    seconds : float
        Wall-clock time of the batch, worker start-up included.
    """

    results: tuple
    output_dir: str
    summary: str
    where: str
    seconds: float = field(default=0.0, compare=False)

    @property
    def ok(self) -> list:
        """The recordings that succeeded."""
        return [r for r in self.results if r.ok]

    @property
    def failed(self) -> list:
        """The recordings that failed."""
        return [r for r in self.results if not r.ok]

    @property
    def exit_code(self) -> int:
        """0 when every recording succeeded, 1 when some failed."""
        return 0 if not self.failed else 1

    def __getitem__(self, name: str) -> RecordingResult:
        for r in self.results:
            if r.name == name:
                return r
        raise KeyError(name)

    def __repr__(self) -> str:
        return (f"BatchReport({len(self.results)} recordings: {len(self.ok)} ok, {len(self.failed)} failed, "
                f"exit_code={self.exit_code}, where={self.where!r}, summary={self.summary!r})")


def _cell(value) -> str:
    """A summary cell: numbers exactly (shortest round-trip text), booleans as true/false, None empty."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ""
    return str(value)  # a RunError: its message


# ----------------------------------------------------------------------------------
# the manifest
# ----------------------------------------------------------------------------------
def default_output_dir(manifest) -> str:
    """The output folder the command uses when none is given: ``<manifest>-results`` beside it.

    ``runs/fleet.csv`` -> ``runs/fleet-results``; the folder ``runs/recordings`` ->
    ``runs/recordings-results`` (a sibling, not a subfolder, which would look like a recording).
    """
    p = os.path.normpath(os.fspath(manifest))
    stem = os.path.splitext(p)[0] if os.path.isfile(p) else p
    return stem + "-results"


def _refusal(flags) -> str | None:
    """Why ``axxb-realign``'s parser refuses ``flags`` (its message), or None if it takes them.

    The parser is the single place that knows what a flag accepts (choices, positive
    numbers, the methods installed), so a manifest is refused for exactly the values the
    command would refuse, before an hour of computing stops at the one recording that has it.
    """
    try:
        options_from_flags(flags)
    except OptionsError as exc:
        return str(exc)
    return None


def _option_text(keyword, raw):
    """The text of option ``keyword`` for ``raw`` (a cell or a Python value), or None when unset.

    Raises ValueError with the reason when the value is not one the flag accepts.
    """
    if raw is None:
        return None
    if keyword in SWITCH_OPTIONS:
        if isinstance(raw, bool):
            on = raw
        else:
            text = str(raw).strip().lower()
            if text == "":
                return None
            if text not in _TRUE | _FALSE:
                raise ValueError(f"{raw!r} is not a switch value; expected true or false (or 1 / 0, yes / no)")
            on = text in _TRUE
        return "true" if on else None
    if isinstance(raw, bool):
        raise ValueError(f"{raw!r} is a boolean; {keyword} takes a value")
    if isinstance(raw, numbers.Integral):
        text = str(int(raw))
    elif isinstance(raw, numbers.Real):
        text = repr(float(raw))  # every digit: the command reads the number the caller gave
    else:
        text = str(raw).strip()
        if text == "":
            return None
    flag = option_flag(keyword)
    message = _refusal([f"{flag}={text}"])
    if message is not None:
        head = f"argument {flag}: "
        raise ValueError(message[len(head):] if message.startswith(head) else message)
    return text


def _check_defaults(defaults: dict) -> dict:
    """The batch-wide defaults as option texts; unknown keywords and bad values raise."""
    out = {}
    for keyword, raw in defaults.items():
        if keyword not in RECORDING_OPTIONS:
            raise UnknownOptionError(None, None, f"{keyword!r} is not an option of a recording; expected one of "
                                                 + ", ".join(RECORDING_OPTIONS))
        try:
            out[keyword] = _option_text(keyword, raw)
        except ValueError as exc:
            raise ManifestError(None, None, hinted(f"{keyword}={raw!r}: {exc}")) from None
    return out


def _check_name(name: str) -> str | None:
    """Why ``name`` cannot name a recording's JSON file, or None."""
    if not name:
        return "the name is empty"
    if name in (".", "..") or name.startswith("."):
        return f"name {name!r} starts with a dot; a recording's name is the stem of a visible file"
    if any(sep and sep in name for sep in ("/", "\\", os.sep, os.altsep)):
        return f"name {name!r} contains a path separator; a recording's name is a file name"
    if any(ord(c) < 32 for c in name):
        return f"name {name!r} contains a control character"
    return None


def _options_of(cells: dict, defaults: dict, path, line) -> tuple:
    """``(keyword, text)`` pairs of one recording: its own cells over the defaults, checked."""
    chosen = dict(defaults)
    for keyword, raw in cells.items():
        try:
            text = _option_text(keyword, raw)
        except ValueError as exc:
            raise ManifestError(path, line, f"column {keyword}: {exc}") from None
        if str(raw).strip() != "":
            chosen[keyword] = text  # a cell set to false turns off a switch the defaults turned on
    return tuple((k, chosen[k]) for k in RECORDING_OPTIONS if chosen.get(k) is not None)


def _stem(path: str) -> str:
    """A hand file's name without its extension (a folder, e.g. a ROS 2 bag: its whole name)."""
    base = os.path.basename(os.path.normpath(path))
    return base if os.path.isdir(path) else (os.path.splitext(base)[0] or base)


def derive_names(hands, lines) -> list:
    """Unique names for recordings of a manifest without a ``name`` column (module notes).

    Parameters
    ----------
    hands : sequence of str
        The recordings' hand files (paths as resolved from the manifest).
    lines : sequence of int
        Their lines in the manifest (distinct).

    Returns
    -------
    list of str
        One name per recording, unique ignoring case: the hand file's stem; for stems that
        repeat, the folder holding the hand file; for names that still repeat, the stem
        followed by ``_line<N>`` (``N`` the line).  Leading dots are dropped (a name is the
        stem of a visible file).
    """
    def visible(name):
        return name.lstrip(".")

    stems = [visible(_stem(h)) for h in hands]
    last = [f"{stem or 'recording'}_line{n}" for stem, n in zip(stems, lines)]
    count = {}
    for stem in stems:
        count[stem.casefold()] = count.get(stem.casefold(), 0) + 1
    names = [stem if stem and count[stem.casefold()] == 1 else visible(os.path.basename(os.path.dirname(
        os.path.normpath(h)))) for stem, h in zip(stems, hands)]
    # The _line<N> names differ from each other (N does); any other repeated (or empty)
    # name moves to its own, until none is repeated.
    while True:
        count = {}
        for name in names:
            count[name.casefold()] = count.get(name.casefold(), 0) + 1
        moved = False
        for k, name in enumerate(names):
            if (not name or count[name.casefold()] > 1) and name != last[k]:
                names[k], moved = last[k], True
        if not moved:
            return names


def _read_csv_manifest(path: str, defaults: dict) -> list:
    folder = os.path.dirname(os.path.abspath(path))
    text = _read_utf8(path, lambda message: ManifestError(path, None, message), "manifest")
    reader = csv.reader(io.StringIO(text, newline=""))
    header, header_line, rows = None, None, []
    for cells in reader:
        cells = [c.strip() for c in cells]
        if not any(cells) or cells[0].startswith("#"):
            continue
        if header is None:
            header, header_line = cells, reader.line_num
        else:
            rows.append((reader.line_num, cells))
    columns = f"{', '.join(REQUIRED_COLUMNS)}, and optionally {NAME_COLUMN} and options"
    if header is None:
        raise ManifestError(path, None, f"empty manifest: expected a header line ({columns}) and a line per "
                                        "recording")
    missing = [c for c in REQUIRED_COLUMNS if c not in header]
    if missing:
        hint = ("; the manifest must be comma-separated" if len(header) == 1 and ";" in header[0] else "")
        raise MissingColumnError(path, header_line, f"the header lacks the column{'s' * (len(missing) > 1)} "
                                                    f"{', '.join(missing)} (it has: {', '.join(header)}){hint}")
    named = NAME_COLUMN in header
    fixed = REQUIRED_COLUMNS + (NAME_COLUMN,)
    seen = set()
    for column in header:
        if column in seen:
            raise ManifestError(path, header_line, f"column {column!r} appears twice")
        seen.add(column)
        if column not in fixed and column not in RECORDING_OPTIONS:
            raise UnknownOptionError(path, header_line, f"column {column!r} is not an option of a recording; "
                                                        f"expected {', '.join(fixed)} and any of "
                                                        + ", ".join(RECORDING_OPTIONS))
    if not rows:
        raise ManifestError(path, None, "no recordings: the manifest has a header and no line after it")
    parsed = []
    for line, cells in rows:
        if len(cells) != len(header):
            raise ManifestError(path, line, f"{len(cells)} cells; the header has {len(header)} "
                                            f"({', '.join(header)})")
        row = dict(zip(header, cells))
        if not row["hand"]:
            raise MissingColumnError(path, line, "the hand cell is empty")
        hand = os.path.normpath(os.path.join(folder, os.path.expanduser(row["hand"])))
        if row["eye"]:
            eye = os.path.normpath(os.path.join(folder, os.path.expanduser(row["eye"])))
        elif is_bag(hand):
            eye = hand  # one bag that holds both streams, as axxb-realign BAG takes it
        else:
            raise MissingColumnError(path, line, "the eye cell is empty (it may be only when hand is a ROS bag "
                                                 "that holds both streams)")
        if named and not row[NAME_COLUMN]:
            raise MissingColumnError(path, line, f"the {NAME_COLUMN} cell is empty (without a {NAME_COLUMN} "
                                                 "column, every recording is named after its hand file)")
        parsed.append((line, row, hand, eye))
    if named:
        names = [row[NAME_COLUMN] for _, row, _, _ in parsed]
    else:
        names = derive_names([hand for _, _, hand, _ in parsed], [line for line, _, _, _ in parsed])
    recordings, seen_names = [], {}
    for name, (line, row, hand, eye) in zip(names, parsed):
        why = _check_name(name)
        if why:
            raise ManifestError(path, line, why if named else f"{why} (derived from the hand file; add a "
                                                              f"{NAME_COLUMN} column)")
        key = name.casefold()
        if key in seen_names:
            raise DuplicateNameError(path, line, f"duplicate name {name!r} (also on line {seen_names[key]}; names "
                                                 "must differ even ignoring case: they name the JSON files)")
        seen_names[key] = line
        cells_of_options = {k: v for k, v in row.items() if k not in fixed}
        options = _options_of(cells_of_options, defaults, path, line)
        rec = Recording(name, hand, eye, options, source=f"{path}:{line}")
        _check_whole(rec, path, line)
        recordings.append(rec)
    return recordings


def _check_whole(rec: Recording, path, line):
    # Each option was checked alone; this catches what only a combination breaks.
    message = _refusal(rec.flags())
    if message is not None:
        raise ManifestError(path, line, message)
    options = dict(rec.options)
    selection = {s: [options.get(f"{s}_{k}") for k in ("topic", "frames")] for s in ("hand", "eye")}
    if rec.hand == rec.eye and is_bag(rec.hand) and selection["hand"] == selection["eye"]:
        raise ManifestError(path, line, f"{rec.hand} is read for both hand and eye the same way; the columns "
                                        "hand_topic or hand_frames and eye_topic or eye_frames (or the batch's "
                                        "defaults) must say which stream is which")


def _read_folder_manifest(path: str, defaults: dict, output_dir) -> list:
    root = os.path.abspath(path)
    skip = os.path.abspath(output_dir) if output_dir is not None else None
    try:
        entries = sorted(os.listdir(root))
    except OSError as exc:
        raise ManifestError(path, None, f"cannot list the folder ({exc.strerror or exc})") from None
    options = tuple((k, defaults[k]) for k in RECORDING_OPTIONS if defaults.get(k) is not None)
    recordings, names = [], {}
    for entry in entries:
        sub = os.path.join(root, entry)
        if entry.startswith(".") or not os.path.isdir(sub) or sub == skip:
            continue
        why = _check_name(entry)
        if why:
            raise ManifestError(sub, None, why)
        key = entry.casefold()
        if key in names:
            raise DuplicateNameError(path, None, f"subfolders {names[key]!r} and {entry!r} differ only in case; "
                                                 "their JSON files would collide")
        names[key] = entry
        files, problems = {}, []
        try:
            present = set(os.listdir(sub))
        except OSError as exc:  # that recording fails with the reason; the others run
            present = set()
            problems.append(f"cannot list {sub} ({exc.strerror or exc})")
        for role, candidates in FOLDER_FILES.items():
            found = [c for c in candidates if c in present]
            files[role] = os.path.join(sub, found[0] if found else candidates[0])
            if not found:
                problems.append(f"no {role} file in {sub} (expected {' or '.join(candidates)})")
            elif len(found) > 1:
                problems.append(f"{len(found)} {role} files in {sub} ({', '.join(found)}); keep one")
        rec = Recording(entry, files["hand"], files["eye"], options, source=sub,
                        problem="; ".join(problems) or None)
        _check_whole(rec, path, None)
        recordings.append(rec)
    if not recordings:
        raise ManifestError(path, None, "no recordings: the folder has no subfolder (each recording is a subfolder "
                                        f"with {FOLDER_FILES['hand'][0]} and {FOLDER_FILES['eye'][0]})")
    return recordings


def read_manifest(manifest, *, output_dir=None, **defaults) -> list:
    """The recordings of a manifest, every option checked (see the module notes).

    Parameters
    ----------
    manifest : str or os.PathLike
        A CSV manifest or a folder of recordings.
    output_dir : str or os.PathLike, optional
        The batch's output folder: skipped when it is a subfolder of a folder manifest.
    **defaults
        Options of :data:`RECORDING_OPTIONS` for every recording whose manifest cell is
        empty (``method="tsai"``, ``max_offset=5.0``, ``estimate_scale=True``).

    Returns
    -------
    list of Recording
        In manifest order (folders: sorted by name).

    Raises
    ------
    ManifestError
        Naming the manifest and the line: unreadable, no header or no recordings, a cell
        count that differs from the header's, an empty required cell, a bad name, a value
        the command refuses; :class:`MissingColumnError`, :class:`UnknownOptionError` and
        :class:`DuplicateNameError` for those cases.
    """
    path = os.fspath(manifest)
    checked = _check_defaults(defaults)
    if os.path.isdir(path):
        return _read_folder_manifest(path, checked, output_dir)
    if not os.path.exists(path):
        raise ManifestError(path, None, "no such file or folder; expected a CSV manifest or a folder of recordings")
    return _read_csv_manifest(path, checked)


# ----------------------------------------------------------------------------------
# one recording (the task)
# ----------------------------------------------------------------------------------
@contextlib.contextmanager
def _one_blas_thread():
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # a core dependency; without it the numbers are the same, only slower to share cores
        yield
        return
    with threadpool_limits(limits=1, user_api="blas"):
        yield


def _failed(rec, error: RunError, warnings_=(), seconds=0.0, timings=None) -> RecordingResult:
    return RecordingResult(rec.name, "failed", exit_code=error.exit_code, error=error, warnings=tuple(warnings_),
                           seconds=seconds, timings=dict(timings or {}), source=rec.source)


def _floats(values):
    return None if values is None else tuple(None if v is None else float(v) for v in values)


def run_recording(recording: Recording, json_path: str) -> RecordingResult:
    """Realign, calibrate and cross-check one recording and write its JSON (the batch's task).

    Parameters
    ----------
    recording : Recording
    json_path : str
        Where the recording's JSON goes (an absolute path: the task may run elsewhere).

    Returns
    -------
    RecordingResult
        Never raises for the recording's own problems: a missing or malformed file, a
        calibration that fails or an error inside the library is a failed result with its
        error (an interrupt too, with exit code 130).  A JSON left at ``json_path`` by an
        earlier run is removed when this run fails.
    """
    t0 = time.perf_counter()
    run, timings = None, {}
    if recording.problem is not None:
        error = RunError("InvalidInputError", recording.problem, EXIT_BAD_INPUT, recording.problem)
    else:
        try:
            with _one_blas_thread():
                check_outputs(recording.hand, recording.eye, {"json": json_path})
                run = realign_recording(recording.hand, recording.eye, recording.realign_options())
                timings = dict(run.timings)
                error = run.error
                if error is None:
                    t_write = time.perf_counter()
                    document = write_outputs(run, {"json": json_path})
                    timings["write outputs"] = time.perf_counter() - t_write
        except KeyboardInterrupt:
            error = RunError("KeyboardInterrupt", "interrupted", EXIT_INTERRUPTED, "interrupted")
        except Exception as exc:  # noqa: BLE001 - one recording's failure must not stop the batch
            error = RunError.from_exception(exc) or RunError.internal(exc)
    seconds = time.perf_counter() - t0
    notes = run.warnings if run is not None else ()
    if error is not None:
        _remove_stale(json_path)
        return _failed(recording, error, notes, seconds, timings)
    return RecordingResult(recording.name, "ok", exit_code=0, json=json_path, document=document, warnings=notes,
                           seconds=seconds, timings=timings, source=recording.source)


def _remove_stale(json_path: str):
    # The output folder must match the summary: no JSON of an earlier run beside a failure.
    with contextlib.suppress(FileNotFoundError, IsADirectoryError, PermissionError):
        os.unlink(json_path)


# ----------------------------------------------------------------------------------
# the summary
# ----------------------------------------------------------------------------------
def write_summary(results, path) -> None:
    """Write the summary CSV of ``results`` (:data:`SUMMARY_COLUMNS`) to ``path``, atomically.

    Parameters
    ----------
    results : iterable of RecordingResult
    path : str or os.PathLike
        Written to a temporary file beside it and renamed into place: complete or absent.
    """
    path = os.fspath(path)
    sink = io.StringIO()
    writer = csv.DictWriter(sink, fieldnames=SUMMARY_COLUMNS, lineterminator="\n")
    writer.writeheader()
    for r in results:
        writer.writerow(r.summary_row())
    fd, tmp = _temp_file_beside(path, ".part")
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as fh:
            fh.write(sink.getvalue())
        _publish(tmp, path, _current_umask())
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


# ----------------------------------------------------------------------------------
# where the recordings run
# ----------------------------------------------------------------------------------
def _has_dask() -> bool:
    return has_extra("dask")


def _require_dask(feature: str):
    require_extra("dask", feature)


def _local_cpus() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # not on every platform
        return os.cpu_count() or 1


def _check_where(scheduler, workers):
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, numbers.Integral)
                                or workers < 0):
        raise InvalidInputError(f"workers={workers!r}; expected None (one per CPU), 0 (this process) or a "
                                "positive number of local worker processes")
    if scheduler is None:
        return
    if workers is not None:
        raise InvalidInputError(f"workers={workers!r} with scheduler={scheduler!r}: a cluster has its own workers "
                                "(workers applies to the local machine)")
    if isinstance(scheduler, str):
        if "://" not in scheduler and ":" not in scheduler:
            raise InvalidInputError(f"scheduler={scheduler!r}; expected the address of a Dask scheduler such as "
                                    "'tcp://host:8786' (workers=0 runs the recordings in this process)")
        _require_dask(f"scheduler={scheduler!r}")
        return
    try:
        from distributed import Client
    except ImportError:
        Client = None
    if Client is None or not isinstance(scheduler, Client):
        raise InvalidInputError(f"scheduler is a {type(scheduler).__name__}; expected an address such as "
                                "'tcp://host:8786' or a distributed.Client")


# The workers of the batch's own cluster keep the C library's adaptive trimming (module
# notes: dask's low MALLOC_TRIM_THRESHOLD_ slows recordings down); a value the user exported is kept.
_TRIM = "MALLOC_TRIM_THRESHOLD_"
_PRE_SPAWN = "distributed.nanny.pre-spawn-environ"


@contextlib.contextmanager
def _worker_environment():
    """The environment in which the batch's LocalCluster spawns its workers; the caller's is restored.

    A nanny writes its pre-spawn variables into this process's ``os.environ`` (where the
    spawned worker inherits them): they are put back as they were when the cluster closes.
    """
    import dask

    dask_value = dask.config.get(f"{_PRE_SPAWN}.{_TRIM}", default=None)
    keys = set(dask.config.get(_PRE_SPAWN, default={}) or {}) | {_TRIM}
    saved = {k: os.environ.get(k) for k in keys}
    try:
        if dask_value is not None and os.environ.get(_TRIM) == str(dask_value):
            del os.environ[_TRIM]  # left by an earlier cluster of this process, not by the user
        with dask.config.set({f"{_PRE_SPAWN}.{_TRIM}": None}):
            yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _in_process(tasks, done):
    for rec, json_path in tasks:
        result = run_recording(rec, json_path)
        if result.exit_code == EXIT_INTERRUPTED:
            raise KeyboardInterrupt
        done(result)


def _on_dask(client, tasks, done):
    from distributed import as_completed

    batch = uuid.uuid4().hex[:12]
    recs = [rec for rec, _ in tasks]
    futures = client.map(run_recording, recs, [p for _, p in tasks],
                         key=[f"axxb-recording-{rec.name}-{batch}" for rec in recs])
    by_key = {f.key: rec for f, rec in zip(futures, recs)}
    try:
        # The loop of this client: it is not made the default one (set_as_default=False), so
        # that a batch leaves the caller's dask configuration as it was.
        for future in as_completed(futures, loop=client.loop):
            rec = by_key[future.key]
            try:
                result = future.result()
            except Exception as exc:  # noqa: BLE001 - a worker lost or the package missing there
                result = _failed(rec, RunError.internal(exc, "the task failed on the cluster"))
            done(result)
    finally:
        # Releases what the cluster still holds of this batch (all of it after an interruption).
        client.cancel(futures)


def _on_pool(n_workers, tasks, done):
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    # spawn, as dask's LocalCluster: forking a process that runs threads (a progress bar's,
    # the caller's) can leave its locks held in the child.
    with ProcessPoolExecutor(max_workers=n_workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = {pool.submit(run_recording, rec, json_path): rec for rec, json_path in tasks}
        try:
            for future in as_completed(futures):
                try:
                    result = future.result()
                except Exception as exc:  # noqa: BLE001 - a worker process that died
                    result = _failed(futures[future], RunError.internal(exc, "the worker process failed"))
                done(result)
        except BaseException:
            for future in futures:
                future.cancel()
            raise


def _run_tasks(tasks, scheduler, workers, done) -> str:
    """Run ``tasks`` where ``scheduler`` / ``workers`` say; ``done(result)`` as each finishes.

    Returns where they ran, for the report.
    """
    if scheduler is None and workers == 0:
        _in_process(tasks, done)
        return "this process"
    if scheduler is None:
        n = max(1, min(workers if workers is not None else _local_cpus(), len(tasks)))
        if not _has_dask():
            _on_pool(n, tasks, done)
            return f"{n} local worker process{'es' * (n > 1)} (concurrent.futures)"
        from distributed import Client, LocalCluster

        # Loopback only: the workers are this machine's, and nothing else should reach them.
        # Their logs are silenced below CRITICAL: a recording's failure comes back through its
        # future, and what dask logs as an ERROR here is its own teardown race (a worker's
        # heartbeat to the scheduler that is closing), with a traceback that is no news.
        with _worker_environment(), \
                LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                             dashboard_address=None, silence_logs=logging.CRITICAL) as cluster, \
                Client(cluster, set_as_default=False) as client:
            _on_dask(client, tasks, done)
        return f"{n} local worker process{'es' * (n > 1)} (dask)"
    if isinstance(scheduler, str):
        from distributed import Client

        try:
            client = Client(scheduler, set_as_default=False)
        except (OSError, TimeoutError) as exc:
            raise OSError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from exc
        with client:
            _on_dask(client, tasks, done)
        return scheduler
    _on_dask(scheduler, tasks, done)  # the caller's Client: used, not closed
    try:
        return str(scheduler.scheduler.address)
    except AttributeError:
        return "a dask client"



# ----------------------------------------------------------------------------------
# the batch
# ----------------------------------------------------------------------------------
def run_batch(manifest, *, output_dir, scheduler=None, workers=None, progress=True, **defaults) -> BatchReport:
    """Realign and calibrate every recording of a manifest; one JSON each and a summary CSV.

    Parameters
    ----------
    manifest : str or os.PathLike
        A CSV manifest or a folder of recordings (module notes).
    output_dir : str or os.PathLike
        Where ``<name>.json`` of every successful recording and :data:`SUMMARY_NAME` go;
        created if missing.
    scheduler : str or distributed.Client, optional
        The address of a Dask scheduler (``"tcp://host:8786"``) or a client of one: the
        recordings run on that cluster.  None (default): on this machine.
    workers : int, optional
        Without ``scheduler``: the number of local worker processes (default: the CPUs this
        process may use, at most one per recording); 0 runs every recording in this process.
    progress : bool, default True
        A progress bar over the recordings on stderr (tqdm).
    **defaults
        Options of :data:`RECORDING_OPTIONS` for every recording whose manifest cell is
        empty, as Python values or the flag's text (``method="tsai"``, ``max_offset=5.0``,
        ``eye_convention="cam2target"``, ``strict=True``).

    Returns
    -------
    BatchReport
        Results in manifest order; ``exit_code`` 0 when all succeeded, 1 when some failed.

    Raises
    ------
    ManifestError
        A bad manifest or default (:func:`read_manifest`), before any recording runs.
    InvalidInputError
        Bad ``scheduler`` / ``workers``, ``scheduler`` without the ``[dask]`` extra, or an
        ``output_dir`` that is a file.
    OSError
        The scheduler cannot be reached, or the summary cannot be written.
    """
    t0 = time.perf_counter()
    _check_where(scheduler, workers)
    out_dir = os.path.abspath(os.fspath(output_dir))
    recordings = read_manifest(manifest, output_dir=out_dir, **defaults)
    if os.path.exists(out_dir) and not os.path.isdir(out_dir):
        raise InvalidInputError(f"output_dir={os.fspath(output_dir)!r} is a file; expected a folder")
    os.makedirs(out_dir, exist_ok=True)
    tasks = [(rec, os.path.join(out_dir, rec.name + ".json")) for rec in recordings]

    results = {}
    bar = None
    if progress:
        # tqdm is a core dependency (pyproject); imported here since only the bar needs it.
        from tqdm import tqdm

        bar = tqdm(total=len(tasks), file=sys.stderr, unit="recording", dynamic_ncols=True)

    def done(result):
        results[result.name] = result
        if bar is not None:
            bar.update(1)
            bar.set_postfix_str(f"{sum(not r.ok for r in results.values())} failed")

    try:
        where = _run_tasks(tasks, scheduler, workers, done)
    finally:
        if bar is not None:
            bar.close()
    ordered = tuple(results[rec.name] for rec in recordings)
    summary = os.path.join(out_dir, SUMMARY_NAME)
    write_summary(ordered, summary)
    return BatchReport(ordered, out_dir, summary, where, time.perf_counter() - t0)
