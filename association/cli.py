"""``axxb-realign``: realign two asynchronous pose streams, calibrate X, cross-check it.

Usage::

    axxb-realign HAND EYE [--format auto|csv|tum] [--eye-convention target2cam|cam2target]
                 [--setup eye_in_hand|eye_to_hand] [--method park] [--max-offset 20]
                 [--delta SECONDS] [--subsample N] [--max-pairs 1000]
                 [--time-scale 1] [--hand-time-scale S] [--eye-time-scale S]
                 [--estimate-scale] [--clock-drift]
                 [--columns C] [--hand-columns C] [--eye-columns C]
                 [--hand-topic T] [--eye-topic T] [--hand-frames P,C] [--eye-frames P,C]
                 [--receive-time]
                 [-o aligned.csv] [--json result.json] [--plot figure.png|.pdf|.svg|...]
                 [--strict] [--progress | --no-progress]
    axxb-realign BAG --hand-topic T|--hand-frames P,C --eye-topic T|--eye-frames P,C [options]
    axxb-realign --list BAG   (or: axxb-realign BAG --list)
    axxb-realign --batch MANIFEST [--output-dir DIR] [--scheduler tcp://host:8786] [--workers N]

``HAND`` and ``EYE`` are pose files (CSV or TUM) or ROS bags (ROS 1 ``.bag``, ROS 2 sqlite3 or
mcap; the ``[ros]`` extra): a bag's pose topic (``--hand-topic``) or the transform between two
tf frames (``--hand-frames base_link,tool0``), header stamps unless ``--receive-time``.  One
bag that holds both streams is named once (``axxb-realign rec.bag --hand-frames
base_link,tool0 --eye-topic /camera/pose``; ``rec.bag rec.bag ...`` means the same), and its
two streams must then be told apart by those flags.  ``--list BAG`` (or ``BAG --list``) prints
a bag's topics and tf frames, with the flags that read them.  Bag errors name these flags,
not :func:`axxb_cv.association.read_bag_stream`'s keywords
(:func:`axxb_cv.association.bags.with_flags`).  ``--batch`` runs a
fleet of recordings (:mod:`axxb_cv.association.fleet`; ``axxb-realign --batch --help``).

``HAND`` holds gripper2base on the robot's clock, ``EYE`` the sensor's poses on its own
clock (target2cam by default, as ``cv2.solvePnP`` gives; ``--eye-convention cam2target``
for the camera's pose in the target frame, e.g. the ETH hand_eye_calibration files), both
in the CSV or TUM layout of :func:`axxb_cv.association.read_poses`.  The tool is a thin layer over
the library: :func:`axxb_cv.association.read_poses`, :func:`axxb_cv.association.realign` (time offset from
the screw invariants, pairing, :func:`axxb_cv.calibrate_hand_eye`) and
:func:`axxb_cv.association.crosscheck` (the batch method on the unpaired streams).

Time units
----------
``--time-scale S`` gives the seconds per unit of both files' time column (``1e-9`` for
nanoseconds); ``--hand-time-scale`` and ``--eye-time-scale`` override it for one file (a
robot logging nanoseconds and a camera logging seconds: ``--hand-time-scale 1e-9``).
Without them, each file's unit is read off its stamps
(:func:`axxb_cv.association.io.guess_time_unit`: the size of Unix epoch stamps names the
unit, and so does the median spacing of a pose stream at 2-2000 Hz): stamps in
milliseconds, microseconds or nanoseconds are converted with one warning that names the
unit, the factor and the flag that sets it (``--time-scale`` when both files are converted
alike, the file's own flag otherwise), and a file whose unit cannot be told (a spacing of
0.5 is 2 Hz in seconds or 2 kHz in milliseconds) is bad input, exit 2, with the flag to add.
A flag given is used as it is, without a warning.  Before pairing, the streams are checked
(:mod:`axxb_cv.association.checks`): stamps that look like Unix epoch time in another unit
than the other file's, or a rate no pose stream has, give a warning naming the flag to add.

Quaternion order
----------------
Files hold ``qx, qy, qz, qw``.  A file written scalar-first (``qw, qx, qy, qz``) without a
header naming its columns gives a wrong X that the cross-check does not confirm; only
then (the cost of the check is paid by a failed fit alone), each file re-read scalar-first
is scored by the time offset's motion invariants, and an order that scores clearly better
is calibrated: when the cross-check then agrees, a ``WARNING:`` line says so and names the
``--columns`` value that reads the file (``--eye-columns 0,1,2,3,5,6,7,4``).

Swapped files
-------------
``axxb-realign EYE HAND`` is a consistent problem: it has an exact X, small residuals and a
cross-check that agrees, but that X is not the hand-eye transform.  Robots log their pose
at 100-1000 Hz and cameras at 15-60 Hz, so when HAND is more than 1.5 times slower than EYE
a line starting ``WARNING: `` on stderr says the files are probably swapped;
the warning is also in the JSON's ``warnings``.  The summary gives both rates.

Method
------
The default is ``--method park`` (Park & Martin's closed form), not
``calibrate_hand_eye``'s default ``maximum_likelihood``: on realigned streams the pairs are
many and spread over the recording, so the closed form is about as accurate, and on the
inconsistent pairs this tool exists to catch (a wrong ``--eye-convention``) it is much
faster: it is one solve, while maximum likelihood iterates on data that no X fits.
``benchmarks/bench_realign.py`` times the steps on an hour of simulated streams, with the
errors of X against the simulation's truth.

``--method maximum_likelihood`` (or any method of ``calibrate_hand_eye``) is one flag away.

Unknown eye scale
-----------------
``--estimate-scale`` is for an eye whose translations are known only up to a factor
``lambda`` (monocular visual odometry: ``t_eye = lambda t_true``).  The time offset then
rests on the rotation angles alone (the translations along the screw axes carry the unknown,
possibly drifting, scale), and the calibration estimates ``lambda`` with X, which is in the
hand's length unit; the default method becomes ``andreff`` (Andreff's scaled linear form, a
closed form); ``--method maximum_likelihood`` is the other method that can, any other is
refused with exit 2.  The summary prints ``lambda`` and its standard error, the JSON has
``scale`` and ``scale_std`` (null without the flag), and the cross-check compares X with the
eye's translations divided by ``lambda``.

Clocks that drift
-----------------
Two free-running clocks differ by an offset and a rate (50 ppm is 180 ms an hour).
``--clock-drift`` pairs with the line ``delta(t) = delta_0 + rate (t - t_0)`` instead of one
offset (``t`` on the eye clock, ``t_0`` the middle of the eye stream;
:mod:`axxb_cv.association.clock`): the summary gives ``delta_0``, the rate in ppm and
their standard errors, the JSON's ``clock_model`` has ``delta_0_s``, ``delta_0_std_s``,
``rate_ppm``, ``rate_std_ppm``, ``t_0_s`` and the segment offsets the line rests on.
Without the flag the cross-check still compares the offsets at the start and the end of
the recording: when they differ by more than 5 sigma and 2 ms, a warning says "the clocks
drift by about N ppm" and to use ``--clock-drift``.

Outputs
-------
stdout
    A summary: the streams, the time offset ``delta`` (the eye sample stamped ``t`` was
    taken at hand time ``t + delta``), the pairs used, X as a matrix and as
    translation + rotation vector, the residuals and the cross-check verdict.
``--json PATH``
    :meth:`axxb_cv.association.Realignment.to_dict` (``time_offset_s``, ``n_pairs``, ``X`` as 4x4
    nested lists, ``method``, ``setup``, ``eye_convention``, residuals, ``scale`` and
    ``scale_std``, diagnostics, the time-offset block) plus ``crosscheck``
    (:meth:`axxb_cv.association.CrossCheck.to_dict`: ``agree``, ``rotation_deviation_deg``,
    ``translation_deviation``, ``verdict``, ...),
    ``clock_model`` (``model``, ``delta_0_s``, ``rate_ppm``, their standard errors, ``t_0_s``),
    ``X_frame``, ``translation``, ``rotation_vector_rad``, ``inputs`` (per file: path,
    convention, poses, start, duration, ``rate_hz``, ``time_scale``), ``outputs`` and
    ``warnings`` (every warning of the run, in the command's spelling: flags, not
    keywords).  Strict JSON: non-finite numbers are written as null.
``-o PATH``
    The realigned pairs the calibration used, as two pose files in the project's CSV layout
    (header ``t,x,y,z,qx,qy,qz,qw``, readable by :func:`axxb_cv.association.read_poses`):
    ``<stem>_gripper2base<ext>`` and ``<stem>_target2cam<ext>`` beside ``PATH``
    (``-o out/aligned.csv`` writes ``out/aligned_gripper2base.csv`` and
    ``out/aligned_target2cam.csv``).  Row ``k`` of one is paired with row ``k`` of the
    other; both carry the same timestamps, on the **hand clock** (the eye stamp plus
    ``delta``, or plus ``delta(t)`` with ``--clock-drift``).  The eye poses are converted to target2cam whatever ``--eye-convention``
    says.  ``--max-pairs 0`` writes (and calibrates on) every pair that could be formed.
``--plot PATH``
    A figure (matplotlib, imported only for this option) in the format of ``PATH``'s
    extension: any that matplotlib's canvas supports (``.png``, ``.pdf``, ``.svg``,
    ``.eps``, ...; another extension is refused with exit 2 and the list): the rotation
    angle of the windowed motions of both streams before and after the shift by
    ``delta``, and the time-offset score against the candidate offsets.

Exit codes
----------
0
    Success, including a cross-check that **disagrees**: that is a result, reported by a
    line starting ``WARNING: cross-check DISAGREES`` on stderr (printed once: the summary on
    stdout gives the figures, ``cross-check  DISAGREES: ...``, not the warning again), and by
    ``crosscheck.agree = false`` in the JSON.  With ``--strict`` it is exit 1 instead.
1
    The calibration failed (:class:`axxb_cv.errors.HandEyeError` other than bad input, e.g.
    :class:`axxb_cv.errors.DegenerateMotionError`: the motions cannot determine X, too few
    pairs overlap), the outputs could not be written, or ``--strict`` and the cross-check
    disagrees.
2
    Bad input: command line errors (including a ``--plot`` extension matplotlib cannot
    write), missing or malformed files (:class:`axxb_cv.association.PoseFileError`: the
    message names the file, the line and the rule), or other
    :class:`axxb_cv.errors.InvalidInputError` (streams that do not overlap within
    ``--max-offset``, ...).

The rule is the one of ``python -m axxb_cv`` (:mod:`axxb_cv.exit_codes`).  Messages name
flags, not the library's keywords (``--eye-convention cam2target``, not
``eye_convention='cam2target'``): both spellings come from one table,
:data:`axxb_cv.association.options.FLAGS`.

Whatever the exit code, a failed run leaves no output file behind: every output is
written to a temporary file in its target folder and renamed into place (``os.replace``)
only after all of them were written, so an existing file from an earlier run is either
replaced whole or left untouched.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import shlex
import sys
import warnings

import numpy as np

from axxb_cv import geometry as geo
from axxb_cv.exit_codes import EXIT_BAD_INPUT, EXIT_FAILURE, EXIT_OK
from axxb_cv.errors import HandEyeError, InvalidInputError
from axxb_cv.optional_dependencies import require_extra

from .checks import stream_warnings
from .crosscheck import crosscheck
from .bags import BAG_FLAGS, bag_flag, is_bag, list_bag, read_bag_stream, with_flags
from .io import FORMATS, PoseFileError, _current_umask, _publish, _temp_file_beside, read_poses, write_poses
from .io import TimeUnitWarning, _unit_name, column_order
from .options import FLAGS, STREAM_FLAGS, cli_text, format_value, hint, hinted, message_of
from axxb_cv.streams import EYE_CONVENTIONS, PoseStream

from .realign import DEFAULT_MAX_PAIRS, realign
from .time_offset import CHANNELS, WARNING_KINDS, estimate_time_offset

__all__ = ["main", "build_parser", "aligned_paths", "time_scales", "plot_formats", "DEFAULT_METHOD",
           "DEFAULT_SCALE_METHOD",
           "EXIT_OK", "EXIT_FAILURE", "EXIT_BAD_INPUT"]

PROG = "axxb-realign"
# EXIT_OK, EXIT_FAILURE, EXIT_BAD_INPUT (0, 1, 2) come from axxb_cv.exit_codes: one rule for
# both commands.
#: The default ``--method`` (the module notes say why).
DEFAULT_METHOD = "park"
#: The default ``--method`` with ``--estimate-scale``: the closed form that estimates a scale.
DEFAULT_SCALE_METHOD = "andreff"
# The kinds of warning association.checks gives; the command runs the checks itself.
_CHECK_KINDS = ("time_unit", "swapped_streams")
# Warnings of these kinds also get a line of their own, like the cross-check's: they mean
# the answer printed above is probably wrong.
_LOUD_KINDS = ("swapped_streams", "quaternion_order")
# A file re-read with the quaternions scalar-first is calibrated only when its time-offset
# score (a correlation, at most 1) beats that of the file as read by this much.
_ORDER_SCORE_GAIN = 0.05
# ``--list``'s value when it comes after the bag (``BAG --list``): the bag is then HAND.
_LIST_HAND = object()
# The plot's signal panels show at most this much of the recording (seconds): an hour at
# full length would be a solid band.
_PLOT_SPAN = 60.0


# ----------------------------------------------------------------------------------
# command line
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


def run_with_exit_codes(run, error) -> int:
    """``run()``'s exit code, with the library's errors mapped to the commands' exit codes.

    ``error(text)`` prints one line on stderr.  Bad input (a malformed file, an invalid
    argument) is 2, a calibration that failed or outputs that could not be written 1, an
    interrupt 130; nothing is raised.
    """
    try:
        return run()
    except PoseFileError as exc:  # "path:line: rule"
        error(cli_text(exc))
        return EXIT_BAD_INPUT
    except InvalidInputError as exc:
        error(cli_text(exc))
        return EXIT_BAD_INPUT
    except HandEyeError as exc:
        error(f"calibration failed: {cli_text(exc)}")
        return EXIT_FAILURE
    except OSError as exc:
        error(f"cannot write the outputs: {exc}")
        return EXIT_FAILURE
    except KeyboardInterrupt:
        error("interrupted; no output written")
        return 130


def _methods():
    from axxb_cv.solvers import available_methods
    return available_methods()


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``axxb-realign`` (see the module notes); flag names from :data:`FLAGS`."""
    p = argparse.ArgumentParser(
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
    p.add_argument(FLAGS["format"], choices=("auto",) + FORMATS, default="auto",
                   help="file format of both inputs (default: auto: CSV with comma, semicolon or tab separators, TUM when whitespace separates the fields)")
    p.add_argument(FLAGS["eye_convention"], choices=EYE_CONVENTIONS, default="target2cam",
                   help="what EYE holds: target2cam (the target's pose in the camera frame, cv2.solvePnP) or "
                        "cam2target (the camera's pose in the target frame) (default: target2cam)")
    p.add_argument(FLAGS["setup"], choices=("eye_in_hand", "eye_to_hand"), default="eye_in_hand",
                   help="eye_in_hand: X = cam2gripper; eye_to_hand: X = cam2base (default: eye_in_hand)")
    methods = _methods()
    p.add_argument(FLAGS["method"], choices=methods, default=None, metavar="METHOD",
                   help=f"hand-eye method of axxb_cv.calibrate_hand_eye (default: {DEFAULT_METHOD}, a closed form: "
                        "as accurate as maximum_likelihood on realigned streams and faster, see below; "
                        f"{DEFAULT_SCALE_METHOD} with {FLAGS['estimate_scale']}); one of " + ", ".join(methods))
    p.add_argument(FLAGS["max_offset"], type=_positive_float, default=20.0, metavar="SECONDS",
                   help="search the clock offset in [-SECONDS, SECONDS] (default: 20)")
    p.add_argument(FLAGS["delta"], type=_finite_float, default=None, metavar="SECONDS",
                   help="use this clock offset instead of estimating it (eye stamp t = hand time t + delta)")
    p.add_argument(FLAGS["subsample"], type=_positive_int, default=None, metavar="N",
                   help="keep every N-th candidate pair before the --max-pairs cap")
    p.add_argument(FLAGS["max_pairs"], type=_max_pairs, default=DEFAULT_MAX_PAIRS, metavar="N",
                   help=f"calibrate on at most N pairs spread over the recording (default: {DEFAULT_MAX_PAIRS}; "
                        "0: all)")
    p.add_argument(FLAGS["time_scale"], type=_positive_float, default=None, metavar="S",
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
    p.add_argument(FLAGS["columns"], default=None, metavar="COLUMNS",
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


def method_of(args) -> str:
    """The method to run: ``--method``, else :data:`DEFAULT_SCALE_METHOD` with
    ``--estimate-scale`` and :data:`DEFAULT_METHOD` without."""
    if args.method is not None:
        return args.method
    return DEFAULT_SCALE_METHOD if args.estimate_scale else DEFAULT_METHOD


def time_scales(args) -> tuple[float | None, float | None]:
    """Seconds per unit of HAND's and EYE's time column: the per-file flag, else ``--time-scale``.

    None for a file with neither: its unit is read off its stamps (:func:`_time_units`).
    """
    hand = args.hand_time_scale if args.hand_time_scale is not None else args.time_scale
    eye = args.eye_time_scale if args.eye_time_scale is not None else args.time_scale
    return hand, eye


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


def aligned_paths(output: str) -> tuple[str, str]:
    """The two files ``-o output`` writes: ``<stem>_gripper2base<ext>``, ``<stem>_target2cam<ext>``."""
    stem, ext = os.path.splitext(output)
    ext = ext or ".csv"
    return f"{stem}_gripper2base{ext}", f"{stem}_target2cam{ext}"


def _check_outputs(args) -> dict:
    """Output paths by role, checked before any work: folders exist, no clash with inputs or each other."""
    outputs = {}
    if args.output:
        outputs["aligned_gripper2base"], outputs["aligned_target2cam"] = aligned_paths(args.output)
    if args.json:
        outputs["json"] = args.json
    if args.plot:
        outputs["plot"] = args.plot
    check_output_paths(outputs, {os.path.abspath(args.hand): "HAND", os.path.abspath(args.eye): "EYE"},
                       lambda role: f"the {role} output")
    return outputs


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


# ----------------------------------------------------------------------------------
# atomic outputs
# ----------------------------------------------------------------------------------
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


# ----------------------------------------------------------------------------------
# progress
# ----------------------------------------------------------------------------------
class _Progress:
    """A step progress bar on stderr (tqdm), or nothing."""

    def __init__(self, steps, enabled):
        self._bar = None
        if enabled:
            # tqdm is a core dependency (pyproject); imported here since only the bar needs it.
            from tqdm import tqdm

            self._bar = tqdm(total=len(steps), file=sys.stderr, leave=False, unit="step",
                             bar_format="{desc:<28} {bar} {n_fmt}/{total_fmt} [{elapsed}]")

    def step(self, text):
        if self._bar is not None:
            if self._bar.n or self._bar.desc:
                self._bar.update(1)
            self._bar.set_description_str(text)

    def close(self):
        if self._bar is not None:
            self._bar.update(self._bar.total - self._bar.n)
            self._bar.close()
            self._bar = None


# ----------------------------------------------------------------------------------
# the figure
# ----------------------------------------------------------------------------------
def _write_plot(path, fmt, r, hand, eye, hand_name, eye_name):
    """The figure in format ``fmt``: windowed rotation angles before/after the shift, the offset score."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from .invariants import windowed_invariants
    from .time_offset import default_window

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


# ----------------------------------------------------------------------------------
# summary
# ----------------------------------------------------------------------------------
def _stream_text(stream: PoseStream, path: str) -> str:
    gaps = len(stream.gaps)
    return (f"{path}: {len(stream):,} poses over {stream.duration:.2f} s at {stream.rate:.4g} Hz"
            + (f", {gaps} gap{'s' if gaps != 1 else ''} > {stream.max_gap:.3g} s" if gaps else ""))


def _summary(args, r, check, hand, eye, result_dict, outputs, notes, loud=False, figures=None) -> list[str]:
    res = r.result
    frame = result_dict["X_frame"]
    lines = [
        f"hand  {_stream_text(hand, args.hand)} (gripper2base)",
        f"eye   {_stream_text(eye, args.eye)} ({args.eye_convention})",
    ]
    to = r.time_offset
    if to is None:
        lines.append(f"time offset  delta = {r.delta:+.6f} s (given)")
    elif r.clock is None:
        lines.append(f"time offset  delta = {r.delta:+.6f} s +- {to.std_error * 1e3:.2g} ms "
                     f"(score {to.score:.3f}; the eye sample stamped t was taken at hand time t + delta)")
    else:
        k = r.clock
        ends = k.delta_at(np.array([eye.start, eye.end]))
        lines.append(f"time offset  delta(t) = delta_0 + rate (t - t_0): delta_0 = {k.delta_0:+.6f} s +- "
                     f"{k.delta_0_std * 1e3:.2g} ms, rate = {k.rate_ppm:+.3f} +- {k.rate_std_ppm:.2g} ppm, "
                     f"t_0 = {k.t_0:.3f} s (eye clock, the middle of the stream; score {to.score:.3f}; the eye "
                     "sample stamped t was taken at hand time t + delta(t))")
        lines.append(f"clock drift  delta from {ends[0]:+.6f} s at the start to {ends[1]:+.6f} s at the end "
                     f"({(ends[1] - ends[0]) * 1e3:+.4g} ms), from {int(k.segment_used.sum())} of "
                     f"{len(k.segment_used)} segments")
    lines.append(f"pairs        {r.n_pairs:,} used of {r.n_candidates:,} candidates; {r.n_dropped:,} eye samples "
                 "without a trustworthy hand pose (outside the hand stream or near a gap)")
    rv = geo.so3_log(res.R)
    with np.printoptions(precision=6, suppress=True, floatmode="fixed"):
        lines.append(f"X = {frame} ({args.setup}, method {res.method}, {res.n_motions:,} motions):")
        lines.extend("    " + row for row in np.array2string(res.X).splitlines())
        unit = "the hand's length unit" if res.scale is not None else "input length unit"
        lines.append(f"translation      = {np.array2string(res.t)} ({unit})")
        lines.append(f"rotation vector  = {np.array2string(rv)} rad "
                     f"({np.degrees(np.linalg.norm(rv)):.3f} deg)")
    if res.scale is not None:
        lines.append(f"eye scale    lambda = {res.scale:.6g} +- {res.scale_std:.2g} (the eye's length unit per the "
                     "hand's: its translations are lambda times the hand's; X is in the hand's unit)")
    lines.append(f"residuals    RMS rotation {res.rms_rotation_deg:.4f} deg, "
                 f"RMS translation {res.rms_translation:.6g}"
                 + (" (hand's unit)" if res.scale is not None else ""))
    # A disagreement is a warning, printed once, on stderr (_loud_disagreement): the summary
    # gives its figures, not its text again.
    if check["agree"]:
        lines.append(f"cross-check  {check['verdict']}"
                     + (" (but see the warning on stderr: it does not catch that)" if loud else ""))
    else:
        head = "DISAGREES" if check["verdict"].startswith("DISAGREE") else "NOT CONFIRMED"
        lines.append(f"cross-check  {head}: {figures or 'the check could not be made'} "
                     "(the warning on stderr says why and what to try)")
    for note in notes:
        lines.append(f"warning: {note}")
    for role, path in outputs.items():
        lines.append(f"wrote {path} ({role.replace('_', ' ')})")
    return lines


# ----------------------------------------------------------------------------------
# the run
# ----------------------------------------------------------------------------------
def _error(text):
    print(f"{PROG}: error: {text}", file=sys.stderr)


def _run(args) -> int:
    outputs = _check_outputs(args)
    show = args.progress if args.progress is not None else sys.stderr.isatty()
    steps = ["read HAND", "read EYE", "time offset, pairs, X", "residuals", "cross-check"]
    steps += ["plot"] * ("plot" in outputs) + ["write outputs"] * bool(outputs)
    progress = _Progress(steps, show)
    try:
        return _run_steps(args, outputs, progress)
    finally:
        progress.close()


def _read(path, role, args, scale, sink):
    """``read_poses`` (or ``read_bag_stream``) of one input; its warnings go to ``sink`` as
    ``(role, message)``."""
    # A warning of its own per file: read_poses does not know whether it reads HAND or
    # EYE, and its time-scale hint must name the flag of that file.
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            if is_bag(path):
                if scale is not None and scale != 1.0:
                    raise InvalidInputError(f"{path}: a bag's stamps are seconds already; "
                                            f"{FLAGS['time_scale']} applies to pose files only")
                frames = getattr(args, f"{role}_frames")
                try:
                    return read_bag_stream(path, topic=getattr(args, f"{role}_topic"),
                                           frames=None if frames is None else tuple(frames.split(",")),
                                           use_receive_time=args.receive_time)
                except InvalidInputError as exc:  # BagError too: its message in this input's flags
                    raise with_flags(exc, role) from None
            columns = getattr(args, f"{role}_columns") or args.columns
            return read_poses(path, format=args.format, time_scale=scale, columns=columns)
        finally:
            sink.extend((role, w.message) for w in caught)


def _notes(file_warnings, checks, caught, later) -> list:
    """Every warning of the run, in order, as ``(kind, text with flags)``.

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
        out.append((getattr(m, "kind", None), cli_text(m, stream=role)))
    out += [(c.kind, cli_text(c)) for c in checks]
    # calibrate_hand_eye both warns and lists its diagnostics; "later" has them labelled.
    labelled = {text for _, text in later}
    out += [(None, text) for text in (cli_text(w.message) for w in caught)
            if f"calibration: {text}" not in labelled]
    return out + later


def _time_units(args, file_warnings, hand_scale, eye_scale):
    """The time scales HAND and EYE were read with, and one warning for stamps converted alike.

    ``hand_scale`` and ``eye_scale`` are those of :func:`time_scales` (None: read off the
    stamps by :func:`~axxb_cv.association.read_poses`, which says what it found in a
    :class:`~axxb_cv.association.io.TimeUnitWarning` in ``file_warnings``).  Two files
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
    paths = {"hand": args.hand, "eye": args.eye}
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

    ``unclear`` maps roles to their :class:`~axxb_cv.association.io.TimeUnitGuess`,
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


def _quaternion_order_note(args, hand, eye, r, realign_options):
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
    files = [role for role, path in (("hand", args.hand), ("eye", args.eye)) if not is_bag(path)]
    trials = [(role,) for role in reversed(files)] + ([tuple(files)] if len(files) == 2 else [])
    if not trials:
        return None
    flipped = {"hand": _scalar_first(hand) if "hand" in files else None,
               "eye": _scalar_first(eye) if "eye" in files else None}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the trials' own warnings are not the run's
        to = r.time_offset
        plain = to is not None and to.model == "offset" and tuple(to.channels) == CHANNELS
        base = to.score if plain else _offset_score(hand, eye, args.max_offset)
        if base is None or base > 1.0 - _ORDER_SCORE_GAIN:
            return None  # the invariants already match: the quaternions are read right
        scored = []
        for roles in trials:
            h = flipped["hand"] if "hand" in roles else hand
            e = flipped["eye"] if "eye" in roles else eye
            score = _offset_score(h, e, args.max_offset)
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
        given = getattr(args, f"{role}_columns") or args.columns
        order = list(column_order(getattr(args, role), format=args.format, columns=given))
        order[4:] = order[5:] + order[4:5]  # qx, qy, qz from the columns after the one read as qx
        values[role] = ",".join(str(c) for c in order)
    per_file = any(getattr(args, f"{role}_columns") for role in roles)
    both = len(roles) == 2 and values["hand"] == values["eye"] and not per_file
    fixes = ([hint("columns", values["hand"])] if both else
             [hint("columns", values[role], stream=role) for role in roles])
    which = " and ".join(f"{FLAGS[role]} ({getattr(args, role)})" for role in roles)
    parts = [f"the quaternions of {which} are probably scalar-first, (qw, qx, qy, qz), while they are read as "
             f"(qx, qy, qz, qw): read scalar-first, X fits its pairs with an RMS rotation residual of {after:.3g} deg "
             f"instead of {before:.3g} deg, the time offset is {alt.delta:+.6f} s and the cross-check agrees (this, "
             "not the cross-check's likely causes, explains its verdict); add "]
    for k, fix in enumerate(fixes):
        parts += [" and " if k else "", fix]
    return cli_text(hinted(*parts, kind="quaternion_order"))


def _run_steps(args, outputs, progress) -> int:
    hand_scale, eye_scale = time_scales(args)
    file_warnings, checks, later = [], [], []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ok = False
        try:
            progress.step("reading HAND")
            hand = _read(args.hand, "hand", args, hand_scale, file_warnings)
            progress.step("reading EYE")
            eye = _read(args.eye, "eye", args, eye_scale, file_warnings)
            hand_scale, eye_scale = _time_units(args, file_warnings, hand_scale, eye_scale)
            # Checked here, with the time scales actually used, rather than taken from
            # realign (which assumes time_scale=1): the hints then give the right value, and
            # they are known when realign fails (files in different units do not overlap).
            checks = stream_warnings(hand, eye, hand_time_scale=hand_scale, eye_time_scale=eye_scale)
            progress.step("time offset, pairs, X")
            realign_options = dict(delta=args.delta, max_offset=args.max_offset,
                                   eye_convention=args.eye_convention, subsample=args.subsample,
                                   max_pairs=args.max_pairs or None, method=method_of(args), setup=args.setup,
                                   estimate_scale=args.estimate_scale,
                                   clock_model="offset+drift" if args.clock_drift else "offset")
            r = realign(hand, eye, **realign_options)
            progress.step("residuals")
            r.result.rms_rotation_deg  # noqa: B018 - computes and caches the residuals
            progress.step("cross-check")
            try:
                c = crosscheck(r)
                check = c.to_dict()
                check["verdict"] = cli_text(c.verdict)
                check["warnings"] = [cli_text(w) for w in c.warnings]
                if check["drift"] is not None and c.drift.warning is not None:
                    check["drift"]["warning"] = cli_text(c.drift.warning)
                crosscheck_notes = [(getattr(w, "kind", None), f"cross-check: {cli_text(w)}") for w in c.warnings]
                figures = c.figures()
            except HandEyeError as exc:
                # The calibration stands; only the check could not be made: a loud result, not a crash.
                check = {"agree": False, "rotation_deviation_deg": None, "translation_deviation": None,
                         "verdict": cli_text(hinted("CANNOT CROSS-CHECK: ", message_of(exc))),
                         "likely_causes": ["data"], "batch_error": cli_text(exc), "drift": None, "warnings": []}
                crosscheck_notes = []
                figures = None

            frame = "cam2gripper" if args.setup == "eye_in_hand" else "cam2base"
            result = r.to_dict()
            result["diagnostics"] = [cli_text(d) for d in r.result.diagnostics]
            if result["time_offset"] is not None:
                result["time_offset"]["warnings"] = [cli_text(w) for w in r.time_offset.warnings]
            result.update({
                "X_frame": frame,
                "translation": r.result.t.tolist(),
                "rotation_vector_rad": geo.so3_log(r.result.R).tolist(),
                "crosscheck": check,
                "inputs": {
                    "hand": {"path": args.hand, "convention": "gripper2base", "n": len(hand),
                             "start_s": hand.start, "duration_s": hand.duration, "rate_hz": hand.rate,
                             "time_scale": hand_scale},
                    "eye": {"path": args.eye, "convention": args.eye_convention, "n": len(eye),
                            "start_s": eye.start, "duration_s": eye.duration, "rate_hz": eye.rate,
                            "time_scale": eye_scale},
                },
                "outputs": dict(outputs),
            })
            # realign's own checks of the streams repeat ours (with time_scale=1 assumed); its
            # time-offset warnings, also in the diagnostics, are listed once, as such.
            later += [(getattr(w, "kind", None), cli_text(w)) for w in r.warnings
                      if getattr(w, "kind", None) not in _CHECK_KINDS + WARNING_KINDS]
            if r.time_offset is not None:
                later += [(getattr(w, "kind", None), f"time offset: {cli_text(w)}") for w in r.time_offset.warnings]
            later += [(None, f"calibration: {cli_text(d)}") for d in r.result.diagnostics
                      if getattr(d, "kind", None) not in WARNING_KINDS]
            later += crosscheck_notes
            if not check["agree"]:
                # Only a fit that already failed pays for re-reading the quaternions.
                order_note = _quaternion_order_note(args, hand, eye, r, realign_options)
                if order_note is not None:
                    later.append(("quaternion_order", order_note))
            ok = True
        finally:
            notes = _notes(file_warnings, checks, caught, later)
            # When a later step fails the warnings may explain why (a file in nanoseconds
            # makes the streams not overlap), so they go to stderr then.
            if not ok:
                progress.close()
                for _, note in notes:
                    print(f"{PROG}: warning: {note}", file=sys.stderr)
    result["warnings"] = [note for _, note in notes]

    disagree = not check["agree"]
    if disagree and args.strict:
        progress.close()
        for kind, note in notes:
            if kind == "quaternion_order":  # the reason for the disagreement, and its fix
                print(f"WARNING: {note}", file=sys.stderr, flush=True)
        _loud_disagreement(check)
        _error("--strict: the cross-check disagrees; no output written")
        return EXIT_FAILURE

    with _Staging() as staging:
        if "plot" in outputs:
            progress.step("plot")
            _write_plot(staging.path(outputs["plot"]), _plot_format(outputs["plot"]), r, hand, eye,
                        os.path.basename(args.hand), os.path.basename(args.eye))
        if outputs:
            progress.step("write outputs")
        if args.output:
            t_hand = r.hand_timestamps  # the pairs on the hand clock
            write_poses(staging.path(outputs["aligned_gripper2base"]),
                        PoseStream(t_hand, r.T_gripper2base, name="aligned gripper2base"))
            write_poses(staging.path(outputs["aligned_target2cam"]),
                        PoseStream(t_hand, r.T_target2cam, name="aligned target2cam"))
        if args.json:
            text = json.dumps(_json_ready(result), indent=2, allow_nan=False)
            with open(staging.path(outputs["json"]), "w", encoding="utf-8", newline="\n") as fh:
                fh.write(text + "\n")
        staging.commit()
    progress.close()

    loud = [note for kind, note in notes if kind in _LOUD_KINDS]
    quiet = [note for kind, note in notes if kind not in _LOUD_KINDS]
    # Flushed before the warnings: with stdout and stderr merged (2>&1) they follow the summary.
    print("\n".join(_summary(args, r, check, hand, eye, result, outputs, quiet, bool(loud), figures)), flush=True)
    # Warnings go to stderr only, each once: the summary on stdout does not repeat them.
    for note in loud:
        print(f"WARNING: {note}", file=sys.stderr, flush=True)
    if disagree:
        _loud_disagreement(check)
    return EXIT_OK


def _loud_disagreement(check):
    """The verdict on a line of its own that no one can miss, on stderr (only: once, also in ``2>&1``)."""
    verdict = check["verdict"]
    head = ("WARNING: cross-check could not confirm X: " if verdict.startswith("CANNOT")
            else "WARNING: cross-check DISAGREES: ")
    for prefix in ("DISAGREE: ", "CANNOT CROSS-CHECK: "):
        if verdict.startswith(prefix):
            verdict = verdict[len(prefix):]
    print(head + verdict, file=sys.stderr, flush=True)


def _resolve_inputs(parser, args) -> None:
    """``args.list`` as the bag to list, ``args.eye`` filled in for one bag that holds both streams.

    ``BAG --list`` lists ``BAG``; ``BAG --hand-topic A --eye-topic B`` reads both streams from
    ``BAG``.  The command-line errors (argparse's exit 2): ``--list`` without a bag or with two;
    one input that is no bag; one bag read the same way for HAND and EYE.
    """
    hand, eye = FLAGS["hand"], FLAGS["eye"]
    if args.list is _LIST_HAND:
        if args.hand is None or args.eye is not None:
            parser.error("--list prints one bag: --list BAG or BAG --list"
                         + ("" if args.hand is None else f", got {args.hand} and {args.eye}"))
        args.list = args.hand
        return
    if args.list is not None:
        if args.hand is not None:
            parser.error(f"--list prints one bag: --list BAG or BAG --list, got {args.list} and {args.hand}")
        return
    if args.hand is None:
        parser.error(f"{hand} and {eye} are required (or one ROS bag holding both streams, or --list BAG, "
                     "or --batch MANIFEST)")
    if args.eye is None:
        if not is_bag(args.hand):
            parser.error(f"{eye} is required: {args.hand} is not a ROS bag, and only a bag holds both streams")
        args.eye = args.hand
    same_file = os.path.abspath(args.hand) == os.path.abspath(args.eye)
    if same_file and is_bag(args.hand) and (args.hand_topic, args.hand_frames) == (args.eye_topic, args.eye_frames):
        given = args.hand_topic or args.hand_frames
        what = (f"{hand} and {eye} would be the same stream ({given} for both)" if given
                else f"the bag is read for both {hand} and {eye}")
        choices = {s: f"{bag_flag('topic', s)} TOPIC or {bag_flag('frames', s)} PARENT,CHILD" for s in ("hand", "eye")}
        parser.error(f"{args.hand}: {what}; say which stream is which with {choices['hand']} and {choices['eye']} "
                     f"(axxb-realign --list {shlex.quote(args.hand)} shows the bag's topics and tf frames)")


def main(argv=None) -> int:
    """Run ``axxb-realign`` with ``argv`` (default ``sys.argv[1:]``); returns the exit code.

    See the module notes for the options, the outputs and the exit codes (0 success,
    1 calibration failure, 2 bad input).  Never raises for bad input or a failed
    calibration: it prints ``axxb-realign: error: ...`` on stderr and returns the code.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    if any(a == "--batch" or a.startswith("--batch=") for a in argv):
        # A fleet of recordings has its own options and outputs: association/fleet_cli.py.
        from .fleet_cli import main as batch_main
        return batch_main(argv)
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        _resolve_inputs(parser, args)
    except SystemExit as exc:  # argparse has printed the usage and the error
        return exc.code if isinstance(exc.code, int) else EXIT_BAD_INPUT
    def run():
        if args.list is not None:
            print(list_bag(args.list).text(flags=True))
            return EXIT_OK
        return _run(args)

    return run_with_exit_codes(run, _error)


if __name__ == "__main__":
    sys.exit(main())
