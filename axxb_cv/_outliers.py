"""Outlier poses from outlier motions: a pure rule of the core.

A selector that classifies motions as inliers and outliers (a RANSAC, ``inlier_mask_``) says
nothing directly about poses; :func:`outlier_poses` turns its verdict into one about the poses
the motions were formed from, so that :func:`axxb_cv.calibrate_hand_eye` can drop a corrupted
pose with every motion it takes part in, whatever selector produced the verdict.
"""
from __future__ import annotations

import numpy as np

from .errors import InvalidInputError

__all__ = ["outlier_poses"]


def outlier_poses(pairs, inlier_mask, n_poses=None) -> np.ndarray:
    """Which poses are outliers, given which of their motions are.

    A pose is an outlier when most of its motions to the poses kept are (see Notes for the
    order in which poses are flagged).

    Parameters
    ----------
    pairs : array_like of int, shape (m, 2)
        The ``(i, j)`` poses of each motion.
    inlier_mask : array_like of bool, shape (m,)
        The motion consensus (e.g. ``DualQuaternionRANSAC.inlier_mask_``).
    n_poses : int, optional
        Number of poses; default ``max(pairs) + 1``.

    Returns
    -------
    ndarray of bool, shape (n_poses,)
        True for an outlier pose.  A pose in no motion is not flagged.

    Notes
    -----
    A corrupted pose spoils every motion it takes part in, and so each of its partners sees a
    bad motion too.  Poses are therefore flagged one at a time and each flagged pose's motions
    are discounted from its partners before the next is chosen.  A pose is a *suspect* when
    more than half of its remaining motions are outliers; the suspect flagged next is the one
    with the most outlier motions to partners that are not suspects themselves (evidence that
    the pose, not its partner, is at fault), then the highest outlier fraction, then the most
    outlier motions, then the lowest index.  Flagging stops when no suspect is left.

    With all pairs and a fraction ``f`` of the poses corrupted, a good pose starts with about
    that fraction ``f`` of outlier motions, all of them to suspects, and ends with only its
    own false rejections.  With consecutive pairs a good pose between two bad ones has only
    outlier motions, but no evidence against it: its neighbours are flagged first and it is
    kept (the most economical explanation; the motions cannot tell more).
    """
    pairs = np.asarray(pairs)
    mask = np.asarray(inlier_mask)
    if pairs.ndim != 2 or pairs.shape[1] != 2 or pairs.dtype.kind not in "iu":
        raise InvalidInputError(f"pairs has shape {pairs.shape} and dtype {pairs.dtype}; expected (m, 2) "
                                "integer pose indices")
    if mask.shape != (len(pairs),) or mask.dtype != bool:
        raise InvalidInputError(f"inlier_mask has shape {mask.shape} and dtype {mask.dtype}; expected "
                                f"({len(pairs)},) booleans, one per pair")
    n = int(pairs.max(initial=-1)) + 1 if n_poses is None else int(n_poses)
    if len(pairs) and (pairs.min() < 0 or pairs.max() >= n):
        raise InvalidInputError(f"pairs index poses outside 0..{n - 1}")
    i, j = pairs[:, 0], pairs[:, 1]
    bad = ~mask
    alive = np.ones(len(i), dtype=bool)
    flagged = np.zeros(n, dtype=bool)
    index = np.arange(n)
    # One round per flagged pose (not per motion), each O(m) in bincounts.
    while True:
        total = np.bincount(i[alive], minlength=n) + np.bincount(j[alive], minlength=n)
        live_bad = alive & bad
        n_bad = np.bincount(i[live_bad], minlength=n) + np.bincount(j[live_bad], minlength=n)
        frac = n_bad / np.maximum(total, 1)
        suspect = (frac > 0.5) & ~flagged
        if not suspect.any():
            break
        evidence = (np.bincount(i[live_bad & ~suspect[j]], minlength=n)
                    + np.bincount(j[live_bad & ~suspect[i]], minlength=n))
        cand = np.flatnonzero(suspect)
        order = np.lexsort((-index[cand], n_bad[cand], frac[cand], evidence[cand]))
        p = int(cand[order[-1]])
        flagged[p] = True
        alive &= (i != p) & (j != p)
    return flagged
