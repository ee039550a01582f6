"""The three speed targets at 1,000 poses and more, side by side with cv2 where it has a counterpart.

1. ``axxb_cv.calibrate_hand_eye(G, C)`` (default method ``"maximum_likelihood"``) on 1,000 poses:
   target <= 200 ms.  Scenes: ``random_scene(1000, rotation_noise=2e-3, translation_noise=2e-3,
   random_state=0)`` and ``opencv_scene(1000, noise=True, random_state=0)``.  cv2's
   counterparts on the same poses, in the same process: ``cv2.calibrateRobotWorldHandEye``
   (Shah, Li), which also estimates X and the other fixed transform from the absolute poses,
   and, once (it takes seconds), ``cv2.calibrateHandEye`` (Park) on all 499,500 pairs.
2. ``result.covariance`` of ``calibrate_hand_eye(G, C, method="park")`` on the same scenes:
   target <= 100 ms and bounded memory (tracemalloc peak of the call).  Each timed run reads
   the property of a fresh copy of the result (the property caches).  No cv2 counterpart.
3. ``axxb-realign sample_data/hand_stream.csv sample_data/eye_stream.csv --method nonlinear
   --json OUT`` as a command: target <= 3 s wall and <= 500 MB peak RSS.  Each run is a
   child process; its wall time is ``time.perf_counter`` around it and its peak RSS the
   child's ``ru_maxrss`` (``os.wait4``), what ``/usr/bin/time -v`` reports as "Maximum
   resident set size".  Also timed: the same CLI call in this process (no interpreter start
   or imports).  No cv2 counterpart (cv2 neither realigns streams nor has eq. 34's refinement).

Times are the best of ``--repeat`` runs, the garbage collector off during each run (as
:mod:`timeit`).  The header prints the load average: on a shared machine other processes make
every column slower and noisier.  The script changes no environment or thread setting.

Run from the repository root: ``python benchmarks/bench_speed_targets.py`` (``--help``).
"""
from __future__ import annotations

import argparse
import contextlib
import copy
import gc
import io
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
import tracemalloc
import warnings
from pathlib import Path

import numpy as np

import cv2

import axxb_cv
from axxb_cv import geometry as geo
from axxb_cv.synthetic import opencv_scene, random_scene

N_POSES = 1000
TARGET_ML_S = 0.200
TARGET_COV_S = 0.100
TARGET_REALIGN_S = 3.0
TARGET_REALIGN_MB = 500.0
ROOT = Path(__file__).resolve().parents[1]
STREAMS = (ROOT / "sample_data" / "hand_stream.csv", ROOT / "sample_data" / "eye_stream.csv")
_ENV_VARS = ("OPENBLAS_CORETYPE", "OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


# --------------------------------------------------------------------------- measuring

def best_time(fn, repeat):
    """Best and all wall-clock times (s) of ``repeat`` runs of ``fn()``, and its last result.

    Parameters
    ----------
    fn : callable
        Called without arguments.
    repeat : int
        Runs (>= 1); the garbage collector is off during each.

    Returns
    -------
    best : float
    times : list of float
    result : object
    """
    times, out = [], None
    for _ in range(repeat):
        gc.collect()
        gc.disable()
        try:
            t0 = time.perf_counter()
            out = fn()
            times.append(time.perf_counter() - t0)
        finally:
            gc.enable()
    return min(times), times, out


def peak_mb(fn):
    """Peak traced memory (MB, 10^6 bytes) above the start of one untimed call of ``fn()``.

    numpy reports its buffers to :mod:`tracemalloc`, so the peak covers the arrays.
    """
    gc.collect()
    tracemalloc.start()
    try:
        base = tracemalloc.get_traced_memory()[0]
        tracemalloc.reset_peak()
        fn()
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    return (peak - base) / 1e6


def child_run(argv):
    """Run a command as a child process: ``(wall s, peak RSS MB, exit code)``.

    The peak RSS is the child's own ``ru_maxrss`` from ``os.wait4`` (kilobytes on Linux).
    """
    t0 = time.perf_counter()
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, cwd=ROOT)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    err = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
    if proc.stderr:
        proc.stderr.close()
    factor = 1.0 if sys.platform == "darwin" else 1024.0
    return wall, usage.ru_maxrss * factor / 1e6, proc.returncode, err


def rotation_deviation_deg(R1, R2):
    """Geodesic angle (degrees) between two rotations, accurate for tiny angles."""
    d = np.linalg.norm(np.asarray(R1, dtype=float) - np.asarray(R2, dtype=float))
    return float(np.degrees(2.0 * np.arcsin(min(1.0, d / (2.0 * np.sqrt(2.0))))))


def load_average():
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except (AttributeError, OSError):
        return None


# --------------------------------------------------------------------------- the targets

def scenes():
    """The two 1,000-pose scenes of targets 1 and 2: ``{name: Scene}``."""
    return {
        "random_scene": random_scene(N_POSES, rotation_noise=2e-3, translation_noise=2e-3,
                                     random_state=0),
        "opencv_scene": opencv_scene(N_POSES, noise=True, random_state=0),
    }


def _cv2_robot_world(G, C, method):
    """X (cam2gripper, 4x4) from ``cv2.calibrateRobotWorldHandEye`` on the absolute poses.

    cv2 takes world2cam (= target2cam) and base2gripper poses and returns base2world and
    gripper2cam; X is the inverse of gripper2cam.
    """
    Gi = geo.se3_inverse(G)
    out = cv2.calibrateRobotWorldHandEye(
        [c[:3, :3] for c in C], [c[:3, 3:4] for c in C],
        [g[:3, :3] for g in Gi], [g[:3, 3:4] for g in Gi], method=method)
    return geo.se3_inverse(geo.make_transform(out[2], np.ravel(out[3])))


def _cv2_hand_eye(scene):
    R, t = cv2.calibrateHandEye(*scene.cv2_args(), method=cv2.CALIB_HAND_EYE_PARK)
    return geo.make_transform(R, np.ravel(t))


def _errors(X, scene):
    return (rotation_deviation_deg(X[:3, :3], scene.R_true),
            float(np.linalg.norm(X[:3, 3] - scene.t_true)))


def bench_ml(name, scene, repeat, run_cv2_hand_eye):
    """Target 1 on one scene, with cv2's counterparts: a list of table rows (dicts)."""
    G, C = scene.T_gripper2base, scene.T_target2cam
    best, times, result = best_time(lambda: axxb_cv.calibrate_hand_eye(G, C), repeat)
    rows = [{"target": 1, "scene": name, "call": "calibrate_hand_eye (maximum_likelihood)",
             "best_s": best, "times_s": times, "goal_s": TARGET_ML_S,
             "peak_mb": peak_mb(lambda: axxb_cv.calibrate_hand_eye(G, C)),
             "err": _errors(result.X, scene), "dev": None}]
    cv2_calls = [("cv2.calibrateRobotWorldHandEye (SHAH)",
                  lambda: _cv2_robot_world(G, C, cv2.CALIB_ROBOT_WORLD_HAND_EYE_SHAH), repeat),
                 ("cv2.calibrateRobotWorldHandEye (LI)",
                  lambda: _cv2_robot_world(G, C, cv2.CALIB_ROBOT_WORLD_HAND_EYE_LI), repeat)]
    if run_cv2_hand_eye:
        cv2_calls.append(("cv2.calibrateHandEye (PARK), 1 run", lambda: _cv2_hand_eye(scene), 1))
    for label, fn, runs in cv2_calls:
        b, ts, X = best_time(fn, runs)
        rows.append({"target": 1, "scene": name, "call": label, "best_s": b, "times_s": ts,
                     "goal_s": None, "peak_mb": None, "err": _errors(X, scene),
                     "dev": (rotation_deviation_deg(X[:3, :3], result.X[:3, :3]),
                             float(np.linalg.norm(X[:3, 3] - result.X[:3, 3])))})
    return rows


def bench_covariance(name, scene, repeat):
    """Target 2 on one scene: one table row."""
    result = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam, method="park")

    def fresh():
        r = copy.copy(result)
        r._covariance = None          # the property caches its value
        return r.covariance

    best, times, cov = best_time(fresh, repeat)
    return {"target": 2, "scene": name, "call": "calibrate_hand_eye(method='park').covariance",
            "best_s": best, "times_s": times, "goal_s": TARGET_COV_S, "peak_mb": peak_mb(fresh),
            "err": None, "dev": None, "sd": np.sqrt(np.diag(cov)).tolist()}


def realign_command():
    """``axxb-realign`` as installed, else the module it runs."""
    exe = shutil.which("axxb-realign")
    return [exe] if exe else [sys.executable, "-m", "axxb_cv.association._cli"]


def bench_realign(repeat, out_dir):
    """Target 3: the command as a child process, and the same CLI call in this process."""
    from axxb_cv.association._cli import main as cli_main
    out = str(Path(out_dir) / "realign.json")
    args = [str(STREAMS[0]), str(STREAMS[1]), "--method", "nonlinear", "--json", out]
    runs = [child_run(realign_command() + args) for _ in range(repeat)]
    failed = [r for r in runs if r[2] != 0]
    if failed:
        raise RuntimeError(f"axxb-realign exited with {failed[0][2]}: {failed[0][3][-2000:]}")
    walls = [r[0] for r in runs]
    rss = [r[1] for r in runs]

    def in_process():
        with contextlib.redirect_stdout(io.StringIO()), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return cli_main(args)

    best, times, _ = best_time(in_process, repeat)
    report = json.loads(Path(out).read_text())
    return [{"target": 3, "scene": "sample streams",
             "call": "axxb-realign --method nonlinear (command)",
             "best_s": min(walls), "times_s": walls, "goal_s": TARGET_REALIGN_S,
             "rss_mb": max(rss), "rss_runs_mb": rss, "goal_mb": TARGET_REALIGN_MB,
             "n_motions": report.get("n_pairs"), "err": None, "dev": None},
            {"target": 3, "scene": "sample streams", "call": "the same CLI call in this process",
             "best_s": best, "times_s": times, "goal_s": None, "err": None, "dev": None}]


# --------------------------------------------------------------------------- output

def _ms(s):
    return "-" if s is None else (f"{s * 1e3:.1f}" if s < 1 else f"{s * 1e3:,.0f}")


def format_table(rows):
    """A Markdown table of all rows, columns padded."""
    header = ["target", "scene", "call", "best [ms]", "goal [ms]", "memory [MB]",
              "err rot [deg] / t [m]", "dev from ours rot [deg] / t [m]"]
    body = []
    for r in rows:
        if "rss_mb" in r:
            mem = f"{r['rss_mb']:.0f} RSS (goal {r['goal_mb']:.0f})"
        elif r.get("peak_mb") is not None:
            mem = f"{r['peak_mb']:.1f} peak"
        else:
            mem = "-"
        err = "-" if r["err"] is None else f"{r['err'][0]:.4f} / {r['err'][1]:.2e}"
        dev = "-" if r["dev"] is None else f"{r['dev'][0]:.4f} / {r['dev'][1]:.2e}"
        goal = "-" if r["goal_s"] is None else _ms(r["goal_s"])
        body.append([str(r["target"]), r["scene"], r["call"], _ms(r["best_s"]), goal, mem, err,
                     dev])
    widths = [max(len(x[k]) for x in [header] + body) for k in range(len(header))]

    def line(cells):
        return "| " + " | ".join(c.ljust(w) if k < 3 else c.rjust(w)
                                 for k, (c, w) in enumerate(zip(cells, widths))) + " |"

    sep = "|" + "|".join("-" * (w + 2) for w in widths) + "|"
    return "\n".join([line(header), sep] + [line(b) for b in body])


def build_parser():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=5, metavar="R",
                   help="timed runs of targets 1 and 2, best reported (default: %(default)s)")
    p.add_argument("--realign-repeat", type=int, default=3, metavar="R",
                   help="runs of target 3 (default: %(default)s)")
    p.add_argument("--no-cv2-hand-eye", action="store_true",
                   help="skip cv2.calibrateHandEye (Park) on the 499,500 pairs (~2-15 s per scene)")
    p.add_argument("--targets", type=int, nargs="+", default=[1, 2, 3], choices=[1, 2, 3])
    p.add_argument("--json", type=Path, default=None, metavar="OUT.json",
                   help="also write every run time and the environment to this file")
    return p


def main(argv=None):
    args = build_parser().parse_args(argv)
    if args.repeat < 1 or args.realign_repeat < 1:
        raise SystemExit("--repeat and --realign-repeat must be >= 1")
    env = {"python": platform.python_version(), "numpy": np.__version__, "cv2": cv2.__version__,
           "platform": platform.platform(), "cpu_count": os.cpu_count(),
           "cv2_num_threads": cv2.getNumThreads(),
           "env": {k: os.environ.get(k) for k in _ENV_VARS}, "load_average_start": load_average()}
    print("# Speed targets at 1,000 poses (side by side with cv2, one process)")
    print()
    print(f"python {env['python']}, numpy {env['numpy']}, cv2 {env['cv2']}; {env['platform']}; "
          f"{env['cpu_count']} CPUs; cv2.getNumThreads() = {env['cv2_num_threads']}")
    print(f"load average (1, 5, 15 min) at start: {env['load_average_start']}")
    print("environment (not changed): "
          + ", ".join(f"{k}={v if v is not None else '(unset)'}" for k, v in env["env"].items()))
    print(f"targets 1-2: best of {args.repeat} runs; target 3: best of {args.realign_repeat}, "
          "peak RSS the largest of the runs")
    print()
    sys.stdout.flush()
    rows = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")       # HandEyeWarning lines are not what is timed
        if 1 in args.targets or 2 in args.targets:
            for name, scene in scenes().items():
                if 1 in args.targets:
                    ml_rows = bench_ml(name, scene, args.repeat, not args.no_cv2_hand_eye)
                    rows += ml_rows
                    print(f"target 1 {name}: {_ms(ml_rows[0]['best_s'])} ms", file=sys.stderr,
                          flush=True)
                if 2 in args.targets:
                    rows.append(bench_covariance(name, scene, args.repeat))
                    print(f"target 2 {name}: {_ms(rows[-1]['best_s'])} ms", file=sys.stderr,
                          flush=True)
    if 3 in args.targets:
        with tempfile.TemporaryDirectory() as tmp:
            rows += bench_realign(args.realign_repeat, tmp)
        print(f"target 3: {_ms(rows[-2]['best_s'])} ms", file=sys.stderr, flush=True)
    print(format_table(rows))
    print()
    env["load_average_end"] = load_average()
    print(f"load average (1, 5, 15 min) at end: {env['load_average_end']}")
    print("err: against the scene's truth; dev: between cv2's X and ours on the same poses; "
          "memory: tracemalloc peak of one extra untimed call (targets 1-2), the child's peak "
          "RSS (target 3)")
    if args.json is not None:
        args.json.write_text(json.dumps({"environment": env, "rows": rows}, indent=2) + "\n")
        print(f"raw numbers written to {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
