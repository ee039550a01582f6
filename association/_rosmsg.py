"""Decoding of the ROS messages that carry poses, straight from their serialised bytes.

The bag reader (:mod:`axxb_cv.association._bags`) reads thousands of small messages of a
few fixed layouts.  Deserialising each into Python objects costs far more than the
numbers it holds, so the layouts read here are decoded without it:

- the single-pose messages (``geometry_msgs/PoseStamped``, ``PoseWithCovarianceStamped``,
  ``TransformStamped``, ``nav_msgs/Odometry``) of a whole topic at once, with numpy: the
  offsets of the 7 numbers of every message follow from the lengths of its strings, which
  sit at fixed places;
- ``tf2_msgs/TFMessage`` one message at a time with :mod:`struct` (its transforms hold
  strings of varying length in sequence).

Both serialisations rosbags hands over are handled: ROS 2's CDR (little-endian: a 4-byte
encapsulation header, then every primitive aligned to its size from the end of that
header) and ROS 1's (little-endian, packed; strings without terminator; a ``seq`` before
the stamp in the header).  Anything else (big-endian CDR, frame names that differ
between the messages of a topic, a length that points past the end of a message)
returns None or raises :class:`LayoutError`, and the caller deserialises with rosbags
instead, which also words the errors.

Every decoder gives the 7 numbers in the order of the messages:
``(x, y, z, qx, qy, qz, qw)``, translation then the scalar-last quaternion.
"""
from __future__ import annotations

import struct

import numpy as np

__all__ = ["POSE_LAYOUTS", "TF_TYPES", "LayoutError", "decode_pose_topic", "decode_tf_message"]

#: Message type -> whether a ``child_frame_id`` string follows the header.  In all four the
#: 7 numbers of the pose (``Pose`` or ``Transform``) come next: a covariance, when there is
#: one, comes after them.
POSE_LAYOUTS = {
    "geometry_msgs/msg/PoseStamped": False,
    "geometry_msgs/msg/PoseWithCovarianceStamped": False,
    "geometry_msgs/msg/TransformStamped": True,
    "nav_msgs/msg/Odometry": True,
}
#: The tf message types (ROS 1's ``tf/tfMessage`` has the same fields as tf2's).
TF_TYPES = ("tf2_msgs/msg/TFMessage", "tf/msg/tfMessage")

# The CDR encapsulation identifier of plain little-endian CDR (ROS 2's default).
_CDR_LE = b"\x00\x01"


class LayoutError(Exception):
    """A message whose bytes do not have the expected layout (deserialise it instead)."""


def _take(buf: np.ndarray, offsets: np.ndarray, size: int) -> np.ndarray:
    """Bytes ``buf[o : o + size]`` for every offset: ``(n, size)`` uint8, contiguous."""
    return buf[offsets[:, None] + np.arange(size)]


def _u32(buf, offsets):
    return _take(buf, offsets, 4).view("<u4")[:, 0].astype(np.int64)


def _align(offsets, k):
    return (offsets + (k - 1)) // k * k


def _same_string(buf, starts, lengths):
    """The string all messages hold at ``starts`` (``lengths`` bytes), or None when they differ."""
    if lengths.size == 0 or np.any(lengths != lengths[0]):
        return None
    chars = _take(buf, starts, int(lengths[0]))
    if chars.shape[1] and np.any(chars != chars[0]):
        return None
    return chars[0].tobytes().decode("utf-8", errors="replace")


def decode_pose_topic(raws, msgtype: str, ros2: bool):
    """The stamps, frames and poses of every message of a single-pose topic, or None.

    Parameters
    ----------
    raws : sequence of bytes-like
        The serialised messages (CDR for ``ros2``, else ROS 1).
    msgtype : str
        A key of :data:`POSE_LAYOUTS`.
    ros2 : bool

    Returns
    -------
    dict or None
        ``sec (n,)`` and ``nanosec (n,)`` int64 of ``header.stamp``, ``frame_id`` and
        ``child_frame_id`` (str; None for types without a child frame) and ``values (n, 7)``
        float64 ``(x, y, z, qx, qy, qz, qw)``.  None when the messages do not all have
        the layout (then deserialise them one by one).
    """
    child = POSE_LAYOUTS[msgtype]
    n = len(raws)
    if n == 0:
        return None
    lengths = np.fromiter((len(r) for r in raws), dtype=np.int64, count=n)
    ends = np.cumsum(lengths)
    starts = ends - lengths
    buf = np.frombuffer(b"".join(raws), dtype=np.uint8)
    head = 16  # the smallest header: ROS 1 seq, sec, nsec, length; CDR encapsulation, sec, nsec, length
    if np.any(lengths < head):
        return None
    if ros2:
        enc = _take(buf, starts, 2)
        if np.any(enc != np.frombuffer(_CDR_LE, dtype=np.uint8)):
            return None
        base = starts + 4  # CDR aligns from the end of the encapsulation header
        sec = _take(buf, base, 4).view("<i4")[:, 0].astype(np.int64)
        nsec = _u32(buf, base + 4)
        n_frame = _u32(buf, base + 8)  # with its terminating NUL
        if np.any(n_frame < 1) or np.any(base + 12 + n_frame > ends):
            return None
        frame = _same_string(buf, base + 12, n_frame - 1)
        pos = 12 + n_frame
        n_child = None
        if child:
            pos = _align(pos, 4)
            if np.any(base + pos + 4 > ends):
                return None
            n_child = _u32(buf, base + pos)
            if np.any(n_child < 1) or np.any(base + pos + 4 + n_child > ends):
                return None
            child_name = _same_string(buf, base + pos + 4, n_child - 1)
            pos = pos + 4 + n_child
        pos = base + _align(pos, 8)
    else:
        sec = _u32(buf, starts + 4)
        nsec = _u32(buf, starts + 8)
        n_frame = _u32(buf, starts + 12)
        if np.any(starts + 16 + n_frame > ends):
            return None
        frame = _same_string(buf, starts + 16, n_frame)
        pos = starts + 16 + n_frame
        if child:
            if np.any(pos + 4 > ends):
                return None
            n_child = _u32(buf, pos)
            if np.any(pos + 4 + n_child > ends):
                return None
            child_name = _same_string(buf, pos + 4, n_child)
            pos = pos + 4 + n_child
    if frame is None or (child and child_name is None) or np.any(pos + 56 > ends):
        return None  # frames that change within the topic: worded by the careful path
    values = _take(buf, pos, 56).view("<f8").reshape(n, 7)
    return {"sec": sec, "nanosec": nsec, "frame_id": frame, "child_frame_id": child_name if child else None,
            "values": values}


_U = struct.Struct("<I")
_III = struct.Struct("<III")
_IUU = struct.Struct("<iII")
_SEVEN = struct.Struct("<7d")


def decode_tf_message(raw, ros2: bool):
    """The transforms of one ``TFMessage``: a list of ``(sec, nanosec, parent, child, values)``.

    ``values`` is the 7-tuple ``(x, y, z, qx, qy, qz, qw)`` of ``transform``, which maps
    ``child`` coordinates to ``parent`` (header.frame_id) coordinates.

    Raises
    ------
    LayoutError
        When the bytes do not have the layout (then deserialise the message instead).
    """
    mv = memoryview(raw)
    try:
        if ros2:
            if bytes(mv[:2]) != _CDR_LE:
                raise LayoutError("not little-endian CDR")
            body = mv[4:]
            (count,), pos = _U.unpack_from(body, 0), 4
            out = []
            for _ in range(count):
                pos = (pos + 3) & ~3
                sec, nsec, n = _IUU.unpack_from(body, pos)
                pos += 12
                if n < 1:
                    raise LayoutError("a CDR string without terminator")
                parent = bytes(body[pos:pos + n - 1]).decode()
                pos = ((pos + n) + 3) & ~3
                (n,) = _U.unpack_from(body, pos)
                pos += 4
                if n < 1:
                    raise LayoutError("a CDR string without terminator")
                child = bytes(body[pos:pos + n - 1]).decode()
                pos = ((pos + n) + 7) & ~7
                values = _SEVEN.unpack_from(body, pos)
                pos += 56
                out.append((sec, nsec, parent, child, values))
            if pos > len(body):
                raise LayoutError("past the end")
            return out
        (count,), pos = _U.unpack_from(mv, 0), 4
        out = []
        for _ in range(count):
            _seq, sec, nsec = _III.unpack_from(mv, pos)
            (n,) = _U.unpack_from(mv, pos + 12)
            pos += 16
            parent = bytes(mv[pos:pos + n]).decode()
            pos += n
            (n,) = _U.unpack_from(mv, pos)
            pos += 4
            child = bytes(mv[pos:pos + n]).decode()
            pos += n
            values = _SEVEN.unpack_from(mv, pos)
            pos += 56
            out.append((sec, nsec, parent, child, values))
        if pos > len(mv):
            raise LayoutError("past the end")
        return out
    except (struct.error, UnicodeDecodeError, ValueError) as exc:
        raise LayoutError(str(exc)) from None
