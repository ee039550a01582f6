"""Exit codes of the package's commands: one rule for all of them.

The commands are ``python -m axxb_cv`` (:mod:`axxb_cv.__main__`), ``axxb-realign``
(:mod:`axxb_cv.association._cli`, with ``--batch`` in :mod:`axxb_cv.association._fleet_cli`)
and ``axxb-calibrate`` (:mod:`axxb_cv.association._calibrate_cli`).  Each returns one of
the codes below and never raises for bad input or a failed calibration: it prints one
``PROG: error: ...`` line on stderr and exits with the code.

``EXIT_OK`` = 0
    Success.

    - ``python -m axxb_cv``: X was computed and printed.
    - ``axxb-realign``: the streams were paired and X computed, including a cross-check
      that **disagrees** (a result, reported by a ``WARNING: cross-check DISAGREES`` line
      and ``crosscheck.agree = false`` in the JSON); with ``--batch``, every recording
      succeeded.
    - ``axxb-calibrate``: X was computed from the images and the robot poses.

``EXIT_FAILURE`` = 1
    The calibration failed: an :class:`axxb_cv.errors.HandEyeError` other than bad input,
    e.g. :class:`axxb_cv.errors.DegenerateMotionError` (motions that cannot determine X).

    - ``python -m axxb_cv``: that error only.
    - ``axxb-realign``: also too few overlapping pairs, outputs that could not be written,
      and ``--strict`` with a cross-check that disagrees; with ``--batch``, some
      recordings failed, the scheduler cannot be reached or the summary cannot be written.
    - ``axxb-calibrate``: also fewer than 3 usable views, views that carry no timing for
      ``--time-offset auto``, and outputs that could not be written.

``EXIT_BAD_INPUT`` = 2
    Bad input; nothing is computed.  A command-line error (argparse's own exit code) for
    every command, and:

    - ``python -m axxb_cv``: a file that cannot be read or is not JSON, a JSON that is not
      an object or lacks a key, poses the library rejects
      (:class:`axxb_cv.errors.InvalidInputError`: wrong shape, NaN, not a rotation, an
      unknown method or setup).
    - ``axxb-realign``: missing or malformed pose files
      (:class:`axxb_cv.association.PoseFileError`, naming the file, the line and the
      rule), streams that do not overlap within ``--max-offset``, a ``--plot`` extension
      matplotlib cannot write, other :class:`axxb_cv.errors.InvalidInputError`; with
      ``--batch``, a bad manifest (the message names its line).
    - ``axxb-calibrate``: a missing or unreadable folder, robot, stamps or intrinsics
      file, no readable image, no target in any view, counts that do not match, a board
      spec that does not parse, a ``--plot`` extension matplotlib cannot write or no
      matplotlib.

``axxb-realign`` and ``axxb-calibrate`` return 130 when interrupted (Ctrl-C).  Whatever
their exit code, a failed run of either leaves no output file behind.

The module depends on no other module of the package, so that every command, in every
layer of the package, can use it.
"""
from __future__ import annotations

__all__ = ["EXIT_OK", "EXIT_FAILURE", "EXIT_BAD_INPUT"]

#: Success.
EXIT_OK = 0
#: The calibration failed (or, for the file-writing commands, the outputs could not be written).
EXIT_FAILURE = 1
#: Bad input: the command line, a file, or values the library refuses.
EXIT_BAD_INPUT = 2
