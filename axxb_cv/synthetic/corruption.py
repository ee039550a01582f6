"""Gross errors in a recording, as real calibration data go wrong: for outlier rejection."""
from __future__ import annotations

import numpy as np

from .. import geometry as geo
from .._validation import as_transform_batch
from ..errors import InvalidInputError

__all__ = ["corrupt_poses"]


def corrupt_poses(T_target2cam, fraction=0.2, *, swap_share=0.5, flip_deg=(20.0, 180.0),
                  random_state=None):
    """Corrupt a fraction of a recording's camera poses, as real calibration data go wrong.

    Two kinds, in the proportion ``swap_share``: *swaps* exchange the target2cam poses of two
    stations (images assigned to the wrong robot pose), *flips* turn the target pose about a
    random axis through the target's origin by an angle uniform in ``flip_deg`` (a pose
    estimator's flip ambiguity, a misdetected marker).  For tests and benchmarks of outlier
    rejection.

    Parameters
    ----------
    T_target2cam : array_like, shape (n, 4, 4)
    fraction : float
        Share of the poses to corrupt (rounded to a whole number of poses).
    swap_share : float
        Share of the corrupted poses that are swapped (rounded down to an even number).
    flip_deg : (float, float)
        Range of the flip angles, degrees.
    random_state : None, int or numpy.random.Generator

    Returns
    -------
    T : ndarray, shape (n, 4, 4)
        A corrupted copy.
    corrupted : ndarray of bool, shape (n,)
        Which poses were changed.
    """
    C = as_transform_batch(T_target2cam, "T_target2cam").copy()
    if not 0.0 <= fraction <= 1.0 or not 0.0 <= swap_share <= 1.0:
        raise InvalidInputError(f"fraction={fraction!r} and swap_share={swap_share!r} must lie in [0, 1]")
    rng = np.random.default_rng(random_state)
    n = len(C)
    n_bad = int(round(fraction * n))
    n_swap = 2 * int(n_bad * swap_share // 2)
    chosen = rng.permutation(n)[:n_bad]
    swapped, flipped = chosen[:n_swap], chosen[n_swap:]
    a, b = swapped[0::2], swapped[1::2]
    C[a], C[b] = C[b].copy(), C[a].copy()
    axis = rng.standard_normal((len(flipped), 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    angle = np.deg2rad(rng.uniform(flip_deg[0], flip_deg[1], size=len(flipped)))
    C[flipped, :3, :3] = C[flipped, :3, :3] @ geo.so3_exp(angle[:, None] * axis)
    corrupted = np.zeros(n, dtype=bool)
    corrupted[chosen] = True
    return C, corrupted
