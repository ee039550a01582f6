"""Single-axis (SCARA) and translation-only (gantry) robots: the estimators against the bound.

For robots whose motions cannot determine all of X (Ulrich & Steger 2016), the quantities to
compare are X's *determined* components: its rotation and its translation across the axis
(SCARA, ``d = 5``), or its rotation (gantry, ``d = 3``).  The reference is the Cramer-Rao bound
of that reduced problem, :func:`axxb_cv.restricted_motions.restricted_cramer_rao_bound`: the
inverse Fisher information of the absolute poses (the loops ``H_i X C_i = Y``) with Y and the
determined components unknown and the undetermined ones known.

Data.  Simulated here, lengths in metres: gripper2base poses ``G_i = [Rz(theta_i) | t_i]``
(SCARA: ``theta`` uniform in +-90 deg, ``t`` in a 0.6 x 0.6 x 0.2 m box) or ``[R0 | t_i]``
(gantry, ``R0`` random), a random X (translation within +-0.1 m) and target pose Y, the exact
target2cam poses ``C_i = inv(X) inv(H_i) Y`` (``H = G`` eye-in-hand, ``inv(G)`` eye-to-hand),
then the camera noise of :mod:`axxb_cv.synthetic`: ``R_C -> exp(w) R_C``, ``t_C -> t_C + v``,
1 mrad and 1 mm per component.  Every estimator is given ``X_prior = X`` (the true X), so that
its undetermined components are the true ones and its error lies in the determined subspace.

Estimators.  ``poses``: :func:`~axxb_cv.restricted_motions.calibrate_restricted` (maximum
likelihood on the absolute poses, noise levels estimated); ``motions``: the closed form
:func:`~axxb_cv.restricted_motions.solve_restricted` refined by
:func:`~axxb_cv.restricted_motions.restricted_maximum_likelihood`, on all pairs ``i < j``;
``closed``: the closed form alone (all pairs).

Columns, over the trials of one configuration (each trial its own geometry and bound ``S``):

- ``M/d``: mean of ``p^T S^-1 p / d`` for the error ``p = basis^T log(X^-1 X_hat)`` of the
  determined components: 1 for an efficient unbiased estimator (the empirical error covariance
  equals the bound), above 1 by the factor of variance lost;
- ``rot``, ``trans``: ``mean |p_rot|^2 / mean tr(S_rot)`` and the same for the translation
  across the axis (SCARA): the ratio of empirical to bound variances per block, summed over its
  components; ``worst``: the largest of the per-component ratios ``mean p_k^2 / mean S_kk``;
- ``claimed``: the estimator's own covariance ``C`` tested the same way, ``mean p^T C^-1 p / d``
  (1: honest; the motion-based one on all pairs, whose motions share poses, claims too little).

The standard error of ``M/d`` over ``T`` trials is about ``sqrt(2 / (d T))``: 4.5 % for
``d = 5`` and 5.8 % for ``d = 3`` at ``T = 200``; a pooled line after each table averages all
its rows (about 1.8 % for the eight rows).  Seeds 0-199 were used while developing
(``tuning``); 5000-5199 are held out, and reported separately.

A last table (``--wobble``) is the almost single-axis SCARA: an axis that wobbles by 0.1 deg per
pose.  ``calibrate_restricted`` classes it single-axis, holds the translation along the axis at
the prior, and reports in ``weak_std`` the standard deviation the poses alone would give it; the
table compares that with the spread of the along-axis error of the maximum likelihood over all
12 parameters of X and Y (started from ours), which estimates it from the poses.

Run ``python benchmarks/bench_restricted.py --help`` for the options.
"""
from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

from axxb_cv import geometry as geo
from axxb_cv.restricted_motions import (calibrate_restricted, motion_class,
                                        restricted_cramer_rao_bound,
                                        restricted_maximum_likelihood, solve_restricted)

SEED_SETS = {"tuning": range(0, 200), "held-out": range(5000, 5200)}
CONFIGS = (("scara", "eye_in_hand"), ("scara", "eye_to_hand"), ("gantry", "eye_in_hand"),
           ("gantry", "eye_to_hand"))
ESTIMATORS = ("poses", "motions", "closed")
NOISE = (1e-3, 1e-3)       # rad, m per component of the camera pose
Z = np.array([0.0, 0.0, 1.0])


def _random_rotations(rng, n):
    """Uniform random rotations (n, 3, 3) from normalised Gaussian quaternions."""
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return geo.matrix_from_quat(q)


def _rz(theta):
    c, s = np.cos(theta), np.sin(theta)
    R = np.zeros(np.shape(theta) + (3, 3))
    R[..., 0, 0], R[..., 0, 1], R[..., 1, 0], R[..., 1, 1], R[..., 2, 2] = c, -s, s, c, 1.0
    return R


def recording(seed, robot, setup, n, noise=NOISE, wobble_deg=0.0):
    """``(G, C, X, Y)``: gripper2base poses, noisy target2cam poses, the true X and Y."""
    rng = np.random.default_rng(seed)
    t = rng.uniform([-0.3, -0.3, -0.1], [0.3, 0.3, 0.1], size=(n, 3))
    if robot == "scara":
        R = _rz(rng.uniform(-np.pi / 2, np.pi / 2, n))
        if wobble_deg:
            tilt = rng.normal(size=(n, 3))
            tilt[:, 2] = 0.0
            tilt *= math.radians(wobble_deg) / np.linalg.norm(tilt, axis=1)[:, None]
            R = R @ geo.so3_exp(tilt)
    else:
        R = np.broadcast_to(_random_rotations(rng, 1)[0], (n, 3, 3))
    G = geo.make_transform(R, t)
    X = geo.make_transform(_random_rotations(rng, 1)[0], rng.uniform(-0.1, 0.1, 3))
    Y = geo.make_transform(_random_rotations(rng, 1)[0], rng.uniform(-0.5, 0.5, 3))
    H = G if setup == "eye_in_hand" else geo.se3_inverse(G)
    C = geo.se3_inverse(X) @ geo.se3_inverse(H) @ Y
    C[:, :3, :3] = geo.so3_exp(noise[0] * rng.normal(size=(n, 3))) @ C[:, :3, :3]
    C[:, :3, 3] += noise[1] * rng.normal(size=(n, 3))
    return G, C, X, Y


def _estimates(G, C, X, setup):
    """``{estimator: (X_hat, claimed covariance on X's determined basis or None)}``."""
    out = {}
    res = calibrate_restricted(G, C, setup=setup, X_prior=X)
    out["poses"] = (res.X, res.subspace_covariance, res.basis)
    H = G if setup == "eye_in_hand" else geo.se3_inverse(G)
    i, j = np.triu_indices(len(G), 1)
    A = geo.se3_inverse(H[j]) @ H[i]
    B = C[j] @ geo.se3_inverse(C[i])
    sol = solve_restricted(A, B, motion_class(A, B), X_prior=X, setup=setup)
    est = restricted_maximum_likelihood(A, B, sol)
    out["motions"] = (est.X, est.subspace_covariance, est.basis)
    out["closed"] = (sol.X, None, None)
    return out


def run(seeds, robot, setup, n):
    """Per estimator the columns of the table (module notes), over ``seeds``."""
    acc = {e: {"m": [], "p2": [], "S": [], "claimed": []} for e in ESTIMATORS}
    for seed in seeds:
        G, C, X, Y = recording(seed, robot, setup, n)
        basis, S = restricted_cramer_rao_bound(G, X, Y, setup=setup,
                                               axis=Z if robot == "scara" else None,
                                               rotation_noise=NOISE[0], translation_noise=NOISE[1])
        for name, (X_hat, claimed, own_basis) in _estimates(G, C, X, setup).items():
            xi = geo.se3_log(geo.se3_inverse(X) @ X_hat)
            p = basis.T @ xi
            a = acc[name]
            a["m"].append(p @ np.linalg.solve(S, p) / len(p))
            a["p2"].append(p * p)
            a["S"].append(np.diag(S))
            if claimed is not None:
                q = own_basis.T @ xi
                a["claimed"].append(q @ np.linalg.solve(claimed, q) / len(q))
    rows = {}
    for name, a in acc.items():
        p2, S = np.mean(a["p2"], axis=0), np.mean(a["S"], axis=0)
        rows[name] = dict(
            md=float(np.mean(a["m"])), rot=float(p2[:3].sum() / S[:3].sum()),
            trans=float(p2[3:].sum() / S[3:].sum()) if len(p2) > 3 else math.nan,
            worst=float(np.max(p2 / S)),
            claimed=float(np.mean(a["claimed"])) if a["claimed"] else math.nan,
            crb_rot_mrad=1e3 * float(np.sqrt(S[:3].sum())),
            crb_trans_mm=1e3 * float(np.sqrt(S[3:].sum())) if len(S) > 3 else math.nan)
    return rows


def _fmt(x, spec=".3f"):
    return "-" if not np.isfinite(x) else format(x, spec)


def table(seed_set, sizes):
    seeds = SEED_SETS[seed_set]
    print(f"\n## {seed_set} seeds {seeds.start}-{seeds.stop - 1} ({len(seeds)} trials per row), "
          "camera noise 1 mrad / 1 mm per component\n")
    print("| robot | setup | n | estimator | M/d | rot | trans | worst | claimed | "
          "CRB rot [mrad] | CRB trans [mm] |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    pooled = {name: [] for name in ESTIMATORS}
    for n in sizes:
        for robot, setup in CONFIGS:
            t0 = time.perf_counter()
            rows = run(seeds, robot, setup, n)
            for name in ESTIMATORS:
                r = rows[name]
                pooled[name].append((r["md"], 5 if robot == "scara" else 3))
                print(f"| {robot} | {setup} | {n} | {name} | {_fmt(r['md'])} | {_fmt(r['rot'])} | "
                      f"{_fmt(r['trans'])} | {_fmt(r['worst'])} | {_fmt(r['claimed'])} | "
                      f"{_fmt(r['crb_rot_mrad'], '.3g')} | {_fmt(r['crb_trans_mm'], '.3g')} |")
            print(f"<!-- {robot} {setup} n={n}: {time.perf_counter() - t0:.1f} s -->", file=sys.stderr)
    # Pooled over the rows, each weighted by its dimension (every row has the same trials): the
    # mean of p^T S^-1 p over all of them divided by the mean dimension.
    print("\npooled M/d over the rows above: " + ", ".join(
        f"{name} {sum(m * d for m, d in v) / sum(d for _, d in v):.3f}" for name, v in pooled.items()))


def _unrestricted_fit(G, C, X, Y, setup, noise=NOISE, iterations=30):
    """X of the maximum likelihood over all 12 parameters of (X, Y), from ``(X, Y)``.

    Gauss-Newton on the pose loops (the residuals and Jacobian that
    :func:`~axxb_cv.restricted_motions.calibrate_restricted` uses, without its gauge), the known
    noise levels as weights: what a general estimator does with the weak direction when it
    estimates it from the poses.
    """
    from axxb_cv.restricted_motions import _pose_jacobian, _pose_step

    H = G if setup == "eye_in_hand" else geo.se3_inverse(G)
    for _ in range(iterations):
        r, J = _pose_jacobian(H, C, X, Y, noise)
        step = -np.linalg.lstsq(J, r, rcond=None)[0]
        X, Y = _pose_step(X, Y, step)
        if np.max(np.abs(step)) < 1e-12:
            break
    return X


def wobble_table(seeds, n, wobble_deg=0.1):
    """The almost single-axis SCARA: the reported weak standard deviation against a full fit."""
    print(f"\n## SCARA whose axis wobbles by {wobble_deg} deg per pose, n = {n}, seeds "
          f"{seeds.start}-{seeds.stop - 1}, camera noise 1 mrad / 1 mm\n")
    print("| setup | class | reported std along the axis [mm] (median) | 12-parameter ML: RMS "
          "along-axis error [mm] | its RMS (error / reported std) | ours: RMS error across "
          "the axis [mm] | ours: RMS rotation error [mrad] |")
    print("|---|---|---|---|---|---|---|")
    for setup in ("eye_in_hand", "eye_to_hand"):
        kinds, stds, general, z, across, rot = [], [], [], [], [], []
        for seed in seeds:
            G, C, X, _ = recording(seed, "scara", setup, n, wobble_deg=wobble_deg)
            res = calibrate_restricted(G, C, setup=setup, X_prior=X, rotation_noise=NOISE[0],
                                       translation_noise=NOISE[1])
            kinds.append(res.kind)
            a = res.motion_class.a
            d = res.X[:3, 3] - X[:3, 3]
            across.append(float(np.sum((d - a * (a @ d)) ** 2)))
            rot.append(float(geo.rotation_angle(X[:3, :3].T @ res.X[:3, :3])) ** 2)
            e = float(a @ (_unrestricted_fit(G, C, res.X, res.Y, setup)[:3, 3] - X[:3, 3]))
            general.append(e * e)
            if len(res.weak_std):
                stds.append(res.weak_std[0])
                z.append(e * e / res.weak_std[0] ** 2)
        kind = max(set(kinds), key=kinds.count)
        print(f"| {setup} | {kind} ({kinds.count(kind)}/{len(kinds)}) | "
              f"{_fmt(1e3 * float(np.median(stds)) if stds else math.nan, '.3g')} | "
              f"{_fmt(1e3 * math.sqrt(np.mean(general)), '.3g')} | "
              f"{_fmt(math.sqrt(np.mean(z)) if z else math.nan)} | "
              f"{_fmt(1e3 * math.sqrt(np.mean(across)), '.3g')} | "
              f"{_fmt(1e3 * math.sqrt(np.mean(rot)), '.3g')} |")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", choices=("tuning", "held-out", "both"), default="both")
    parser.add_argument("--sizes", type=int, nargs="+", default=[15, 30],
                        help="numbers of poses (default: 15 30)")
    parser.add_argument("--trials", type=int, default=None,
                        help="use only the first TRIALS seeds of each set")
    parser.add_argument("--wobble", action="store_true", help="also the 0.1 deg wobble table")
    args = parser.parse_args(argv)
    if args.trials is not None:
        for key, seeds in SEED_SETS.items():
            SEED_SETS[key] = range(seeds.start, seeds.start + args.trials)
    sets = ("tuning", "held-out") if args.seeds == "both" else (args.seeds,)
    for seed_set in sets:
        table(seed_set, args.sizes)
    if args.wobble:
        wobble_table(SEED_SETS["held-out"], 20)


if __name__ == "__main__":
    main()
