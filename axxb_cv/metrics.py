"""Error metrics of an estimated X against the truth (the review, section 4.2).

Every function works on a batch of trials: estimates and truths of shape ``(..., 4, 4)``
(rigid transforms; the rotation metrics also take rotations ``(..., 3, 3)``), with the
leading axes broadcast against each other, and returns one error per trial, shape
``(...)``.  :func:`rms` turns per-trial errors into the "averaged" errors of eqs. 72-73.

Rotation metrics, for the relative rotation ``R_true^T R_est`` by the angle ``theta``:

============================  ========  ======================================  ================
function                      eq.       value                                   in terms of theta
============================  ========  ======================================  ================
rotation_error_matrix         67        ``|R_true - R_est|_F``                  2 sqrt(2) sin(theta/2)
rotation_error_quaternion     68        ``min |q_true -+ q_est|``               2 sin(theta/4)
rotation_error_relative       69        angle of ``R_true^T R_est``             theta
rotation_error_lie            70        ``|log(R_true^T R_est)^vee|``           theta
============================  ========  ======================================  ================

So eq. 67 is ``2 sqrt(2) cos(theta/4)`` times eq. 68: the factor ``2 sqrt(2)`` the review
quotes from Daniilidis for small errors.  Angles are in radians.
"""
from __future__ import annotations

import numpy as np

from . import geometry as geo
from .errors import InvalidInputError

__all__ = [
    "rotation_error_matrix", "rotation_error_quaternion", "rotation_error_relative",
    "rotation_error_lie", "translation_error_relative", "rms",
]


def _rotations(X, name):
    """The rotation blocks of transforms ``(..., 4, 4)`` or rotations ``(..., 3, 3)``."""
    X = np.asarray(X, dtype=float)
    if X.ndim < 2 or X.shape[-2:] not in ((4, 4), (3, 3)):
        raise InvalidInputError(
            f"Expected `{name}` to have shape (..., 4, 4) or (..., 3, 3), got {X.shape}")
    return X[..., :3, :3]


def _translations(X, name):
    """The translations of transforms ``(..., 4, 4)``, or translation vectors ``(..., 3)``."""
    X = np.asarray(X, dtype=float)
    if X.ndim >= 2 and X.shape[-2:] == (4, 4):
        return X[..., :3, 3]
    if X.ndim >= 1 and X.shape[-1] == 3:
        return X
    raise InvalidInputError(f"Expected `{name}` to have shape (..., 4, 4) or (..., 3), got {X.shape}")


def _relative(X_est, X_true):
    R_est = _rotations(X_est, "X_est")
    R_true = _rotations(X_true, "X_true")
    return np.swapaxes(R_true, -1, -2) @ R_est


def rotation_error_matrix(X_est, X_true):
    """Matrix rotation error ``|R_true - R_est|_F`` (the review, eq. 67).

    After Tsai & Lenz and Horaud & Dornaika.

    Parameters
    ----------
    X_est, X_true : array_like, shape (..., 4, 4) or (..., 3, 3)
        Estimated and true X (or their rotations); leading axes broadcast.

    Returns
    -------
    ndarray, shape (...)
        Frobenius norm of the difference, in [0, 2 sqrt(2)]; equals
        ``2 sqrt(2) sin(theta / 2)`` for a relative rotation by ``theta``.  The review
        prefers the metrics below: a difference of rotations is not an operation on SO(3).
    """
    D = _rotations(X_true, "X_true") - _rotations(X_est, "X_est")
    return np.sqrt(np.sum(D * D, axis=(-2, -1)))


def rotation_error_quaternion(X_est, X_true):
    """Quaternion rotation error ``|q_true - q_est|`` (the review, eq. 68).

    After Daniilidis and Andreff et al.  ``q`` and ``-q`` are the same rotation, so the
    smaller of ``|q_true - q_est|`` and ``|q_true + q_est|`` is returned: without that
    choice the metric would depend on which of the two a conversion routine happens to
    return.

    Parameters
    ----------
    X_est, X_true : array_like, shape (..., 4, 4) or (..., 3, 3)

    Returns
    -------
    ndarray, shape (...)
        In [0, sqrt(2)]; equals ``2 sin(theta / 4)`` for a relative rotation by ``theta``.
    """
    R_est = _rotations(X_est, "X_est")
    R_true = _rotations(X_true, "X_true")
    R_est, R_true = np.broadcast_arrays(R_est, R_true)
    q_est = geo.quat_from_matrix(R_est)
    q_true = geo.quat_from_matrix(R_true)
    # The nearer of q_est and -q_est; the difference itself, not sqrt(2 - 2 |q1 . q2|),
    # which would cancel to ~1e-8 for small errors.
    sign = np.where(np.sum(q_est * q_true, axis=-1) < 0.0, -1.0, 1.0)
    return np.linalg.norm(q_true - sign[..., None] * q_est, axis=-1)


def rotation_error_relative(X_est, X_true):
    """Relative-rotation error: the size of ``R_true^T R_est`` (the review, eq. 69).

    The review writes ``|R_true^T R_est|``; any matrix norm of a rotation is a constant
    (the Frobenius norm is sqrt(3)), so the meaningful reading, used here, is the size of
    the relative rotation on SO(3): its geodesic angle ``theta``, computed from the trace
    and skew part as ``atan2(|skew|, (trace - 1) / 2)`` (accurate near 0 and pi).

    Parameters
    ----------
    X_est, X_true : array_like, shape (..., 4, 4) or (..., 3, 3)

    Returns
    -------
    ndarray, shape (...)
        Radians, in [0, pi].  Equal to :func:`rotation_error_lie` (a different
        computation of the same angle).
    """
    return geo.rotation_angle(_relative(X_est, X_true))


def rotation_error_lie(X_est, X_true):
    """Lie-algebra rotation error ``|log^vee(R_true^T R_est)|`` (the review, eq. 70).

    After Ackerman & Chirikjian.

    Parameters
    ----------
    X_est, X_true : array_like, shape (..., 4, 4) or (..., 3, 3)

    Returns
    -------
    ndarray, shape (...)
        Radians, in [0, pi]: the norm of the rotation vector of the relative rotation.
    """
    rel = _relative(X_est, X_true)
    return np.linalg.norm(geo.so3_log(rel), axis=-1)


def translation_error_relative(X_est, X_true):
    """Relative translation error ``|t_true - t_est| / |t_true|`` (the review, eq. 71).

    Dividing by ``|t_true|`` makes the error unit-free.

    Parameters
    ----------
    X_est, X_true : array_like, shape (..., 4, 4) or (..., 3)
        Transforms, or their translations; leading axes broadcast.

    Returns
    -------
    ndarray, shape (...)
        Dimensionless.

    Raises
    ------
    InvalidInputError
        When a true translation is zero (the relative error is undefined there; use the
        absolute ``|t_true - t_est|``).
    """
    t_est = _translations(X_est, "X_est")
    t_true = _translations(X_true, "X_true")
    norm_true = np.linalg.norm(t_true, axis=-1)
    if np.any(norm_true == 0):
        first = np.argwhere(np.atleast_1d(norm_true == 0))[0]
        raise InvalidInputError(
            f"X_true{list(first) if norm_true.ndim else ''} has a zero translation: the relative "
            "translation error (eq. 71) is undefined")
    return np.linalg.norm(t_true - t_est, axis=-1) / norm_true


def rms(errors, axis=None):
    """Root mean square over trials, ``sqrt(mean(E^2))`` (the review, eqs. 72-73).

    The "averaged" rotation or translation error of ``N`` trials, after Horaud & Dornaika.

    Parameters
    ----------
    errors : array_like
        Per-trial errors from any function of this module.
    axis : int or tuple of int, optional
        Axes of the trials; all of them by default.

    Returns
    -------
    float or ndarray
    """
    e = np.asarray(errors, dtype=float)
    if e.size == 0:
        raise InvalidInputError("rms of no errors is undefined: `errors` is empty")
    return np.sqrt(np.mean(e * e, axis=axis))
