"""Drifting camera poses, as visual odometry gives them: for robust estimation under drift.

A camera that tracks its pose by visual odometry (or any dead reckoning) does not measure each
pose on its own: it measures the motion from one frame to the next and chains these motions.
The error of each frame-to-frame motion is small, but the errors add up along the sequence
(a random walk), so that the error of the motion between two poses grows with the number of
steps between them, whatever the poses are.  :func:`drifting_poses` simulates this on the
camera poses of any recording (a :class:`~axxb_cv.synthetic.Scene`, a
:func:`~axxb_cv.synthetic.continuous_trajectory`), and can add white measurement noise on top.

Conventions (the README's): ``C_i`` = target2cam, camera motions ``B_ij = C_j inv(C_i)``;
transforms are float64 ``(n, 4, 4)``; angles in radians, lengths in the poses' unit;
``random_state`` (None, an int or a ``numpy.random.Generator``) is normalised with
``numpy.random.default_rng``.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .. import geometry as geo
from ..errors import InvalidInputError
from .._validation import as_transform_batch

__all__ = ["DriftingPoses", "drifting_poses"]


class DriftingPoses(NamedTuple):
    """Camera poses with random-walk drift, and the drift itself.

    Attributes
    ----------
    T_target2cam : ndarray, shape (n, 4, 4)
        The measured poses ``C'_i``: drifted, then with white noise (if any).
    drift : ndarray, shape (n, 4, 4)
        The drift ``D_i`` of every pose, in its camera frame: before the white noise
        ``C'_i = D_i C_i``; ``D_0`` is the identity (the first pose is the reference).
    """

    T_target2cam: np.ndarray
    drift: np.ndarray


def _level(name, value):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{name} must be a finite number >= 0, got {value!r}") from None
    if not (np.isfinite(v) and v >= 0):
        raise InvalidInputError(f"{name} must be a finite number >= 0, got {value!r}")
    return v


def _prefix_products(N):
    """``P_k = N_k N_(k-1) ... N_0`` for every ``k``: an inclusive scan, newest factor left.

    Hillis-Steele doubling: after the step of offset ``d``, ``P_k`` is the product of the
    ``2 d`` factors ending at ``k``, so ``ceil(log2 n)`` batched products replace a loop
    over the poses.
    """
    P = N.copy()
    d = 1
    while d < len(P):
        nxt = P.copy()
        nxt[d:] = P[d:] @ P[:-d]
        P = nxt
        d *= 2
    return P


def drifting_poses(T_target2cam, *, rotation_drift=1e-3, translation_drift=1e-3, rotation_noise=0.0,
                   translation_noise=0.0, random_state=None) -> DriftingPoses:
    """Camera poses measured by chaining noisy frame-to-frame motions (random-walk drift).

    Parameters
    ----------
    T_target2cam : array_like, shape (n, 4, 4)
        The poses ``C_i`` (target2cam) in temporal order, exact or already noisy.
    rotation_drift : float, default 1e-3
        Standard deviation of each component of the rotation error of one step, radians per
        step: ``w_k`` in eq. (1) below.  After ``g`` steps the rotation error has about
        ``sqrt(g) * rotation_drift`` per component.
    translation_drift : float, default 1e-3
        Standard deviation of each component of the translation error of one step, in the
        poses' length unit per step: ``v_k`` in eq. (1).
    rotation_noise, translation_noise : float, default 0
        White measurement noise added to every drifted pose afterwards, independent from pose
        to pose (radians, length unit; per component): ``R' = exp(hat(w)) R`` and
        ``t' = t + v``, in the camera frame, as the package's other simulators do.
    random_state : None, int or numpy.random.Generator
        Seed or generator, normalised with ``numpy.random.default_rng``.  The drift and the
        white noise are always both drawn, so changing one level keeps the other's draw.

    Returns
    -------
    DriftingPoses
        ``(T_target2cam (n, 4, 4), drift (n, 4, 4))``; with zero levels the poses are
        returned unchanged.

    Raises
    ------
    InvalidInputError
        For malformed poses (see :func:`axxb_cv._validation.as_transform_batch`) or a negative
        or non-finite level.

    Notes
    -----
    Step ``k`` (from pose ``k - 1`` to pose ``k``, ``k = 1 .. n - 1``) measures the camera
    motion with an error on the left, in the frame of camera ``k``, and the poses chain the
    measured motions from the first one::

        B'_(k-1,k) = E_k B_(k-1,k),   E_k = [exp(hat(w_k)), v_k],              (1)
        C'_0 = C_0,                   C'_k = B'_(k-1,k) C'_(k-1),              (2)

    with ``w_k``, ``v_k`` independent Gaussian vectors.  Then ``C'_k = C_k L_k`` with the drift
    in the target frame ``L_k = N_k ... N_1``, ``N_k = inv(C_k) E_k C_k``, computed as one
    prefix product (``D_k = C_k L_k inv(C_k)``).  The motion between poses ``i < j`` is

        B'_ij = F_j F_(j-1) ... F_(i+1) B_ij,   F_k = B_kj E_k inv(B_kj),         (3)

    the ``j - i`` step errors between them (``B_jj = I``), each carried to the frame of camera
    ``j``: its error depends on the number of steps between the poses, not on where they are
    in the sequence.  The rotation error of ``B'_ij`` has ``(j - i) rotation_drift^2`` variance per
    component; the translation error adds to the ``(j - i) translation_drift^2`` of the ``v_k``
    the rotation errors times the lever arms ``t_(B_kj)``.
    """
    C = as_transform_batch(T_target2cam, "T_target2cam")
    levels = [_level(name, value) for name, value in (
        ("rotation_drift", rotation_drift), ("translation_drift", translation_drift),
        ("rotation_noise", rotation_noise), ("translation_noise", translation_noise))]
    rng = np.random.default_rng(random_state)
    n = len(C)
    z = rng.standard_normal((4, n, 3))
    if levels[0] == 0.0 and levels[1] == 0.0:
        # No drift: the poses themselves (the products below would round them).
        drifted, drift = C.copy(), np.broadcast_to(np.eye(4), C.shape).copy()
    else:
        # Row 0 of the drift draws is not used: the first pose is the reference of the chain.
        E = geo.make_transform(geo.so3_exp(levels[0] * z[0]), levels[1] * z[1])
        E[0] = np.eye(4)
        C_inv = geo.se3_inverse(C)
        drifted = C @ _prefix_products(C_inv @ E @ C)
        drift = drifted @ C_inv
    measured = drifted.copy()
    measured[:, :3, :3] = geo.so3_exp(levels[2] * z[2]) @ drifted[:, :3, :3]
    measured[:, :3, 3] += levels[3] * z[3]
    return DriftingPoses(measured, drift)
