"""Accuracy and time of every method on the same noisy scenes, ours and cv2's five.

Run ``python benchmarks/bench_accuracy.py [--sizes 10 100] [--trials 20] [--json out.json]``.

For each size n (poses; all pairs i < j are used) the script draws ``--trials`` seeded
OpenCV-style noisy scenes (``axxb_cv.synthetic.opencv_scene``: camera noise 0.002 rad on the
rotation vector and 0.005 on the translation, in the scene's unit, metres), calibrates each
with every available axxb_cv method through ``calibrate_hand_eye`` and with cv2's five methods
through ``cv2.calibrateHandEye``, side by side in one process, and prints per method the median
and RMS of the rotation error (geodesic angle to the truth, degrees) and of the translation
error (norm, metres), the median time per calibration, and how many trials raised.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np


import cv2

import axxb_cv
from axxb_cv import geometry as geo
from axxb_cv.solvers import available_methods
from axxb_cv.synthetic import opencv_scene

CV2_METHODS = {
    "cv2 tsai": cv2.CALIB_HAND_EYE_TSAI,
    "cv2 park": cv2.CALIB_HAND_EYE_PARK,
    "cv2 horaud": cv2.CALIB_HAND_EYE_HORAUD,
    "cv2 andreff": cv2.CALIB_HAND_EYE_ANDREFF,
    "cv2 daniilidis": cv2.CALIB_HAND_EYE_DANIILIDIS,
}


def _ours(scene, method):
    pairs = "consecutive" if method == "batch" else "all"
    t0 = time.perf_counter()
    result = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam, method=method,
                                        setup=scene.setup, pairs=pairs)
    return result.X, time.perf_counter() - t0


def _cv2(scene, code):
    args = [list(a) for a in scene.cv2_args()]
    t0 = time.perf_counter()
    R, t = cv2.calibrateHandEye(*args, method=code)
    return geo.make_transform(R, t.ravel()), time.perf_counter() - t0


def run(sizes, trials, setup):
    rows = []
    for n in sizes:
        scenes = [opencv_scene(n, setup=setup, noise=True, random_state=s)
                  for s in range(trials)]
        methods = [(m, "ours") for m in available_methods()] + [(m, "cv2") for m in CV2_METHODS]
        for name, kind in methods:
            rot, trans, times, failures = [], [], [], []
            for scene in scenes:
                try:
                    X, dt = _ours(scene, name) if kind == "ours" else _cv2(scene, CV2_METHODS[name])
                except axxb_cv.HandEyeError as exc:
                    failures.append(str(exc)[:120])
                    continue
                if not np.all(np.isfinite(X)):
                    failures.append("non-finite X")
                    continue
                rot.append(geo.rotation_distance_deg(X[:3, :3], scene.X_true[:3, :3]))
                trans.append(float(np.linalg.norm(X[:3, 3] - scene.X_true[:3, 3])))
                times.append(dt)
            rot, trans = np.array(rot), np.array(trans)
            rows.append({
                "n": n, "method": name,
                "median_rot_deg": float(np.median(rot)) if len(rot) else None,
                "rms_rot_deg": float(np.sqrt(np.mean(rot ** 2))) if len(rot) else None,
                "median_trans": float(np.median(trans)) if len(trans) else None,
                "rms_trans": float(np.sqrt(np.mean(trans ** 2))) if len(trans) else None,
                "median_ms": 1e3 * float(np.median(times)) if times else None,
                "failures": len(failures), "first_failure": failures[0] if failures else "",
            })
            print(f"[n={n}] {name} done", file=sys.stderr)
    return rows


def _fmt(v, spec):
    return "-" if v is None else format(v, spec)


def print_table(rows, setup, trials):
    print(f"# Accuracy on OpenCV-style noisy scenes ({setup}, {trials} trials per size; "
          "camera noise 0.002 rad / 0.005 m)\n")
    for n in sorted({r["n"] for r in rows}):
        print(f"### n = {n} poses ({n * (n - 1) // 2} motions)\n")
        print("| method | median rot [deg] | RMS rot [deg] | median t [m] | RMS t [m] | median time [ms] | raised |")
        print("|---|--:|--:|--:|--:|--:|--:|")
        for r in (r for r in rows if r["n"] == n):
            print(f"| {r['method']} | {_fmt(r['median_rot_deg'], '.4f')} | {_fmt(r['rms_rot_deg'], '.4f')} | "
                  f"{_fmt(r['median_trans'], '.5f')} | {_fmt(r['rms_trans'], '.5f')} | "
                  f"{_fmt(r['median_ms'], '.2f')} | {r['failures']} |")
        print()
        for r in (r for r in rows if r["n"] == n and r.get("failures")):
            print(f"- {r['method']}: {r['failures']} raised, e.g. {r['first_failure']}")
        print()


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[10, 100])
    parser.add_argument("--trials", type=int, default=20)
    parser.add_argument("--setup", choices=["eye_in_hand", "eye_to_hand"], default="eye_in_hand")
    parser.add_argument("--json", help="write the raw rows to this file")
    args = parser.parse_args(argv)
    rows = run(args.sizes, args.trials, args.setup)
    print_table(rows, args.setup, args.trials)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
