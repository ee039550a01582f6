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
(:func:`axxb_cv.association._bags.with_flags`).  ``--batch`` runs a
fleet of recordings (:mod:`axxb_cv.association.fleet`; ``axxb-realign --batch --help``).

``HAND`` holds gripper2base on the robot's clock, ``EYE`` the sensor's poses on its own
clock (target2cam by default, as ``cv2.solvePnP`` gives; ``--eye-convention cam2target``
for the camera's pose in the target frame, e.g. the ETH hand_eye_calibration files), both
in the CSV or TUM layout of :func:`axxb_cv.association.read_poses`.  The tool is a thin layer over
the library: :func:`axxb_cv.association.read_poses`, :func:`axxb_cv.association.realign` (time offset from
the screw invariants, pairing, :func:`axxb_cv.calibrate_hand_eye`) and
:func:`axxb_cv.association.crosscheck` (the batch method on the unpaired streams), which
:func:`axxb_cv.association.recording.realign_recording` runs and
:func:`axxb_cv.association.recording.write_outputs` writes out; this module prints what they
return.

Time units
----------
``--time-scale S`` gives the seconds per unit of both files' time column (``1e-9`` for
nanoseconds); ``--hand-time-scale`` and ``--eye-time-scale`` override it for one file (a
robot logging nanoseconds and a camera logging seconds: ``--hand-time-scale 1e-9``).
Without them, each file's unit is read off its stamps
(:func:`axxb_cv.association._io.guess_time_unit`: the size of Unix epoch stamps names the
unit, and so does the median spacing of a pose stream at 2-2000 Hz): stamps in
milliseconds, microseconds or nanoseconds are converted with one warning that names the
unit, the factor and the flag that sets it (``--time-scale`` when both files are converted
alike, the file's own flag otherwise), and a file whose unit cannot be told (a spacing of
0.5 is 2 Hz in seconds or 2 kHz in milliseconds) is bad input, exit 2, with the flag to add.
A flag given is used as it is, without a warning.  Before pairing, the streams are checked
(:mod:`axxb_cv.association._checks`): stamps that look like Unix epoch time in another unit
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
The default is :func:`~axxb_cv.association.realign`'s (``--method park``, ``andreff`` with
``--estimate-scale``; its ``method`` says why a closed form and not ``calibrate_hand_eye``'s
``maximum_likelihood``).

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
:mod:`axxb_cv.association._clock`): the summary gives ``delta_0``, the rate in ppm and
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

import os
import shlex
import sys

import numpy as np

from axxb_cv import geometry as geo
from axxb_cv.exit_codes import EXIT_BAD_INPUT, EXIT_FAILURE, EXIT_OK
from axxb_cv.errors import HandEyeError
from axxb_cv.streams import PoseStream

from . import _fleet_cli as fleet_cli
from ._bags import bag_flag, is_bag, list_bag
from .options import FLAGS
from .recording import (_LIST_HAND, DEFAULT_METHOD, DEFAULT_SCALE_METHOD, EXIT_INTERRUPTED, PROG, STEPS,
                        RecordingOptions, RunError, build_parser, check_output_paths, check_outputs, method_of,
                        plot_formats, realign_recording, time_scales, write_outputs)
# axxb-calibrate (association/_calibrate_cli.py) takes these from here.
from .recording import _finite_float, _json_ready, _plot_format, _positive_float, _Staging  # noqa: F401

__all__ = ["main", "build_parser", "aligned_paths", "time_scales", "plot_formats", "method_of",
           "run_with_exit_codes", "check_output_paths", "DEFAULT_METHOD", "DEFAULT_SCALE_METHOD",
           "EXIT_OK", "EXIT_FAILURE", "EXIT_BAD_INPUT"]

# EXIT_OK, EXIT_FAILURE, EXIT_BAD_INPUT (0, 1, 2) come from axxb_cv.exit_codes: one rule for
# both commands.  The defaults, the parser and the steps are those of
# axxb_cv.association.recording: the command prints what it computes.
# Warnings of these kinds also get a line of their own, like the cross-check's: they mean
# the answer printed above is probably wrong.
_LOUD_KINDS = ("swapped_streams", "quaternion_order")


def run_with_exit_codes(run, error) -> int:
    """``run()``'s exit code, with the library's errors mapped to the commands' exit codes.

    ``error(text)`` prints one line on stderr.  Bad input (a malformed file, an invalid
    argument) is 2, a calibration that failed or outputs that could not be written 1
    (:meth:`~axxb_cv.association.recording.RunError.from_exception`), an interrupt 130;
    nothing is raised for them.
    """
    try:
        return run()
    except (HandEyeError, OSError) as exc:
        failure = RunError.from_exception(exc)
        error(failure.text)
        return failure.exit_code
    except KeyboardInterrupt:
        error("interrupted; no output written")
        return EXIT_INTERRUPTED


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
    check_outputs(args.hand, args.eye, outputs)
    return outputs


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
# summary
# ----------------------------------------------------------------------------------
def _stream_text(stream: PoseStream, path: str) -> str:
    gaps = len(stream.gaps)
    return (f"{path}: {len(stream):,} poses over {stream.duration:.2f} s at {stream.rate:.4g} Hz"
            + (f", {gaps} gap{'s' if gaps != 1 else ''} > {stream.max_gap:.3g} s" if gaps else ""))


def _summary(run, document, outputs, notes, loud=False) -> list[str]:
    r, hand, eye = run.realignment, run.hand_stream, run.eye_stream
    res = r.result
    check = document["crosscheck"]
    lines = [
        f"hand  {_stream_text(hand, run.hand)} (gripper2base)",
        f"eye   {_stream_text(eye, run.eye)} ({run.options.eye_convention})",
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
        lines.append(f"X = {document['X_frame']} ({run.options.setup}, method {res.method}, {res.n_motions:,} "
                     "motions):")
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
        figures = run.crosscheck.figures() if run.crosscheck is not None else None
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
    steps = list(STEPS) + ["plot"] * ("plot" in outputs) + ["write outputs"] * bool(outputs)
    progress = _Progress(steps, show)
    try:
        run = realign_recording(args.hand, args.eye, RecordingOptions.from_args(args), progress=progress.step)
        if not run.ok:
            progress.close()
            return _failed(run)
        document = write_outputs(run, outputs, progress=progress.step)
        progress.close()
        _report(run, document, outputs)
        return EXIT_OK
    finally:
        progress.close()


def _failed(run) -> int:
    """A run that failed on stderr: its warnings (they may explain why), then the error."""
    if run.error.type == "strict":
        for note in run.warnings:
            if note.kind == "quaternion_order":  # the reason for the disagreement, and its fix
                print(f"WARNING: {note}", file=sys.stderr, flush=True)
        _loud_disagreement(run.crosscheck_dict())
    else:
        # When a step fails the warnings may explain why (a file in nanoseconds makes the
        # streams not overlap), so they go to stderr then.
        for note in run.warnings:
            print(f"{PROG}: warning: {note}", file=sys.stderr)
        if run.exception is not None:
            raise run.exception  # an internal error: its traceback, as any other bug's
    _error(run.error.text)
    return run.error.exit_code


def _report(run, document, outputs):
    """A run that succeeded: the summary on stdout, then its loud warnings on stderr."""
    loud = [note for note in run.warnings if note.kind in _LOUD_KINDS]
    quiet = [note for note in run.warnings if note.kind not in _LOUD_KINDS]
    # Flushed before the warnings: with stdout and stderr merged (2>&1) they follow the summary.
    print("\n".join(_summary(run, document, outputs, quiet, bool(loud))), flush=True)
    # Warnings go to stderr only, each once: the summary on stdout does not repeat them.
    for note in loud:
        print(f"WARNING: {note}", file=sys.stderr, flush=True)
    if not document["crosscheck"]["agree"]:
        _loud_disagreement(document["crosscheck"])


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
        # A fleet of recordings has its own options and outputs: association/_fleet_cli.py.
        return fleet_cli.main(argv)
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
