"""One hour of asynchronous streams through ``axxb-realign``: the whole pipeline and each step.

The target (issue 8): 360,000 hand samples at 100 Hz and 108,000 eye samples at 30 Hz
realigned and calibrated in at most 10 s.

Data: :func:`axxb_cv.synthetic.simulate_streams` with its default impairments (0.5 ms
timestamp jitter, 5 % of the samples of each stream dropped, a 2 s gap in the eye stream,
0.1 deg / 0.5 mm pose noise on both streams), an eye clock ``--delta`` seconds behind
(default 3.21 s), epoch timestamps, seeded; simulated over slightly more than an hour
and cut to exactly ``--hand-samples`` and ``--eye-samples`` so the counts are those of the
target (5 % drops leave 95 samples a second at 100 Hz).  Both streams are written with
:func:`axxb_cv.association.write_poses` (CSV, ``%.17g``: the largest files the project writes,
58 MB for the hand) to a temporary folder; writing them is set-up, not timed.

Timed (wall clock, ``time.perf_counter``, best and median of ``--repeat`` runs):

- **full CLI**: ``axxb_cv.association.cli.main([HAND, EYE, --json ..., -o ..., --no-progress])`` in
  this process, stdout discarded: reading both files, the time offset, pairing, Park on the
  1,000 pairs (499,500 motions), the residuals, the cross-check against the batch method,
  and writing the JSON and the two aligned CSV files atomically.  And the same with
  ``--plot`` (matplotlib's import included in the first run only).
- **as a command**: ``python -m axxb_cv.association.cli`` in a subprocess, i.e. the above plus the
  interpreter's start and the imports (numpy, scipy, OpenCV, ...: about 0.7 s here).
- **each step** of it through the library calls the CLI makes: ``read_poses`` (hand,
  eye), ``estimate_time_offset``, ``realign(delta=...)`` (pairing and calibration),
  the residuals (computed lazily by ``HandEyeResult``) and ``crosscheck``.

Also printed: the errors against the simulation's truth (delta, X).

Run from the repository root: ``python benchmarks/bench_realign.py`` (``--help`` for options).
"""
from __future__ import annotations

import argparse
import contextlib
import io
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np


from axxb_cv import geometry as geo
from axxb_cv.association import (PoseStream, crosscheck, estimate_time_offset, read_poses,
                         realign, write_poses)
from axxb_cv.association.cli import main as cli_main
from axxb_cv.synthetic import simulate_streams

TARGET_S = 10.0


def one_hour(n_hand, n_eye, delta, seed):
    """Streams of exactly ``n_hand`` and ``n_eye`` samples (see the module notes) and the truth."""
    # 5 % drops keep ~95 % of the samples: simulate 10 % longer than needed, then cut.
    duration = 1.1 * max(n_hand / 100.0, n_eye / 30.0)
    hand, eye, truth = simulate_streams(duration, hand_rate=100.0, eye_rate=30.0, delta=delta,
                                        hand_time_origin=1.7e9, random_state=seed)
    if len(hand) < n_hand or len(eye) < n_eye:
        raise RuntimeError(f"simulated {len(hand)} hand / {len(eye)} eye samples; need {n_hand} / {n_eye}")
    hand = PoseStream(hand.t[:n_hand], hand.T[:n_hand], name="hand")
    eye = PoseStream(eye.t[:n_eye], eye.T[:n_eye], name="eye")
    return hand, eye, truth


def timed(fn, repeat):
    """``(best, median, last result)`` of ``repeat`` wall-clock runs of ``fn()``."""
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), statistics.median(times), out


def run_cli(argv):
    sink = io.StringIO()
    with contextlib.redirect_stdout(sink):
        code = cli_main(argv)
    if code != 0:
        raise RuntimeError(f"axxb-realign exited {code}:\n{sink.getvalue()}")
    return sink.getvalue()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hand-samples", type=int, default=360_000)
    parser.add_argument("--eye-samples", type=int, default=108_000)
    parser.add_argument("--delta", type=float, default=3.21, help="true clock offset, seconds")
    parser.add_argument("--seed", type=int, default=2024)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args(argv)

    t0 = time.perf_counter()
    hand, eye, truth = one_hour(args.hand_samples, args.eye_samples, args.delta, args.seed)
    with tempfile.TemporaryDirectory(prefix="bench_realign_") as tmp:
        hand_path, eye_path = os.path.join(tmp, "hand.csv"), os.path.join(tmp, "eye.csv")
        write_poses(hand_path, hand)
        write_poses(eye_path, eye)
        setup_s = time.perf_counter() - t0
        sizes = os.path.getsize(hand_path) / 1e6, os.path.getsize(eye_path) / 1e6
        print(f"streams: hand {len(hand):,} samples over {hand.duration:.0f} s ({sizes[0]:.0f} MB), "
              f"eye {len(eye):,} samples over {eye.duration:.0f} s ({sizes[1]:.0f} MB), "
              f"true delta {truth.delta:+.3f} s; set-up {setup_s:.1f} s (not timed)")

        out = os.path.join(tmp, "out")
        os.mkdir(out)
        base = [hand_path, eye_path, "--no-progress", "--json", os.path.join(out, "r.json"),
                "-o", os.path.join(out, "aligned.csv")]
        rows = []
        best, med, text = timed(lambda: run_cli(base), args.repeat)
        rows.append(("full CLI (--json, -o)", best, med))
        best_p, med_p, _ = timed(lambda: run_cli(base + ["--plot", os.path.join(out, "f.png")]), args.repeat)
        rows.append(("full CLI (--json, -o, --plot)", best_p, med_p))
        command = [sys.executable, "-m", "axxb_cv.association.cli"] + base
        best_s, med_s, _ = timed(lambda: subprocess.run(command, check=True, stdout=subprocess.DEVNULL),
                                 args.repeat)
        rows.append(("python -m axxb_cv.association.cli (subprocess)", best_s, med_s))

        steps = {}
        b, m, h = timed(lambda: read_poses(hand_path), args.repeat)
        steps["read_poses(hand)"] = (b, m)
        b, m, e = timed(lambda: read_poses(eye_path), args.repeat)
        steps["read_poses(eye)"] = (b, m)
        b, m, to = timed(lambda: estimate_time_offset(h, e), args.repeat)
        steps["estimate_time_offset"] = (b, m)
        b, m, r = timed(lambda: realign(h, e, delta=to.delta), args.repeat)
        steps["realign(delta=...): pairs + Park"] = (b, m)

        def residuals():
            rr = realign(h, e, delta=to.delta)
            t1 = time.perf_counter()
            rr.result.rms_rotation_deg  # noqa: B018 - lazily computed
            return time.perf_counter() - t1

        res_times = [residuals() for _ in range(args.repeat)]
        steps["residuals (499,500 motions)"] = (min(res_times), statistics.median(res_times))
        b, m, c = timed(lambda: crosscheck(r), args.repeat)
        steps["crosscheck"] = (b, m)

    print()
    print(f"{'step':<40} {'best [s]':>9} {'median [s]':>11}")
    print("-" * 62)
    for name, (b, m) in steps.items():
        print(f"{name:<40} {b:>9.3f} {m:>11.3f}")
    total_b = sum(b for b, _ in steps.values())
    print(f"{'sum of the steps':<40} {total_b:>9.3f}")
    print("-" * 62)
    for name, b, m in rows:
        flag = "ok" if m <= TARGET_S else "OVER"
        print(f"{name:<40} {b:>9.3f} {m:>11.3f}   target {TARGET_S:g} s: {flag}")
    print()
    rot = float(geo.rotation_distance_deg(r.X[:3, :3], truth.X[:3, :3]))
    trans = float(np.linalg.norm(r.X[:3, 3] - truth.X[:3, 3]))
    print(f"accuracy: delta {to.delta:+.6f} s (error {1e3 * (to.delta - truth.delta):+.3f} ms, "
          f"std_error {1e3 * to.std_error:.3f} ms); X error {rot:.4f} deg, {1e3 * trans:.3f} mm; "
          f"cross-check agree={c.agree} ({c.rotation_deviation_deg:.3f} deg, "
          f"{1e3 * c.translation_deviation:.3f} mm apart)")
    print(f"repeats: {args.repeat}; python {sys.version.split()[0]}, numpy {np.__version__}, "
          f"{os.cpu_count()} CPUs")
    return 0 if max(m for _, _, m in rows) <= TARGET_S else 1


if __name__ == "__main__":
    sys.exit(main())
