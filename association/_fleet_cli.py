"""``axxb-realign --batch MANIFEST``: every recording of a manifest, in parallel, one summary.

Usage::

    axxb-realign --batch MANIFEST [--output-dir DIR] [--scheduler tcp://host:8786] [--workers N]
                 [--progress | --no-progress]
                 [--format F] [--eye-convention C] [--setup S] [--method M] [--max-offset SECONDS]
                 [--delta SECONDS] [--subsample N] [--max-pairs N] [--time-scale S]
                 [--hand-time-scale S] [--eye-time-scale S] [--estimate-scale] [--strict]

``MANIFEST`` is a CSV file (``hand,eye``, an optional ``name`` and optional option columns;
without ``name`` the recordings are named after their hand files) or a folder of recordings
(a subfolder each, with ``hand.csv`` and ``eye.csv``): :mod:`axxb_cv.association.fleet`
describes both, and the rule that names the recordings.  The per-recording flags are the defaults
of every recording whose manifest cell is empty; they mean what they mean for
``axxb-realign HAND EYE``.

Outputs
-------
``DIR/<name>.json``
    The JSON ``axxb-realign HAND EYE --json`` writes, for every recording that succeeded.
``DIR/summary.csv``
    One line per recording (:data:`axxb_cv.association.fleet.SUMMARY_COLUMNS`): status,
    the time offset, X as translation and rotation vector, the residuals, the cross-check
    verdict, and the error of the recordings that failed.
stdout
    A table of the recordings and a closing line with the counts.

``DIR`` defaults to ``<manifest>-results`` beside the manifest.

Where it runs
-------------
On this machine, in ``--workers N`` processes (default: one per CPU); ``--workers 0`` in
this process, one recording after the other; ``--scheduler ADDRESS`` on that Dask cluster
(the ``[dask]`` extra), whose workers must see the files under the same paths.

Exit codes
----------
0
    Every recording succeeded.
1
    Some failed (each one's error is in the summary and on stderr), the scheduler cannot be
    reached, or the summary cannot be written.
2
    Bad input: a command-line error, or a bad manifest (a missing column, an unknown option,
    a duplicate name, a value a flag refuses; the message names the manifest line); nothing
    runs.
"""
from __future__ import annotations

import argparse
import sys

from axxb_cv.exit_codes import EXIT_BAD_INPUT, EXIT_FAILURE
from axxb_cv.errors import InvalidInputError

from .fleet import RECORDING_OPTIONS, SWITCH_OPTIONS, default_output_dir, option_flag, run_batch
from .options import _workers, cli_text
from .recording import EXIT_INTERRUPTED, PROG

__all__ = ["main", "build_parser"]


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``axxb-realign --batch`` (see the module notes)."""
    p = argparse.ArgumentParser(
        prog=PROG,
        usage=f"{PROG} --batch MANIFEST [--output-dir DIR] [--scheduler ADDRESS | --workers N] "
              "[--progress | --no-progress] [defaults of every recording: --method M, --max-offset S, ...]",
        description="Realign and calibrate every recording of a manifest (a CSV of hand,eye[,name][,options] or a "
                    "folder of recordings), in parallel; one JSON per recording and a summary CSV. Without a name "
                    "column a recording is named after its hand file's stem (its folder when stems repeat, "
                    "the stem and _line<N> when those repeat too).",
        epilog="Exit codes: 0 every recording succeeded, 1 some failed, 2 bad input (a bad manifest: nothing runs).",
    )
    # nargs="?": "--batch --help" shows this help instead of a missing-value error.
    p.add_argument("--batch", metavar="MANIFEST", nargs="?", default=None,
                   help="a CSV manifest (hand,eye, optionally name, and option columns) or a folder of recordings")
    p.add_argument("--output-dir", metavar="DIR", default=None,
                   help="where the JSON files and summary.csv go (default: <manifest>-results beside it)")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="run on this Dask cluster, e.g. tcp://host:8786 (the [dask] extra)")
    p.add_argument("--workers", type=_workers, default=None, metavar="N",
                   help="local worker processes (default: one per CPU); 0 runs in this process")
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="show a progress bar on stderr (default: only when stderr is a terminal)")
    group = p.add_argument_group("defaults of every recording (a manifest cell overrides them)")
    for keyword in RECORDING_OPTIONS:
        flag = option_flag(keyword)
        if keyword in SWITCH_OPTIONS:
            group.add_argument(flag, dest=keyword, action="store_true", default=None,
                               help=f"as {PROG} {flag}")
        else:
            # Taken as text: the recordings' own parser checks it, with the manifest's cells.
            group.add_argument(flag, dest=keyword, default=None, metavar="VALUE", help=f"as {PROG} {flag}")
    return p


def _error(text):
    print(f"{PROG}: error: {text}", file=sys.stderr)


def _number(value, fmt, width):
    return f"{'-':>{width}}" if value is None else format(value, fmt)


def _table(report) -> list:
    width = max([len("name")] + [len(r.name) for r in report.results])
    lines = [f"{'name':<{width}}  status  {'delta [s]':>11}  {'pairs':>6}  {'RMS rot [deg]':>13}  result"]
    for r in report.results:
        if r.ok:
            what = r.crosscheck_verdict or ""
        else:
            what = f"error: {r.error}"
        lines.append(f"{r.name:<{width}}  {r.status:<6}  {_number(r.delta_s, '+11.6f', 11)}  "
                     f"{_number(r.n_pairs, '6d', 6)}  {_number(r.rms_rotation_deg, '13.4f', 13)}  {what}")
    n_ok, n_failed = len(report.ok), len(report.failed)
    lines.append(f"{len(report.results)} recordings in {report.seconds:.1f} s on {report.where}: {n_ok} ok, "
                 f"{n_failed} failed; summary in {report.summary}")
    return lines


def main(argv=None) -> int:
    """Run ``axxb-realign --batch`` with ``argv`` (default ``sys.argv[1:]``); returns the exit code.

    Never raises for bad input or failed recordings: it prints ``axxb-realign: error: ...``
    on stderr and returns the code of the module notes.
    """
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse has printed the usage and the error
        return exc.code if isinstance(exc.code, int) else EXIT_BAD_INPUT
    if args.batch is None:
        parser.print_usage(sys.stderr)
        _error("--batch needs a MANIFEST (a CSV file or a folder of recordings)")
        return EXIT_BAD_INPUT
    defaults = {k: getattr(args, k) for k in RECORDING_OPTIONS if getattr(args, k) is not None}
    output_dir = args.output_dir if args.output_dir is not None else default_output_dir(args.batch)
    progress = args.progress if args.progress is not None else sys.stderr.isatty()
    try:
        report = run_batch(args.batch, output_dir=output_dir, scheduler=args.scheduler, workers=args.workers,
                           progress=progress, **defaults)
    except InvalidInputError as exc:  # a bad manifest (ManifestError) or bad --scheduler / --workers
        _error(cli_text(exc))
        return EXIT_BAD_INPUT
    except OSError as exc:
        _error(str(exc))
        return EXIT_FAILURE
    except KeyboardInterrupt:
        _error("interrupted; the recordings finished so far have their JSON, no summary was written")
        return EXIT_INTERRUPTED
    print("\n".join(_table(report)), flush=True)
    for r in report.failed:
        _error(f"{r.name}: {r.error}")
    return report.exit_code


if __name__ == "__main__":
    sys.exit(main())
