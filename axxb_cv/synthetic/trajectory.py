"""A seeded synthetic *continuous* hand-eye recording (eye-in-hand), for data selection.

A long recording of a smoothly moving robot (a video, a tracker stream) is the situation
Schmidt & Niemann's vector quantization addresses (the review, section 4.1): thousands of poses,
consecutive ones nearly alike, so that motions between neighbours in time rotate too little
to determine X, while the set of all pairs is huge.  :func:`continuous_trajectory` draws such
a recording; :func:`axxb_cv.selection._vector_quantization.candidate_motions` turns it into motions.

Conventions (the README's)
--------------------------
- Frames use OpenCV's names: ``T_gripper2base`` maps gripper coordinates to base
  coordinates.  Eye-in-hand: ``G_i X C_i = Y`` for every pose ``i``, with ``G_i`` =
  gripper2base, ``C_i`` = target2cam, ``X`` = cam2gripper and ``Y`` = target2base (fixed).
- Motions ``A_ij = inv(G_j) G_i`` and ``B_ij = C_j inv(C_i)`` satisfy ``A_ij X = X B_ij``.
- Arrays are float64; batches of transforms are ``(n, 4, 4)``.  Lengths are in metres,
  angles in radians unless a name ends in ``_deg``.
- Randomness: ``random_state`` (None, an int or a ``numpy.random.Generator``) is normalised
  with ``numpy.random.default_rng``; the global generator is never used.  The noise is drawn
  after the geometry, so changing only the noise levels keeps the noise-free path identical.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .. import geometry as geo
from ..errors import InvalidInputError

__all__ = ["ContinuousTrajectory", "continuous_trajectory"]

# The camera looks at the target face-on when the tilt is zero: target z towards the camera.
_FACE_ON = np.diag([1.0, -1.0, -1.0])          # Rx(pi)
# Depth of the target origin in front of the camera: mean and half-range (metres).
_DEPTH_MEAN, _DEPTH_SWING = 0.55, 0.15
# Lateral offset of the target from the optical axis, as a fraction of the depth: keeps the
# target within ~6 deg of the image centre, as an operator or a servo loop would.
_LATERAL_FRACTION = 0.1
# Number of sinusoids summed per coordinate: enough for a path that does not repeat.
_N_SINUSOIDS = 3


class ContinuousTrajectory(NamedTuple):
    """A continuous eye-in-hand recording and its ground truth.

    Attributes
    ----------
    T_gripper2base : ndarray, shape (n, 4, 4)
        Robot poses ``G_i`` in temporal order (with robot noise, if any; metres).
    T_target2cam : ndarray, shape (n, 4, 4)
        Measured target poses in the camera frame ``C_i`` (with camera noise; metres).
    X_true : ndarray, shape (4, 4)
        The true cam2gripper.
    """

    T_gripper2base: np.ndarray
    T_target2cam: np.ndarray
    X_true: np.ndarray


def _nonnegative(name, value):
    value = float(value)
    if not (np.isfinite(value) and value >= 0):
        raise InvalidInputError(f"{name} must be a finite number >= 0, got {value!r}")
    return value


def _random_rigid(rng, half_extent):
    """A rotation uniform on SO(3) (normalised Gaussian quaternion) and a translation in a box."""
    q = rng.standard_normal(4)
    q /= np.linalg.norm(q)
    return geo.make_transform(geo.matrix_from_quat(q), rng.uniform(-half_extent, half_extent, 3))


def _sinusoid_sums(rng, s, n_coords, cycles):
    """Smooth signals ``f_c(s) = sum_h w_ch sin(2 pi nu_ch s + phi_ch)`` with ``sum_h w_ch = 1``.

    Parameters
    ----------
    s : ndarray, shape (n,)
        Normalised time in [0, 1].
    n_coords : int
    cycles : (float, float)
        Range of the frequencies ``nu`` in cycles per recording.

    Returns
    -------
    ndarray, shape (n, n_coords)
        Each column within [-1, 1] (the weights are positive and sum to 1).
    """
    nu = rng.uniform(cycles[0], cycles[1], size=(n_coords, _N_SINUSOIDS))
    phase = rng.uniform(0.0, 2.0 * np.pi, size=(n_coords, _N_SINUSOIDS))
    w = rng.uniform(0.5, 1.0, size=(n_coords, _N_SINUSOIDS))
    w /= w.sum(axis=1, keepdims=True)
    arg = 2.0 * np.pi * s[:, None, None] * nu[None] + phase[None]
    return np.einsum("nch,ch->nc", np.sin(arg), w)


def continuous_trajectory(n_poses=2000, *, rotation_amplitude_deg=(30.0, 30.0, 45.0), cycles=(1.0, 4.0),
                          rotation_noise=0.002, translation_noise=0.002, robot_rotation_noise=0.0,
                          robot_translation_noise=0.0, random_state=None) -> ContinuousTrajectory:
    """A smooth eye-in-hand recording of ``n_poses`` poses with measurement noise.

    The camera is driven first, as in a real recording where the target must stay in view,
    and the robot poses follow from the closed loop (see Notes).

    Parameters
    ----------
    n_poses : int, default 2000
        Number of poses (>= 3), in temporal order.
    rotation_amplitude_deg : float or array_like of 3 floats, default (30, 30, 45)
        Largest component of the tilt rotation vector ``r`` about the target's x, y (tilts)
        and z (roll about the optical axis) axes, degrees.  Motions between two poses turn
        by up to about twice these angles.
    cycles : (float, float), default (1, 4)
        Range of the sinusoids' frequencies in cycles per recording: the higher, the
        faster the motion (and the larger the rotations between consecutive poses).
    rotation_noise : float, default 0.002
        Standard deviation (radians) of each component of the camera rotation noise ``w``:
        ``R_target2cam' = exp(hat(w)) R_target2cam`` (perturbation in the camera frame).
    translation_noise : float, default 0.002
        Standard deviation (metres) of each component of the additive noise on the
        target2cam translations.
    robot_rotation_noise, robot_translation_noise : float, default 0
        The same for the gripper2base poses (``exp(hat(w)) R_gripper2base``, base frame).
    random_state : None, int or numpy.random.Generator
        Seed or generator, normalised with ``numpy.random.default_rng``.

    Returns
    -------
    ContinuousTrajectory
        ``(T_gripper2base (n, 4, 4), T_target2cam (n, 4, 4), X_true (4, 4))``; without
        noise ``G_i X C_i`` is the same target2base for every ``i`` (to rounding).

    Raises
    ------
    InvalidInputError
        For fewer than 3 poses, negative or non-finite amplitudes and noise levels, or a
        frequency range that is not ``0 <= low <= high``.

    Notes
    -----
    At normalised time ``s_i = i / (n - 1)`` the camera sees the target tilted by
    ``Q_i = exp(hat(r(s_i)))`` from face-on, ``R_target2cam = Rx(pi) Q_i^T``, at depth
    ``0.55 +- 0.15 m`` and within ``0.1 * depth`` of the optical axis.  Every coordinate of
    the tilt's rotation vector ``r(s)`` and of the position is a sum of three sinusoids with
    random frequencies in `cycles` (cycles per recording), phases and weights, so the path
    is smooth and does not repeat.  The robot poses follow from the closed loop
    ``G_i = Y inv(C_i) inv(X)`` with fixed random ``X`` (cam2gripper, translation within
    +-0.1 m) and ``Y`` (target2base, within +-0.6 m).  Noise is then added independently
    per pose (white, no temporal correlation).
    """
    if isinstance(n_poses, bool) or not isinstance(n_poses, (int, np.integer)) or n_poses < 3:
        raise InvalidInputError(f"n_poses must be an integer >= 3, got {n_poses!r}")
    n = int(n_poses)
    amp = np.asarray(rotation_amplitude_deg, dtype=float)
    if amp.shape not in ((), (3,)) or not np.all(np.isfinite(amp) & (amp >= 0)):
        raise InvalidInputError(
            "rotation_amplitude_deg must be one or three finite numbers >= 0, "
            f"got {rotation_amplitude_deg!r}")
    amp = np.broadcast_to(amp, (3,))
    try:
        lo, hi = (float(c) for c in cycles)
    except (TypeError, ValueError):
        raise InvalidInputError(f"cycles must be two numbers (low, high), got {cycles!r}") from None
    if not (np.isfinite(lo) and np.isfinite(hi) and 0 <= lo <= hi):
        raise InvalidInputError(f"cycles must be (low, high) with 0 <= low <= high, got {cycles!r}")
    sig = [_nonnegative(name, value) for name, value in (
        ("rotation_noise", rotation_noise), ("translation_noise", translation_noise),
        ("robot_rotation_noise", robot_rotation_noise), ("robot_translation_noise", robot_translation_noise))]

    rng = np.random.default_rng(random_state)
    X = _random_rigid(rng, 0.1)                     # cam2gripper
    Y = _random_rigid(rng, 0.6)                     # target2base
    s = np.linspace(0.0, 1.0, n)
    # Six smooth coordinates: tilt rotation vector (3), depth (1), lateral offsets (2).
    f = _sinusoid_sums(rng, s, 6, (lo, hi))
    tilt = np.deg2rad(amp)[None, :] * f[:, :3]
    depth = _DEPTH_MEAN + _DEPTH_SWING * f[:, 3]
    lateral = _LATERAL_FRACTION * depth[:, None] * f[:, 4:]
    Q = geo.so3_exp(tilt)
    C = geo.make_transform(_FACE_ON @ np.swapaxes(Q, 1, 2), np.column_stack([lateral, depth]))
    G = Y @ geo.se3_inverse(C) @ geo.se3_inverse(X)   # closes G_i X C_i = Y

    # Noise last and always drawn, so the path does not depend on the noise levels.
    z = rng.standard_normal((4, n, 3))
    C_m, G_m = C.copy(), G.copy()
    C_m[:, :3, :3] = geo.so3_exp(sig[0] * z[0]) @ C[:, :3, :3]
    C_m[:, :3, 3] += sig[1] * z[1]
    G_m[:, :3, :3] = geo.so3_exp(sig[2] * z[2]) @ G[:, :3, :3]
    G_m[:, :3, 3] += sig[3] * z[3]
    return ContinuousTrajectory(G_m, C_m, X)
