"""The batch paper's Fig. 1: error of X against the fraction of scrambled correspondences.

Ackerman & Chirikjian (GSI 2013), section 3: fix a true X, generate small motions B_i about a
mean, set A_i = X B_i X^-1, scramble a fraction of the correspondences, and compare the batch
method with the Kronecker-product least squares (here Andreff's joint Kronecker form,
OpenCV's ``CALIB_HAND_EYE_ANDREFF``, and, when installed, the review's separable Kronecker
method) and with Park & Martin.

Data, per seed:

- ``X``: a random rotation and a translation of about 0.1 m per axis.
- ``B_i = M_B exp(xi_i)``, ``i = 1..n``: ``M_B`` a random mean motion (about 0.4 rad, 5 cm);
  ``xi_i = [omega_i, v_i]`` Gaussian with rotation standard deviations 0.05, 0.1, 0.2 rad
  about random orthogonal axes (distinct, as the batch method needs) and translations of
  1-3 cm, partly correlated with the rotations.
- ``A_i = X B_i X^-1``, then measurement noise on both sets: ``A_i exp(eta_i)``,
  ``B_i exp(eta'_i)`` with ``eta`` Gaussian, ``--rotation-noise`` rad and
  ``--translation-noise`` m per component.
- Scrambling a fraction ``f``: ``round(f n)`` motions of B, chosen at random, are moved
  cyclically among themselves, so exactly that many A_i are paired with a wrong B.

Errors (the paper's): ``|log^v(R_est^T R_true)|`` in degrees and ``|t_est - t_true|`` in
metres; the table shows their median over ``--seeds`` seeds.  A method that raises (e.g. a
reflection from inconsistent pairs) counts as an infinite error in the median and its cell
shows how many seeds failed.

Run ``python benchmarks/bench_batch_scrambled.py`` from the repository root
(``--help`` for the options).
"""
from __future__ import annotations

import argparse
import time

import numpy as np


import axxb_cv
from axxb_cv import geometry as geo
from axxb_cv.solvers import available_methods

ROTATION_STD = np.array([0.05, 0.1, 0.2])       # rad, about three random orthogonal axes
TRANSLATION_STD = np.array([0.01, 0.02, 0.03])  # m


def random_rotation(rng):
    """A uniformly random rotation (normalised Gaussian quaternion)."""
    q = rng.normal(size=4)
    return geo.matrix_from_quat(q / np.linalg.norm(q))


def motion_sets(n, rng):
    """``A (n, 4, 4)``, ``B (n, 4, 4)`` with ``A_i = X B_i X^-1``, and ``X``."""
    X = geo.make_transform(random_rotation(rng), rng.normal(0.0, 0.1, 3))
    M = geo.se3_exp(np.concatenate([rng.normal(0.0, 0.4, 3), rng.normal(0.0, 0.05, 3)]))
    U = random_rotation(rng)
    omega = rng.normal(size=(n, 3)) * ROTATION_STD @ U.T
    v = rng.normal(size=(n, 3)) * TRANSLATION_STD + omega @ rng.normal(0.0, 0.05, (3, 3))
    B = M @ geo.se3_exp(np.concatenate([omega, v], axis=1))
    A = X @ B @ geo.se3_inverse(X)
    return A, B, X


def add_noise(T, rotation_noise, translation_noise, rng):
    eta = np.concatenate([rng.normal(0.0, rotation_noise, (len(T), 3)),
                          rng.normal(0.0, translation_noise, (len(T), 3))], axis=1)
    return T @ geo.se3_exp(eta)


def scramble(B, fraction, rng):
    """B with ``round(fraction n)`` random motions cycled among themselves (all displaced)."""
    k = int(round(fraction * len(B)))
    if k < 2:
        return B.copy()
    chosen = rng.permutation(len(B))[:k]
    out = B.copy()
    out[chosen] = B[np.roll(chosen, 1)]
    return out


def errors(X_est, X_true):
    return (float(geo.rotation_distance_deg(X_est[:3, :3], X_true[:3, :3])),
            float(np.linalg.norm(X_est[:3, 3] - X_true[:3, 3])))


def run(args):
    methods = ["batch", "andreff"] + (["kronecker"] if "kronecker" in available_methods()
                                      else []) + ["park"]
    fractions = np.linspace(0.0, 1.0, 11)
    # results[method][fraction index] -> list over seeds of (rot_deg, trans_m)
    results = {m: [[] for _ in fractions] for m in methods}
    failures = {m: [0] * len(fractions) for m in methods}
    start = time.perf_counter()
    for seed in range(args.seeds):
        rng = np.random.default_rng(args.seed + seed)
        A, B, X = motion_sets(args.n, rng)
        A = add_noise(A, args.rotation_noise, args.translation_noise, rng)
        B = add_noise(B, args.rotation_noise, args.translation_noise, rng)
        for f_index, fraction in enumerate(fractions):
            B_scrambled = scramble(B, fraction, rng)
            for m in methods:
                try:
                    X_est = axxb_cv.solve_axxb(A, B_scrambled, method=m)
                    results[m][f_index].append(errors(X_est, X))
                except axxb_cv.HandEyeError:
                    failures[m][f_index] += 1
                    results[m][f_index].append((np.inf, np.inf))
    elapsed = time.perf_counter() - start

    print("# Batch method vs correspondence-based methods on scrambled correspondences")
    print(f"# n = {args.n} motions, {args.seeds} seeds (first {args.seed}), noise "
          f"{args.rotation_noise:g} rad and {args.translation_noise:g} m per component on A and B;"
          f" median over seeds; {elapsed:.1f} s")
    print("# rot: rotation error of X [deg]; t: translation error of X [m] "
          "(|t_X| ~ 0.17 m); (k fail): seeds where the method raised")
    header = ["scrambled"] + [f"{m} {q}" for m in methods for q in ("rot", "t")]
    rows = []
    for f_index, fraction in enumerate(fractions):
        row = [f"{100 * fraction:.0f}%"]
        for m in methods:
            e = np.array(results[m][f_index])
            med = np.median(e, axis=0)
            fail = f" ({failures[m][f_index]} fail)" if failures[m][f_index] else ""
            row += [f"{med[0]:.3g}{fail}", f"{med[1]:.3g}"]
        rows.append(row)
    widths = [max(len(r[c]) for r in rows + [header]) for c in range(len(header))]
    fmt = " | ".join("{:>%d}" % w for w in widths)
    print(fmt.format(*header))
    print("-+-".join("-" * w for w in widths))
    for r in rows:
        print(fmt.format(*r))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--n", type=int, default=100, help="motions per set (default 100)")
    parser.add_argument("--seeds", type=int, default=5, help="seeds per fraction (default 5)")
    parser.add_argument("--seed", type=int, default=0, help="first seed (default 0)")
    parser.add_argument("--rotation-noise", type=float, default=1e-3,
                        help="rad per component on each motion (default 1e-3)")
    parser.add_argument("--translation-noise", type=float, default=1e-4,
                        help="m per component on each motion (default 1e-4)")
    run(parser.parse_args(argv))


if __name__ == "__main__":
    main()
