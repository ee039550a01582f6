"""Side-by-side benchmark of ``axxb_cv.calibrateHandEye`` against ``cv2.calibrateHandEye``.

For each of OpenCV's five closed-form methods and each recording size ``n`` (poses; all
pairs ``i < j`` are used, i.e. ``n (n - 1) / 2`` motions), both functions are called in
this one process on the same seeded noisy scene, given the same Python lists of arrays
(as users call cv2), under one or both BLAS settings (``--blas``): numpy's BLAS limited to
one thread (threadpoolctl, what ``OMP_NUM_THREADS=1`` does) and as the environment leaves
it.  Reported per method, size and setting:

- our time (best of ``--repeat``, ``time.perf_counter``),
- cv2's time (skipped above ``--cv2-max-n``, with a quadratic extrapolation instead),
- the ratio cv2 / ours,
- the deviation between the two answers (geodesic rotation angle in degrees, norm of the
  translation difference in the data's unit),
- the peak memory allocated during our call (``tracemalloc``, which numpy reports to),
  measured in a separate, untimed call.

A summary table of all sizes, methods and settings ends the output.  Run
``python benchmarks/bench_opencv.py --help`` for the options.
"""
from __future__ import annotations

import argparse
import gc
import json
import math
import os
import platform
import resource
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np


import cv2
from threadpoolctl import threadpool_info, threadpool_limits

import axxb_cv
from axxb_cv.synthetic import opencv_scene, random_scene

#: OpenCV's five methods, in the order of its enum: (name, cv2 constant).
METHODS = (
    ("tsai", cv2.CALIB_HAND_EYE_TSAI),
    ("park", cv2.CALIB_HAND_EYE_PARK),
    ("horaud", cv2.CALIB_HAND_EYE_HORAUD),
    ("andreff", cv2.CALIB_HAND_EYE_ANDREFF),
    ("daniilidis", cv2.CALIB_HAND_EYE_DANIILIDIS),
)

DEFAULT_SIZES = (10, 30, 100, 1000, 10000)

#: The BLAS settings of ``--blas``: numpy's BLAS on one thread, or as the environment says.
BLAS_SETTINGS = ("single", "default")

#: Environment variables that change how BLAS / OpenCV thread; reported, never modified.
_ENV_VARS = ("OPENBLAS_CORETYPE", "OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


# --------------------------------------------------------------------------- measuring

def n_motions(n):
    """Number of motions OpenCV forms from ``n`` poses (all pairs ``i < j``).

    Parameters
    ----------
    n : int
        Number of poses.

    Returns
    -------
    int
        ``n (n - 1) / 2``.
    """
    return n * (n - 1) // 2


def default_repeat(n):
    """Default number of timed runs of our call for a recording of ``n`` poses.

    Parameters
    ----------
    n : int
        Number of poses.

    Returns
    -------
    int
        100 for ``n <= 30`` (a call takes about a millisecond, and on a shared machine the
        best of 30 still varies by tens of percent), 30 for ``n <= 100``, 3 for
        ``n <= 1000``, 1 above.
    """
    if n <= 30:
        return 100
    if n <= 100:
        return 30
    return 3 if n <= 1000 else 1


def time_call(func, args, kwargs, repeat):
    """Run ``func(*args, **kwargs)`` `repeat` times and time each run.

    The garbage collector runs once before and is disabled during the runs (as in
    :mod:`timeit`), so a collection triggered by earlier allocations does not land in the
    timing; a collection before every run would also evict the caches before each of them,
    which at a millisecond per call doubles both functions' times.  With more than one run,
    one untimed call comes first (lazy imports and caches are not what is measured).

    Parameters
    ----------
    func : callable
        The function to time.
    args : tuple
        Positional arguments.
    kwargs : dict
        Keyword arguments.
    repeat : int
        Number of runs (>= 1).

    Returns
    -------
    times : list of float
        Wall-clock seconds of every run (``time.perf_counter``).
    result : object
        The return value of the last run.
    """
    times = []
    result = None
    gc.collect()
    gc.disable()
    try:
        if repeat > 1:
            func(*args, **kwargs)
        for _ in range(repeat):
            start = time.perf_counter()
            result = func(*args, **kwargs)
            times.append(time.perf_counter() - start)
    finally:
        gc.enable()
    return times, result


def time_interleaved(funcs, args, kwargs, repeat):
    """Time several functions on the same arguments, alternating their runs.

    Side by side in the strict sense: run ``k`` of every function follows run ``k`` of the
    one before, so that the load of other processes, which changes over seconds, weighs on
    all of them alike.  Each function is called once untimed first (which also finds the
    ones that raise); the garbage collector is off during the runs, as in :func:`time_call`.

    Parameters
    ----------
    funcs : list of callable
    args : tuple
    kwargs : dict
    repeat : int
        Timed runs of each function (>= 1).

    Returns
    -------
    list of (list of float or None, object, str or None)
        Per function: the run times (None if it raised), its last result, and the text of
        its exception (or None).
    """
    out = []
    for func in funcs:
        try:
            out.append([[], func(*args, **kwargs), None])
        except Exception as exc:  # noqa: BLE001  (reported verbatim in the table)
            out.append([None, None, _error_text(exc)])
    gc.collect()
    gc.disable()
    try:
        for _ in range(repeat):
            for record, func in zip(out, funcs):
                if record[0] is not None:
                    start = time.perf_counter()
                    record[1] = func(*args, **kwargs)
                    record[0].append(time.perf_counter() - start)
    finally:
        gc.enable()
    return [tuple(record) for record in out]


def peak_memory_mb(func, args, kwargs):
    """Peak memory allocated during one call, as seen by :mod:`tracemalloc`.

    numpy reports its array buffers to tracemalloc, so the peak includes them.  The
    call runs with tracing on, which slows it down: it is never one of the timed runs.

    Parameters
    ----------
    func : callable
        The function to measure.
    args : tuple
        Positional arguments.
    kwargs : dict
        Keyword arguments.

    Returns
    -------
    float
        Peak of the traced memory above its level at the start of the call, in MB
        (10**6 bytes).
    """
    gc.collect()
    tracemalloc.start()
    try:
        tracemalloc.reset_peak()
        baseline = tracemalloc.get_traced_memory()[0]
        func(*args, **kwargs)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    return (peak - baseline) / 1e6


def rotation_deviation_deg(R1, R2):
    """Geodesic angle between two rotation matrices, in degrees.

    Uses ``theta = 2 arcsin(||R1 - R2||_F / (2 sqrt 2))``, exact for rotations and,
    unlike ``arccos((trace(R1^T R2) - 1) / 2)``, accurate for tiny angles (the two
    answers are expected to agree to ~1e-9).

    Parameters
    ----------
    R1, R2 : array_like, shape (3, 3)
        Rotation matrices.

    Returns
    -------
    float
        The angle of ``R1^T R2``, in degrees.
    """
    d = np.linalg.norm(np.asarray(R1, dtype=float) - np.asarray(R2, dtype=float))
    return math.degrees(2.0 * math.asin(min(1.0, d / (2.0 * math.sqrt(2.0)))))


def max_rss_mb():
    """Largest resident set size of this process so far, in MB (10**6 bytes).

    Returns
    -------
    float
        ``resource.getrusage(RUSAGE_SELF).ru_maxrss`` converted to MB (the field is in
        kilobytes on Linux, in bytes on macOS).
    """
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    factor = 1.0 if sys.platform == "darwin" else 1024.0
    return rss * factor / 1e6


def _error_text(exc):
    return f"{type(exc).__name__}: {exc}".strip()


def _cv2_estimate(done, n):
    """Quadratic (in poses) extrapolation of cv2's time from its largest measured size.

    Parameters
    ----------
    done : dict
        ``{n: best cv2 seconds}`` measured so far for the method.
    n : int
        The size to estimate.

    Returns
    -------
    tuple of (float, int) or None
        Estimated seconds and the size it was extrapolated from, or None when cv2 was not
        measured at any size.
    """
    if not done:
        return None
    n_ref = max(done)
    return done[n_ref] * n_motions(n) / n_motions(n_ref), n_ref


def blas_context(setting):
    """The context a cell runs in for a ``--blas`` setting.

    Parameters
    ----------
    setting : {"single", "default"}
        ``"single"``: numpy's BLAS (and any other loaded BLAS) limited to one thread with
        threadpoolctl, what ``OMP_NUM_THREADS=1`` does to OpenBLAS; ``"default"``: the thread
        counts the environment gives.

    Returns
    -------
    context manager
    """
    if setting == "single":
        return threadpool_limits(limits=1, user_api="blas")
    return threadpool_limits(limits=None)


def blas_threads(setting):
    """``{library: threads}`` of the loaded BLAS libraries under a ``--blas`` setting.

    Parameters
    ----------
    setting : {"single", "default"}

    Returns
    -------
    dict
    """
    with blas_context(setting):
        return {Path(i["filepath"]).name: i["num_threads"] for i in threadpool_info()
                if i["user_api"] == "blas"}


def bench_one(scene_args, truth, method_name, method, n, repeat, run_cv2, cv2_repeat,
              cv2_done):
    """Time ours and cv2's on one recording and compare their answers.

    Parameters
    ----------
    scene_args : tuple of list
        ``(R_gripper2base, t_gripper2base, R_target2cam, t_target2cam)`` as lists of
        arrays, given unchanged to both functions.
    truth : tuple of ndarray
        The scene's true ``(R, t)`` (shapes (3, 3) and (3,)), for the errors of both
        answers (recorded in the JSON output only).
    method_name : str
        Lower-case method name (for the record).
    method : int
        The cv2 method constant.
    n : int
        Number of poses.
    repeat : int
        Timed runs of our call.
    run_cv2 : bool
        Whether to call cv2 at this size.
    cv2_repeat : int
        Timed runs of cv2's call.
    cv2_done : dict
        ``{n: best cv2 seconds}`` of the earlier sizes of this method; updated.

    Returns
    -------
    dict
        The raw numbers of this (method, n) cell; see the module's ``--json`` output.
    """
    kwargs = {"method": method}
    row = {
        "method": method_name, "n": n, "motions": n_motions(n), "repeat": repeat,
        "ours_times_s": None, "ours_best_s": None, "ours_error": None, "peak_mb": None,
        "cv2_times_s": None, "cv2_best_s": None, "cv2_error": None, "cv2_skipped": not run_cv2,
        "cv2_estimate_s": None, "cv2_estimate_from_n": None,
        "ratio": None, "dev_rot_deg": None, "dev_t": None,
        "ours_err_rot_deg": None, "ours_err_t": None, "cv2_err_rot_deg": None, "cv2_err_t": None,
        "max_rss_after_ours_mb": None, "max_rss_after_cv2_mb": None,
    }
    ours = theirs = None
    if run_cv2 and cv2_repeat == repeat:
        # Both at the same count: their runs alternate (time_interleaved).
        (times, ours, error), (cv_times, theirs, cv_error) = time_interleaved(
            [axxb_cv.calibrateHandEye, cv2.calibrateHandEye], scene_args, kwargs, repeat)
        if error is None:
            row["ours_times_s"], row["ours_best_s"] = times, min(times)
        row["ours_error"] = error
        if cv_error is None:
            row["cv2_times_s"], row["cv2_best_s"] = cv_times, min(cv_times)
            cv2_done[n] = min(cv_times)
        row["cv2_error"] = cv_error
    else:
        try:
            times, ours = time_call(axxb_cv.calibrateHandEye, scene_args, kwargs, repeat)
            row["ours_times_s"], row["ours_best_s"] = times, min(times)
        except Exception as exc:  # noqa: BLE001  (reported verbatim in the table)
            row["ours_error"] = _error_text(exc)
    if ours is not None:
        row["peak_mb"] = peak_memory_mb(axxb_cv.calibrateHandEye, scene_args, kwargs)
        row["ours_err_rot_deg"] = rotation_deviation_deg(ours[0], truth[0])
        row["ours_err_t"] = float(np.linalg.norm(np.ravel(ours[1]) - truth[1]))

    row["max_rss_after_ours_mb"] = max_rss_mb()
    if run_cv2:
        if cv2_repeat != repeat:
            try:
                times, theirs = time_call(cv2.calibrateHandEye, scene_args, kwargs, cv2_repeat)
                row["cv2_times_s"], row["cv2_best_s"] = times, min(times)
                cv2_done[n] = min(times)
            except Exception as exc:  # noqa: BLE001
                row["cv2_error"] = _error_text(exc)
        if ours is not None and theirs is not None:
            row["ratio"] = row["cv2_best_s"] / row["ours_best_s"]
            row["dev_rot_deg"] = rotation_deviation_deg(ours[0], theirs[0])
            row["dev_t"] = float(np.linalg.norm(np.ravel(ours[1]) - np.ravel(theirs[1])))
            row["cv2_err_rot_deg"] = rotation_deviation_deg(theirs[0], truth[0])
            row["cv2_err_t"] = float(np.linalg.norm(np.ravel(theirs[1]) - truth[1]))
        row["max_rss_after_cv2_mb"] = max_rss_mb()
    else:
        estimate = _cv2_estimate(cv2_done, n)
        if estimate is not None:
            row["cv2_estimate_s"], row["cv2_estimate_from_n"] = estimate
    return row


# --------------------------------------------------------------------------- formatting

def _fmt_ms(seconds):
    if seconds is None:
        return "-"
    ms = seconds * 1e3
    if ms < 10:
        return f"{ms:.3f}"
    if ms < 1000:
        return f"{ms:.1f}"
    return f"{ms:,.0f}"


def _fmt_sci(value):
    if value is None:
        return "-"
    return "0" if value == 0 else f"{value:.1e}"


def _fmt_cv2(row):
    if row["cv2_error"] is not None:
        return "error (see below)"
    if row["cv2_skipped"]:
        if row["cv2_estimate_s"] is None:
            return "skipped"
        est = row["cv2_estimate_s"]
        return f"skipped: ~{est:,.0f}s expected" if est >= 10 else f"skipped: ~{est:.2g}s expected"
    return _fmt_ms(row["cv2_best_s"])


def format_table(method_name, rows, setting=None):
    """A Markdown table of one method's rows, columns padded to a common width.

    Parameters
    ----------
    method_name : str
        Title of the table.
    rows : list of dict
        Rows returned by :func:`bench_one`, in size order.
    setting : str, optional
        The BLAS setting of the rows, named in the title.

    Returns
    -------
    str
        The title, the table and, below it, the text of any error.
    """
    header = ["n", "motions", "ours [ms]", "cv2 [ms]", "ratio", "dev rot [deg]", "dev t",
              "peak MB"]
    body = []
    notes = []
    for r in rows:
        ours = "error (see below)" if r["ours_error"] is not None else _fmt_ms(r["ours_best_s"])
        body.append([
            str(r["n"]), f"{r['motions']:,}", ours, _fmt_cv2(r),
            "-" if r["ratio"] is None else f"{r['ratio']:,.1f}",
            _fmt_sci(r["dev_rot_deg"]), _fmt_sci(r["dev_t"]),
            "-" if r["peak_mb"] is None else f"{r['peak_mb']:.2f}",
        ])
        if r["ours_error"] is not None:
            notes.append(f"- n={r['n']}: axxb_cv.calibrateHandEye raised {r['ours_error']}")
        if r["cv2_error"] is not None:
            notes.append(f"- n={r['n']}: cv2.calibrateHandEye raised {r['cv2_error']}")
        if r["cv2_skipped"] and r["cv2_estimate_from_n"] is not None:
            notes.append(f"- n={r['n']}: cv2 not run; estimate = cv2 time at "
                         f"n={r['cv2_estimate_from_n']} x motion-count ratio")
    widths = [max(len(line[k]) for line in [header] + body) for k in range(len(header))]

    def line(cells):
        # n and the numbers right-aligned, as numbers are read.
        return "| " + " | ".join(c.rjust(w) for c, w in zip(cells, widths)) + " |"

    title = f"### {method_name} (cv2.CALIB_HAND_EYE_{method_name.upper()})"
    if setting is not None:
        title += f", BLAS {setting}"
    out = [title, "", line(header), "|" + "|".join("-" * (w + 1) + ":" for w in widths) + "|"]
    out += [line(cells) for cells in body]
    if notes:
        out += [""] + notes
    return "\n".join(out)


def format_summary(rows, methods, settings):
    """One Markdown table of every size and setting: our time, cv2's and their ratio per method.

    Parameters
    ----------
    rows : dict
        ``{(setting, method): [row, ...]}`` of :func:`bench_one` rows in size order.
    methods : list of str
    settings : list of str

    Returns
    -------
    str
        Cells read ``ours / cv2 ms (cv2/ours)``; ``~`` marks cv2 times extrapolated from a
        smaller size.
    """
    def cell(r):
        if r["ours_error"] is not None:
            return "error"
        ours = _fmt_ms(r["ours_best_s"])
        if r["cv2_best_s"] is not None:
            return f"{ours} / {_fmt_ms(r['cv2_best_s'])} ({r['ratio']:,.2f}x)"
        if r["cv2_estimate_s"] is not None:
            est = r["cv2_estimate_s"]
            return f"{ours} / ~{_fmt_ms(est)} (~{est / r['ours_best_s']:,.0f}x)"
        return f"{ours} / -"

    header = ["n", "BLAS"] + methods
    body = []
    sizes = [r["n"] for r in rows[(settings[0], methods[0])]]
    for k, n in enumerate(sizes):
        for setting in settings:
            body.append([str(n), setting] + [cell(rows[(setting, m)][k]) for m in methods])
    widths = [max(len(line[c]) for line in [header] + body) for c in range(len(header))]

    def line(cells):
        return "| " + " | ".join(c.rjust(w) for c, w in zip(cells, widths)) + " |"

    out = ["### Summary: ours / cv2 [ms] (ratio cv2/ours; above 1 we are faster)", "",
           line(header), "|" + "|".join("-" * (w + 1) + ":" for w in widths) + "|"]
    return "\n".join(out + [line(cells) for cells in body])


def environment():
    """What the numbers depend on: versions, machine, threading-related variables.

    Returns
    -------
    dict
        Python, numpy, OpenCV and axxb_cv versions, platform, CPU count, cv2's thread
        count, the values of the BLAS/OpenMP environment variables (None when unset; this
        script never changes them), the BLAS libraries' thread counts under each ``--blas``
        setting, and the load averages (other processes competing for the cores distort
        the timings).
    """
    return {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "cv2": cv2.__version__,
        "axxb_cv": getattr(axxb_cv, "__version__", "unknown"),
        "platform": platform.platform(),
        "machine": platform.machine(),
        "cpu_count": os.cpu_count(),
        "cv2_num_threads": cv2.getNumThreads(),
        "env": {k: os.environ.get(k) for k in _ENV_VARS},
        "blas_threads": {setting: blas_threads(setting) for setting in BLAS_SETTINGS},
        "load_average": _load_average(),
    }


def _load_average():
    """The 1, 5 and 15 minute load averages (None where the OS does not report them)."""
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except (AttributeError, OSError):
        return None


# --------------------------------------------------------------------------- main

def build_parser():
    """The command-line parser.

    Returns
    -------
    argparse.ArgumentParser
    """
    parser = argparse.ArgumentParser(
        description="Time axxb_cv.calibrateHandEye against cv2.calibrateHandEye, side by "
                    "side in one process on the same seeded noisy scenes, for OpenCV's five "
                    "methods, and compare their answers and our peak memory.",
    )
    parser.add_argument(
        "--sizes", type=int, nargs="+", default=list(DEFAULT_SIZES), metavar="N",
        help="numbers of poses n (all n(n-1)/2 pairs i<j are used as motions); "
             "default: %(default)s")
    parser.add_argument(
        "--repeat", type=int, default=None, metavar="R",
        help="timed runs of our call per (method, n), best reported; default 100 for n<=30, "
             "30 for n<=100, 3 for n<=1000 and 1 above. cv2 gets the same number of runs "
             "below n=1000 and a single run from n=1000 on (each takes seconds)")
    parser.add_argument(
        "--cv2-max-n", type=int, default=1000, metavar="N",
        help="largest n at which cv2 is run; above it cv2 is skipped and its time "
             "extrapolated quadratically from the largest measured n (default: %(default)s; "
             "cv2 takes ~2-15 s per method at n=1000 and ~100x that at n=10000)")
    parser.add_argument(
        "--methods", nargs="+", default=[m for m, _ in METHODS],
        choices=[m for m, _ in METHODS], metavar="METHOD",
        help="methods to run, among %(choices)s; default: all five")
    parser.add_argument(
        "--blas", choices=("single", "default", "both"), default="both",
        help="numpy's BLAS threads: 'single' limits them to one (threadpoolctl, what "
             "OMP_NUM_THREADS=1 does), 'default' leaves the environment's, 'both' runs every "
             "cell under each, in this one process (default: %(default)s)")
    parser.add_argument(
        "--scene", choices=("opencv", "random"), default="opencv",
        help="'opencv': axxb_cv.synthetic.opencv_scene(n, noise=True), OpenCV's own test "
             "distribution and noise; 'random': random_scene with --rotation-noise and "
             "--translation-noise (default: %(default)s)")
    parser.add_argument(
        "--rotation-noise", type=float, default=0.002, metavar="RAD",
        help="with --scene random: std of the rotation-vector noise on the camera poses, "
             "radians (default: %(default)s)")
    parser.add_argument(
        "--translation-noise", type=float, default=0.002, metavar="M",
        help="with --scene random: std of the translation noise on the camera poses, metres "
             "(default: %(default)s)")
    parser.add_argument(
        "--seed", type=int, default=0,
        help="seed of the scenes; size n uses seed + n (default: %(default)s)")
    parser.add_argument(
        "--json", type=Path, default=None, metavar="OUT.json",
        help="also write the raw numbers (all run times, deviations, memory, environment) "
             "to this file")
    return parser


def _as_cv2_lists(scene):
    """The scene's four cv2 arguments as lists of arrays, as users pass them.

    Rotations are (3, 3) matrices and translations (3, 1) columns (what ``cv2.solvePnP``
    and most robot drivers' wrappers give); every array is its own contiguous float64 copy.
    """
    R_g, t_g, R_c, t_c = scene.cv2_args()
    return ([np.array(R) for R in R_g], [np.array(t).reshape(3, 1) for t in t_g],
            [np.array(R) for R in R_c], [np.array(t).reshape(3, 1) for t in t_c])


def main(argv=None):
    """Run the benchmark and print one table per method.

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status: 0.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    if any(n < 3 for n in args.sizes):
        parser.error("every size must be >= 3 poses")
    if args.repeat is not None and args.repeat < 1:
        parser.error("--repeat must be >= 1")
    sizes = sorted(set(args.sizes))
    methods = [(name, code) for name, code in METHODS if name in args.methods]
    settings = list(BLAS_SETTINGS) if args.blas == "both" else [args.blas]
    env = environment()

    print("# axxb_cv.calibrateHandEye vs cv2.calibrateHandEye (side by side, one process)")
    print()
    print(f"python {env['python']}, numpy {env['numpy']}, cv2 {env['cv2']}, "
          f"axxb_cv {env['axxb_cv']}; {env['platform']}; {env['cpu_count']} CPUs; "
          f"cv2.getNumThreads() = {env['cv2_num_threads']}")
    print(f"load average (1, 5, 15 min) at start: {env['load_average']}")
    print("environment (not changed by this script): "
          + ", ".join(f"{k}={v if v is not None else '(unset)'}" for k, v in env["env"].items()))
    print("BLAS threads per setting: " + "; ".join(
        f"{setting}: " + ", ".join(f"{lib} {k}" for lib, k in env["blas_threads"][setting].items())
        for setting in settings))
    if args.scene == "opencv":
        print(f"scene: opencv_scene(n, noise=True, random_state={args.seed}+n), eye-in-hand, "
              "inputs as lists of (3,3) and (3,1) arrays")
    else:
        print(f"scene: random_scene(n, rotation_noise={args.rotation_noise}, "
              f"translation_noise={args.translation_noise}, random_state={args.seed}+n), "
              f"eye-in-hand, inputs as lists of (3,3) and (3,1) arrays")
    print("ours: best of --repeat runs (default 100 for n<=30, 30 for n<=100, 3 for n<=1000, "
          "1 above); cv2: "
          f"same runs below n=1000, one run from n=1000, skipped above n={args.cv2_max_n}")
    print()
    sys.stdout.flush()

    rows = {(setting, name): [] for setting in settings for name, _ in methods}
    cv2_done = {key: {} for key in rows}
    # A few untimed calls of both functions first: the process's first calls (imports done
    # lazily, caches, page faults) would otherwise land in the first cell only.
    warm = _as_cv2_lists(opencv_scene(10, noise=True, random_state=args.seed))
    for _ in range(20):
        for _, code in methods:
            axxb_cv.calibrateHandEye(*warm, method=code)
            cv2.calibrateHandEye(*warm, method=code)
    started = time.perf_counter()
    for n in sizes:
        if args.scene == "opencv":
            scene = opencv_scene(n, noise=True, random_state=args.seed + n)
        else:
            scene = random_scene(n, rotation_noise=args.rotation_noise,
                                 translation_noise=args.translation_noise,
                                 random_state=args.seed + n)
        scene_args = _as_cv2_lists(scene)
        repeat = args.repeat if args.repeat is not None else default_repeat(n)
        run_cv2 = n <= args.cv2_max_n
        cv2_repeat = repeat if n < 1000 else 1
        for name, code in methods:
            # The settings of one cell run back to back, so that load changes between them
            # are as small as the run allows.
            for setting in settings:
                with blas_context(setting):
                    row = bench_one(scene_args, (scene.R_true, scene.t_true), name, code, n,
                                    repeat, run_cv2, cv2_repeat, cv2_done[(setting, name)])
                row["blas"] = setting
                rows[(setting, name)].append(row)
                print(f"[{time.perf_counter() - started:7.1f} s] {name:<10} n={n:<6} "
                      f"BLAS {setting:<7} ours={_fmt_ms(row['ours_best_s'])} ms  "
                      f"cv2={_fmt_cv2(row)}"
                      + (f"  ERROR {row['ours_error']}" if row["ours_error"] else ""),
                      file=sys.stderr, flush=True)
        del scene, scene_args

    for name, _ in methods:
        for setting in settings:
            print(format_table(name, rows[(setting, name)], setting if len(settings) > 1 else None))
            print()
    print(format_summary(rows, [name for name, _ in methods], settings))
    print()
    rss = max_rss_mb()
    total = time.perf_counter() - started
    print(f"max RSS of the process (resource.getrusage, whole run incl. cv2): {rss:.1f} MB")
    print(f"total wall time: {total:.1f} s; load average (1, 5, 15 min) at end: "
          f"{_load_average()}")
    print("dev rot: geodesic angle between the two rotations; dev t: norm of the difference "
          "of the two translations (data unit); peak MB: tracemalloc peak during one extra "
          "untimed call of ours")

    if args.json is not None:
        record = {
            "environment": env,
            "settings": {"sizes": sizes, "repeat": args.repeat, "cv2_max_n": args.cv2_max_n,
                         "blas": settings, "scene": args.scene,
                         "rotation_noise": args.rotation_noise,
                         "translation_noise": args.translation_noise, "seed": args.seed},
            "results": {f"{name} {setting}": r for (setting, name), r in rows.items()},
            "max_rss_mb": rss, "total_wall_s": total, "load_average_end": _load_average(),
        }
        args.json.write_text(json.dumps(record, indent=2) + "\n")
        print(f"raw numbers written to {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
