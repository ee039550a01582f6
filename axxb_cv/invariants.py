"""Screw invariants of rigid motions: what ``A = X B X^-1`` cannot change.

By Chasles' theorem every rigid motion ``T = [[R, t], [0, 1]]`` is a screw: a rotation by an
angle ``theta`` about a line (the screw axis, direction ``n``) combined with a translation
``d`` along that line.  Conjugating by any rigid ``X`` moves the line (``n_A = R_X n_B``) but
keeps ``theta`` and ``d``; so for the motions of a hand-eye recording, ``A_k X = X B_k``,

    theta(A_k) = theta(B_k)   and   d(A_k) = d(B_k)

whatever X is.  These are the screw invariants (the review, section 3.4, eq. 22, where ``d`` is
called the pitch; Daniilidis' screw congruence theorem in dual-quaternion form: the scalar
parts ``cos(theta / 2)`` and ``-(d / 2) sin(theta / 2)`` of the dual quaternions of ``A`` and
``B`` agree).  They need no estimate of X, which makes them a cheap consistency test of
single motions (:mod:`axxb_cv.selection._ransac`) and a frame-free signal for realigning pose
streams in time (:mod:`axxb_cv.association`).  This module is the one implementation: the
selection and association packages, and the core's own checks, use it.

Conventions follow the project's (README, Conventions): transforms are float64 ``(..., 4, 4)`` with
``p_a = R p_b + t``; angles in radians; lengths in the input's unit.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from . import geometry as geo
from .errors import InvalidInputError

__all__ = ["ScrewInvariants", "screw_invariants", "screw_parts", "invariant_gaps", "gaps_of",
           "relative_invariants", "PURE_TRANSLATION_ANGLE", "NEAR_PI_TOLERANCE"]

#: Rotation angle (radians) below which a motion is treated as a pure translation.  Below it
#: the axis ``n`` (from the skew part ``sin(theta) n`` of R) is no longer a meaningful
#: direction: its rounding error alone is ``eps / theta`` (1e-7 at this angle).
PURE_TRANSLATION_ANGLE = 1e-9

#: Default half-width (radians) of the band below pi in which :func:`invariant_gaps` treats
#: the sign of the pitch as unknown (5 degrees).
NEAR_PI_TOLERANCE = np.deg2rad(5.0)


class ScrewInvariants(NamedTuple):
    """The conjugation invariants of a batch of motions; unpacks as ``angle, pitch``.

    Attributes
    ----------
    angle : ndarray, shape (...)
        Rotation angle ``theta`` in ``[0, pi]`` radians.
    pitch : ndarray, shape (...)
        Translation along the screw axis, ``d = n . t`` in the input's length unit (the
        review's "pitch" ``d`` of eq. 22; the classical pitch *per radian* is
        ``d / theta``).  ``n`` is the axis for which ``theta`` lies in ``[0, pi]``.
    """

    angle: np.ndarray
    pitch: np.ndarray


def _as_transforms(T, name) -> np.ndarray:
    arr = np.asarray(T, dtype=float)
    if arr.ndim < 2 or arr.shape[-2:] != (4, 4):
        raise InvalidInputError(f"Expected `{name}` to have shape (..., 4, 4), got {arr.shape}")
    return arr


def screw_invariants(T) -> ScrewInvariants:
    """Rotation angle and pitch of rigid motions, the invariants of ``T -> X T X^-1``.

    Parameters
    ----------
    T : array_like, shape (..., 4, 4)
        Rigid transforms (any leading batch axes).  Not validated beyond the shape: a
        kernel, to be called on arrays already checked at a public boundary.

    Returns
    -------
    ScrewInvariants
        ``(angle, pitch)``, each of shape ``T.shape[:-2]``:

        ``angle``
            ``theta`` in ``[0, pi]`` radians (``geometry.rotation_angle``: accurate near 0
            and near pi).
        ``pitch``
            ``d = n . t``, the translation along the screw axis, in the unit of ``t``.  It is
            also ``t . v / sin(theta / 2)`` for the rotation quaternion ``(w, v)``, so
            ``d`` never needs the location of the axis.

    Notes
    -----
    Conjugation invariance: for ``A = X B X^-1``, ``theta_A = theta_B`` and
    ``n_A = R_X n_B``, ``t_A = R_X t_B + (I - R_A) t_X``, so
    ``d_A = n_B . t_B + t_X . (I - R_A^T) n_A = d_B`` since ``R_A^T n_A = n_A``.

    Two places need care, and this function makes a fixed, documented choice at each:

    - ``theta`` near 0: the axis is undefined at ``theta = 0``.  A motion rotating less than
      :data:`PURE_TRANSLATION_ANGLE` is treated as the pure translation it is to that
      precision, whose screw runs along ``t``: ``pitch = |t|`` (the classical pitch per
      radian is infinite).  This is again invariant (``X`` maps a pure translation ``t_B`` to
      ``R_X t_B``).  Just above that angle ``d = n . t`` is exactly invariant in exact
      arithmetic, but measured data make ``n``, hence ``d``, uncertain by about
      ``noise / theta``: compare pitches only of motions that rotate well beyond the
      rotation noise, or weigh the comparison by ``sin(theta / 2)`` (Daniilidis' scalar dual
      part ``-(d / 2) sin(theta / 2)`` is smooth everywhere).
    - ``theta`` near pi: ``n`` and ``-n`` describe the same rotation by pi, and ``d`` changes
      sign with ``n``.  Two motions within their noise of pi may therefore report pitches of
      opposite sign; :func:`invariant_gaps` compares them up to sign there.

    Examples
    --------
    >>> import numpy as np
    >>> from axxb_cv import geometry as geo
    >>> T = geo.make_transform(geo.so3_exp([0.0, 0.0, np.pi / 2]), [1.0, 0.0, 0.25])
    >>> angle, pitch = screw_invariants(T[None])
    >>> float(np.degrees(angle[0])), float(pitch[0])
    (90.0, 0.25)
    """
    _, angle, pitch = screw_parts(_as_transforms(T, "T"))
    return ScrewInvariants(angle[()], pitch[()])


def screw_parts(T: np.ndarray):
    """``(rotvec, angle, pitch)`` of float64 transforms ``(..., 4, 4)``.

    The kernel of :func:`screw_invariants`, also returning the rotation vectors ``theta n``
    it computes on the way, for callers that need the axes too (``so3_log`` then runs once).
    """
    t = T[..., :3, 3]
    rotvec = geo.so3_log(T[..., :3, :3])  # theta * n with theta in [0, pi]; robust near pi
    angle = np.linalg.norm(rotvec, axis=-1)
    moving = angle >= PURE_TRANSLATION_ANGLE
    safe = np.where(moving, angle, 1.0)
    along_axis = np.einsum("...a,...a->...", rotvec, t) / safe
    pitch = np.where(moving, along_axis, np.linalg.norm(t, axis=-1))
    return rotvec, angle, pitch


def invariant_gaps(A, B, *, near_pi=NEAR_PI_TOLERANCE):
    """How far corresponding motions are from satisfying the screw invariants, per motion.

    For motions with ``A_k X = X B_k`` both gaps are zero up to noise, whatever X is; a
    large gap flags a motion that no X can explain (a corrupted pose, a wrong pairing).

    Parameters
    ----------
    A, B : array_like, shape (..., 4, 4)
        Corresponding motions; leading axes broadcast.
    near_pi : float, default 5 degrees (in radians)
        Where both angles lie within this of pi the pitches are compared up to sign (see
        :func:`screw_invariants`: their signs follow the arbitrary sign of an axis at pi).

    Returns
    -------
    angle_gap : ndarray
        ``|theta_A - theta_B|`` in radians.  It bounds the rotation residual of any X from
        below: the angle between ``R_A R_X`` and ``R_X R_B`` is at least this.
    pitch_gap : ndarray
        ``|d_A - d_B|`` in the input's length unit (``min(|d_A - d_B|, |d_A + d_B|)`` near pi).
    """
    angle_A, pitch_A = screw_invariants(A)
    angle_B, pitch_B = screw_invariants(B)
    return gaps_of(angle_A, pitch_A, angle_B, pitch_B, near_pi)


def gaps_of(angle_A, pitch_A, angle_B, pitch_B, near_pi=NEAR_PI_TOLERANCE):
    """:func:`invariant_gaps` from invariants already computed (by :func:`screw_invariants`)."""
    angle_gap = np.abs(angle_A - angle_B)
    pitch_gap = np.abs(pitch_A - pitch_B)
    ambiguous = np.maximum(np.pi - angle_A, np.pi - angle_B) < near_pi
    pitch_gap = np.where(ambiguous, np.minimum(pitch_gap, np.abs(pitch_A + pitch_B)), pitch_gap)
    return angle_gap, pitch_gap


# --------------------------------------------------------------- from quaternions
def _rotate_by_conjugate(q, v):
    """``R(q)^T v`` for unit quaternions ``q (m, 4)`` and vectors ``v (m, 3)``.

    The rotation of ``v`` by ``conj(q) = (w, -u)``: ``v + 2 w (u' x v) + 2 u' x (u' x v)``
    with ``u' = -u``, without forming matrices.
    """
    w = q[:, :1]
    u = -q[:, 1:]
    c = np.cross(u, v)
    return v + 2.0 * w * c + 2.0 * np.cross(u, c)


def relative_invariants(q1, p1, q2, p2):
    """Rotation angle and screw translations of ``inv(T1) T2`` from quaternions and positions.

    Parameters
    ----------
    q1, q2 : ndarray, shape (m, 4)
        Unit quaternions ``(w, x, y, z)`` of ``R1``, ``R2`` (any signs).
    p1, p2 : ndarray, shape (m, 3)
        Translations of ``T1``, ``T2``.

    Returns
    -------
    angle : ndarray, shape (m,)
        ``theta`` in [0, pi] radians.
    d : ndarray, shape (m,)
        Translation along the screw axis (length unit of the input): the pitch of
        :func:`screw_invariants`, with its rule for pure translations (``|t|`` below
        :data:`PURE_TRANSLATION_ANGLE`).  Just above that angle the axis, hence ``d``, is
        noise on measured data.
    s : ndarray, shape (m,)
        ``sin(theta / 2) d``, the same information made smooth at ``theta = 0``
        (it is ``-2`` times the scalar part of the motion's dual quaternion).
    """
    q = geo.quat_multiply(geo.quat_conjugate(q1), q2)
    t = _rotate_by_conjugate(q1, p2 - p1)
    w, v = q[:, 0], q[:, 1:]
    sign = np.where(w < 0.0, -1.0, 1.0)  # the representative with w >= 0: theta in [0, pi]
    vn = np.linalg.norm(v, axis=1)
    angle = 2.0 * np.arctan2(vn, np.abs(w))
    s = sign * np.einsum("ij,ij->i", v, t)
    # The same rule as screw_invariants: a motion that does not rotate is a screw along t.
    moving = angle >= PURE_TRANSLATION_ANGLE
    d = np.where(moving, s / np.where(moving, vn, 1.0), np.linalg.norm(t, axis=1))
    return angle, d, s
