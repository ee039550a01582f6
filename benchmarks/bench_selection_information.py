"""Information-based selection (InformationSelector) against VQ, random and consecutive motions.

Run ``python benchmarks/bench_selection_information.py [--tuning-seeds 0 1 ...]
[--held-out-seeds 100 101 ...] [--json out.json]``.

Per seed (``axxb_cv.synthetic.continuous_trajectory``, 2,000 poses, camera noise 0.002 rad
and 0.002 m per component; candidates: all pairs of every 4th pose, 124,750 motions), X by
Park (``axxb_cv.solve_axxb(method="park")``) from:

- ``info``: the ``InformationSelector(--n-select)`` motions (given the pose pairs);
- ``VQ``: the ``VectorQuantizationSelector(--n-select)`` motions (given the pose pairs);
- ``random``: ``--n-select`` candidates drawn at random without replacement, the *mean* error
  over ``--draws`` draws;
- ``consecutive``: the first ``--n-select`` motions in temporal order, ``(0, 4), (4, 8), ...``.

Cells are the rotation error of X (degrees) / the translation error (mm).  "wins" counts the
seeds where a selection is more accurate than the random mean (rotation, translation), and
where it is at least 2x more accurate than the consecutive motions.

One recording is one draw of the noise, and the error of 50 motions varies from draw to draw
by tens of percent.  ``--expected N`` (default 40) also re-draws the camera noise N times on
the same noise-free recording, keeping each selection's pose pairs, and reports the RMS errors
over the draws (expected accuracy of the selected *geometry*), their ratio random / info, and
the share of draws in which the info selection beats the expected random error: the
probability that a comparison like the one of the table is won.

Time: wall clock of ``InformationSelector.fit`` on the 124,750 candidates, best and median of
``--repeat`` fits per seed, after a warm-up fit in the process; the CPU count and load average
are printed, since other work on the cores slows every number.  The tuning seeds are the ones
the selector's defaults were chosen on; the held-out seeds were not looked at for that.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

import axxb_cv
from axxb_cv import geometry as geo
from axxb_cv.errors import DegenerateMotionError
from axxb_cv.synthetic import continuous_trajectory
from axxb_cv.selection import InformationSelector, VectorQuantizationSelector
from axxb_cv.selection._vector_quantization import candidate_motions

NOISE = 0.002
ROWS = ("info", "VQ", "random", "consecutive")


def _errors(A, B, X_true):
    """(rotation deg, translation mm) of Park's X from the motions; None if it raises."""
    try:
        X = axxb_cv.solve_axxb(A, B, method="park")
    except DegenerateMotionError:
        return None
    return np.array([float(geo.rotation_distance_deg(X[:3, :3], X_true[:3, :3])),
                     1000.0 * float(np.linalg.norm(X[:3, 3] - X_true[:3, 3]))])


def _expected(seed, args, sets):
    """Errors over ``args.expected`` re-draws of the camera noise for fixed pose pairs.

    Returns one ``(draws, 2)`` array per entry of ``sets`` (pose pairs ``(k, 2)``).
    """
    G, C, X_true = continuous_trajectory(args.n_poses, rotation_noise=0.0, translation_noise=0.0,
                                         random_state=seed)
    rng = np.random.default_rng(50_000 + seed)
    G_inv = geo.se3_inverse(G)
    out = [[] for _ in sets]
    for _ in range(args.expected):
        Cn = C.copy()
        Cn[:, :3, :3] = geo.so3_exp(NOISE * rng.standard_normal((len(C), 3))) @ C[:, :3, :3]
        Cn[:, :3, 3] += NOISE * rng.standard_normal((len(C), 3))
        Cn_inv = geo.se3_inverse(Cn)
        for k, pairs in enumerate(sets):
            i, j = pairs[:, 0], pairs[:, 1]
            e = _errors(G_inv[j] @ G[i], Cn[j] @ Cn_inv[i], X_true)
            out[k].append(np.full(2, np.nan) if e is None else e)
    return [np.array(o) for o in out]


def run_seed(seed, args):
    G, C, X_true = continuous_trajectory(args.n_poses, rotation_noise=NOISE, translation_noise=NOISE,
                                         random_state=seed)
    A, B, pairs = candidate_motions(G, C, step=args.step)
    times = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        info = InformationSelector(args.n_select, random_state=seed).fit(A, B, pairs)
        times.append(time.perf_counter() - t0)
    vq = VectorQuantizationSelector(args.n_select, random_state=seed).fit(A, B, pairs)
    Ac, Bc, pc = candidate_motions(G, C, step=args.step, pairs="consecutive")
    rng = np.random.default_rng(10_000 + seed)
    draws = [rng.choice(len(A), size=args.n_select, replace=False) for _ in range(args.draws)]
    rnd = [e for e in (_errors(A[d], B[d], X_true) for d in draws) if e is not None]
    result = {
        "seed": seed, "n_candidates": len(A), "n_selected": len(info.selected_), "fit_s": times,
        "errors": {
            "info": _errors(A[info.selected_], B[info.selected_], X_true),
            "VQ": _errors(A[vq.selected_], B[vq.selected_], X_true),
            "random": np.mean(rnd, axis=0) if rnd else None,
            "consecutive": _errors(Ac[:args.n_select], Bc[:args.n_select], X_true),
        },
        "random_raised": args.draws - len(rnd),
    }
    if args.expected:
        sets = [pairs[info.selected_], pairs[vq.selected_]] + [pairs[d] for d in draws[:args.expected_draws]]
        e_info, e_vq, *e_rnd = _expected(seed, args, sets)
        rms = lambda e: np.sqrt(np.nanmean(e ** 2, axis=0))       # noqa: E731
        rnd_mean = np.nanmean([np.nanmean(e, axis=0) for e in e_rnd], axis=0)
        result["expected"] = {
            "info_rms": rms(e_info), "VQ_rms": rms(e_vq),
            "random_rms": np.sqrt(np.nanmean([rms(e) ** 2 for e in e_rnd], axis=0)),
            "p_info_beats_random": np.mean(e_info < rnd_mean, axis=0),
            "p_vq_beats_random": np.mean(e_vq < rnd_mean, axis=0),
        }
    print(f"[seed {seed}] done", file=sys.stderr)
    return result


def _cell(e):
    return "raises" if e is None else f"{e[0]:.4f} / {e[1]:.2f}"


def _wins(results, row):
    """Seeds where ``row`` beats the random mean, and is >= 2x better than consecutive, per column."""
    rnd = np.zeros(2, dtype=int)
    con = np.zeros(2, dtype=int)
    for r in results:
        e = r["errors"]
        sel = e[row]
        if sel is None:
            continue
        if e["random"] is not None:
            rnd += sel < e["random"]
        con += np.ones(2, dtype=int) if e["consecutive"] is None else 2.0 * sel <= e["consecutive"]
    return rnd, con


def print_set(title, results, args):
    n = len(results)
    print(f"## {title}: seeds {', '.join(str(r['seed']) for r in results)}\n")
    print("| seed | " + " | ".join(ROWS) + " | random / info |")
    print("|---" * (len(ROWS) + 2) + "|")
    for r in results:
        e = r["errors"]
        ratio = (f"{e['random'][0] / e['info'][0]:.2f} / {e['random'][1] / e['info'][1]:.2f}"
                 if e["info"] is not None and e["random"] is not None else "-")
        print(f"| {r['seed']} | " + " | ".join(_cell(e[row]) for row in ROWS) + f" | {ratio} |")
    print()
    for row in ("info", "VQ"):
        rnd, con = _wins(results, row)
        print(f"- {row}: better than the random mean on {rnd[0]}/{n} seeds (rotation), {rnd[1]}/{n} "
              f"(translation); >= 2x better than consecutive on {con[0]}/{n}, {con[1]}/{n}")
    ratios = np.array([r["errors"]["random"] / r["errors"]["info"] for r in results
                       if r["errors"]["info"] is not None and r["errors"]["random"] is not None])
    if len(ratios):
        g = np.exp(np.mean(np.log(ratios), axis=0))
        print(f"- geometric mean of random / info: {g[0]:.2f} (rotation), {g[1]:.2f} (translation); "
              f"smallest {ratios[:, 0].min():.2f}, {ratios[:, 1].min():.2f}")
    if args.expected:
        print(f"\nExpected accuracy over {args.expected} re-draws of the camera noise (RMS, deg / mm), "
              f"random: {args.expected_draws} of the draws above; P = share of re-draws in which the "
              "selection beats the expected random mean error:\n")
        print("| seed | info RMS | VQ RMS | random RMS | random / info | P(info wins) | P(VQ wins) |")
        print("|---|---|---|---|---|---|---|")
        for r in results:
            x = r["expected"]
            q = x["random_rms"] / x["info_rms"]
            print(f"| {r['seed']} | {_cell(x['info_rms'])} | {_cell(x['VQ_rms'])} | {_cell(x['random_rms'])} | "
                  f"{q[0]:.2f} / {q[1]:.2f} | {x['p_info_beats_random'][0]:.2f} / "
                  f"{x['p_info_beats_random'][1]:.2f} | {x['p_vq_beats_random'][0]:.2f} / "
                  f"{x['p_vq_beats_random'][1]:.2f} |")
        p = np.array([r["expected"]["p_info_beats_random"] for r in results])
        pv = np.array([r["expected"]["p_vq_beats_random"] for r in results])
        print(f"\n- expected number of seeds won (sum of P): info {p[:, 0].sum():.1f} / {p[:, 1].sum():.1f}, "
              f"VQ {pv[:, 0].sum():.1f} / {pv[:, 1].sum():.1f} of {n}")
    print()


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tuning-seeds", type=int, nargs="*", default=list(range(10)))
    parser.add_argument("--held-out-seeds", type=int, nargs="*", default=list(range(100, 110)))
    parser.add_argument("--n-poses", type=int, default=2000)
    parser.add_argument("--step", type=int, default=4)
    parser.add_argument("--n-select", type=int, default=50)
    parser.add_argument("--draws", type=int, default=10, help="random draws per seed (mean error)")
    parser.add_argument("--repeat", type=int, default=3, help="timed fits per seed")
    parser.add_argument("--expected", type=int, default=40, help="noise re-draws (0: skip)")
    parser.add_argument("--expected-draws", type=int, default=8,
                        help="random draws re-evaluated under the re-drawn noise")
    parser.add_argument("--json", help="write the raw numbers to this file")
    args = parser.parse_args(argv)

    # Warm-up: the first fit in a process imports scikit-learn.
    G, C, _ = continuous_trajectory(200, random_state=0)
    InformationSelector(10, random_state=0).fit(*candidate_motions(G, C, step=4))

    sets = {"tuning": [run_seed(s, args) for s in args.tuning_seeds],
            "held-out": [run_seed(s, args) for s in args.held_out_seeds]}
    load = os.getloadavg() if hasattr(os, "getloadavg") else ("?",) * 3
    print("# Information-based selection on a continuous recording\n")
    print(f"{args.n_poses} poses, camera noise {NOISE} rad and {NOISE} m per component; candidates: all "
          f"pairs of every {args.step}th pose; {args.n_select} motions per row, X by Park; random: mean "
          f"over {args.draws} draws.  Cells: rotation error [deg] / translation error [mm].  CPUs "
          f"{os.cpu_count()}, load average {' '.join(f'{x:.2f}' for x in load)}.\n")
    for title, results in sets.items():
        if results:
            print_set(f"{title} seeds", results, args)
    fits = np.concatenate([r["fit_s"] for results in sets.values() for r in results])
    if len(fits):
        n_cand = next(r["n_candidates"] for results in sets.values() for r in results)
        print(f"## time\n\nInformationSelector.fit on {n_cand} candidates: median {np.median(fits):.3f} s, "
              f"best {fits.min():.3f} s, worst {fits.max():.3f} s over {len(fits)} fits.\n")
    if args.json:
        def plain(x):
            if isinstance(x, np.ndarray):
                return x.tolist()
            if isinstance(x, dict):
                return {k: plain(v) for k, v in x.items()}
            if isinstance(x, list):
                return [plain(v) for v in x]
            return x
        Path(args.json).write_text(json.dumps({"settings": vars(args), "results": plain(sets)}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
