"""Realignment of asynchronous robot and sensor pose streams, and its cross-check.

A robot logs its pose at 100-1000 Hz on one clock; a camera or tracker logs the target's
pose at 15-60 Hz on another, with an unknown offset (seconds, sometimes tens of them),
jitter, dropped frames and gaps.  This package turns such streams into hand-eye pairs and
says whether the result can be trusted:

- :class:`PoseStream` (``t (n,)`` seconds, ``T (n, 4, 4)``): validation, SLERP + linear
  interpolation that never extrapolates and leaves gaps as gaps;
  :func:`read_poses` / :func:`write_poses` for CSV ``t,x,y,z,qx,qy,qz,qw`` (with or without
  header, comma or comma + space: the ETH hand_eye_calibration layout) and TUM files;
  malformed files raise :class:`PoseFileError` naming the file, the line and the rule.
- The streams are compared through the screw invariants of their motions
  (:func:`axxb_cv.invariants.screw_invariants`: rotation angle and pitch, unchanged by
  ``A = X B X^-1``, so comparable across the streams before X is known).
- :func:`estimate_time_offset` -> :class:`TimeOffset`: the offset ``delta`` (the README's convention: the
  eye sample stamped ``t`` was taken at hand time ``t + delta``) that best aligns the
  invariant signals of the two streams' windowed motions; an FFT search over the whole
  admissible range, then a sub-millisecond refinement, with trust indicators.
- :func:`realign` -> :class:`Realignment`: pairs at the eye timestamps with hand poses
  interpolated at ``t + delta``, pairs near gaps dropped, thinned to at most 1,000, and
  :func:`axxb_cv.calibrate_hand_eye` on them; a far peak with a close rival is confirmed by
  calibrating at both offsets.
- :mod:`axxb_cv.association._clock`: clocks that drift, ``delta(t) = delta_0 + rate (t - t_0)``
  (``realign(..., clock_model="offset+drift")``, :class:`ClockModel`), and
  :func:`check_drift` (:class:`DriftCheck`), the cross-check's test for drift a model ignores.
- :func:`crosscheck` -> :class:`CrossCheck`: X from the pairs against X from the
  correspondence-free batch method on the unpaired streams, with a verdict that names the
  likely cause when they disagree (wrong offset, wrong eye convention, bad data).
- :func:`match_images`: images with time stamps paired with the robot poses interpolated at
  their times (:mod:`axxb_cv.association._image_stamps`; the ``axxb-calibrate`` command's
  ``--match stamps``).
- Simulated sessions with a known offset and X are :func:`axxb_cv.synthetic.simulate_streams`.
- :mod:`axxb_cv.association._checks`: what the streams themselves give away, in
  ``Realignment.warnings``: timestamps in another unit than seconds, a hand stream much
  slower than the eye stream (the two probably swapped: X is then consistent but wrong).
- :mod:`axxb_cv.association.options`: the one table from keywords to ``axxb-realign``
  flags; messages that suggest an option say ``eye_convention='cam2target'`` to Python
  callers and ``--eye-convention cam2target`` on the command line.

Example::

    from axxb_cv.association import read_poses, realign, crosscheck
    hand = read_poses("hand.csv")                   # gripper2base
    eye = read_poses("eye.csv")                     # cam2target here
    r = realign(hand, eye, eye_convention="cam2target")
    r.delta, r.X, r.result.rms_rotation_deg
    check = crosscheck(r)
    check.agree, check.verdict

Conventions are the README's: ``T_a2b`` maps points from ``a`` to ``b``; motions
``A_ij = inv(G_j) G_i``, ``B_ij = C_j inv(C_i)`` with ``G`` gripper2base and ``C``
target2cam; quaternions scalar-first inside, ``(qx, qy, qz, qw)`` in files; seconds.  This
package uses :mod:`axxb_cv`; :mod:`axxb_cv` never imports it.
"""
from ._bags import BagError, BagSummary, BagWarning, list_bag, read_bag_stream
from ._clock import ClockModel, DriftCheck, check_drift, fit_clock_drift
from ._crosscheck import CrossCheck, crosscheck, crosscheck_streams
from ._image_stamps import match_images
from ._io import PoseFileError, PoseFileWarning, TimeUnitWarning, read_poses, write_poses
from ._realign import Realignment, realign
from axxb_cv.streams import PoseStream
from ._time_offset import TimeOffset, estimate_time_offset

__all__ = [
    "PoseStream", "read_poses", "write_poses", "PoseFileError", "PoseFileWarning", "TimeUnitWarning",
    "estimate_time_offset", "TimeOffset",
    "realign", "Realignment", "crosscheck", "crosscheck_streams", "CrossCheck",
    "ClockModel", "fit_clock_drift", "check_drift", "DriftCheck",
    "read_bag_stream", "list_bag", "BagSummary", "BagError", "BagWarning",
    "match_images",
]
