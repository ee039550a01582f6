"""Vector-quantization selection against consecutive, random and all motions of a long recording.

Run ``python benchmarks/bench_selection.py [--seeds 0 1 2] [--methods park tsai daniilidis]
[--json out.json]``.  Single-threaded BLAS (``threadpoolctl``), as the timing target is stated.

The experiment (Schmidt & Niemann, IJRR 2008; review section 4.1), once per seed:

- a continuous eye-in-hand recording of ``--n-poses`` (2,000) poses,
  ``axxb_cv.synthetic.continuous_trajectory`` (sums of sinusoids, camera noise
  ``--rotation-noise`` rad per rotation-vector component and ``--translation-noise`` m per
  translation component, default 0.002 each);
- candidates: all pairs of every ``--step``-th (4th) pose, 124,750 motions
  (``axxb_cv.selection._pipeline.candidate_motions``);
- X from, per method (``axxb_cv.solve_axxb``):

  * ``VQ selected``: the ``VectorQuantizationSelector(--n-select)`` motions, given the
    candidates' pose pairs (so no pose is used twice);
  * ``info``: the ``InformationSelector(--n-select)`` motions (the same pipeline, the
    D-optimal criterion), given the pose pairs;
  * ``consecutive``: the first ``--n-select`` motions in temporal order,
    ``(0, 4), (4, 8), ...``;
  * ``random (median)``: ``--n-select`` candidates drawn at random without replacement, the
    median error over ``--draws`` (20) draws;
  * ``all candidates``: all 124,750 (``calibrate_hand_eye`` on the subsampled poses with
    ``pairs="all"``, the same motions, through the pair-sum kernels).

Errors are the geodesic angle of R_X to the truth (degrees) and the norm of the translation
error (mm).  ``raises`` means the method raised ``DegenerateMotionError`` (Tsai drops motions
below 17.25 deg; Daniilidis' null space does not survive noise on tiny rotations).

Selection time: wall clock (``time.perf_counter``) of ``fit`` on the 124,750 candidates,
best and median of ``--repeat`` runs per seed, after one warm-up fit in the process (the
first fit in a process also imports scikit-learn, reported separately as ``cold``).  The
time to build the candidates is reported too.  All in one process on this machine; the
load average is printed, since other work on the cores slows every number.

The target: the selection more accurate than the random median on at least 5 of every 6
recordings, in rotation and in translation, and at least 2x more accurate than the
consecutive motions on every one; the summary counts both over all seeds and per block of
6 consecutive seeds.  The selector's defaults were chosen on seeds 0-11; seeds 200-211 were
not looked at for that.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

import axxb_cv
from axxb_cv import geometry as geo
from axxb_cv.errors import DegenerateMotionError
from axxb_cv.synthetic import continuous_trajectory
from axxb_cv.selection import InformationSelector
from axxb_cv.selection._vector_quantization import VectorQuantizationSelector, candidate_motions

ROWS = ("VQ selected", "info", "consecutive", "random (median)", "all candidates")


def _errors(X, X_true):
    return (float(geo.rotation_distance_deg(X[:3, :3], X_true[:3, :3])),
            1000.0 * float(np.linalg.norm(X[:3, 3] - X_true[:3, 3])))


def _solve(A, B, X_true, method):
    try:
        return _errors(axxb_cv.solve_axxb(A, B, method=method), X_true)
    except DegenerateMotionError:
        return None


def _timed_fit(A, B, pairs, n_select, seed):
    t0 = time.perf_counter()
    sel = VectorQuantizationSelector(n_select, random_state=seed).fit(A, B, pairs)
    return sel, time.perf_counter() - t0


def run_seed(seed, args, cold):
    G, C, X_true = continuous_trajectory(args.n_poses, rotation_noise=args.rotation_noise,
                                         translation_noise=args.translation_noise, random_state=seed)
    t0 = time.perf_counter()
    A, B, pairs = candidate_motions(G, C, step=args.step)
    t_build = time.perf_counter() - t0
    if cold is None:
        _, cold = _timed_fit(A, B, pairs, args.n_select, seed)     # imports scikit-learn
    fits = [_timed_fit(A, B, pairs, args.n_select, seed) for _ in range(args.repeat)]
    sel = fits[0][0]
    times = [t for _, t in fits]
    info = InformationSelector(args.n_select, random_state=seed).fit(A, B, pairs)
    Ac, Bc, _ = candidate_motions(G, C, step=args.step, pairs="consecutive")
    Ac, Bc = Ac[:args.n_select], Bc[:args.n_select]
    rng = np.random.default_rng(10_000 + seed)
    draws = [rng.choice(len(A), size=args.n_select, replace=False) for _ in range(args.draws)]
    result = {"seed": seed, "n_candidates": len(A), "n_selected": len(sel.selected_),
              "n_selected_info": len(info.selected_), "build_s": t_build,
              "fit_s": times, "cold_fit_s": cold, "errors": {}}
    Gs, Cs = G[::args.step], C[::args.step]
    for method in args.methods:
        rnd = [e for e in (_solve(A[d], B[d], X_true, method) for d in draws) if e is not None]
        try:
            full = _errors(axxb_cv.calibrate_hand_eye(Gs, Cs, method=method, pairs="all").X, X_true)
        except DegenerateMotionError:
            full = None
        result["errors"][method] = {
            "VQ selected": _solve(A[sel.selected_], B[sel.selected_], X_true, method),
            "info": _solve(A[info.selected_], B[info.selected_], X_true, method),
            "consecutive": _solve(Ac, Bc, X_true, method),
            "random (median)": tuple(np.median(rnd, axis=0)) if rnd else None,
            "random raised": args.draws - len(rnd),
            "all candidates": full,
        }
    print(f"[seed {seed}] done", file=sys.stderr)
    return result, cold


def _cell(e):
    return "raises" if e is None else f"{e[0]:.4f} / {e[1]:.3f}"


def print_tables(results, args):
    load = os.getloadavg() if hasattr(os, "getloadavg") else ("?",) * 3
    print("# Vector-quantization selection on a continuous recording\n")
    print(f"{args.n_poses} poses (camera noise {args.rotation_noise} rad, {args.translation_noise} m), "
          f"candidates: all pairs of every {args.step}th pose ({results[0]['n_candidates']} motions); "
          f"{args.n_select} motions per row except 'all candidates'; random: median over {args.draws} "
          f"draws.  Cells: rotation error [deg] / translation error [mm].  "
          f"CPUs {os.cpu_count()}, load average {' '.join(f'{x:.2f}' for x in load)}.\n")
    for method in args.methods:
        print(f"## {method}\n")
        print("| seed | " + " | ".join(ROWS) + " |")
        print("|---" * (len(ROWS) + 1) + "|")
        for r in results:
            e = r["errors"][method]
            print(f"| {r['seed']} | " + " | ".join(_cell(e[row]) for row in ROWS) + " |")
        print()
        _summary(results, method)
    print("## selection time\n")
    print("| seed | selected (VQ) | selected (info) | build candidates [s] | VQ fit best [s] | VQ fit median [s] |")
    print("|---|--:|--:|--:|--:|--:|")
    for r in results:
        print(f"| {r['seed']} | {r['n_selected']} | {r['n_selected_info']} | {r['build_s']:.3f} | "
              f"{min(r['fit_s']):.3f} | {np.median(r['fit_s']):.3f} |")
    allfits = np.concatenate([r["fit_s"] for r in results])
    print(f"\nfit over all seeds and repeats: median {np.median(allfits):.3f} s, max {allfits.max():.3f} s; "
          f"first fit in the process (imports scikit-learn): {results[0]['cold_fit_s']:.3f} s.\n")


def _summary(results, method):
    """How often the targets hold, and the geometric-mean ratios over seeds."""
    rnd, con = [], []
    for r in results:
        e = r["errors"][method]
        sel = e["VQ selected"]
        if sel is None:
            continue
        if e["random (median)"] is not None:
            rnd.append(np.array(e["random (median)"]) / np.array(sel))
        con.append(None if e["consecutive"] is None else np.array(e["consecutive"]) / np.array(sel))
    n = len(results)
    lines = []
    if rnd:
        rnd = np.array(rnd)
        g = np.exp(np.mean(np.log(rnd), axis=0))
        lines.append(f"selected more accurate than the random median: rotation {np.sum(rnd[:, 0] > 1)}/{n}, "
                     f"translation {np.sum(rnd[:, 1] > 1)}/{n} seeds (geometric-mean error ratio "
                     f"random/selected {g[0]:.2f} / {g[1]:.2f})")
    ok = np.array([c for c in con if c is not None]).reshape(-1, 2)
    raised = sum(c is None for c in con)
    note = f" (consecutive raised on {raised}: counted as met)" if raised else ""
    if len(ok):
        g = np.exp(np.mean(np.log(ok), axis=0))
        note += f"; geometric-mean ratio consecutive/selected where it solved {g[0]:.1f} / {g[1]:.1f}"
    lines.append(f"selected at least 2x more accurate than consecutive: rotation "
                 f"{np.sum(ok[:, 0] >= 2) + raised}/{n}, translation {np.sum(ok[:, 1] >= 2) + raised}/{n} "
                 f"seeds{note}")
    blocks = []
    for b in range(0, n - n % 6, 6):
        block = results[b:b + 6]
        w = np.zeros(2, dtype=int)
        c2 = np.zeros(2, dtype=int)
        for r in block:
            e = r["errors"][method]
            sel, rm, cs = e["VQ selected"], e["random (median)"], e["consecutive"]
            if sel is None:
                continue
            if rm is not None:
                w += np.array(sel) < np.array(rm)
            c2 += 1 if cs is None else 2.0 * np.array(sel) <= np.array(cs)
        blocks.append(f"seeds {block[0]['seed']}-{block[-1]['seed']}: beats random {w[0]}/6, {w[1]}/6; "
                      f">= 2x consecutive {c2[0]}/6, {c2[1]}/6")
    if blocks:
        lines.append("per block of 6 recordings (rotation, translation): " + "; ".join(blocks))
    for line in lines:
        print(f"- {line}")
    print()


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=list(range(16)))
    parser.add_argument("--n-poses", type=int, default=2000)
    parser.add_argument("--step", type=int, default=4)
    parser.add_argument("--n-select", type=int, default=50)
    parser.add_argument("--draws", type=int, default=20)
    parser.add_argument("--repeat", type=int, default=3, help="timed fits per seed")
    parser.add_argument("--methods", nargs="+", default=["park", "tsai", "daniilidis"])
    parser.add_argument("--rotation-noise", type=float, default=0.002)
    parser.add_argument("--translation-noise", type=float, default=0.002)
    parser.add_argument("--json", help="write the raw numbers to this file")
    args = parser.parse_args(argv)
    results, cold = [], None
    with threadpool_limits(1):
        for seed in args.seeds:
            r, cold = run_seed(seed, args, cold)
            results.append(r)
    print_tables(results, args)
    if args.json:
        Path(args.json).write_text(json.dumps({"settings": vars(args), "results": results}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
