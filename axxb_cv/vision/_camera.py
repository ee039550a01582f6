"""OpenCV's pinhole camera with radial-tangential distortion, vectorised over views and points.

The refinement evaluates the projection of every corner of every view many times per
iteration; ``cv2.projectPoints`` takes one pose per call, so the model is written here over
stacked poses.  It is OpenCV's model (``cv2.projectPoints``) with up to eight distortion
coefficients ``(k1, k2, p1, p2, k3, k4, k5, k6)``:

    x' = x / z,  y' = y / z,  r^2 = x'^2 + y'^2
    radial = (1 + k1 r^2 + k2 r^4 + k3 r^6) / (1 + k4 r^2 + k5 r^4 + k6 r^6)
    x'' = x' radial + 2 p1 x' y' + p2 (r^2 + 2 x'^2)
    y'' = y' radial + p1 (r^2 + 2 y'^2) + 2 p2 x' y'
    u = fx x'' + cx,  v = fy y'' + cy

(pixel coordinates with the origin at the centre of the top-left pixel, as OpenCV).
"""
from __future__ import annotations

import numpy as np

from ..errors import InvalidInputError

__all__ = ["N_DISTORTION", "distortion8", "project"]

#: Distortion coefficients the model carries (OpenCV's rational model without the thin-prism
#: and tilt terms).
N_DISTORTION = 8


def distortion8(dist_coeffs) -> np.ndarray:
    """OpenCV distortion coefficients (0, 4, 5 or 8 of them) as the model's 8, zero-padded.

    Raises
    ------
    InvalidInputError
        For another count, or thin-prism / tilt terms (12 or 14 coefficients) that are not
        all zero.
    """
    d = np.zeros(0) if dist_coeffs is None else np.asarray(dist_coeffs, dtype=float).ravel()
    if d.size in (12, 14) and not np.any(d[8:]):
        d = d[:8]
    if d.size not in (0, 4, 5, 8):
        raise InvalidInputError(
            f"dist_coeffs: expected 0, 4, 5 or 8 OpenCV distortion coefficients "
            f"(k1, k2, p1, p2[, k3[, k4, k5, k6]]), got {d.size}"
            + (" with thin-prism or tilt terms, which this camera model does not carry"
               if d.size in (12, 14) else ""))
    if not np.all(np.isfinite(d)):
        raise InvalidInputError(f"dist_coeffs is not finite: {d.tolist()}")
    out = np.zeros(N_DISTORTION)
    out[:d.size] = d
    return out


def project(points_cam: np.ndarray, fx: float, fy: float, cx: float, cy: float,
            dist: np.ndarray) -> np.ndarray:
    """Pixels of camera-frame points, OpenCV's model (module notes).

    Parameters
    ----------
    points_cam : ndarray, shape (..., 3)
        Points in the camera frame (any length unit; ``z > 0`` in front of the camera).
    fx, fy, cx, cy : float
        Focal lengths and principal point, pixels.
    dist : ndarray, shape (8,)
        ``(k1, k2, p1, p2, k3, k4, k5, k6)`` (:func:`distortion8`).

    Returns
    -------
    ndarray, shape (..., 2)
        ``(u, v)`` pixels.
    """
    z = points_cam[..., 2]
    x = points_cam[..., 0] / z
    y = points_cam[..., 1] / z
    k1, k2, p1, p2, k3, k4, k5, k6 = dist
    r2 = x * x + y * y
    radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    if k4 or k5 or k6:
        radial = radial / (1 + r2 * (k4 + r2 * (k5 + r2 * k6)))
    xy2 = 2 * x * y
    xd = x * radial + p1 * xy2 + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + p2 * xy2
    return np.stack([fx * xd + cx, fy * yd + cy], axis=-1)
