"""A fleet of recordings through :func:`axxb_cv.association.fleet.run_batch`: throughput by worker count.

Data: ``--n`` recordings (default 200) of ``--minutes`` minutes each (default 10), each one
session of :func:`axxb_cv.synthetic.simulate_streams` with its default impairments (100 Hz
hand, 30 Hz eye, 0.5 ms timestamp jitter, 5 % drops, a 2 s eye gap, 0.1 deg / 0.5 mm pose
noise), epoch timestamps, an eye clock offset drawn in [-3, 3] s, seeded per recording;
written with :func:`axxb_cv.association.write_poses` into one folder per recording, with a
CSV manifest.  Writing them is set-up, not timed (the default size takes gigabytes of disk;
``--data DIR`` keeps them for another run, which then skips the set-up).

Timed (wall clock, ``time.perf_counter``): the whole :func:`run_batch` for each worker
count of ``--workers`` (default ``1,2``; ``0`` is this process, one recording after the
other), each into a fresh output folder: starting the workers, reading, realigning,
calibrating, cross-checking and writing every recording's JSON and the summary.  Printed
per worker count: the wall time, the throughput in recordings per minute, the speed-up over
the first row, the median time of one recording in its worker, the failures, and the
largest error of the time offset against the simulation's truth; then, for the last worker
count, the median time of each step of a recording (``RecordingResult.timings``).

Run from the repository root: ``python benchmarks/bench_fleet.py`` (``--help`` for options;
``--n 40 --minutes 5`` for a quick run).
"""
from __future__ import annotations

import argparse
import csv
import os
import shutil
import statistics
import tempfile
import time

import numpy as np

from axxb_cv.association import write_poses
from axxb_cv.association.fleet import run_batch
from axxb_cv.synthetic import simulate_streams


def make_fleet(folder, n, minutes, seed):
    """Write ``n`` recordings and ``manifest.csv`` into ``folder``; returns ``(manifest, truth deltas)``."""
    rng = np.random.default_rng(seed)
    deltas = {}
    rows = []
    for k in range(n):
        name = f"rec{k:04d}"
        delta = float(rng.uniform(-3.0, 3.0))
        hand, eye, truth = simulate_streams(60.0 * minutes, delta=delta, hand_time_origin=1.7e9,
                                            random_state=seed + 1 + k)
        sub = os.path.join(folder, name)
        os.makedirs(sub, exist_ok=True)
        write_poses(os.path.join(sub, "hand.csv"), hand)
        write_poses(os.path.join(sub, "eye.csv"), eye)
        deltas[name] = truth.delta
        rows.append((name, f"{name}/hand.csv", f"{name}/eye.csv"))
    manifest = os.path.join(folder, "manifest.csv")
    with open(manifest, "w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(("name", "hand", "eye"))
        w.writerows(rows)
    with open(os.path.join(folder, "truth.csv"), "w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(("name", "delta_s"))
        w.writerows((name, repr(d)) for name, d in deltas.items())
    return manifest, deltas


def load_fleet(folder):
    """``(manifest, truth deltas)`` of a folder written by :func:`make_fleet`."""
    with open(os.path.join(folder, "truth.csv"), newline="") as fh:
        deltas = {row["name"]: float(row["delta_s"]) for row in csv.DictReader(fh)}
    return os.path.join(folder, "manifest.csv"), deltas


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=200, help="recordings (default: 200)")
    p.add_argument("--minutes", type=float, default=10.0, help="minutes per recording (default: 10)")
    p.add_argument("--workers", default="1,2", help="comma-separated worker counts (default: 1,2; 0: this process)")
    p.add_argument("--seed", type=int, default=20260)
    p.add_argument("--data", default=None,
                   help="keep the recordings in this folder (reused when it holds a fleet of the same size)")
    args = p.parse_args(argv)
    counts = [int(w) for w in args.workers.split(",")]

    folder = args.data or tempfile.mkdtemp(prefix="bench_fleet_")
    os.makedirs(folder, exist_ok=True)
    try:
        t0 = time.perf_counter()
        reuse = os.path.exists(os.path.join(folder, "truth.csv"))
        manifest, deltas = load_fleet(folder) if reuse else make_fleet(folder, args.n, args.minutes, args.seed)
        if len(deltas) != args.n:
            raise SystemExit(f"{folder} holds {len(deltas)} recordings, not --n {args.n}; use another --data")
        size = sum(os.path.getsize(os.path.join(folder, name, f)) for name in deltas for f in ("hand.csv", "eye.csv"))
        print(f"{args.n} recordings of {args.minutes:g} min (100 Hz hand, 30 Hz eye), {size / 1e6:,.0f} MB of CSV, "
              f"{'reused' if reuse else 'written'} in {time.perf_counter() - t0:.1f} s; {os.cpu_count()} CPUs")
        print()
        head = (f"{'workers':>7}  {'where':<40}  {'wall [s]':>8}  {'rec/min':>8}  {'speed-up':>8}  "
                f"{'median 1 rec [s]':>16}  {'failed':>6}  {'max |delta err| [ms]':>20}")
        print(head)
        print("-" * len(head))
        first = report = None
        for w in counts:
            out = tempfile.mkdtemp(prefix=f"out_w{w}_", dir=folder)
            t = time.perf_counter()
            report = run_batch(manifest, output_dir=out, workers=w, progress=False)
            wall = time.perf_counter() - t
            rate = 60.0 * args.n / wall
            first = first or rate
            med = statistics.median(r.seconds for r in report.results)
            errs = [abs(r.delta_s - deltas[r.name]) for r in report.ok]
            worst = f"{1e3 * max(errs):.3f}" if errs else "-"
            print(f"{w:>7}  {report.where:<40}  {wall:8.1f}  {rate:8.1f}  {rate / first:8.2f}  {med:16.2f}  "
                  f"{len(report.failed):>6}  {worst:>20}", flush=True)
            shutil.rmtree(out)
        steps = {}
        for r in report.results:
            for step, seconds in r.timings.items():
                steps.setdefault(step, []).append(seconds)
        print()
        print("median seconds per step of a recording (last row): "
              + ", ".join(f"{step} {statistics.median(v):.3f}" for step, v in steps.items()))
    finally:
        if args.data is None:
            shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    main()
