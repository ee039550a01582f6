"""A script that calibrates once: import + first call, in fresh processes, beside cv2.

Each run is a new Python process that loads the same 10 poses (``opencv_scene(10, noise=True,
random_state=SEED)``, saved once to a temporary ``.npz``), then times, with
``time.perf_counter``, the import of the library and its first calibration:

- ``cv2``: ``import cv2`` + ``cv2.calibrateHandEye`` (Tsai, OpenCV's default);
- ``axxb_cv drop-in``: ``import axxb_cv`` + ``axxb_cv.calibrateHandEye`` (Tsai);
- ``axxb_cv default``: ``import axxb_cv`` + ``axxb_cv.calibrate_hand_eye(G, C)`` (maximum
  likelihood, with its covariance and diagnostics).

numpy is imported, and the data loaded, before the clock starts (both libraries need numpy;
its import is the same for both).  The whole process's wall time (interpreter start and
numpy included) is printed too.  The three kinds of run alternate, ``--runs`` of each; the
table gives the median and the minimum.

Run from the repository root: ``python benchmarks/bench_first_call.py [--runs 15]``.  With an
editable install the import also pays the editable finder (about 10 ms); a plain
``pip install .`` does not.
"""
from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from axxb_cv.synthetic import opencv_scene

_LOAD = ("import time, numpy as np\n"
         "d = np.load({path!r}); G, C = d['G'], d['C']\n"
         "args = ([g[:3, :3] for g in G], [g[:3, 3:] for g in G],\n"
         "        [c[:3, :3] for c in C], [c[:3, 3:] for c in C])\n"
         "t0 = time.perf_counter()\n")
_CALLS = {
    "cv2": "import cv2\ncv2.calibrateHandEye(*args)\n",
    "axxb_cv drop-in": "import axxb_cv\naxxb_cv.calibrateHandEye(*args)\n",
    "axxb_cv default": "import axxb_cv\naxxb_cv.calibrate_hand_eye(G, C)\n",
}
_REPORT = "print((time.perf_counter() - t0) * 1e3)\n"


def run_once(code: str) -> tuple[float, float]:
    """``(import + first call [ms], whole process wall [ms])`` of one child process."""
    start = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    wall = (time.perf_counter() - start) * 1e3
    return float(out.stdout.strip().splitlines()[-1]), wall


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=15, help="processes per kind (default 15)")
    parser.add_argument("--seed", type=int, default=20, help="the scene's random_state")
    args = parser.parse_args(argv)
    if args.runs < 1:
        parser.error("--runs must be >= 1")
    scene = opencv_scene(10, noise=True, random_state=args.seed)
    with tempfile.TemporaryDirectory() as tmp:
        path = str(Path(tmp) / "poses.npz")
        np.savez(path, G=scene.T_gripper2base, C=scene.T_target2cam)
        codes = {k: _LOAD.format(path=path) + v + _REPORT for k, v in _CALLS.items()}
        for code in codes.values():
            run_once(code)  # warm the file cache and any bytecode caches first
        times = {k: [] for k in codes}
        for _ in range(args.runs):
            for kind, code in codes.items():
                times[kind].append(run_once(code))
    print(f"# import + first calibration in a fresh process, 10 poses, {args.runs} runs each")
    print()
    print(f"python {sys.version.split()[0]}, numpy {np.__version__}")
    print()
    print("| run | import + first call, median (min) [ms] | x cv2 (median) "
          "| whole process, median [ms] |")
    print("|---|---:|---:|---:|")
    base = statistics.median(t for t, _ in times["cv2"])
    for kind, values in times.items():
        first = [t for t, _ in values]
        wall = [w for _, w in values]
        med = statistics.median(first)
        print(f"| {kind} | {med:.1f} ({min(first):.1f}) | {med / base:.2f} "
              f"| {statistics.median(wall):.0f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
