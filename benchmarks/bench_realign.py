"""One hour of asynchronous streams through ``axxb-realign``: the whole pipeline and each step.

The target: 360,000 hand samples at 100 Hz and 108,000 eye samples at 30 Hz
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

- **full CLI**: ``axxb_cv.association._cli.main([HAND, EYE, --json ..., -o ..., --no-progress])`` in
  this process, stdout discarded: reading both files, the time offset, pairing, Park on the
  1,000 pairs (499,500 motions), the residuals, the cross-check against the batch method,
  and writing the JSON and the two aligned CSV files atomically.  And the same with
  ``--plot`` (matplotlib's import included in the first run only).
- **as a command**: ``python -m axxb_cv.association._cli`` in a subprocess, i.e. the above plus the
  interpreter's start and the imports (numpy, scipy, OpenCV, ...: about 0.7 s here).
- **each step** of it through the library calls the CLI makes: ``read_poses`` (hand,
  eye), ``estimate_time_offset``, ``realign(delta=...)`` (pairing and calibration),
  the residuals (computed lazily by ``HandEyeResult``) and ``crosscheck``.

Also printed: the errors against the simulation's truth (delta, X).

**Drifting clocks** (the drift table, also alone with ``--drift-only``): one hour of the
same streams with the eye clock drifting by ``--drift-ppm`` (default 0, 20, 50 and 100 ppm),
through ``estimate_time_offset`` with a single offset and with ``model="offset+drift"``:
the residual time error ``max_t |delta_est(t) - delta_true(t)|`` over the eye samples for
each, the estimated rate with its standard error, and the time of the drift fit (beyond the
single-offset estimate it starts from).  And ``crosscheck``'s drift test on the
single-offset pairs: the rate it reports and whether it warns.

**std_error against the errors** (``--calibration N``, off by default): ``N`` one-minute
sessions per cell of three rate pairs (100/30, 1000/60, 200/15 Hz) and four noise levels
(0.05 to 1 deg per axis, 0.25 to 5 mm), seeds from ``--calibration-seed``; per cell the
ratio ``1 / RMS(error / std_error)`` (predicted over empirical: 1 for a calibrated standard
error, below 1 for an optimistic one).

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
import warnings

import numpy as np


from axxb_cv import geometry as geo
from axxb_cv.association import (PoseStream, crosscheck, estimate_time_offset, read_poses,
                         realign, write_poses)
from axxb_cv.association._cli import main as cli_main
from axxb_cv.association._clock import fit_clock_drift
from axxb_cv.synthetic import simulate_streams

TARGET_S = 10.0
#: The required bound on the drift model's residual time error over an hour at 100 ppm.
DRIFT_TARGET_S = 2e-3


def one_hour(n_hand, n_eye, delta, seed, clock_drift=0.0):
    """Streams of exactly ``n_hand`` and ``n_eye`` samples (see the module notes) and the truth."""
    # 5 % drops keep ~95 % of the samples: simulate 10 % longer than needed, then cut.
    duration = 1.1 * max(n_hand / 100.0, n_eye / 30.0)
    hand, eye, truth = simulate_streams(duration, hand_rate=100.0, eye_rate=30.0, delta=delta,
                                        hand_time_origin=1.7e9, clock_drift=clock_drift, random_state=seed)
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


def drift_table(args) -> bool:
    """The drift table (module notes); True when the drift model meets its target at 100 ppm and below."""
    print(f"drifting clocks: one hour ({args.hand_samples:,} hand, {args.eye_samples:,} eye samples), "
          f"seed {args.seed}, delta {args.delta:+.3f} s at the start")
    print(f"{'rate':>8} {'single: max err':>16} {'drift: max err':>15} {'rate estimate':>22} {'fit [s]':>8} "
          f"{'crosscheck':>22}")
    print("-" * 98)
    ok = True
    for ppm in args.drift_ppm:
        hand, eye, truth = one_hour(args.hand_samples, args.eye_samples, args.delta, args.seed, ppm * 1e-6)
        single = estimate_time_offset(hand, eye)
        t1 = time.perf_counter()
        drift = fit_clock_drift(hand, eye, single)
        fit_s = time.perf_counter() - t1
        true = truth.delta_at(eye.t)
        err_single = float(np.max(np.abs(single.delta - true)))
        err_drift = float(np.max(np.abs(drift.delta_at(eye.t) - true)))
        with warnings.catch_warnings():
            # The single offset's pairs of a drifting recording do not fit X; the calibration
            # says so, which is the point of the row, not news.
            warnings.simplefilter("ignore")
            check = crosscheck(realign(hand, eye, delta=single.delta)).drift
        said = "-" if check is None else (f"{check.rate_ppm:+.1f} ppm, " + ("warns" if check.significant else "quiet"))
        c = drift.clock
        print(f"{ppm:>4g} ppm {1e3 * err_single:>13.3f} ms {1e3 * err_drift:>12.3f} ms "
              f"{c.rate_ppm:>+10.3f} +- {c.rate_std_ppm:.3f} ppm {fit_s:>8.2f} {said:>22}")
        ok &= abs(ppm) > 100 or err_drift <= DRIFT_TARGET_S
    print(f"target: drift model within {1e3 * DRIFT_TARGET_S:g} ms everywhere up to 100 ppm: "
          f"{'ok' if ok else 'MISSED'}")
    return ok


def calibration_table(n, seed0):
    """``1 / RMS(error / std_error)`` per rate pair and noise level (module notes)."""
    rates = [(100.0, 30.0), (1000.0, 60.0), (200.0, 15.0)]
    noise = [0.05, 0.1, 0.3, 1.0]
    print(f"std_error against the errors: {n} one-minute sessions per cell, seeds from {seed0}; "
          "1 / RMS(error / std_error), 1 when calibrated")
    print(f"{'hand/eye Hz':>12} " + " ".join(f"{f'{x:g} deg':>9}" for x in noise))
    z_all = []
    for r, (hand_rate, eye_rate) in enumerate(rates):
        row = []
        for k, deg in enumerate(noise):
            z = []
            for i in range(n):
                seed = seed0 + 10_000 * r + 1_000 * k + i
                delta = float(np.random.default_rng(seed).uniform(-5, 5))
                hand, eye, truth = simulate_streams(60.0, hand_rate=hand_rate, eye_rate=eye_rate, delta=delta,
                                                    rotation_noise_deg=deg, translation_noise=5e-3 * deg,
                                                    random_state=seed)
                est = estimate_time_offset(hand, eye)
                z.append((est.delta - truth.delta) / est.std_error)
            z_all += z
            row.append(1.0 / np.sqrt(np.mean(np.square(z))))
        print(f"{f'{hand_rate:g}/{eye_rate:g}':>12} " + " ".join(f"{x:>9.2f}" for x in row))
    print(f"{'all':>12} {1.0 / np.sqrt(np.mean(np.square(z_all))):>9.2f} ({len(z_all)} sessions)")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hand-samples", type=int, default=360_000)
    parser.add_argument("--eye-samples", type=int, default=108_000)
    parser.add_argument("--delta", type=float, default=3.21, help="true clock offset, seconds")
    parser.add_argument("--seed", type=int, default=2024)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--drift-ppm", type=float, nargs="+", default=[0.0, 20.0, 50.0, 100.0],
                        help="clock drifts of the drift table, ppm")
    parser.add_argument("--no-drift", action="store_true", help="skip the drift table")
    parser.add_argument("--drift-only", action="store_true", help="only the drift table")
    parser.add_argument("--calibration", type=int, default=0, metavar="N",
                        help="also the std_error table, N sessions per cell (0: none)")
    parser.add_argument("--calibration-seed", type=int, default=900_000)
    args = parser.parse_args(argv)

    if args.drift_only:
        ok = drift_table(args)
        if args.calibration:
            print()
            calibration_table(args.calibration, args.calibration_seed)
        return 0 if ok else 1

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
        command = [sys.executable, "-m", "axxb_cv.association._cli"] + base
        best_s, med_s, _ = timed(lambda: subprocess.run(command, check=True, stdout=subprocess.DEVNULL),
                                 args.repeat)
        rows.append(("python -m axxb_cv.association._cli (subprocess)", best_s, med_s))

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
    ok = max(m for _, _, m in rows) <= TARGET_S
    if not args.no_drift:
        print()
        ok &= drift_table(args)
    if args.calibration:
        print()
        calibration_table(args.calibration, args.calibration_seed)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
