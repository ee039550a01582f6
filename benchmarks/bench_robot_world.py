"""Robot-world/hand-eye calibration (``A_i X = Z B_i``): accuracy and speed, ours beside cv2's.

Accuracy.  On OpenCV-style scenes (:func:`axxb_cv.synthetic.opencv_robot_world_scene`: the
pose distribution and noise of OpenCV's eye-in-hand accuracy test read as a robot-world
recording, 10 poses, lengths in OpenCV's metre-like unit), for each seed of a set, every method
estimates X (base2world) and Z (gripper2cam); the tables give the RMS over the trials of the
rotation error (geodesic angle, degrees) and of the translation error (norm, the scene's unit)
of each, for ours (Shah, Li, Dornaika-Horaud, maximum likelihood) and cv2's (Shah, Li).  Two
noise settings: ``camera`` (OpenCV's generator as it is: 0.002 rad on the world2cam rotation
vector and 0.005 on its translation per component; its robot noise is discarded) and
``camera+robot`` (also 0.001 rad / 0.001 on base2gripper, as OpenCV's eye-to-hand generator
applies it).  Each table ends with the ratio of the better of cv2's Shah and Li (and of ours)
to maximum likelihood, per quantity.  The seeds 0-99 were used for tuning; 1000-1099 are held
out, and reported separately.

Speed.  For each size ``n`` (poses), one seeded noisy scene; both libraries are called in this
one process with the same Python lists of arrays ((3, 3) matrices, (3, 1) translations, as users
call cv2), alternating, and the best of ``--repeat`` wall-clock times (``time.perf_counter``)
is reported with the ratio cv2 / ours (above 1: ours is faster).

Run ``python benchmarks/bench_robot_world.py --help`` for the options.
"""
from __future__ import annotations

import argparse
import gc
import json
import platform
import sys
import time

import cv2
import numpy as np

import axxb_cv
from axxb_cv import geometry as geo
from axxb_cv.robot_world import calibrateRobotWorldHandEye
from axxb_cv.synthetic import opencv_robot_world_scene

OURS = (("shah", axxb_cv.CALIB_ROBOT_WORLD_HAND_EYE_SHAH),
        ("li", axxb_cv.CALIB_ROBOT_WORLD_HAND_EYE_LI),
        ("dornaika_horaud", axxb_cv.CALIB_ROBOT_WORLD_HAND_EYE_DORNAIKA_HORAUD),
        ("maximum_likelihood", axxb_cv.CALIB_ROBOT_WORLD_HAND_EYE_MAXIMUM_LIKELIHOOD))
CV2 = (("shah", cv2.CALIB_ROBOT_WORLD_HAND_EYE_SHAH), ("li", cv2.CALIB_ROBOT_WORLD_HAND_EYE_LI))
SEED_SETS = {"tuning": range(0, 100), "held-out": range(1000, 1100)}
NOISE_SETTINGS = {"camera": False, "camera+robot": True}
QUANTITIES = ("X rot [deg]", "X t", "Z rot [deg]", "Z t")


def _errors(out, scene):
    """``(X rotation deg, X translation, Z rotation deg, Z translation)`` of a cv2-style answer."""
    R_X, t_X, R_Z, t_Z = out
    return (float(geo.rotation_distance_deg(R_X, scene.X_true[:3, :3])),
            float(np.linalg.norm(np.ravel(t_X) - scene.X_true[:3, 3])),
            float(geo.rotation_distance_deg(R_Z, scene.Z_true[:3, :3])),
            float(np.linalg.norm(np.ravel(t_Z) - scene.Z_true[:3, 3])))


def accuracy(seeds, robot_noise: bool, n_poses: int):
    """RMS errors ``{label: (4,)}`` over the seeds, for every method of both libraries."""
    errors = {f"ours {name}": [] for name, _ in OURS}
    errors.update({f"cv2 {name}": [] for name, _ in CV2})
    for seed in seeds:
        scene = opencv_robot_world_scene(n_poses, noise=True, robot_noise=robot_noise,
                                         random_state=seed)
        args = scene.cv2_args()
        for name, code in OURS:
            errors[f"ours {name}"].append(_errors(calibrateRobotWorldHandEye(*args, method=code), scene))
        for name, code in CV2:
            errors[f"cv2 {name}"].append(_errors(cv2.calibrateRobotWorldHandEye(*args, method=code),
                                                 scene))
    return {k: np.sqrt(np.mean(np.square(v), axis=0)) for k, v in errors.items()}


def print_accuracy(title, rms):
    print(f"\n{title}")
    print(f"{'method':<26}" + "".join(f"{q:>14}" for q in QUANTITIES))
    for label, v in rms.items():
        print(f"{label:<26}" + "".join(f"{x:>14.4g}" for x in v))
    ml = rms["ours maximum_likelihood"]
    best_cv2 = np.minimum(rms["cv2 shah"], rms["cv2 li"])
    best_ours = np.minimum(rms["ours shah"], rms["ours li"])
    print(f"{'better cv2 Shah/Li / ML':<26}" + "".join(f"{x:>14.2f}" for x in best_cv2 / ml))
    print(f"{'better ours Shah/Li / ML':<26}" + "".join(f"{x:>14.2f}" for x in best_ours / ml))
    return {"rms": {k: v.tolist() for k, v in rms.items()},
            "ratio_cv2": (best_cv2 / ml).tolist(), "ratio_ours": (best_ours / ml).tolist()}


def _best_alternating(calls, repeat):
    """Best wall-clock time (ms) of each callable, the calls alternating run by run."""
    for f in calls:
        f()                                   # first-call costs land in no timing
    times = [[] for _ in calls]
    gc.collect()
    gc.disable()
    try:
        for _ in range(repeat):
            for k, f in enumerate(calls):
                t0 = time.perf_counter()
                f()
                times[k].append(time.perf_counter() - t0)
    finally:
        gc.enable()
    return [1e3 * min(t) for t in times]


def speed(sizes, repeat):
    rows = []
    print(f"\n{'n':>6} {'method':<20} {'ours [ms]':>10} {'cv2 [ms]':>10} {'cv2/ours':>9}")
    for n in sizes:
        scene = opencv_robot_world_scene(n, noise=True, random_state=n)
        args = scene.cv2_args()
        for name, code in OURS:
            reps = repeat if name != "maximum_likelihood" else max(3, repeat // 10)
            ours = lambda code=code: calibrateRobotWorldHandEye(*args, method=code)  # noqa: E731
            cv_code = dict(CV2).get(name)
            if cv_code is None:
                t_ours, = _best_alternating([ours], reps)
                t_cv = float("nan")
            else:
                theirs = lambda c=cv_code: cv2.calibrateRobotWorldHandEye(*args, method=c)  # noqa: E731
                t_ours, t_cv = _best_alternating([ours, theirs], reps)
            ratio = t_cv / t_ours
            print(f"{n:>6} {name:<20} {t_ours:>10.3f} {t_cv:>10.3f} {ratio:>9.2f}")
            rows.append({"n": n, "method": name, "ours_ms": t_ours, "cv2_ms": t_cv})
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--poses", type=int, default=10, help="poses per accuracy trial (10)")
    parser.add_argument("--sizes", type=int, nargs="*", default=[10, 100, 1000],
                        help="recording sizes of the speed table")
    parser.add_argument("--repeat", type=int, default=50, help="timed runs per cell (best of)")
    parser.add_argument("--skip-accuracy", action="store_true")
    parser.add_argument("--skip-speed", action="store_true")
    parser.add_argument("--json", help="write the figures to this file")
    args = parser.parse_args(argv)
    print(f"axxb_cv {axxb_cv.__version__}, OpenCV {cv2.__version__}, numpy {np.__version__}, "
          f"Python {platform.python_version()} on {platform.machine()}")
    out = {"accuracy": {}, "speed": []}
    if not args.skip_accuracy:
        for noise_name, robot_noise in NOISE_SETTINGS.items():
            for set_name, seeds in SEED_SETS.items():
                title = (f"noise: {noise_name}; seeds {seeds.start}-{seeds.stop - 1} ({set_name}); "
                         f"RMS error over {len(seeds)} trials of {args.poses} poses")
                rms = accuracy(seeds, robot_noise, args.poses)
                out["accuracy"][f"{noise_name} {set_name}"] = print_accuracy(title, rms)
    if not args.skip_speed:
        out["speed"] = speed(args.sizes, args.repeat)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
