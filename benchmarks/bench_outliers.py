"""Outlier fraction against the error of X: RANSAC + each final method, and cv2's five methods.

Run ``python benchmarks/bench_outliers.py [--fractions 0 0.1 0.2 0.3 0.4] [--trials 10]
[--poses 20] [--methods park daniilidis ...] [--json out.json]``.

For each fraction of corrupted poses the script draws ``--trials`` seeded noisy eye-in-hand
scenes (``axxb_cv.synthetic.random_scene``, camera noise 1 mrad and 1 mm per component, lengths
in metres) and corrupts that fraction of the camera poses with
``axxb_cv.synthetic.corrupt_poses`` (half swapped pairs of target2cam poses, half target flips by
20-180 deg about a random axis).  Every method sees the same corrupted recording, all pairs
``i < j`` of its poses:

- ``ransac+<method>``: ``DualQuaternionRANSAC(final_method=<method>).fit_poses`` (the consensus
  refitted with that method; ``maximum_likelihood`` refits on the poses kept);
- ``cv2 <method>``: ``cv2.calibrateHandEye`` on the corrupted poses, side by side in the same
  process;
- ``clean park``: our Park on the *uncorrupted* recording, the reference to compare with.

Printed: the median over the scenes of the rotation error (geodesic angle to the true X,
degrees) and of the translation error (millimetres), with the worst scene in parentheses; then,
for ``ransac+park``, the motion-inlier precision and recall against the truth (a motion is a
true inlier when neither of its poses is corrupted), whether exactly the corrupted poses were
flagged, the trials and the time per fit.  ``fail k`` in a cell counts the scenes where the
method raised (cv2's Andreff, for one, can fail with "determinant(R) is null" on corrupted data);
the median and worst are over the others.  NaN answers of cv2 count as infinite errors.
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
from axxb_cv.registry import Kind, available_methods, get_method
from axxb_cv.synthetic import random_scene
from axxb_cv.selection import DualQuaternionRANSAC
from axxb_cv.synthetic import corrupt_poses

CV2_METHODS = {
    "cv2 tsai": cv2.CALIB_HAND_EYE_TSAI,
    "cv2 park": cv2.CALIB_HAND_EYE_PARK,
    "cv2 horaud": cv2.CALIB_HAND_EYE_HORAUD,
    "cv2 andreff": cv2.CALIB_HAND_EYE_ANDREFF,
    "cv2 daniilidis": cv2.CALIB_HAND_EYE_DANIILIDIS,
}


def _final_methods():
    # Every method RANSAC can refit with: the motion methods and, through fit_poses, ML.
    return [m for m in available_methods() if get_method(m).kind is not Kind.SETS]


def _errors(X, X_true):
    if not np.all(np.isfinite(X)):
        return np.inf, np.inf
    return (float(geo.rotation_distance_deg(X[:3, :3], X_true[:3, :3])),
            1e3 * float(np.linalg.norm(X[:3, 3] - X_true[:3, 3])))


def _cv2(G, C, code):
    R, t = cv2.calibrateHandEye(list(G[:, :3, :3]), list(G[:, :3, 3]), list(C[:, :3, :3]),
                                list(C[:, :3, 3]), method=code)
    return geo.make_transform(R, t.ravel())


def run(fractions, trials, n_poses, methods):
    rows = {}
    quality = {}
    for fraction in fractions:
        errs = {}
        stats = []
        for seed in range(trials):
            scene = random_scene(n_poses, rotation_noise=1e-3, translation_noise=1e-3, random_state=seed)
            G = scene.T_gripper2base
            C, bad = corrupt_poses(scene.T_target2cam, fraction, random_state=seed)
            errs.setdefault("clean park", []).append(
                _errors(axxb_cv.calibrate_hand_eye(G, scene.T_target2cam, method="park").X, scene.X_true))
            for method in methods:
                key = f"ransac+{method}"
                t0 = time.perf_counter()
                try:
                    est = DualQuaternionRANSAC(final_method=method, random_state=seed).fit_poses(G, C)
                except axxb_cv.HandEyeError as exc:
                    errs.setdefault(key, []).append(None)
                    print(f"  {key} fraction {fraction} seed {seed}: {type(exc).__name__}: {exc}",
                          file=sys.stderr)
                    continue
                elapsed = time.perf_counter() - t0
                errs.setdefault(key, []).append(_errors(est.X_, scene.X_true))
                if method == "park":
                    i, j = est.pairs_.T
                    truth = ~(bad[i] | bad[j])
                    tp = int(np.sum(est.inlier_mask_ & truth))
                    stats.append({
                        "precision": tp / max(int(est.inlier_mask_.sum()), 1),
                        "recall": tp / max(int(truth.sum()), 1),
                        "poses_exact": bool(np.array_equal(est.pose_inlier_mask_, ~bad)),
                        "n_trials": int(est.n_trials_), "seconds": elapsed,
                    })
            for name, code in CV2_METHODS.items():
                try:
                    errs.setdefault(name, []).append(_errors(_cv2(G, C, code), scene.X_true))
                except cv2.error as exc:  # e.g. Andreff's "determinant(R) is null" on bad data
                    errs.setdefault(name, []).append(None)
                    print(f"  {name} fraction {fraction} seed {seed}: {exc}".strip(), file=sys.stderr)
            print(f"fraction {fraction:.2f}: scene {seed + 1}/{trials}", file=sys.stderr)
        rows[fraction] = errs
        quality[fraction] = stats
    return rows, quality


def _cell(values, column):
    good = [v[column] for v in values if v is not None]
    failed = len(values) - len(good)
    if not good:
        return f"fail {failed}"
    med, worst = float(np.median(good)), float(np.max(good))
    text = f"{med:.3g} ({worst:.3g})"
    return text + (f" fail {failed}" if failed else "")


def print_tables(rows, quality, fractions):
    names = list(next(iter(rows.values())))
    width = max(len(n) for n in names) + 2
    head = "".join(f"{f'{100 * f:.0f}% corrupted':>22}" for f in fractions)
    for column, title in ((0, "rotation error [deg]"), (1, "translation error [mm]")):
        print(f"\n{title}: median over scenes (worst scene)")
        print(f"{'method':<{width}}{head}")
        for name in names:
            print(f"{name:<{width}}" + "".join(f"{_cell(rows[f][name], column):>22}" for f in fractions))
    print("\nransac+park: consensus quality (min over scenes; trials and time: median)")
    print(f"{'':<{width}}{head}")
    lines = {
        "motion precision": lambda s: f"{min(x['precision'] for x in s):.3f}",
        "motion recall": lambda s: f"{min(x['recall'] for x in s):.3f}",
        "poses flagged exactly": lambda s: f"{sum(x['poses_exact'] for x in s)}/{len(s)}",
        "trials": lambda s: f"{np.median([x['n_trials'] for x in s]):.0f}",
        "time per fit [ms]": lambda s: f"{1e3 * np.median([x['seconds'] for x in s]):.1f}",
    }
    for label, fmt in lines.items():
        print(f"{label:<{width}}" + "".join(f"{fmt(quality[f]) if quality[f] else '-':>22}"
                                              for f in fractions))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fractions", type=float, nargs="+", default=[0.0, 0.1, 0.2, 0.3, 0.4])
    parser.add_argument("--trials", type=int, default=10, help="seeded scenes per fraction")
    parser.add_argument("--poses", type=int, default=20, help="poses per scene (all pairs are used)")
    parser.add_argument("--methods", nargs="+", default=None,
                        help="final methods of RANSAC (default: every one available)")
    parser.add_argument("--json", type=Path, default=None, help="write the raw errors here")
    args = parser.parse_args(argv)
    methods = args.methods or _final_methods()
    if "park" not in methods:
        methods = ["park"] + methods  # the consensus-quality table is Park's
    print(f"# {args.trials} scenes x {args.poses} poses per fraction, all pairs; noise 1 mrad / 1 mm; "
          f"numpy {np.__version__}, cv2 {cv2.__version__}")
    rows, quality = run(args.fractions, args.trials, args.poses, methods)
    print_tables(rows, quality, args.fractions)
    if args.json:
        out = {"settings": vars(args) | {"json": str(args.json), "methods": methods},
               "errors": {str(f): {k: v for k, v in r.items()} for f, r in rows.items()},
               "ransac_park": {str(f): q for f, q in quality.items()}}
        args.json.write_text(json.dumps(out, indent=1, default=float))


if __name__ == "__main__":
    main()
