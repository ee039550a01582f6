"""``axxb-calibrate``: hand-eye calibration from a folder of board images and the robot poses.

Usage::

    axxb-calibrate --images DIR --robot FILE --board SPEC [--intrinsics FILE]
                   [--setup eye_in_hand|eye_to_hand] [--match order|filename|stamps]
                   [--stamps FILE] [--time-offset SECONDS|auto] [--max-offset SECONDS]
                   [--json OUT] [--plot FIG]
                   [--plot-view INDEX] [--workers N] [--robot-noise auto|exact|DEG,LEN]
                   [--board-shape auto|on|off] [--board-scale] [--[no-]refine-intrinsics]
                   [--format auto|csv|tum] [--columns C] [--time-scale S] [--[no-]progress]

A thin layer over :func:`axxb_cv.vision.calibrate_hand_eye_from_images`: the images of
``DIR`` in natural order (:func:`axxb_cv.vision._calibrate.image_files`), the robot's
gripper2base poses from ``FILE`` (:func:`axxb_cv.association.read_poses`: CSV
``t,x,y,z,qx,qy,qz,qw`` with or without header, or TUM; lengths in the unit of the board
spec), the intrinsics from ``--intrinsics`` (:func:`axxb_cv.vision.read_intrinsics`:
OpenCV FileStorage YAML/JSON or ROS camera_info YAML) or estimated from the same images.

Pairing images and poses
------------------------
``--match order`` (default)
    Image ``k`` (natural order) goes with the ``k``-th pose of ``FILE`` (rows sorted by time).
``--match filename``
    The images sorted by the last number in their file names go with the poses in order.
``--match stamps`` (implied by ``--stamps FILE``)
    ``FILE`` is a robot pose *stream*; the stamps file gives each image's time
    (``filename,t`` or ``t`` per line, in the images' order, with or without header;
    :mod:`axxb_cv.association._image_stamps`), and each image gets the robot pose interpolated
    at that time (:func:`axxb_cv.association.match_images`: SLERP and linear translation,
    no extrapolation).  The image stamped ``t`` was taken at robot time
    ``t + --time-offset`` (default 0; the convention of ``axxb-realign``'s ``delta``).  A
    stationary robot at each station makes the offset irrelevant; a robot that moves while a
    free-running camera films it (a video, 10-30 Hz) needs it, and ``--time-offset auto``
    estimates it as ``axxb-realign`` does for two streams
    (:func:`axxb_cv.association._image_stamps.estimate_image_time_offset`): the views are
    detected once, their board poses by PnP (with the given intrinsics, or intrinsics
    estimated from the same views) form a stream at the image stamps, and the rotation
    angles and pitches of its motions are aligned with the robot's within
    ``+-(--max-offset)`` seconds (default 5); the views are then paired at the estimated
    offset and calibrated without a second detection.  Stills taken at robot stations carry
    no timing (any offset that keeps each image within its station's rest fits) and are
    refused (exit 1) with a message to give ``--time-offset SECONDS``.  Images outside the
    robot stream (or in a gap) are left out with a ``WARNING:`` line naming them.
``--time-scale S`` gives the seconds per unit of the robot file's and the stamps file's time
columns.

Outputs
-------
stdout
    A summary: views used of those given, views left out with their reasons, the time offset
    of ``--match stamps`` (given, or estimated with its standard error), where the
    intrinsics came from (with the estimate's RMS), X as a 4x4 matrix and as translation +
    rotation vector (degrees), the reprojection RMS, the estimated pixel and robot noise, the
    expected error at the working distance, how far the pose-based start is from the refined
    X, and every diagnostic once, as a ``WARNING:`` line (on stderr instead when the run fails).
``--json OUT``
    ``X``, ``Y``, ``method``, ``setup``, ``board``, ``n_views``, ``views_used``,
    ``views_left_out`` (``{index, source, reason}``), ``per_view_rms_px``,
    ``reprojection_rms_px``, ``camera_matrix``, ``dist_coeffs``, ``intrinsics_source``,
    ``intrinsics_rms_px``, ``pixel_noise_px``, ``robot_noise`` (``{rotation_deg,
    translation}`` or null), ``board_shape``, ``board_scale``, ``expected_error``,
    ``covariance`` (6x6, over ``[omega, v]``), ``pose_based_X``, ``diagnostics``,
    ``warnings``, ``inputs``, and with ``--match stamps`` ``time_offset_s`` (the offset used),
    ``time_offset_std_s`` (its standard error when estimated, else null) and
    ``time_offset_source`` (``given`` or ``estimated``); without stamps all three are null.
    View indices are into the images of ``DIR`` in natural order.
``--plot FIG``
    The per-view reprojection RMS, and one view (the worst, or ``--plot-view INDEX``) in grey
    with its detected corners and those the refined model predicts; the residuals are also
    drawn magnified.  The format is the extension's (what matplotlib writes); the ``[plot]``
    extra.

Exit codes
----------
Those of ``axxb-realign`` (:mod:`axxb_cv.exit_codes`): 0 success; 1 the calibration failed
(:class:`axxb_cv.errors.DegenerateMotionError`: fewer than 3 usable views, motions that
cannot determine X, views that carry no timing for ``--time-offset auto``) or the outputs
could not be written; 2 bad input: a command-line error,
a missing or unreadable folder, robot, stamps or intrinsics file, no readable image, no
target in any view, counts that do not match, a board spec that does not parse (the message
names the accepted forms), a ``--plot`` extension matplotlib cannot write or no matplotlib.
A failed run writes no file: the outputs are staged beside their targets and renamed into
place together, as in ``axxb-realign``.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import warnings

import numpy as np

from axxb_cv import geometry as geo
from axxb_cv.exit_codes import EXIT_BAD_INPUT, EXIT_OK
from axxb_cv.errors import DegenerateMotionError, InvalidInputError

# The atomic staging, the JSON cleaning and the --plot extension check are axxb-realign's.
from ._cli import (_finite_float, _json_ready, _plot_format, _positive_float, _Staging, check_output_paths,
                  run_with_exit_codes)
from ._image_stamps import estimate_image_time_offset, match_images, read_image_stamps, stamps_for_images
from ._io import FORMATS, read_poses
from .options import FLAGS, _nonnegative_int, _workers, cli_text, hinted, message_of

__all__ = ["main", "build_parser", "PROG"]

PROG = "axxb-calibrate"
_MATCHES = ("order", "filename", "stamps")
_BOARD_SHAPES = {"auto": "auto", "on": True, "off": False}


# ----------------------------------------------------------------------------------
# command line
# ----------------------------------------------------------------------------------
def _robot_noise(text):
    """``auto``, ``exact`` or ``DEG,LEN`` (two non-negative numbers)."""
    if text in ("auto", "exact"):
        return text
    parts = text.split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != 2 or not all(math.isfinite(v) and v >= 0 for v in values):
        raise argparse.ArgumentTypeError(f"{text!r}: expected auto, exact or DEG,LEN (two non-negative "
                                         "numbers, e.g. 0.01,0.0002)")
    return values


def _time_offset(text):
    """``auto`` or a finite number of seconds."""
    return "auto" if text == "auto" else _finite_float(text)


_view_index = _nonnegative_int("a view index (0 or more)")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``axxb-calibrate`` (see the module notes)."""
    p = argparse.ArgumentParser(
        prog=PROG,
        description="Hand-eye calibration from images of a calibration board and the robot poses at "
                    "which they were taken: detection, intrinsics (given or estimated), per-view PnP, the "
                    "pose-based start and the reprojection-error refinement.",
        epilog="Exit codes: 0 success, 1 calibration failure, 2 bad input. A failed run writes no file. "
               "Board specs: chessboard:COLSxROWS:SQUARE[:markers], charuco:SXxSY:SQUARE:MARKER:DICT, "
               "circles:COLSxROWS:SPACING (lengths in the robot poses' unit).",
    )
    p.add_argument("--images", required=True, metavar="DIR", help="folder of the images (natural file-name order)")
    p.add_argument("--robot", required=True, metavar="FILE",
                   help="gripper2base poses (CSV t,x,y,z,qx,qy,qz,qw with or without header, or TUM), "
                        "lengths in the board's unit")
    p.add_argument("--board", required=True, metavar="SPEC",
                   help="the target, e.g. chessboard:9x6:0.025, charuco:7x5:0.04:0.03:DICT_5X5_100, "
                        "circles:4x11:0.02")
    p.add_argument("--intrinsics", metavar="FILE", default=None,
                   help="camera intrinsics (OpenCV FileStorage YAML/JSON or ROS camera_info YAML); "
                        "default: estimated from the images")
    p.add_argument(FLAGS["setup"], choices=("eye_in_hand", "eye_to_hand"), default="eye_in_hand",
                   help="eye_in_hand: X = cam2gripper; eye_to_hand: X = cam2base (default: eye_in_hand)")
    p.add_argument("--match", choices=_MATCHES, default=None,
                   help="pair image k with pose k (order, the default), by the number in the file names "
                        "(filename), or by time stamps (stamps, implied by --stamps)")
    p.add_argument("--stamps", metavar="FILE", default=None,
                   help="each image's time: 'filename,t' or 't' per line (images' order), header optional")
    p.add_argument("--time-offset", type=_time_offset, default=0.0, metavar="SECONDS|auto",
                   help="--match stamps: the image stamped t was taken at robot time t + SECONDS (default: 0); "
                        "auto: estimated from the motions seen by a free-running camera")
    p.add_argument("--max-offset", type=_positive_float, default=5.0, metavar="SECONDS",
                   help="--time-offset auto: search the offset within +-SECONDS (default: 5)")
    p.add_argument("--json", metavar="OUT.json", default=None, help="write the machine-readable result")
    p.add_argument("--plot", metavar="FIG.png", default=None,
                   help="write a figure (per-view RMS; one view's detected and predicted corners) in the "
                        "format of the extension")
    p.add_argument("--plot-view", type=_view_index, default=None, metavar="INDEX",
                   help="the view --plot shows (image index, natural order; default: the worst used view)")
    p.add_argument("--workers", type=_workers, default=None, metavar="N",
                   help="detection worker processes (default: one per CPU; 0: in this process)")
    p.add_argument("--robot-noise", type=_robot_noise, default="auto", metavar="auto|exact|DEG,LEN",
                   help="the robot poses' noise per axis: estimated (auto, the default), none (exact), "
                        "or given as degrees,length")
    p.add_argument("--board-shape", choices=tuple(_BOARD_SHAPES), default="auto",
                   help="model a bent board: when the corners show it (auto, the default), always (on), "
                        "never (off)")
    p.add_argument("--board-scale", action="store_true", help="estimate the printed board's scale factor")
    p.add_argument("--refine-intrinsics", action=argparse.BooleanOptionalAction, default=None,
                   help="refine the intrinsics with X (default: yes when estimated, no when --intrinsics)")
    p.add_argument(FLAGS["format"], choices=("auto",) + FORMATS, default="auto",
                   help="the robot file's format (default: auto, TUM when the first data line has no comma)")
    p.add_argument(FLAGS["columns"], default=None, metavar="COLUMNS",
                   help="the 8 columns t,x,y,z,qx,qy,qz,qw of the robot file, by header name or 0-based number")
    p.add_argument(FLAGS["time_scale"], type=_positive_float, default=1.0, metavar="S",
                   help="seconds per unit of the robot and stamps files' time columns (default: 1)")
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="show a detection progress bar on stderr (default: when stderr is a terminal)")
    return p


def _check_outputs(args) -> dict:
    """Output paths by role, checked before any work (folders exist, no clash with an input)."""
    outputs = {role: getattr(args, role) for role in ("json", "plot") if getattr(args, role)}
    inputs = {os.path.abspath(getattr(args, k)): flag for k, flag in
              (("robot", "--robot"), ("intrinsics", "--intrinsics"), ("stamps", "--stamps"))
              if getattr(args, k)}
    check_output_paths(outputs, inputs, lambda role: f"--{role}")
    return outputs


# ----------------------------------------------------------------------------------
# the run
# ----------------------------------------------------------------------------------
def _error(text):
    print(f"{PROG}: error: {text}", file=sys.stderr)


def _once(lines):
    """``lines`` without repeats, in order."""
    return list(dict.fromkeys(lines))


def _inputs(args, board, intr):
    """Images, robot poses and the images' original indices, paired as ``--match`` says.

    Returns ``(images, T_gripper2base, match, left_out, offset)``: ``match`` is what the
    library is told, ``left_out`` the images the stamps could not pair (natural-order
    indices), ``offset`` the :class:`~axxb_cv.association.TimeOffset` of ``--time-offset
    auto`` (None otherwise; the images are then the views detected for it).
    """
    from axxb_cv.vision._calibrate import image_files

    images = image_files(args.images)
    match = args.match or ("stamps" if args.stamps else "order")
    if args.stamps and match != "stamps":
        raise InvalidInputError(f"--stamps is for --match stamps, not --match {match}")
    if args.time_offset == "auto" and match != "stamps":
        raise InvalidInputError(f"--time-offset auto is for --match stamps (with --stamps FILE), not --match {match}: "
                                "an offset between clocks needs the images' time stamps")
    robot = read_poses(args.robot, format=args.format, time_scale=args.time_scale, columns=args.columns)
    if match != "stamps":
        if len(robot) != len(images):
            raise InvalidInputError(
                f"{args.robot}: {len(robot)} robot poses but {len(images)} images in {args.images}: one pose "
                "per image is needed, in the same order (--match order or filename), or --stamps FILE "
                "to pair the images with a pose stream by time")
        return images, robot.T, match, [], None
    if not args.stamps:
        raise InvalidInputError("--match stamps needs --stamps FILE (each image's time)")
    names, times = read_image_stamps(args.stamps, time_scale=args.time_scale)
    stamped, t, unstamped = stamps_for_images(images, names, times, args.stamps)
    offset = None
    time_offset = args.time_offset
    if time_offset == "auto":
        stamped, offset = _estimate_offset(args, board, intr, stamped, t, robot)
        time_offset = offset.delta
    # Detections name their image (source), so the reasons and indices below are the files'.
    paired, T, outside = match_images(stamped, t, robot, time_offset=time_offset)
    index = {p: k for k, p in enumerate(images)}
    left_out = sorted(unstamped + [dict(v, index=index[v["source"]]) for v in outside],
                      key=lambda v: v["index"])
    if not paired:
        raise InvalidInputError(f"{args.stamps}: no image's time (+ the time offset {time_offset:g} s) falls "
                                f"inside the robot stream {args.robot} ({robot.start:.6f} to {robot.end:.6f} s)")
    return paired, T, "order", left_out, offset


def _estimate_offset(args, board, intr, stamped, t, robot):
    """``--time-offset auto``: the views detected once, and the offset estimated from them.

    Returns ``(detections, offset)``; the detections (one per stamped image, in order) are
    what is paired and calibrated, so no image is detected twice.
    """
    from axxb_cv.vision import detect_views, estimate_intrinsics

    detections = detect_views(stamped, board, workers=args.workers, progress=args.progress)
    if not any(d.ok for d in detections):
        first = detections[0]
        raise InvalidInputError(f"{args.images}: no {board.spec} target found in any of the {len(detections)} "
                                f"stamped images (first: {first.source}: {first.reason})")
    if intr is None:
        # The PnP of the offset needs intrinsics; the calibration estimates (and refines)
        # its own from the views it is given.
        intr = estimate_intrinsics(detections, board)
    try:
        offset = estimate_image_time_offset(detections, t, robot, board, intr.camera_matrix, intr.dist_coeffs,
                                            setup=args.setup, max_offset=args.max_offset)
    except (DegenerateMotionError, InvalidInputError) as exc:
        # Said to be about the offset, not the calibration, whose inputs it never reached.
        raise type(exc)(hinted("--time-offset auto: ", message_of(exc))) from None
    return detections, offset


def _run(args) -> int:
    from axxb_cv.vision import calibrate_hand_eye_from_images, parse_board, read_intrinsics
    from axxb_cv.vision._calibrate import image_files

    outputs = _check_outputs(args)
    try:
        board = parse_board(args.board)
    except InvalidInputError as exc:
        raise InvalidInputError(f"--board: {exc}") from None
    ok = False
    notes = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            intr = read_intrinsics(args.intrinsics) if args.intrinsics else None
            images, T, match, stamp_left_out, offset = _inputs(args, board, intr)
            try:
                result = calibrate_hand_eye_from_images(
                    images, T, board, camera_matrix=None if intr is None else intr.camera_matrix,
                    dist_coeffs=None if intr is None else intr.dist_coeffs, setup=args.setup, match=match,
                    robot_noise=args.robot_noise, refine_intrinsics=args.refine_intrinsics,
                    board_scale=args.board_scale, board_shape=_BOARD_SHAPES[args.board_shape],
                    workers=args.workers, progress=args.progress)
            except InvalidInputError as exc:
                if str(exc).startswith("no "):  # "no <board> target found in any of ..."
                    raise InvalidInputError(f"{args.images}: {exc}") from None
                raise
            intr_rms = result.intrinsics_rms_px
            ok = True
        finally:
            # Each diagnostic is both a warning and a line of result.diagnostics: once each.
            notes = _once([cli_text(message_of(w.message)) for w in caught])
            if not ok:
                for note in notes:
                    print(f"WARNING: {note}", file=sys.stderr)
    if offset is not None:
        # The estimate's hints name axxb-realign's --delta; here the offset is --time-offset.
        notes += ["--time-offset auto: " + cli_text(w).replace("--delta", "--time-offset") for w in offset.warnings]
    for v in stamp_left_out:
        notes.append(f"view {v['index']} ({os.path.basename(v['source'])}) left out: {v['reason']}")
    if intr is not None and intr.image_size is not None and result.detections:
        size = next((d.image_size for d in result.detections if d.ok), None)
        if size is not None and tuple(size) != tuple(intr.image_size):
            notes.append(f"{args.intrinsics} is for {intr.image_size[0]}x{intr.image_size[1]} images but the "
                         f"images are {size[0]}x{size[1]}: intrinsics of another resolution are wrong")
    notes = _once(notes)

    # Indices into the folder's images in natural order, whatever --match did.
    natural = {p: k for k, p in enumerate(image_files(args.images))}
    used = [natural[result.detections[k].source] for k in result.views_used]
    left_out = sorted(stamp_left_out + [dict(v, index=natural.get(v["source"], v["index"]))
                                        for v in result.views_left_out], key=lambda v: v["index"])
    data = _result_dict(args, result, board, intr, intr_rms, used, left_out, notes, outputs, len(natural), offset)

    with _Staging() as staging:
        if "plot" in outputs:
            _write_plot(staging.path(outputs["plot"]), _plot_format(outputs["plot"]), result, used,
                        args.plot_view, len(natural))
        if "json" in outputs:
            text = json.dumps(_json_ready(data), indent=2, allow_nan=False)
            with open(staging.path(outputs["json"]), "w", encoding="utf-8", newline="\n") as fh:
                fh.write(text + "\n")
        staging.commit()
    print("\n".join(_summary(args, result, data, outputs)))
    for note in notes:
        print(f"WARNING: {note}")
    return EXIT_OK


def _result_dict(args, result, board, intr, intr_rms, used, left_out, notes, outputs, n_given, offset) -> dict:
    rn = result.robot_noise
    stamps = bool(args.stamps)
    return {
        "X": result.X, "Y": result.extras.get("Y"),
        "X_frame": "cam2gripper" if result.setup == "eye_in_hand" else "cam2base",
        "translation": result.t, "rotation_vector_deg": np.degrees(geo.so3_log(result.R)),
        "method": result.method, "setup": result.setup, "board": board.spec,
        # Every image of the folder, also those --match stamps could not pair.
        "n_views": n_given, "views_used": used,
        "views_used_files": [os.path.basename(result.detections[k].source) for k in result.views_used],
        "views_left_out": left_out,
        "per_view_rms_px": result.per_view_rms_px, "reprojection_rms_px": result.reprojection_rms_px,
        "camera_matrix": result.camera_matrix, "dist_coeffs": np.ravel(result.dist_coeffs),
        "intrinsics_source": args.intrinsics if intr is not None else result.intrinsics_source,
        "intrinsics_rms_px": intr_rms,
        "pixel_noise_px": result.pixel_noise,
        "robot_noise": None if rn is None else {"rotation_deg": rn[0], "translation": rn[1]},
        "board_shape": result.board_shape, "board_scale": result.board_scale,
        "expected_error": result.expected_error, "covariance": result.covariance,
        "pose_based_X": result.start_X,
        # The offset the images were paired at: given, or estimated with its standard error.
        "time_offset_s": (offset.delta if offset is not None else args.time_offset) if stamps else None,
        "time_offset_std_s": offset.std_error if offset is not None else None,
        "time_offset_source": ("estimated" if offset is not None else "given") if stamps else None,
        "diagnostics": [cli_text(message_of(d)) for d in result.diagnostics],
        "warnings": notes,
        "inputs": {"images": args.images, "robot": args.robot, "intrinsics": args.intrinsics,
                   "stamps": args.stamps, "match": args.match or ("stamps" if args.stamps else "order"),
                   "time_offset_s": args.time_offset if args.stamps else None},
        "outputs": dict(outputs),
    }


# ----------------------------------------------------------------------------------
# summary
# ----------------------------------------------------------------------------------
def _summary(args, result, data, outputs) -> list[str]:
    lines = [f"images       {args.images}: {data['n_views']} given; robot {args.robot} (gripper2base)",
             f"board        {data['board']}",
             f"views        {len(data['views_used'])} used of {data['n_views']} given"
             + (f", {len(data['views_left_out'])} left out" if data["views_left_out"] else "")]
    for v in data["views_left_out"]:
        lines.append(f"  left out   view {v['index']} ({os.path.basename(v['source'])}): {v['reason']}")
    if data["time_offset_source"] == "estimated":
        lines.append(f"time offset  {data['time_offset_s']:+.6f} s +- {data['time_offset_std_s'] * 1e3:.2g} ms "
                     "(estimated from the views' motions; image stamp t is robot time t + offset)")
    elif data["time_offset_source"] == "given":
        lines.append(f"time offset  {data['time_offset_s']:+.6f} s (given)")
    if args.intrinsics:
        lines.append(f"intrinsics   {args.intrinsics} (given"
                     + (", refined with X)" if args.refine_intrinsics else ")"))
    else:
        lines.append(f"intrinsics   {result.intrinsics_source}, RMS {data['intrinsics_rms_px']:.4f} px"
                     + ("; refined with X" if args.refine_intrinsics is not False else ""))
    K = result.camera_matrix
    lines.append(f"             fx {K[0, 0]:.2f}, fy {K[1, 1]:.2f}, cx {K[0, 2]:.2f}, cy {K[1, 2]:.2f} px; "
                 f"dist {np.array2string(np.ravel(result.dist_coeffs), precision=4, suppress_small=True)}")
    rv = geo.so3_log(result.R)
    with np.printoptions(precision=6, suppress=True, floatmode="fixed"):
        lines.append(f"X = {data['X_frame']} ({result.setup}, method {result.method}, "
                     f"{len(data['views_used'])} views):")
        lines.extend("    " + row for row in np.array2string(result.X).splitlines())
        lines.append(f"translation      = {np.array2string(result.t)} (board length unit)")
    with np.printoptions(precision=4, suppress=True, floatmode="fixed"):
        lines.append(f"rotation vector  = {np.array2string(np.degrees(rv))} deg "
                     f"(angle {np.degrees(np.linalg.norm(rv)):.4f} deg)")
    rms = result.per_view_rms_px
    worst = int(np.argmax(rms))
    lines.append(f"reprojection RMS {result.reprojection_rms_px:.4f} px (per view {rms.min():.4f} to "
                 f"{rms.max():.4f} px, worst view {data['views_used'][worst]})")
    rn = result.robot_noise
    how = "given" if isinstance(args.robot_noise, tuple) else "estimated"
    robot = ("exact (--robot-noise exact)" if rn is None else
             f"{rn[0]:.3g} deg, {rn[1]:.3g} per axis ({how})")
    lines.append(f"noise        pixel {result.pixel_noise:.4f} px (estimated); robot {robot}")
    e = result.expected_error
    if e:
        lines.append(f"expected err at the working distance {e['distance']:.4g}: {e['translation']:.3g} "
                     f"(a point through X), rotation {e['rotation_deg']:.3g} deg (1 sigma, RMS over the axes)")
    if result.start_X is not None:
        dr = geo.rotation_distance_deg(result.start_X[:3, :3], result.R)
        dt = float(np.linalg.norm(result.start_X[:3, 3] - result.t))
        lines.append(f"pose start   the pose-based X (maximum likelihood on the PnP poses) differs by "
                     f"{dr:.4f} deg, {dt:.4g}")
    if result.board_shape is not None:
        c = result.board_shape
        lines.append(f"board shape  sag {c[0]:.3g} along x, {c[1]:.3g} along y, twist {c[2]:.3g} (modelled)")
    if result.board_scale is not None:
        lines.append(f"board scale  {result.board_scale:.6f}")
    for role, path in outputs.items():
        lines.append(f"wrote {path} ({role})")
    return lines


# ----------------------------------------------------------------------------------
# the figure
# ----------------------------------------------------------------------------------
def _write_plot(path, fmt, result, used, chosen, n_given):
    """Per-view RMS bars; one view with its detected and predicted corners (format ``fmt``)."""
    import cv2
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    rms = np.asarray(result.per_view_rms_px)
    if chosen is None:
        row = int(np.argmax(rms))
    elif chosen in used:
        row = used.index(chosen)
    else:
        raise InvalidInputError(f"--plot-view {chosen}: not a used view; the used views are "
                                f"{', '.join(map(str, used))}")
    k = int(result.views_used[row])
    det = result.detections[k]
    # residuals are observed minus predicted, so the prediction is the detection minus them.
    predicted = det.corners - result.refinement.residuals[row, det.ids]

    fig = Figure(figsize=(13, 5.5), layout="constrained")
    FigureCanvasAgg(fig)
    ax_bar, ax_img = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1, 1.5]})
    colours = ["C3" if r == row else "C0" for r in range(len(rms))]
    ax_bar.bar(np.arange(len(rms)), rms, color=colours)
    ax_bar.set_xticks(np.arange(len(rms)), [str(i) for i in used], fontsize=7)
    ax_bar.axhline(result.reprojection_rms_px, color="k", lw=0.8, ls="--",
                   label=f"overall {result.reprojection_rms_px:.3f} px")
    ax_bar.set_xlabel("view (image index)")
    ax_bar.set_ylabel("reprojection RMS [px]")
    ax_bar.set_title("per-view reprojection RMS after the refinement", fontsize=10)
    ax_bar.legend(fontsize=8)
    ax_bar.grid(alpha=0.3, axis="y")

    image = cv2.imread(det.source, cv2.IMREAD_GRAYSCALE) if isinstance(det.source, str) else None
    if image is not None:
        ax_img.imshow(image, cmap="gray", vmin=0, vmax=255)
    else:
        ax_img.invert_yaxis()
    ax_img.plot(det.corners[:, 0], det.corners[:, 1], "o", mfc="none", mec="C1", ms=6, label="detected")
    ax_img.plot(predicted[:, 0], predicted[:, 1], "+", color="C2", ms=6, label="predicted (refined model)")
    # Sub-pixel residuals are invisible at image scale: drawn magnified so their pattern shows.
    res = det.corners - predicted
    size = det.image_size or ((image.shape[1], image.shape[0]) if image is not None else (1, 1))
    typical = float(np.median(np.linalg.norm(res, axis=1))) or 1.0
    gain = 0.02 * max(size) / typical
    ax_img.quiver(predicted[:, 0], predicted[:, 1], res[:, 0] * gain, res[:, 1] * gain, angles="xy",
                  scale_units="xy", scale=1, color="C3", width=0.002, label=f"residual x {gain:.3g}")
    ax_img.set_title(f"view {used[row]} ({os.path.basename(str(det.source))}): RMS {rms[row]:.3f} px",
                     fontsize=10)
    ax_img.legend(fontsize=8, loc="upper right")
    ax_img.set_axis_off()
    fig.suptitle(f"{PROG}: {result.board.spec}, {len(used)} of {n_given} views, "
                 f"RMS {result.reprojection_rms_px:.3f} px", fontsize=11)
    try:
        with open(path, "wb") as fh:
            fig.savefig(fh, format=fmt, dpi=100)
    except OSError:
        raise
    except Exception as exc:  # a backend that cannot write this format here: a write failure
        raise OSError(f"matplotlib cannot write the {fmt} figure: {exc}") from exc


def main(argv=None) -> int:
    """Run ``axxb-calibrate`` with ``argv`` (default ``sys.argv[1:]``); returns the exit code.

    See the module notes (0 success, 1 calibration failure, 2 bad input).  Never raises for
    bad input or a failed calibration: it prints ``axxb-calibrate: error: ...`` on stderr.
    """
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse has printed the usage and the error (or the help)
        return exc.code if isinstance(exc.code, int) else EXIT_BAD_INPUT
    return run_with_exit_codes(lambda: _run(args), _error)


if __name__ == "__main__":
    sys.exit(main())
