"""Batched Lie-group geometry: SO(3), SE(3), quaternions and dual quaternions.

Every function here is a plain array kernel, vectorised over any number of leading
(batch) axes, and used by the solvers, the selection and the association packages.

Conventions
-----------
- Arrays are float64.  A batch of rotations is ``(..., 3, 3)``, of rigid transforms
  ``(..., 4, 4)``; a single one is ``(3, 3)`` or ``(4, 4)``.  Binary functions
  broadcast their leading axes like numpy does.
- Rotation matrices act on column vectors: ``p_a = R_b2a @ p_b``.  A transform
  ``T = [[R, t], [0, 1]]`` maps a point from its source frame to its destination
  frame, ``p_a = R p_b + t`` (OpenCV's ``T_gripper2base`` naming).
- Rotation vectors (axis times angle, radians) are ``(..., 3)``.
- Quaternions are scalar-first ``(w, x, y, z)``, ``(..., 4)``; ``q`` and ``-q`` are the
  same rotation, and functions that return a quaternion from a matrix pick ``w >= 0``.
- Vectors of se(3) are ``(..., 6)`` ordered ``[omega, v]`` (rotation first); their
  matrix form is ``[[hat(omega), v], [0, 0]]``, and the adjoint acting on them is
  ``Ad(T) = [[R, 0], [hat(t) R, R]]``.
- Dual quaternions are ``(..., 8)``: ``[real (w, x, y, z), dual (w, x, y, z)]`` with
  ``real`` the rotation quaternion and ``dual = 0.5 * (0, t) * real`` (Hamilton
  product), so composing transforms is multiplying dual quaternions.
- Lengths keep the unit of the input translations; angles are radians except in
  functions whose name ends in ``_deg``.
"""
from __future__ import annotations

import functools
import math

import numpy as np

from .errors import InvalidInputError

__all__ = [
    "hat",
    "vee",
    "so3_exp",
    "so3_log",
    "so3_right_jacobian",
    "so3_right_jacobian_inverse",
    "rotation_angle",
    "se3_exp",
    "se3_log",
    "make_transform",
    "se3_inverse",
    "se3_adjoint",
    "quat_from_matrix",
    "matrix_from_quat",
    "quat_multiply",
    "quat_conjugate",
    "quat_to_rotvec",
    "quat_from_rotvec",
    "dualquat_from_transform",
    "dualquat_from_quat",
    "transform_from_dualquat",
    "dualquat_multiply",
    "dualquat_conjugate",
    "project_to_so3",
    "orthonormality_error",
    "rotation_distance_deg",
    "vec",
    "unvec",
]

# Below this angle (radians) the closed forms of the Rodrigues-type coefficients are
# replaced by their Taylor series through t**6.  The closed forms divide 0 by 0 at
# t = 0 and lose digits to cancellation (t - sin t, 1 - t cot t) for small t; at
# t = 1e-2 the first omitted series term is below 1e-20 relative, so the series is
# exact to rounding on the whole range where it is used.
_SERIES_ANGLE = 1e-2

# so3_log recovers the axis from the skew part sin(t) n while cos(t) > this value,
# and from the symmetric part (1 - cos t) n n^T below it.  The skew part's relative
# error grows like eps / sin(t) towards pi, the symmetric part's like
# eps / (1 - cos t) towards 0; at cos(t) = -1/2 (t = 120 degrees) both are at the
# level of rounding, and the symmetric part is the accurate one from there to pi.
_SYMMETRIC_AXIS_BELOW_COS = -0.5


# ----------------------------------------------------------------------------------
# input checking and scalar coefficient kernels
# ----------------------------------------------------------------------------------
def _as_float_array(x, name, tail):
    """Return ``x`` as float64 with trailing shape ``tail``, or raise with both shapes."""
    a = np.asarray(x, dtype=np.float64)
    k = len(tail)
    if a.ndim < k or a.shape[a.ndim - k:] != tuple(tail):
        expected = ", ".join(["..."] + [str(n) for n in tail])
        raise InvalidInputError(
            f"Expected `{name}` to have shape ({expected}), got {a.shape}."
        )
    return a


def _dot(a, b):
    """Dot product over the last axis, broadcasting the leading ones."""
    return np.einsum("...i,...i->...", a, b)


def _with_series(t, closed, series):
    """``closed(t)``, with ``series(t * t)`` where ``t < _SERIES_ANGLE`` (0/0 or cancellation).

    The series is evaluated only when some ``t`` is that small: most calls have none, and the
    closed form alone is a third of the numpy calls.
    """
    small = t < _SERIES_ANGLE
    if not np.any(small):
        return closed(t)
    return np.where(small, series(t * t), closed(np.where(small, 1.0, t)))


def _sinc(t):
    """``sin(t) / t`` for ``t >= 0``; the series near 0 avoids the 0/0 at t = 0."""
    return _with_series(t, lambda x: np.sin(x) / x,
                        lambda t2: 1.0 - t2 / 6.0 * (1.0 - t2 / 20.0 * (1.0 - t2 / 42.0)))


def _one_minus_cos_over_t2(t):
    """``(1 - cos t) / t**2``.

    Written as ``0.5 * sinc(t/2)**2``, which is the same function without the
    cancellation of ``1 - cos t`` for small ``t``; it inherits sinc's series near 0.
    """
    s = _sinc(0.5 * t)
    return 0.5 * s * s


def _t_minus_sin_over_t3(t):
    """``(t - sin t) / t**3``; near 0 ``t - sin t`` cancels, so the series is used."""
    return _with_series(t, lambda x: (x - np.sin(x)) / x ** 3,
                        lambda t2: 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0
                        - t2 * t2 * t2 / 362880.0)


def _inverse_jacobian_coefficient(t):
    """``D(t) = (1 - (t/2) cot(t/2)) / t**2``, the ``hat(omega)**2`` coefficient of V^-1.

    The half-angle cotangent form stays finite at ``t = pi`` (where ``cot(pi/2) = 0``
    and ``D = 1 / pi**2``), unlike the textbook ``1/t^2 - (1 + cos t)/(2 t sin t)``
    which divides by ``sin t -> 0``.  Near 0 the numerator cancels, so the series is
    used there.
    """
    def closed(x):
        h = 0.5 * x
        return (1.0 - h * np.cos(h) / np.sin(h)) / (x * x)

    return _with_series(t, closed, lambda t2: 1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0
                        + t2 * t2 * t2 / 1209600.0)


def _angle_over_sine(angle, sine):
    """``angle / sine`` where ``sine = sin(angle)`` was measured from the data.

    The measured sine (the norm of a skew part or of a quaternion's vector part) is
    used instead of ``sin(angle)`` so that ``factor * vector`` reproduces the angle
    exactly; near 0 the series ``t / sin t`` avoids the 0/0 at the identity.
    """
    small = angle < _SERIES_ANGLE
    safe = np.where(sine > 0.0, sine, 1.0)
    if not np.any(small):
        return angle / safe
    a2 = angle * angle
    series = 1.0 + a2 / 6.0 + 7.0 * a2 * a2 / 360.0 + 31.0 * a2 * a2 * a2 / 15120.0
    return np.where(small, series, angle / safe)


# ----------------------------------------------------------------------------------
# so(3) and SO(3)
# ----------------------------------------------------------------------------------
def hat(v):
    """Skew-symmetric matrix of a 3-vector: ``hat(v) @ u == cross(v, u)``.

    Parameters
    ----------
    v : array_like, shape (..., 3)
        Vectors (a rotation vector in radians, an angular velocity, a translation).

    Returns
    -------
    ndarray, shape (..., 3, 3)
        ``[[0, -v_z, v_y], [v_z, 0, -v_x], [-v_y, v_x, 0]]``.
    """
    v = _as_float_array(v, "v", (3,))
    # [x, y, z, -x, -y, -z, 0] per vector, then one gather of the nine entries (a handful of
    # numpy calls instead of a dozen stacks: small batches are the common case)
    parts = np.empty(v.shape[:-1] + (7,))
    parts[..., :3] = v
    np.negative(v, out=parts[..., 3:6])
    parts[..., 6] = 0.0
    return parts.take(_HAT_ENTRIES, axis=-1).reshape(v.shape[:-1] + (3, 3))


# Row-major entries of hat(v) in [x, y, z, -x, -y, -z, 0]
_HAT_ENTRIES = np.array([6, 5, 1, 2, 6, 3, 4, 0, 6])


def vee(S):
    """Inverse of :func:`hat`: the 3-vector of a skew-symmetric matrix.

    Parameters
    ----------
    S : array_like, shape (..., 3, 3)
        Skew-symmetric matrices.

    Returns
    -------
    ndarray, shape (..., 3)
        ``(S[2, 1], S[0, 2], S[1, 0])``.  Only these three entries are read; for a
        matrix that is not exactly skew, pass ``(S - S^T) / 2`` to use both halves.
    """
    S = _as_float_array(S, "S", (3, 3))
    return np.stack([S[..., 2, 1], S[..., 0, 2], S[..., 1, 0]], axis=-1)


def so3_exp(rotvec):
    """Rotation matrix of a rotation vector (Rodrigues' formula).

    Parameters
    ----------
    rotvec : array_like, shape (..., 3)
        Rotation vectors ``theta * n`` (radians, unit axis ``n``); any angle is
        accepted, including 0 and angles beyond pi.

    Returns
    -------
    ndarray, shape (..., 3, 3)
        ``R = cos(t) I + (sin t / t) hat(w) + ((1 - cos t) / t^2) w w^T``, with the
        coefficients taken from their Taylor series below 1e-2 rad so that tiny
        angles keep full relative precision and ``so3_exp(0)`` is exactly ``I``.
    """
    w = _as_float_array(rotvec, "rotvec", (3,))
    theta = np.sqrt(_dot(w, w))
    a = _sinc(theta)[..., None, None]
    b = _one_minus_cos_over_t2(theta)[..., None, None]
    c = np.cos(theta)[..., None, None]
    return c * np.eye(3) + a * hat(w) + b * (w[..., :, None] * w[..., None, :])


def _skew_vector(R):
    """``vee((R - R^T) / 2)``, which is ``sin(t) n`` for a rotation."""
    return 0.5 * np.stack(
        [R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]],
        axis=-1,
    )


def _angle_from_parts(R, skew):
    """Rotation angle in [0, pi] from ``|sin t|`` (skew part) and ``cos t`` (trace).

    ``arccos((trace - 1) / 2)`` alone has an infinite derivative at 0 and pi, so an
    error of eps in the trace becomes an angle error of sqrt(eps) ~ 1e-8 there; the
    two-argument arctangent keeps the error at eps over the whole range.
    """
    sin_t = np.sqrt(_dot(skew, skew))
    cos_t = 0.5 * (np.trace(R, axis1=-2, axis2=-1) - 1.0)
    return np.arctan2(sin_t, cos_t), sin_t, cos_t


def so3_log(R):
    """Rotation vector of a rotation matrix (inverse of :func:`so3_exp`).

    Parameters
    ----------
    R : array_like, shape (..., 3, 3)
        Rotation matrices.  They are trusted to be orthonormal with det +1 (see
        :func:`orthonormality_error` and :func:`project_to_so3`).

    Returns
    -------
    ndarray, shape (..., 3)
        Rotation vectors ``theta * n`` with ``theta`` in [0, pi] (radians).  At
        exactly pi, ``n`` and ``-n`` are the same rotation; the sign returned is the
        one the (rounding-level) skew part points to, or the one with a positive
        component on the dominant axis when the skew part is exactly zero.

    Notes
    -----
    The angle is ``atan2(|skew|, (trace - 1)/2)``.  The axis comes from the skew part
    ``(R - R^T)/2 = sin(t) hat(n)`` while ``cos t > -1/2``; towards pi that part
    vanishes and so do its significant digits, so beyond 120 degrees the axis is read
    from the symmetric part ``(R + R^T)/2 - cos(t) I = (1 - cos t) n n^T``: its column
    with the largest diagonal is ``(1 - cos t) n_k n`` with ``n_k^2 >= 1/3``, so it
    never cancels, and the skew part only decides the sign.
    """
    R = _as_float_array(R, "R", (3, 3))
    batch = R.shape[:-2]
    R = R.reshape(-1, 3, 3)
    skew = _skew_vector(R)
    theta, sin_t, cos_t = _angle_from_parts(R, skew)
    rotvec = _angle_over_sine(theta, sin_t)[:, None] * skew

    near_pi = cos_t < _SYMMETRIC_AXIS_BELOW_COS
    if np.any(near_pi):
        Rp = R[near_pi]
        sym = 0.5 * (Rp + np.swapaxes(Rp, -1, -2))
        outer = sym - cos_t[near_pi][:, None, None] * np.eye(3)
        diag = np.diagonal(outer, axis1=-2, axis2=-1)
        k = np.argmax(diag, axis=-1)
        column = np.take_along_axis(outer, k[:, None, None], axis=-1)[..., 0]
        axis = column / np.linalg.norm(column, axis=-1, keepdims=True)
        # The skew part is sin(t) n with sin(t) > 0 on (0, pi): it fixes the sign of
        # the axis even when it is too small to give the axis itself.  Where it is
        # exactly zero (t = pi), +n and -n are the same rotation and either is right.
        sign = np.where(_dot(axis, skew[near_pi]) < 0.0, -1.0, 1.0)
        rotvec[near_pi] = (sign * theta[near_pi])[:, None] * axis
    return rotvec.reshape(batch + (3,))


def so3_right_jacobian(rotvec):
    """Right Jacobians of SO(3) at rotation vectors.

    ``J_r(omega)`` maps an increment of the rotation vector to the rotation it adds on the
    right: ``so3_exp(omega + d) ~= so3_exp(omega) @ so3_exp(J_r(omega) @ d)`` to first order
    in ``d``.  (The left Jacobian, for increments on the left, is ``J_r(-omega)``; it is the
    ``V`` of :func:`se3_exp`.)

    Parameters
    ----------
    rotvec : array_like, shape (..., 3)
        Rotation vectors ``omega`` (radians), any angle.

    Returns
    -------
    ndarray, shape (..., 3, 3)
        ``I - ((1 - cos t) / t^2) hat(omega) + ((t - sin t) / t^3) hat(omega)^2``,
        ``t = |omega|``, with the coefficients taken from their Taylor series below 1e-2 rad
        (the closed forms divide 0 by 0 at the identity, where ``J_r = I``).  It is
        invertible except at ``t = 2 pi k``, ``k >= 1``.
    """
    w = _as_float_array(rotvec, "rotvec", (3,))
    theta = np.sqrt(_dot(w, w))
    a = _one_minus_cos_over_t2(theta)[..., None, None]
    b = _t_minus_sin_over_t3(theta)[..., None, None]
    W = hat(w)
    return np.eye(3) - a * W + b * (W @ W)


def so3_right_jacobian_inverse(rotvec):
    """Inverses of :func:`so3_right_jacobian`, in closed form.

    ``J_r(omega)^-1`` maps a rotation added on the right to the increment of the rotation
    vector: ``so3_log(so3_exp(omega) @ so3_exp(d)) ~= omega + J_r(omega)^-1 @ d`` to first
    order in ``d`` (for ``|omega| < pi``, where ``so3_log`` is smooth).

    Parameters
    ----------
    rotvec : array_like, shape (..., 3)
        Rotation vectors ``omega`` (radians) with angles up to and including pi.

    Returns
    -------
    ndarray, shape (..., 3, 3)
        ``I + hat(omega) / 2 + D hat(omega)^2`` with ``D = (1 - (t/2) cot(t/2)) / t^2``,
        ``t = |omega|`` (the coefficient of :func:`se3_log`'s ``V^-1``, with its series
        below 1e-2 rad, finite at pi).
    """
    w = _as_float_array(rotvec, "rotvec", (3,))
    theta = np.sqrt(_dot(w, w))
    d = _inverse_jacobian_coefficient(theta)[..., None, None]
    W = hat(w)
    return np.eye(3) + 0.5 * W + d * (W @ W)


def rotation_angle(R):
    """Geodesic rotation angle of rotation matrices.

    Parameters
    ----------
    R : array_like, shape (..., 3, 3)
        Rotation matrices.

    Returns
    -------
    ndarray, shape (...)
        Angles in [0, pi] radians, computed as ``atan2(|skew(R)|, (trace - 1) / 2)``,
        which is accurate to rounding near 0 and near pi where ``arccos`` is not.
    """
    R = _as_float_array(R, "R", (3, 3))
    theta, _, _ = _angle_from_parts(R, _skew_vector(R))
    return theta


def rotation_distance_deg(R1, R2):
    """Geodesic distance between rotations, in degrees.

    Parameters
    ----------
    R1, R2 : array_like, shape (..., 3, 3)
        Rotation matrices; leading axes broadcast.

    Returns
    -------
    ndarray, shape (...)
        The angle of ``R1^T R2`` in [0, 180] degrees.  It is symmetric and invariant
        under ``R1, R2 -> Q R1 P, Q R2 P`` for rotations ``Q, P``.
    """
    R1 = _as_float_array(R1, "R1", (3, 3))
    R2 = _as_float_array(R2, "R2", (3, 3))
    return np.degrees(rotation_angle(np.swapaxes(R1, -1, -2) @ R2))


def project_to_so3(M):
    """Nearest rotation matrix in the Frobenius norm.

    Parameters
    ----------
    M : array_like, shape (..., 3, 3)
        Any real matrices (a noisy rotation, a least-squares estimate).

    Returns
    -------
    ndarray, shape (..., 3, 3)
        ``U diag(1, 1, d) V^T`` from the SVD ``M = U S V^T`` with
        ``d = det(U V^T)``, so the result is a proper rotation (det +1).  When ``M``
        has det < 0 the nearest orthogonal matrix would be a reflection; flipping the
        singular vector of the smallest singular value is the cheapest way back to
        det +1, which makes the result the nearest rotation.
    """
    M = _as_float_array(M, "M", (3, 3))
    U, _, Vt = np.linalg.svd(M)
    d = np.sign(np.linalg.det(U @ Vt))
    # det(U V^T) is +-1 up to rounding; sign() of an exact 0 cannot happen for
    # orthogonal factors, but guard anyway so a degenerate input never yields 0.
    d = np.where(d == 0.0, 1.0, d)
    U = U.copy()
    U[..., :, -1] *= d[..., None]
    return U @ Vt


def orthonormality_error(R):
    """Largest entry of ``|R R^T - I|``: how far matrices are from orthogonal.

    Parameters
    ----------
    R : array_like, shape (..., 3, 3)
        Matrices to check.

    Returns
    -------
    ndarray, shape (...)
        ``max_ij |(R R^T - I)_ij|`` (dimensionless); about 1e-16 for rotations built
        in float64.  The determinant is not checked: reflections score 0 here.  NaN or
        inf for matrices with non-finite entries, and for entries so large that
        ``R R^T`` overflows (silently): test with ``not err <= tol``, which refuses
        them too.

    Notes
    -----
    Input validation (:mod:`axxb_cv._validation`) checks rotations with it.  Below 64
    matrices it is one stacked product ``R R^T``; from 64 on, the six distinct entries of
    ``R R^T`` as products of rows, which is faster there (stacked 3x3 products have a fixed
    cost per matrix; ``benchmarks/README.md``).
    """
    R = _as_float_array(R, "R", (3, 3))
    if R.ndim != 3:
        batch = R.shape[:-2]
        return orthonormality_error(R.reshape((-1, 3, 3))).reshape(batch)[()]
    k = len(R)
    if k < _STACKED_PRODUCTS_BELOW:
        with np.errstate(over="ignore", invalid="ignore"):
            G = R @ R.transpose(0, 2, 1)
        G -= _I3
        return np.abs(G.reshape(k, 9)).max(axis=1)
    # (einsum, unlike matmul, does not warn when the products overflow)
    r0, r1, r2 = R[:, 0], R[:, 1], R[:, 2]
    err = np.abs(_rows_dot(r0, r0) - 1.0)
    np.maximum(err, np.abs(_rows_dot(r1, r1) - 1.0), out=err)
    np.maximum(err, np.abs(_rows_dot(r2, r2) - 1.0), out=err)
    np.maximum(err, np.abs(_rows_dot(r0, r1)), out=err)
    np.maximum(err, np.abs(_rows_dot(r0, r2)), out=err)
    np.maximum(err, np.abs(_rows_dot(r1, r2)), out=err)
    return err


# Below this many matrices one stacked product (``R R^T``) is cheaper than the six row
# products (fewer numpy calls); above it the row products are (3.4 ms for 10,000 matrices
# against 0.5 ms, measured).
_STACKED_PRODUCTS_BELOW = 64
_I3 = np.eye(3)


def _rows_dot(p, q):
    """Dot products of the rows of two ``(k, 3)`` arrays."""
    return np.einsum("ij,ij->i", p, q)


# ----------------------------------------------------------------------------------
# the column-stacking vec of 3x3 matrices
# ----------------------------------------------------------------------------------
def vec(M):
    """Column-stacking ``vec`` of 3x3 matrices (the review's eq. 29).

    Parameters
    ----------
    M : array_like, shape (..., 3, 3)
        Matrices (rotations, or any 3x3 blocks).

    Returns
    -------
    ndarray, shape (..., 9)
        ``vec(M)[3 j + i] = M[i, j]``: the columns of ``M`` one after the other.  Under this
        convention ``vec(P M Q) = (Q^T (x) P) vec(M)`` (``(x)`` the Kronecker product), the
        one every Kronecker-product form of ``A X = X B`` uses, so that their states and
        null vectors are read the same way.
    """
    M = _as_float_array(M, "M", (3, 3))
    return np.swapaxes(M, -1, -2).reshape(M.shape[:-2] + (9,))


def unvec(v):
    """Inverse of :func:`vec`: the 3x3 matrices whose columns are stacked in ``v``.

    Parameters
    ----------
    v : array_like, shape (..., 9)
        Column-stacked matrices.

    Returns
    -------
    ndarray, shape (..., 3, 3)
        ``M`` with ``M[i, j] = v[3 j + i]``.
    """
    v = _as_float_array(v, "v", (9,))
    return np.swapaxes(v.reshape(v.shape[:-1] + (3, 3)), -1, -2)


# ----------------------------------------------------------------------------------
# SE(3)
# ----------------------------------------------------------------------------------
def make_transform(R, t):
    """Rigid transforms ``[[R, t], [0, 1]]`` from rotations and translations.

    Parameters
    ----------
    R : array_like, shape (..., 3, 3)
        Rotation from the source frame to the destination frame.
    t : array_like, shape (..., 3)
        Origin of the source frame in destination coordinates (any length unit).
        Leading axes of ``R`` and ``t`` broadcast.

    Returns
    -------
    ndarray, shape (..., 4, 4)
    """
    R = _as_float_array(R, "R", (3, 3))
    t = _as_float_array(t, "t", (3,))
    batch = R.shape[:-2]
    if batch != t.shape[:-1]:
        batch = np.broadcast_shapes(batch, t.shape[:-1])
    T = np.zeros(batch + (4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = t
    T[..., 3, 3] = 1.0
    return T


def se3_inverse(T):
    """Inverse of rigid transforms, ``[[R^T, -R^T t], [0, 1]]``.

    Parameters
    ----------
    T : array_like, shape (..., 4, 4)
        Rigid transforms ``a2b``; the rotation block is trusted to be orthonormal.

    Returns
    -------
    ndarray, shape (..., 4, 4)
        The transforms ``b2a``.  Exact transpose algebra, no general matrix inverse.
    """
    T = _as_float_array(T, "T", (4, 4))
    Rt = np.swapaxes(T[..., :3, :3], -1, -2)
    t = T[..., :3, 3]
    return make_transform(Rt, -np.einsum("...ij,...j->...i", Rt, t))


def se3_adjoint(T):
    """Adjoint matrices of rigid transforms, acting on se(3) vectors ``[omega, v]``.

    Parameters
    ----------
    T : array_like, shape (..., 4, 4)
        Rigid transforms.

    Returns
    -------
    ndarray, shape (..., 6, 6)
        ``Ad(T) = [[R, 0], [hat(t) R, R]]``, so that
        ``Ad(T) xi`` is the vector of ``T hat(xi) T^-1`` and
        ``se3_exp(Ad(T) xi) = T se3_exp(xi) T^-1``.
    """
    T = _as_float_array(T, "T", (4, 4))
    R = T[..., :3, :3]
    Ad = np.zeros(T.shape[:-2] + (6, 6))
    Ad[..., :3, :3] = R
    Ad[..., 3:, 3:] = R
    Ad[..., 3:, :3] = hat(T[..., :3, 3]) @ R
    return Ad


def se3_exp(xi):
    """Rigid transforms of se(3) vectors (the group exponential).

    Parameters
    ----------
    xi : array_like, shape (..., 6)
        Twists ``[omega, v]``: ``omega`` a rotation vector (radians), ``v`` in the
        length unit of the translations.

    Returns
    -------
    ndarray, shape (..., 4, 4)
        ``[[so3_exp(omega), V v], [0, 1]]`` with the SO(3) left Jacobian
        ``V = (sin t / t) I + ((1 - cos t) / t^2) hat(omega)
        + ((t - sin t) / t^3) omega omega^T``, ``t = |omega|``; the coefficients
        switch to their Taylor series below 1e-2 rad, so a pure translation gives
        ``t = v`` exactly.
    """
    xi = _as_float_array(xi, "xi", (6,))
    w = xi[..., :3]
    v = xi[..., 3:]
    theta = np.sqrt(_dot(w, w))
    a = _sinc(theta)[..., None]
    b = _one_minus_cos_over_t2(theta)[..., None]
    c = _t_minus_sin_over_t3(theta)[..., None]
    t = a * v + b * np.cross(w, v) + c * w * _dot(w, v)[..., None]
    return make_transform(so3_exp(w), t)


def se3_log(T):
    """se(3) vectors of rigid transforms (inverse of :func:`se3_exp`).

    Parameters
    ----------
    T : array_like, shape (..., 4, 4)
        Rigid transforms; the rotation block is trusted to be a rotation.

    Returns
    -------
    ndarray, shape (..., 6)
        ``[omega, v]`` with ``omega = so3_log(R)`` (angle in [0, pi]) and
        ``v = V^-1 t``, ``V^-1 = I - hat(omega)/2 + D hat(omega)^2`` with
        ``D = (1 - (t/2) cot(t/2)) / t^2``, which is finite up to and including pi.
        At exactly pi, ``omega`` and ``-omega`` give different ``v`` for the same
        ``T``; both satisfy ``se3_exp(se3_log(T)) == T``.
    """
    T = _as_float_array(T, "T", (4, 4))
    w = so3_log(T[..., :3, :3])
    t = T[..., :3, 3]
    theta = np.sqrt(_dot(w, w))
    d = _inverse_jacobian_coefficient(theta)[..., None]
    wxt = np.cross(w, t)
    v = t - 0.5 * wxt + d * np.cross(w, wxt)
    return np.concatenate([w, v], axis=-1)


# ----------------------------------------------------------------------------------
# quaternions (w, x, y, z)
# ----------------------------------------------------------------------------------
def _normalized(q):
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def quat_from_matrix(R):
    """Unit quaternions of rotation matrices (Shepperd's method).

    Parameters
    ----------
    R : array_like, shape (..., 3, 3)
        Rotation matrices.

    Returns
    -------
    ndarray, shape (..., 4)
        Scalar-first unit quaternions ``(w, x, y, z)`` with ``w >= 0`` (the
        canonical one of the pair ``q, -q``).

    Notes
    -----
    The symmetric matrix ``K = 4 q q^T`` has entries that are sums and differences of
    entries of ``R`` (``K_00 = 1 + trace``, ``K_01 = R_21 - R_12``, ...).  Taking
    the row with the largest diagonal ``4 q_k^2`` (Shepperd, 1978) divides by a
    number at least 1/4 of ``|q|^2``; taking always ``w`` would cancel for
    rotations near pi, where ``1 + trace -> 0``.  The row is normalised, which also
    absorbs small departures of ``R`` from orthonormality.  ``K`` is one matrix
    product of the flattened ``R`` with a constant (sixteen stacked expressions cost
    five times as much for the few rotations of a recording).
    """
    R = _as_float_array(R, "R", (3, 3))
    batch = R.shape[:-2]
    k = math.prod(batch)
    K = R.reshape(k, 9).dot(_SHEPPERD)
    K += _SHEPPERD_ONE
    # Row argmax of each diagonal (entries 0, 5, 10, 15 of the flattened 4x4), taken from
    # the (4 k, 4) rows by one flat index: fancy indexing on two axes costs twice as much.
    index = K[:, ::5].argmax(axis=1)
    index += _row_offsets(k) if k <= 256 else np.arange(0, 4 * k, 4)
    row = K.reshape(4 * k, 4).take(index, axis=0)
    # |row|, with the sign that makes w >= 0
    norm = np.sqrt((row * row).sum(axis=1))
    np.copysign(norm, row[:, 0], out=norm)
    row /= norm[:, None]
    return row.reshape(batch + (4,))


def _shepperd_tables():
    """``P (9, 16)`` and ``c (16,)`` with ``K = vec(R) P + c`` (``vec`` row-major here)."""
    P = np.zeros((9, 4, 4))
    c = np.eye(4)
    r = {(a, b): 3 * a + b for a in range(3) for b in range(3)}
    for k, signs in enumerate([(1, 1, 1), (1, -1, -1), (-1, 1, -1), (-1, -1, 1)]):
        for a, sign in enumerate(signs):
            P[r[a, a], k, k] = sign
    for (k, l), (plus, minus) in {(0, 1): ((2, 1), (1, 2)), (0, 2): ((0, 2), (2, 0)),
                                  (0, 3): ((1, 0), (0, 1))}.items():
        P[r[plus], k, l] = P[r[plus], l, k] = 1.0
        P[r[minus], k, l] = P[r[minus], l, k] = -1.0
    for (k, l), (a, b) in {(1, 2): ((0, 1), (1, 0)), (1, 3): ((0, 2), (2, 0)),
                           (2, 3): ((1, 2), (2, 1))}.items():
        P[r[a], k, l] = P[r[a], l, k] = 1.0
        P[r[b], k, l] = P[r[b], l, k] = 1.0
    P, c = P.reshape(9, 16), c.reshape(16)
    P.flags.writeable = c.flags.writeable = False
    return P, c


_SHEPPERD, _SHEPPERD_ONE = _shepperd_tables()


@functools.lru_cache(maxsize=64)
def _row_offsets(k: int) -> np.ndarray:
    """``4 i`` for ``i < k``: the first flat row of each 4x4 block (read-only; for small k)."""
    offsets = np.arange(0, 4 * k, 4)
    offsets.flags.writeable = False
    return offsets


def matrix_from_quat(q):
    """Rotation matrices of quaternions.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Scalar-first quaternions ``(w, x, y, z)``, any non-zero norm; ``q`` and ``-q``
        give the same matrix.

    Returns
    -------
    ndarray, shape (..., 3, 3)
        ``I + s (w hat(v) + hat(v)^2)`` with ``v = (x, y, z)`` and ``s = 2 / |q|^2``,
        which normalises ``q``.

    Notes
    -----
    One quaternion (a list of four floats or a float64 array ``(4,)``, what the
    closed-form solvers end with) is computed in Python floats, with the same
    arithmetic as the batch: for it the stacked expressions cost six times as much.
    """
    kind = type(q)
    if kind is np.ndarray and q.shape == (4,) and q.dtype == np.float64:
        one = q.tolist()
    elif kind is list and len(q) == 4 and all(type(c) is float for c in q):
        one = q
    else:
        one = None
    if one is not None:
        w, x, y, z = one
        n2 = w * w + x * x + y * y + z * z
        if 0.0 < n2 < math.inf:  # (else the batched path's NaN)
            s = 2.0 / n2
            return np.array([
                [1.0 - s * (y * y + z * z), s * (x * y - w * z), s * (x * z + w * y)],
                [s * (x * y + w * z), 1.0 - s * (x * x + z * z), s * (y * z - w * x)],
                [s * (x * z - w * y), s * (y * z + w * x), 1.0 - s * (x * x + y * y)]])
    q = _as_float_array(q, "q", (4,))
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    s = 2.0 / (w * w + x * x + y * y + z * z)
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    rows = (
        np.stack([1.0 - s * (yy + zz), s * (xy - wz), s * (xz + wy)], axis=-1),
        np.stack([s * (xy + wz), 1.0 - s * (xx + zz), s * (yz - wx)], axis=-1),
        np.stack([s * (xz - wy), s * (yz + wx), 1.0 - s * (xx + yy)], axis=-1),
    )
    return np.stack(rows, axis=-2)


def quat_multiply(p, q):
    """Hamilton product ``p * q``.

    Parameters
    ----------
    p, q : array_like, shape (..., 4)
        Scalar-first quaternions; leading axes broadcast.

    Returns
    -------
    ndarray, shape (..., 4)
        ``(pw qw - pv.qv, pw qv + qw pv + pv x qv)``; for unit quaternions
        ``matrix_from_quat(p * q) == matrix_from_quat(p) @ matrix_from_quat(q)``.
    """
    p = _as_float_array(p, "p", (4,))
    q = _as_float_array(q, "q", (4,))
    pw, pv = p[..., :1], p[..., 1:]
    qw, qv = q[..., :1], q[..., 1:]
    pv, qv = np.broadcast_arrays(pv, qv)
    w = pw * qw - _dot(pv, qv)[..., None]
    v = pw * qv + qw * pv + np.cross(pv, qv)
    return np.concatenate([w, v], axis=-1)


# (0, t) q / 2 = (t (x) q) @ _HALF_PURE_PRODUCT for the (12,) outer product t (x) q of t (3,)
# and q (4,): the coefficients of quat_multiply with a pure first factor, halved.
_HALF_PURE_PRODUCT = 0.5 * quat_multiply(np.eye(4)[1:, None, :], np.eye(4)[None, :, :])
_HALF_PURE_PRODUCT = _HALF_PURE_PRODUCT.reshape(12, 4)
_HALF_PURE_PRODUCT.flags.writeable = False


def quat_conjugate(q):
    """Quaternion conjugate ``(w, -x, -y, -z)``; the inverse of a unit quaternion.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Scalar-first quaternions.

    Returns
    -------
    ndarray, shape (..., 4)
    """
    q = _as_float_array(q, "q", (4,))
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_to_rotvec(q):
    """Rotation vectors of quaternions.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Scalar-first quaternions, any non-zero norm (normalised first).

    Returns
    -------
    ndarray, shape (..., 3)
        ``theta * n`` with ``theta = 2 atan2(|v|, w)`` in [0, pi] radians, after
        choosing the sign of ``q`` with ``w >= 0`` (the shorter of the two rotations
        ``q`` and ``-q`` describe).  The series of ``t / sin t`` near 0 keeps tiny
        angles exact.
    """
    q = _normalized(_as_float_array(q, "q", (4,)))
    q = np.where(q[..., :1] < 0.0, -q, q)
    v = q[..., 1:]
    s = np.sqrt(_dot(v, v))
    half = np.arctan2(s, q[..., 0])
    return (2.0 * _angle_over_sine(half, s))[..., None] * v


def quat_from_rotvec(rotvec):
    """Unit quaternions of rotation vectors.

    Parameters
    ----------
    rotvec : array_like, shape (..., 3)
        Rotation vectors ``theta * n`` (radians), any angle.

    Returns
    -------
    ndarray, shape (..., 4)
        ``(cos(t/2), sin(t/2) n)``, scalar-first.  No sign is imposed: angles beyond
        pi give ``w < 0``, which is the same rotation as ``-q``.
    """
    w = _as_float_array(rotvec, "rotvec", (3,))
    theta = np.sqrt(_dot(w, w))
    half = 0.5 * theta
    # sin(t/2) / t = sinc(t/2) / 2, which uses the series near 0 instead of 0/0.
    scale = 0.5 * _sinc(half)
    return np.concatenate([np.cos(half)[..., None], scale[..., None] * w], axis=-1)


# ----------------------------------------------------------------------------------
# dual quaternions [real (w, x, y, z), dual (w, x, y, z)]
# ----------------------------------------------------------------------------------
def dualquat_from_transform(T):
    """Unit dual quaternions of rigid transforms.

    Parameters
    ----------
    T : array_like, shape (..., 4, 4)
        Rigid transforms ``[[R, t], [0, 1]]``.

    Returns
    -------
    ndarray, shape (..., 8)
        ``[r, d]`` with ``r = quat_from_matrix(R)`` (so ``r_w >= 0``) and
        ``d = 0.5 * (0, t) * r`` (Hamilton product), which satisfies ``r . d = 0``:
        :func:`dualquat_from_quat` of ``r`` and ``t``.
    """
    T = _as_float_array(T, "T", (4, 4))
    return dualquat_from_quat(quat_from_matrix(T[..., :3, :3]), T[..., :3, 3])


def dualquat_from_quat(q, t):
    """Dual quaternions of rigid transforms given by rotation quaternions and translations.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Scalar-first quaternions of the rotations (unit for a unit dual quaternion).
    t : array_like, shape (..., 3)
        Translations.  Leading axes of ``q`` and ``t`` broadcast.

    Returns
    -------
    ndarray, shape (..., 8)
        ``[q, 0.5 * (0, t) * q]`` (Hamilton product): the dual quaternion of
        ``[[matrix_from_quat(q), t], [0, 1]]``, with the sign of ``q``.

    Notes
    -----
    The dual part is one matrix product of the outer products ``t_a q_b`` with the
    constant coefficients of the product: the stacked product of :func:`quat_multiply`
    costs several times more for the few poses of a recording.
    """
    q = _as_float_array(q, "q", (4,))
    t = _as_float_array(t, "t", (3,))
    batch = q.shape[:-1]
    if t.shape[:-1] != batch:
        batch = np.broadcast_shapes(batch, t.shape[:-1])
        q = np.broadcast_to(q, batch + (4,))
        t = np.broadcast_to(t, batch + (3,))
    n = math.prod(batch)
    q = q.reshape(n, 4)
    d = np.empty((n, 8))
    d[:, :4] = q
    np.matmul((t.reshape(n, 3, 1) * q[:, None, :]).reshape(n, 12), _HALF_PURE_PRODUCT,
              out=d[:, 4:])
    return d.reshape(batch + (8,))


def transform_from_dualquat(dq):
    """Rigid transforms of dual quaternions.

    Parameters
    ----------
    dq : array_like, shape (..., 8)
        ``[real, dual]`` dual quaternions, not necessarily of unit norm (the output
        of a least-squares solver, say).

    Returns
    -------
    ndarray, shape (..., 4, 4)
        The transform of the nearest unit dual quaternion: ``real`` and ``dual`` are
        divided by ``|real|``, and the component of ``dual`` along ``real`` (which a
        unit dual quaternion does not have, ``real . dual = 0``) is removed; then
        ``R = matrix_from_quat(real)`` and ``(0, t) = 2 dual * conj(real)``.
    """
    dq = _as_float_array(dq, "dq", (8,))
    norm = np.linalg.norm(dq[..., :4], axis=-1, keepdims=True)
    r = dq[..., :4] / norm
    d = dq[..., 4:] / norm
    d = d - _dot(r, d)[..., None] * r
    t = 2.0 * quat_multiply(d, quat_conjugate(r))[..., 1:]
    return make_transform(matrix_from_quat(r), t)


def dualquat_multiply(a, b):
    """Dual quaternion product ``a * b = (a_r b_r, a_r b_d + a_d b_r)``.

    Parameters
    ----------
    a, b : array_like, shape (..., 8)
        ``[real, dual]`` dual quaternions; leading axes broadcast.

    Returns
    -------
    ndarray, shape (..., 8)
        For unit dual quaternions of transforms ``Ta`` and ``Tb``, the dual
        quaternion of ``Ta @ Tb``.
    """
    a = _as_float_array(a, "a", (8,))
    b = _as_float_array(b, "b", (8,))
    ar, ad = a[..., :4], a[..., 4:]
    br, bd = b[..., :4], b[..., 4:]
    real = quat_multiply(ar, br)
    dual = quat_multiply(ar, bd) + quat_multiply(ad, br)
    return np.concatenate([real, dual], axis=-1)


def dualquat_conjugate(dq):
    """Quaternion conjugate of both parts: the inverse of a unit dual quaternion.

    Parameters
    ----------
    dq : array_like, shape (..., 8)
        ``[real, dual]`` dual quaternions.

    Returns
    -------
    ndarray, shape (..., 8)
        ``[conj(real), conj(dual)]``; for the dual quaternion of ``T`` this is the
        dual quaternion of ``T^-1`` (up to the overall sign).
    """
    dq = _as_float_array(dq, "dq", (8,))
    return dq * np.array([1.0, -1.0, -1.0, -1.0, 1.0, -1.0, -1.0, -1.0])
