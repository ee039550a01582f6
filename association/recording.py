"""One recording, from its two inputs to X, the cross-check and the output files, as library calls.

:func:`realign_recording` computes what ``axxb-realign HAND EYE`` computes, for two pose
files or ROS bags named by path: it reads both (:func:`~axxb_cv.association.read_poses`,
:func:`~axxb_cv.association.read_bag_stream`), settles their time units and checks the
streams (:mod:`axxb_cv.association._checks`), pairs them and calibrates
(:func:`~axxb_cv.association.realign`), cross-checks X
(:func:`~axxb_cv.association.crosscheck`) and, when the cross-check disagrees, tries the
other quaternion order.  It returns a :class:`RecordingRun`: the streams, the realignment,
the cross-check, every warning of the run as a :class:`Note`, the time of each step, and
for a recording that failed a :class:`RunError` (the exception's type, its message and the
command's exit code) instead of an exception.  :func:`write_outputs` writes what the
command's ``--json``, ``-o`` and ``--plot`` write, all or nothing, and returns the JSON
document.

The command (:mod:`axxb_cv.association._cli`) and the batch runner
(:mod:`axxb_cv.association.fleet`) are both built on these calls, so a recording's JSON is
the same whichever of them wrote it.  Options are a :class:`RecordingOptions`: the
command's flags by their argparse names, with the command's defaults;
:func:`options_from_flags` reads them from flags with the command's parser
(:func:`build_parser`) and raises :class:`OptionsError` with argparse's message for a value
a flag refuses.

Example::

    from axxb_cv.association.recording import RecordingOptions, realign_recording, write_outputs
    run = realign_recording("hand.csv", "eye.csv", RecordingOptions(eye_convention="cam2target"))
    if run.ok:
        document = write_outputs(run, {"json": "result.json"})  # document["time_offset_s"], ...
    else:
        print(run.error.exit_code, run.error)
    for note in run.warnings:
        print(note)             # the command's spelling (flags); note.text("library") for keywords

A run records the library's warnings in a context of its own (a context variable, not
the process's warning filters): runs in threads of one process go side by side, each with its
own warnings.  Other libraries' warnings reach Python's :mod:`warnings` as usual.
"""
from __future__ import annotations

import argparse
import contextlib
import functools
import json
import math
import os
import time
from dataclasses import dataclass, field, fields

import numpy as np

from axxb_cv import geometry as geo
from axxb_cv.errors import HandEyeError, InvalidInputError
from axxb_cv.exit_codes import EXIT_BAD_INPUT, EXIT_FAILURE
from axxb_cv._optional_dependencies import require_extra
from axxb_cv._warning_context import ignored_warnings, recorded_warnings
from axxb_cv.streams import EYE_CONVENTIONS, PoseStream

from ._bags import BAG_FLAGS, bag_flag, is_bag, read_bag_stream, with_flags
from ._checks import stream_warnings
from ._crosscheck import crosscheck
from ._invariants import windowed_invariants
from ._io import FORMATS, TimeUnitWarning, _current_umask, _publish, _temp_file_beside, _unit_name, column_order
from ._io import read_poses, write_poses
from .options import FLAGS, STREAM_FLAGS, cli_only, cli_text, format_value, hint, hinted, library_only, message_of
from .options import render
from ._realign import DEFAULT_MAX_PAIRS, DEFAULT_METHOD, DEFAULT_SCALE_METHOD, default_method, realign
from ._time_offset import CHANNELS, WARNING_KINDS, default_window, estimate_time_offset

__all__ = ["realign_recording", "write_outputs", "check_outputs", "check_output_paths", "options_from_flags",
           "build_parser", "method_of", "time_scales", "plot_formats",
           "RecordingOptions", "RecordingRun", "Note", "RunError", "OptionsError",
           "PROG", "DEFAULT_METHOD", "DEFAULT_SCALE_METHOD", "STEPS", "EXIT_INTERRUPTED"]

PROG = "axxb-realign"
#: The commands' exit code for an interrupted run (beside :mod:`axxb_cv.exit_codes`' 0, 1, 2).
EXIT_INTERRUPTED = 130
#: The steps of :func:`realign_recording`, as it reports them to ``progress`` and in
#: :attr:`RecordingRun.timings`.
STEPS = ("reading HAND", "reading EYE", "time offset, pairs, X", "residuals", "cross-check")
# The kinds of warning association._checks gives; a run makes the checks itself.
_CHECK_KINDS = ("time_unit", "swapped_streams")
# A file re-read with the quaternions scalar-first is calibrated only when its time-offset
# score (a correlation, at most 1) beats that of the file as read by this much.
_ORDER_SCORE_GAIN = 0.05
# ``--list``'s value when it comes after the bag (``BAG --list``): the bag is then HAND.
_LIST_HAND = object()
# The plot's signal panels show at most this much of the recording (seconds): an hour at
# full length would be a solid band.
_PLOT_SPAN = 60.0


# ----------------------------------------------------------------------------------
# options
# ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class RecordingOptions:
    """The options of one recording: ``axxb-realign``'s flags, by their argparse names.

    Each attribute is the flag of its name (underscores for dashes) and means what the flag
    means (``axxb-realign --help``); the defaults are the command's, and its parser takes
    them from here.  The exceptions to the naming: ``clock_drift`` is ``--clock-drift``
    (``clock_model="offset+drift"`` of :func:`~axxb_cv.association.realign`), ``method``
    None is :func:`method_of`'s default, ``max_pairs`` 0 keeps every pair, a time scale
    None is read off the stamps, and ``hand_frames`` / ``eye_frames`` are ``"PARENT,CHILD"``.

    Attributes
    ----------
    format, eye_convention, setup, method : str
    max_offset, delta : float
        Seconds (``delta`` None: estimated).
    subsample, max_pairs : int
    time_scale, hand_time_scale, eye_time_scale : float or None
    estimate_scale, clock_drift, receive_time : bool
    columns, hand_columns, eye_columns, hand_topic, eye_topic, hand_frames, eye_frames : str or None
    strict : bool
        A cross-check that disagrees fails the recording (exit 1, no output).
    """

    format: str = "auto"
    eye_convention: str = "target2cam"
    setup: str = "eye_in_hand"
    method: str | None = None
    max_offset: float = 20.0
    delta: float | None = None
    subsample: int | None = None
    max_pairs: int = DEFAULT_MAX_PAIRS
    time_scale: float | None = None
    hand_time_scale: float | None = None
    eye_time_scale: float | None = None
    estimate_scale: bool = False
    clock_drift: bool = False
    columns: str | None = None
    hand_columns: str | None = None
    eye_columns: str | None = None
    hand_topic: str | None = None
    eye_topic: str | None = None
    hand_frames: str | None = None
    eye_frames: str | None = None
    receive_time: bool = False
    strict: bool = False

    @classmethod
    def from_args(cls, args) -> "RecordingOptions":
        """The options of an ``argparse.Namespace`` of :func:`build_parser` (its other names are left out)."""
        return cls(**{f.name: getattr(args, f.name) for f in fields(cls)})


class OptionsError(InvalidInputError):
    """A flag or a flag's value that ``axxb-realign``'s parser refuses; the message is argparse's."""


def method_of(options) -> str:
    """The method to run: ``method``, else :func:`realign`'s default for ``estimate_scale``
    (``options``: :class:`RecordingOptions` or the command's arguments)."""
    if options.method is not None:
        return options.method
    return default_method(options.estimate_scale)


def time_scales(options) -> tuple[float | None, float | None]:
    """Seconds per unit of HAND's and EYE's time column: the per-file option, else ``time_scale``.

    None for a file with neither: its unit is read off its stamps.
    """
    hand = options.hand_time_scale if options.hand_time_scale is not None else options.time_scale
    eye = options.eye_time_scale if options.eye_time_scale is not None else options.time_scale
    return hand, eye


# ----------------------------------------------------------------------------------
# the command's parser
# ----------------------------------------------------------------------------------
def _parse(text, convert):
    """``convert(text)`` (``int`` or ``float``), or argparse's error naming the text."""
    try:
        return convert(text)
    except ValueError:
        what = "an integer" if convert is int else "a number"
        raise argparse.ArgumentTypeError(f"{text!r} is not {what}") from None


def _positive_int(text):
    value = _parse(text, int)
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} is not a positive integer")
    return value


def _max_pairs(text):
    value = _parse(text, int)
    if value != 0 and value < 3:
        raise argparse.ArgumentTypeError(f"{value}: expected 0 (no cap) or at least 3")
    return value


def _positive_float(text):
    value = _parse(text, float)
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{value!r} is not a positive finite number")
    return value


def _finite_float(text):
    value = _parse(text, float)
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{value!r} is not finite")
    return value


def _methods():
    from axxb_cv.solvers import available_methods
    return available_methods()


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``axxb-realign``; flag names from :data:`FLAGS`, defaults from
    :class:`RecordingOptions`."""
    return _build_parser(argparse.ArgumentParser)


class _RaisingParser(argparse.ArgumentParser):
    """The command's parser, raising :class:`OptionsError` where argparse prints and exits."""

    def error(self, message):
        raise OptionsError(message)


@functools.lru_cache(maxsize=1)
def _checking_parser() -> argparse.ArgumentParser:
    return _build_parser(_RaisingParser)


def options_from_flags(flags) -> RecordingOptions:
    """The :class:`RecordingOptions` of ``axxb-realign``'s option flags, read by its parser.

    Parameters
    ----------
    flags : sequence of str
        Flags as the command takes them (``["--method=tsai", "--max-offset=5", "--strict"]``),
        without the inputs.

    Raises
    ------
    OptionsError
        A flag or value the command refuses, with argparse's message (``argument
        --max-offset: -1.0 is not a positive finite number``).
    """
    return RecordingOptions.from_args(_checking_parser().parse_args(list(flags)))


def _build_parser(parser_class) -> argparse.ArgumentParser:
    default = RecordingOptions()
    p = parser_class(
        prog=PROG,
        description="Realign an asynchronous robot (hand) pose stream and a sensor (eye) pose stream: "
                    "estimate the clock offset, pair the samples, calibrate X (AX = XB) and cross-check "
                    "it against the correspondence-free batch method.",
        epilog="Exit codes: 0 success (also when the cross-check disagrees, with a WARNING line; "
               "--strict makes that 1), 1 calibration failure, 2 bad input. A failed run writes no file. "
               "The default method is park, not calibrate_hand_eye's maximum_likelihood: as accurate on "
               "realigned streams and as fast or faster, while maximum_likelihood iterates much longer "
               "on the inconsistent pairs the cross-check exists to catch (e.g. a wrong --eye-convention).",
    )
    p.add_argument("hand", metavar=FLAGS["hand"], nargs="?",
                   help="gripper2base pose file, robot clock (CSV t,x,y,z,qx,qy,qz,qw or TUM), or a ROS bag")
    p.add_argument("eye", metavar=FLAGS["eye"], nargs="?",
                   help="sensor pose file, sensor clock (target2cam unless --eye-convention), or a ROS bag; "
                        "omitted when HAND is a bag that holds both streams")
    # nargs="?": "--list BAG" and "BAG --list" both work (the latter names the bag as HAND).
    p.add_argument("--list", metavar="BAG", nargs="?", const=_LIST_HAND, default=None,
                   help="print the bag's topics (types, counts, rates) and tf frames (with their parents) and exit; "
                        "BAG --list works too")
    p.add_argument(FLAGS["format"], choices=("auto",) + FORMATS, default=default.format,
                   help="file format of both inputs (default: auto: CSV with comma, semicolon or tab separators, TUM when whitespace separates the fields)")
    p.add_argument(FLAGS["eye_convention"], choices=EYE_CONVENTIONS, default=default.eye_convention,
                   help="what EYE holds: target2cam (the target's pose in the camera frame, cv2.solvePnP) or "
                        "cam2target (the camera's pose in the target frame) (default: target2cam)")
    p.add_argument(FLAGS["setup"], choices=("eye_in_hand", "eye_to_hand"), default=default.setup,
                   help="eye_in_hand: X = cam2gripper; eye_to_hand: X = cam2base (default: eye_in_hand)")
    methods = _methods()
    p.add_argument(FLAGS["method"], choices=methods, default=default.method, metavar="METHOD",
                   help=f"hand-eye method of axxb_cv.calibrate_hand_eye (default: {DEFAULT_METHOD}, a closed form: "
                        "as accurate as maximum_likelihood on realigned streams and faster, see below; "
                        f"{DEFAULT_SCALE_METHOD} with {FLAGS['estimate_scale']}); one of " + ", ".join(methods))
    p.add_argument(FLAGS["max_offset"], type=_positive_float, default=default.max_offset, metavar="SECONDS",
                   help=f"search the clock offset in [-SECONDS, SECONDS] (default: {default.max_offset:g})")
    p.add_argument(FLAGS["delta"], type=_finite_float, default=default.delta, metavar="SECONDS",
                   help="use this clock offset instead of estimating it (eye stamp t = hand time t + delta)")
    p.add_argument(FLAGS["subsample"], type=_positive_int, default=default.subsample, metavar="N",
                   help="keep every N-th candidate pair before the --max-pairs cap")
    p.add_argument(FLAGS["max_pairs"], type=_max_pairs, default=default.max_pairs, metavar="N",
                   help=f"calibrate on at most N pairs spread over the recording (default: {default.max_pairs}; "
                        "0: all)")
    p.add_argument(FLAGS["time_scale"], type=_positive_float, default=default.time_scale, metavar="S",
                   help="seconds per unit of both files' time column, e.g. 1e-9 for nanoseconds (default: read off "
                        "the stamps, from their rate and their epoch size, with a warning when they are not seconds)")
    for stream, name in (("hand", "HAND"), ("eye", "EYE")):
        p.add_argument(STREAM_FLAGS[("time_scale", stream)], type=_positive_float, default=None, metavar="S",
                       help=f"seconds per unit of {name}'s time column, overriding {FLAGS['time_scale']} for it")
    p.add_argument(FLAGS["estimate_scale"], action="store_true",
                   help="the eye's translations are known only up to a factor (monocular visual odometry): "
                        "align the clocks on rotation angles alone and estimate the factor with X "
                        f"(method {DEFAULT_SCALE_METHOD} by default, or maximum_likelihood)")
    p.add_argument(FLAGS["clock_model"], action="store_true",
                   help="the clocks drift (free-running clocks differ by tens of ppm, 50 ppm is 180 ms an hour): "
                        "estimate the offset as delta_0 + rate (t - t_0) and pair with it")
    p.add_argument(FLAGS["columns"], default=default.columns, metavar="COLUMNS",
                   help="the 8 columns t,x,y,z,qx,qy,qz,qw of both files, by header name or 0-based number "
                        "(e.g. stamp,px,py,pz,qx,qy,qz,qw); default: the standard names, found in any order")
    for stream, name in (("hand", "HAND"), ("eye", "EYE")):
        p.add_argument(STREAM_FLAGS[("columns", stream)], default=None, metavar="COLUMNS",
                       help=f"the columns of {name}, overriding {FLAGS['columns']} for it")
        p.add_argument(bag_flag("topic", stream), default=None, metavar="TOPIC",
                       help=f"the pose topic of {name} when it is a ROS bag (PoseStamped, TransformStamped, "
                            "PoseWithCovarianceStamped, Odometry)")
        p.add_argument(bag_flag("frames", stream), default=None, metavar="PARENT,CHILD",
                       help=f"{name} from a bag's tf tree: the transform child2parent (tf2's lookup_transform("
                            "PARENT, CHILD)), composed through the tree and interpolated")
    p.add_argument(BAG_FLAGS["use_receive_time"], action="store_true",
                   help="stamp a bag's messages by when they were recorded, not by their header stamps")
    p.add_argument("-o", "--output", metavar="ALIGNED.csv",
                   help="write the realigned pairs to ALIGNED_gripper2base.csv and ALIGNED_target2cam.csv")
    p.add_argument("--json", metavar="RESULT.json", help="write the machine-readable result")
    p.add_argument("--plot", metavar="FIGURE.png",
                   help="write a figure of the signals and the offset score, in the format of the extension "
                        "(png, pdf, svg, ...: what matplotlib supports)")
    p.add_argument("--strict", action="store_true",
                   help="exit 1 (and write nothing) when the cross-check disagrees")
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="show a progress bar on stderr (default: only when stderr is a terminal)")
    return p


# ----------------------------------------------------------------------------------
# what a run reports
# ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Note:
    """One warning of a run: the library's message, what it is about, where it came from.

    Attributes
    ----------
    message : str
        The message as the library gave it: a :class:`~axxb_cv.association.options.HintedText`
        (whose option hints render as keywords or as flags) or plain text.
    kind : str or None
        What it is about, when the library says: ``"time_unit"``, ``"swapped_streams"``,
        ``"quaternion_order"``, a kind of :data:`~axxb_cv.association._time_offset.WARNING_KINDS`, ...
    stream : {"hand", "eye"} or None
        The input a reading warning came from: its hints name that input's flags.
    label : str
        What the command writes before it: ``"time offset: "``, ``"calibration: "``,
        ``"cross-check: "`` or nothing.

    ``str(note)`` is the command's text (flags, as in the JSON's ``warnings``).
    """

    message: str
    kind: str | None = None
    stream: str | None = None
    label: str = ""

    def text(self, style: str = "cli") -> str:
        """The warning with the command's flags (``"cli"``) or the library's keywords (``"library"``)."""
        return self.label + render(self.message, style, self.stream)

    def __str__(self) -> str:
        return self.text()


@dataclass(frozen=True)
class RunError:
    """Why a recording failed: the exception's type, its message and the command's exit code.

    Attributes
    ----------
    type : str
        The exception's class name (``"PoseFileError"``, ``"DegenerateMotionError"``,
        ``"OSError"``, ...); ``"strict"`` for a cross-check that disagreed under ``strict``.
    message : str
        The exception's message in the library's spelling (a HintedText when it has hints).
    exit_code : int or None
        The command's exit code for it: 2 bad input, 1 a calibration that failed, outputs
        that could not be written or ``strict``, 130 an interrupt; None for an internal error.
    text : str
        The command's line for it, after ``axxb-realign: error:`` (flags, not keywords);
        also ``str(error)``.
    """

    type: str
    message: str
    exit_code: int | None
    text: str

    def __str__(self) -> str:
        return self.text

    @classmethod
    def from_exception(cls, exc: BaseException) -> "RunError | None":
        """The error of an exception the commands map to an exit code; None for any other.

        Bad input (:class:`~axxb_cv.errors.InvalidInputError`, including a malformed file's
        :class:`~axxb_cv.association.PoseFileError`) is 2; another
        :class:`~axxb_cv.errors.HandEyeError` is a calibration that failed, 1; an
        :class:`OSError` is outputs that could not be written, 1.
        """
        name = type(exc).__name__
        if isinstance(exc, InvalidInputError):
            return cls(name, message_of(exc), EXIT_BAD_INPUT, cli_text(exc))
        if isinstance(exc, HandEyeError):
            return cls(name, message_of(exc), EXIT_FAILURE, f"calibration failed: {cli_text(exc)}")
        if isinstance(exc, OSError):
            return cls(name, str(exc), EXIT_FAILURE, f"cannot write the outputs: {exc}")
        return None

    @classmethod
    def internal(cls, exc: BaseException, where: str = "internal error") -> "RunError":
        """An exception no exit code stands for (a bug, a worker lost): ``where: Type: message``."""
        name = type(exc).__name__
        return cls(name, str(exc), None, f"{where}: {name}: {exc}")


_STRICT = hinted(library_only("strict=True"), cli_only("--strict"), ": the cross-check disagrees; no output written")


@dataclass(eq=False)
class RecordingRun:
    """What :func:`realign_recording` computed for one recording.

    Attributes
    ----------
    hand, eye : str
        The inputs, as given.
    options : RecordingOptions
    hand_stream, eye_stream : PoseStream or None
        The streams read; None when reading failed.
    time_scales : tuple of float or None
        Seconds per unit of each file's time column, as used (given or read off the stamps).
    realignment : Realignment or None
        :func:`~axxb_cv.association.realign` on the streams; None when a step before it failed.
    crosscheck : CrossCheck or None
        :func:`~axxb_cv.association.crosscheck` of the realignment; None when it could not
        be made (``crosscheck_error`` says why) or a step before it failed.
    crosscheck_error : str or None
        Why the cross-check could not be made (the calibration stands).
    warnings : tuple of Note
        Every warning of the run, in the command's order: reading, the checks of the streams,
        the solver, the time offset, the calibration's diagnostics, the cross-check, the
        quaternion order.
    error : RunError or None
        Why the recording failed; None when it succeeded.
    timings : dict
        Seconds per step of :data:`STEPS` that ran.
    exception : Exception or None
        The exception behind an internal error (``error.exit_code`` None), for a caller
        that re-raises it; None otherwise.
    """

    hand: str
    eye: str
    options: RecordingOptions
    hand_stream: PoseStream | None = field(default=None, repr=False)
    eye_stream: PoseStream | None = field(default=None, repr=False)
    time_scales: tuple = (None, None)
    realignment: object = None
    crosscheck: object = None
    crosscheck_error: str | None = None
    warnings: tuple = ()
    error: RunError | None = None
    timings: dict = field(default_factory=dict)
    exception: Exception | None = field(default=None, repr=False)

    @property
    def ok(self) -> bool:
        """True when the recording succeeded (a cross-check that disagrees included, unless ``strict``)."""
        return self.error is None

    @property
    def agree(self) -> bool:
        """True when the cross-check was made and agrees."""
        return self.crosscheck is not None and bool(self.crosscheck.agree)

    def crosscheck_dict(self) -> dict:
        """The JSON's ``crosscheck`` block: :meth:`CrossCheck.to_dict` in the command's spelling,
        or the verdict ``CANNOT CROSS-CHECK`` with the reason when it could not be made."""
        c = self.crosscheck
        if c is None:
            if self.crosscheck_error is None:
                raise ValueError("no cross-check: the run stopped before it")
            return {"agree": False, "rotation_deviation_deg": None, "translation_deviation": None,
                    "verdict": cli_text(hinted("CANNOT CROSS-CHECK: ", self.crosscheck_error)),
                    "likely_causes": ["data"], "batch_error": cli_text(self.crosscheck_error), "drift": None,
                    "warnings": []}
        check = c.to_dict()
        check["verdict"] = cli_text(c.verdict)
        check["warnings"] = [cli_text(w) for w in c.warnings]
        if check["drift"] is not None and c.drift.warning is not None:
            check["drift"]["warning"] = cli_text(c.drift.warning)
        return check

    def to_dict(self, outputs=None) -> dict:
        """The JSON document of the run (what ``--json`` writes), strict JSON values only.

        Parameters
        ----------
        outputs : dict, optional
            The files written, by role (``{"json": "result.json"}``): the document's ``outputs``.

        Raises
        ------
        ValueError
            The run stopped before the realignment.
        """
        r = self.realignment
        if r is None:
            raise ValueError(f"no realignment: the run failed ({self.error})")
        hand, eye = self.hand_stream, self.eye_stream
        result = r.to_dict()
        result["diagnostics"] = [cli_text(d) for d in r.result.diagnostics]
        if result["time_offset"] is not None:
            result["time_offset"]["warnings"] = [cli_text(w) for w in r.time_offset.warnings]
        result.update({
            "X_frame": "cam2gripper" if self.options.setup == "eye_in_hand" else "cam2base",
            "translation": r.result.t.tolist(),
            "rotation_vector_rad": geo.so3_log(r.result.R).tolist(),
            "crosscheck": self.crosscheck_dict(),
            "inputs": {
                "hand": {"path": self.hand, "convention": "gripper2base", "n": len(hand),
                         "start_s": hand.start, "duration_s": hand.duration, "rate_hz": hand.rate,
                         "time_scale": self.time_scales[0]},
                "eye": {"path": self.eye, "convention": self.options.eye_convention, "n": len(eye),
                        "start_s": eye.start, "duration_s": eye.duration, "rate_hz": eye.rate,
                        "time_scale": self.time_scales[1]},
            },
            "outputs": dict(outputs or {}),
        })
        result["warnings"] = [note.text() for note in self.warnings]
        return _json_ready(result)


# ----------------------------------------------------------------------------------
# the run
# ----------------------------------------------------------------------------------
def realign_recording(hand, eye, options: RecordingOptions | None = None, *, progress=None) -> RecordingRun:
    """One recording through ``axxb-realign``'s steps: read, realign, calibrate, cross-check.

    Parameters
    ----------
    hand, eye : str or os.PathLike
        The pose files (CSV or TUM) or ROS bags, as ``axxb-realign HAND EYE`` takes them
        (the same bag twice for one that holds both streams, with ``hand_topic`` or
        ``hand_frames`` and ``eye_topic`` or ``eye_frames`` telling them apart).
    options : RecordingOptions, optional
        The command's defaults when omitted.
    progress : callable, optional
        Called with the text of each step of :data:`STEPS` as it starts.

    Returns
    -------
    RecordingRun
        Never raises for the recording's problems (a missing or malformed file, streams that
        do not overlap, a calibration that fails, ``strict`` and a cross-check that
        disagrees) nor for an internal error: :attr:`RecordingRun.error` says what happened,
        and :attr:`RecordingRun.warnings` holds the warnings of the steps that ran.  Only an
        interrupt (:class:`KeyboardInterrupt`) propagates.
    """
    o = RecordingOptions() if options is None else options
    paths = {"hand": os.fspath(hand), "eye": os.fspath(eye)}
    marks = []  # (step, start time)

    def step(text):
        marks.append((text, time.perf_counter()))
        if progress is not None:
            progress(text)

    hand_scale, eye_scale = time_scales(o)
    file_warnings, checks, later = [], [], []
    streams = {"hand": None, "eye": None}
    r = c = crosscheck_error = error = exception = None
    with recorded_warnings() as caught:
        try:
            for role in ("hand", "eye"):
                step(f"reading {FLAGS[role]}")
                scale = hand_scale if role == "hand" else eye_scale
                streams[role] = _read(paths[role], role, o, scale, file_warnings)
            hand_s, eye_s = streams["hand"], streams["eye"]
            hand_scale, eye_scale = _time_units(paths, file_warnings, hand_scale, eye_scale)
            # Checked here, with the time scales actually used, rather than taken from
            # realign (which assumes time_scale=1): the hints then give the right value, and
            # they are known when realign fails (files in different units do not overlap).
            checks = stream_warnings(hand_s, eye_s, hand_time_scale=hand_scale, eye_time_scale=eye_scale)
            step("time offset, pairs, X")
            realign_options = dict(delta=o.delta, max_offset=o.max_offset, eye_convention=o.eye_convention,
                                   subsample=o.subsample, max_pairs=o.max_pairs or None, method=method_of(o),
                                   setup=o.setup, estimate_scale=o.estimate_scale,
                                   clock_model="offset+drift" if o.clock_drift else "offset")
            r = realign(hand_s, eye_s, **realign_options)
            step("residuals")
            r.result.rms_rotation_deg  # noqa: B018 - computes and caches the residuals
            step("cross-check")
            try:
                c = crosscheck(r)
            except HandEyeError as exc:
                # The calibration stands; only the check could not be made: a loud result, not a failure.
                crosscheck_error = message_of(exc)
            # realign's own checks of the streams repeat ours (with time_scale=1 assumed); its
            # time-offset warnings, also in the diagnostics, are listed once, as such.
            later += [Note(w, getattr(w, "kind", None)) for w in r.warnings
                      if getattr(w, "kind", None) not in _CHECK_KINDS + WARNING_KINDS]
            if r.time_offset is not None:
                later += [Note(w, getattr(w, "kind", None), label="time offset: ") for w in r.time_offset.warnings]
            later += [Note(d, label="calibration: ") for d in r.result.diagnostics
                      if getattr(d, "kind", None) not in WARNING_KINDS]
            if c is not None:
                later += [Note(w, getattr(w, "kind", None), label="cross-check: ") for w in c.warnings]
            if c is None or not c.agree:
                # Only a fit that already failed pays for re-reading the quaternions.
                order_note = _quaternion_order_note(paths, o, hand_s, eye_s, r, realign_options)
                if order_note is not None:
                    later.append(Note(order_note, "quaternion_order"))
        except Exception as exc:  # noqa: BLE001 - the run reports every failure, an internal one included
            error = RunError.from_exception(exc)
            if error is None:
                error, exception = RunError.internal(exc), exc
        finally:
            notes = _notes(file_warnings, checks, caught, later)
            ends = [t for _, t in marks[1:]] + [time.perf_counter()]
    run = RecordingRun(paths["hand"], paths["eye"], o, hand_stream=streams["hand"], eye_stream=streams["eye"],
                       time_scales=(hand_scale, eye_scale), realignment=r, crosscheck=c,
                       crosscheck_error=crosscheck_error, warnings=tuple(notes), error=error,
                       timings={text: end - t0 for (text, t0), end in zip(marks, ends)},
                       exception=exception)
    if run.ok and o.strict and not run.agree:
        run.error = RunError("strict", _STRICT, EXIT_FAILURE, cli_text(_STRICT))
    return run


def _read(path, role, o, scale, sink):
    """``read_poses`` (or ``read_bag_stream``) of one input; its warnings go to ``sink`` as
    ``(role, message)``."""
    # A warning of its own per file: read_poses does not know whether it reads HAND or
    # EYE, and its time-scale hint must name the flag of that file.
    with recorded_warnings() as caught:
        try:
            if is_bag(path):
                if scale is not None and scale != 1.0:
                    raise InvalidInputError(f"{path}: a bag's stamps are seconds already; "
                                            f"{FLAGS['time_scale']} applies to pose files only")
                frames = getattr(o, f"{role}_frames")
                try:
                    return read_bag_stream(path, topic=getattr(o, f"{role}_topic"),
                                           frames=None if frames is None else tuple(frames.split(",")),
                                           use_receive_time=o.receive_time)
                except InvalidInputError as exc:  # BagError too: its message in this input's flags
                    raise with_flags(exc, role) from None
            columns = getattr(o, f"{role}_columns") or o.columns
            return read_poses(path, format=o.format, time_scale=scale, columns=columns)
        finally:
            sink.extend((role, w.message) for w in caught)


def _notes(file_warnings, checks, caught, later) -> list:
    """Every warning of the run, in order, as :class:`Note`.

    Reading first (repaired quaternions, ...), then the checks of the streams, then what
    the solver warned and the notes of the later steps.  A file's own "looks like
    nanoseconds" is dropped when the checks, which compare both files, speak of the units.
    """
    units_checked = any(getattr(c, "kind", None) == "time_unit" for c in checks)
    out = []
    for role, message in file_warnings:
        m = message_of(message)
        if units_checked and getattr(m, "kind", None) == "time_unit":
            continue
        out.append(Note(m, getattr(m, "kind", None), stream=role))
    out += [Note(c, c.kind) for c in checks]
    # calibrate_hand_eye both warns and lists its diagnostics; "later" has them labelled.
    labelled = {note.text() for note in later}
    solver = (Note(message_of(w.message)) for w in caught)
    out += [note for note in solver if f"calibration: {note.text()}" not in labelled]
    return out + later


def _time_units(paths, file_warnings, hand_scale, eye_scale):
    """The time scales HAND and EYE were read with, and one warning for stamps converted alike.

    ``hand_scale`` and ``eye_scale`` are those of :func:`time_scales` (None: read off the
    stamps by :func:`~axxb_cv.association.read_poses`, which says what it found in a
    :class:`~axxb_cv.association._io.TimeUnitWarning` in ``file_warnings``).  Two files
    converted by the same factor get one warning that names ``--time-scale``, instead of
    one per file; a file whose unit cannot be told is bad input (exit 2): the error names
    the flag to add, ``--time-scale`` when both files need the same one.

    Returns
    -------
    tuple of float
        The time scales used (1.0 for stamps read as seconds).
    """
    found = {}  # role -> TimeUnitWarning
    for role, message in file_warnings:
        if isinstance(message, TimeUnitWarning):
            found[role] = message
    scales = {"hand": hand_scale, "eye": eye_scale}
    for role, w in found.items():
        if w.guess.time_scale is not None:
            scales[role] = w.guess.time_scale
    unclear = {role: w.guess for role, w in found.items() if w.guess.ambiguous}
    if unclear:
        # The error says it all: the files' own "cannot be told" warnings are not repeated.
        file_warnings[:] = [(role, m) for role, m in file_warnings if not (role in unclear and m is found[role])]
        raise InvalidInputError(_unclear_time_units(unclear, scales, paths))
    converted = {role: w for role, w in found.items() if w.guess.time_scale not in (None, 1.0)}
    if set(converted) == {"hand", "eye"} and converted["hand"].guess.time_scale == converted["eye"].guess.time_scale:
        factor = converted["hand"].guess.time_scale
        file_warnings[:] = [(role, m) for role, m in file_warnings if m not in converted.values()]
        file_warnings.insert(0, (None, hinted(
            f"the timestamps of both files are in {_unit_name(factor)}, not seconds ({paths['hand']}: "
            f"{converted['hand'].guess.evidence}; {paths['eye']}: {converted['eye'].guess.evidence}); converted to "
            f"seconds (times {format_value(factor)}); to set the unit yourself and silence this, add ",
            hint("time_scale", factor), kind="time_unit_detected")))
    return (scales["hand"] if scales["hand"] is not None else 1.0,
            scales["eye"] if scales["eye"] is not None else 1.0)


def _unclear_time_units(unclear, scales, paths):
    """The error for files whose time unit cannot be told: why, and the flag to add with its values.

    ``unclear`` maps roles to their :class:`~axxb_cv.association._io.TimeUnitGuess`,
    ``scales`` roles to the time scale of each file (None while unknown), ``paths`` roles
    to the files.  One flag, ``--time-scale``, when both files have the same choices; the
    unit of the other file, when it is one of the choices, is offered first.
    """
    same = set(unclear) == {"hand", "eye"} and unclear["hand"].candidates == unclear["eye"].candidates
    if len(unclear) == 1:
        (role, guess), = unclear.items()
        parts = [f"the time unit of {paths[role]} cannot be told from its timestamps: {guess.evidence}; add "]
    else:
        parts = [f"the time unit of neither file can be told from its timestamps: {paths['hand']}: "
                 f"{unclear['hand'].evidence}; {paths['eye']}: {unclear['eye'].evidence}; add "]
    for k, role in enumerate([None] if same else list(unclear)):
        choices = list(unclear[role or "hand"].candidates)
        other = None if role is None else scales["eye" if role == "hand" else "hand"]
        if other in choices:  # the other file's unit first: one session, one logger, often one unit
            choices.remove(other)
            choices.insert(0, other)
        if k:
            parts.append(", and ")
        for j, scale in enumerate(choices):
            like = f", as {paths['eye' if role == 'hand' else 'hand']}" if scale == other else ""
            parts += [" or " if j else "", hint("time_scale", scale, stream=role), f" ({_unit_name(scale)}{like})"]
    return hinted(*parts)


def _scalar_first(stream: PoseStream) -> PoseStream:
    """``stream`` with the four quaternion columns it was read from taken as ``qw, qx, qy, qz``.

    Read as ``(qx, qy, qz, qw) = (a, b, c, d)``, a pose has the quaternion
    ``(w, x, y, z) = (d, a, b, c)``; scalar-first it is ``(a, b, c, d)``.  The rotation's
    quaternion is ``+-`` the one read, and so is its re-ordering: the same rotation.
    """
    q = geo.quat_from_matrix(stream.T[:, :3, :3])
    return PoseStream.from_arrays(stream.t, stream.positions, q[:, [1, 2, 3, 0]], max_gap=stream.max_gap,
                                  name=stream.name)


def _offset_score(hand, eye, max_offset):
    """The time-offset score of two streams (both invariant channels, one offset), or None if none."""
    try:
        return estimate_time_offset(hand, eye, max_offset=max_offset).score
    except HandEyeError:
        return None


def _quaternion_order_note(paths, o, hand, eye, r, realign_options):
    """A warning when the quaternions of a file are probably scalar-first: read so, X fits; else None.

    Tried only on a fit the cross-check does not confirm, for pose files (a bag's messages
    name their fields): the eye file re-read scalar-first, the hand file, both.  The motion
    invariants tell the orders apart at the cost of a time-offset search each: the rotation
    angles survive a re-ordered quaternion, the translations along the rotation axes do
    not, so the screw channel of the score drops when a file is read in the wrong order,
    while a wrong eye convention leaves the score alone.  Only an order that scores
    :data:`_ORDER_SCORE_GAIN` higher is calibrated and cross-checked; it is reported when
    the cross-check then agrees and X fits its pairs better, with the ``--columns`` value
    that reads it (``--hand-columns`` / ``--eye-columns`` for one file, or when one was
    given).
    """
    files = [role for role in ("hand", "eye") if not is_bag(paths[role])]
    trials = [(role,) for role in reversed(files)] + ([tuple(files)] if len(files) == 2 else [])
    if not trials:
        return None
    flipped = {"hand": _scalar_first(hand) if "hand" in files else None,
               "eye": _scalar_first(eye) if "eye" in files else None}
    with ignored_warnings():  # the trials' own warnings are not the run's
        to = r.time_offset
        plain = to is not None and to.model == "offset" and tuple(to.channels) == CHANNELS
        base = to.score if plain else _offset_score(hand, eye, o.max_offset)
        if base is None or base > 1.0 - _ORDER_SCORE_GAIN:
            return None  # the invariants already match: the quaternions are read right
        scored = []
        for roles in trials:
            h = flipped["hand"] if "hand" in roles else hand
            e = flipped["eye"] if "eye" in roles else eye
            score = _offset_score(h, e, o.max_offset)
            if score is not None and score > base + _ORDER_SCORE_GAIN:
                scored.append((score, roles, h, e))
        if not scored:
            return None
        _, roles, h, e = max(scored, key=lambda item: item[0])
        try:
            alt = realign(h, e, **realign_options)
            agree = crosscheck(alt).agree
        except HandEyeError:
            return None
    before, after = r.result.rms_rotation_deg, alt.result.rms_rotation_deg
    if not (agree and after < before):
        return None
    values = {}
    for role in roles:
        given = getattr(o, f"{role}_columns") or o.columns
        order = list(column_order(paths[role], format=o.format, columns=given))
        order[4:] = order[5:] + order[4:5]  # qx, qy, qz from the columns after the one read as qx
        values[role] = ",".join(str(c) for c in order)
    per_file = any(getattr(o, f"{role}_columns") for role in roles)
    both = len(roles) == 2 and values["hand"] == values["eye"] and not per_file
    fixes = ([hint("columns", values["hand"])] if both else
             [hint("columns", values[role], stream=role) for role in roles])
    which = " and ".join(f"{FLAGS[role]} ({paths[role]})" for role in roles)
    parts = [f"the quaternions of {which} are probably scalar-first, (qw, qx, qy, qz), while they are read as "
             f"(qx, qy, qz, qw): read scalar-first, X fits its pairs with an RMS rotation residual of {after:.3g} deg "
             f"instead of {before:.3g} deg, the time offset is {alt.delta:+.6f} s and the cross-check agrees (this, "
             "not the cross-check's likely causes, explains its verdict); add "]
    for k, fix in enumerate(fixes):
        parts += [" and " if k else "", fix]
    return hinted(*parts, kind="quaternion_order")


# ----------------------------------------------------------------------------------
# the outputs
# ----------------------------------------------------------------------------------
def plot_formats() -> dict:
    """Extension (no dot) -> description of every file type matplotlib's canvas can write."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    return dict(FigureCanvasAgg.get_supported_filetypes())


def _plot_format(path: str) -> str:
    """The matplotlib format of ``--plot path``, from its extension; InvalidInputError if none fits."""
    ext = os.path.splitext(path)[1].lstrip(".").lower()
    formats = plot_formats()
    if ext not in formats:
        listed = ", ".join(f".{e}" for e in sorted(formats))
        why = (f"matplotlib cannot write '.{ext}' files (--plot writes the format its extension names)" if ext
               else "--plot needs an extension to name the figure's format")
        raise InvalidInputError(f"{path}: {why}; expected one of {listed}")
    return ext


def check_output_paths(outputs: dict, inputs: dict, name) -> None:
    """Refuse, before any work, output paths that cannot be written or would clobber a file.

    ``outputs`` maps roles to paths (``"plot"`` is the figure, whose extension is checked
    too), ``inputs`` absolute input paths to how messages name them, ``name(role)`` how a
    message names an output.  Raises :class:`InvalidInputError` (bad input, exit 2).
    """
    seen = dict(inputs)
    for role, path in outputs.items():
        full = os.path.abspath(path)
        folder = os.path.dirname(full)
        if not os.path.isdir(folder):
            raise InvalidInputError(f"{path}: the output folder {folder!r} does not exist")
        if os.path.isdir(full):
            raise InvalidInputError(f"{path}: is a folder; expected a file name for {name(role)}")
        if full in seen:
            raise InvalidInputError(f"{path}: {name(role)} would overwrite {seen[full]}")
        seen[full] = name(role)
    if "plot" in outputs:
        require_extra("plot", "--plot")
        _plot_format(outputs["plot"])  # before any work: a wrong extension is bad input


def check_outputs(hand, eye, outputs: dict) -> None:
    """:func:`check_output_paths` for the outputs of :func:`write_outputs` beside the inputs
    ``hand`` and ``eye`` (named HAND and EYE in the messages)."""
    check_output_paths(outputs, {os.path.abspath(hand): FLAGS["hand"], os.path.abspath(eye): FLAGS["eye"]},
                       lambda role: f"the {role} output")


def write_outputs(run: RecordingRun, outputs: dict, *, progress=None) -> dict:
    """Write a run's outputs, all or nothing, and return its JSON document.

    Parameters
    ----------
    run : RecordingRun
        A run that succeeded (:attr:`RecordingRun.ok`).
    outputs : dict
        Paths by role, any of ``"json"`` (the document, ``--json``), ``"aligned_gripper2base"``
        and ``"aligned_target2cam"`` together (the realigned pairs on the hand clock, ``-o``)
        and ``"plot"`` (the figure, in the format of its extension, ``--plot``); checked by
        :func:`check_outputs` beforehand, ideally before the run.
    progress : callable, optional
        Called with ``"plot"`` and ``"write outputs"`` as those steps start.

    Returns
    -------
    dict
        :meth:`RecordingRun.to_dict` with these outputs: what the JSON holds, also when no
        JSON is written.

    Raises
    ------
    ValueError
        The run failed: it has no outputs.
    OSError
        A file cannot be written: none of them is (each goes to a temporary file beside its
        target, and all are renamed into place once all were written).
    """
    if not run.ok:
        raise ValueError(f"the run failed ({run.error}); it has no outputs")
    step = progress if progress is not None else (lambda text: None)
    document = run.to_dict(outputs)
    r = run.realignment
    with _Staging() as staging:
        if "plot" in outputs:
            step("plot")
            _write_plot(staging.path(outputs["plot"]), _plot_format(outputs["plot"]), r, run.hand_stream,
                        run.eye_stream, os.path.basename(run.hand), os.path.basename(run.eye))
        if outputs:
            step("write outputs")
        if "aligned_gripper2base" in outputs:
            t_hand = r.hand_timestamps  # the pairs on the hand clock
            write_poses(staging.path(outputs["aligned_gripper2base"]),
                        PoseStream(t_hand, r.T_gripper2base, name="aligned gripper2base"))
            write_poses(staging.path(outputs["aligned_target2cam"]),
                        PoseStream(t_hand, r.T_target2cam, name="aligned target2cam"))
        if "json" in outputs:
            text = json.dumps(document, indent=2, allow_nan=False)
            with open(staging.path(outputs["json"]), "w", encoding="utf-8", newline="\n") as fh:
                fh.write(text + "\n")
        staging.commit()
    return document


class _Staging:
    """Outputs written to temporary files beside their targets, renamed into place together.

    ``path(target)`` gives a fresh temporary file in the target's folder (same file system,
    so ``os.replace`` is atomic); ``commit()`` renames every one; leaving the ``with``
    block without a commit (any exception) deletes them, so a failed run adds no file.
    """

    def __init__(self):
        self._pending = []  # (temporary, target)

    def path(self, target: str) -> str:
        fd, tmp = _temp_file_beside(target, ".part")
        os.close(fd)
        self._pending.append((tmp, target))
        return tmp

    def commit(self):
        mask = _current_umask()
        done = []
        try:
            for tmp, target in self._pending:
                _publish(tmp, target, mask)
                done.append(target)
        except BaseException:
            # A rename failing after others succeeded: take those back too (all or nothing).
            for target in done:
                with contextlib.suppress(OSError):
                    os.unlink(target)
            raise
        self._pending = []

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        for tmp, _ in self._pending:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        self._pending = []
        return False


def _json_ready(x):
    """Nested dicts/lists with numpy scalars turned into Python numbers and non-finite floats into None."""
    if isinstance(x, dict):
        return {str(k): _json_ready(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_ready(v) for v in x]
    if isinstance(x, np.ndarray):
        return _json_ready(x.tolist())
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(float(x)) else None
    return x


def _write_plot(path, fmt, r, hand, eye, hand_name, eye_name):
    """The figure in format ``fmt``: windowed rotation angles before/after the shift, the offset score."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    to, delta = r.time_offset, r.delta
    window = to.window if to is not None else default_window(hand, eye)
    # The excerpt: from the start of the streams' common span (hand clock), at most _PLOT_SPAN.
    lo = max(hand.start, eye.start + delta)
    hi = min(hand.end, eye.end + delta) - window
    if not hi > lo:
        lo, hi = hand.start, hand.end - window
    hi = min(hi, lo + _PLOT_SPAN)
    step = 0.5 * min(hand.period, eye.period)
    t = lo + step * np.arange(max(int((hi - lo) / step), 1) + 1)
    t_rel = t - lo

    def angle_deg(stream, times):
        a, _, _, ok = windowed_invariants(stream, times, window)
        return np.where(ok, np.degrees(a), np.nan)

    hand_angle = angle_deg(hand, t)
    fig = Figure(figsize=(11, 7.5), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 2)
    # The eye time s of hand time t solves s + delta(s) = t; one step from s = t - delta is
    # exact to rate^2.
    shifted = t - r.delta_at(t - delta)
    after = (f"after: eye shifted by delta = {delta:+.4f} s" if r.clock is None else
             f"after: eye shifted by delta(t), delta_0 = {delta:+.4f} s, {r.clock.rate_ppm:+.4g} ppm")
    for ax, eye_times, title in (
        (axes[1, 0], t, "before: eye at its own timestamps (delta = 0)"),
        (axes[1, 1], shifted, after),
    ):
        ax.plot(t_rel, hand_angle, lw=1.0, label=f"hand ({hand_name})")
        ax.plot(t_rel, angle_deg(eye, eye_times), lw=1.0, ls="--", label=f"eye ({eye_name})")
        ax.set_title(title, fontsize=10)
        ax.set_xlabel(f"hand time - {lo:.3f} s  [s]")
        ax.set_ylabel(f"rotation angle over {window:g} s  [deg]")
        ax.legend(fontsize=8, loc="upper right")
        ax.grid(alpha=0.3)
    if to is not None:
        ok = np.isfinite(to.scores)
        for ax, zoom in ((axes[0, 0], False), (axes[0, 1], True)):
            if zoom:
                half = max(0.25, 10 * to.grid_step)
                sel = ok & (np.abs(to.offsets - delta) <= half)
            else:
                sel = ok
            ax.plot(to.offsets[sel], to.scores[sel], lw=1.0, marker="." if zoom else None, ms=3)
            ax.axvline(delta, color="C3", lw=1.0, label=f"delta = {delta:+.4f} s (score {to.score:.3f})")
            ax.set_xlabel("candidate offset delta [s]")
            ax.set_ylabel("score (mean Pearson r of the invariants)")
            ax.set_title("offset score, near the peak" if zoom else
                         f"offset score over +-{np.max(np.abs(to.offsets)):.3g} s", fontsize=10)
            ax.legend(fontsize=8, loc="lower right")
            ax.grid(alpha=0.3)
    else:
        for ax in axes[0]:
            ax.axis("off")
        axes[0, 0].text(0.0, 0.5, f"delta = {delta:+.6f} s was given (--delta): no offset search",
                        transform=axes[0, 0].transAxes)
    fig.suptitle(f"{PROG}: {hand_name} vs {eye_name}, {r.n_pairs} pairs", fontsize=11)
    # The format is given, not guessed from ``path``: that is the staging file ``.<name>.part``.
    try:
        with open(path, "wb") as fh:
            fig.savefig(fh, format=fmt, dpi=100)
    except OSError:
        raise
    except Exception as exc:  # e.g. .pgf without a LaTeX installation: a write failure, not a crash
        raise OSError(f"matplotlib cannot write the {fmt} figure: {exc}") from exc
