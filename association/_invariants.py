"""Conjugation invariants of motions, and the windowed-motion signals of a pose stream.

For ``A = X B X^-1`` (the hand-eye equation ``A X = X B``) the motions ``A`` and ``B`` are
the same screw seen from two frames: they share the rotation angle ``theta`` and the
translation ``d`` along the screw axis (the review's "pitch", section 3.4, eq. 22),
whatever X is.  :func:`screw_invariants` (``(angle, pitch)`` with ``pitch = d`` in length
units) and its quaternion kernel :func:`relative_invariants`, used on whole streams, are the
core's (:mod:`axxb_cv.invariants`); this module adds the windowed-motion signals.  The two numbers can be compared across a hand stream and an eye stream before X
is known, which is what makes the time offset observable.

The windowed motion of a stream at time ``t`` over a window ``w`` is

    M(t) = inv(T(t)) T(t + w),

the motion of the stream's frame during ``[t, t + w]`` in body coordinates.  For the two
streams of an eye-in-hand recording with ``G`` = gripper2base, ``C`` = target2cam and
``E = inv(C)`` = cam2target, ``G X C = Y`` fixed gives

    inv(G(t)) G(t + w) = X  [C(t) inv(C(t + w))]  X^-1 = X [inv(E(t)) E(t + w)] X^-1,

so the hand signal ``M_G(t)`` and the eye signal ``M_E(t)`` of the *same physical time*
are conjugate and have the same invariants.  Two further facts make the formula
convention-free: ``inv(M)`` has the invariants of ``M`` (axis and translation both flip,
``d`` keeps its sign), and ``T(t + w) inv(T(t)) = T(t) M(t) inv(T(t))`` is conjugate to
``M(t)``.  So the same formula serves gripper2base or base2gripper, target2cam or
cam2target, and an eye stream in either convention gives the same signal.  With the time
offset ``delta`` of the README (the eye sample stamped ``t`` was taken at hand time
``t + delta``), the signals coincide as ``eye(t) = hand(t + delta)``.
"""
from __future__ import annotations

import numpy as np

from axxb_cv.invariants import relative_invariants

__all__ = ["windowed_invariants"]


def windowed_invariants(stream, t, window, *, margin=0.0):
    """Invariants of a stream's windowed motions ``M(t) = inv(T(t)) T(t + window)``.

    Parameters
    ----------
    stream : PoseStream
        Any pose stream (gripper2base, target2cam or cam2target: see the module notes for
        why the convention does not matter).
    t : array_like, shape (m,)
        Start times of the windows, seconds on the stream's clock.
    window : float
        Window length ``w`` in seconds.
    margin : float
        Clearance from gaps and ends required at both ends of the window (seconds).

    Returns
    -------
    angle, d, s : ndarray, shape (m,)
        As :func:`relative_invariants`; NaN where ``valid`` is False.
    valid : ndarray of bool, shape (m,)
        Both ends ``t`` and ``t + window`` interpolable (inside the stream, outside its
        gaps, with ``margin`` clearance).

    Notes
    -----
    A window longer than a gap may have both ends valid while spanning the gap; that
    motion is still exact (both ends are interpolated from real samples), so it is kept.
    """
    t = np.asarray(t, dtype=np.float64)
    q1, p1, v1 = stream._interpolate_qp(t, margin)
    q2, p2, v2 = stream._interpolate_qp(t + window, margin)
    angle, d, s = relative_invariants(q1, p1, q2, p2)
    valid = v1 & v2
    return angle, d, s, valid
